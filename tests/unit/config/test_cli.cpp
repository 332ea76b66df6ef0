// The posesynth command line, driven in-process: exit codes, messages, the CSV it writes.
#include "posesynth/app/cli.hpp"
#include "posesynth/config/experiment.hpp"
#include "posesynth/avatars/bvh_humanoid.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <algorithm>
#include <sstream>
#include <vector>

#include <glm/geometric.hpp>

namespace {

struct CliRun {
    int code;
    std::string out;
    std::string err;
};

CliRun cli(std::vector<std::string> args) {
    args.insert(args.begin(), "posesynth");
    std::vector<const char*> argv;
    for (const auto& a : args) argv.push_back(a.c_str());
    std::ostringstream out, err;
    const int code = posesynth::app::runCli(static_cast<int>(argv.size()), argv.data(), out, err);
    return {code, out.str(), err.str()};
}

const std::string kExamples = std::string(POSESYNTH_SOURCE_DIR) + "/config/experiments/";

std::string tempFile(const std::string& name, const std::string& text) {
    const auto path = std::filesystem::temp_directory_path() / ("posesynth_cli_" + name);
    std::ofstream(path) << text;
    return path.string();
}

}  // namespace

TEST(Cli, ValidateAcceptsEveryExample) {
    std::vector<std::string> args{"validate", "--print-order"};
    for (const auto& e : std::filesystem::directory_iterator(kExamples))
        if (e.path().extension() == ".toml") args.push_back(e.path().string());
    const CliRun r = cli(args);
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_NE(r.out.find("3. mix (mixer): userA, userB -> fused"), std::string::npos) << r.out;  // the order was printed
}

TEST(Cli, ValidateReportsFileLineColumnAndFails) {
    const std::string path = tempFile("bad.toml", "version = 1\n[poses]\na = \"humanoid\"\nb = 3\n");
    const CliRun r = cli({"validate", path});
    EXPECT_EQ(r.code, 1);
    EXPECT_NE(r.err.find(path + ":4:"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("must name a layout"), std::string::npos) << r.err;
}

TEST(Cli, UsageErrorsExitWithTwo) {
    EXPECT_EQ(cli({}).code, 2);
    EXPECT_EQ(cli({"frobnicate"}).code, 2);
    EXPECT_EQ(cli({"evaluate"}).code, 2);
    EXPECT_EQ(cli({"evaluate", kExamples + "arm_only.toml", "--frames", "-4"}).code, 2);
    EXPECT_EQ(cli({"evaluate", kExamples + "arm_only.toml", "--frames", "3", "--seconds", "1"}).code, 2);
    const CliRun unknownPose = cli({"evaluate", kExamples + "arm_only.toml", "--frames", "2", "--poses", "nobody",
                                 "--csv", (std::filesystem::temp_directory_path() / "posesynth_cli_x.csv").string()});
    EXPECT_EQ(unknownPose.code, 2);
    EXPECT_NE(unknownPose.err.find("no Pose 'nobody'"), std::string::npos);
}

TEST(Cli, HelpAndVersionSucceed) {
    const CliRun help = cli({"--help"});
    EXPECT_EQ(help.code, 0);
    EXPECT_NE(help.out.find("validate"), std::string::npos);
    const CliRun subHelp = cli({"evaluate", "--help"});
    EXPECT_EQ(subHelp.code, 0);
    EXPECT_NE(subHelp.out.find("--frames"), std::string::npos);
    const CliRun version = cli({"--version"});
    EXPECT_EQ(version.code, 0);
    EXPECT_NE(version.out.find("posesynth "), std::string::npos);
}

TEST(Cli, MissingExperimentFileExitsWithOne) {
    const CliRun r = cli({"evaluate", "/nonexistent/x.toml"});
    EXPECT_EQ(r.code, 1);
    EXPECT_NE(r.err.find("/nonexistent/x.toml"), std::string::npos);
    EXPECT_NE(r.err.find("cannot open"), std::string::npos);
}

TEST(Cli, EvaluateWritesSelectedPosesToCsv) {
    const auto csv = (std::filesystem::temp_directory_path() / "posesynth_cli_eval.csv").string();
    const CliRun r = cli({"evaluate", kExamples + "coembodiment_weighted.toml", "--frames", "10", "--poses", "fused",
                       "--csv", csv});
    ASSERT_EQ(r.code, 0) << r.err;
    std::ifstream in(csv);
    std::string line;
    size_t rows = 0;
    std::getline(in, line);
    EXPECT_EQ(line, "frame,time_s,pose,joint,qw,qx,qy,qz,px,py,pz");
    while (std::getline(in, line)) {
        ++rows;
        EXPECT_NE(line.find(",fused,"), std::string::npos) << line;
    }
    EXPECT_EQ(rows, 10u * 67u);
}

TEST(Cli, UnwritableCsvIsAnErrorNotACrash) {
    const CliRun r = cli({"evaluate", kExamples + "arm_only.toml", "--frames", "2", "--csv", "/proc/no/such/dir/x.csv"});
    EXPECT_EQ(r.code, 1);
    EXPECT_NE(r.err.find("cannot write"), std::string::npos) << r.err;
}

TEST(Cli, ConvertersAndLayoutsAreListed) {
    const CliRun conv = cli({"converters"});
    EXPECT_EQ(conv.code, 0);
    // Every built-in type, on a line of its own: its name, then its summary.
    ASSERT_GE(posesynth::config::ConverterRegistry::builtin().entries().size(), 10u);
    for (const auto* e : posesynth::config::ConverterRegistry::builtin().entries()) {
        bool listed = false;
        std::istringstream lines(conv.out);
        for (std::string line; std::getline(lines, line);)
            if (line.rfind(e->type + " ", 0) == 0 && line.find(e->summary) != std::string::npos) listed = true;
        EXPECT_TRUE(listed) << e->type << " is not listed:\n" << conv.out;
    }
    const CliRun layouts = cli({"layouts", "--joints"});
    EXPECT_EQ(layouts.code, 0);
    EXPECT_NE(layouts.out.find("humanoid (65 joints)"), std::string::npos);
    EXPECT_NE(layouts.out.find("64 RightToesEnd (parent RightToes)"), std::string::npos) << layouts.out;
}

TEST(Cli, EvaluateReplaysAMotionCaptureClipThroughTheIk) {
    const std::string clipPath = "/usr/share/assimp/models/BVH/01_01.bvh";
    if (!std::filesystem::exists(clipPath)) GTEST_SKIP() << clipPath << " not installed (assimp-testmodels)";
    const auto csv = (std::filesystem::temp_directory_path() / "posesynth_cli_rig.csv").string();
    const CliRun r = cli({"evaluate", kExamples + "tracked_mirror.toml", "--frames", "180", "--rate", "90", "--poses",
                          "body", "--csv", csv, "--rig", "A=" + clipPath});
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_NE(r.out.find("user A replays"), std::string::npos) << r.out;
    // Independently: where the clip's head is at each evaluated time.
    auto prepared = posesynth::avatars::loadAndPrepare(clipPath);
    ASSERT_TRUE(prepared.isOk()) << prepared.message();
    posesynth::avatars::FrameScratch scratch;
    std::vector<posesynth::core::Transform> bones(prepared->layout->jointCount());
    const size_t head = *prepared->layout->findJoint("Head");
    std::ifstream in(csv);
    std::string line;
    std::getline(in, line);
    int compared = 0;
    float worst = 0.0f;
    while (std::getline(in, line)) {
        if (line.find(",body,Head,") == std::string::npos) continue;
        std::vector<std::string> cells;
        std::stringstream row(line);
        for (std::string cell; std::getline(row, cell, ',');) cells.push_back(cell);
        ASSERT_EQ(cells.size(), 11u);
        const double t = std::stod(cells[1]);
        const auto frame = std::min(prepared->frameCount - 1, static_cast<size_t>(t / prepared->frameTime));
        posesynth::avatars::groundTruthBones(prepared.value(), frame, scratch, bones);
        const posesynth::core::Vec3 p{std::stof(cells[8]), std::stof(cells[9]), std::stof(cells[10])};
        worst = std::max(worst, glm::length(p - bones[head].position));
        ++compared;
    }
    EXPECT_EQ(compared, 180);
    EXPECT_LT(worst, 0.05f);  // the IK's head follows the performer's head within 5 cm every frame
    const CliRun bad = cli({"evaluate", kExamples + "tracked_mirror.toml", "--frames", "2", "--csv", csv, "--rig",
                            "nobody=" + clipPath});
    EXPECT_EQ(bad.code, 2);
    EXPECT_NE(bad.err.find("no user 'nobody'"), std::string::npos);
    const CliRun missing = cli({"evaluate", kExamples + "tracked_mirror.toml", "--frames", "2", "--csv", csv, "--rig",
                                "A=/nonexistent.bvh"});
    EXPECT_EQ(missing.code, 1);
    EXPECT_NE(missing.err.find("/nonexistent.bvh"), std::string::npos);
}
