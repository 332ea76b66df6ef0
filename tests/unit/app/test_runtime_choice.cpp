// Issue 17: the OpenXR runtime is chosen once, at start-up. runCli hands the runtime the parsed
// command asks for to its start-up step (posesynth's main() sets XR_RUNTIME_JSON there); the
// session only checks that the loader will load it and says so clearly when the environment
// names another runtime, without changing the environment.
#include "posesynth/app/cli.hpp"
#include "posesynth/app/run.hpp"
#include "posesynth/app/session_parts.hpp"
#include "posesynth/config/experiment.hpp"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

using namespace posesynth;
namespace fs = std::filesystem;

namespace {

const fs::path kSim = POSESYNTH_SIM_MANIFEST_PATH;

fs::path scratch() {
    const fs::path dir = fs::temp_directory_path() / ("posesynth_runtime_choice_" + std::to_string(::getpid()));
    fs::create_directories(dir);
    return dir;
}

// What runCli's start-up step was handed (nullopt: not called), for these arguments.
std::optional<std::string> startupOf(std::vector<std::string> args) {
    args.insert(args.begin(), "posesynth");
    std::vector<const char*> argv;
    for (const auto& a : args) argv.push_back(a.c_str());
    std::optional<std::string> seen;
    std::ostringstream out, err;
    app::runCli(static_cast<int>(argv.size()), argv.data(), out, err, [&](const std::string& m) { seen = m; });
    return seen;
}

// An experiment that asks for `runtime` in [xr] and fails to load after that (no Pose): the
// command ends before it would open a runtime, but its start-up step has run.
std::string brokenWithRuntime(const std::string& name, const std::string& runtime) {
    const fs::path file = scratch() / name;
    std::ofstream(file) << "version = 1\n[xr]\nruntime = \"" << runtime << "\"\n";
    return file.string();
}

// Restores XR_RUNTIME_JSON (the binary's own setting) after a test that changes it.
struct KeepRuntimeJson {
    std::string saved = std::getenv("XR_RUNTIME_JSON") ? std::getenv("XR_RUNTIME_JSON") : "";
    ~KeepRuntimeJson() { ::setenv("XR_RUNTIME_JSON", saved.c_str(), 1); }
};

}  // namespace

TEST(RuntimeChoice, StartUpIsHandedTheRuntimeTheCommandAsksFor) {
    if (!fs::exists(kSim)) GTEST_SKIP() << "xr/sim not built";
    const std::string file = brokenWithRuntime("choice.toml", "sim");
    const std::string noRuntime = brokenWithRuntime("none.toml", "");
    // --headless: the simulated runtime, as an absolute manifest path.
    auto headless = startupOf({"run", noRuntime, "--headless"});
    ASSERT_TRUE(headless.has_value());
    EXPECT_TRUE(fs::path(*headless).is_absolute()) << *headless;
    EXPECT_TRUE(fs::equivalent(*headless, kSim)) << *headless;
    // The experiment's [xr] runtime, read at start-up, also for serve and study.
    for (const char* command : {"run", "serve", "study"}) {
        std::vector<std::string> args{command, file};
        if (std::string(command) == "study")
            args.insert(args.end(), {"--participant", "1", "--out", (scratch() / "study-data").string()});
        auto fromFile = startupOf(args);
        ASSERT_TRUE(fromFile.has_value()) << command;
        EXPECT_TRUE(!fromFile->empty() && fs::equivalent(*fromFile, kSim)) << command << ": " << *fromFile;
    }
    // --runtime wins, by path; join has only the command line.
    EXPECT_TRUE(fs::equivalent(startupOf({"run", file, "--runtime", kSim.string()}).value(), kSim));
    EXPECT_TRUE(
        fs::equivalent(startupOf({"join", "127.0.0.1:1", "--headless", "--connect-timeout", "0.1"}).value(), kSim));
    // The loader's own choice: nothing asked for, or a name that is not found (reported later by the session).
    EXPECT_EQ(startupOf({"run", noRuntime}).value(), "");
    EXPECT_EQ(startupOf({"run", noRuntime, "--runtime", "no_such_runtime"}).value(), "");
    EXPECT_EQ(startupOf({"validate", file}).value(), "");
    // A parse error or --help answers before any start-up.
    EXPECT_FALSE(startupOf({"run", "--no-such-flag"}).has_value());
    EXPECT_FALSE(startupOf({"run", "--help"}).has_value());
}

TEST(RuntimeChoice, ASessionWhoseRuntimeTheEnvironmentDoesNotNameFailsAndLeavesItAlone) {
    if (!fs::exists(kSim)) GTEST_SKIP() << "xr/sim not built";
    KeepRuntimeJson keep;
    const fs::path other = scratch() / "other_runtime.json";
    std::ofstream(other)
        << R"({ "file_format_version": "1.0.0", "runtime": { "name": "Other", "library_path": "./libother.so" } })";
    ::setenv("XR_RUNTIME_JSON", other.c_str(), 1);
    auto loaded = config::loadExperimentString(
        "version = 1\n[poses]\nbody = \"humanoid\"\n[[converters]]\nname = \"ik\"\n"
        "type = \"ik\"\nuser = \"A\"\noutput = \"body\"\n[users.A]\nsource = \"headset\"\n",
        "headset.toml");
    ASSERT_TRUE(loaded.ok());
    app::SessionParts parts;
    parts.input.experiment = std::make_unique<config::Experiment>(std::move(*loaded.experiment));
    app::RunOptions o;
    o.file = "headset.toml";
    o.headless = true;  // asks for "sim"
    o.frames = 1;
    std::ostringstream out, err;
    EXPECT_EQ(app::runSession(o, parts, out, err), app::kExitFailure);
    EXPECT_NE(err.str().find("--headless: runtime 'sim'"), std::string::npos) << err.str();
    EXPECT_NE(err.str().find("will load " + other.string() + " (XR_RUNTIME_JSON)"), std::string::npos) << err.str();
    EXPECT_NE(err.str().find("chosen once, at start-up"), std::string::npos) << err.str();
    EXPECT_EQ(std::string(std::getenv("XR_RUNTIME_JSON")), other.string());  // unchanged
}
