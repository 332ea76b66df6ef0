// A session recording as the simulated devices' motion (recorded_motion.hpp), without OpenXR: a
// small recording written by hand in the documented format (docs/recording.md).
#include "motion.hpp"
#include "posesynth/recording/recording.hpp"
#include "recorded_motion.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

namespace fs = std::filesystem;
using namespace posesynth;
using Device = posesynth::core::BindPoint;
using posesynth::xrsim::MotionSource;

namespace {

// A rigs.csv row: every bind at `x` metres along X (the head at 1.6 m height), tracked; trigger `trigger`.
std::string rigRow(uint64_t frame, const std::string& user, float x, float trigger) {
    std::string row = std::to_string(frame) + "," + user + ",0,0,0,0";
    for (size_t b = 1; b < core::kBindPointCount; ++b)
        row += "," + std::to_string(x) + (b == 1 ? ",1.6" : ",1") + ",0,1,0,0,0,1,1,1";
    for (int h = 0; h < 2; ++h) row += "," + std::to_string(trigger) + ",0,0,0," + (h == 1 ? "1" : "0") + ",0";
    return row + "\n";
}

fs::path writeRecording(
    const std::string& name, int version = 1,
    const std::string& users = R"([{"name": "A", "source": "headset"}, {"name": "B", "source": "clip"}])") {
    const fs::path dir = fs::path(testing::TempDir()) / name;
    fs::remove_all(dir);
    fs::create_directories(dir);
    std::ofstream(dir / "meta.json") << R"({"format": "posesynth-recording", "format_version": )" << version
                                     << R"(, "experiment": {"file": "x.toml", "text": ""}, "users": )" << users
                                     << R"(, "complete": true})";
    std::ofstream frames(dir / "frames.csv");
    frames << recording::kFramesHeader << "5,0.5,0\n6,0.6,0\n7,0.75,0\n";
    std::ofstream rigs(dir / "rigs.csv");
    rigs << recording::rigHeader() << rigRow(5, "A", 1.0f, 0.0f) << rigRow(5, "B", 9.0f, 0.0f)
         << rigRow(6, "A", 2.0f, 0.5f) << rigRow(7, "A", 4.0f, 1.0f);
    std::ofstream(dir / "params.csv") << recording::kParamsHeader;
    return dir;
}

}  // namespace

TEST(XrSimRecordedMotion, PlaysTheUsersSamplesAtTheRecordedTimesFromTheFirstFrame) {
    const fs::path dir = writeRecording("recorded_motion");
    ASSERT_TRUE(xrsim::isRecordedMotion(dir.string()));
    ASSERT_TRUE(xrsim::isRecordedMotion(dir.string() + "#A"));
    EXPECT_FALSE(xrsim::isRecordedMotion((dir / "walk.toml").string()));
    auto m = MotionSource::loadRecording(dir.string());  // the headset user
    ASSERT_TRUE(m) << m.message();
    // Motion time 0 is the first recorded frame (session time 0.5 s); each sample exactly at its time.
    EXPECT_EQ(m->sample(Device::Head, 0.0).pose.position.x, 1.0f);
    EXPECT_EQ(m->sample(Device::Head, 0.0).pose.position.y, 1.6f);
    EXPECT_EQ(m->sample(Device::RightHand, 0.1).pose.position.x, 2.0f);
    EXPECT_EQ(m->sample(Device::Waist, 0.25).pose.position.x, 4.0f);
    EXPECT_TRUE(m->present(Device::Waist));
    EXPECT_TRUE(m->sample(Device::Waist, 0.25).tracked);
    // Between samples, interpolated; after the last, held.
    EXPECT_NEAR(m->sample(Device::LeftHand, 0.175).pose.position.x, 3.0f, 1e-4f);
    EXPECT_EQ(m->sample(Device::LeftHand, 10.0).pose.position.x, 4.0f);
    EXPECT_EQ(m->input(0, 0.1).trigger, 0.5f);
    EXPECT_TRUE(m->input(1, 0.1).a);
    EXPECT_FALSE(m->input(0, 0.1).a);
    // Before the first frame the head stands at the floor origin (LOCAL == STAGE).
    EXPECT_EQ(m->sample(Device::Head, -0.1).pose.position.x, 0.0f);
    EXPECT_EQ(m->sample(Device::Head, -0.1).pose.position.y, 1.6f);

    auto b = MotionSource::loadRecording(dir.string() + "#B");
    ASSERT_TRUE(b) << b.message();
    EXPECT_EQ(b->sample(Device::Head, 0.0).pose.position.x, 9.0f);
}

TEST(XrSimRecordedMotion, BadRecordingsAreErrorsNamingTheFile) {
    const fs::path dir = writeRecording("recorded_motion_bad");
    auto user = MotionSource::loadRecording(dir.string() + "#Z");
    ASSERT_FALSE(user);
    EXPECT_NE(user.message().find((dir / "meta.json").string() + ": no user 'Z'"), std::string::npos) << user.message();
    EXPECT_NE(user.message().find("users: A, B"), std::string::npos) << user.message();

    const fs::path empty = fs::path(testing::TempDir()) / "recorded_motion_empty";
    fs::create_directories(empty);
    auto notRecording = MotionSource::loadRecording(empty.string());
    ASSERT_FALSE(notRecording);
    EXPECT_NE(notRecording.message().find((empty / "meta.json").string() + ": missing"), std::string::npos)
        << notRecording.message();

    const fs::path newer = writeRecording("recorded_motion_newer", 2);
    auto future = MotionSource::loadRecording(newer.string());
    ASSERT_FALSE(future);
    EXPECT_NE(future.message().find((newer / "meta.json").string() + ": recording format version 2 is newer"),
              std::string::npos)
        << future.message();

    const fs::path two = writeRecording("recorded_motion_two", 1,
                                        R"([{"name": "A", "source": "clip"}, {"name": "B", "source": "clip"}])");
    auto which = MotionSource::loadRecording(two.string());
    ASSERT_FALSE(which);
    EXPECT_NE(which.message().find("name one as"), std::string::npos) << which.message();
}
