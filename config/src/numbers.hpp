#pragma once
// The one range check behind every numeric field of an experiment file: the loader's own fields,
// the scene sections and converter factories all read numbers through it, so that NaN, infinity,
// values beyond a float and fractions where a whole number is due get the same clear message
// naming what was written, and nothing reaches a cast that would be undefined.
#include "posesynth/config/experiment.hpp"

#include <cstdint>
#include <optional>
#include <string>

namespace posesynth::config {

// Coordinates and angles (metres, degrees) read into floats lie within +-kMaxCoordinate: far
// beyond any room, far from where float arithmetic of a view or FK chain breaks down.
inline constexpr double kMaxCoordinate = 1e6;

// A number as a message shows it: 1.5, 1e+308, nan, inf.
std::string formatNumber(double v);

// A finite number in [lo, hi] at `n`, or nullopt with `problem` set to e.g. "expected a number,
// found string", "must be a finite number, found nan", "must lie in [0, 1], found 1e+39"
// (`rangeWording` replaces "must lie in").
std::optional<double> checkNumber(const Node& n, double lo, double hi, std::string& problem,
                                  const char* rangeWording = "must lie in");
// The same for a whole number: "must be a whole number, found 1.5".
std::optional<int64_t> checkWhole(const Node& n, int64_t lo, int64_t hi, std::string& problem,
                                  const char* rangeWording = "must lie in");
// [x, y, z] with each element within +-kMaxCoordinate.
std::optional<core::Vec3> checkVec3(const Node& n, std::string& problem);

}  // namespace posesynth::config
