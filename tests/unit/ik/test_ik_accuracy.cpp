// Regression guard on real motion capture: the full-body IK keeps the accuracy it has on CMU clip
// 01_01 (the benchmark tool, posesynth_ik_accuracy, reports every clip).
#include "../../ik_bench/mocap_eval.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <string_view>
#include <vector>

using namespace posesynth;

TEST(IkAccuracy, Cmu0101MeetsTheMpjpeTargetsInBothModes) {
    const std::string path = "/usr/share/assimp/models/BVH/01_01.bvh";
    if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " not installed (assimp-testmodels)";
    auto prepared = ik_eval::loadAndPrepare(path);
    ASSERT_TRUE(prepared.isOk()) << prepared.message();
    for (const auto mode : {ik_eval::TrackingMode::SixPoint, ik_eval::TrackingMode::ThreePoint}) {
        auto evaluation = ik_eval::evaluateSolver(prepared.value(), mode);
        ASSERT_TRUE(evaluation.isOk()) << evaluation.message();
        const auto& m = evaluation->metrics;
        EXPECT_EQ(m.frames, prepared->frameCount);
        EXPECT_EQ(m.nonFiniteFrames, 0u);
        EXPECT_LE(m.mpjpeCm, ik_eval::mpjpeTargetCm(mode)) << ik_eval::modeName(mode);
        // Hands are targets in both modes: the solver must put them where the devices say.
        for (size_t i = 0; i < m.joints.size(); ++i) {
            if (prepared->layout->jointName(m.joints[i]).ends_with("Hand")) {
                EXPECT_LT(m.perJointMeanCm[i], 0.5);
            }
        }
    }
}

// A waist or a chest tracker alone (4 points) or foot trackers alone (5 points): the solver puts the tracked
// joints where the trackers are and estimates the rest, which beats 3 points.
TEST(IkAccuracy, Cmu0101WaistChestOrFeetTrackersAloneAreFollowed) {
    const std::string path = "/usr/share/assimp/models/BVH/01_01.bvh";
    if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " not installed (assimp-testmodels)";
    auto prepared = ik_eval::loadAndPrepare(path);
    ASSERT_TRUE(prepared.isOk()) << prepared.message();
    auto three = ik_eval::evaluateSolver(prepared.value(), ik_eval::TrackingMode::ThreePoint);
    ASSERT_TRUE(three.isOk()) << three.message();
    auto errorOf = [&](const ik_eval::Metrics& m, std::string_view joint) {
        for (size_t i = 0; i < m.joints.size(); ++i)
            if (prepared->layout->jointName(m.joints[i]) == joint) return m.perJointMeanCm[i];
        ADD_FAILURE() << joint << " not evaluated";
        return 1e9;
    };
    const struct {
        ik_eval::TrackingMode mode;
        std::vector<std::string_view> tracked, estimated;
    } cases[] = {{ik_eval::TrackingMode::FourPoint, {"Hips"}, {"LeftFoot", "RightFoot"}},
                 {ik_eval::TrackingMode::FourPointChest, {"UpperChest"}, {"Hips", "LeftFoot"}},
                 {ik_eval::TrackingMode::FivePoint, {"LeftFoot", "RightFoot"}, {"Hips"}}};
    for (const auto& c : cases) {
        auto evaluation = ik_eval::evaluateSolver(prepared.value(), c.mode);
        ASSERT_TRUE(evaluation.isOk()) << evaluation.message();
        const auto& m = evaluation->metrics;
        EXPECT_EQ(m.nonFiniteFrames, 0u);
        EXPECT_LT(m.mpjpeCm, three->metrics.mpjpeCm) << ik_eval::modeName(c.mode);
        for (std::string_view j : c.tracked) EXPECT_LT(errorOf(m, j), 0.5) << ik_eval::modeName(c.mode) << " " << j;
        // Untracked joints are estimated: not exact (a tracker leaking into them would make them so).
        for (std::string_view j : c.estimated) EXPECT_GT(errorOf(m, j), 0.5) << ik_eval::modeName(c.mode) << " " << j;
    }
}
