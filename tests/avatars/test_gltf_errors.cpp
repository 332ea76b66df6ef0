// Bad input to the glTF loader: missing / wrong / truncated / corrupted files, the broken samples
// that ship with assimp, generated structural errors, and a bounded random-mutation fuzz loop.
// Every case must end in a clear error naming the file (or a successful load), never a crash.

#include "posesynth/avatars/gltf.hpp"
#include "posesynth/avatars/procedural.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <unistd.h>

namespace {

namespace av = posesynth::avatars;
namespace core = posesynth::core;
namespace fs = std::filesystem;

const fs::path kSamples = "/usr/share/assimp/models/glTF2";

fs::path tempDir() {
    const fs::path d = fs::temp_directory_path() / ("posesynth_avatars_bad_" + std::to_string(::getpid()));
    fs::create_directories(d);
    return d;
}

std::vector<uint8_t> readBytes(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void writeBytes(const fs::path& p, const std::vector<uint8_t>& b) {
    std::ofstream out(p, std::ios::binary);
    out.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
}

// A valid skinned model written by writeGltf (small: the arm-only mannequin).
fs::path validModel(bool binary, core::LayoutPtr layout = core::leftArmLayout()) {
    const fs::path p = tempDir() / (std::string("valid_") + layout->name() + (binary ? ".glb" : ".gltf"));
    if (!fs::exists(p)) {
        av::WriteOptions o;
        o.binary = binary;
        EXPECT_TRUE(av::writeGltf(av::makeMannequin(layout), p, o));
    }
    return p;
}

av::LoadOptions armOptions() {
    av::LoadOptions o;
    o.layout = core::leftArmLayout();
    return o;
}

void expectError(const core::Result<av::AvatarModel>& r, const std::string& file, const std::string& what) {
    ASSERT_FALSE(r.isOk()) << "expected an error about '" << what << "' for " << file;
    EXPECT_NE(r.message().find(file), std::string::npos) << r.message();
    EXPECT_NE(r.message().find(what), std::string::npos) << r.message();
}

TEST(GltfErrors, MissingFileDirectoryEmptyAndNotGltf) {
    expectError(av::loadAvatar("/nonexistent/avatar.glb"), "/nonexistent/avatar.glb", "no such file");
    expectError(av::loadAvatar(tempDir()), tempDir().string(), "not a regular file");
    const fs::path empty = tempDir() / "empty.glb";
    writeBytes(empty, {});
    expectError(av::loadAvatar(empty), empty.string(), "empty file");
    const fs::path text = tempDir() / "notes.gltf";
    writeBytes(text, {'h', 'e', 'l', 'l', 'o'});
    expectError(av::loadAvatar(text), text.string(), "not a glTF file");
}

TEST(GltfErrors, TruncatedGlbAndBrokenJson) {
    const std::vector<uint8_t> glb = readBytes(validModel(true));
    ASSERT_GT(glb.size(), 1000u);
    ASSERT_TRUE(av::loadAvatarFromMemory(glb, "whole.glb", armOptions()).isOk());
    for (const size_t keep : {size_t{4}, size_t{12}, size_t{19}, size_t{100}, glb.size() / 2, glb.size() - 1}) {
        const std::vector<uint8_t> cut(glb.begin(), glb.begin() + static_cast<std::ptrdiff_t>(keep));
        expectError(av::loadAvatarFromMemory(cut, "cut.glb", armOptions()), "cut.glb", "glTF parse error");
    }
    const std::vector<uint8_t> text = readBytes(validModel(false));
    const std::vector<uint8_t> half(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(text.size() / 2));
    expectError(av::loadAvatarFromMemory(half, "half.gltf", armOptions()), "half.gltf", "glTF parse error");
}

// Structural errors made by editing a valid file's JSON.
TEST(GltfErrors, GeneratedStructuralErrorsNameTheElement) {
    const std::vector<uint8_t> bytes = readBytes(validModel(false));
    const nlohmann::json valid = nlohmann::json::parse(bytes.begin(), bytes.end());
    struct Case {
        const char* name;
        std::function<void(nlohmann::json&)> edit;
        const char* expect;
    };
    const std::vector<Case> cases = {
        {"indices_accessor", [](nlohmann::json& j) { j["meshes"][0]["primitives"][0]["indices"] = 9999; }, "indices accessor out of"},
        {"count_too_big", [](nlohmann::json& j) { j["accessors"][j["meshes"][0]["primitives"][0]["attributes"]["POSITION"].get<int>()]["count"] = 100000; }, "exceeds the bufferView"},
        {"count_one_more", [](nlohmann::json& j) {
             auto& a = j["accessors"][j["meshes"][0]["primitives"][0]["attributes"]["POSITION"].get<int>()];
             a["count"] = a["count"].get<int>() + 1;
         }, "elements need"},
        {"skin_joint", [](nlohmann::json& j) { j["skins"][0]["joints"][0] = 4242; }, "joint 0 is node 4242, out of range"},
        {"child", [](nlohmann::json& j) { j["nodes"][0]["children"].push_back(777); }, "has child 777, out of range"},
        {"two_parents", [](nlohmann::json& j) { j["nodes"][2]["children"].push_back(1); }, "is a child of both"},
        {"cycle", [](nlohmann::json& j) { j["nodes"][3]["children"].push_back(0); }, "recursive or cyclic"},
        {"material", [](nlohmann::json& j) { j["meshes"][0]["primitives"][0]["material"] = 55; }, "material 55 out of range"},
        {"ibm_type", [](nlohmann::json& j) { j["accessors"][j["skins"][0]["inverseBindMatrices"].get<int>()]["type"] = "VEC4"; }, "inverseBindMatrices"},
        {"joints_beyond_skin", [](nlohmann::json& j) { j["skins"][0]["joints"] = {j["skins"][0]["joints"][0], j["skins"][0]["joints"][1]}; }, "out of range (the skin has 2)"},
        {"normal_is_vec2", [](nlohmann::json& j) { j["meshes"][0]["primitives"][0]["attributes"]["NORMAL"] = j["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"]; }, "expected 3 components"},
        {"no_position", [](nlohmann::json& j) { j["meshes"][0]["primitives"][0]["attributes"].erase("POSITION"); }, "has no POSITION"},
    };
    for (const Case& c : cases) {
        nlohmann::json j = valid;
        c.edit(j);
        const std::string text = j.dump();
        const std::string name = std::string(c.name) + ".gltf";
        const auto r = av::loadAvatarFromMemory({reinterpret_cast<const uint8_t*>(text.data()), text.size()}, name, armOptions());
        expectError(r, name, c.expect);
    }
}

// Not errors: primitives without indices, triangle strips and fans are turned into triangle lists.
TEST(GltfErrors, NonIndexedStripAndFanPrimitivesLoad) {
    const std::vector<uint8_t> bytes = readBytes(validModel(false));
    const nlohmann::json valid = nlohmann::json::parse(bytes.begin(), bytes.end());
    const auto load = [](const nlohmann::json& j) {
        const std::string text = j.dump();
        return av::loadAvatarFromMemory({reinterpret_cast<const uint8_t*>(text.data()), text.size()}, "edited.gltf",
                                        armOptions());
    };
    const auto base = load(valid);
    ASSERT_TRUE(base.isOk()) << base.message();
    const size_t vertices = base->primitives[0].vertices.size();
    const size_t indices = base->primitives[0].indices.size();
    {
        nlohmann::json j = valid;
        j["meshes"][0]["primitives"][0].erase("indices");
        const auto r = load(j);
        ASSERT_TRUE(r.isOk()) << r.message();
        ASSERT_EQ(r->primitives[0].indices.size(), vertices / 3 * 3);
        for (size_t i = 0; i < r->primitives[0].indices.size(); ++i) EXPECT_EQ(r->primitives[0].indices[i], i);
    }
    for (const int mode : {5, 6}) {
        nlohmann::json j = valid;
        j["meshes"][0]["primitives"][0]["mode"] = mode;
        const auto r = load(j);
        ASSERT_TRUE(r.isOk()) << r.message();
        EXPECT_EQ(r->primitives[0].indices.size(), (indices - 2) * 3) << "mode " << mode;
    }
    {
        nlohmann::json j = valid;
        j["meshes"][0]["primitives"][0]["mode"] = 1;  // lines: skipped with a warning
        const auto r = load(j);
        ASSERT_TRUE(r.isOk()) << r.message();
        EXPECT_EQ(r->primitives.size(), base->primitives.size() - 1);
        bool warned = false;
        for (const std::string& w : r->warnings) warned |= w.find("mode 1") != std::string::npos;
        EXPECT_TRUE(warned);
    }
}

TEST(GltfErrors, SkinThatMapsOntoNoLayoutJoint) {
    av::LoadOptions o = armOptions();
    // The left-arm mannequin's bones are named after left_arm joints; the right arm has none of them.
    o.layout = core::rightArmLayout();
    expectError(av::loadAvatar(validModel(true), o), validModel(true).string(), "none of the skin's joints");
}

TEST(GltfErrors, TheAppFallbackIsTheMannequinWithTheMessage) {
    const av::LoadedAvatar a = av::loadAvatarOrMannequin("/nonexistent/avatar.vrm", armOptions());
    EXPECT_TRUE(a.fallback);
    EXPECT_EQ(a.model.mappingSource, "procedural");
    EXPECT_EQ(a.model.layout, core::leftArmLayout());
    EXPECT_NE(a.message.find("/nonexistent/avatar.vrm: no such file"), std::string::npos) << a.message;
    const av::LoadedAvatar b = av::loadAvatarOrMannequin(validModel(true), armOptions());
    EXPECT_FALSE(b.fallback);
    EXPECT_EQ(b.model.mappingSource, "names");
}

TEST(GltfErrors, AssimpBrokenSamples) {
    if (!fs::exists(kSamples)) GTEST_SKIP() << "assimp-testmodels not installed";
    struct Sample {
        const char* rel;
        const char* expect;  // nullptr: may load; an error must still name the file
    };
    const std::vector<Sample> samples = {
        {"IndexOutOfRange/IndexOutOfRange.gltf", "out of range"},
        {"IndexOutOfRange/AllIndicesOutOfRange.gltf", "out of range"},
        {"MissingBin/BoxTextured.gltf", ""},
        {"RecursiveNodes/RecursiveNodes.gltf", "recursive or cyclic"},
        {"BoxWithInfinites-glTF-Binary/BoxWithInfinites.glb", "not finite"},
        {"TestNoRootNode/NoScene.gltf", "no triangle mesh"},
        {"TestNoRootNode/SceneWithoutNodes.gltf", "no triangle mesh"},
        {"SchemaFailures/sceneWrongType.gltf", nullptr},
        {"wrongTypes/badArray.gltf", nullptr},
        {"wrongTypes/badExtension.gltf", nullptr},
        {"wrongTypes/badNumber.gltf", nullptr},
        {"wrongTypes/badObject.gltf", nullptr},
        {"wrongTypes/badString.gltf", nullptr},
        {"wrongTypes/badUint.gltf", nullptr},
        {"IncorrectVertexArrays/Cube.gltf", nullptr},
    };
    for (const Sample& s : samples) {
        const fs::path file = kSamples / s.rel;
        if (!fs::exists(file)) continue;
        const auto r = av::loadAvatar(file);
        if (s.expect) {
            expectError(r, file.string(), s.expect);
        } else if (!r.isOk()) {
            EXPECT_NE(r.message().find(file.string()), std::string::npos) << r.message();
        }
        if (!r.isOk()) std::printf("%s -> %s\n", s.rel, r.message().c_str());
    }
    // BoxBadNormals: loads; every normal unit length
    const fs::path bad = kSamples / "BoxBadNormals-glTF-Binary/BoxBadNormals.glb";
    if (fs::exists(bad)) {
        const auto r = av::loadAvatar(bad);
        ASSERT_TRUE(r.isOk()) << r.message();
        for (const auto& p : r->primitives)
            for (const auto& v : p.vertices) EXPECT_NEAR(glm::length(v.normal), 1.0f, 1e-4f);
    }
}

// Bounded random mutations of a valid .glb and .gltf through the load entry point: each either
// loads or fails with a message naming the buffer.
TEST(GltfErrors, FuzzMutatedBuffersNeverCrash) {
    std::mt19937 rng(12345);
    int loaded = 0, failed = 0;
    for (const bool binary : {true, false}) {
        const std::vector<uint8_t> valid = readBytes(validModel(binary));
        for (int i = 0; i < 1000; ++i) {
            std::vector<uint8_t> b = valid;
            const int kind = static_cast<int>(rng() % 4);
            if (kind == 0) {  // flip a few random bytes
                for (int k = 1 + static_cast<int>(rng() % 8); k > 0; --k) b[rng() % b.size()] = static_cast<uint8_t>(rng());
            } else if (kind == 1) {  // truncate
                b.resize(rng() % b.size());
            } else if (kind == 2) {  // digits -> other digits (indices, counts, offsets out of range)
                for (int k = 1 + static_cast<int>(rng() % 4); k > 0; --k) {
                    const size_t at = rng() % b.size();
                    for (size_t s = at; s < b.size() && s < at + 64; ++s)
                        if (b[s] >= '0' && b[s] <= '9') {
                            b[s] = static_cast<uint8_t>('0' + rng() % 10);
                            break;
                        }
                }
            } else {  // overwrite a 4-byte word (GLB lengths, binary data) with a random value
                const size_t at = rng() % (b.size() - 4);
                const uint32_t v = rng() % 3 == 0 ? 0xffffffffu : static_cast<uint32_t>(rng());
                std::memcpy(&b[at], &v, 4);
            }
            const std::string name = "fuzz" + std::to_string(i) + (binary ? ".glb" : ".gltf");
            const auto r = av::loadAvatarFromMemory(b, name, armOptions());
            if (r.isOk()) {
                ++loaded;
                EXPECT_FALSE(r->primitives.empty());
            } else {
                ++failed;
                EXPECT_EQ(r.message().rfind(name, 0), 0u) << r.message();
            }
        }
    }
    std::printf("fuzz: %d loaded, %d rejected\n", loaded, failed);
    EXPECT_GT(failed, 0);
    EXPECT_GT(loaded, 0);
}

}  // namespace

// Issue 12: inputs that used to crash or were accepted silently.
TEST(GltfErrors, DeeplyNestedJsonIsRefusedBeforeTinygltfRecursesIntoIt) {
    // 20 000 nested arrays in a node's extras overflowed the stack inside tinygltf (SIGSEGV).
    const std::string deep = "{\"asset\":{\"version\":\"2.0\"},\"nodes\":[{\"extras\":" + std::string(20000, '[') +
                             std::string(20000, ']') + "}]}";
    const auto r = av::loadAvatarFromMemory({reinterpret_cast<const uint8_t*>(deep.data()), deep.size()}, "deep.gltf", armOptions());
    expectError(r, "deep.gltf", "nested more than 256 levels");
    // Brackets inside strings do not count.
    nlohmann::json j = nlohmann::json::parse(readBytes(validModel(false)));
    j["nodes"][0]["name"] = std::string(1000, '[');
    const std::string text = j.dump();
    EXPECT_TRUE(av::loadAvatarFromMemory({reinterpret_cast<const uint8_t*>(text.data()), text.size()}, "s.gltf", armOptions()).isOk());
}

TEST(GltfErrors, GlbContainerVersionOtherThanTwoIsAnError) {
    std::vector<uint8_t> glb = readBytes(validModel(true));
    glb[4] = 7;  // the header's version field (little-endian uint32 at byte 4)
    expectError(av::loadAvatarFromMemory(glb, "v7.glb", armOptions()), "v7.glb", "container version 7");
}

TEST(GltfErrors, VrmBoneNodeIndexOutOfIntRangeIsIgnoredWithAWarning) {
    nlohmann::json j = nlohmann::json::parse(readBytes(validModel(false)));
    j["extensionsUsed"] = {"VRM"};
    nlohmann::json bones = nlohmann::json::array();
    bones.push_back({{"bone", "leftHand"}, {"node", 1e300}});
    // The real bones too (VRM bone = the node's name with a lower-case first letter), so that the
    // model still maps and its warnings can be read.
    for (size_t n = 0; n < j["nodes"].size(); ++n) {
        std::string bone = j["nodes"][n].value("name", "");
        if (bone.empty() || bone == "LeftHand") continue;
        bone[0] = static_cast<char>(std::tolower(static_cast<unsigned char>(bone[0])));
        bones.push_back({{"bone", bone}, {"node", n}});
    }
    j["extensions"]["VRM"]["humanoid"]["humanBones"] = bones;
    const std::string text = j.dump();
    // Under the sanitizer build (float-cast-overflow) a direct cast of 1e300 to int aborts here.
    const auto r = av::loadAvatarFromMemory({reinterpret_cast<const uint8_t*>(text.data()), text.size()}, "vrm.gltf", armOptions());
    ASSERT_TRUE(r.isOk()) << r.message();
    bool warned = false;
    for (const std::string& w : r->warnings) warned = warned || w.find("has node index 1e+300, not a node index") != std::string::npos;
    EXPECT_TRUE(warned);
}

// Avatar model warnings (issue 12): each problem loads the model (a texture falls back to the
// material colour, a weightless vertex to the first joint) and says what was wrong.
namespace {

// The left-arm mannequin as .gltf JSON with its base colour texture taken from image `image`
// (texture `textureIndex`); written next to an external PNG if one is given.
nlohmann::json texturedModel(const nlohmann::json& image, int textureIndex = 0) {
    nlohmann::json j = nlohmann::json::parse(readBytes(validModel(false)));
    j["images"] = nlohmann::json::array({image});
    j["textures"] = nlohmann::json::array({{{"source", 0}}});
    for (auto& m : j["materials"]) m["pbrMetallicRoughness"]["baseColorTexture"] = {{"index", textureIndex}};
    return j;
}

av::AvatarModel loadWithWarnings(const nlohmann::json& j, const std::string& name) {
    const fs::path p = tempDir() / name;
    std::ofstream(p, std::ios::binary) << j.dump();
    auto r = av::loadAvatar(p, armOptions());
    EXPECT_TRUE(r.isOk()) << r.message();
    return r.isOk() ? std::move(r.value()) : av::AvatarModel{};
}

bool warns(const av::AvatarModel& m, const std::string& needle) {
    for (const std::string& w : m.warnings)
        if (w.find(needle) != std::string::npos) return true;
    return false;
}

std::string warningList(const av::AvatarModel& m) {
    std::string s;
    for (const std::string& w : m.warnings) s += w + "\n";
    return s;
}

// A PNG signature and IHDR chunk claiming w x h RGBA pixels, and no pixel data.
std::vector<uint8_t> pngHeader(uint32_t w, uint32_t h) {
    std::vector<uint8_t> b = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n', 0, 0, 0, 13, 'I', 'H', 'D', 'R'};
    for (const uint32_t v : {w, h})
        for (int s = 24; s >= 0; s -= 8) b.push_back(static_cast<uint8_t>(v >> s));
    for (const uint8_t v : {8, 6, 0, 0, 0, 0, 0, 0, 0}) b.push_back(v);  // depth, colour type, ..., CRC
    return b;
}

}  // namespace

TEST(GltfModelWarnings, ImageUriDevZeroIsNotReadAndWarns) {
    const av::AvatarModel m = loadWithWarnings(texturedModel({{"uri", "/dev/zero"}}), "devzero.gltf");
    EXPECT_TRUE(m.textures.empty());
    EXPECT_TRUE(warns(m, "'/dev/zero'") && warns(m, "could not be loaded or decoded")) << warningList(m);
}

TEST(GltfModelWarnings, CorruptPngKeepsTheModelAndWarns) {
    const std::string bytes = "these bytes are not a PNG at all";
    writeBytes(tempDir() / "corrupt.png", {bytes.begin(), bytes.end()});
    const av::AvatarModel m = loadWithWarnings(texturedModel({{"uri", "corrupt.png"}}), "corrupt_png.gltf");
    EXPECT_FALSE(m.primitives.empty());
    EXPECT_TRUE(m.textures.empty());
    EXPECT_TRUE(warns(m, "'corrupt.png'") && warns(m, "not a decodable PNG or JPEG")) << warningList(m);
}

TEST(GltfModelWarnings, HugePngIsNotDecodedAndWarns) {
    writeBytes(tempDir() / "huge.png", pngHeader(30000, 30000));
    const av::AvatarModel m = loadWithWarnings(texturedModel({{"uri", "huge.png"}}), "huge_png.gltf");
    EXPECT_TRUE(m.textures.empty());
    EXPECT_TRUE(warns(m, "'huge.png'") && warns(m, "30000x30000")) << warningList(m);
}

TEST(GltfModelWarnings, TextureIndexPastTheEndWarns) {
    const av::AvatarModel m = loadWithWarnings(texturedModel({{"uri", "/dev/zero"}}, 3), "texindex.gltf");
    EXPECT_TRUE(m.textures.empty());
    EXPECT_TRUE(warns(m, "baseColorTexture 3 out of range")) << warningList(m);
}

TEST(GltfModelWarnings, AllZeroSkinWeightsWarn) {
    av::AvatarModel zero = av::makeMannequin(core::leftArmLayout());
    size_t vertices = 0;
    for (av::Primitive& p : zero.primitives)
        for (av::Vertex& v : p.vertices) {
            v.weights = glm::vec4(0.0f);
            ++vertices;
        }
    const fs::path p = tempDir() / "zero_weights.glb";
    av::WriteOptions o;
    o.binary = true;
    ASSERT_TRUE(av::writeGltf(zero, p, o));
    const auto r = av::loadAvatar(p, armOptions());
    ASSERT_TRUE(r.isOk()) << r.message();
    EXPECT_TRUE(warns(r.value(), "vertices have no weight")) << warningList(r.value());
    EXPECT_GT(vertices, 0u);
}

TEST(GltfModelWarnings, RigidModelWithoutSkinWarns) {
    nlohmann::json j = nlohmann::json::parse(readBytes(validModel(false)));
    j.erase("skins");
    for (auto& n : j["nodes"]) n.erase("skin");
    for (auto& mesh : j["meshes"])
        for (auto& prim : mesh["primitives"]) {
            prim["attributes"].erase("JOINTS_0");
            prim["attributes"].erase("WEIGHTS_0");
        }
    const av::AvatarModel m = loadWithWarnings(j, "rigid.gltf");
    EXPECT_TRUE(warns(m, "the model has no skin")) << warningList(m);
}
