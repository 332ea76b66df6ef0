// An example converter plugin (docs/converters.md, "Plugins"): two converter types and a rig
// source kind (example_circle.cpp) a lab could write without rebuilding PoseSynth.
//
//   example_follow_hmd  a PoseMapper that reads a user's rig: the avatar's anchor goes under the
//                       HMD's floor projection, facing where the HMD looks, and the head joint
//                       turns to the HMD's orientation.
//   example_angle_scale a PoseRemapper that scales the rotation angle of chosen joint groups
//                       (1 = unchanged, 0 = rest, 1.5 = exaggerated), a run-time parameter.
#include "posesynth/config/plugin.hpp"
#include "posesynth/core/converter.hpp"
#include "posesynth/core/math.hpp"
#include "posesynth/core/rig.hpp"

#include <algorithm>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

namespace example {

using namespace posesynth;

class FollowHmd final : public core::ConverterType<FollowHmd> {
public:
    static constexpr std::string_view kTypeName = "example_follow_hmd";
    static constexpr InputCount kInputCount{0, 0};  // a PoseMapper: no input Pose, a rig

    FollowHmd(std::string name, std::string user, std::string output, std::string headJoint)
        : ConverterType(std::move(name), {}, std::move(output)),
          user_(std::move(user)),
          headJoint_(std::move(headJoint)) {}

    // The graph hands doBind the rig of this user (BindContext::rig) and keeps it current.
    std::string_view rigName() const override { return user_; }

protected:
    // A disabled mapper keeps its last output; there is no input to pass through.
    bool passThroughWhenDisabled() const override { return false; }

    core::Status doBind(const core::BindContext& context, core::WriteMask& writes) override {
        if (!context.rig)
            return core::Status::error(std::string(kTypeName) + " '" + name() + "': no rig for user '" + user_ + "'");
        const auto head = context.outputLayout->findJoint(headJoint_);
        if (!head)
            return core::Status::error(std::string(kTypeName) + " '" + name() + "': output '" + output() +
                                       "' (layout '" + context.outputLayout->name() + "') has no joint '" + headJoint_ +
                                       "'");
        rig_ = context.rig;
        head_ = *head;
        writes.anchor = true;
        writes.joints[head_] = 1;
        return core::Status::ok();
    }

    void doRun(const core::EvalContext&, std::span<const core::Pose* const>, core::Pose& out) override {
        const core::TrackedPose& hmd = (*rig_)[core::BindPoint::Head];
        if (!hmd.usable()) return;  // keep the last pose until the HMD is tracked again
        const core::Quat& q = hmd.pose.rotation;
        // The HMD looks along its -Z. Looking straight up or down, the horizontal part of the view
        // direction vanishes; the top of the head then says where the face points.
        core::Vec3 forward = q * core::Vec3{0.0f, 0.0f, -1.0f};
        if (forward.x * forward.x + forward.z * forward.z < 1e-6f) {
            const core::Vec3 up = q * core::Vec3{0.0f, 1.0f, 0.0f};
            forward = forward.y > 0.0f ? -up : up;
        }
        const float yaw = std::atan2(forward.x, forward.z);  // the avatar faces +Z at yaw 0
        out.anchorPosition = {hmd.pose.position.x, 0.0f, hmd.pose.position.z};
        out.anchorRotation = core::quatFromAxisAngle({0.0f, 1.0f, 0.0f}, yaw);
        // Head frame in the world: the HMD's frame turned half a turn about its +Y (the avatar's
        // face is +Z, the view is -Z). The joints above the head are taken to be at rest.
        const core::Quat headWorld = q * core::quatFromAxisAngle({0.0f, 1.0f, 0.0f}, 3.14159265f);
        out.joints[head_] = glm::normalize(glm::inverse(out.anchorRotation) * headWorld);
    }

private:
    std::string user_;
    std::string headJoint_;
    const core::Rig* rig_ = nullptr;
    size_t head_ = 0;
};

class AngleScale final : public core::ConverterType<AngleScale> {
public:
    static constexpr std::string_view kTypeName = "example_angle_scale";
    static constexpr InputCount kInputCount{1, 1};
    static constexpr core::ParameterId kScale{"scale"};  // its one run-time parameter, declared once

    AngleScale(std::string name, std::string input, std::string output, std::vector<std::string> groups, double scale)
        : ConverterType(std::move(name), {std::move(input)}, std::move(output)),
          groups_(std::move(groups)),
          scale_(static_cast<float>(scale)) {}

    std::vector<core::ParameterInfo> parameters() const override {
        // Held as a float: values are recorded and answered as the float's shortest text.
        return {{std::string(kScale.name), 0.0, 4.0, "factor on the rotation angle of the chosen groups' joints",
                 core::ValueType::Float}};
    }

protected:
    core::Status doBind(const core::BindContext& context, core::WriteMask& writes) override {
        const core::PoseLayout& in = *context.inputLayouts[0];
        const core::PoseLayout& out = *context.outputLayout;
        if (!in.sameShape(out))
            return core::Status::error(std::string(kTypeName) + " '" + name() + "': input '" + inputs()[0] +
                                       "' and output '" + output() + "' must have the same joint groups");
        scaled_.assign(out.jointCount(), 0);
        for (const std::string& label : groups_) {
            const auto g = out.findGroup(label);
            if (!g)
                return core::Status::error(std::string(kTypeName) + " '" + name() + "': output '" + output() +
                                           "' has no joint group \"" + label + "\"");
            const core::JointGroup& group = out.groups()[*g];
            for (uint32_t j = group.first; j < group.first + group.count; ++j) scaled_[j] = 1;
        }
        writes.writeAll();
        return core::Status::ok();
    }

    void doRun(const core::EvalContext&, std::span<const core::Pose* const> inputs, core::Pose& out) override {
        const core::Pose& in = *inputs[0];
        out.anchorPosition = in.anchorPosition;
        out.anchorRotation = in.anchorRotation;
        out.pelvisOffset = in.pelvisOffset;
        for (size_t j = 0; j < in.joints.size(); ++j) {
            if (!scaled_[j]) {
                out.joints[j] = in.joints[j];
                continue;
            }
            // The same rotation about the same axis, by scale times the angle (shorter arc).
            const core::Quat q = in.joints[j].w < 0.0f ? -in.joints[j] : in.joints[j];
            const float s = std::sqrt(q.x * q.x + q.y * q.y + q.z * q.z);
            if (s < 1e-7f) {
                out.joints[j] = core::kIdentityQuat;
                continue;
            }
            const float angle = 2.0f * std::atan2(s, q.w);
            out.joints[j] = core::quatFromAxisAngle(core::Vec3{q.x, q.y, q.z} / s, angle * scale_);
        }
    }

    core::Status doSetParameter(std::string_view, double value) override {
        scale_ = static_cast<float>(value);
        return core::Status::ok();
    }
    std::optional<double> doGetParameter(std::string_view param) const override {
        if (param == kScale.name) return scale_;
        return std::nullopt;
    }

private:
    std::vector<std::string> groups_;
    float scale_;
    std::vector<uint8_t> scaled_;  // per output joint: in a chosen group
};

std::unique_ptr<core::Converter> makeFollowHmd(config::ConverterSpec& s) {
    const std::string user = s.string("user", "");
    if (user.empty()) s.error("user", "missing: the user whose HMD the avatar follows", "user = \"A\"");
    const std::string head = s.string("head_joint", "Head");
    return std::make_unique<FollowHmd>(s.name(), user, s.output(), head);
}

std::unique_ptr<core::Converter> makeAngleScale(config::ConverterSpec& s) {
    const std::vector<std::string> groups = s.strings("groups");
    if (groups.empty())
        s.error("groups", "missing: the joint groups whose rotation angles are scaled", "groups = [\"Left Arm\"]");
    const double scale = s.number("scale", 1.0, 0.0, 4.0);
    return std::make_unique<AngleScale>(s.name(), s.inputs().empty() ? "" : s.inputs()[0], s.output(), groups, scale);
}

void registerCircleSource(config::PluginRegistrar& r);  // example_circle.cpp: source = "example_circle"

void registerTypes(config::PluginRegistrar& r) {
    registerCircleSource(r);
    r.add<FollowHmd>("example plugin: anchor under the HMD's floor projection, head turned to the HMD", makeFollowHmd);
    r.add<AngleScale>("example plugin: scales the rotation angles of chosen joint groups", makeAngleScale);
}

}  // namespace example

POSESYNTH_PLUGIN(example::registerTypes)
