// `posesynth run` end to end for the [scene] and placement options (the binary, the simulated
// runtime, lavapipe): what the spectator capture shows and what the run prints.
#include "posesynth/render/image_io.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <sys/wait.h>

namespace fs = std::filesystem;
using namespace posesynth;

namespace {

struct RunOutcome {
    int exitCode = -1;
    std::string output;
};

// The binary with `args` (and POSESYNTH_SIM_MOTION = motion when given), stdout and stderr together.
RunOutcome runBinary(const std::string& args, const fs::path& motion = {}) {
    std::string command = motion.empty() ? "" : "POSESYNTH_SIM_MOTION='" + motion.string() + "' ";
    command += std::string("'") + POSESYNTH_BINARY + "' " + args + " 2>&1";
    RunOutcome r;
    FILE* pipe = popen(command.c_str(), "r");
    if (!pipe) return r;
    char buffer[4096];
    while (size_t n = fread(buffer, 1, sizeof buffer, pipe)) r.output.append(buffer, n);
    const int status = pclose(pipe);
    r.exitCode = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    return r;
}

fs::path freshDir(const std::string& name) {
    const fs::path dir = fs::path(POSESYNTH_TEST_WORK_DIR) / name;
    fs::remove_all(dir);
    fs::create_directories(dir);
    return dir;
}

int saturatedPixels(const render::RgbaImage& img) {
    int coloured = 0;
    for (size_t i = 0; i + 3 < img.rgba.size(); i += 4) {
        const int mx = std::max({img.rgba[i], img.rgba[i + 1], img.rgba[i + 2]});
        const int mn = std::min({img.rgba[i], img.rgba[i + 1], img.rgba[i + 2]});
        coloured += mx - mn > 80;
    }
    return coloured;
}

}  // namespace

// User A stands 4 m to the side. Their body is drawn only in the mirror (views = ["mirror"]); the
// spectator camera looks at them from 3 m in front. A mirror fixed 1.5 m behind the origin shows
// nothing of them from there; with follow = "A" the same mirror stands 1.5 m behind A, facing the
// camera, and shows their body.
TEST(RunScene, MirrorFollowKeepsTheMirrorBehindTheUser) {
    const fs::path dir = freshDir("mirror_follow");
    std::ofstream(dir / "aside.toml")
        << "version = 1\n[[device]]\nname = \"head\"\nkeys = [ { t = 0.0, position = [4, 1.6, 0] } ]\n"
           "[[device]]\nname = \"left_hand\"\nkeys = [ { t = 0.0, position = [3.8, 0.9, 0] } ]\n"
           "[[device]]\nname = \"right_hand\"\nkeys = [ { t = 0.0, position = [4.2, 0.9, 0] } ]\n";
    int body[2] = {0, 0};
    for (const bool follow : {false, true}) {
        SCOPED_TRACE(follow ? "follow" : "fixed");
        const fs::path exp = dir / (follow ? "follow.toml" : "fixed.toml");
        std::ofstream(exp)
            << "version = 1\n[poses]\nbody = \"humanoid\"\n"
               "[[converters]]\nname = \"track\"\ntype = \"ik\"\nuser = \"A\"\noutput = \"body\"\n"
               "[users.A]\nsource = \"headset\"\n[xr]\nfloor_space = \"stage\"\n"
               "[[avatars]]\npose = \"body\"\nviews = [\"mirror\"]\n"
               "[scene]\nfloor_grid = false\nspectator_position = [4, 1.5, 3]\nspectator_target = [4, 1.0, 0]\n"
               "[scene.mirror]\ncenter = [0, 1.2, -1.5]\nnormal = [0, 0, 1]\n"
            << (follow ? "follow = \"A\"\n" : "");
        const fs::path frames = dir / (follow ? "frames_follow" : "frames_fixed");
        const RunOutcome r = runBinary(
            "run '" + exp.string() + "' --headless --frames 11 --capture '" + frames.string() + "' --capture-every 10",
            dir / "aside.toml");
        ASSERT_EQ(r.exitCode, 0) << r.output;
        EXPECT_EQ(r.output.find("mirror: follows user A") != std::string::npos, follow) << r.output;
        auto spectator = render::readPng((frames / "frame_000010_spectator.png").string());
        ASSERT_TRUE(spectator) << r.output;
        body[follow ? 1 : 0] = saturatedPixels(spectator.value());
    }
    EXPECT_LT(body[0], 100) << "a mirror fixed at the origin should not show a user 4 m aside";
    EXPECT_GT(body[1], 400) << "the following mirror should show the user's body";
}

// A headset user placed 4 m along +X (position = [4, 0, 0]): the body moves there (the fixed
// spectator camera looking at x = 4 sees it only then) and the eyes move with it, so the eye
// images are the same as unplaced (no floor grid: nothing else in the scene to see).
TEST(RunScene, APlacedHeadsetUserMovesBodyAndEyesTogether) {
    const fs::path dir = freshDir("headset_placed");
    std::ofstream(dir / "still.toml")
        << "version = 1\n[[device]]\nname = \"head\"\nkeys = [ { t = 0.0, position = [0, 1.6, 0] } ]\n"
           "[[device]]\nname = \"left_hand\"\nkeys = [ { t = 0.0, position = [-0.3, 1.2, -0.4] } ]\n"
           "[[device]]\nname = \"right_hand\"\nkeys = [ { t = 0.0, position = [0.3, 1.2, -0.4] } ]\n";
    int body[2] = {0, 0};
    std::vector<render::RgbaImage> eyes[2];
    for (const bool placed : {false, true}) {
        SCOPED_TRACE(placed ? "placed" : "unplaced");
        const fs::path exp = dir / (placed ? "placed.toml" : "unplaced.toml");
        std::ofstream(exp)
            << "version = 1\n[poses]\nbody = \"humanoid\"\n"
               "[[converters]]\nname = \"track\"\ntype = \"ik\"\nuser = \"A\"\noutput = \"body\"\n"
               "[users.A]\nsource = \"headset\"\n"
            << (placed ? "position = [4, 0, 0]\n" : "")
            << "[xr]\nfloor_space = \"stage\"\n"
               "[scene]\nfloor_grid = false\nspectator_position = [4, 1.5, 3]\nspectator_target = [4, 1.0, 0]\n";
        const fs::path frames = dir / (placed ? "frames_placed" : "frames_unplaced");
        const RunOutcome r = runBinary(
            "run '" + exp.string() + "' --headless --frames 11 --capture '" + frames.string() + "' --capture-every 10",
            dir / "still.toml");
        ASSERT_EQ(r.exitCode, 0) << r.output;
        EXPECT_EQ(r.output.find("its floor space placed at x 4.000") != std::string::npos, placed) << r.output;
        auto spectator = render::readPng((frames / "frame_000010_spectator.png").string());
        ASSERT_TRUE(spectator) << r.output;
        body[placed ? 1 : 0] = saturatedPixels(spectator.value());
        for (const char* eye : {"left", "right"}) {
            auto image = render::readPng((frames / (std::string("frame_000010_") + eye + ".png")).string());
            ASSERT_TRUE(image) << r.output;
            eyes[placed ? 1 : 0].push_back(std::move(image.value()));
        }
    }
    EXPECT_LT(body[0], 100) << "the camera looks 4 m aside of the unplaced user";
    EXPECT_GT(body[1], 1000) << "the placed user's body is there";
    for (size_t e = 0; e < 2; ++e) {
        EXPECT_GT(saturatedPixels(eyes[0][e]), 500) << "the user sees their own body (eye " << e << ")";
        ASSERT_EQ(eyes[0][e].rgba.size(), eyes[1][e].rgba.size());
        size_t differing = 0;
        for (size_t i = 0; i < eyes[0][e].rgba.size(); ++i)
            differing += std::abs(int(eyes[0][e].rgba[i]) - int(eyes[1][e].rgba[i])) > 8;
        EXPECT_LT(differing, eyes[0][e].rgba.size() / 1000) << "eye " << e << ": the eyes did not move with the body";
    }
}
