// Converter plugins (config/plugin.hpp): the example plugin loaded from an experiment file and
// from the command line and run through a graph, and every load error naming the file.

#include "posesynth/app/cli.hpp"
#include "posesynth/config/experiment.hpp"
#include "posesynth/config/plugin.hpp"
#include "posesynth/core/math.hpp"

#include <gtest/gtest.h>

#include <glm/geometric.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

using namespace posesynth;

namespace {

const std::string kExamplePlugin = POSESYNTH_EXAMPLE_PLUGIN;
const std::string kExampleExperiment = POSESYNTH_EXAMPLE_PLUGIN_EXPERIMENT;
const std::string kTestPlugins = POSESYNTH_TEST_PLUGIN_DIR;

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
    const int code = app::runCli(static_cast<int>(argv.size()), argv.data(), out, err);
    return {code, out.str(), err.str()};
}

// A scratch folder with the experiment `text` in it; returns the file's path.
std::string writeExperiment(const std::string& folder, const std::string& text) {
    const auto dir = std::filesystem::temp_directory_path() / ("posesynth_plugins_" + folder);
    std::filesystem::create_directories(dir);
    const auto path = dir / "experiment.toml";
    std::ofstream(path) << text;
    return path.string();
}

std::string errorsOf(const config::LoadResult& r) {
    std::string all;
    for (const auto& d : r.diagnostics) all += d.where.file + ":" + std::to_string(d.where.line) + ":" +
                                              std::to_string(d.where.column) + ": " + d.message + "\n";
    return all;
}

float angleOf(core::Quat q) {
    if (q.w < 0.0f) q = -q;
    return 2.0f * std::atan2(std::sqrt(q.x * q.x + q.y * q.y + q.z * q.z), q.w);
}

// The example plugin's types through an experiment file: a keyframed arm, scaled 1.5x, and a
// head follower reading user A's rig.
std::string exampleGraphFile(const std::string& pluginPath) {
    return "version = 1\n"
           "[plugins]\n"
           "paths = [\"" + pluginPath + "\"]\n"
           "[poses]\n"
           "motion = \"humanoid\"\n"
           "scaled = \"humanoid\"\n"
           "follower = \"humanoid\"\n"
           "[[converters]]\n"
           "name = \"keys\"\n"
           "type = \"keyframes\"\n"
           "output = \"motion\"\n"
           "keys = [ { t = 0.0, joints = { LeftUpperArm = [0, 0, -40], Head = [10, 0, 0] } } ]\n"
           "[[converters]]\n"
           "name = \"scale\"\n"
           "type = \"example_angle_scale\"\n"
           "input = \"motion\"\n"
           "output = \"scaled\"\n"
           "groups = [\"Left Arm\"]\n"
           "scale = 1.5\n"
           "[[converters]]\n"
           "name = \"follow\"\n"
           "type = \"example_follow_hmd\"\n"
           "user = \"A\"\n"
           "output = \"follower\"\n";
}

}  // namespace

TEST(Plugins, ExamplePluginRunsThroughAGraph) {
    // Resolved against the experiment's folder: the file names the plugin by a relative path.
    const std::string dir = writeExperiment("example", "");
    const auto rel = std::filesystem::relative(kExamplePlugin, std::filesystem::path(dir).parent_path()).string();
    const std::string path = writeExperiment("example", exampleGraphFile(rel));
    config::LoadResult r = config::loadExperimentFile(path);
    ASSERT_TRUE(r.ok()) << errorsOf(r);
    ASSERT_EQ(r.experiment->plugins.size(), 1u);
    EXPECT_EQ(std::filesystem::canonical(r.experiment->plugins[0]), std::filesystem::canonical(kExamplePlugin));
    const auto* entry = config::ConverterRegistry::global().find("example_angle_scale");
    ASSERT_NE(entry, nullptr);
    EXPECT_EQ(std::filesystem::canonical(entry->origin), std::filesystem::canonical(kExamplePlugin));

    core::Graph& g = r.experiment->graph;
    // The HMD 1.7 m up at (1, 2), turned 90 degrees to look along +X and pitched 20 degrees down.
    const core::Quat yaw = core::quatFromAxisAngle({0, 1, 0}, -1.5707963f);  // view -Z -> +X
    const core::Quat pitch = core::quatFromAxisAngle({1, 0, 0}, -0.3490659f);  // nod down
    core::Rig rig;
    rig.set(core::BindPoint::Head, {{1.0f, 1.7f, 2.0f}, yaw * pitch});
    g.setRig(g.findRig("A").value(), rig);
    g.evaluate({0.0, 0});

    const core::LayoutPtr layout = core::humanoidLayout();
    const size_t arm = layout->findJoint("LeftUpperArm").value();
    const size_t head = layout->findJoint("Head").value();
    const core::Pose& motion = g.pose(g.findPose("motion").value());
    const core::Pose& scaled = g.pose(g.findPose("scaled").value());
    EXPECT_NEAR(angleOf(motion.joints[arm]), 0.6981317f, 1e-4f);
    EXPECT_NEAR(angleOf(scaled.joints[arm]), 1.5f * 0.6981317f, 1e-4f);  // the Left Arm, scaled
    EXPECT_NEAR(angleOf(scaled.joints[head]), angleOf(motion.joints[head]), 1e-5f);  // the head, not
    EXPECT_GT(angleOf(motion.joints[head]), 0.1f);

    const core::Pose& follower = g.pose(g.findPose("follower").value());
    EXPECT_NEAR(follower.anchorPosition.x, 1.0f, 1e-5f);
    EXPECT_NEAR(follower.anchorPosition.y, 0.0f, 1e-5f);  // on the floor under the HMD
    EXPECT_NEAR(follower.anchorPosition.z, 2.0f, 1e-5f);
    const core::Vec3 facing = follower.anchorRotation * core::Vec3{0, 0, 1};
    EXPECT_NEAR(facing.x, 1.0f, 1e-4f);  // faces where the HMD looks (+X)
    // The head's world orientation sends the avatar's face (+Z) where the HMD looks: along +X and
    // 20 degrees down.
    const core::Vec3 face = follower.anchorRotation * follower.joints[head] * core::Vec3{0, 0, 1};
    const core::Vec3 view = rig[core::BindPoint::Head].pose.rotation * core::Vec3{0, 0, -1};
    EXPECT_NEAR(glm::dot(face, view), 1.0f, 1e-4f);
    EXPECT_NEAR(face.y, -std::sin(0.3490659f), 1e-4f);

    // The remapper's run-time parameter.
    ASSERT_TRUE(g.findConverter("scale")->setParameter("scale", 0.0));
    g.evaluate({1.0 / 90.0, 1});
    EXPECT_NEAR(angleOf(scaled.joints[arm]), 0.0f, 1e-4f);
    EXPECT_FALSE(g.findConverter("scale")->setParameter("scale", 5.0));
}

TEST(Plugins, TheExampleExperimentLoadsAndEvaluates) {
    config::LoadResult r = config::loadExperimentFile(kExampleExperiment);
    ASSERT_TRUE(r.ok()) << errorsOf(r);
    std::vector<std::string> types;
    for (size_t i = 0; i < r.experiment->graph.converterCount(); ++i)
        types.emplace_back(r.experiment->graph.converter(i).typeName());
    EXPECT_NE(std::find(types.begin(), types.end(), "example_follow_hmd"), types.end());
    EXPECT_NE(std::find(types.begin(), types.end(), "example_angle_scale"), types.end());

    if (!std::filesystem::exists("/usr/share/assimp/models/BVH/01_01.bvh"))
        GTEST_SKIP() << "assimp-testmodels not installed: the example's headless motion is missing";
    const auto csv = (std::filesystem::temp_directory_path() / "posesynth_plugin_example.csv").string();
    const CliRun run = cli({"evaluate", kExampleExperiment, "--frames", "30", "--poses", "big_arms,beside", "--csv", csv});
    ASSERT_EQ(run.code, 0) << run.err;
    // The follower stands 1 m beside the performer's floor point and faces somewhere: the plugin's
    // mapper wrote a moving anchor from the rig (not the rest pose at the origin).
    std::ifstream in(csv);
    std::string line;
    size_t rows = 0, movedAnchors = 0;
    while (std::getline(in, line)) {
        if (line.find(",beside,@anchor,") == std::string::npos) continue;
        ++rows;
        std::vector<float> v;
        std::stringstream ss(line.substr(line.find("@anchor,") + 8));
        for (std::string cell; std::getline(ss, cell, ',');) v.push_back(std::stof(cell));
        ASSERT_EQ(v.size(), 7u) << line;  // qw qx qy qz px py pz
        if (std::abs(v[4] - 1.0f) > 1e-3f || std::abs(v[6]) > 1e-3f) ++movedAnchors;
    }
    EXPECT_EQ(rows, 30u);
    EXPECT_EQ(movedAnchors, rows);
}

TEST(Plugins, CommandLinePluginIsListedAndUsable) {
    const CliRun conv = cli({"converters", "--plugin", kExamplePlugin});
    ASSERT_EQ(conv.code, 0) << conv.err;
    EXPECT_NE(conv.out.find("example_follow_hmd"), std::string::npos) << conv.out;
    EXPECT_NE(conv.out.find("[plugin " + std::filesystem::canonical(kExamplePlugin).string() + "]"), std::string::npos)
        << conv.out;
    // validate with --plugin and a file that uses the types without a [plugins] section.
    std::string text = exampleGraphFile("x");
    text.replace(text.find("[plugins]\n"), std::string("[plugins]\npaths = [\"x\"]\n").size(), "");
    const std::string path = writeExperiment("cli", text);
    const CliRun ok = cli({"validate", path, "--plugin", kExamplePlugin});
    EXPECT_EQ(ok.code, 0) << ok.err;
}

TEST(Plugins, LoadErrorsNameTheFileAndRegisterNothing) {
    config::ConverterRegistry registry;
    const std::string missing = kTestPlugins + "/libnot_there.so";
    core::Status s = config::loadPlugin(missing, registry);
    ASSERT_FALSE(s);
    EXPECT_NE(s.message().find(missing), std::string::npos) << s.message();
    EXPECT_NE(s.message().find("file not found"), std::string::npos) << s.message();

    const std::string text = writeExperiment("notso", "");  // a text file named like a library
    const std::string fake = std::filesystem::path(text).parent_path() / "libfake.so";
    std::ofstream(fake) << "this is not an ELF file\n";
    s = config::loadPlugin(fake, registry);
    ASSERT_FALSE(s);
    EXPECT_NE(s.message().find("libfake.so"), std::string::npos) << s.message();
    EXPECT_NE(s.message().find("cannot be loaded as a shared library"), std::string::npos) << s.message();

    s = config::loadPlugin(kTestPlugins + "/libposesynth_test_no_entry_plugin.so", registry);
    ASSERT_FALSE(s);
    EXPECT_NE(s.message().find("libposesynth_test_no_entry_plugin.so"), std::string::npos) << s.message();
    EXPECT_NE(s.message().find("no entry point 'posesynth_register_plugin'"), std::string::npos) << s.message();

    s = config::loadPlugin(kTestPlugins + "/libposesynth_test_wrong_abi_plugin.so", registry);
    ASSERT_FALSE(s);
    EXPECT_NE(s.message().find("libposesynth_test_wrong_abi_plugin.so"), std::string::npos) << s.message();
    EXPECT_NE(s.message().find("plugin ABI version " + std::to_string(config::kPluginAbiVersion + 1)), std::string::npos)
        << s.message();
    EXPECT_EQ(registry.find("test_wrong_abi_type"), nullptr);

    // Taken by a built-in: the global registry has the built-in types.
    s = config::loadPlugin(kTestPlugins + "/libposesynth_test_taken_name_plugin.so");
    ASSERT_FALSE(s);
    EXPECT_NE(s.message().find("libposesynth_test_taken_name_plugin.so"), std::string::npos) << s.message();
    EXPECT_NE(s.message().find("'mixer', a name already taken by a built-in type"), std::string::npos) << s.message();
    EXPECT_EQ(config::ConverterRegistry::global().find("test_taken_fresh"), nullptr);  // all or nothing

    EXPECT_TRUE(registry.entries().empty());
}

TEST(Plugins, ATypeTakenByAnotherPluginNamesThatPlugin) {
    config::ConverterRegistry registry;
    ASSERT_TRUE(config::loadPlugin(kExamplePlugin, registry));
    ASSERT_TRUE(config::loadPlugin(kExamplePlugin, registry));  // the same file again: already loaded
    EXPECT_EQ(registry.entries().size(), 2u);
    // The same types under another file name: a second plugin.
    const auto copy = std::filesystem::temp_directory_path() / "posesynth_plugins_copy" / "libexample_copy.so";
    std::filesystem::create_directories(copy.parent_path());
    std::filesystem::copy_file(kExamplePlugin, copy, std::filesystem::copy_options::overwrite_existing);
    const core::Status s = config::loadPlugin(copy.string(), registry);
    ASSERT_FALSE(s);
    EXPECT_NE(s.message().find("libexample_copy.so"), std::string::npos) << s.message();
    EXPECT_NE(s.message().find("already taken by plugin " + std::filesystem::canonical(kExamplePlugin).string()),
              std::string::npos)
        << s.message();
}

TEST(Plugins, ExperimentFileErrorsPointAtThePluginsEntry) {
    const std::string path = writeExperiment("bad", "version = 1\n"
                                                    "[plugins]\n"
                                                    "paths = [\n"
                                                    "  \"libnot_there.so\",\n"
                                                    "  \"" + kTestPlugins + "/libposesynth_test_wrong_abi_plugin.so\",\n"
                                                    "  3,\n"
                                                    "]\n"
                                                    "[poses]\n"
                                                    "a = \"humanoid\"\n");
    const config::LoadResult r = config::loadExperimentFile(path);
    EXPECT_FALSE(r.ok());
    const std::string errors = errorsOf(r);
    const std::string resolved = (std::filesystem::path(path).parent_path() / "libnot_there.so").string();
    EXPECT_NE(errors.find(path + ":4:3: [plugins] \"libnot_there.so\": plugin " + resolved + ": file not found"),
              std::string::npos)
        << errors;
    EXPECT_NE(errors.find(path + ":5:3: [plugins] "), std::string::npos) << errors;
    EXPECT_NE(errors.find("was built for plugin ABI version"), std::string::npos) << errors;
    EXPECT_NE(errors.find(path + ":6:3: [plugins] paths: entry 3 must be a non-empty string"), std::string::npos) << errors;

    // The command line: a missing --plugin is exit 1 with the file named.
    const CliRun run = cli({"validate", path, "--plugin", "/no/such/libplugin.so"});
    EXPECT_EQ(run.code, 1);
    EXPECT_NE(run.err.find("--plugin /no/such/libplugin.so: plugin /no/such/libplugin.so: file not found"),
              std::string::npos)
        << run.err;
}

// Issue 20: a newcomer's first try, `posesynth validate config/plugins/example/example_plugin.toml`
// from the source tree, finds the built plugin among the plugins that come with posesynth (this
// test binary lives in <build>/tests, like posesynth in <build>/bin); a copy elsewhere without the
// plugin says where it looked and what to build, and its converters point back at the plugin.
TEST(Plugins, TheSourceTreeExampleFindsTheBuiltPlugin) {
    const std::string source = std::string(POSESYNTH_SOURCE_DIR) + "/config/plugins/example/example_plugin.toml";
    const CliRun ok = cli({"validate", source});
    EXPECT_EQ(ok.code, 0) << ok.err;
    EXPECT_NE(ok.out.find("example_plugin.toml: ok (4 Poses, 4 converters)"), std::string::npos) << ok.out;
    const auto dirs = config::pluginSearchDirs();
    ASSERT_FALSE(dirs.empty());
    EXPECT_EQ(config::findPlugin(source, "libposesynth_example_plugin.so"),
              std::filesystem::path(kExamplePlugin).lexically_normal().string());
    // A path with a folder is taken as written: no search.
    EXPECT_EQ(config::findPlugin(source, "sub/libposesynth_example_plugin.so"),
              std::string(POSESYNTH_SOURCE_DIR) + "/config/plugins/example/sub/libposesynth_example_plugin.so");

    const auto elsewhere = std::filesystem::temp_directory_path() / "posesynth_plugin_search";
    std::filesystem::create_directories(elsewhere);
    std::ifstream in(source);
    std::stringstream text;
    text << in.rdbuf();
    std::string body = text.str();
    const std::string name = "libposesynth_example_plugin.so";
    body.replace(body.find(name), name.size(), "libnot_built_yet.so");
    // (the example's types are registered in this process by now: a type of the missing plugin)
    body.replace(body.find("example_angle_scale"), std::string("example_angle_scale").size(), "lab_not_loaded");
    std::ofstream(elsewhere / "copy.toml") << body;
    const CliRun missing = cli({"validate", (elsewhere / "copy.toml").string()});
    EXPECT_EQ(missing.code, 1);
    EXPECT_NE(missing.err.find("looked for it relative to the experiment file's folder, then " + dirs[0] + "/"),
              std::string::npos)
        << missing.err;
    EXPECT_NE(missing.err.find(
                  "unknown converter type 'lab_not_loaded'\n  hint: a type of plugin \"libnot_built_yet.so\", "
                  "which did not load (above)?"),
              std::string::npos)
        << missing.err;
}
