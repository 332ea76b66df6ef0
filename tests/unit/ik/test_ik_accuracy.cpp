// Regression guard on real motion capture: the full-body IK keeps the accuracy it has on CMU clip
// 01_01 (the benchmark tool, posesynth_ik_accuracy, reports every clip).
#include "../../ik_bench/mocap_eval.hpp"

#include <gtest/gtest.h>

#include <filesystem>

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
