#pragma once
// What a simulated headset needs of a BVH clip: the motion of its six devices (HMD, grips, waist,
// feet), as the simulated runtime computes them from the clip itself (xr/sim/src/motion.cpp), in
// its scripted motion file format (xr/sim/README.md: [[device]] tracks of keys). A `join
// --headless` client gets this instead of the clip: 2-3x smaller deflated, and what it replays
// differs from the clip's by at most 0.05 mm per position axis and 5e-5 per quaternion component
// (docs/network.md, "Each client gets its own scene").

#include "posesynth/core/result.hpp"

#include <string>

namespace posesynth::app {

// The motion file's text for the clip at `bvhPath`; errors name the file.
core::Result<std::string> deviceMotionOfClip(const std::string& bvhPath);

}  // namespace posesynth::app
