// Converter plugins add rig source kinds (config/plugin.hpp, PluginRegistrar::addRigSource): the
// example plugin's "example_circle" is accepted in [users] of the file whose [plugins] loads it,
// with its own keys, and drives its user through the frame loop; a bad value of its key stops the
// session naming the file, the user and the key; an unknown key is a loader error at its line; a
// plugin registering a kind twice, or a built-in kind, is refused as a whole.
#include "posesynth/app/cli.hpp"
#include "posesynth/app/run.hpp"
#include "posesynth/app/session_parts.hpp"
#include "posesynth/config/experiment.hpp"
#include "posesynth/config/plugin.hpp"
#include "posesynth/config/rig_source_kinds.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

using namespace posesynth;
namespace fs = std::filesystem;

namespace {

const std::string kExamplePlugin = POSESYNTH_EXAMPLE_PLUGIN;
const std::string kCircleExperiment = POSESYNTH_EXAMPLE_CIRCLE_EXPERIMENT;
const std::string kTestPlugins = POSESYNTH_TEST_PLUGIN_DIR;

std::string circleExperiment(const std::string& userKeys) {
    return "version = 1\nrate_hz = 60\n[plugins]\npaths = [\"" + kExamplePlugin +
           "\"]\n[poses]\nbody = \"humanoid\"\n[[converters]]\nname = \"ik\"\ntype = \"ik\"\nuser = \"A\"\n"
           "output = \"body\"\n[users.A]\nsource = \"example_circle\"\n" +
           userKeys;
}

std::string write(const std::string& name, const std::string& text) {
    const fs::path dir = fs::temp_directory_path() / ("posesynth_plugin_rig_" + std::to_string(::getpid()));
    fs::create_directories(dir);
    std::ofstream(dir / name) << text;
    return (dir / name).string();
}

// Every head sample the loop took, with the experiment time it was taken for.
struct Heads final : app::RigObserver {
    std::vector<std::pair<double, core::Vec3>> samples;
    void observeRig(const core::SampleRequest& request, size_t, std::string_view, const core::RigSample& s) override {
        samples.emplace_back(request.experimentTime, s.rig[core::BindPoint::Head].pose.position);
    }
};

struct Ran {
    int code;
    std::string out, err;
};

// An offline session (no runtime, no graphics) of `file` with the app's built-in rig sources.
Ran runOffline(const std::string& file, int64_t frames, Heads* heads) {
    auto loaded = config::loadExperimentFile(file);
    if (!loaded.ok()) return {-1, "", loaded.diagnostics.empty() ? "" : loaded.diagnostics[0].format()};
    app::SessionParts parts;  // the built-in sources, with every plugin's kinds
    parts.input.experiment = std::make_unique<config::Experiment>(std::move(*loaded.experiment));
    parts.input.needsXr = false;
    parts.input.offline = true;
    if (heads) parts.rigObservers.push_back(heads);
    app::RunOptions o;
    o.file = file;
    o.frames = frames;
    std::ostringstream out, err;
    const int code = app::runSession(o, parts, out, err);
    return {code, out.str(), err.str()};
}

}  // namespace

TEST(PluginRigSources, TheExampleCircleDrivesItsUserThroughTheFrameLoop) {
    // The example experiment of the build: [plugins] loads the kind before [users] names it.
    auto loaded = config::loadExperimentFile(kCircleExperiment);
    ASSERT_TRUE(loaded.ok()) << (loaded.diagnostics.empty() ? "" : loaded.diagnostics[0].format());
    const config::UserSpec& a = loaded.experiment->users.at(0);
    EXPECT_EQ(a.source, config::UserSpec::Source::Registered);
    EXPECT_EQ(a.kindName(), "example_circle");
    EXPECT_EQ(a.sourceOptions.at("radius"), "1.5");
    const config::PluginRigSource* kind = config::pluginRigSource("example_circle");
    ASSERT_NE(kind, nullptr);
    EXPECT_EQ(kind->origin, fs::canonical(kExamplePlugin).string());
    EXPECT_NE(config::RigSourceKinds::global().find("example_circle"), nullptr);

    Heads heads;
    const Ran r = runOffline(kCircleExperiment, 45, &heads);
    ASSERT_EQ(r.code, app::kExitOk) << r.err;
    ASSERT_EQ(heads.samples.size(), 45u);
    for (const auto& [t, head] : heads.samples) {
        // On the circle, 1.7 m up (the default height), at the angle of a 6 s lap.
        EXPECT_NEAR(std::hypot(head.x, head.z), 1.5f, 1e-4f) << t;
        EXPECT_NEAR(head.y, 1.7f, 1e-5f) << t;
        const double angle = 2.0 * 3.14159265358979 * std::fmod(t / 6.0, 1.0);
        EXPECT_NEAR(head.x, 1.5 * std::sin(angle), 1e-4) << t;
        EXPECT_NEAR(head.z, 1.5 * std::cos(angle), 1e-4) << t;
    }
    EXPECT_GT(std::abs(heads.samples.back().second.x - heads.samples.front().second.x), 0.5f);  // it moved

    // validate through the command line: the kind is accepted, nothing reported.
    std::vector<const char*> argv{"posesynth", "validate", kCircleExperiment.c_str()};
    std::ostringstream out, err;
    EXPECT_EQ(app::runCli(static_cast<int>(argv.size()), argv.data(), out, err), app::kExitOk) << err.str();
}

TEST(PluginRigSources, ABadKeyIsAnErrorNamingTheFileTheUserAndTheKey) {
    // A value the kind's factory refuses: the session stops before its first frame.
    for (const char* bad : {"radius = \"big\"\n", "radius = -1\n", "period_s = 0\n"}) {
        SCOPED_TRACE(bad);
        const std::string file = write("bad_value.toml", circleExperiment(bad));
        const Ran r = runOffline(file, 3, nullptr);
        EXPECT_EQ(r.code, app::kExitFailure) << r.out;
        const std::string key = std::string(bad).substr(0, std::string(bad).find(' '));
        EXPECT_NE(r.err.find(file + ": user 'A': '" + key + "' must be a number in "), std::string::npos) << r.err;
        EXPECT_NE(r.err.find("source = \"example_circle\""), std::string::npos) << r.err;
    }
    // A key the kind does not declare: the loader's unknown field, at its line.
    const std::string unknown = write("unknown_key.toml", circleExperiment("radius = 1\nradios = 2\n"));
    auto loaded = config::loadExperimentFile(unknown);
    ASSERT_FALSE(loaded.ok());
    bool named = false;
    for (const config::Diagnostic& d : loaded.diagnostics)
        named = named || (d.message.find("radios") != std::string::npos && d.where.line == 15 &&
                          d.hint.find("radius") != std::string::npos);
    EXPECT_TRUE(named) << loaded.diagnostics.at(0).format();
}

TEST(PluginRigSources, AKindRegisteredTwiceOrTakenFailsThePluginAsAWhole) {
    const std::string bad = kTestPlugins + "/libposesynth_test_bad_rig_source_plugin.so";
    config::ConverterRegistry registry;
    const core::Status s = config::loadPlugin(bad, registry);
    ASSERT_FALSE(s);
    EXPECT_NE(s.message().find("libposesynth_test_bad_rig_source_plugin.so"), std::string::npos) << s.message();
    EXPECT_NE(s.message().find("registers rig source kind 'test_twice' twice"), std::string::npos) << s.message();
    EXPECT_NE(s.message().find("rig source kind 'clip', a name already taken by a built-in rig source kind"),
              std::string::npos)
        << s.message();
    EXPECT_NE(s.message().find("nothing from this plugin was registered"), std::string::npos) << s.message();
    // All or nothing: not even the fresh kind.
    EXPECT_EQ(config::pluginRigSource("test_fresh_kind"), nullptr);
    EXPECT_EQ(config::RigSourceKinds::global().find("test_fresh_kind"), nullptr);
    EXPECT_EQ(config::pluginRigSource("test_twice"), nullptr);
    // The example's kind taken by another file (a copy of the plugin): that plugin is named.
    ASSERT_TRUE(config::loadPlugin(kExamplePlugin, registry));
    const fs::path copy =
        fs::temp_directory_path() / ("posesynth_plugin_rig_copy_" + std::to_string(::getpid()) + ".so");
    fs::copy_file(kExamplePlugin, copy, fs::copy_options::overwrite_existing);
    config::ConverterRegistry other;
    const core::Status taken = config::loadPlugin(copy.string(), other);
    ASSERT_FALSE(taken);
    EXPECT_NE(taken.message().find("rig source kind 'example_circle', a name already taken by plugin " +
                                   fs::canonical(kExamplePlugin).string()),
              std::string::npos)
        << taken.message();
    fs::remove(copy);
}
