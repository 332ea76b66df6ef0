#pragma once
// BVH (Biovision Hierarchy) motion-capture clips: a joint hierarchy with rest offsets, followed by
// one line of channel values per frame.
//
// Conventions (the de-facto BVH standard, as written by CMU/cgspeed, MotionBuilder and Blender):
// - A joint's local transform at a frame is: first rotate, then translate (core::Transform).
//   translation = OFFSET + (Xposition, Yposition, Zposition) from the position channels it has;
//   rotation    = the product of its rotation channels IN THE ORDER LISTED, angles in degrees.
//   "CHANNELS 3 Zrotation Xrotation Yrotation" gives R = Rz * Rx * Ry, so a point in the joint's
//   frame is rotated about Y first, then X, then Z (intrinsic Z-X-Y).
// - World transforms come from forward kinematics: T_world_joint = T_world_parent * T_parent_joint.
// - Units: whatever the file uses (CMU clips are in neither metres nor centimetres). Parsing never
//   guesses; the caller sets BvhClip::unitsToMetres, which scales every translation that
//   worldTransforms() outputs. Axes are taken as they are (BVH files are normally +Y up, like core).
// - End Sites become joints of their own, named "<parent>_End", with endSite = true and no
//   channels, so their world positions (finger tips, head top, toes) are available too.

#include "posesynth/core/math.hpp"
#include "posesynth/core/result.hpp"

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace posesynth::avatars {

enum class Channel : uint8_t {
    Invalid = 0,
    Xposition,
    Yposition,
    Zposition,
    Xrotation,
    Yrotation,
    Zrotation,
};

// "Xposition" … "Zrotation"; "Invalid" for Channel::Invalid.
std::string_view channelName(Channel channel);
// Case-insensitive ("Xrotation", "XROTATION", "xRotation"); Channel::Invalid when unknown.
Channel channelFromName(std::string_view name);
inline bool isRotation(Channel c) {
    return c == Channel::Xrotation || c == Channel::Yrotation || c == Channel::Zrotation;
}
inline bool isPosition(Channel c) {
    return c == Channel::Xposition || c == Channel::Yposition || c == Channel::Zposition;
}

struct BvhJoint {
    std::string name;
    int parent = -1;                // index into BvhClip::joints, always smaller than this joint's; -1 = root
    core::Vec3 offset{0.0f};        // from the parent, in the parent's frame, in file units
    std::vector<Channel> channels;  // in file order; empty for End Sites
    bool endSite = false;
};

struct BvhClip {
    // Limits that parseBvh enforces, so a corrupt or hostile file cannot make it allocate without bound.
    static constexpr size_t kMaxJoints = 1024;        // End Sites included
    static constexpr size_t kMaxValues = 50'000'000;  // frameCount * channelCount

    std::vector<BvhJoint> joints;  // depth-first file order: parents before children
    size_t frameCount = 0;
    double frameTime = 0.0;      // seconds per frame, > 0
    size_t channelCount = 0;     // sum of joints[i].channels.size()
    std::vector<float> values;   // frameCount x channelCount, row-major, channels in joint order
    float unitsToMetres = 1.0f;  // set by the caller; scales translations in worldTransforms()
    // Well-formed motion lines after the frameCount that "Frames:" declares. Some exporters write
    // one more than they declare; these lines are checked, counted here and not kept.
    size_t extraMotionLines = 0;

    double duration() const { return static_cast<double>(frameCount) * frameTime; }
    std::optional<size_t> findJoint(std::string_view name) const;
    // The channel values of one frame (frame < frameCount).
    std::span<const float> frameValues(size_t frame) const;

    // Local transform of every joint at `frame` (out.size() == joints.size(); frame < frameCount).
    // Does not allocate. Translations are scaled by unitsToMetres.
    void localTransforms(size_t frame, std::span<core::Transform> out) const;
    // World transforms of every joint at `frame` by forward kinematics; same preconditions as
    // localTransforms(), no allocation.
    void worldTransforms(size_t frame, std::span<core::Transform> out) const;
};

// Parses BVH text. Errors name the source and line: "walk.bvh:12: expected 3 numbers after OFFSET".
// Never throws on bad input; rejects non-finite numbers, unbalanced braces, unknown channels,
// fewer motion lines than "Frames:" declares, malformed motion lines, and sizes above BvhClip's
// limits. Surplus well-formed motion lines are tolerated (see BvhClip::extraMotionLines).
core::Result<BvhClip> parseBvh(std::string_view text, const std::string& sourceName);
// Reads `path` and parses it, naming `path` in errors.
core::Result<BvhClip> loadBvhFile(const std::string& path);

}  // namespace posesynth::avatars
