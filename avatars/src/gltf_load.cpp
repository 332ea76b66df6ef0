// glTF 2.0 / VRM loading through tinygltf. Everything tinygltf hands over is validated here
// before use (indices, accessor ranges, hierarchy), so a malformed file is an error, not a crash.

#include "posesynth/avatars/bvh_humanoid.hpp"
#include "posesynth/avatars/gltf.hpp"
#include "posesynth/avatars/poser.hpp"
#include "posesynth/avatars/procedural.hpp"
#include "posesynth/core/file_read.hpp"

#include "gltf_detail.hpp"

#include <tiny_gltf.h>

#include <glm/geometric.hpp>
#include <glm/gtc/matrix_inverse.hpp>
#include <glm/gtc/type_ptr.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <fstream>
#include <optional>
#include <sstream>
#include <system_error>

namespace posesynth::avatars {
namespace {

using namespace gltf_detail;
using core::Quat;
using core::Vec3;

std::string lower(std::string_view s) {
    std::string out(s);
    for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return out;
}

// "mixamorig:LeftArm" / "mixamorig_LeftArm" / "Armature|LeftArm" -> "leftarm"
std::string normalisedName(std::string_view name) {
    const size_t sep = name.find_last_of(":|");
    if (sep != std::string_view::npos) name = name.substr(sep + 1);
    std::string out = lower(name);
    if (out.rfind("mixamorig", 0) == 0) {
        out.erase(0, 9);
        while (!out.empty() && (std::isdigit(static_cast<unsigned char>(out[0])) || out[0] == '_')) out.erase(0, 1);
    }
    return out;
}

// --- nodes ---------------------------------------------------------------------------------------

void localTransform(const tinygltf::Node& n, const std::string& where, Node& out) {
    if (n.matrix.size() == 16) {
        glm::mat4 m;
        for (int i = 0; i < 16; ++i) glm::value_ptr(m)[i] = static_cast<float>(n.matrix[static_cast<size_t>(i)]);
        for (int i = 0; i < 16; ++i)
            if (!std::isfinite(glm::value_ptr(m)[i])) fail(where + ": matrix has a non-finite value");
        glm::vec3 c0{m[0]}, c1{m[1]}, c2{m[2]};
        glm::vec3 s{glm::length(c0), glm::length(c1), glm::length(c2)};
        if (glm::dot(glm::cross(c0, c1), c2) < 0.0f) s.x = -s.x;
        out.restLocal.position = glm::vec3(m[3]);
        out.restScale = s;
        if (std::abs(s.x) > 1e-12f && s.y > 1e-12f && s.z > 1e-12f)
            out.restLocal.rotation = glm::normalize(glm::quat_cast(glm::mat3(c0 / s.x, c1 / s.y, c2 / s.z)));
        return;
    }
    if (!n.matrix.empty()) fail(where + ": matrix must have 16 values, has " + std::to_string(n.matrix.size()));
    if (!n.translation.empty()) {
        if (n.translation.size() != 3) fail(where + ": translation must have 3 values");
        out.restLocal.position = Vec3(static_cast<float>(n.translation[0]), static_cast<float>(n.translation[1]),
                                      static_cast<float>(n.translation[2]));
    }
    if (!n.rotation.empty()) {
        if (n.rotation.size() != 4) fail(where + ": rotation must have 4 values");
        // glTF stores x, y, z, w
        const Quat q{static_cast<float>(n.rotation[3]), static_cast<float>(n.rotation[0]),
                     static_cast<float>(n.rotation[1]), static_cast<float>(n.rotation[2])};
        const float len = glm::length(q);
        if (!core::isFinite(q) || len < 1e-6f) fail(where + ": rotation is not a valid quaternion");
        out.restLocal.rotation = q / len;
    }
    if (!n.scale.empty()) {
        if (n.scale.size() != 3) fail(where + ": scale must have 3 values");
        out.restScale = Vec3(static_cast<float>(n.scale[0]), static_cast<float>(n.scale[1]), static_cast<float>(n.scale[2]));
    }
    if (!core::isFinite(out.restLocal.position) || !core::isFinite(out.restScale))
        fail(where + ": translation or scale is not finite");
}

// --- textures ------------------------------------------------------------------------------------

std::optional<Texture> toRgba8(const tinygltf::Image& img) {
    if (img.image.empty() || img.width <= 0 || img.height <= 0 || img.component < 1 || img.component > 4) return std::nullopt;
    const size_t bytesPer = img.bits == 16 ? 2 : 1;
    const size_t pixels = static_cast<size_t>(img.width) * static_cast<size_t>(img.height);
    if (img.image.size() < pixels * static_cast<size_t>(img.component) * bytesPer) return std::nullopt;
    Texture t;
    t.width = static_cast<uint32_t>(img.width);
    t.height = static_cast<uint32_t>(img.height);
    t.rgba.resize(pixels * 4);
    const size_t comps = static_cast<size_t>(img.component);
    for (size_t i = 0; i < pixels; ++i) {
        uint8_t c[4] = {0, 0, 0, 255};
        for (size_t k = 0; k < comps; ++k) {
            const size_t at = (i * comps + k) * bytesPer;
            c[k] = bytesPer == 2 ? img.image[at + 1] : img.image[at];  // 16-bit PNG data is little endian here
        }
        if (comps == 1) c[1] = c[2] = c[0];
        if (comps == 2) {  // grey + alpha
            c[3] = c[1];
            c[1] = c[2] = c[0];
        }
        std::memcpy(&t.rgba[i * 4], c, 4);
    }
    return t;
}

// --- the model -----------------------------------------------------------------------------------

struct Builder {
    const tinygltf::Model& g;
    Reader reader;
    const LoadOptions& options;
    AvatarModel model;
    std::vector<int32_t> ourNode;   // glTF node -> our node (-1: not in the scene)
    std::vector<int32_t> gltfNode;  // our node -> glTF node (-1 for the synthetic root)
    std::vector<glm::mat4> restModel;
    std::vector<int32_t> ourTexture;  // glTF image -> our texture
    int32_t defaultMaterial = -1;
    bool anySkin = false;

    Builder(const tinygltf::Model& model_, std::string file, const LoadOptions& o)
        : g(model_), reader(model_, std::move(file)), options(o) {}

    const std::string& file() const { return reader.file(); }
    void warn(const std::string& w) { model.warnings.push_back(file() + ": " + w); }

    void buildNodes() {
        const size_t n = g.nodes.size();
        std::vector<int32_t> parent(n, -1);
        for (size_t i = 0; i < n; ++i)
            for (const int c : g.nodes[i].children) {
                if (c < 0 || static_cast<size_t>(c) >= n)
                    fail(file() + ": node " + std::to_string(i) + " has child " + std::to_string(c) + ", out of range (" +
                         std::to_string(n) + " nodes)");
                if (static_cast<size_t>(c) == i) fail(file() + ": node " + std::to_string(i) + " is its own child");
                if (parent[static_cast<size_t>(c)] >= 0)
                    fail(file() + ": node " + std::to_string(c) + " is a child of both node " +
                         std::to_string(parent[static_cast<size_t>(c)]) + " and node " + std::to_string(i) +
                         " (the node hierarchy must be a forest)");
                parent[static_cast<size_t>(c)] = static_cast<int32_t>(i);
            }
        std::vector<int> roots;
        if (!g.scenes.empty()) {
            const int s = g.defaultScene >= 0 ? g.defaultScene : 0;
            if (static_cast<size_t>(s) >= g.scenes.size()) fail(file() + ": scene " + std::to_string(s) + " out of range");
            for (const int r : g.scenes[static_cast<size_t>(s)].nodes) {
                if (r < 0 || static_cast<size_t>(r) >= n)
                    fail(file() + ": scene " + std::to_string(s) + " lists node " + std::to_string(r) + ", out of range");
                if (parent[static_cast<size_t>(r)] >= 0)
                    fail(file() + ": scene root node " + std::to_string(r) + " is also a child of node " +
                         std::to_string(parent[static_cast<size_t>(r)]) + " (recursive or cyclic hierarchy)");
                if (std::find(roots.begin(), roots.end(), r) == roots.end()) roots.push_back(r);
            }
        } else {
            for (size_t i = 0; i < n; ++i)
                if (parent[i] < 0) roots.push_back(static_cast<int>(i));
        }
        // Synthetic root: holds the facing / scale correction (bakeRootTransform).
        model.nodes.push_back(Node{"<model root>", -1, {}, Vec3{1.0f}});
        gltfNode.push_back(-1);
        ourNode.assign(n, -1);
        std::vector<std::pair<int, int32_t>> stack;  // (glTF node, our parent)
        for (auto it = roots.rbegin(); it != roots.rend(); ++it) stack.emplace_back(*it, 0);
        while (!stack.empty()) {
            const auto [gi, p] = stack.back();
            stack.pop_back();
            if (ourNode[static_cast<size_t>(gi)] >= 0) continue;  // cannot happen in a forest; belt and braces
            const tinygltf::Node& gn = g.nodes[static_cast<size_t>(gi)];
            Node node;
            node.name = gn.name.empty() ? "node" + std::to_string(gi) : gn.name;
            node.parent = p;
            localTransform(gn, file() + ": node " + std::to_string(gi) + " ('" + gn.name + "')", node);
            const int32_t ours = static_cast<int32_t>(model.nodes.size());
            model.nodes.push_back(std::move(node));
            gltfNode.push_back(gi);
            ourNode[static_cast<size_t>(gi)] = ours;
            for (auto c = gn.children.rbegin(); c != gn.children.rend(); ++c) stack.emplace_back(*c, ours);
        }
        restModel = restModelMatrices(model);
    }

    uint32_t skinJointFor(uint32_t node, const glm::mat4& inverseBind) {
        for (uint32_t k = 0; k < model.skinJoints.size(); ++k)
            if (model.skinJoints[k].node == node && model.skinJoints[k].inverseBind == inverseBind) return k;
        if (model.skinJoints.size() >= 65535) fail(file() + ": more than 65535 skin joints");
        model.skinJoints.push_back({node, inverseBind});
        return static_cast<uint32_t>(model.skinJoints.size() - 1);
    }

    // glTF skin -> our skin joint per skin-local joint index (built on first use).
    std::vector<std::vector<uint32_t>> skinMaps;
    const std::vector<uint32_t>& skinMap(int s) {
        if (s < 0 || static_cast<size_t>(s) >= g.skins.size()) fail(file() + ": skin " + std::to_string(s) + " out of range");
        skinMaps.resize(g.skins.size());
        std::vector<uint32_t>& map = skinMaps[static_cast<size_t>(s)];
        if (!map.empty()) return map;
        const tinygltf::Skin& skin = g.skins[static_cast<size_t>(s)];
        const std::string where = "skin " + std::to_string(s) + " ('" + skin.name + "')";
        if (skin.joints.empty()) fail(file() + ": " + where + " has no joints");
        std::optional<AccessorView> ibm;
        if (skin.inverseBindMatrices >= 0) {
            ibm = reader.view(skin.inverseBindMatrices, where + " inverseBindMatrices", {kFloat}, 16);
            if (ibm->count < skin.joints.size())
                fail(file() + ": " + where + " has " + std::to_string(skin.joints.size()) + " joints but " +
                     std::to_string(ibm->count) + " inverse bind matrices");
        }
        for (size_t k = 0; k < skin.joints.size(); ++k) {
            const int j = skin.joints[k];
            if (j < 0 || static_cast<size_t>(j) >= g.nodes.size())
                fail(file() + ": " + where + " joint " + std::to_string(k) + " is node " + std::to_string(j) + ", out of range");
            const int32_t ours = ourNode[static_cast<size_t>(j)];
            if (ours < 0) fail(file() + ": " + where + " joint node " + std::to_string(j) + " is not in the scene");
            glm::mat4 m{1.0f};
            if (ibm)
                for (int c = 0; c < 16; ++c) {
                    glm::value_ptr(m)[c] = component(*ibm, k, c);
                    if (!std::isfinite(glm::value_ptr(m)[c]))
                        fail(file() + ": " + where + " inverse bind matrix " + std::to_string(k) + " is not finite");
                }
            map.push_back(skinJointFor(static_cast<uint32_t>(ours), m));
        }
        anySkin = true;
        return map;
    }

    uint32_t material(int m, const std::string& where) {
        if (m < 0) {
            if (defaultMaterial < 0) {
                defaultMaterial = static_cast<int32_t>(model.materials.size());
                model.materials.push_back(Material{"default", glm::vec4(1.0f), -1});
            }
            return static_cast<uint32_t>(defaultMaterial);
        }
        if (static_cast<size_t>(m) >= g.materials.size())
            fail(file() + ": " + where + ": material " + std::to_string(m) + " out of range");
        return static_cast<uint32_t>(m);
    }

    void buildMaterials() {
        ourTexture.assign(g.images.size(), -2);  // -2: not decoded yet
        for (size_t m = 0; m < g.materials.size(); ++m) {
            const tinygltf::Material& gm = g.materials[m];
            Material out;
            out.name = gm.name;
            const std::vector<double>& f = gm.pbrMetallicRoughness.baseColorFactor;
            if (f.size() == 4) out.baseColor = glm::vec4(f[0], f[1], f[2], f[3]);
            if (!core::isFinite(Vec3(out.baseColor)) || !std::isfinite(out.baseColor.a)) {
                warn("material " + std::to_string(m) + " baseColorFactor is not finite; using white");
                out.baseColor = glm::vec4(1.0f);
            }
            const int t = gm.pbrMetallicRoughness.baseColorTexture.index;
            if (t >= 0) out.baseColorTexture = texture(t, "material " + std::to_string(m) + " ('" + gm.name + "')");
            if (gm.pbrMetallicRoughness.baseColorTexture.texCoord != 0 && out.baseColorTexture >= 0)
                warn("material " + std::to_string(m) + " uses TEXCOORD_" +
                     std::to_string(gm.pbrMetallicRoughness.baseColorTexture.texCoord) + "; only TEXCOORD_0 is loaded");
            model.materials.push_back(std::move(out));
        }
    }

    int32_t texture(int t, const std::string& where) {
        if (static_cast<size_t>(t) >= g.textures.size()) {
            warn(where + ": baseColorTexture " + std::to_string(t) + " out of range; using the material colour only");
            return -1;
        }
        const int src = g.textures[static_cast<size_t>(t)].source;
        if (src < 0 || static_cast<size_t>(src) >= g.images.size()) {
            warn(where + ": texture " + std::to_string(t) + " has no valid image; using the material colour only");
            return -1;
        }
        int32_t& ours = ourTexture[static_cast<size_t>(src)];
        if (ours == -2) {
            const tinygltf::Image& img = g.images[static_cast<size_t>(src)];
            std::optional<Texture> rgba = toRgba8(img);
            if (!rgba) {
                warn("image " + std::to_string(src) + " ('" + (img.uri.empty() ? img.name : img.uri) +
                     "') could not be loaded or decoded; " + where + " uses the material colour only");
                ours = -1;
            } else {
                ours = static_cast<int32_t>(model.textures.size());
                model.textures.push_back(std::move(*rgba));
            }
        }
        return ours;
    }

    void buildMeshes() {
        for (size_t ours = 1; ours < model.nodes.size(); ++ours) {
            const tinygltf::Node& gn = g.nodes[static_cast<size_t>(gltfNode[ours])];
            if (gn.mesh < 0) continue;
            if (static_cast<size_t>(gn.mesh) >= g.meshes.size())
                fail(file() + ": node " + std::to_string(gltfNode[ours]) + " has mesh " + std::to_string(gn.mesh) + ", out of range");
            const tinygltf::Mesh& mesh = g.meshes[static_cast<size_t>(gn.mesh)];
            for (size_t p = 0; p < mesh.primitives.size(); ++p)
                primitive(mesh.primitives[p], gn, static_cast<uint32_t>(ours),
                          "mesh " + std::to_string(gn.mesh) + " ('" + mesh.name + "') primitive " + std::to_string(p));
        }
    }

    void primitive(const tinygltf::Primitive& gp, const tinygltf::Node& gn, uint32_t node, const std::string& where) {
        const int mode = gp.mode < 0 ? TINYGLTF_MODE_TRIANGLES : gp.mode;
        if (mode != TINYGLTF_MODE_TRIANGLES && mode != TINYGLTF_MODE_TRIANGLE_STRIP && mode != TINYGLTF_MODE_TRIANGLE_FAN) {
            warn(where + ": mode " + std::to_string(mode) + " (points/lines) skipped");
            return;
        }
        const auto attr = [&](const char* name) {
            const auto it = gp.attributes.find(name);
            return it == gp.attributes.end() ? -1 : it->second;
        };
        const int posIndex = attr("POSITION");
        if (posIndex < 0) fail(file() + ": " + where + " has no POSITION");
        const AccessorView pos = reader.view(posIndex, where + " POSITION", {kFloat}, 3);
        const size_t count = pos.count;
        const auto sameCount = [&](const AccessorView& v, const char* name) {
            if (v.count != count)
                fail(file() + ": " + where + " " + name + " has " + std::to_string(v.count) + " elements, POSITION has " +
                     std::to_string(count));
        };
        Primitive out;
        out.material = material(gp.material, where);
        out.vertices.resize(count);
        for (size_t i = 0; i < count; ++i) {
            out.vertices[i].position = Vec3(element(pos, i));
            if (!core::isFinite(out.vertices[i].position))
                fail(file() + ": " + where + " POSITION " + std::to_string(i) + " is not finite");
        }
        bool normalsOk = false;
        if (const int n = attr("NORMAL"); n >= 0) {
            const AccessorView v = reader.view(n, where + " NORMAL", {kFloat}, 3);
            sameCount(v, "NORMAL");
            normalsOk = true;
            for (size_t i = 0; i < count; ++i) out.vertices[i].normal = Vec3(element(v, i));
        }
        if (const int t = attr("TEXCOORD_0"); t >= 0) {
            const AccessorView v = reader.view(
                t, where + " TEXCOORD_0",
                {kFloat, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT}, 2);
            sameCount(v, "TEXCOORD_0");
            for (size_t i = 0; i < count; ++i) {
                const glm::vec2 uv{element(v, i)};
                out.vertices[i].uv = std::isfinite(uv.x) && std::isfinite(uv.y) ? uv : glm::vec2(0.0f);
            }
        }

        // indices
        if (gp.indices >= 0) {
            const AccessorView v = reader.view(gp.indices, where + " indices",
                                               {TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT,
                                                TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT},
                                               1);
            std::vector<uint32_t> raw(v.count);
            for (size_t i = 0; i < v.count; ++i) {
                raw[i] = unsignedComponent(v, i, 0);
                if (raw[i] >= count)
                    fail(file() + ": " + where + " index " + std::to_string(i) + " is " + std::to_string(raw[i]) +
                         ", out of range (" + std::to_string(count) + " vertices)");
            }
            out.indices = triangles(raw, mode, where);
        } else {
            std::vector<uint32_t> raw(count);
            for (size_t i = 0; i < count; ++i) raw[i] = static_cast<uint32_t>(i);
            out.indices = triangles(raw, mode, where);
        }

        // skinning
        const int jointsAttr = attr("JOINTS_0"), weightsAttr = attr("WEIGHTS_0");
        if (gn.skin >= 0 && jointsAttr >= 0 && weightsAttr >= 0) {
            const std::vector<uint32_t>& map = skinMap(gn.skin);
            const AccessorView jv = reader.view(jointsAttr, where + " JOINTS_0",
                                                {TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT}, 4);
            const AccessorView wv = reader.view(
                weightsAttr, where + " WEIGHTS_0",
                {kFloat, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT}, 4);
            sameCount(jv, "JOINTS_0");
            sameCount(wv, "WEIGHTS_0");
            skinWeights(jv, wv, map, where, out);
        } else {
            if (gn.skin >= 0) warn(where + ": skinned node without JOINTS_0/WEIGHTS_0; drawn rigidly with its node");
            // A rigid part of its node: vertices into model space, one skin joint that follows the node.
            const glm::mat4& m = restModel[node];
            if (!(std::abs(glm::determinant(glm::mat3(m))) > 1e-12f)) {
                warn(where + ": its node's rest transform has zero scale (an invisible part); skipped");
                return;
            }
            const glm::mat3 normalMatrix = glm::inverseTranspose(glm::mat3(m));
            const uint32_t k = skinJointFor(node, glm::inverse(m));
            for (Vertex& v : out.vertices) {
                v.position = Vec3(m * glm::vec4(v.position, 1.0f));
                v.normal = normalMatrix * v.normal;
                v.joints = glm::u16vec4(static_cast<uint16_t>(k), 0, 0, 0);
                v.weights = glm::vec4(1, 0, 0, 0);
            }
        }
        fixNormals(out, normalsOk, where);
        if (!out.indices.empty()) model.primitives.push_back(std::move(out));
    }

    // JOINTS_0 / WEIGHTS_0 (already checked to match the vertex count) into the vertices: skin-local joint
    // indices mapped to skin joints, weights cleaned (negative or non-finite: 0) and normalised.
    void skinWeights(const AccessorView& jv, const AccessorView& wv, const std::vector<uint32_t>& map,
                     const std::string& where, Primitive& out) {
        size_t zeroWeights = 0;
        for (size_t i = 0; i < out.vertices.size(); ++i) {
            glm::vec4 w = element(wv, i);
            glm::u16vec4 j{0};
            for (int c = 0; c < 4; ++c) {
                if (!std::isfinite(w[c]) || w[c] < 0.0f) w[c] = 0.0f;
                const uint32_t local = unsignedComponent(jv, i, c);
                if (local >= map.size()) {
                    if (w[c] == 0.0f) continue;  // unused slot: any index is harmless
                    fail(file() + ": " + where + " JOINTS_0 " + std::to_string(i) + " uses joint " +
                         std::to_string(local) + ", out of range (the skin has " + std::to_string(map.size()) + ")");
                }
                j[c] = static_cast<uint16_t>(map[local]);
            }
            const float sum = w.x + w.y + w.z + w.w;
            if (sum > 1e-6f) {
                w /= sum;
            } else {
                ++zeroWeights;
                w = glm::vec4(1, 0, 0, 0);
                j = glm::u16vec4(static_cast<uint16_t>(map[0]), 0, 0, 0);
            }
            out.vertices[i].joints = j;
            out.vertices[i].weights = w;
        }
        if (zeroWeights)
            warn(where + ": " + std::to_string(zeroWeights) +
                 " vertices have no weight; bound to the skin's first joint");
    }

    std::vector<uint32_t> triangles(const std::vector<uint32_t>& raw, int mode, const std::string& where) {
        std::vector<uint32_t> out;
        if (mode == TINYGLTF_MODE_TRIANGLES) {
            if (raw.size() % 3 != 0)
                warn(where + ": " + std::to_string(raw.size()) + " indices is not a multiple of 3; the rest is dropped");
            out.assign(raw.begin(), raw.begin() + static_cast<std::ptrdiff_t>(raw.size() / 3 * 3));
        } else if (mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
            for (size_t i = 2; i < raw.size(); ++i) {
                if (i % 2 == 0) out.insert(out.end(), {raw[i - 2], raw[i - 1], raw[i]});
                else out.insert(out.end(), {raw[i - 1], raw[i - 2], raw[i]});
            }
        } else {
            for (size_t i = 2; i < raw.size(); ++i) out.insert(out.end(), {raw[0], raw[i - 1], raw[i]});
        }
        return out;
    }

    // Missing or broken normals (zero, non-finite) are replaced by area-weighted face normals.
    void fixNormals(Primitive& p, bool given, const std::string& where) {
        std::vector<Vec3> computed(p.vertices.size(), Vec3{0.0f});
        for (size_t t = 0; t + 2 < p.indices.size(); t += 3) {
            const Vec3& a = p.vertices[p.indices[t]].position;
            const Vec3& b = p.vertices[p.indices[t + 1]].position;
            const Vec3& c = p.vertices[p.indices[t + 2]].position;
            const Vec3 n = glm::cross(b - a, c - a);
            for (size_t k = 0; k < 3; ++k) computed[p.indices[t + k]] += n;
        }
        size_t fixed = 0;
        for (size_t i = 0; i < p.vertices.size(); ++i) {
            Vec3& n = p.vertices[i].normal;
            const float len = glm::length(n);
            if (given && std::isfinite(len) && len > 1e-6f) {
                n /= len;
                continue;
            }
            if (given) ++fixed;
            const float cl = glm::length(computed[i]);
            n = cl > 0.0f && std::isfinite(cl) ? computed[i] / cl : Vec3{0.0f, 1.0f, 0.0f};
        }
        if (fixed) warn(where + ": " + std::to_string(fixed) + " invalid normals recomputed");
    }

    // --- humanoid mapping ---

    int32_t nodeByGltfIndex(int gi) const {
        return gi >= 0 && static_cast<size_t>(gi) < ourNode.size() ? ourNode[static_cast<size_t>(gi)] : -1;
    }

    // A node index as written; -1 for anything that is not a whole number in int range (1e300
    // would make GetNumberAsInt's cast undefined).
    static int nodeIndex(const tinygltf::Value& v) {
        const double d = v.IsInt() ? double(v.Get<int>()) : v.GetNumberAsDouble();
        if (!(d >= 0.0 && d <= 2147483647.0) || std::floor(d) != d) return -1;
        return static_cast<int>(d);
    }

    std::string mapVrm(const core::PoseLayout& layout) {
        const auto setJoint = [&](const std::string& bone, int gi, int version) {
            const std::string joint = layoutJointFromVrmBone(bone, version);
            if (joint.empty()) return;
            const std::optional<size_t> j = layout.findJoint(joint);
            if (!j) return;
            const int32_t n = nodeByGltfIndex(gi);
            if (n < 0) {
                warn("VRM humanBone '" + bone + "' names node " + std::to_string(gi) + ", which is not in the scene; ignored");
                return;
            }
            model.nodeOfJoint[*j] = n;
        };
        const auto setJointFrom = [&](const std::string& bone, const tinygltf::Value& node, int version) {
            const int gi = nodeIndex(node);
            if (gi < 0) {
                std::ostringstream v;
                v << node.GetNumberAsDouble();
                warn("VRM humanBone '" + bone + "' has node index " + v.str() + ", not a node index; ignored");
                return;
            }
            setJoint(bone, gi, version);
        };
        if (const auto it = g.extensions.find("VRMC_vrm"); it != g.extensions.end()) {
            const tinygltf::Value& bones = it->second.Get("humanoid").Get("humanBones");
            if (!bones.IsObject()) {
                warn("extensions.VRMC_vrm.humanoid.humanBones is missing or not an object");
                return {};
            }
            for (const std::string& key : bones.Keys()) {
                const tinygltf::Value& node = bones.Get(key).Get("node");
                if (node.IsNumber()) setJointFrom(key, node, 1);
                else warn("VRMC_vrm humanBone '" + key + "' has no node index");
            }
            return "vrm1";
        }
        if (const auto it = g.extensions.find("VRM"); it != g.extensions.end()) {
            const tinygltf::Value& bones = it->second.Get("humanoid").Get("humanBones");
            if (!bones.IsArray()) {
                warn("extensions.VRM.humanoid.humanBones is missing or not an array");
                return "vrm0";
            }
            for (size_t i = 0; i < bones.ArrayLen(); ++i) {
                const tinygltf::Value& b = bones.Get(static_cast<int>(i));
                const tinygltf::Value& bone = b.Get("bone");
                const tinygltf::Value& node = b.Get("node");
                if (bone.IsString() && node.IsNumber()) setJointFrom(bone.Get<std::string>(), node, 0);
                else warn("VRM humanBones[" + std::to_string(i) + "] needs a string 'bone' and a number 'node'");
            }
            return "vrm0";
        }
        return {};
    }

    std::string mapByNames(const core::PoseLayout& layout) {
        std::map<std::string, int32_t, std::less<>> byName;
        for (size_t n = 1; n < model.nodes.size(); ++n) byName.emplace(normalisedName(model.nodes[n].name), static_cast<int32_t>(n));
        struct Attempt {
            std::string name;
            std::vector<int32_t> nodes;
            size_t mapped = 0;
        };
        std::vector<Attempt> attempts;
        {
            Attempt a{"names", std::vector<int32_t>(layout.jointCount(), -1), 0};
            for (size_t j = 0; j < layout.jointCount(); ++j)
                if (const auto it = byName.find(normalisedName(layout.jointName(j))); it != byName.end()) {
                    a.nodes[j] = it->second;
                    ++a.mapped;
                }
            attempts.push_back(std::move(a));
        }
        for (const HumanoidNamingScheme& s : humanoidNamingSchemes()) {
            Attempt a{"names:" + s.name, std::vector<int32_t>(layout.jointCount(), -1), 0};
            for (const auto& [joint, candidates] : s.candidates) {
                const std::optional<size_t> j = layout.findJoint(joint);
                if (!j) continue;
                for (const std::string& c : candidates)
                    if (const auto it = byName.find(normalisedName(c)); it != byName.end() &&
                        std::find(a.nodes.begin(), a.nodes.end(), it->second) == a.nodes.end()) {
                        a.nodes[*j] = it->second;
                        ++a.mapped;
                        break;
                    }
            }
            attempts.push_back(std::move(a));
        }
        const Attempt* best = &attempts[0];
        for (const Attempt& a : attempts)
            if (a.mapped > best->mapped) best = &a;
        if (best->mapped == 0) return {};
        model.nodeOfJoint = best->nodes;
        return best->name;
    }

    void applyOverrides(const core::PoseLayout& layout) {
        for (const auto& [joint, nodeName] : options.jointOverrides) {
            const std::optional<size_t> j = layout.findJoint(joint);
            if (!j) fail(file() + ": joint override '" + joint + "': layout '" + layout.name() + "' has no such joint");
            int32_t found = -1;
            for (size_t n = 1; n < model.nodes.size() && found < 0; ++n)
                if (model.nodes[n].name == nodeName) found = static_cast<int32_t>(n);
            if (found < 0) fail(file() + ": joint override '" + joint + "' = '" + nodeName + "': the model has no node of that name");
            model.nodeOfJoint[*j] = found;
        }
    }

    bool isAncestorNode(int32_t ancestor, int32_t node) const {
        for (int32_t p = model.nodes[static_cast<size_t>(node)].parent; p >= 0; p = model.nodes[static_cast<size_t>(p)].parent)
            if (p == ancestor) return true;
        return false;
    }

    void map() {
        const core::LayoutPtr layoutPtr = options.layout ? options.layout : core::humanoidLayout();
        const core::PoseLayout& layout = *layoutPtr;
        model.layout = layoutPtr;
        model.nodeOfJoint.assign(layout.jointCount(), -1);
        std::string source = mapVrm(layout);
        if (source.empty()) source = mapByNames(layout);
        if (!options.jointOverrides.empty()) {
            applyOverrides(layout);
            source = source.empty() ? "overrides" : source + "+overrides";
        }
        // one node drives at most one joint
        for (size_t j = 0; j < layout.jointCount(); ++j)
            for (size_t k = 0; k < j; ++k)
                if (model.nodeOfJoint[j] >= 0 && model.nodeOfJoint[j] == model.nodeOfJoint[k]) {
                    warn("node '" + model.nodes[static_cast<size_t>(model.nodeOfJoint[j])].name + "' maps to both " +
                         layout.jointName(k) + " and " + layout.jointName(j) + "; " + layout.jointName(j) + " left unmapped");
                    model.nodeOfJoint[j] = -1;
                }
        size_t mapped = 0;
        for (const int32_t n : model.nodeOfJoint) mapped += n >= 0;
        if (anySkin) {
            bool skinMapped = false;
            for (const SkinJoint& s : model.skinJoints)
                for (const int32_t n : model.nodeOfJoint)
                    if (n >= 0 && (static_cast<uint32_t>(n) == s.node || isAncestorNode(n, static_cast<int32_t>(s.node))))
                        skinMapped = true;
            if (!skinMapped)
                fail(file() + ": none of the skin's joints maps onto a joint of layout '" + layout.name() +
                     "' (no VRM humanoid extension, no known bone names such as 'Hips' or 'mixamorig:Hips'); name them in "
                     "the experiment's bone_map (layout joint = \"node name\"; LoadOptions::jointOverrides in C++). The app falls back to the mannequin.");
        } else if (mapped == 0) {
            for (size_t j = 0; j < layout.jointCount(); ++j)
                if (layout.parent(j) == core::PoseLayout::kRoot) {
                    model.nodeOfJoint[j] = 0;  // the synthetic root
                    break;
                }
            source = "root";
            warn("the model has no skin and no node named after a layout joint: a rigid model posed by the layout's root joint");
        } else {
            warn("the model has no skin: its meshes are rigid parts of their nodes");
        }
        // hierarchy sanity: a mapped joint's node should lie below its mapped ancestor's node
        for (size_t j = 0; j < layout.jointCount(); ++j) {
            const int32_t n = model.nodeOfJoint[j];
            if (n <= 0) continue;
            for (int32_t p = layout.parent(j); p != core::PoseLayout::kRoot; p = layout.parent(static_cast<size_t>(p))) {
                const int32_t pn = model.nodeOfJoint[static_cast<size_t>(p)];
                if (pn < 0) continue;
                if (!isAncestorNode(pn, n))
                    warn("node '" + model.nodes[static_cast<size_t>(n)].name + "' (" + layout.jointName(j) +
                         ") is not below node '" + model.nodes[static_cast<size_t>(pn)].name + "' (" +
                         layout.jointName(static_cast<size_t>(p)) + ")");
                break;
            }
        }
        model.mappingSource = source;
    }
};

}  // namespace

namespace gltf_detail {

AvatarModel buildAvatarModel(const tinygltf::Model& g, const std::string& file, const LoadOptions& options) {
    Builder b(g, file, options);
    b.buildNodes();
    b.buildMaterials();
    b.buildMeshes();
    if (b.model.primitives.empty()) fail(file + ": the model has no triangle mesh");
    b.map();
    const bool vrm0 = g.extensions.count("VRMC_vrm") == 0 && g.extensions.count("VRM") != 0;
    const bool turn = options.facing == ModelFacing::MinusZ || (options.facing == ModelFacing::Auto && vrm0);
    if (!(options.scale > 0.0f) || !std::isfinite(options.scale))
        fail(file + ": LoadOptions::scale must be positive, is " + std::to_string(options.scale));
    if (!std::isfinite(options.offset.x) || !std::isfinite(options.offset.y) || !std::isfinite(options.offset.z))
        fail(file + ": LoadOptions::offset must be finite");
    const core::Quat facingTurn = turn ? glm::angleAxis(3.14159265358979f, Vec3{0, 1, 0}) : core::kIdentityQuat;
    const float rotationLength = glm::length(options.rotation);
    if (!(rotationLength > 1e-6f) || !std::isfinite(rotationLength))
        fail(file + ": LoadOptions::rotation must be a finite, non-zero quaternion");
    bakeRootTransform(b.model, (options.rotation / rotationLength) * facingTurn, options.scale, options.offset);
    const Vec3 extent = b.model.boundsMax - b.model.boundsMin;
    const float size = std::max({extent.x, extent.y, extent.z});
    if (!(size >= options.minSize && size <= options.maxSize)) {
        std::ostringstream s;
        s << file << ": the model is " << size << " m across (bind pose), outside [" << options.minSize << ", "
          << options.maxSize << "] m";
        if (size > options.maxSize) s << "; authored in centimetres? load it with scale = 0.01";
        if (size < options.minSize && size > 0.0f) s << "; give a scale to make it human-sized";
        fail(s.str());
    }
    b.model.name = file;
    return std::move(b.model);
}

}  // namespace gltf_detail

}  // namespace posesynth::avatars
