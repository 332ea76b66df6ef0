#pragma once
// The order a participant goes through a study's trials (docs/experiment-format.md#ordering):
// pure functions, so that an order can be recomputed (and tested) from the protocol and the id.
//   fixed:  file order.
//   random: the condition trials of each block shuffled with a seed derived from the participant
//           id (and the block's index); the same id always gives the same order.
//   latin:  a balanced Latin square over the study's conditions; participant number n takes row
//           (n - 1) mod rows, and each block runs its trials condition by condition in that row's
//           order (a condition's trials keep their file order).
// Breaks and calibration steps keep their places in every ordering: only the slots of condition
// trials are refilled.
#include "posesynth/config/study.hpp"
#include "posesynth/core/result.hpp"

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace posesynth::config {

// Williams' balanced Latin square for n >= 1 conditions (values 0..n-1): each condition once per
// row and once per column, and each ordered pair of different conditions adjacent equally often
// (once for even n, with n rows; for odd n the square and its mirror images, 2n rows, twice).
std::vector<std::vector<size_t>> balancedLatinSquare(size_t n);

// The row participant number `participant` (1-based) takes in a square of `rows` rows.
size_t latinRowFor(int64_t participant, size_t rows);

// A 64-bit seed from a participant id (FNV-1a over its bytes, then mixed): stable across machines.
uint64_t participantSeed(std::string_view participantId);

// A permutation of 0..n-1 from `seed` (Fisher-Yates over splitmix64): the same on every machine.
std::vector<size_t> seededPermutation(size_t n, uint64_t seed);

// The participant number of an id for Latin squares: a whole number >= 1 ("7", "007"), or nothing.
std::optional<int64_t> participantNumber(std::string_view participantId);

struct PlannedTrial {
    size_t block = 0;      // index into StudySpec::blocks
    size_t position = 0;   // 0-based place in the block's order
    size_t fileIndex = 0;  // index into the block's trials (repeat expanded), as the file lists them
    const StudyTrial* trial = nullptr;
    std::vector<std::string> questionnaires;  // after it: its own, then the block's if it is the block's last
};

struct StudyPlan {
    std::vector<PlannedTrial> trials;
    size_t latinRow = 0;                 // the Latin square row used (latin ordering)
    std::vector<size_t> conditionOrder;  // latin: the row, as indices into StudySpec::conditions
};

// The order for this participant; an error when the ordering cannot serve the id (latin: not a number).
core::Result<StudyPlan> planStudy(const StudySpec& study, const std::string& participantId);

}  // namespace posesynth::config
