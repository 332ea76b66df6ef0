// glTF / VRM loading: real round trips through tinygltf of a skinned humanoid with other
// proportions, bone axes, an A-pose and VRM 0.x's -Z facing; VRM 0 / VRM 1 / Mixamo-name / override
// mapping; the assimp sample files (skinned, textured).

#include "posesynth/avatars/bvh_humanoid.hpp"
#include "posesynth/avatars/gltf.hpp"
#include "posesynth/avatars/poser.hpp"
#include "posesynth/avatars/procedural.hpp"

#include "test_models.hpp"

#include <glm/geometric.hpp>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <unistd.h>

namespace {

namespace av = posesynth::avatars;
namespace core = posesynth::core;
namespace test = posesynth::test;
namespace fs = std::filesystem;
using av::AvatarModel;
using av::AvatarPoser;

const fs::path kSamples = "/usr/share/assimp/models/glTF2";

fs::path tempDir() {
    const fs::path d = fs::temp_directory_path() / ("posesynth_avatars_gltf_" + std::to_string(::getpid()));
    fs::create_directories(d);
    return d;
}

// Node names no naming scheme knows, so only the VRM extension can map the skeleton.
void anonymise(AvatarModel& m) {
    for (size_t n = 0; n < m.nodes.size(); ++n) m.nodes[n].name = "bone_" + std::to_string(n * 7 + 3);
}

size_t mappedCount(const AvatarModel& m) {
    size_t n = 0;
    for (const int32_t k : m.nodeOfJoint) n += k >= 0;
    return n;
}

AvatarModel loadOk(const fs::path& p, const av::LoadOptions& o = {}) {
    core::Result<AvatarModel> r = av::loadAvatar(p, o);
    EXPECT_TRUE(r.isOk()) << r.message();
    return r.isOk() ? std::move(r.value()) : AvatarModel{};
}

// The loaded model, driven by random Poses, keeps the mannequin's bone directions.
void expectDrivenLikeTheMannequin(const AvatarModel& loaded, int minBones = 40) {
    const AvatarModel mannequin = av::makeMannequin(core::humanoidLayout());
    AvatarPoser pm(mannequin), pl(loaded);
    for (unsigned seed = 20; seed < 24; ++seed) {
        const core::Pose pose = test::randomPose(core::humanoidLayout(), seed, 45.0f);
        pm.computeNodeWorld(pose);
        pl.computeNodeWorld(pose);
        test::expectSameBoneDirections(pm, mannequin, pl, loaded, 1.0f, minBones);
    }
}

// Identity Pose without rest alignment = the bind pose: every palette entry is the identity.
void expectIdentityIsBind(const AvatarModel& loaded) {
    av::PoserOptions o;
    o.alignRestPose = false;
    AvatarPoser p(loaded, o);
    std::vector<glm::mat4> palette(p.paletteSize());
    p.computePalette(core::Pose::rest(core::humanoidLayout()), palette);
    for (size_t k = 0; k < palette.size(); ++k)
        for (int c = 0; c < 4; ++c)
            for (int r = 0; r < 4; ++r)
                ASSERT_NEAR(palette[k][c][r], c == r ? 1.0f : 0.0f, 1e-4f) << "skin joint " << k;
}

TEST(Gltf, MannequinRoundTripGltfAndGlb) {
    const AvatarModel m = av::makeMannequin(core::humanoidLayout());
    for (const bool binary : {false, true}) {
        const fs::path path = tempDir() / (binary ? "mannequin.glb" : "mannequin.gltf");
        av::WriteOptions wo;
        wo.binary = binary;
        ASSERT_TRUE(av::writeGltf(m, path, wo)) << path;
        const AvatarModel back = loadOk(path);
        EXPECT_EQ(back.mappingSource, "names");  // the layout's own joint names
        EXPECT_EQ(mappedCount(back), core::humanoidLayout()->jointCount());
        EXPECT_EQ(back.nodes.size(), m.nodes.size() + 2);  // + synthetic root, + the mesh node
        EXPECT_EQ(back.skinJoints.size(), m.skinJoints.size());
        ASSERT_EQ(back.primitives.size(), m.primitives.size());
        for (size_t p = 0; p < m.primitives.size(); ++p) {
            EXPECT_EQ(back.primitives[p].vertices.size(), m.primitives[p].vertices.size());
            EXPECT_EQ(back.primitives[p].indices, m.primitives[p].indices);
            EXPECT_EQ(back.materials[back.primitives[p].material].baseColor, m.materials[m.primitives[p].material].baseColor);
        }
        EXPECT_LT(glm::length(back.boundsMin - m.boundsMin) + glm::length(back.boundsMax - m.boundsMax), 1e-5f);
        expectIdentityIsBind(back);
        // and it poses exactly like the original: every joint at the same world position
        AvatarPoser pa(m), pb(back);
        const core::Pose pose = test::randomPose(core::humanoidLayout(), 5, 60.0f);
        pa.computeNodeWorld(pose);
        pb.computeNodeWorld(pose);
        for (size_t j = 0; j < m.nodeOfJoint.size(); ++j)
            EXPECT_LT(glm::length(test::nodePos(pa, m.nodeOfJoint[j]) - test::nodePos(pb, back.nodeOfJoint[j])), 1e-4f);
    }
}

TEST(Gltf, TexturesRoundTripAsPng) {
    AvatarModel m = av::makeMannequin(core::leftArmLayout());
    av::Texture t;
    t.width = 3;
    t.height = 2;
    t.rgba = {255, 0, 0, 255, 0, 255, 0, 255, 0, 0, 255, 255, 10, 20, 30, 128, 200, 100, 50, 0, 1, 2, 3, 4};
    m.textures.push_back(t);
    m.materials[1].baseColorTexture = 0;
    for (const bool binary : {false, true}) {
        const fs::path path = tempDir() / (binary ? "textured.glb" : "textured.gltf");
        av::WriteOptions wo;
        wo.binary = binary;
        ASSERT_TRUE(av::writeGltf(m, path, wo));
        av::LoadOptions o;
        o.layout = core::leftArmLayout();
        const AvatarModel back = loadOk(path, o);
        ASSERT_EQ(back.textures.size(), 1u);
        EXPECT_EQ(back.textures[0].width, 3u);
        EXPECT_EQ(back.textures[0].height, 2u);
        EXPECT_EQ(back.textures[0].rgba, t.rgba);
        EXPECT_EQ(back.materials[1].baseColorTexture, 0);
        EXPECT_EQ(back.materials[0].baseColorTexture, -1);
    }
}

TEST(Gltf, Vrm0FacingMinusZWithOtherAxesAndAPoseIsTurnedAndRetargeted) {
    test::VariantOptions vo;
    vo.aPoseDegrees = 35.0f;
    AvatarModel m = test::variantHumanoid(vo);
    anonymise(m);
    av::bakeRootTransform(m, glm::angleAxis(glm::radians(180.0f), glm::vec3(0, 1, 0)), 1.0f);  // VRM 0.x faces -Z
    ASSERT_LT(m.boundsMin.x, -0.5f);
    const fs::path path = tempDir() / "variant_vrm0.vrm";
    av::WriteOptions wo;
    wo.humanoid = av::HumanoidExtension::Vrm0;
    wo.binary = true;
    ASSERT_TRUE(av::writeGltf(m, path, wo));
    const AvatarModel back = loadOk(path);
    EXPECT_EQ(back.mappingSource, "vrm0");
    // VRM has no bones for finger tips and ToesEnd: 65 - 10 - 2
    EXPECT_EQ(mappedCount(back), 53u);
    // turned to face +Z: the left hand is on +X again, the toes point to +Z
    AvatarPoser p(back);
    p.computeNodeWorld(core::Pose::rest(core::humanoidLayout()));
    const core::PoseLayout& h = *core::humanoidLayout();
    EXPECT_GT(test::nodePos(p, back.nodeOfJoint[*h.findJoint("LeftHand")]).x, 0.5f);
    EXPECT_GT(test::nodePos(p, back.nodeOfJoint[*h.findJoint("LeftToes")]).z, 0.05f);
    expectIdentityIsBind(back);
    expectDrivenLikeTheMannequin(back);
    // LoadOptions::facing overrides the VRM 0 rule
    av::LoadOptions keep;
    keep.facing = av::ModelFacing::PlusZ;
    const AvatarModel asIs = loadOk(path, keep);
    av::PoserOptions raw;
    raw.alignRestPose = false;  // (alignment would swing the arms onto the layout's +X / -X)
    AvatarPoser q(asIs, raw);
    q.computeNodeWorld(core::Pose::rest(core::humanoidLayout()));
    EXPECT_LT(test::nodePos(q, asIs.nodeOfJoint[*h.findJoint("LeftHand")]).x, -0.5f);
    EXPECT_LT(test::nodePos(q, asIs.nodeOfJoint[*h.findJoint("LeftToes")]).z, -0.05f);
}

// Several skins (VRM files have one per mesh) merge into one skin-joint list; identical
// (node, inverse bind) pairs are shared.
TEST(Gltf, SeveralSkinsMerge) {
    const AvatarModel m = av::makeMannequin(core::leftArmLayout());
    const fs::path path = tempDir() / "one_skin.gltf";
    ASSERT_TRUE(av::writeGltf(m, path));
    std::ifstream in(path);
    nlohmann::json j = nlohmann::json::parse(in);
    // skin 1: a copy of skin 0; skin 2: skin 0's joints reversed, no inverse binds (identity)
    j["skins"].push_back(j["skins"][0]);
    nlohmann::json reversed = nlohmann::json::array();
    for (auto it = j["skins"][0]["joints"].rbegin(); it != j["skins"][0]["joints"].rend(); ++it) reversed.push_back(*it);
    j["skins"].push_back({{"joints", reversed}});
    const int meshNode = static_cast<int>(j["nodes"].size()) - 1;
    ASSERT_EQ(j["nodes"][meshNode]["skin"], 0);
    for (const int skin : {1, 2}) {
        nlohmann::json node = j["nodes"][meshNode];
        node["skin"] = skin;
        j["nodes"].push_back(node);
        j["scenes"][0]["nodes"].push_back(static_cast<int>(j["nodes"].size()) - 1);
    }
    const std::string text = j.dump();
    av::LoadOptions o;
    o.layout = core::leftArmLayout();
    const auto r = av::loadAvatarFromMemory({reinterpret_cast<const uint8_t*>(text.data()), text.size()}, "three_skins.gltf", o);
    ASSERT_TRUE(r.isOk()) << r.message();
    const size_t n = m.skinJoints.size(), prims = m.primitives.size();
    ASSERT_EQ(r->primitives.size(), 3 * prims);
    // skins 0 and 1 share their joints; skin 2 adds one per joint except the shoulder, whose inverse
    // bind is the identity already (it rests at the origin)
    EXPECT_EQ(r->skinJoints.size(), n + (n - 1));
    for (size_t p = 0; p < prims; ++p)
        for (size_t v = 0; v < m.primitives[p].vertices.size(); v += 5) {
            const auto nodeOf = [&](size_t prim) {
                return r->skinJoints[r->primitives[prim].vertices[v].joints.x].node;
            };
            EXPECT_EQ(nodeOf(p), nodeOf(p + prims));
            const uint32_t local = m.primitives[p].vertices[v].joints.x;  // writer: skin joint k = joint k
            const std::string expected = m.nodes[m.skinJoints[n - 1 - local].node].name;
            EXPECT_EQ(r->nodes[nodeOf(p + 2 * prims)].name, expected);
        }
}

TEST(Gltf, Vrm1MapsMetacarpalThumbsAndKeepsFacing) {
    AvatarModel m = test::variantHumanoid();
    anonymise(m);
    const fs::path path = tempDir() / "variant_vrm1.gltf";
    av::WriteOptions wo;
    wo.humanoid = av::HumanoidExtension::Vrm1;
    ASSERT_TRUE(av::writeGltf(m, path, wo));
    const AvatarModel back = loadOk(path);
    EXPECT_EQ(back.mappingSource, "vrm1");
    EXPECT_EQ(mappedCount(back), 53u);
    const core::PoseLayout& h = *core::humanoidLayout();
    const size_t meta = *h.findJoint("LeftThumbMetacarpal");
    ASSERT_GE(back.nodeOfJoint[meta], 0);
    EXPECT_EQ(back.nodes[static_cast<size_t>(back.nodeOfJoint[meta])].name,
              m.nodes[static_cast<size_t>(m.nodeOfJoint[meta])].name);
    expectIdentityIsBind(back);
    expectDrivenLikeTheMannequin(back);
}

TEST(Gltf, VrmBoneNameTables) {
    EXPECT_EQ(av::layoutJointFromVrmBone("leftThumbProximal", 0), "LeftThumbMetacarpal");
    EXPECT_EQ(av::layoutJointFromVrmBone("leftThumbIntermediate", 0), "LeftThumbProximal");
    EXPECT_EQ(av::layoutJointFromVrmBone("rightThumbDistal", 0), "RightThumbDistal");
    EXPECT_EQ(av::layoutJointFromVrmBone("leftThumbMetacarpal", 1), "LeftThumbMetacarpal");
    EXPECT_EQ(av::layoutJointFromVrmBone("leftThumbMetacarpal", 0), "");  // not a VRM 0 bone
    EXPECT_EQ(av::layoutJointFromVrmBone("upperChest", 1), "UpperChest");
    EXPECT_EQ(av::layoutJointFromVrmBone("leftEye", 1), "");
    EXPECT_EQ(av::vrmBoneFromLayoutJoint("RightThumbMetacarpal", 0), "rightThumbProximal");
    EXPECT_EQ(av::vrmBoneFromLayoutJoint("LeftIndexTip", 1), "");
    EXPECT_EQ(av::vrmBoneFromLayoutJoint("LeftToesEnd", 0), "");
    EXPECT_EQ(av::vrmBoneFromLayoutJoint("Hips", 0), "hips");
    // every VRM-mappable humanoid joint round-trips
    const core::PoseLayout& h = *core::humanoidLayout();
    for (int v = 0; v <= 1; ++v)
        for (size_t j = 0; j < h.jointCount(); ++j) {
            const std::string bone = av::vrmBoneFromLayoutJoint(h.jointName(j), v);
            if (!bone.empty()) {
                EXPECT_EQ(av::layoutJointFromVrmBone(bone, v), h.jointName(j));
            }
        }
}

TEST(Gltf, MixamoNamesMapThroughTheSharedNamingTable) {
    AvatarModel m = test::variantHumanoid();
    anonymise(m);
    const av::HumanoidNamingScheme* mixamo = nullptr;
    for (const auto& s : av::humanoidNamingSchemes())
        if (s.name == "mixamo") mixamo = &s;
    ASSERT_NE(mixamo, nullptr);
    const core::PoseLayout& h = *core::humanoidLayout();
    for (const auto& [joint, names] : mixamo->candidates)
        m.nodes[static_cast<size_t>(m.nodeOfJoint[*h.findJoint(joint)])].name = "mixamorig:" + names.front();
    const fs::path path = tempDir() / "mixamo.glb";
    av::WriteOptions wo;
    wo.binary = true;
    ASSERT_TRUE(av::writeGltf(m, path, wo));
    const AvatarModel back = loadOk(path);
    EXPECT_EQ(back.mappingSource, "names:mixamo");
    EXPECT_EQ(mappedCount(back), mixamo->candidates.size());
    EXPECT_EQ(back.nodes[static_cast<size_t>(back.nodeOfJoint[*h.findJoint("LeftUpperArm")])].name, "mixamorig:LeftArm");
    expectDrivenLikeTheMannequin(back, 20);  // 22 mapped joints: 21 bones
}

TEST(Gltf, OverridesMapRenamedBones) {
    AvatarModel m = av::makeMannequin(core::humanoidLayout());
    const core::PoseLayout& h = *core::humanoidLayout();
    m.nodes[*h.findJoint("LeftUpperArm")].name = "shoulder_thing_L";
    const fs::path path = tempDir() / "renamed.gltf";
    ASSERT_TRUE(av::writeGltf(m, path));
    const AvatarModel plain = loadOk(path);
    EXPECT_EQ(plain.nodeOfJoint[*h.findJoint("LeftUpperArm")], -1);
    av::LoadOptions o;
    o.jointOverrides["LeftUpperArm"] = "shoulder_thing_L";
    const AvatarModel over = loadOk(path, o);
    EXPECT_EQ(over.mappingSource, "names+overrides");
    EXPECT_EQ(over.nodes[static_cast<size_t>(over.nodeOfJoint[*h.findJoint("LeftUpperArm")])].name, "shoulder_thing_L");
    // overrides naming a joint or node that does not exist are errors that say which
    av::LoadOptions badJoint;
    badJoint.jointOverrides["LeftWing"] = "Hips";
    const auto r1 = av::loadAvatar(path, badJoint);
    ASSERT_FALSE(r1.isOk());
    EXPECT_NE(r1.message().find("LeftWing"), std::string::npos) << r1.message();
    av::LoadOptions badNode;
    badNode.jointOverrides["Hips"] = "pelvis_does_not_exist";
    const auto r2 = av::loadAvatar(path, badNode);
    ASSERT_FALSE(r2.isOk());
    EXPECT_NE(r2.message().find("pelvis_does_not_exist"), std::string::npos) << r2.message();
}

TEST(Gltf, AssimpSimpleSkinNeedsOverridesAndThenPoses) {
    const fs::path file = kSamples / "simple_skin/simple_skin.gltf";
    if (!fs::exists(file)) GTEST_SKIP() << "assimp-testmodels not installed";
    const auto bad = av::loadAvatar(file);
    ASSERT_FALSE(bad.isOk());
    EXPECT_NE(bad.message().find("none of the skin's joints"), std::string::npos) << bad.message();
    EXPECT_NE(bad.message().find("simple_skin.gltf"), std::string::npos);
    av::LoadOptions o;
    o.jointOverrides = {{"Hips", "node1"}, {"Spine", "node2"}};
    const AvatarModel m = loadOk(file, o);
    ASSERT_EQ(m.skinJoints.size(), 2u);
    ASSERT_EQ(m.primitives.size(), 1u);
    EXPECT_EQ(m.primitives[0].vertices.size(), 10u);
    for (const av::Vertex& v : m.primitives[0].vertices) {
        EXPECT_NEAR(v.weights.x + v.weights.y + v.weights.z + v.weights.w, 1.0f, 1e-5f);
        EXPECT_NEAR(glm::length(v.normal), 1.0f, 1e-4f);  // computed: the file has none
    }
    // This file's inverse bind matrices are translate(-0.5, -1, 0) while its joints rest at
    // (0, 1, 0): its node rest pose shows the mesh shifted by -0.5 in x. The identity Pose shows
    // exactly that (what any glTF viewer shows), and bending "Spine" (node 2) moves only the top.
    AvatarPoser p(m);
    const auto skin = [&](const std::vector<glm::mat4>& palette, const av::Vertex& v) {
        glm::vec4 s{0.0f};
        for (int k = 0; k < 4; ++k) s += v.weights[k] * (palette[v.joints[k]] * glm::vec4(v.position, 1.0f));
        return glm::vec3(s);
    };
    std::vector<glm::mat4> rest(p.paletteSize());
    p.computePalette(core::Pose::rest(core::humanoidLayout()), rest);
    for (const av::Vertex& v : m.primitives[0].vertices)
        EXPECT_LT(glm::length(skin(rest, v) - (v.position + glm::vec3(-0.5f, 0.0f, 0.0f))), 1e-5f);
    core::Pose pose = core::Pose::rest(core::humanoidLayout());
    pose.joints[1] = core::quatFromEulerDegrees({0.0f, 0.0f, 60.0f});
    std::vector<glm::mat4> palette(p.paletteSize());
    p.computePalette(pose, palette);
    for (const av::Vertex& v : m.primitives[0].vertices) {
        const glm::vec3 s = skin(palette, v) - glm::vec3(-0.5f, 0.0f, 0.0f);
        if (v.position.y < 0.5f) {
            EXPECT_LT(glm::length(glm::vec3(s) - v.position), 1e-5f);
        }
        if (v.position.y > 1.9f) {
            EXPECT_GT(glm::length(glm::vec3(s) - v.position), 0.3f);
        }
    }
}

TEST(Gltf, AssimpBoxTexturedIsARigidModelWithItsTexture) {
    for (const char* rel : {"BoxTextured-glTF/BoxTextured.gltf", "BoxTextured-glTF-Binary/BoxTextured.glb",
                            "BoxTextured-glTF-Embedded/BoxTextured.gltf"}) {
        const fs::path file = kSamples / rel;
        if (!fs::exists(file)) GTEST_SKIP() << "assimp-testmodels not installed";
        const AvatarModel m = loadOk(file);
        EXPECT_EQ(m.mappingSource, "root") << rel;
        EXPECT_EQ(m.nodeOfJoint[0], 0);  // Hips drives the synthetic root
        ASSERT_EQ(m.textures.size(), 1u) << rel;
        EXPECT_EQ(m.textures[0].rgba.size(), size_t{m.textures[0].width} * m.textures[0].height * 4);
        EXPECT_GT(m.textures[0].width, 0u);
        ASSERT_FALSE(m.materials.empty());
        EXPECT_EQ(m.materials[m.primitives[0].material].baseColorTexture, 0);
        ASSERT_FALSE(m.warnings.empty());
        EXPECT_NE(m.warnings[0].find("no skin"), std::string::npos) << m.warnings[0];
        // the box is a rigid part of its node (rotated in the file): the identity pose is the bind pose
        expectIdentityIsBind(m);
        // and the anchor / pelvis move it
        AvatarPoser p(m);
        core::Pose pose = core::Pose::rest(core::humanoidLayout());
        pose.pelvisOffset = {0.0f, 0.5f, 0.0f};
        std::vector<glm::mat4> palette(p.paletteSize());
        p.computePalette(pose, palette);
        EXPECT_NEAR(palette[0][3].y, 0.5f, 1e-5f);
    }
}

TEST(Gltf, MissingTextureFileIsAWarningAndTheMaterialColour) {
    const fs::path src = kSamples / "BoxTextured-glTF";
    if (!fs::exists(src)) GTEST_SKIP() << "assimp-testmodels not installed";
    const fs::path dir = tempDir() / "no_png";
    fs::create_directories(dir);
    fs::copy_file(src / "BoxTextured.gltf", dir / "BoxTextured.gltf", fs::copy_options::overwrite_existing);
    fs::copy_file(src / "BoxTextured0.bin", dir / "BoxTextured0.bin", fs::copy_options::overwrite_existing);
    fs::remove(dir / "CesiumLogoFlat.png");
    const AvatarModel m = loadOk(dir / "BoxTextured.gltf");
    EXPECT_TRUE(m.textures.empty());
    EXPECT_EQ(m.materials[m.primitives[0].material].baseColorTexture, -1);
    bool warned = false;
    for (const std::string& w : m.warnings) warned |= w.find("CesiumLogoFlat.png") != std::string::npos;
    EXPECT_TRUE(warned);
}

// Vertices stored in centimetres with inverse bind matrices that scale them back (as exporters
// from FBX do): the rest pose is human-sized, so the model loads and its bounds are in metres.
TEST(Gltf, BindSpaceInCentimetresIsJudgedByTheRestPose) {
    const AvatarModel original = av::makeMannequin(core::humanoidLayout());
    AvatarModel m = original;
    for (av::Primitive& p : m.primitives)
        for (av::Vertex& v : p.vertices) v.position *= 100.0f;
    for (av::SkinJoint& s : m.skinJoints) s.inverseBind = s.inverseBind * glm::scale(glm::mat4(1.0f), glm::vec3(0.01f));
    const fs::path path = tempDir() / "centimetre_bind.glb";
    av::WriteOptions wo;
    wo.binary = true;
    ASSERT_TRUE(av::writeGltf(m, path, wo));
    const AvatarModel back = loadOk(path);
    EXPECT_NEAR(back.boundsMax.y, original.boundsMax.y, 1e-3f);
    AvatarPoser p(back);
    std::vector<glm::mat4> palette(p.paletteSize());
    p.computePalette(core::Pose::rest(core::humanoidLayout()), palette);
    const av::Vertex& v = back.primitives[0].vertices[0];
    EXPECT_LT(glm::length(glm::vec3(palette[v.joints.x] * glm::vec4(v.position, 1.0f)) -
                          original.primitives[0].vertices[0].position), 1e-4f);
}

TEST(Gltf, AbsurdSizesAreAnErrorThatSuggestsAScale) {
    AvatarModel m = av::makeMannequin(core::humanoidLayout());
    av::bakeRootTransform(m, core::kIdentityQuat, 100.0f);  // a 170 m mannequin: centimetres as metres
    const fs::path path = tempDir() / "giant.glb";
    av::WriteOptions wo;
    wo.binary = true;
    ASSERT_TRUE(av::writeGltf(m, path, wo));
    const auto r = av::loadAvatar(path);
    ASSERT_FALSE(r.isOk());
    EXPECT_NE(r.message().find("scale = 0.01"), std::string::npos) << r.message();
    av::LoadOptions o;
    o.scale = 0.01f;
    const AvatarModel ok = loadOk(path, o);
    EXPECT_NEAR(ok.boundsMax.y, av::makeMannequin(core::humanoidLayout()).boundsMax.y, 1e-3f);
    expectIdentityIsBind(ok);

    AvatarModel tiny = av::makeMannequin(core::humanoidLayout());
    av::bakeRootTransform(tiny, core::kIdentityQuat, 0.001f);
    ASSERT_TRUE(av::writeGltf(tiny, tempDir() / "tiny.gltf"));
    const auto t = av::loadAvatar(tempDir() / "tiny.gltf");
    ASSERT_FALSE(t.isOk());
    EXPECT_NE(t.message().find("across"), std::string::npos) << t.message();
}

}  // namespace
