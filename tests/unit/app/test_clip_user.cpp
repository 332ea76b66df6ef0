// ClipUser: a recorded performer's devices, with the tracker set the experiment asks for.
#include "posesynth/app/clip_user.hpp"

#include <gtest/gtest.h>

#include <filesystem>

using namespace posesynth;

namespace {
const std::string kClip = "/usr/share/assimp/models/BVH/01_01.bvh";
}

TEST(ClipUser, PointsChooseWhichTrackersTheRecordingWears) {
    if (!std::filesystem::exists(kClip)) GTEST_SKIP() << kClip << " not installed (assimp-testmodels)";
    const struct {
        int points;
        bool waist, feet, chest;
    } cases[] = {{3, false, false, false}, {4, true, false, false}, {5, false, true, false}, {6, true, true, false}, {7, true, true, true}};
    for (const auto& c : cases) {
        app::ClipUserOptions options;
        options.points = c.points;
        auto user = app::ClipUser::load(kClip, options);
        ASSERT_TRUE(user.isOk()) << user.message();
        core::Rig rig;
        user->sample(1.0, rig);
        EXPECT_DOUBLE_EQ(rig.sampleTime, 1.0);
        for (const auto point : {core::BindPoint::Head, core::BindPoint::LeftHand, core::BindPoint::RightHand})
            EXPECT_TRUE(rig[point].usable()) << c.points << " points: " << core::bindName(point);
        EXPECT_EQ(rig[core::BindPoint::Waist].usable(), c.waist) << c.points << " points";
        EXPECT_EQ(rig[core::BindPoint::LeftFoot].usable(), c.feet) << c.points << " points";
        EXPECT_EQ(rig[core::BindPoint::RightFoot].usable(), c.feet) << c.points << " points";
        EXPECT_EQ(rig[core::BindPoint::Chest].usable(), c.chest) << c.points << " points";
        EXPECT_NE(user->describe().find(std::to_string(c.points) + "-point"), std::string::npos) << user->describe();
    }
}

TEST(ClipUser, AnImpossibleTrackerCountIsAnErrorNamingTheFile) {
    app::ClipUserOptions options;
    options.points = 8;
    auto user = app::ClipUser::load(kClip, options);
    ASSERT_FALSE(user.isOk());
    EXPECT_NE(user.message().find(kClip), std::string::npos) << user.message();
    EXPECT_NE(user.message().find("3, 4, 5, 6 or 7"), std::string::npos) << user.message();
}
