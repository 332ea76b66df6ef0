#pragma once
// glTF 2.0 (.gltf, .glb) and VRM 0.x / 1.0 avatars: loading into an AvatarModel, mapping the
// skeleton onto a Pose layout, and a small writer (test assets, exporting mannequins).
// docs/avatars.md documents every rule, warning and error.

#include "posesynth/avatars/model.hpp"
#include "posesynth/core/pose_layout.hpp"
#include "posesynth/core/result.hpp"

#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <span>
#include <string>
#include <string_view>

namespace posesynth::avatars {

enum class ModelFacing {  // (avatars::Facing is the BVH clip facing of bvh_humanoid.hpp)
    Auto = 0,  // VRM 0.x models face -Z, everything else +Z
    PlusZ,
    MinusZ,    // rotated 180 degrees about +Y on load so that the avatar faces +Z
};

struct LoadOptions {
    core::LayoutPtr layout;  // the layout that drives the avatar; null = core::humanoidLayout()
    // Layout joint name -> glTF node name; wins over VRM and name-based mapping. An entry naming
    // an unknown joint or node is an error.
    std::map<std::string, std::string, std::less<>> jointOverrides;
    ModelFacing facing = ModelFacing::Auto;
    // Uniform scale applied to the whole model (e.g. 0.01 for a model authored in centimetres).
    float scale = 1.0f;
    // Then a rotation and an offset in the model's own frame (after the facing turn and the scale):
    // a model authored Z-up, or with its origin away from its feet. Baked into the model like the
    // facing (bakeRootTransform), so the rest pose's skinning palette stays the identity and the
    // Pose's anchor carries the model, offset included, wherever the Pose goes.
    core::Quat rotation{core::kIdentityQuat};
    core::Vec3 offset{0.0f};
    // Rest-pose bounds (updateRestBounds, after `scale`) whose largest extent lies outside [minSize, maxSize] metres
    // are an error that suggests a scale.
    float minSize = 0.01f;
    float maxSize = 100.0f;
};

// Loads .gltf / .glb (by content: a .glb starts with "glTF"). Errors name the file and what is
// wrong; non-fatal problems become AvatarModel::warnings. AvatarModel::mappingSource says how the
// layout was mapped: "vrm0", "vrm1", "names" (layout joint names), "names:<scheme>" (a
// bvh_humanoid.hpp naming scheme, e.g. mixamo), "root" (no skin, nothing named: the whole model
// follows the layout's root joint), each with "+overrides" when LoadOptions::jointOverrides
// contributed.
core::Result<AvatarModel> loadAvatar(const std::filesystem::path& path, const LoadOptions& options = {});
// The same from bytes; `name` is used in messages, external files resolve against `baseDir`.
core::Result<AvatarModel> loadAvatarFromMemory(std::span<const uint8_t> bytes, std::string_view name,
                                               const LoadOptions& options = {},
                                               const std::filesystem::path& baseDir = {});

// The app's fallback: loadAvatar, or when that fails the mannequin of options.layout (humanoid by
// default) with `fallback` set and the load error in `message` (for the app to print).
struct LoadedAvatar {
    AvatarModel model;
    bool fallback = false;
    std::string message;
};
LoadedAvatar loadAvatarOrMannequin(const std::filesystem::path& path, const LoadOptions& options = {});

// VRM humanoid bone name -> layout joint name ("" when the layout has no such joint, e.g. eyes).
// VRM 0.x thumbs are Proximal/Intermediate/Distal = our Metacarpal/Proximal/Distal.
std::string layoutJointFromVrmBone(std::string_view vrmBone, int vrmMajorVersion);
// The inverse: layout joint name -> VRM bone name ("" when VRM has no such bone: tips, ToesEnd).
std::string vrmBoneFromLayoutJoint(std::string_view joint, int vrmMajorVersion);

// Bakes a rotation and uniform scale applied at the model origin into the model: vertices,
// normals, bounds, root nodes' rest transforms and inverse bind matrices change so that the
// skinning palette of the rest pose stays the identity.
void bakeRootTransform(AvatarModel& model, const core::Quat& rotation, float scale);
// The same followed by a translation: v' = offset + rotation * (scale * v).
void bakeRootTransform(AvatarModel& model, const core::Quat& rotation, float scale, const core::Vec3& offset);

enum class HumanoidExtension { None = 0, Vrm0, Vrm1 };

struct WriteOptions {
    HumanoidExtension humanoid = HumanoidExtension::None;  // from model.nodeOfJoint + layout names
    bool binary = false;  // .glb; otherwise .gltf with the buffer and images embedded as data URIs
};

// Writes nodes (TRS), one skin (every skin joint), one mesh (every primitive: POSITION, NORMAL,
// TEXCOORD_0, JOINTS_0, WEIGHTS_0, indices), materials and textures (PNG). The mesh hangs from a
// node of its own at the root.
core::Status writeGltf(const AvatarModel& model, const std::filesystem::path& path, const WriteOptions& options = {});

}  // namespace posesynth::avatars
