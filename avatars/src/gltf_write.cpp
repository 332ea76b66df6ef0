// The glTF writer (test assets, exporting mannequins) and the VRM bone-name tables.

#include "posesynth/avatars/gltf.hpp"

#include <tiny_gltf.h>

#include <glm/gtc/type_ptr.hpp>

#include <algorithm>
#include <array>
#include <cctype>
#include <cstring>

namespace posesynth::avatars {
namespace {

// VRM 1.0 humanoid bones (VRM 0.x is the same list with Thumb Proximal/Intermediate/Distal).
constexpr std::array<std::string_view, 21> kVrmBody{
    "hips", "spine", "chest", "upperChest", "neck", "head", "jaw", "leftShoulder", "leftUpperArm", "leftLowerArm",
    "leftHand", "rightShoulder", "rightUpperArm", "rightLowerArm", "rightHand", "leftUpperLeg", "leftLowerLeg",
    "leftFoot", "leftToes", "rightUpperLeg", "rightLowerLeg",
};
constexpr std::array<std::string_view, 4> kVrmBodyMore{"rightFoot", "rightToes", "leftEye", "rightEye"};
constexpr std::array<std::string_view, 4> kFingers{"Index", "Middle", "Ring", "Little"};
constexpr std::array<std::string_view, 3> kFingerParts{"Proximal", "Intermediate", "Distal"};

bool isVrmBone(std::string_view bone, int version) {
    if (std::find(kVrmBody.begin(), kVrmBody.end(), bone) != kVrmBody.end()) return true;
    if (std::find(kVrmBodyMore.begin(), kVrmBodyMore.end(), bone) != kVrmBodyMore.end()) return true;
    for (const char* side : {"left", "right"}) {
        const std::string s(side);
        for (const std::string_view f : kFingers)
            for (const std::string_view p : kFingerParts)
                if (bone == s + std::string(f) + std::string(p)) return true;
        const std::array<std::string_view, 3> thumb =
            version == 0 ? std::array<std::string_view, 3>{"Proximal", "Intermediate", "Distal"}
                         : std::array<std::string_view, 3>{"Metacarpal", "Proximal", "Distal"};
        for (const std::string_view p : thumb)
            if (bone == s + "Thumb" + std::string(p)) return true;
    }
    return false;
}

std::string capitalised(std::string_view s) {
    std::string out(s);
    if (!out.empty()) out[0] = static_cast<char>(std::toupper(static_cast<unsigned char>(out[0])));
    return out;
}
std::string decapitalised(std::string_view s) {
    std::string out(s);
    if (!out.empty()) out[0] = static_cast<char>(std::tolower(static_cast<unsigned char>(out[0])));
    return out;
}

// VRM 0.x thumb part -> our thumb part, and back.
constexpr std::array<std::pair<std::string_view, std::string_view>, 3> kVrm0Thumb{{
    {"ThumbProximal", "ThumbMetacarpal"},
    {"ThumbIntermediate", "ThumbProximal"},
    {"ThumbDistal", "ThumbDistal"},
}};

struct BufferBuilder {
    tinygltf::Model& g;
    std::vector<unsigned char>& data;

    int add(const void* bytes, size_t size, size_t count, int componentType, int type, int target,
            const std::vector<double>& min = {}, const std::vector<double>& max = {}) {
        while (data.size() % 4) data.push_back(0);
        tinygltf::BufferView bv;
        bv.buffer = 0;
        bv.byteOffset = data.size();
        bv.byteLength = size;
        bv.target = target;
        const auto* p = static_cast<const unsigned char*>(bytes);
        data.insert(data.end(), p, p + size);
        g.bufferViews.push_back(bv);
        tinygltf::Accessor a;
        a.bufferView = static_cast<int>(g.bufferViews.size() - 1);
        a.componentType = componentType;
        a.type = type;
        a.count = count;
        a.minValues = min;
        a.maxValues = max;
        g.accessors.push_back(a);
        return static_cast<int>(g.accessors.size() - 1);
    }
};

}  // namespace

std::string layoutJointFromVrmBone(std::string_view bone, int version) {
    if (!isVrmBone(bone, version) || bone == "leftEye" || bone == "rightEye") return {};
    const std::string name = capitalised(bone);
    if (version == 0)
        for (const char* side : {"Left", "Right"})
            for (const auto& [vrm, ours] : kVrm0Thumb)
                if (name == std::string(side) + std::string(vrm)) return std::string(side) + std::string(ours);
    return name;
}

std::string vrmBoneFromLayoutJoint(std::string_view joint, int version) {
    if (version == 0)
        for (const char* side : {"Left", "Right"})
            for (const auto& [vrm, ours] : kVrm0Thumb)
                if (joint == std::string(side) + std::string(ours)) return decapitalised(std::string(side) + std::string(vrm));
    const std::string bone = decapitalised(joint);
    return isVrmBone(bone, version) ? bone : std::string{};
}

namespace {

// One mesh holding every primitive with triangles (POSITION, NORMAL, TEXCOORD_0, JOINTS_0, WEIGHTS_0, indices).
tinygltf::Mesh writeMesh(const AvatarModel& model, BufferBuilder& bb) {
    tinygltf::Mesh mesh;
    mesh.name = model.name;
    for (const Primitive& p : model.primitives) {
        if (p.vertices.empty() || p.indices.empty()) continue;
        std::vector<float> pos, nrm, uv, w;
        std::vector<uint16_t> jt;
        glm::vec3 lo{p.vertices[0].position}, hi{lo};
        for (const Vertex& v : p.vertices) {
            pos.insert(pos.end(), {v.position.x, v.position.y, v.position.z});
            nrm.insert(nrm.end(), {v.normal.x, v.normal.y, v.normal.z});
            uv.insert(uv.end(), {v.uv.x, v.uv.y});
            jt.insert(jt.end(), {v.joints.x, v.joints.y, v.joints.z, v.joints.w});
            w.insert(w.end(), {v.weights.x, v.weights.y, v.weights.z, v.weights.w});
            lo = glm::min(lo, v.position);
            hi = glm::max(hi, v.position);
        }
        const size_t n = p.vertices.size();
        tinygltf::Primitive gp;
        gp.mode = TINYGLTF_MODE_TRIANGLES;
        gp.attributes["POSITION"] = bb.add(pos.data(), pos.size() * 4, n, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3,
                                           TINYGLTF_TARGET_ARRAY_BUFFER, {lo.x, lo.y, lo.z}, {hi.x, hi.y, hi.z});
        gp.attributes["NORMAL"] = bb.add(nrm.data(), nrm.size() * 4, n, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3,
                                         TINYGLTF_TARGET_ARRAY_BUFFER);
        gp.attributes["TEXCOORD_0"] = bb.add(uv.data(), uv.size() * 4, n, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC2,
                                             TINYGLTF_TARGET_ARRAY_BUFFER);
        if (!model.skinJoints.empty()) {
            gp.attributes["JOINTS_0"] = bb.add(jt.data(), jt.size() * 2, n, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT,
                                               TINYGLTF_TYPE_VEC4, TINYGLTF_TARGET_ARRAY_BUFFER);
            gp.attributes["WEIGHTS_0"] = bb.add(w.data(), w.size() * 4, n, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC4,
                                                TINYGLTF_TARGET_ARRAY_BUFFER);
        }
        gp.indices = bb.add(p.indices.data(), p.indices.size() * 4, p.indices.size(), TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT,
                            TINYGLTF_TYPE_SCALAR, TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
        gp.material = p.material < model.materials.size() ? static_cast<int>(p.material) : -1;
        mesh.primitives.push_back(gp);
    }
    return mesh;
}

// Materials (base colour, metallic 0) and the textures as PNG images.
void writeMaterials(const AvatarModel& model, tinygltf::Model& g) {
    for (const Material& m : model.materials) {
        tinygltf::Material gm;
        gm.name = m.name;
        gm.pbrMetallicRoughness.baseColorFactor = {m.baseColor.r, m.baseColor.g, m.baseColor.b, m.baseColor.a};
        gm.pbrMetallicRoughness.metallicFactor = 0.0;
        if (m.baseColorTexture >= 0 && static_cast<size_t>(m.baseColorTexture) < model.textures.size())
            gm.pbrMetallicRoughness.baseColorTexture.index = m.baseColorTexture;
        g.materials.push_back(gm);
    }
    for (size_t t = 0; t < model.textures.size(); ++t) {
        const Texture& src = model.textures[t];
        tinygltf::Image img;
        img.name = "texture" + std::to_string(t);
        img.width = static_cast<int>(src.width);
        img.height = static_cast<int>(src.height);
        img.component = 4;
        img.bits = 8;
        img.pixel_type = TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE;
        img.mimeType = "image/png";
        img.image = src.rgba;
        g.images.push_back(img);
        tinygltf::Texture tex;
        tex.source = static_cast<int>(t);
        g.textures.push_back(tex);
    }
}

// The VRM 0.x ("VRM") or VRM 1.0 ("VRMC_vrm") humanoid extension from model.nodeOfJoint.
void writeHumanoid(const AvatarModel& model, HumanoidExtension extension, tinygltf::Model& g) {
    const int version = extension == HumanoidExtension::Vrm0 ? 0 : 1;
    tinygltf::Value::Array bones0;
    tinygltf::Value::Object bones1;
    for (size_t j = 0; j < model.layout->jointCount() && j < model.nodeOfJoint.size(); ++j) {
        const int32_t n = model.nodeOfJoint[j];
        const std::string bone = vrmBoneFromLayoutJoint(model.layout->jointName(j), version);
        if (n < 0 || bone.empty()) continue;
        if (version == 0) {
            tinygltf::Value::Object b;
            b["bone"] = tinygltf::Value(bone);
            b["node"] = tinygltf::Value(static_cast<int>(n));
            bones0.emplace_back(std::move(b));
        } else {
            tinygltf::Value::Object b;
            b["node"] = tinygltf::Value(static_cast<int>(n));
            bones1[bone] = tinygltf::Value(std::move(b));
        }
    }
    tinygltf::Value::Object humanoid;
    tinygltf::Value::Object ext;
    if (version == 0) {
        humanoid["humanBones"] = tinygltf::Value(std::move(bones0));
        ext["specVersion"] = tinygltf::Value(std::string("0.0"));
        ext["humanoid"] = tinygltf::Value(std::move(humanoid));
        g.extensions["VRM"] = tinygltf::Value(std::move(ext));
        g.extensionsUsed.push_back("VRM");
    } else {
        humanoid["humanBones"] = tinygltf::Value(std::move(bones1));
        ext["specVersion"] = tinygltf::Value(std::string("1.0"));
        ext["humanoid"] = tinygltf::Value(std::move(humanoid));
        g.extensions["VRMC_vrm"] = tinygltf::Value(std::move(ext));
        g.extensionsUsed.push_back("VRMC_vrm");
    }
}

}  // namespace

core::Status writeGltf(const AvatarModel& model, const std::filesystem::path& path, const WriteOptions& options) {
    const std::string file = path.string();
    if (model.nodes.empty()) return core::Status::error(file + ": the model has no nodes");
    tinygltf::Model g;
    g.asset.version = "2.0";
    g.asset.generator = "PoseSynth writeGltf";
    g.buffers.resize(1);
    BufferBuilder bb{g, g.buffers[0].data};

    const size_t nodeCount = model.nodes.size();
    g.nodes.resize(nodeCount + 1);
    std::vector<int> roots;
    for (size_t n = 0; n < nodeCount; ++n) {
        const Node& src = model.nodes[n];
        tinygltf::Node& dst = g.nodes[n];
        dst.name = src.name;
        const core::Vec3& t = src.restLocal.position;
        const core::Quat& q = src.restLocal.rotation;
        dst.translation = {t.x, t.y, t.z};
        dst.rotation = {q.x, q.y, q.z, q.w};
        if (src.restScale != glm::vec3(1.0f)) dst.scale = {src.restScale.x, src.restScale.y, src.restScale.z};
        if (src.parent < 0) {
            roots.push_back(static_cast<int>(n));
        } else {
            if (static_cast<size_t>(src.parent) >= n)
                return core::Status::error(file + ": nodes are not in parent-first order");
            g.nodes[static_cast<size_t>(src.parent)].children.push_back(static_cast<int>(n));
        }
    }
    tinygltf::Node& meshNode = g.nodes[nodeCount];
    meshNode.name = model.name.empty() ? "mesh" : "mesh:" + model.name;
    meshNode.mesh = 0;
    roots.push_back(static_cast<int>(nodeCount));

    if (!model.skinJoints.empty()) {
        tinygltf::Skin skin;
        std::vector<float> ibm;
        for (const SkinJoint& s : model.skinJoints) {
            skin.joints.push_back(static_cast<int>(s.node));
            const float* m = glm::value_ptr(s.inverseBind);
            ibm.insert(ibm.end(), m, m + 16);
        }
        skin.inverseBindMatrices = bb.add(ibm.data(), ibm.size() * 4, model.skinJoints.size(),
                                          TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_MAT4, 0);
        g.skins.push_back(skin);
        meshNode.skin = 0;
    }

    tinygltf::Mesh mesh = writeMesh(model, bb);
    if (mesh.primitives.empty()) return core::Status::error(file + ": the model has no triangles to write");
    g.meshes.push_back(mesh);

    writeMaterials(model, g);

    if (options.humanoid != HumanoidExtension::None && model.layout) writeHumanoid(model, options.humanoid, g);

    tinygltf::Scene scene;
    scene.nodes = roots;
    g.scenes.push_back(scene);
    g.defaultScene = 0;

    tinygltf::TinyGLTF writer;
    const bool ok = writer.WriteGltfSceneToFile(&g, file, /*embedImages*/ true, /*embedBuffers*/ true,
                                                /*prettyPrint*/ !options.binary, options.binary);
    if (!ok) return core::Status::error(file + ": cannot write the glTF file");
    return core::Status::ok();
}

}  // namespace posesynth::avatars
