// A simulated headset's motion in the scene bundle: the server sends the six device tracks the
// simulated runtime computes from a BVH clip (sim_motion_file.hpp) instead of the clip, and the
// simulated runtime replays them as it would replay the clip itself.
#include "posesynth/app/scene_bundle.hpp"
#include "posesynth/app/sim_motion_file.hpp"
#include "posesynth/config/experiment.hpp"

#include "motion.hpp"

#include <gtest/gtest.h>

#include <glm/gtc/quaternion.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>

using namespace posesynth;

namespace {

constexpr const char* kClip = "/usr/share/assimp/models/BVH/01_01.bvh";

// The rotation between two unit quaternions, in double (acos of a float dot would be noise).
double angleDegrees(const core::Quat& a, const core::Quat& b) {
    const double s = double(glm::dot(a, b)) < 0.0 ? -1.0 : 1.0;
    const double d[4] = {double(a.w) - s * double(b.w), double(a.x) - s * double(b.x), double(a.y) - s * double(b.y),
                         double(a.z) - s * double(b.z)};
    const double chord = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2] + d[3] * d[3]);
    return 4.0 * std::asin(std::min(1.0, chord / 2.0)) * 180.0 / M_PI;
}

}  // namespace

TEST(SceneMotion, TheDeviceTracksReplayAsTheClipItself) {
    if (!std::filesystem::exists(kClip)) GTEST_SKIP() << kClip << " is not installed";
    auto clip = xrsim::MotionSource::load(kClip);
    ASSERT_TRUE(clip) << clip.message();
    auto text = app::deviceMotionOfClip(kClip);
    ASSERT_TRUE(text) << text.message();
    auto tracks = xrsim::MotionSource::parseToml(text.value(), "01_01.devices.toml");
    ASSERT_TRUE(tracks) << tracks.message();
    const xrsim::MotionSource& a = clip.value();
    const xrsim::MotionSource& b = tracks.value();
    EXPECT_NEAR(a.duration(), b.duration(), 1e-6);
    EXPECT_EQ(a.looped(), b.looped());
    double worstMm = 0.0, worstDeg = 0.0;
    size_t samples = 0;
    for (size_t p = 0; p < core::kBindPointCount; ++p) {
        const auto point = static_cast<core::BindPoint>(p);
        ASSERT_EQ(a.present(point), b.present(point)) << "bind point " << p;
        if (!a.present(point)) continue;
        // At a 90 Hz display's times (between the clip's 120 Hz keys) and past both ends.
        for (double t = -0.1; t < a.duration() + 0.1; t += 1.0 / 90.0) {
            const xrsim::DeviceSample sa = a.sample(point, t);
            const xrsim::DeviceSample sb = b.sample(point, t);
            EXPECT_EQ(sa.tracked, sb.tracked) << "bind point " << p << " at " << t << " s";
            worstMm = std::max(worstMm, 1000.0 * double(glm::length(sa.pose.position - sb.pose.position)));
            worstDeg = std::max(worstDeg, angleDegrees(sa.pose.rotation, sb.pose.rotation));
            ++samples;
        }
    }
    EXPECT_GT(samples, 6u * 2000u);
    // Positions rounded to 0.1 mm (0.087 mm as a distance), rotations to 1e-4 per component.
    EXPECT_LT(worstMm, 0.09);
    EXPECT_LT(worstDeg, 0.02);
    std::printf("device tracks vs the clip: worst %.4f mm, %.4f deg over %zu samples\n", worstMm, worstDeg, samples);
}

TEST(SceneMotion, TheBundleCarriesTheTracksNotTheClip) {
    if (!std::filesystem::exists(kClip)) GTEST_SKIP() << kClip << " is not installed";
    auto loaded = config::loadExperimentFile(std::string(POSESYNTH_SOURCE_DIR) +
                                             "/config/experiments/network/coembodiment_live.toml");
    ASSERT_TRUE(loaded.ok());
    auto withMotion = app::makeSceneBundle(*loaded.experiment, std::string("A"));
    ASSERT_TRUE(withMotion) << withMotion.message();
    const std::filesystem::path dir = std::filesystem::temp_directory_path() / "posesynth_scene_motion_test";
    std::filesystem::remove_all(dir);
    auto scene = app::readSceneBundle(withMotion.value(), "A", dir.string());
    ASSERT_TRUE(scene) << scene.message();
    std::string motion;
    for (const config::UserSpec& u : scene.value()->users)
        if (u.name == "A") motion = u.headlessMotion;
    ASSERT_FALSE(motion.empty());
    EXPECT_TRUE(motion.ends_with(".devices.toml")) << motion;
    // What the client's simulated runtime loads, by the file's extension.
    auto replayed = xrsim::MotionSource::load(motion);
    ASSERT_TRUE(replayed) << replayed.message();
    EXPECT_TRUE(replayed.value().present(core::BindPoint::Head));
    EXPECT_TRUE(replayed.value().present(core::BindPoint::LeftFoot));
    // The deflated bundle: about half of what the clip's bytes took (0.75 MB for this clip).
    EXPECT_LT(withMotion.value().size(), 500'000u);
    std::filesystem::remove_all(dir);
}
