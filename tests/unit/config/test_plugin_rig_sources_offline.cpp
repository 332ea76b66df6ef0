// A plugin's rig source kind that says it works offline (RigSourceKind::offline, the example's
// "example_circle") drives its user in `posesynth evaluate` and in an offline replay of a user
// the recording lacks, on their fixed-step clocks, deterministically; a kind that does not say so
// leaves its user at rest there. A kind's key check (PluginRigSourceCheck) runs while the file is
// loaded: `posesynth validate` (and evaluate) report a bad value at its file, line and key.
#include "../../support/test_files.hpp"
#include "posesynth/app/cli.hpp"
#include "posesynth/app/recording.hpp"
#include "posesynth/app/replay.hpp"
#include "posesynth/app/run.hpp"
#include "posesynth/app/session_parts.hpp"
#include "posesynth/config/plugin.hpp"
#include "posesynth/config/rig_source_kinds.hpp"

#include <gtest/gtest.h>

#include <unistd.h>

#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

using namespace posesynth;
namespace fs = std::filesystem;

using posesynth::test::readFile;

namespace {

const std::string kExamplePlugin = POSESYNTH_EXAMPLE_PLUGIN;
const std::string kCircleExperiment = POSESYNTH_EXAMPLE_CIRCLE_EXPERIMENT;
const std::string kLivePlugin = std::string(POSESYNTH_TEST_PLUGIN_DIR) + "/libposesynth_test_live_rig_source_plugin.so";

fs::path workDir(const std::string& name) {
    return posesynth::test::freshDir(
        fs::temp_directory_path() / ("posesynth_plugin_offline_" + std::to_string(::getpid())), name);
}

// One user A, solved by ik at 90 Hz, with the given source lines (line 13 on).
std::string experiment(const std::string& plugin, const std::string& userLines) {
    return "version = 1\nrate_hz = 90\n[plugins]\npaths = [\"" + plugin +
           "\"]\n[poses]\nbody = \"humanoid\"\n[[converters]]\nname = \"ik\"\ntype = \"ik\"\nuser = \"A\"\n"
           "output = \"body\"\n[users.A]\n" +
           userLines;
}

fs::path write(const fs::path& dir, const std::string& name, const std::string& text) {
    std::ofstream(dir / name) << text;
    return dir / name;
}

struct Cli {
    int code;
    std::string out, err;
};

Cli cli(std::vector<std::string> args) {
    std::vector<const char*> argv{"posesynth"};
    for (const std::string& a : args) argv.push_back(a.c_str());
    std::ostringstream out, err;
    const int code = app::runCli(static_cast<int>(argv.size()), argv.data(), out, err);
    return {code, out.str(), err.str()};
}

struct Row {
    double time;
    double p[3];
};

// The CSV's rows of one joint (of one Pose, or of any), by frame.
std::map<uint64_t, Row> jointRows(const std::string& csv, const std::string& joint, const std::string& pose = {}) {
    std::map<uint64_t, Row> rows;
    std::istringstream in(csv);
    std::string line;
    std::getline(in, line);  // frame,time_s,pose,joint,qw,qx,qy,qz,px,py,pz
    while (std::getline(in, line)) {
        std::vector<std::string> f;
        std::stringstream ls(line);
        for (std::string field; std::getline(ls, field, ',');) f.push_back(field);
        if (f.size() != 11 || f[3] != joint || (!pose.empty() && f[2] != pose)) continue;
        rows[std::stoull(f[0])] = {std::stod(f[1]), {std::stod(f[8]), std::stod(f[9]), std::stod(f[10])}};
    }
    return rows;
}

// The example's formula (example_circle.cpp): the head on a circle of `radius`, `height` up, at the
// angle of the lap at time t, facing along the tangent (yaw = angle + 90 degrees about +Y). The
// solved Head joint sits at a fixed offset from the head device in the device's own frame; that
// offset, in the device's frame, is returned.
std::array<double, 3> offsetFromTheFormula(const Row& r, double radius, double period, double height) {
    const double angle = 2.0 * std::numbers::pi * std::fmod(r.time / period, 1.0);
    const double d[3] = {r.p[0] - radius * std::sin(angle), r.p[1] - height, r.p[2] - radius * std::cos(angle)};
    const double yaw = angle + std::numbers::pi / 2.0, c = std::cos(yaw), s = std::sin(yaw);
    return {c * d[0] - s * d[2], d[1], s * d[0] + c * d[2]};  // rotated by -yaw about +Y
}

}  // namespace

TEST(PluginRigSourcesOffline, TheKindsSayWhetherTheyWorkOffline) {
    app::RigSourceRegistry::registerKinds();
    ASSERT_TRUE(config::loadPlugin(kExamplePlugin));
    ASSERT_TRUE(config::loadPlugin(kLivePlugin));
    EXPECT_TRUE(app::RigSourceRegistry::worksOffline("example_circle"));      // the example says offline = true
    EXPECT_FALSE(app::RigSourceRegistry::worksOffline("test_live_tracker"));  // the default
    EXPECT_FALSE(app::RigSourceRegistry::worksOffline("headset"));
    EXPECT_FALSE(app::RigSourceRegistry::worksOffline("remote"));
    EXPECT_FALSE(app::RigSourceRegistry::worksOffline("none"));
    EXPECT_TRUE(app::RigSourceRegistry::worksOffline("clip"));
    EXPECT_FALSE(app::RigSourceRegistry::worksOffline("no_such_kind"));
}

TEST(PluginRigSourcesOffline, EvaluateDrivesTheCircleUserAtTheFormulasPositionsDeterministically) {
    const fs::path dir = workDir("evaluate");
    const Cli r = cli({"evaluate", kCircleExperiment, "--seconds", "2", "--csv", (dir / "a.csv").string()});
    ASSERT_EQ(r.code, app::kExitOk) << r.out << r.err;
    const std::string csv = readFile(dir / "a.csv");
    const auto head = jointRows(csv, "Head");
    ASSERT_EQ(head.size(), 180u);  // 2 s at the file's 90 Hz

    // Every frame at f / 90 s, the Head where the formula puts the device (radius 1.5, 6 s laps,
    // the default height 1.7), at the same offset from it each frame.
    const auto first = offsetFromTheFormula(head.begin()->second, 1.5, 6.0, 1.7);
    EXPECT_LT(std::hypot(first[0], first[1], first[2]), 0.2);  // the head joint is near the device
    double travelled = 0.0;
    for (const auto& [frame, row] : head) {
        EXPECT_NEAR(row.time, double(frame) / 90.0, 1e-6) << frame;
        const auto off = offsetFromTheFormula(row, 1.5, 6.0, 1.7);
        for (int k = 0; k < 3; ++k) EXPECT_NEAR(off[k], first[k], 2e-5) << "frame " << frame << " axis " << k;
        travelled =
            std::max(travelled, std::hypot(row.p[0] - head.begin()->second.p[0], row.p[2] - head.begin()->second.p[2]));
    }
    EXPECT_GT(travelled, 1.5);  // a third of a lap: it moved

    // The same experiment evaluated again: the same bytes.
    const Cli again = cli({"evaluate", kCircleExperiment, "--seconds", "2", "--csv", (dir / "b.csv").string()});
    ASSERT_EQ(again.code, app::kExitOk) << again.err;
    EXPECT_EQ(readFile(dir / "b.csv"), csv);
}

TEST(PluginRigSourcesOffline, AKindThatIsNotOfflineLeavesItsUserAtRestInEvaluate) {
    const fs::path dir = workDir("live");
    const fs::path file = write(dir, "live.toml", experiment(kLivePlugin, "source = \"test_live_tracker\"\n"));
    const Cli r = cli({"evaluate", file.string(), "--frames", "30", "--csv", (dir / "live.csv").string()});
    ASSERT_EQ(r.code, app::kExitOk) << r.out << r.err;
    EXPECT_NE(r.out.find("user A stays at rest: source = \"test_live_tracker\" does not work offline"),
              std::string::npos)
        << r.out;
    const auto head = jointRows(readFile(dir / "live.csv"), "Head");
    ASSERT_EQ(head.size(), 30u);
    for (const auto& [frame, row] : head)
        for (int k = 0; k < 3; ++k) EXPECT_EQ(row.p[k], head.begin()->second.p[k]) << frame;  // it never moved
}

TEST(PluginRigSourcesOffline, AnOfflineReplayDrivesTheCircleUserTheRecordingLacks) {
    const fs::path dir = workDir("replay");
    // A recording of the same body without its user (A untracked: no rig of A), 120 frames on the
    // fixed 90 Hz step.
    const fs::path none = write(dir, "none.toml", experiment(kExamplePlugin, "source = \"none\"\n"));
    auto loaded = config::loadExperimentFile(none.string());
    ASSERT_TRUE(loaded.ok());
    app::RecordingSetup setup;
    setup.experiment = &*loaded.experiment;
    setup.experimentText = readFile(none);
    setup.command = "run";
    auto w = app::RecordingWriter::open((dir / "rec").string(), setup);
    ASSERT_TRUE(w) << w.message();
    for (uint64_t f = 0; f < 120; ++f) w.value()->endFrame({double(f) / 90.0, f}, 0);
    ASSERT_TRUE(w.value()->close());

    // Replayed with the circle experiment: A is driven by example_circle on the recorded clock.
    const fs::path circle = write(dir, "circle.toml",
                                  experiment(kExamplePlugin,
                                             "source = \"example_circle\"\n"
                                             "radius = 1.5\nperiod_s = 6\n"));
    const Cli r = cli({"replay", (dir / "rec").string(), circle.string(), "--csv", (dir / "replayed.csv").string()});
    ASSERT_EQ(r.code, app::kExitOk) << r.out << r.err;
    EXPECT_NE(r.out.find("user A (not recorded) is driven by its source \"example_circle\""), std::string::npos)
        << r.out;
    const std::string replayed = readFile(dir / "replayed.csv");
    const auto head = jointRows(replayed, "Head");
    ASSERT_EQ(head.size(), 120u);
    const auto first = offsetFromTheFormula(head.begin()->second, 1.5, 6.0, 1.7);
    for (const auto& [frame, row] : head) {
        const auto off = offsetFromTheFormula(row, 1.5, 6.0, 1.7);
        for (int k = 0; k < 3; ++k) EXPECT_NEAR(off[k], first[k], 2e-5) << "frame " << frame << " axis " << k;
    }
    EXPECT_GT(std::hypot(head.rbegin()->second.p[0] - head.begin()->second.p[0],
                         head.rbegin()->second.p[2] - head.begin()->second.p[2]),
              1.0);  // it moved
    // The recorded clock is the fixed step evaluate uses: the same Poses, frame for frame.
    const Cli e = cli({"evaluate", circle.string(), "--frames", "120", "--csv", (dir / "evaluated.csv").string()});
    ASSERT_EQ(e.code, app::kExitOk) << e.err;
    EXPECT_EQ(replayed, readFile(dir / "evaluated.csv"));

    // A user of a kind that is not offline, not recorded either, stays at rest (and is said to).
    const fs::path live = write(dir, "live.toml", experiment(kLivePlugin, "source = \"test_live_tracker\"\n"));
    const Cli l = cli({"replay", (dir / "rec").string(), live.string(), "--csv", (dir / "live.csv").string()});
    ASSERT_EQ(l.code, app::kExitOk) << l.out << l.err;
    EXPECT_NE(l.out.find("user A is not in the recording and has no clip (source = \"test_live_tracker\" does not "
                         "work offline): it stays at rest"),
              std::string::npos)
        << l.out;
}

TEST(PluginRigSourcesOffline, ValidateReportsABadKeyAtItsFileLineAndKey) {
    const fs::path dir = workDir("validate");
    // Line 13 is source, the kind's keys follow from line 14.
    const fs::path bad = write(dir, "bad.toml",
                               experiment(kExamplePlugin,
                                          "source = \"example_circle\"\nradius = -1\nheight = 1.7\n"
                                          "period_s = \"slow\"\n"));
    const Cli r = cli({"validate", bad.string()});
    EXPECT_EQ(r.code, app::kExitFailure) << r.out << r.err;
    EXPECT_NE(r.err.find(bad.string() + ":14:10: error: user 'A': 'radius' must be a number in (0, 100], found -1"),
              std::string::npos)
        << r.err;
    EXPECT_NE(r.err.find(bad.string() + ":16:12: error: user 'A': 'period_s' must be a number in [0.1, 3600], found "
                                        "slow"),
              std::string::npos)
        << r.err;
    EXPECT_EQ(r.err.find("'height'"), std::string::npos) << r.err;  // a good value is not reported
    // Every command's load runs the check: evaluate refuses the file before its first frame.
    const Cli e = cli({"evaluate", bad.string(), "--frames", "3", "--csv", (dir / "bad.csv").string()});
    EXPECT_EQ(e.code, app::kExitFailure);
    EXPECT_NE(e.err.find(bad.string() + ":14:10: error: user 'A': 'radius'"), std::string::npos) << e.err;
    EXPECT_NE(e.err.find("nothing evaluated"), std::string::npos) << e.err;

    // The same keys, good: validate passes.
    const fs::path good = write(dir, "good.toml",
                                experiment(kExamplePlugin,
                                           "source = \"example_circle\"\nradius = 2\nheight = 1.7\n"
                                           "period_s = 5\n"));
    const Cli g = cli({"validate", good.string()});
    EXPECT_EQ(g.code, app::kExitOk) << g.err;
    EXPECT_NE(g.out.find("user A: example_circle"), std::string::npos) << g.out;
}

TEST(PluginRigSourcesOffline, AKindWithoutACheckIsCheckedByItsFactoryWhenTheSessionStarts) {
    const fs::path dir = workDir("nocheck");
    const fs::path file =
        write(dir, "port.toml", experiment(kLivePlugin, "source = \"test_live_tracker\"\nport = 2\n"));
    EXPECT_EQ(cli({"validate", file.string()}).code, app::kExitOk);  // nothing to check it with up front
    app::RunOptions o;  // a session (offline, with the app's own rig sources)
    o.file = file.string();
    o.frames = 3;
    app::SessionParts parts;
    parts.input.needsXr = false;
    parts.input.offline = true;
    std::ostringstream out, err;
    EXPECT_EQ(app::runSession(o, parts, out, err), app::kExitFailure) << out.str();
    EXPECT_NE(err.str().find(file.string() + ": user 'A': 'port' must be 1"), std::string::npos) << err.str();
}

TEST(PluginRigSourcesOffline, ARigSourcePluginBuiltForTheLastAbiIsRefusedByItsVersion) {
    // ABI 5 added RigSourceKind::offline and the key check; a plugin built for 4 loads (the
    // two-argument addRigSource it refers to is still there) and is refused by its version.
    EXPECT_GT(config::kPluginAbiVersion, 4u);
    config::ConverterRegistry registry;
    const std::string file = std::string(POSESYNTH_TEST_PLUGIN_DIR) + "/libposesynth_test_abi4_rig_source_plugin.so";
    const core::Status s = config::loadPlugin(file, registry);
    ASSERT_FALSE(s);
    EXPECT_NE(s.message().find("was built for plugin ABI version 4; this PoseSynth loads version " +
                               std::to_string(config::kPluginAbiVersion)),
              std::string::npos)
        << s.message();
    EXPECT_EQ(config::pluginRigSource("test_abi4_kind"), nullptr);
    EXPECT_EQ(config::RigSourceKinds::global().find("test_abi4_kind"), nullptr);
}

TEST(PluginRigSourcesOffline, BesideACircleUserAHeadsetUserStaysAtRestInEvaluateAsBefore) {
    const fs::path dir = workDir("mixed");
    const fs::path file = write(dir, "mixed.toml",
                                "version = 1\nrate_hz = 90\n[plugins]\npaths = [\"" + kExamplePlugin +
                                    "\"]\n[poses]\nbody = \"humanoid\"\nother = \"humanoid\"\n"
                                    "[[converters]]\nname = \"ik\"\ntype = \"ik\"\nuser = \"A\"\noutput = \"body\"\n"
                                    "[[converters]]\nname = \"ik2\"\ntype = \"ik\"\nuser = \"H\"\noutput = \"other\"\n"
                                    "[users.A]\nsource = \"example_circle\"\n[users.H]\nsource = \"headset\"\n");
    const Cli r = cli({"evaluate", file.string(), "--frames", "60", "--csv", (dir / "mixed.csv").string()});
    ASSERT_EQ(r.code, app::kExitOk) << r.out << r.err;
    EXPECT_EQ(r.out.find("user H stays at rest"), std::string::npos) << r.out;  // no note for a built-in kind
    const std::string csv = readFile(dir / "mixed.csv");
    const auto walker = jointRows(csv, "Head", "body");
    const auto still = jointRows(csv, "Head", "other");
    ASSERT_EQ(walker.size(), 60u);
    ASSERT_EQ(still.size(), 60u);
    EXPECT_GT(std::hypot(walker.rbegin()->second.p[0] - walker.begin()->second.p[0],
                         walker.rbegin()->second.p[2] - walker.begin()->second.p[2]),
              0.5);
    for (const auto& [frame, row] : still)
        for (int k = 0; k < 3; ++k) EXPECT_EQ(row.p[k], still.begin()->second.p[k]) << frame;  // no headset here
}

TEST(PluginRigSourcesOffline, ARecordedCircleUserReplaysItsRecordedRigNotItsSource) {
    const fs::path dir = workDir("recorded");
    const fs::path circle =
        write(dir, "circle.toml", experiment(kExamplePlugin, "source = \"example_circle\"\nradius = 1.5\n"));
    app::RunOptions o;  // a session (paced, no OpenXR) recorded with A's rig
    o.file = circle.string();
    o.frames = 30;
    o.recordFile = (dir / "rec").string();
    app::SessionParts parts;
    parts.input.needsXr = false;
    std::ostringstream out, err;
    ASSERT_EQ(app::runSession(o, parts, out, err), app::kExitOk) << out.str() << err.str();
    // Replayed with another radius: A's recorded rig drives it, so the Poses are the recorded ones.
    const fs::path wider =
        write(dir, "wider.toml", experiment(kExamplePlugin, "source = \"example_circle\"\nradius = 3\n"));
    const Cli r = cli({"replay", (dir / "rec").string(), wider.string(), "--csv", (dir / "replayed.csv").string()});
    ASSERT_EQ(r.code, app::kExitOk) << r.out << r.err;
    EXPECT_NE(r.out.find("user A replays its recorded rig"), std::string::npos) << r.out;
    EXPECT_EQ(readFile(dir / "replayed.csv"), readFile(dir / "rec" / "poses.csv"));
}
