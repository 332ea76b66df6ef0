// Issue 12, the command line: `validate` loads what `run` would load and reports it at the
// field's line; CSV fields are quoted (RFC 4180) and read back; evaluate refuses NaN and lengths
// it could not hold in memory; failed writes are errors.
#include "posesynth/app/cli.hpp"
#include "posesynth/app/pose_csv.hpp"
#include "posesynth/avatars/gltf.hpp"
#include "posesynth/avatars/procedural.hpp"
#include "posesynth/config/experiment.hpp"
#include "allocation_counter.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <unistd.h>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

namespace fs = std::filesystem;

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

fs::path dir() {
    static const fs::path d = [] {
        const fs::path p = fs::temp_directory_path() / ("posesynth_cli_bad_" + std::to_string(::getpid()));
        fs::create_directories(p);
        return p;
    }();
    return d;
}

std::string write(const std::string& name, const std::string& text) {
    const fs::path p = dir() / name;
    std::ofstream(p, std::ios::binary) << text;
    return p.string();
}

// A user B replayed from `clip` (line 11).
std::string clipUser(const std::string& clip) {
    return "version = 1\n[poses]\na = \"humanoid\"\n[[converters]]\nname = \"ik\"\ntype = \"ik\"\nuser = \"B\"\n"
           "output = \"a\"\n[users.B]\nsource = \"clip\"\nclip = \"" +
           clip + "\"\n";
}

void expectValidateError(const std::string& file, int line, const std::string& needle) {
    const CliRun r = cli({"validate", file});
    EXPECT_EQ(r.code, 1) << r.out << r.err;
    EXPECT_NE(r.err.find(file + ":" + std::to_string(line) + ":"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(needle), std::string::npos) << r.err;
}

}  // namespace

TEST(ValidateReferencedFiles, UserClipsAreLoadedAsRunWould) {
    fs::create_directories(dir() / "clipdir.bvh");
    write("empty.bvh", "");
    write("text.bvh", "hello, this is not motion capture\n");
    expectValidateError(write("missing.toml", clipUser("missing.bvh")), 11, "no such file");
    expectValidateError(write("dir.toml", clipUser("clipdir.bvh")), 11, "is a directory");
    expectValidateError(write("zero.toml", clipUser("/dev/zero")), 11, "is not a regular file");
    expectValidateError(write("empty.toml", clipUser("empty.bvh")), 11, "empty.bvh");
    expectValidateError(write("text.toml", clipUser("text.bvh")), 11, "text.bvh");
}

TEST(ValidateReferencedFiles, HeadlessMotionAndTrackerRolesAreChecked) {
    const std::string headset =
        "version = 1\n[poses]\na = \"humanoid\"\n[[converters]]\nname = \"ik\"\ntype = \"ik\"\n"
        "user = \"A\"\noutput = \"a\"\n[users.A]\nsource = \"headset\"\n";
    expectValidateError(write("motion.toml", headset + "headless_motion = \"nowhere.bvh\"\n"), 11, "no such file");
    expectValidateError(write("motion2.toml", headset + "headless_motion = \"/dev/zero\"\n"), 11,
                        "unknown motion file type");
    expectValidateError(
        write("roles.toml", headset + "[xr]\ntracker_binds = { waist = \"Waist\", tail = \"Chest\" }\n"), 12,
        "unknown tracker role 'tail'");
    // A scripted motion file is read as the simulated runtime reads it: every error, at its own line.
    const std::string motion = write("walk_motion.toml", "version = 1\n[[device]]\nname = \"hed\"\n"
                                                         "keys = [ { t = 0.0, position = [0, 1, 0], euler = [0, 1, 0] } ]\n");
    const std::string uses = write("uses_motion.toml", headset + "headless_motion = \"walk_motion.toml\"\n");
    expectValidateError(uses, 11, "1 error(s) in");  // the device entry is skipped after its unknown name
    const CliRun r = cli({"validate", uses});
    EXPECT_NE(r.err.find(motion + ":3:8: error: device \"hed\": unknown device name"), std::string::npos) << r.err;
    write("walk_motion.toml", "version = 1\n[[device]]\nname = \"head\"\n"
                              "keys = [ { t = 0.0, position = [0, 1, 0], euler = [0, 1, 0] }, { t = 0.0, position = [0, 1] } ]\n");
    const CliRun two = cli({"validate", uses});
    EXPECT_EQ(two.code, 1) << two.err;
    EXPECT_NE(two.err.find("3 error(s) in"), std::string::npos) << two.err;
    EXPECT_NE(two.err.find(motion + ":4:43: error: device \"head\" key 1: 'euler' is not read any more"), std::string::npos)
        << two.err;
    EXPECT_NE(two.err.find("use rotation = [x, y, z] (Euler degrees)"), std::string::npos) << two.err;
    EXPECT_NE(two.err.find(motion + ":4:70: error: device \"head\" key 2: 't' must be greater"), std::string::npos) << two.err;
    EXPECT_NE(two.err.find(motion + ":4:86: error: device \"head\" key 2: 'position' must be [x, y, z]"), std::string::npos)
        << two.err;
}

TEST(ValidateReferencedFiles, AvatarModelFallbacksAndWarningsAreReported) {
    const std::string base = "version = 1\n[poses]\na = \"humanoid\"\n[[avatars]]\npose = \"a\"\n";
    // A missing model: run falls back to the mannequin, so validate warns (at the model line).
    const std::string missing = write("model.toml", base + "model = \"nobody.glb\"\n");
    const CliRun r = cli({"validate", missing});
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_NE(r.err.find(missing + ":6:"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("falls back to the mannequin"), std::string::npos) << r.err;
    EXPECT_NE(r.out.find("1 warning(s)"), std::string::npos) << r.out;

    // A bone_map entry naming a node the model lacks is reported at that entry.
    const fs::path model = dir() / "mannequin.glb";
    posesynth::avatars::WriteOptions wo;
    wo.binary = true;
    ASSERT_TRUE(
        posesynth::avatars::writeGltf(posesynth::avatars::makeMannequin(posesynth::core::humanoidLayout()), model, wo));
    const std::string mapped =
        write("bonemap.toml", base + "model = \"mannequin.glb\"\n[avatars.bone_map]\nHead = \"NoSuchNode\"\n");
    const CliRun m = cli({"validate", mapped});
    EXPECT_EQ(m.code, 0) << m.err;
    EXPECT_NE(m.err.find(mapped + ":8:"), std::string::npos) << m.err;
    EXPECT_NE(m.err.find("NoSuchNode"), std::string::npos) << m.err;
}

// Each model problem the loader survives is printed by validate as a warning at the `model` line,
// naming the problem (docs/avatars.md promises these warnings).
TEST(ValidateReferencedFiles, AvatarModelWarningsNameEachProblem) {
    namespace av = posesynth::avatars;
    const fs::path plain = dir() / "warn_base.gltf";
    av::WriteOptions text;
    text.binary = false;
    ASSERT_TRUE(av::writeGltf(av::makeMannequin(posesynth::core::humanoidLayout()), plain, text));
    std::ifstream in(plain, std::ios::binary);
    const nlohmann::json base = nlohmann::json::parse(in);
    const auto textured = [&](const std::string& uri, int index) {
        nlohmann::json j = base;
        j["images"] = nlohmann::json::array({{{"uri", uri}}});
        j["textures"] = nlohmann::json::array({{{"source", 0}}});
        for (auto& m : j["materials"]) m["pbrMetallicRoughness"]["baseColorTexture"] = {{"index", index}};
        return j;
    };
    write("warn_corrupt.png", "these bytes are not a PNG at all");
    std::string huge = {'\x89', 'P', 'N', 'G', '\r', '\n', '\x1a', '\n', 0, 0, 0, 13, 'I', 'H', 'D', 'R',
                        0, 0, 0x75, 0x30, 0, 0, 0x75, 0x30, 8, 6, 0, 0, 0, 0, 0, 0, 0};  // 30000 x 30000
    write("warn_huge.png", huge);
    nlohmann::json rigid = base;
    rigid.erase("skins");
    for (auto& n : rigid["nodes"]) n.erase("skin");
    for (auto& mesh : rigid["meshes"])
        for (auto& prim : mesh["primitives"]) {
            prim["attributes"].erase("JOINTS_0");
            prim["attributes"].erase("WEIGHTS_0");
        }
    av::AvatarModel zero = av::makeMannequin(posesynth::core::humanoidLayout());
    for (av::Primitive& p : zero.primitives)
        for (av::Vertex& v : p.vertices) v.weights = glm::vec4(0.0f);
    ASSERT_TRUE(av::writeGltf(zero, dir() / "warn_zero.gltf", text));

    struct Case {
        std::string model;
        std::string needle;
    };
    std::vector<Case> cases = {
        {"warn_devzero.gltf", "'/dev/zero') could not be loaded or decoded"},
        {"warn_corrupt.gltf", "'warn_corrupt.png'): not a decodable PNG or JPEG"},
        {"warn_huge.gltf", "PNG claims 30000x30000"},
        {"warn_index.gltf", "baseColorTexture 9 out of range"},
        {"warn_zero.gltf", "vertices have no weight"},
        {"warn_rigid.gltf", "the model has no skin"},
    };
    write("warn_devzero.gltf", textured("/dev/zero", 0).dump());
    write("warn_corrupt.gltf", textured("warn_corrupt.png", 0).dump());
    write("warn_huge.gltf", textured("warn_huge.png", 0).dump());
    write("warn_index.gltf", textured("warn_corrupt.png", 9).dump());
    write("warn_rigid.gltf", rigid.dump());
    for (const Case& c : cases) {
        const std::string toml = write(c.model + ".toml", "version = 1\n[poses]\na = \"humanoid\"\n[[avatars]]\npose = \"a\"\n"
                                                          "model = \"" + c.model + "\"\n");
        const CliRun r = cli({"validate", toml});
        EXPECT_EQ(r.code, 0) << c.model << "\n" << r.err;
        EXPECT_NE(r.err.find(toml + ":6:"), std::string::npos) << r.err;
        EXPECT_NE(r.err.find(c.needle), std::string::npos) << c.model << ": " << r.err;
        EXPECT_EQ(r.err.find("falls back to the mannequin"), std::string::npos) << r.err;  // the model itself is used
    }
}

TEST(CsvQuoting, NamesWithCommasQuotesAndNewlinesKeepElevenFields) {
    const std::string text =
        "version = 1\n[layouts.tail]\ngroups = [ { label = \"T\", joints = [ { name = \"Tail,1\" } ] } ]\n"
        "[poses]\n\"a,b\\\"c\" = \"humanoid\"\n\"two\\nlines\" = \"tail\"\n";
    const std::string csv = (dir() / "quoted.csv").string();
    const CliRun r = cli({"evaluate", write("quoted.toml", text), "--frames", "2", "--csv", csv});
    ASSERT_EQ(r.code, 0) << r.err;
    const auto table = posesynth::app::readCsv(csv);
    ASSERT_TRUE(table.isOk()) << table.message();
    EXPECT_EQ(table->tornRows, 0u);
    ASSERT_EQ(table->header.size(), 11u);
    size_t odd = 0, tail = 0;
    for (const auto& row : table->rows) {
        ASSERT_EQ(row.size(), 11u);
        odd += row[2] == "a,b\"c";
        tail += row[2] == "two\nlines" && row[3] == "Tail,1";
    }
    EXPECT_EQ(odd, 2u * 67u);
    EXPECT_EQ(tail, 2u);
    EXPECT_EQ(posesynth::app::csvField("a,b\"c"), "\"a,b\"\"c\"");
    EXPECT_EQ(posesynth::app::csvField("plain"), "plain");
}

TEST(CsvQuoting, ReaderDropsATornLastRowAndRejectsOtherDamage) {
    const auto torn = posesynth::app::parseCsv("a,b,c\n1,2,3\n4,5", "t.csv");
    ASSERT_TRUE(torn.isOk()) << torn.message();
    EXPECT_EQ(torn->rows.size(), 1u);
    EXPECT_EQ(torn->tornRows, 1u);
    const auto quoted = posesynth::app::parseCsv("a,b\n\"x,\"\"y\",2\n\"open", "q.csv");
    ASSERT_TRUE(quoted.isOk());
    ASSERT_EQ(quoted->rows.size(), 1u);
    EXPECT_EQ(quoted->rows[0][0], "x,\"y");
    EXPECT_EQ(quoted->tornRows, 1u);
    EXPECT_FALSE(posesynth::app::parseCsv("a,b\n1\n2,3\n", "bad.csv").isOk());  // a short row that is not the last
}

TEST(EvaluateLimits, NanAndUnholdableLengthsAreUsageErrors) {
    const std::string example = std::string(POSESYNTH_SOURCE_DIR) + "/config/experiments/delayed_self.toml";
    const std::string csv = (dir() / "huge.csv").string();
    EXPECT_EQ(cli({"evaluate", example, "--seconds", "nan", "--csv", csv}).code, 2);
    EXPECT_EQ(cli({"evaluate", example, "--rate", "nan", "--csv", csv}).code, 2);
    const CliRun huge = cli({"evaluate", example, "--seconds", "10000000", "--rate", "10000", "--csv", csv});
    EXPECT_EQ(huge.code, 2) << huge.err;
    EXPECT_NE(huge.err.find("more than 100000000"), std::string::npos) << huge.err;
    EXPECT_FALSE(fs::exists(csv));  // refused before anything was written
}

TEST(EvaluateLimits, AFullDiskIsAFailedWriteNotSuccess) {
    if (!fs::exists("/dev/full")) GTEST_SKIP() << "no /dev/full";
    const std::string example = std::string(POSESYNTH_SOURCE_DIR) + "/config/experiments/arm_only.toml";
    const CliRun r = cli({"evaluate", example, "--frames", "5", "--csv", "/dev/full"});
    EXPECT_EQ(r.code, 1);
    EXPECT_NE(r.err.find("No space left on device"), std::string::npos) << r.err;
}

// The recorder runs on the per-frame path of `posesynth run --record`: once its buffer has grown,
// writing (and flushing whole frames) allocates nothing.
TEST(CsvQuoting, WritingFramesAllocatesNothingInSteadyState) {
    auto loaded = posesynth::config::loadExperimentFile(std::string(POSESYNTH_SOURCE_DIR) +
                                                        "/config/experiments/delayed_self.toml");
    ASSERT_TRUE(loaded.ok());
    posesynth::core::Graph& graph = loaded.experiment->graph;
    std::vector<size_t> all(graph.poseCount());
    for (size_t i = 0; i < all.size(); ++i) all[i] = i;
    posesynth::app::PoseCsvWriter writer((dir() / "alloc.csv").string(), graph, all);
    ASSERT_TRUE(writer.ok()) << writer.error();
    uint64_t frame = 0;
    auto step = [&] {
        const posesynth::core::EvalContext context{double(frame) / 90.0, frame};
        graph.evaluate(context);
        writer.write(context);
        ++frame;
    };
    for (int i = 0; i < 300; ++i) step();  // grows the buffer past its first flush
    posesynth::test::AllocationCounter counter;
    for (int i = 0; i < 300; ++i) step();
    EXPECT_EQ(counter.stop(), 0u);
    EXPECT_TRUE(writer.close()) << writer.error();
    fs::remove(dir() / "alloc.csv");
}
