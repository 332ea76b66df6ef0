#pragma once
// PoseRemappers: one Pose -> a modified Pose (paper §3.5), plus the small converters the example
// experiments need. docs/converters.md documents every option.

#include "posesynth/core/converter.hpp"

#include <array>
#include <string>
#include <vector>

namespace posesynth::core {

// Left/right mirror. Groups pair when their labels differ only by the keywords; each joint's
// rotation is reflected by negating the chosen components of its quaternion's vector part
// (humanoid: y and z, i.e. reflection across the avatar's YZ plane). Unpaired groups mirror in
// place. The pelvis offset's lateral component flips. With mirrorAnchor the anchor is reflected
// across a world plane (a virtual mirror), keeping the body right-handed.
class PoseMirror final : public ConverterType<PoseMirror> {
public:
    struct Options {
        std::string leftKeyword = "Left";
        std::string rightKeyword = "Right";
        std::array<bool, 3> negate{false, true, true};  // x, y, z components
        bool mirrorAnchor = false;
        Vec3 planePoint{0.0f};
        Vec3 planeNormal{1.0f, 0.0f, 0.0f};
    };
    PoseMirror(std::string name, std::string input, std::string output, Options options);
    static constexpr std::string_view kTypeName = "mirror";
    static constexpr ParameterId kAxisX{"axis.x"}, kAxisY{"axis.y"}, kAxisZ{"axis.z"};  // 0/1: negate that component
    static constexpr ParameterId kMirrorAnchor{"mirror_anchor"};                        // 0/1
    static constexpr InputCount kInputCount{1, 1};
    // Output group g takes its rotations from input group sourceGroup(g) (itself if unpaired).
    size_t sourceGroup(size_t group) const { return sourceGroup_[group]; }
    // Parameters: axis.x|y|z (1: that quaternion component is negated) and mirror_anchor, each 0
    // or 1 (values round to the nearest). A change that breaks the bind rules (no negated axis
    // left, or mirror_anchor without exactly two negated axes or without a valid plane) is refused.
    std::vector<ParameterInfo> parameters() const override;

protected:
    Status doBind(const BindContext& context, WriteMask& writes) override;
    void doRun(const EvalContext& context, std::span<const Pose* const> inputs, Pose& output) override;
    Status doSetParameter(std::string_view name, double value) override;
    std::optional<double> doGetParameter(std::string_view name) const override;

private:
    // Checks the axes and anchor options together and, if they hold, derives sign_ and
    // lateralAxis_ from them; shared by bind and run-time changes so both apply the same rules.
    Status applyAxes(const std::array<bool, 3>& negate, bool mirrorAnchor);

    Options options_;
    std::vector<size_t> sourceGroup_;
    std::vector<uint32_t> sourceJoint_;  // per output joint
    Vec3 sign_{1.0f};
    int lateralAxis_ = -1;     // the component not negated when exactly two are; -1 otherwise
    bool planeValid_ = false;  // planeNormal is finite and non-zero (normalized at bind)
};

// Delays its input by a number of frames (paper) or by a time in milliseconds, interpolating
// between the recorded frames around (now - delay). Until the history reaches back far enough it
// outputs the oldest frame it has (the first frame it saw). The delay can change at run time up
// to the capacity fixed at bind.
class PoseDelayer final : public ConverterType<PoseDelayer> {
public:
    enum class Mode { Frames = 1, Milliseconds = 2 };
    struct Options {
        Mode mode = Mode::Frames;
        uint32_t frames = 0;
        double milliseconds = 0.0;
        // Capacity: the largest delay settable at run time, and for the millisecond mode the
        // highest frame rate the history must hold at that delay.
        uint32_t maxFrames = 0;        // 0: max(frames, 1000)
        double maxMilliseconds = 0.0;  // 0: max(milliseconds, 5000)
        double maxRateHz = 240.0;
    };
    PoseDelayer(std::string name, std::string input, std::string output, Options options);
    static constexpr std::string_view kTypeName = "delay";
    static constexpr ParameterId kFrames{"frames"};    // Mode::Frames
    static constexpr ParameterId kMilliseconds{"ms"};  // Mode::Milliseconds
    static constexpr InputCount kInputCount{1, 1};
    void reset() override;
    // Frames recorded so far (at most the capacity).
    size_t historySize() const { return size_; }
    // Parameters: "frames" (frame mode) or "ms" (millisecond mode).
    std::vector<ParameterInfo> parameters() const override;

protected:
    Status doBind(const BindContext& context, WriteMask& writes) override;
    void doRun(const EvalContext& context, std::span<const Pose* const> inputs, Pose& output) override;
    Status doSetParameter(std::string_view name, double value) override;
    std::optional<double> doGetParameter(std::string_view name) const override;

private:
    struct Sample {
        double time = 0.0;
        Pose pose;
    };
    const Sample& at(size_t age) const { return ring_[(head_ + ring_.size() - age) % ring_.size()]; }

    Options options_;
    std::vector<Sample> ring_;
    size_t head_ = 0;  // index of the newest sample
    size_t size_ = 0;
};

// The offset's position (x, y, z, m) and rotation (Euler x, y, z, degrees) parameters of
// PoseOffset and PoseAttach, declared once for both.
inline constexpr std::array<ParameterId, 3> kPlacementPosition{{{"position.x"}, {"position.y"}, {"position.z"}}};
inline constexpr std::array<ParameterId, 3> kPlacementRotation{{{"rotation.x"}, {"rotation.y"}, {"rotation.z"}}};

// Moves the anchor (doppelgangers). World frame: p' = pivot + R (p - pivot) + t, r' = R r.
// Anchor frame: p' = p + r t, r' = r R. Joints and pelvis pass through.
class PoseOffset final : public ConverterType<PoseOffset> {
public:
    enum class Frame { World = 1, Anchor = 2 };
    struct Options {
        Vec3 position{0.0f};
        Vec3 rotationDegrees{0.0f};  // Euler XYZ, see quatFromEulerDegrees
        Frame frame = Frame::World;
        Vec3 pivot{0.0f};
    };
    PoseOffset(std::string name, std::string input, std::string output, Options options);
    static constexpr std::string_view kTypeName = "offset";
    // Parameters: kPlacementPosition (m) and kPlacementRotation (degrees), floats.
    static constexpr InputCount kInputCount{1, 1};
    // Parameters: position.x|y|z (m), rotation.x|y|z (degrees).
    std::vector<ParameterInfo> parameters() const override;

protected:
    Status doBind(const BindContext& context, WriteMask& writes) override;
    void doRun(const EvalContext& context, std::span<const Pose* const> inputs, Pose& output) override;
    Status doSetParameter(std::string_view name, double value) override;
    std::optional<double> doGetParameter(std::string_view name) const override;

private:
    Options options_;
    Quat rotation_{kIdentityQuat};
};

// Copies chosen groups (matched by label and joint count) and joints (by name) of one Pose into
// another, optionally with the anchor and pelvis. No groups and no joints named: every group the
// two layouts share. Drives an arm-only avatar from a humanoid's arm, or one part from another user.
class PoseCopy final : public ConverterType<PoseCopy> {
public:
    struct Options {
        std::vector<std::string> groups;
        std::vector<std::string> joints;
        bool anchor = false;
        bool pelvis = false;
    };
    PoseCopy(std::string name, std::string input, std::string output, Options options);
    static constexpr std::string_view kTypeName = "copy";
    static constexpr InputCount kInputCount{1, 1};

protected:
    Status doBind(const BindContext& context, WriteMask& writes) override;
    void doRun(const EvalContext& context, std::span<const Pose* const> inputs, Pose& output) override;

private:
    Options options_;
    std::vector<std::pair<uint32_t, uint32_t>> pairs_;  // (input joint, output joint)
};

// q' = A^-1 · q · A · B per selected joint (a change of bone frame A followed by an extra rotation
// B); other joints, the anchor and pelvis pass through.
class RotationTransform final : public ConverterType<RotationTransform> {
public:
    struct Rule {
        std::vector<std::string> groups;  // by label
        std::vector<std::string> joints;  // by name; no groups and no joints: every joint
        Quat a{kIdentityQuat};
        Quat b{kIdentityQuat};
    };
    RotationTransform(std::string name, std::string input, std::string output, std::vector<Rule> rules);
    static constexpr std::string_view kTypeName = "rotation_transform";
    static constexpr InputCount kInputCount{1, 1};

protected:
    Status doBind(const BindContext& context, WriteMask& writes) override;
    void doRun(const EvalContext& context, std::span<const Pose* const> inputs, Pose& output) override;

private:
    std::vector<Rule> rules_;
    struct JointOp {
        Quat aInverse, a, b;
    };
    std::vector<JointOp> ops_;  // per joint; identity ops where no rule applies
};

// One-euro filter (Casiez et al., CHI 2012) on the anchor, pelvis and every joint rotation:
// cutoff = minCutoff + beta * |speed|, rotations filtered by slerp toward the new value.
class PoseSmoother final : public ConverterType<PoseSmoother> {
public:
    struct Options {
        double minCutoffHz = 1.0;
        double beta = 0.5;  // per m/s for positions, per rad/s for rotations
        double derivativeCutoffHz = 1.0;
    };
    PoseSmoother(std::string name, std::string input, std::string output, Options options);
    static constexpr std::string_view kTypeName = "smooth";
    static constexpr ParameterId kMinCutoff{"min_cutoff"}, kBeta{"beta"}, kDerivativeCutoff{"d_cutoff"};
    static constexpr InputCount kInputCount{1, 1};
    void reset() override;
    // Parameters: min_cutoff (Hz), beta, d_cutoff (Hz).
    std::vector<ParameterInfo> parameters() const override;

protected:
    Status doBind(const BindContext& context, WriteMask& writes) override;
    void doRun(const EvalContext& context, std::span<const Pose* const> inputs, Pose& output) override;
    Status doSetParameter(std::string_view name, double value) override;
    std::optional<double> doGetParameter(std::string_view name) const override;

private:
    float alpha(double cutoffHz, double dt) const;
    Options options_;
    bool primed_ = false;
    double lastTime_ = 0.0;
    Pose state_;                         // filtered values
    std::vector<float> speed_;           // filtered speed per channel: anchor pos, pelvis, anchor rot, joints
};

// Places the output's anchor at a joint of another Pose (an extra limb on the upper chest), with
// an offset in that joint's frame. Writes only the anchor, so another converter drives the joints.
class PoseAttach final : public ConverterType<PoseAttach> {
public:
    struct Options {
        std::string joint;
        Vec3 position{0.0f};
        Vec3 rotationDegrees{0.0f};
    };
    PoseAttach(std::string name, std::string input, std::string output, Options options);
    static constexpr std::string_view kTypeName = "attach";
    // Parameters: kPlacementPosition (m) and kPlacementRotation (degrees) of the offset, floats.
    static constexpr InputCount kInputCount{1, 1};
    // Parameters: position.x|y|z (m, in the joint's frame) and rotation.x|y|z (degrees, Euler XYZ).
    std::vector<ParameterInfo> parameters() const override;

protected:
    bool passThroughWhenDisabled() const override { return false; }
    Status doBind(const BindContext& context, WriteMask& writes) override;
    void doRun(const EvalContext& context, std::span<const Pose* const> inputs, Pose& output) override;
    Status doSetParameter(std::string_view name, double value) override;
    std::optional<double> doGetParameter(std::string_view name) const override;

private:
    Options options_;
    Transform offset_;
    std::vector<uint32_t> chain_;  // root ... joint
};

// A scripted motion source (no inputs): keyframes of anchor, pelvis and joint rotations,
// interpolated by time (slerp / lerp). Joints a key does not name are at rest in that key.
// With loop, time wraps at the last key (repeat the first key there for a seamless loop).
class KeyframeSource final : public ConverterType<KeyframeSource> {
public:
    struct JointKey {
        std::string joint;
        Quat rotation{kIdentityQuat};
    };
    struct Key {
        double time = 0.0;
        Vec3 anchorPosition{0.0f};
        Quat anchorRotation{kIdentityQuat};
        Vec3 pelvisOffset{0.0f};
        std::vector<JointKey> joints;
    };
    struct Options {
        std::vector<Key> keys;  // strictly increasing times
        bool loop = true;
        double timeOffset = 0.0;  // seconds added to the clock (phase shift between users)
    };
    KeyframeSource(std::string name, std::string output, Options options);
    static constexpr std::string_view kTypeName = "keyframes";
    static constexpr ParameterId kTimeOffset{"time_offset"};  // seconds added to the clock
    static constexpr InputCount kInputCount{0, 0};
    // Parameters: time_offset (s).
    std::vector<ParameterInfo> parameters() const override;

protected:
    Status doBind(const BindContext& context, WriteMask& writes) override;
    void doRun(const EvalContext& context, std::span<const Pose* const> inputs, Pose& output) override;
    Status doSetParameter(std::string_view name, double value) override;
    std::optional<double> doGetParameter(std::string_view name) const override;

private:
    Options options_;
    std::vector<Pose> resolved_;  // one full Pose per key
};

}  // namespace posesynth::core
