// `posesynth run` recovering from a lost runtime whose new instance counts XrTime from another
// epoch, as Monado does when its service is restarted (its XrTime counts from the service's
// start). The simulated runtime's offset clock (POSESYNTH_SIM_CLOCK=offset) restarts at the same
// offset with every instance, so without the fix the experiment time of the frames after the
// recovery starts again near 0. Checked in the session recording's frames.csv.
#include "../support/child_process.hpp"
#include "../support/test_files.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;

using posesynth::test::readFile;

namespace {

const std::string kExamples = std::string(POSESYNTH_SOURCE_DIR) + "/config/experiments/";

struct Outcome {
    int exitCode = -1;
    std::string output;
    nlohmann::json summary;
    std::vector<std::pair<int, double>> frames;  // frames.csv: frame, time_s
};

// A headless run of delayed_self.toml for `frames` frames, recorded, with the simulated runtime's
// offset clock and an instance loss at the 40th xrWaitFrame.
Outcome runWithLoss(const std::string& name, int frames, bool realtime) {
    const fs::path dir = fs::path(POSESYNTH_TEST_WORK_DIR) / name;
    fs::remove_all(dir);
    fs::create_directories(dir);
    std::vector<std::string> args{"run",
                                  kExamples + "delayed_self.toml",
                                  "--headless",
                                  "--frames",
                                  std::to_string(frames),
                                  "--summary",
                                  (dir / "summary.json").string(),
                                  "--record",
                                  (dir / "rec").string()};
    if (realtime) args.push_back("--realtime");
    const std::vector<std::string> env{"POSESYNTH_SIM_CLOCK=offset", "POSESYNTH_SIM_CLOCK_OFFSET_MS=5000",
                                       "POSESYNTH_SIM_INJECT=instance_loss@40", "POSESYNTH_SIM_RECOVER_MS=200"};
    const fs::path log = dir / "log.txt";
    Outcome o;
    const pid_t pid = posesynth::testing::spawnLogged(POSESYNTH_BINARY, args, log, env);
    if (pid < 0) return o;
    o.exitCode = posesynth::testing::waitFor(pid, 120, 20);
    o.output = readFile(log);
    std::ifstream sin(dir / "summary.json");
    o.summary = nlohmann::json::parse(sin, nullptr, false);
    std::ifstream in(dir / "rec" / "frames.csv");
    std::string line;
    std::getline(in, line);  // header
    while (std::getline(in, line)) {
        std::stringstream s(line);
        std::string frame, time;
        std::getline(s, frame, ',');
        std::getline(s, time, ',');
        o.frames.emplace_back(std::stoi(frame), std::stod(time));
    }
    return o;
}

TEST(RunRecoveryE2E, FixedStepClockContinuesAcrossARecoveryOntoANewEpoch) {
    const Outcome o = runWithLoss("recovery_epoch_fixed", 60, false);
    ASSERT_EQ(o.exitCode, 0) << o.output;
    ASSERT_FALSE(o.summary.is_discarded()) << o.output;
    EXPECT_EQ(o.summary["runtime_recoveries"], 1) << o.output;
    ASSERT_GE(o.frames.size(), 60u) << o.output;  // submitted and skipped (shouldRender false) frames
    // Fixed steps: frame k is at k periods exactly, after the recovery as before it (the new
    // instance's XrTime started again at its offset; the run must not follow it back).
    const double period = 1e-9 * 11111111.0;
    for (const auto& [frame, time] : o.frames)
        EXPECT_NEAR(time, frame * period, 1e-6) << "frame " << frame << "\n" << o.output;
}

TEST(RunRecoveryE2E, RealTimeClockAdvancesByTheDowntimeAcrossARecoveryOntoANewEpoch) {
    const Outcome o = runWithLoss("recovery_epoch_realtime", 60, true);
    ASSERT_EQ(o.exitCode, 0) << o.output;
    ASSERT_FALSE(o.summary.is_discarded()) << o.output;
    EXPECT_EQ(o.summary["runtime_recoveries"], 1) << o.output;
    ASSERT_GE(o.frames.size(), 60u) << o.output;  // submitted and skipped (shouldRender false) frames
    // Time only goes forward (the new instance's clock restarted at its offset, ~0.44 s back);
    // across the recovery it moves by the downtime: at least the 200 ms the runtime refused new
    // instances, less the last frame's display lead (at most 4 periods ahead of its wait).
    double biggestStep = 0.0;
    for (size_t i = 1; i < o.frames.size(); ++i) {
        const double step = o.frames[i].second - o.frames[i - 1].second;
        EXPECT_GT(step, 0.0) << "frame " << o.frames[i].first << "\n" << o.output;
        biggestStep = std::max(biggestStep, step);
    }
    EXPECT_GE(biggestStep, 0.2 - 4.0 / 90.0) << o.output;
}

}  // namespace
