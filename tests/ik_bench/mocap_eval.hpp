#pragma once
// Accuracy evaluation of the full-body IK (runtime/ik) against motion-capture ground truth.
//
// A BVH clip is turned into (a) a humanoid layout calibrated to the performer's proportions,
// (b) per-frame device poses (HMD, wrists; for 6-point also waist and feet) derived from the
// clip's own bones, and (c) per-frame ground-truth joint positions. The solver sees only (a) and
// (b); its forward-kinematics output is compared with (c).
//
// The mapping and calibration live in avatars/ (posesynth/avatars/bvh_humanoid.hpp); this library
// adds device derivation, the metrics and the plot.
//
#include "posesynth/avatars/bvh.hpp"
#include "posesynth/avatars/bvh_humanoid.hpp"
#include "posesynth/core/pose.hpp"
#include "posesynth/core/pose_layout.hpp"
#include "posesynth/core/result.hpp"
#include "posesynth/core/rig.hpp"
#include "posesynth/ik/full_body.hpp"

#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace posesynth::ik_eval {

using namespace posesynth::avatars;  // the mapping types and functions (bvh_humanoid.hpp)

// Which devices the performer is taken to wear besides the HMD and controllers (ik::TrackerSet).
using TrackingMode = ik::TrackerSet;
std::string modeName(TrackingMode mode);  // ik::trackerSetName: "3-point", "4-point (waist)", ...
// MPJPE target for the mode, in cm (6-point 3, 3-point 10); NaN for the others, which have none.
double mpjpeTargetCm(TrackingMode mode);

// Device poses from bone world transforms (indexed by `layout` joint): HMD = Head * offsets.head,
// wrists = Left/RightHand * offsets.left/rightHand; a waist tracker Hips * offsets.waist, a chest
// tracker UpperChest * offsets.chest and foot trackers Left/RightFoot * offsets as the mode has them. Every other bind point is left unusable.
void fillRig(const core::PoseLayout& layout, std::span<const core::Transform> bones, const ik::DeviceOffsets& offsets,
             TrackingMode mode, double sampleTime, core::Rig& rig);

struct Metrics {
    size_t frames = 0;
    double mpjpeCm = 0.0;                // mean Euclidean joint position error
    double mpjreDeg = 0.0;               // mean angle between predicted and true bone directions
    double jitterPredicted = 0.0;        // mean |third finite difference| of predicted positions, m/s^3
    double jitterGroundTruth = 0.0;      // the same for the ground truth
    std::vector<uint32_t> joints;        // layout joint indices, as PreparedClip::evaluatedJoints
    std::vector<double> perJointMeanCm;  // per joints[i]
    std::vector<float> perFrameCm;       // frames x joints.size(), row-major
    size_t nonFiniteFrames = 0;          // frames with a non-finite predicted position: left out of the means
};

// Positions are frames x jointStride, row-major, indexed by layout joint. Frames with a non-finite
// predicted position of an evaluated joint are left out of every mean (and counted).
Metrics computeMetrics(std::span<const core::Vec3> predicted, std::span<const core::Vec3> truth, size_t jointStride,
                       size_t frames, std::span<const uint32_t> joints,
                       std::span<const std::pair<uint32_t, uint32_t>> bones, double frameTime);

// Called once per frame, in order: fill outPositions (layout joint count) with the predicted world
// position of every layout joint, from the rig (and, for tests, anything else it captured).
using Predictor = std::function<void(const core::Rig& rig, size_t frame, std::span<core::Vec3> outPositions)>;

struct Evaluation {
    TrackingMode mode = TrackingMode::ThreePoint;
    Metrics metrics;
    double solveSecondsTotal = 0.0;  // time spent in the predictor
};

Evaluation evaluateWith(const PreparedClip& prepared, TrackingMode mode, const ik::DeviceOffsets& offsets,
                        const Predictor& predictor);
// FullBodySolver set up on prepared.layout (zero calibration), solve + FK per frame.
core::Result<Evaluation> evaluateSolver(const PreparedClip& prepared, TrackingMode mode,
                                        const ik::SolverSettings& settings = {});

// SVG line plot of the per-frame error, one polyline per joint group (mean over the group's
// evaluated joints), with axes, ticks and a legend.
std::string errorPlotSvg(const PreparedClip& prepared, const Evaluation& evaluation);

}  // namespace posesynth::ik_eval
