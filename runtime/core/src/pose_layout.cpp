#include "posesynth/core/pose_layout.hpp"

#include <array>
#include <unordered_map>
#include <unordered_set>

namespace posesynth::core {

std::optional<size_t> PoseLayout::findGroup(std::string_view label) const {
    for (size_t i = 0; i < groups_.size(); ++i)
        if (groups_[i].label == label) return i;
    return std::nullopt;
}

std::optional<size_t> PoseLayout::findJoint(std::string_view name) const {
    for (size_t i = 0; i < names_.size(); ++i)
        if (names_[i] == name) return i;
    return std::nullopt;
}

bool PoseLayout::sameShape(const PoseLayout& other) const {
    if (this == &other) return true;
    if (groups_.size() != other.groups_.size()) return false;
    for (size_t i = 0; i < groups_.size(); ++i)
        if (groups_[i].label != other.groups_[i].label || groups_[i].count != other.groups_[i].count) return false;
    return true;
}

std::variant<LayoutPtr, std::vector<LayoutError>> PoseLayoutBuilder::build(const RawLayout& raw) {
    std::vector<LayoutError> errors;
    if (raw.name.empty()) errors.push_back({"layout has no name", -1, -1});
    if (raw.groups.empty()) errors.push_back({"layout '" + raw.name + "' has no joint groups", -1, -1});

    auto layout = std::shared_ptr<PoseLayout>(new PoseLayout());
    layout->name_ = raw.name;
    std::unordered_set<std::string> labels;
    std::unordered_map<std::string, int32_t> jointIndex;

    for (size_t g = 0; g < raw.groups.size(); ++g) {
        const RawJointGroup& group = raw.groups[g];
        const int gi = static_cast<int>(g);
        if (group.label.empty()) errors.push_back({"joint group has an empty label", gi, -1});
        else if (!labels.insert(group.label).second)
            errors.push_back({"joint group label '" + group.label + "' is used twice", gi, -1});
        if (group.joints.empty()) errors.push_back({"joint group '" + group.label + "' has no joints", gi, -1});
        if (group.declaredCount >= 0 && static_cast<size_t>(group.declaredCount) != group.joints.size())
            errors.push_back({"joint group '" + group.label + "' declares " + std::to_string(group.declaredCount) +
                                  " joints but lists " + std::to_string(group.joints.size()),
                              gi, -1});

        JointGroup out{group.label, static_cast<uint32_t>(layout->names_.size()),
                       static_cast<uint32_t>(group.joints.size())};
        for (size_t j = 0; j < group.joints.size(); ++j) {
            const RawJoint& joint = group.joints[j];
            const int ji = static_cast<int>(j);
            int32_t parent = PoseLayout::kRoot;
            if (joint.name.empty()) errors.push_back({"joint has an empty name", gi, ji});
            if (!joint.parent.empty()) {
                auto it = jointIndex.find(joint.parent);
                if (it != jointIndex.end()) parent = it->second;
                else if (joint.parent == joint.name)
                    errors.push_back({"joint '" + joint.name + "' is its own parent", gi, ji});
                else
                    errors.push_back({"joint '" + joint.name + "' has parent '" + joint.parent +
                                          "', which is not a joint declared before it",
                                      gi, ji});
            }
            if (!isFinite(joint.restOffset))
                errors.push_back({"joint '" + joint.name + "' has a non-finite rest offset", gi, ji});
            const auto index = static_cast<int32_t>(layout->names_.size());
            if (!joint.name.empty() && !jointIndex.emplace(joint.name, index).second)
                errors.push_back({"joint name '" + joint.name + "' is used twice", gi, ji});
            layout->names_.push_back(joint.name);
            layout->parents_.push_back(parent);
            layout->offsets_.push_back(joint.restOffset);
            layout->groupOfJoint_.push_back(static_cast<uint32_t>(g));
        }
        layout->groups_.push_back(std::move(out));
    }
    if (!errors.empty()) return errors;
    return LayoutPtr(std::move(layout));
}

Result<LayoutPtr> PoseLayoutBuilder::buildOrError(const RawLayout& raw) {
    auto built = build(raw);
    if (auto* ok = std::get_if<LayoutPtr>(&built)) return *ok;
    std::string message;
    for (const LayoutError& e : std::get<std::vector<LayoutError>>(built)) {
        if (!message.empty()) message += "; ";
        message += e.message;
    }
    return Result<LayoutPtr>::failure(message);
}

namespace {

// One side of the body, described for the left (+X) side; the right side mirrors x.
RawJointGroup armGroup(const std::string& side, float sx, const std::string& chestParent) {
    return {side + " Arm",
            {{side + "Shoulder", chestParent, {sx * 0.04f, 0.08f, 0.0f}},
             {side + "UpperArm", side + "Shoulder", {sx * 0.13f, 0.0f, 0.0f}},
             {side + "LowerArm", side + "UpperArm", {sx * 0.28f, 0.0f, 0.0f}},
             {side + "Hand", side + "LowerArm", {sx * 0.25f, 0.0f, 0.0f}}},
            4};
}

RawJointGroup fingerGroup(const std::string& side, float sx) {
    struct Finger {
        const char* name;
        std::array<const char*, 4> segments;
        std::array<Vec3, 4> offsets;  // left side
    };
    static const std::array<Finger, 5> fingers{{
        {"Thumb", {"Metacarpal", "Proximal", "Distal", "Tip"},
         {Vec3{0.025f, -0.01f, 0.03f}, Vec3{0.035f, 0.0f, 0.02f}, Vec3{0.03f, 0.0f, 0.01f}, Vec3{0.025f, 0.0f, 0.0f}}},
        {"Index", {"Proximal", "Intermediate", "Distal", "Tip"},
         {Vec3{0.09f, 0.0f, 0.025f}, Vec3{0.04f, 0.0f, 0.0f}, Vec3{0.025f, 0.0f, 0.0f}, Vec3{0.02f, 0.0f, 0.0f}}},
        {"Middle", {"Proximal", "Intermediate", "Distal", "Tip"},
         {Vec3{0.095f, 0.0f, 0.005f}, Vec3{0.045f, 0.0f, 0.0f}, Vec3{0.028f, 0.0f, 0.0f}, Vec3{0.022f, 0.0f, 0.0f}}},
        {"Ring", {"Proximal", "Intermediate", "Distal", "Tip"},
         {Vec3{0.09f, 0.0f, -0.015f}, Vec3{0.04f, 0.0f, 0.0f}, Vec3{0.026f, 0.0f, 0.0f}, Vec3{0.02f, 0.0f, 0.0f}}},
        {"Little", {"Proximal", "Intermediate", "Distal", "Tip"},
         {Vec3{0.08f, 0.0f, -0.035f}, Vec3{0.03f, 0.0f, 0.0f}, Vec3{0.02f, 0.0f, 0.0f}, Vec3{0.018f, 0.0f, 0.0f}}},
    }};
    RawJointGroup group{side + " Finger", {}, 20};
    for (const Finger& f : fingers) {
        std::string parent = side + "Hand";
        for (size_t s = 0; s < 4; ++s) {
            std::string name = side + f.name + f.segments[s];
            Vec3 offset = f.offsets[s];
            offset.x *= sx;
            group.joints.push_back({name, parent, offset});
            parent = name;
        }
    }
    return group;
}

RawJointGroup legGroup(const std::string& side, float sx) {
    return {side + " Leg",
            {{side + "UpperLeg", "Hips", {sx * 0.09f, -0.05f, 0.0f}},
             {side + "LowerLeg", side + "UpperLeg", {0.0f, -0.42f, 0.0f}},
             {side + "Foot", side + "LowerLeg", {0.0f, -0.40f, 0.0f}},
             {side + "Toes", side + "Foot", {0.0f, -0.06f, 0.13f}},
             {side + "ToesEnd", side + "Toes", {0.0f, 0.0f, 0.06f}}},
            5};
}

RawLayout armOnlyRaw(const std::string& name, const std::string& side, float sx) {
    RawLayout raw{name, {armGroup(side, sx, ""), fingerGroup(side, sx)}};
    raw.groups[0].joints[0].restOffset = Vec3{0.0f};  // the anchor sits at the shoulder root
    return raw;
}

LayoutPtr buildBuiltin(const RawLayout& raw) {
    auto result = PoseLayoutBuilder::buildOrError(raw);
    assert(result.isOk() && "built-in layout data is invalid");
    return result.value();
}

}  // namespace

RawLayout humanoidRawLayout() {
    RawLayout raw;
    raw.name = "humanoid";
    raw.groups.push_back({"Spine",
                          {{"Hips", "", {0.0f, 0.95f, 0.0f}},
                           {"Spine", "Hips", {0.0f, 0.10f, 0.0f}},
                           {"Chest", "Spine", {0.0f, 0.12f, 0.0f}},
                           {"UpperChest", "Chest", {0.0f, 0.12f, 0.0f}}},
                          4});
    raw.groups.push_back({"Head",
                          {{"Neck", "UpperChest", {0.0f, 0.15f, 0.0f}},
                           {"Head", "Neck", {0.0f, 0.10f, 0.0f}},
                           {"Jaw", "Head", {0.0f, -0.03f, 0.08f}}},
                          3});
    raw.groups.push_back(armGroup("Left", 1.0f, "UpperChest"));
    raw.groups.push_back(armGroup("Right", -1.0f, "UpperChest"));
    raw.groups.push_back(fingerGroup("Left", 1.0f));
    raw.groups.push_back(fingerGroup("Right", -1.0f));
    raw.groups.push_back(legGroup("Left", 1.0f));
    raw.groups.push_back(legGroup("Right", -1.0f));
    return raw;
}

const LayoutPtr& humanoidLayout() {
    static const LayoutPtr layout = buildBuiltin(humanoidRawLayout());
    return layout;
}

const LayoutPtr& leftArmLayout() {
    static const LayoutPtr layout = buildBuiltin(armOnlyRaw("left_arm", "Left", 1.0f));
    return layout;
}

const LayoutPtr& rightArmLayout() {
    static const LayoutPtr layout = buildBuiltin(armOnlyRaw("right_arm", "Right", -1.0f));
    return layout;
}

std::span<const std::string_view> builtinLayoutNames() {
    static constexpr std::array<std::string_view, 3> names{"humanoid", "left_arm", "right_arm"};
    return names;
}

LayoutPtr builtinLayout(std::string_view name) {
    if (name == "humanoid") return humanoidLayout();
    if (name == "left_arm") return leftArmLayout();
    if (name == "right_arm") return rightArmLayout();
    return nullptr;
}

}  // namespace posesynth::core
