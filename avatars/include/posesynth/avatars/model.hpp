#pragma once
// The CPU-side avatar asset: what avatars/ produces (glTF/VRM loader, procedural generator) and
// render/ uploads and draws. Plain data, no Vulkan types. The seam between the two modules:
// render/ only reads these structs and the skinning palette that AvatarPoser computes.

#include "posesynth/core/math.hpp"
#include "posesynth/core/pose.hpp"
#include "posesynth/core/pose_layout.hpp"

#include <glm/mat4x4.hpp>
#include <glm/vec2.hpp>
#include <glm/vec4.hpp>

#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace posesynth::avatars {

// One skinned vertex. `joints` index AvatarModel::skinJoints (not nodes); weights sum to 1.
// A rigid (unskinned) vertex uses one joint with weight 1.
struct Vertex {
    glm::vec3 position{0.0f};  // model space, bind pose, metres
    glm::vec3 normal{0.0f, 1.0f, 0.0f};
    glm::vec2 uv{0.0f};
    glm::u16vec4 joints{0};
    glm::vec4 weights{1.0f, 0.0f, 0.0f, 0.0f};
};

// RGBA8, rows top to bottom.
struct Texture {
    uint32_t width = 0;
    uint32_t height = 0;
    std::vector<uint8_t> rgba;
};

struct Material {
    std::string name;
    glm::vec4 baseColor{1.0f};  // linear RGBA; multiplies the texture
    int32_t baseColorTexture = -1;  // index into AvatarModel::textures, -1 = none
};

// A triangle list with one material.
struct Primitive {
    std::vector<Vertex> vertices;
    std::vector<uint32_t> indices;
    uint32_t material = 0;
};

// A node of the avatar's own skeleton (glTF node / procedural bone), in the avatar's own axes.
// Parents come before children in AvatarModel::nodes.
struct Node {
    std::string name;
    int32_t parent = -1;
    core::Transform restLocal;  // rest (bind) transform relative to the parent node
    glm::vec3 restScale{1.0f};
};

// A joint of the skin: the node it follows and its inverse bind matrix (model space).
struct SkinJoint {
    uint32_t node = 0;
    glm::mat4 inverseBind{1.0f};
};

struct AvatarModel {
    std::string name;    // for messages: file name or generator name
    std::vector<Node> nodes;
    std::vector<SkinJoint> skinJoints;
    std::vector<Primitive> primitives;
    std::vector<Material> materials;
    std::vector<Texture> textures;

    // Which Pose layout drives this avatar, and for each layout joint the node it drives
    // (-1 = the avatar has no such bone; it then follows its parent).
    core::LayoutPtr layout;
    std::vector<int32_t> nodeOfJoint;

    // Axis-aligned bounds of the bind-pose mesh (model space), for framing and sanity checks.
    // (Loaded models: the mesh as the rest pose shows it, see updateRestBounds in poser.hpp.)
    glm::vec3 boundsMin{0.0f};
    glm::vec3 boundsMax{0.0f};

    // Added by avatars/ (loader): how nodeOfJoint was found ("vrm0", "vrm1", "names:mixamo",
    // "root", "procedural", ...) and the non-fatal problems met while loading (each names the
    // file and the element), for the app to print.
    std::string mappingSource;
    std::vector<std::string> warnings;
};

}  // namespace posesynth::avatars
