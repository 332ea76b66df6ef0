#pragma once
// A PoseLayout is the structure of a body: labelled joint groups, joint names, parents and rest
// offsets. It is built once from raw data by a validating builder and is immutable afterwards, so
// every layout a converter sees is valid. Joints are stored group by group in declaration order;
// a parent always comes before its children.

#include "posesynth/core/math.hpp"
#include "posesynth/core/result.hpp"

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace posesynth::core {

struct JointGroup {
    std::string label;
    uint32_t first = 0;  // index of the group's first joint in the layout
    uint32_t count = 0;
};

class PoseLayout {
public:
    static constexpr int32_t kRoot = -1;  // parent index of a joint attached to the pelvis point

    const std::string& name() const { return name_; }
    std::span<const JointGroup> groups() const { return groups_; }
    size_t groupCount() const { return groups_.size(); }
    size_t jointCount() const { return names_.size(); }
    const std::string& jointName(size_t joint) const { return names_[joint]; }
    // Parent joint index, or kRoot. Root joints hang from the anchor, displaced by the pelvis offset.
    int32_t parent(size_t joint) const { return parents_[joint]; }
    // Offset of the joint from its parent in the parent's rest frame (root: from the anchor).
    const Vec3& restOffset(size_t joint) const { return offsets_[joint]; }
    uint32_t groupOf(size_t joint) const { return groupOfJoint_[joint]; }

    std::optional<size_t> findGroup(std::string_view label) const;
    std::optional<size_t> findJoint(std::string_view name) const;
    // Same group labels and counts in the same order: Poses of the two layouts are interchangeable.
    bool sameShape(const PoseLayout& other) const;

private:
    friend class PoseLayoutBuilder;
    PoseLayout() = default;

    std::string name_;
    std::vector<JointGroup> groups_;
    std::vector<std::string> names_;
    std::vector<int32_t> parents_;
    std::vector<Vec3> offsets_;
    std::vector<uint32_t> groupOfJoint_;
};

using LayoutPtr = std::shared_ptr<const PoseLayout>;

// Raw, unvalidated layout data, as it comes from code or from an experiment file.
struct RawJoint {
    std::string name;
    std::string parent;  // empty: a root joint
    Vec3 restOffset{0.0f};
};

struct RawJointGroup {
    std::string label;
    std::vector<RawJoint> joints;
    int declaredCount = -1;  // when >= 0 it must equal joints.size()
};

struct RawLayout {
    std::string name;
    std::vector<RawJointGroup> groups;
};

// Where in the raw data a build error lies (-1 = not about a particular group/joint).
struct LayoutError {
    std::string message;
    int group = -1;
    int joint = -1;
};

class PoseLayoutBuilder {
public:
    // Validates: a name, at least one group, non-empty unique labels, non-empty groups whose
    // declared count matches, unique non-empty joint names, parents that exist and come earlier,
    // finite offsets. Returns every problem found, not just the first.
    static std::variant<LayoutPtr, std::vector<LayoutError>> build(const RawLayout& raw);
    // Convenience for code-defined layouts: all errors joined into one message.
    static Result<LayoutPtr> buildOrError(const RawLayout& raw);
};

// Built-in layouts (docs/pose.md lists every joint index).
const LayoutPtr& humanoidLayout();   // "humanoid", 65 joints
const LayoutPtr& leftArmLayout();    // "left_arm": Left Arm 4 + Left Finger 20
const LayoutPtr& rightArmLayout();   // "right_arm": Right Arm 4 + Right Finger 20
// nullptr when there is no built-in layout of that name.
LayoutPtr builtinLayout(std::string_view name);
std::span<const std::string_view> builtinLayoutNames();

// Raw data of the humanoid, e.g. to derive custom layouts (a tail, extra arms) from it.
RawLayout humanoidRawLayout();

}  // namespace posesynth::core
