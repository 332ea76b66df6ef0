// `posesynth run` end to end, as a lab runs it: the real binary, the Khronos loader, PoseSynth's
// simulated runtime (fixed-step, headless) and Vulkan on lavapipe with the validation layer. Each
// example experiment runs; the outcomes are checked in what the run wrote: captured PNG frames,
// the Pose recording (CSV) and the summary (JSON). Bad input: clear messages and exit codes.
#include "posesynth/app/pose_csv.hpp"
#include "posesynth/avatars/gltf.hpp"
#include "posesynth/avatars/procedural.hpp"
#include "posesynth/core/pose_layout.hpp"
#include "posesynth/core/math.hpp"
#include "posesynth/render/image_io.hpp"

#include "../support/child_process.hpp"
#include "../support/test_files.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace fs = std::filesystem;
using namespace posesynth;
using posesynth::test::readFile;

namespace {

const std::string kBinary = POSESYNTH_BINARY;
const std::string kExamples = std::string(POSESYNTH_SOURCE_DIR) + "/config/experiments/";

struct RunResult {
    int exitCode = -1;
    std::string output;  // stdout and stderr together
};

fs::path freshDir(const std::string& name) { return posesynth::test::freshDir(POSESYNTH_TEST_WORK_DIR, name); }

// Starts the binary with extra environment variables (they win over this process's); output goes to `log`.
pid_t spawn(const std::vector<std::string>& args, const std::map<std::string, std::string>& env, const fs::path& log) {
    std::vector<std::string> entries;
    for (const auto& [k, v] : env) entries.push_back(k + "=" + v);
    return posesynth::testing::spawnLogged(kBinary, args, log, entries);
}

int waitFor(pid_t pid, int timeoutSeconds) {
    return posesynth::testing::waitFor(pid, timeoutSeconds, 20);  // -2: hung
}

RunResult run(const std::vector<std::string>& args, const std::map<std::string, std::string>& env = {},
              int timeoutSeconds = 120) {
    const fs::path log = fs::path(POSESYNTH_TEST_WORK_DIR) / ("log_" + std::to_string(getpid()) + ".txt");
    fs::create_directories(log.parent_path());
    const pid_t pid = spawn(args, env, log);
    RunResult r;
    if (pid < 0) return r;
    r.exitCode = waitFor(pid, timeoutSeconds);
    r.output = readFile(log);
    return r;
}

nlohmann::json readJson(const fs::path& p) {
    std::ifstream in(p);
    return nlohmann::json::parse(in, nullptr, false);
}

// The Pose recording: rotation and world position of (frame, pose, joint).
struct Sample {
    core::Quat q;
    core::Vec3 p;
};
using Recording = std::map<std::tuple<int, std::string, std::string>, Sample>;

Recording readRecording(const fs::path& csv) {
    Recording out;
    std::ifstream in(csv);
    std::string line;
    std::getline(in, line);  // header
    while (std::getline(in, line)) {
        std::stringstream s(line);
        std::string field;
        std::vector<std::string> f;
        while (std::getline(s, field, ',')) f.push_back(field);
        if (f.size() != 11) continue;
        out[{std::stoi(f[0]), f[2], f[3]}] = {core::Quat(std::stof(f[4]), std::stof(f[5]), std::stof(f[6]), std::stof(f[7])),
                                              core::Vec3(std::stof(f[8]), std::stof(f[9]), std::stof(f[10]))};
    }
    return out;
}

// The standard headless run of an example: fixed-step simulated runtime, validation on.
std::vector<std::string> headlessArgs(const std::string& example, const fs::path& dir, int frames, int captureEvery) {
    return {"run",       kExamples + example,
            "--headless", "--frames",
            std::to_string(frames), "--capture",
            (dir / "frames").string(), "--capture-every",
            std::to_string(captureEvery), "--summary",
            (dir / "summary.json").string(), "--record",
            (dir / "poses.csv").string(), "--validation"};
}

void expectCleanRun(const RunResult& r, const fs::path& dir, int frames) {
    ASSERT_EQ(r.exitCode, 0) << r.output;
    const auto summary = readJson(dir / "summary.json");
    ASSERT_FALSE(summary.is_discarded()) << "no summary JSON\n" << r.output;
    EXPECT_EQ(summary["frames_submitted"], frames) << r.output;
    EXPECT_EQ(summary["validation_errors"], 0) << r.output;
    EXPECT_EQ(summary["exit_reason"], "frames");
    EXPECT_GT(summary["startup_to_first_frame_ms"].get<double>(), 0.0);
    EXPECT_GT(summary["stages"]["graph"]["samples"].get<int>(), 0);
    EXPECT_NE(r.output.find("summary: "), std::string::npos) << "the run must say where the summary is";
}

// Pixels of a capture whose colour is near `rgb` (the mannequin's flat group colours, lit).
struct Blob {
    int count = 0;
    int minY = 1 << 30;
    double meanX = 0.0;
};
Blob findColour(const render::RgbaImage& img, int x0, int x1, bool (*match)(const uint8_t*)) {
    Blob b;
    double sumX = 0.0;
    for (uint32_t y = 0; y < img.height; ++y)
        for (int x = x0; x < x1; ++x) {
            if (!match(img.pixel(uint32_t(x), y))) continue;
            ++b.count;
            b.minY = std::min(b.minY, int(y));
            sumX += x;
        }
    if (b.count) b.meanX = sumX / b.count;
    return b;
}
// Left Arm red, Right Arm blue (docs/avatars.md): strongly saturated, whatever the lighting.
bool isRed(const uint8_t* p) { return p[0] > 90 && p[0] > 2.2 * p[1] && p[0] > 2.2 * p[2]; }
bool isBlue(const uint8_t* p) { return p[2] > 90 && p[2] > 2.2 * p[0] && p[2] > 1.6 * p[1]; }

}  // namespace

TEST(RunE2E, DefaultExperimentFusesTwoUsersAtTheRatio) {
    const fs::path dir = freshDir("default");
    const RunResult r = run(headlessArgs("coembodiment_weighted.toml", dir, 120, 60));
    expectCleanRun(r, dir, 120);
    for (const char* what : {"left", "right", "spectator"}) {
        const fs::path png = dir / "frames" / (std::string("frame_000060_") + what + ".png");
        auto img = render::readPng(png.string());
        ASSERT_TRUE(img) << png << ": " << img.message() << "\n" << r.output;
        EXPECT_GE(img->width, 64u);
    }
    const Recording rec = readRecording(dir / "poses.csv");
    int checked = 0;
    for (int f = 10; f < 120; f += 10) {
        for (const char* joint : {"RightLowerArm", "LeftLowerArm", "Head"}) {
            const auto a = rec.find({f, "userA", joint}), b = rec.find({f, "userB", joint}), m = rec.find({f, "fused", joint});
            ASSERT_TRUE(a != rec.end() && b != rec.end() && m != rec.end()) << "frame " << f << " " << joint;
            const float ab = core::angleBetween(a->second.q, b->second.q);
            // The fused joint lies on the arc between the users' rotations, 30 % of the way from A.
            EXPECT_NEAR(core::angleBetween(a->second.q, m->second.q), 0.3f * ab, 2e-3f) << joint << " frame " << f;
            EXPECT_NEAR(core::angleBetween(m->second.q, b->second.q), 0.7f * ab, 2e-3f) << joint << " frame " << f;
            checked += ab > 0.1f;
        }
    }
    EXPECT_GT(checked, 5) << "the two users should disagree visibly";
}

TEST(RunE2E, MirroredSelfRaisesTheOtherArmInTheCapturedFrames) {
    const fs::path dir = freshDir("mirror");
    const RunResult r = run(headlessArgs("mirrored_self.toml", dir, 136, 135));
    expectCleanRun(r, dir, 136);
    // At t = 1.5 s (frame 135 at 90 Hz) the user raises the right arm (blue) 60 degrees above the
    // shoulder and keeps the left (red) lowered. The spectator looks from the side: the user
    // stands in the right half of the image, the reflection 3 m away in the left half. The
    // reflection's raised arm must be its LEFT arm.
    const fs::path png = dir / "frames" / "frame_000135_spectator.png";
    auto img = render::readPng(png.string());
    ASSERT_TRUE(img) << img.message();
    const int half = int(img->width / 2);
    const Blob userBlue = findColour(img.value(), half, int(img->width), isBlue);
    const Blob userRed = findColour(img.value(), half, int(img->width), isRed);
    const Blob mirrorBlue = findColour(img.value(), 0, half, isBlue);
    const Blob mirrorRed = findColour(img.value(), 0, half, isRed);
    ASSERT_GT(userBlue.count, 30);
    ASSERT_GT(userRed.count, 30);
    ASSERT_GT(mirrorBlue.count, 30);
    ASSERT_GT(mirrorRed.count, 30);
    // Image y grows downwards: a raised arm reaches higher (smaller y).
    EXPECT_LT(userBlue.minY + 20, userRed.minY) << "the user's right arm is the raised one";
    EXPECT_LT(mirrorRed.minY + 20, mirrorBlue.minY) << "the reflection raises its left arm";
    // Mirror symmetry: the raised arms reach the same height (same distance from the camera).
    EXPECT_NEAR(mirrorRed.minY, userBlue.minY, 12);
}

TEST(RunE2E, DelayedSelfLagsByTheConfiguredTime) {
    const fs::path dir = freshDir("delayed");
    const RunResult r = run(headlessArgs("delayed_self.toml", dir, 150, 75));
    expectCleanRun(r, dir, 150);
    const Recording rec = readRecording(dir / "poses.csv");
    // 500 ms at 90 Hz = 45 frames (the simulated runtime's fixed step is exactly 1/90 s).
    int moving = 0;
    for (int f = 60; f < 150; f += 5) {
        const auto delayed = rec.find({f, "delayed", "RightUpperArm"});
        const auto past = rec.find({f - 45, "user", "RightUpperArm"});
        const auto now = rec.find({f, "user", "RightUpperArm"});
        ASSERT_TRUE(delayed != rec.end() && past != rec.end() && now != rec.end()) << f;
        EXPECT_LT(core::angleBetween(delayed->second.q, past->second.q), 2e-3f) << "frame " << f;
        moving += core::angleBetween(now->second.q, past->second.q) > 0.1f;
    }
    EXPECT_GT(moving, 5) << "the arm must move, or the lag would not show";
}

TEST(RunE2E, EveryExampleRunsHeadlessWithoutValidationErrors) {
    int count = 0;
    for (const auto& e : fs::directory_iterator(kExamples)) {
        if (e.path().extension() != ".toml") continue;
        const std::string name = e.path().filename().string();
        SCOPED_TRACE(name);
        const fs::path dir = freshDir("example_" + e.path().stem().string());
        const RunResult r = run(headlessArgs(name, dir, 12, 10));
        expectCleanRun(r, dir, 12);
        // Something was drawn: the spectator capture holds saturated mannequin colours.
        auto img = render::readPng((dir / "frames" / "frame_000010_spectator.png").string());
        ASSERT_TRUE(img) << img.message() << "\n" << r.output;
        int coloured = 0;
        for (size_t i = 0; i + 3 < img->rgba.size(); i += 4) {
            const int mx = std::max({img->rgba[i], img->rgba[i + 1], img->rgba[i + 2]});
            const int mn = std::min({img->rgba[i], img->rgba[i + 1], img->rgba[i + 2]});
            coloured += mx - mn > 80;
        }
        EXPECT_GT(coloured, 500) << "no avatar visible in the spectator view";
        ++count;
    }
    EXPECT_GE(count, 9);
}

TEST(RunE2E, BadInputGivesClearMessagesAndExitCodes) {
    auto r = run({"run", "/nonexistent/experiment.toml", "--headless"});
    EXPECT_EQ(r.exitCode, 1) << r.output;
    EXPECT_NE(r.output.find("/nonexistent/experiment.toml"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("cannot open"), std::string::npos) << r.output;

    r = run({"run", kExamples + "mirrored_self.toml", "--runtime", "no-such-runtime", "--frames", "3"});
    EXPECT_EQ(r.exitCode, 2) << r.output;
    EXPECT_NE(r.output.find("no-such-runtime"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("posesynth runtimes"), std::string::npos) << r.output;

    r = run({"run", kExamples + "mirrored_self.toml", "--headless", "--frames", "3"}, {{"POSESYNTH_SIM_UNAVAILABLE", "1"}});
    EXPECT_EQ(r.exitCode, 1) << r.output;
    EXPECT_NE(r.output.find("posesynth_sim.json"), std::string::npos) << "the message names the runtime tried\n" << r.output;

    r = run({"run", kExamples + "mirrored_self.toml", "--headless", "--frames", "-3"});
    EXPECT_EQ(r.exitCode, 2) << r.output;
}

TEST(RunE2E, RuntimeLossMidRunRecoversAndFinishes) {
    const fs::path dir = freshDir("loss");
    const RunResult r = run(headlessArgs("delayed_self.toml", dir, 60, 30),
                            {{"POSESYNTH_SIM_INJECT", "loss_pending@20"}, {"POSESYNTH_SIM_RECOVER_MS", "200"}});
    ASSERT_EQ(r.exitCode, 0) << r.output;
    const auto summary = readJson(dir / "summary.json");
    EXPECT_EQ(summary["frames_submitted"], 60);
    EXPECT_GE(summary["runtime_recoveries"].get<int>(), 1) << r.output;
    EXPECT_NE(r.output.find("runtime lost"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("runtime back"), std::string::npos) << r.output;
}

TEST(RunE2E, InstanceLossOnTheStrictRuntimeRebuildsVulkanAndFramesContinue) {
    // Issue 20: the simulated runtime, like Monado, accepts from the new XrInstance only the Vulkan
    // instance and device that it made: the recovery rebuilds the renderer's device through it.
    // (The new instance would be lost again at its 40th frame; the run ends before.)
    const fs::path dir = freshDir("instance_loss_strict");
    const RunResult r = run(headlessArgs("delayed_self.toml", dir, 60, 30),
                            {{"POSESYNTH_SIM_INJECT", "instance_loss@40"}, {"POSESYNTH_SIM_RECOVER_MS", "200"}});
    ASSERT_EQ(r.exitCode, 0) << r.output;
    const auto summary = readJson(dir / "summary.json");
    EXPECT_EQ(summary["runtime_recoveries"], 1) << r.output;
    EXPECT_EQ(summary["frames_submitted"], 60) << "frames continue after the recovery\n" << r.output;
    EXPECT_NE(r.output.find("runtime back"), std::string::npos) << r.output;
}

TEST(RunE2E, InterruptWritesCapturesAndSummarySoFar) {
    // A runtime that vanishes for good at frame 15, then Ctrl-C: a clean exit with what was done.
    const fs::path dir = freshDir("interrupt");
    const fs::path log = dir / "log.txt";
    const pid_t pid = spawn({"run", kExamples + "mirrored_self.toml", "--headless", "--capture", (dir / "frames").string(),
                             "--capture-every", "5", "--summary", (dir / "summary.json").string()},
                            {{"POSESYNTH_SIM_INJECT", "instance_loss@15"}, {"POSESYNTH_SIM_RECOVER_MS", "600000"}}, log);
    ASSERT_GT(pid, 0);
    // Wait until the loss is reported, then interrupt.
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (readFile(log).find("runtime lost") == std::string::npos && std::chrono::steady_clock::now() < deadline)
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    kill(pid, SIGINT);
    const int rc = waitFor(pid, 30);
    const std::string out = readFile(log);
    ASSERT_EQ(rc, 0) << out;
    const auto summary = readJson(dir / "summary.json");
    ASSERT_FALSE(summary.is_discarded()) << out;
    EXPECT_EQ(summary["exit_reason"], "interrupted") << out;
    EXPECT_GE(summary["frames_submitted"].get<int>(), 10) << out;
    EXPECT_LE(summary["frames_submitted"].get<int>(), 15) << out;
    int pngs = 0;
    for (const auto& e : fs::directory_iterator(dir / "frames")) pngs += e.path().extension() == ".png";
    EXPECT_GE(pngs, 3) << out;
}

TEST(RunE2E, CalibrateGestureMeasuresTheTPose) {
    // A participant in a T-pose presses the primary button on both controllers at t = 0.5 s:
    // the ik converter measures eye height and grip span from that frame.
    const fs::path dir = freshDir("calibrate");
    const fs::path motion = dir / "tpose.toml";
    std::ofstream(motion) << R"(version = 1
[[device]]
name = "head"
keys = [ { t = 0.0, position = [0, 1.70, 0] } ]
[[device]]
name = "left_hand"
keys = [ { t = 0.0, position = [-0.80, 1.45, 0] } ]
[[device]]
name = "right_hand"
keys = [ { t = 0.0, position = [0.80, 1.45, 0] } ]
[[input]]
name = "left_hand"
keys = [ { t = 0.0, a = false, x = false }, { t = 0.5, a = true, x = true } ]
[[input]]
name = "right_hand"
keys = [ { t = 0.0, a = false }, { t = 0.5, a = true } ]
)";
    const RunResult r = run({"run", kExamples + "tracked_mirror.toml", "--headless", "--frames", "90"},
                            {{"POSESYNTH_SIM_MOTION", motion.string()}});
    ASSERT_EQ(r.exitCode, 0) << r.output;
    const auto at = r.output.find("calibrate: trackA measured eye height ");
    ASSERT_NE(at, std::string::npos) << r.output;
    EXPECT_EQ(r.output.find("calibrate:", at + 1), std::string::npos) << "the gesture fires once\n" << r.output;
    std::istringstream line(r.output.substr(at + std::string("calibrate: trackA measured eye height ").size()));
    double eye = 0.0, span = 0.0;
    std::string m, grip, spanWord;
    line >> eye >> m >> grip >> spanWord >> span;
    EXPECT_NEAR(eye, 1.70, 0.02) << r.output;
    EXPECT_NEAR(span, 1.60, 0.05) << r.output;
}

TEST(RunE2E, AnUnloadableAvatarModelFallsBackToTheMannequin) {
    // A truncated .glb: the run says what is wrong with which file, draws the mannequin instead
    // and completes.
    const fs::path dir = freshDir("bad_model");
    std::ofstream(dir / "broken.glb", std::ios::binary) << "glTF\x02\x00\x00\x00truncated";
    std::ofstream(dir / "exp.toml") << R"(version = 1
[poses]
user = "humanoid"
[[converters]]
name = "motion"
type = "keyframes"
output = "user"
keys = [ { t = 0.0, joints = { RightUpperArm = [0, 0, -60] } } ]
[[avatars]]
pose = "user"
model = "broken.glb"
)";
    const RunResult r = run({"run", (dir / "exp.toml").string(), "--headless", "--frames", "11", "--capture",
                             (dir / "frames").string(), "--capture-every", "10", "--summary", (dir / "summary.json").string()});
    ASSERT_EQ(r.exitCode, 0) << r.output;
    EXPECT_NE(r.output.find((dir / "broken.glb").string()), std::string::npos) << "the message names the file\n" << r.output;
    EXPECT_NE(r.output.find("falls back to the mannequin"), std::string::npos) << r.output;
    auto img = render::readPng((dir / "frames" / "frame_000010_spectator.png").string());
    ASSERT_TRUE(img) << img.message() << "\n" << r.output;
    const Blob blue = findColour(img.value(), 0, int(img->width), isBlue);
    EXPECT_GT(blue.count, 30) << "the mannequin's right arm (blue) is drawn";
}

TEST(RunE2E, ModelWarningsArePrintedByTheRunAndTheModelIsStillUsed) {
    // A model whose one texture is not a PNG: `run` (not only `validate`) says so, naming the
    // Pose and the image, and draws the model without that texture rather than the mannequin.
    const fs::path dir = freshDir("model_warnings");
    avatars::WriteOptions text;
    text.binary = false;
    ASSERT_TRUE(avatars::writeGltf(avatars::makeMannequin(core::humanoidLayout()), dir / "plain.gltf", text));
    nlohmann::json j = nlohmann::json::parse(readFile(dir / "plain.gltf"));
    j["images"] = nlohmann::json::array({{{"uri", "skin.png"}}});
    j["textures"] = nlohmann::json::array({{{"source", 0}}});
    for (auto& m : j["materials"]) m["pbrMetallicRoughness"]["baseColorTexture"] = {{"index", 0}};
    std::ofstream(dir / "textured.gltf") << j.dump();
    std::ofstream(dir / "skin.png") << "these bytes are not a PNG";
    std::ofstream(dir / "exp.toml") << "version = 1\n[poses]\nuser = \"humanoid\"\n[[avatars]]\npose = \"user\"\n"
                                       "model = \"textured.gltf\"\n";
    const RunResult r = run({"run", (dir / "exp.toml").string(), "--headless", "--frames", "3"});
    ASSERT_EQ(r.exitCode, 0) << r.output;
    EXPECT_NE(r.output.find("warning: avatar of Pose 'user': "), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("'skin.png'): not a decodable PNG or JPEG"), std::string::npos) << r.output;
    EXPECT_EQ(r.output.find("falls back to the mannequin"), std::string::npos) << r.output;
}

TEST(RunE2E, RunsCleanUnderTheOpenXrAndVulkanValidationLayers) {
    // The whole xr path (instance, actions, spaces, swapchains, frames, exit) under Khronos's
    // OpenXR core validation layer and the Vulkan validation layer: no message from either.
    bool haveLayer = false;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator("/usr/share/openxr/1/api_layers/explicit.d", ec))
        haveLayer |= e.path().filename().string().find("core_validation") != std::string::npos;
    if (!haveLayer) GTEST_SKIP() << "openxr-layer-corevalidation is not installed (scripts/setup.sh installs it)";
    const fs::path dir = freshDir("validation");
    const RunResult r = run(headlessArgs("tracked_mirror.toml", dir, 40, 20),
                            {{"XR_ENABLE_API_LAYERS", "XR_APILAYER_LUNARG_core_validation"}});
    expectCleanRun(r, dir, 40);
    EXPECT_NE(r.output.find("Core Validation"), std::string::npos) << "the layer did not load\n" << r.output;
    EXPECT_EQ(r.output.find("VALID_"), std::string::npos) << r.output;
}

namespace {
// The Head group's colour (magenta): red and blue high and about equal (the violet of the right
// leg has much less red), green low.
bool isMagenta(const uint8_t* p) {
    return p[0] > 90 && p[2] > 90 && p[1] * 2 < std::min(p[0], p[2]) && std::abs(int(p[0]) - int(p[2])) * 4 < std::max(p[0], p[2]);
}
}  // namespace

TEST(RunE2E, FirstPersonAvatarHidesItsHeadInTheEyesOnly) {
    // The headset looks at the avatar's face from 1.2 m: with first_person the eyes do not see
    // that avatar's head (it would fill the view of the user inside it), the spectator still does.
    const fs::path dir = freshDir("first_person");
    std::ofstream(dir / "look.toml") << R"(version = 1
[[device]]
name = "head"
keys = [ { t = 0.0, position = [0, 1.5, 1.2] } ]
)";
    int eyeHeadPixels[2] = {0, 0};  // plain, first person
    for (const bool firstPerson : {false, true}) {
        SCOPED_TRACE(firstPerson ? "first_person = true" : "first_person = false");
        const fs::path exp = dir / (firstPerson ? "fp.toml" : "plain.toml");
        std::ofstream(exp) << "version = 1\n[poses]\nbody = \"humanoid\"\n"
                              "[[converters]]\nname = \"still\"\ntype = \"keyframes\"\noutput = \"body\"\n"
                              "keys = [ { t = 0.0, joints = { Head = [0, 0, 0] } } ]\n"
                              "[[avatars]]\npose = \"body\"\nfirst_person = "
                           << (firstPerson ? "true" : "false")
                           << "\n[xr]\nfloor_space = \"stage\"\n[scene]\nspectator_position = [0, 1.5, 3]\n"
                              "spectator_target = [0, 1.2, 0]\n";
        const fs::path frames = dir / (firstPerson ? "frames_fp" : "frames_plain");
        const RunResult r = run({"run", exp.string(), "--headless", "--frames", "11", "--capture", frames.string(),
                                 "--capture-every", "10", "--validation"},
                                {{"POSESYNTH_SIM_MOTION", (dir / "look.toml").string()}});
        ASSERT_EQ(r.exitCode, 0) << r.output;
        auto eye = render::readPng((frames / "frame_000010_left.png").string());
        auto spectator = render::readPng((frames / "frame_000010_spectator.png").string());
        ASSERT_TRUE(eye && spectator) << r.output;
        const int eyeHead = findColour(eye.value(), 0, int(eye->width), isMagenta).count;
        const int spectatorHead = findColour(spectator.value(), 0, int(spectator->width), isMagenta).count;
        EXPECT_GT(spectatorHead, 50);
        eyeHeadPixels[firstPerson ? 1 : 0] = eyeHead;
        // The rest of the body stays in the eyes either way (the chest is Spine yellow).
        const int eyeBody = findColour(eye.value(), 0, int(eye->width), [](const uint8_t* p) {
                                return p[0] > 90 && p[1] > 90 && p[2] * 2 < std::min(p[0], p[1]);
                            }).count;
        EXPECT_GT(eyeBody, 1000);
    }
    // Without first_person the face fills much of the eye view; with it only the neck (also in
    // the Head group's colour, and not below the head joint) is left.
    EXPECT_GT(eyeHeadPixels[0], 2000);
    EXPECT_LT(eyeHeadPixels[1], eyeHeadPixels[0] / 4);
}

// ---- issue 12: lost runtimes, failed writes, SIGKILL --------------------------------------

TEST(RunE2E, ARuntimeThatStaysDownIsGivenUpAfterTheTimeoutWithTheSummaryWritten) {
    // instance_loss@0: every new instance is lost at its first xrWaitFrame, so recovery succeeds
    // over and over without a single frame. This used to retry for ever.
    const fs::path dir = freshDir("runtime_timeout");
    const auto start = std::chrono::steady_clock::now();
    const RunResult r = run({"run", kExamples + "mirrored_self.toml", "--headless", "--frames", "60", "--summary",
                             (dir / "summary.json").string(), "--runtime-timeout", "3"},
                            {{"POSESYNTH_SIM_INJECT", "instance_loss@0"}, {"POSESYNTH_SIM_RECOVER_MS", "100"}}, 60);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    EXPECT_EQ(r.exitCode, 1) << r.output;
    EXPECT_LT(seconds, 40.0) << r.output;
    EXPECT_NE(r.output.find("giving up (--runtime-timeout 3)"), std::string::npos) << r.output;
    const auto summary = readJson(dir / "summary.json");
    ASSERT_FALSE(summary.is_discarded()) << r.output;
    EXPECT_EQ(summary["exit_reason"], "error: runtime lost");
    EXPECT_EQ(summary["frames_submitted"], 0);
}

TEST(RunE2E, OutputsThatCannotBeWrittenFailTheRun) {
    const fs::path dir = freshDir("outputs");
    // Checked before the session starts: a directory, a place that cannot be created, a full disk.
    auto r = run({"run", kExamples + "mirrored_self.toml", "--headless", "--frames", "3", "--summary", dir.string()});
    EXPECT_EQ(r.exitCode, 1) << r.output;
    EXPECT_NE(r.output.find("--summary: " + dir.string() + " is a directory"), std::string::npos) << r.output;
    EXPECT_EQ(r.output.find("OpenXR session"), std::string::npos) << "no session for a run that cannot save\n" << r.output;
    r = run({"run", kExamples + "mirrored_self.toml", "--headless", "--frames", "3", "--capture", "/proc/posesynth/frames"});
    EXPECT_EQ(r.exitCode, 1) << r.output;
    EXPECT_NE(r.output.find("--capture: cannot create /proc/posesynth/frames"), std::string::npos) << r.output;
    if (!fs::exists("/dev/full")) GTEST_SKIP() << "no /dev/full";
    // --record names a recording folder unless it ends in .csv: a device is no folder.
    r = run({"run", kExamples + "mirrored_self.toml", "--headless", "--frames", "3", "--record", "/dev/full"});
    EXPECT_EQ(r.exitCode, 1) << r.output;
    EXPECT_NE(r.output.find("--record: cannot create /dev/full"), std::string::npos) << r.output;
    EXPECT_EQ(r.output.find("OpenXR session"), std::string::npos) << r.output;
    // Found only at the end: the summary onto a full disk. The run says so and exits 1.
    r = run({"run", kExamples + "mirrored_self.toml", "--headless", "--frames", "3", "--summary", "/dev/full"});
    EXPECT_EQ(r.exitCode, 1) << r.output;
    EXPECT_NE(r.output.find("output(s) not written completely"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("--summary: /dev/full: write failed: No space left on device"), std::string::npos) << r.output;
    // A capture that fills the disk mid-run: the PNG for one frame is /dev/full. The others are
    // written, the run says which failed and why, and exits 1.
    const fs::path frames = dir / "frames";
    fs::create_directories(frames);
    fs::create_symlink("/dev/full", frames / "frame_000002_spectator.png");
    r = run({"run", kExamples + "mirrored_self.toml", "--headless", "--frames", "3", "--capture-every", "1", "--capture",
             frames.string()});
    EXPECT_EQ(r.exitCode, 1) << r.output;
    EXPECT_NE(r.output.find("frame_000002_spectator.png: write failed: Write Error (No space left on device)"),
              std::string::npos)
        << r.output;
    EXPECT_NE(r.output.find("--capture: 1 PNG file(s) could not be written"), std::string::npos) << r.output;
    EXPECT_TRUE(fs::exists(frames / "frame_000003_spectator.png")) << "the captures after the failed one go on";
}

TEST(RunE2E, SigkillMidRunLeavesWholeFramesAndTheLog) {
    const fs::path dir = freshDir("sigkill");
    const fs::path log = dir / "log.txt";
    const fs::path csv = dir / "poses.csv";
    const pid_t pid = spawn({"run", kExamples + "mirrored_self.toml", "--headless", "--seconds", "100000", "--record",
                             csv.string()},
                            {}, log);
    ASSERT_GT(pid, 0);
    // Run for a while (frames are flushed at least every second), then kill without warning.
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (readFile(log).find("OpenXR session:") == std::string::npos && std::chrono::steady_clock::now() < deadline)
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    std::this_thread::sleep_for(std::chrono::milliseconds(2500));
    kill(pid, SIGKILL);
    int status = 0;
    waitpid(pid, &status, 0);
    ASSERT_TRUE(WIFSIGNALED(status));
    // The log is line-buffered even into a file: what was printed before the kill is there.
    const std::string out = readFile(log);
    EXPECT_NE(out.find("runtime: sim"), std::string::npos) << out;
    EXPECT_NE(out.find("OpenXR session:"), std::string::npos) << out;
    // The recording ends at a frame boundary: no torn row, every frame with all its rows.
    const auto table = app::readCsv(csv.string());
    ASSERT_TRUE(table.isOk()) << table.message();
    EXPECT_EQ(table->tornRows, 0u);
    ASSERT_GT(table->rows.size(), 0u) << "at least a second's frames reached the file";
    std::map<std::string, size_t> rowsPerFrame;
    for (const auto& row : table->rows) ++rowsPerFrame[row[0]];
    const size_t first = rowsPerFrame.begin()->second;
    for (const auto& [frame, rows] : rowsPerFrame) EXPECT_EQ(rows, first) << "frame " << frame;
}

// ---- runtime portability ----------------------------------------------------------------------

namespace {

// A body standing at the origin (keyframes, no tracking), and a headset looking at its face
// from 1.2 m (the first-person test's set-up), so that both eye and spectator captures see it.
void writeStillBody(const fs::path& exp, const std::string& avatarExtra) {
    std::ofstream(exp) << "version = 1\n[poses]\nbody = \"humanoid\"\n"
                          "[[converters]]\nname = \"still\"\ntype = \"keyframes\"\noutput = \"body\"\n"
                          "keys = [ { t = 0.0, joints = { Head = [0, 0, 0] } } ]\n"
                          "[[avatars]]\npose = \"body\"\n"
                       << avatarExtra
                       << "\n[xr]\nfloor_space = \"stage\"\n[scene]\nspectator_position = [0, 1.5, 3]\n"
                          "spectator_target = [0, 1.2, 0]\n";
}

void writeLookMotion(const fs::path& file) {
    std::ofstream(file) << "version = 1\n[[device]]\nname = \"head\"\nkeys = [ { t = 0.0, position = [0, 1.5, 1.2] } ]\n";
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

size_t count(const std::string& text, const std::string& needle) {
    size_t n = 0;
    for (size_t at = text.find(needle); at != std::string::npos; at = text.find(needle, at + 1)) ++n;
    return n;
}

}  // namespace

TEST(RunE2E, AvatarViewsChooseTheCapturesThatShowIt) {
    const fs::path dir = freshDir("views");
    writeLookMotion(dir / "look.toml");
    struct Case {
        const char* views;
        bool inEyes, inSpectator;
    };
    for (const Case c : {Case{"views = [\"spectator\"]", false, true}, Case{"views = [\"eyes\"]", true, false},
                         Case{"", true, true}}) {
        SCOPED_TRACE(c.views);
        const std::string tag = std::to_string(int(c.inEyes)) + std::to_string(int(c.inSpectator));
        const fs::path exp = dir / ("views_" + tag + ".toml");
        writeStillBody(exp, c.views);
        const fs::path frames = dir / ("frames_" + tag);
        const RunResult r = run({"run", exp.string(), "--headless", "--frames", "11", "--capture", frames.string(),
                                 "--capture-every", "10", "--validation"},
                                {{"POSESYNTH_SIM_MOTION", (dir / "look.toml").string()}});
        ASSERT_EQ(r.exitCode, 0) << r.output;
        for (const char* eyeName : {"left", "right"}) {
            auto eye = render::readPng((frames / (std::string("frame_000010_") + eyeName + ".png")).string());
            ASSERT_TRUE(eye) << r.output;
            if (c.inEyes) {
                EXPECT_GT(saturatedPixels(eye.value()), 2000) << eyeName;
            } else {
                EXPECT_EQ(saturatedPixels(eye.value()), 0) << eyeName << ": the avatar must not be in the eyes";
            }
        }
        auto spectator = render::readPng((frames / "frame_000010_spectator.png").string());
        ASSERT_TRUE(spectator) << r.output;
        if (c.inSpectator) {
            EXPECT_GT(saturatedPixels(spectator.value()), 500);
        } else {
            EXPECT_EQ(saturatedPixels(spectator.value()), 0) << "the avatar must not be in the spectator view";
        }
    }
}

TEST(RunE2E, DefaultExperimentKeepsTheGhostsOutOfTheEyes) {
    // coembodiment_weighted.toml: the users' ghosts are for the experimenter (views = ["spectator"]),
    // so the eye images hold only the fused body; the spectator shows the ghosts too.
    const fs::path dir = freshDir("default_views");
    const RunResult r = run(headlessArgs("coembodiment_weighted.toml", dir, 31, 30));
    expectCleanRun(r, dir, 31);
    auto spectator = render::readPng((dir / "frames" / "frame_000030_spectator.png").string());
    ASSERT_TRUE(spectator) << r.output;
    // Without the ghosts (visible = false everywhere), for comparison.
    const fs::path plain = dir / "no_ghosts.toml";
    {
        std::ifstream in(kExamples + "coembodiment_weighted.toml");
        std::stringstream text;
        text << in.rdbuf();
        std::string s = text.str();
        for (size_t at = s.find("views = [\"spectator\"]"); at != std::string::npos; at = s.find("views = [\"spectator\"]", at))
            s.replace(at, 21, "visible = false");
        std::ofstream(plain) << s;
    }
    const fs::path dirPlain = freshDir("default_views_plain");
    std::vector<std::string> args = headlessArgs("coembodiment_weighted.toml", dirPlain, 31, 30);
    args[1] = plain.string();
    const RunResult rp = run(args);
    expectCleanRun(rp, dirPlain, 31);
    for (const char* eyeName : {"left", "right"}) {
        auto withGhosts = render::readPng((dir / "frames" / (std::string("frame_000030_") + eyeName + ".png")).string());
        auto without = render::readPng((dirPlain / "frames" / (std::string("frame_000030_") + eyeName + ".png")).string());
        ASSERT_TRUE(withGhosts && without);
        EXPECT_EQ(withGhosts->rgba, without->rgba) << eyeName << ": the ghosts show in the eyes";
    }
    auto spectatorPlain = render::readPng((dirPlain / "frames" / "frame_000030_spectator.png").string());
    ASSERT_TRUE(spectatorPlain);
    EXPECT_NE(spectator->rgba, spectatorPlain->rgba) << "the ghosts are missing from the spectator view";
}

TEST(RunE2E, SpectatorFollowKeepsAUserWhoStandsElsewhereInView) {
    // User A stands 4 m to the side of the origin: the fixed camera (looking at the origin) misses
    // them; with spectator_follow = "A" the same offsets are kept from A's floor point.
    const fs::path dir = freshDir("follow");
    std::ofstream(dir / "aside.toml") << "version = 1\n[[device]]\nname = \"head\"\nkeys = [ { t = 0.0, position = [4, 1.6, 0] } ]\n"
                                         "[[device]]\nname = \"left_hand\"\nkeys = [ { t = 0.0, position = [3.8, 0.9, 0] } ]\n"
                                         "[[device]]\nname = \"right_hand\"\nkeys = [ { t = 0.0, position = [4.2, 0.9, 0] } ]\n";
    int body[2] = {0, 0};
    for (const bool follow : {false, true}) {
        SCOPED_TRACE(follow ? "follow" : "fixed");
        const fs::path exp = dir / (follow ? "follow.toml" : "fixed.toml");
        std::ofstream(exp) << "version = 1\n[poses]\nbody = \"humanoid\"\n"
                              "[[converters]]\nname = \"track\"\ntype = \"ik\"\nuser = \"A\"\noutput = \"body\"\n"
                              "[users.A]\nsource = \"headset\"\n[xr]\nfloor_space = \"stage\"\n"
                              "[scene]\nspectator_position = [0, 1.5, 3]\nspectator_target = [0, 1.0, 0]\n"
                           << (follow ? "spectator_follow = \"A\"\n" : "");
        const fs::path frames = dir / (follow ? "frames_follow" : "frames_fixed");
        const RunResult r = run({"run", exp.string(), "--headless", "--frames", "11", "--capture", frames.string(),
                                 "--capture-every", "10", "--validation"},
                                {{"POSESYNTH_SIM_MOTION", (dir / "aside.toml").string()}});
        ASSERT_EQ(r.exitCode, 0) << r.output;
        if (follow) {
            EXPECT_NE(r.output.find("spectator: follows user A"), std::string::npos) << r.output;
        }
        auto spectator = render::readPng((frames / "frame_000010_spectator.png").string());
        ASSERT_TRUE(spectator) << r.output;
        body[follow ? 1 : 0] = saturatedPixels(spectator.value());
    }
    EXPECT_LT(body[0], 100) << "the fixed camera should miss a user 4 m aside";
    EXPECT_GT(body[1], 2000) << "the following camera should have the user in view";
}

TEST(RunE2E, PoseToDisplayIsMeasuredThroughTheTimespecConversionOnAnOffsetClock) {
    const fs::path dir = freshDir("p2d_offset");
    // XrTime counts from instance start plus 10^8 s (monado-service adds its own offset): taken
    // for CLOCK_MONOTONIC it would be off by about three years.
    const RunResult r = run({"run", kExamples + "tracked_mirror.toml", "--headless", "--realtime", "--frames", "60",
                             "--summary", (dir / "summary.json").string()},
                            {{"POSESYNTH_SIM_CLOCK", "offset"}, {"POSESYNTH_SIM_CLOCK_OFFSET_MS", "100000000000"}});
    ASSERT_EQ(r.exitCode, 0) << r.output;
    const auto s = readJson(dir / "summary.json");
    ASSERT_FALSE(s.is_discarded()) << r.output;
    const auto& p2d = s["stages"]["pose_to_display"];
    EXPECT_EQ(p2d["measured"], true) << p2d.dump();
    // Frames whose display time passed before the sampling (a loaded machine) are counted apart.
    EXPECT_GE(p2d["samples"].get<int>(), 20) << p2d.dump();
    // The paced sim shows a frame at most two periods (11.1 ms) after the bind sampling; an
    // unconverted offset clock would be off by years.
    EXPECT_GT(p2d["median_ms"].get<double>(), 0.0) << p2d.dump();
    EXPECT_LT(p2d["max_ms"].get<double>(), 100.0) << p2d.dump();
}

TEST(RunE2E, PoseToDisplayIsReportedUnmeasuredWithTheReason) {
    const fs::path dir = freshDir("p2d_missing");
    // No XR_KHR_convert_timespec_time: the runtime's XrTime cannot be placed on the host clock.
    RunResult r = run({"run", kExamples + "tracked_mirror.toml", "--headless", "--realtime", "--frames", "10",
                       "--summary", (dir / "summary.json").string()},
                      {{"POSESYNTH_SIM_CLOCK", "offset"}, {"POSESYNTH_SIM_HIDE_EXTENSIONS", "XR_KHR_convert_timespec_time"}});
    ASSERT_EQ(r.exitCode, 0) << r.output;
    auto s = readJson(dir / "summary.json");
    auto p2d = s["stages"]["pose_to_display"];
    EXPECT_EQ(p2d["measured"], false) << p2d.dump();
    EXPECT_EQ(p2d["samples"], 0);
    EXPECT_NE(p2d["unmeasured_reason"].get<std::string>().find("XR_KHR_convert_timespec_time"), std::string::npos) << p2d.dump();
    EXPECT_NE(r.output.find("pose_to_display  not measured: the runtime does not offer XR_KHR_convert_timespec_time"),
              std::string::npos)
        << r.output;
    EXPECT_EQ(count(r.output, "note: pose_to_display cannot be measured"), 1u) << r.output;

    // Fixed step (plain --headless): simulated time is not real time.
    r = run({"run", kExamples + "tracked_mirror.toml", "--headless", "--frames", "10", "--summary", (dir / "fixed.json").string()});
    ASSERT_EQ(r.exitCode, 0) << r.output;
    s = readJson(dir / "fixed.json");
    p2d = s["stages"]["pose_to_display"];
    EXPECT_EQ(p2d["measured"], false) << p2d.dump();
    EXPECT_NE(p2d["unmeasured_reason"].get<std::string>().find("fixed steps"), std::string::npos) << p2d.dump();
}

TEST(RunE2E, MissingExtensionsAreSaidOnceAtStart) {
    const fs::path dir = freshDir("missing_ext");
    const RunResult r = run({"run", kExamples + "tracked_mirror.toml", "--headless", "--frames", "5"},
                            {{"POSESYNTH_SIM_HIDE_EXTENSIONS", "XR_HTCX_vive_tracker_interaction,XR_EXT_hand_tracking"}});
    ASSERT_EQ(r.exitCode, 0) << r.output;
    EXPECT_EQ(count(r.output, "does not offer XR_HTCX_vive_tracker_interaction"), 1u) << r.output;
    EXPECT_EQ(count(r.output, "does not offer XR_EXT_hand_tracking"), 1u) << r.output;
    // With everything offered nothing is said.
    const RunResult full = run({"run", kExamples + "tracked_mirror.toml", "--headless", "--frames", "5"});
    ASSERT_EQ(full.exitCode, 0) << full.output;
    EXPECT_EQ(count(full.output, "note: "), 0u) << full.output;
}

namespace {

// A copy of the simulated runtime's manifest under another name (an absolute library path), so
// that the app treats it as a third-party runtime.
fs::path otherRuntimeManifest(const fs::path& dir, const std::string& name) {
    const fs::path sim = fs::path(kBinary).parent_path().parent_path() / "xr/sim/posesynth_sim.json";
    const fs::path library = fs::canonical(sim.parent_path() / "libposesynth_xr_sim.so");
    const fs::path manifest = dir / "other_runtime.json";
    std::ofstream(manifest) << "{\n  \"file_format_version\": \"1.0.0\",\n  \"runtime\": {\n    \"name\": \"" << name
                            << "\",\n    \"library_path\": \"" << library.string() << "\"\n  }\n}\n";
    return manifest;
}

}  // namespace

TEST(RunE2E, HeadlessWithAnotherRuntimeSaysItIsAnOrdinarySession) {
    const fs::path dir = freshDir("headless_other");
    const fs::path manifest = otherRuntimeManifest(dir, "Other Runtime");
    const RunResult r = run({"run", kExamples + "tracked_mirror.toml", "--headless", "--runtime", manifest.string(), "--frames",
                             "5", "--summary", (dir / "summary.json").string()});
    ASSERT_EQ(r.exitCode, 0) << r.output;
    EXPECT_NE(r.output.find("note: --headless with runtime 'Other Runtime'"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("ordinary real-time session"), std::string::npos) << r.output;
    // Real time indeed: the display times are on the host clock, so pose-to-display is measured.
    const auto s = readJson(dir / "summary.json");
    EXPECT_EQ(s["runtime"], "Other Runtime");
    EXPECT_EQ(s["stages"]["pose_to_display"]["measured"], true) << s.dump(2);
}

TEST(RunE2E, ActiveRuntimeIsNamedAsTheRuntimeListNamesIt) {
    // active_runtime.json (a copy of a manifest with runtime.name) in the user's config folder,
    // no XR_RUNTIME_JSON: the run prints and records the runtime's name, as `posesynth runtimes` does.
    const fs::path dir = freshDir("active_name");
    const fs::path config = dir / "config";
    fs::create_directories(config / "openxr/1");
    fs::copy_file(otherRuntimeManifest(dir, "Lab Runtime"), config / "openxr/1/active_runtime.json");
    const std::map<std::string, std::string> env{{"XR_RUNTIME_JSON", ""}, {"XDG_CONFIG_HOME", config.string()}};
    const RunResult r = run({"run", kExamples + "tracked_mirror.toml", "--frames", "3", "--summary", (dir / "summary.json").string()},
                            env);
    ASSERT_EQ(r.exitCode, 0) << r.output;
    EXPECT_NE(r.output.find("runtime: Lab Runtime ("), std::string::npos) << r.output;
    EXPECT_EQ(readJson(dir / "summary.json")["runtime"], "Lab Runtime");
    const RunResult list = run({"runtimes"}, env);
    EXPECT_NE(list.output.find("* Lab Runtime"), std::string::npos) << list.output;
}
