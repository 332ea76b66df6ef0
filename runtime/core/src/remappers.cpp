#include "posesynth/core/remappers.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace posesynth::core {

namespace {

Status requireSameShape(const Converter& c, const BindContext& context) {
    const PoseLayout& in = *context.inputLayouts[0];
    const PoseLayout& out = *context.outputLayout;
    if (in.sameShape(out)) return Status::ok();
    return Status::error(std::string(c.typeName()) + " '" + c.name() + "': input '" + c.inputs()[0] + "' (layout '" +
                         in.name() + "') and output '" + c.output() + "' (layout '" + out.name() +
                         "') must have the same joint groups; use a copy or mixer converter between layouts");
}

void interpolate(const Pose& a, const Pose& b, float u, Pose& out) {
    out.anchorPosition = a.anchorPosition + u * (b.anchorPosition - a.anchorPosition);
    out.pelvisOffset = a.pelvisOffset + u * (b.pelvisOffset - a.pelvisOffset);
    out.anchorRotation = slerpShortest(a.anchorRotation, b.anchorRotation, u);
    for (size_t j = 0; j < out.joints.size(); ++j) out.joints[j] = slerpShortest(a.joints[j], b.joints[j], u);
}

// Resolves group labels and joint names to joint indices of a layout; empty lists mean all joints.
Status resolveJoints(const std::string& who, const PoseLayout& layout, const std::vector<std::string>& groups,
                     const std::vector<std::string>& joints, std::vector<uint32_t>& out) {
    out.clear();
    if (groups.empty() && joints.empty()) {
        for (uint32_t j = 0; j < layout.jointCount(); ++j) out.push_back(j);
        return Status::ok();
    }
    for (const std::string& label : groups) {
        const auto g = layout.findGroup(label);
        if (!g) return Status::error(who + ": layout '" + layout.name() + "' has no joint group '" + label + "'");
        const JointGroup& group = layout.groups()[*g];
        for (uint32_t j = group.first; j < group.first + group.count; ++j) out.push_back(j);
    }
    for (const std::string& name : joints) {
        const auto j = layout.findJoint(name);
        if (!j) return Status::error(who + ": layout '" + layout.name() + "' has no joint '" + name + "'");
        out.push_back(static_cast<uint32_t>(*j));
    }
    return Status::ok();
}


// PoseOffset and PoseAttach both declare "position.x|y|z" (m) and "rotation.x|y|z" (Euler
// degrees); the base class has already checked the name and range before a set.
template <class V>  // Vec3 or const Vec3
auto offsetField(std::string_view name, V& position, V& rotationDegrees) -> decltype(&position[0]) {
    for (int axis = 0; axis < 3; ++axis) {
        if (name == kPlacementPosition[size_t(axis)].name) return &position[axis];
        if (name == kPlacementRotation[size_t(axis)].name) return &rotationDegrees[axis];
    }
    return nullptr;
}

// The placement parameters of offset and attach, described as "<position> x<positionFrame> (m)"
// and "<rotation> about x (deg)".
std::vector<ParameterInfo> placementParameters(std::string_view position, std::string_view positionFrame,
                                               std::string_view rotation) {
    std::vector<ParameterInfo> out;
    for (size_t a = 0; a < 3; ++a)
        out.push_back({std::string(kPlacementPosition[a].name),
                       -1000,
                       1000,
                       std::string(position) + ' ' + char('x' + a) + std::string(positionFrame) + " (m)",
                       ValueType::Float,
                       {}});
    for (size_t a = 0; a < 3; ++a)
        out.push_back({std::string(kPlacementRotation[a].name), -360, 360,
                       std::string(rotation) + " about " + char('x' + a) + " (deg)", ValueType::Float});
    return out;
}
}  // namespace

// ---------------------------------------------------------------------------------------------
// PoseMirror

PoseMirror::PoseMirror(std::string name, std::string input, std::string output, Options options)
    : ConverterType(std::move(name), {std::move(input)}, std::move(output)), options_(std::move(options)) {
    // Checked here, not only at bind, so mirror_anchor can be switched on before bind too.
    const float len = glm::length(options_.planeNormal);
    planeValid_ = len > 1e-6f && isFinite(options_.planeNormal);
    if (planeValid_) options_.planeNormal /= len;
}

Status PoseMirror::doBind(const BindContext& context, WriteMask& writes) {
    if (auto s = requireSameShape(*this, context); !s) return s;
    const std::string who = "mirror '" + name() + "'";
    if (options_.leftKeyword.empty() || options_.rightKeyword.empty() || options_.leftKeyword == options_.rightKeyword)
        return Status::error(who + ": the left and right keywords must be non-empty and different");
    if (auto s = applyAxes(options_.negate, options_.mirrorAnchor); !s) return s;

    const PoseLayout& layout = *context.outputLayout;
    const auto groups = layout.groups();
    sourceGroup_.assign(groups.size(), 0);
    sourceJoint_.assign(layout.jointCount(), 0);
    for (size_t g = 0; g < groups.size(); ++g) {
        sourceGroup_[g] = g;
        const std::string& label = groups[g].label;
        std::string partner;
        if (auto p = label.find(options_.leftKeyword); p != std::string::npos)
            partner = std::string(label).replace(p, options_.leftKeyword.size(), options_.rightKeyword);
        else if (auto q = label.find(options_.rightKeyword); q != std::string::npos)
            partner = std::string(label).replace(q, options_.rightKeyword.size(), options_.leftKeyword);
        if (!partner.empty())
            if (auto other = layout.findGroup(partner); other && groups[*other].count == groups[g].count)
                sourceGroup_[g] = *other;
        for (uint32_t k = 0; k < groups[g].count; ++k)
            sourceJoint_[groups[g].first + k] = groups[sourceGroup_[g]].first + k;
    }
    writes.writeAll();
    return Status::ok();
}

void PoseMirror::doRun(const EvalContext&, std::span<const Pose* const> inputs, Pose& output) {
    const Pose& in = *inputs[0];
    for (size_t j = 0; j < output.joints.size(); ++j) {
        const Quat& q = in.joints[sourceJoint_[j]];
        output.joints[j] = Quat{q.w, sign_.x * q.x, sign_.y * q.y, sign_.z * q.z};
    }
    output.pelvisOffset = in.pelvisOffset;
    if (lateralAxis_ >= 0) output.pelvisOffset[lateralAxis_] = -output.pelvisOffset[lateralAxis_];
    if (options_.mirrorAnchor) {
        Vec3 lateral{0.0f};
        lateral[lateralAxis_] = 1.0f;
        const Vec3& n = options_.planeNormal;
        output.anchorPosition = reflectPoint(in.anchorPosition, options_.planePoint, n);
        // A' = M_n A M_lateral: reflect the frame in the plane, then flip the body's lateral axis
        // so the mirrored avatar is a proper (right-handed) body again.
        output.anchorRotation = reflectRotation(in.anchorRotation, n) * rotationFromTwoReflections(n, lateral);
    } else {
        output.anchorPosition = in.anchorPosition;
        output.anchorRotation = in.anchorRotation;
    }
}

Status PoseMirror::applyAxes(const std::array<bool, 3>& negate, bool mirrorAnchor) {
    const std::string who = "mirror '" + name() + "'";
    int negated = 0;
    int lateral = -1;
    for (int a = 0; a < 3; ++a) negated += negate[a] ? 1 : 0;
    if (negated == 0) return Status::error(who + ": at least one axis must be negated");
    if (negated == 2)
        for (int a = 0; a < 3; ++a)
            if (!negate[a]) lateral = a;
    if (mirrorAnchor) {
        if (lateral < 0)
            return Status::error(who + ": mirroring the anchor needs exactly two negated axes (a reflection), e.g. \"yz\"");
        if (!planeValid_) return Status::error(who + ": the mirror plane normal must be a non-zero vector");
    }
    options_.negate = negate;
    options_.mirrorAnchor = mirrorAnchor;
    for (int a = 0; a < 3; ++a) sign_[a] = negate[a] ? -1.0f : 1.0f;
    lateralAxis_ = lateral;
    return Status::ok();
}

namespace {
constexpr std::array<ParameterId, 3> kMirrorAxes{PoseMirror::kAxisX, PoseMirror::kAxisY, PoseMirror::kAxisZ};
std::optional<size_t> mirrorAxis(std::string_view name) {
    for (size_t a = 0; a < 3; ++a)
        if (name == kMirrorAxes[a].name) return a;
    return std::nullopt;
}
}  // namespace

std::vector<ParameterInfo> PoseMirror::parameters() const {
    std::vector<ParameterInfo> out;
    for (size_t a = 0; a < 3; ++a)
        out.push_back({std::string(kMirrorAxes[a].name), 0, 1,
                       "negate the quaternion " + std::string(1, char('x' + a)) + " component (0/1)"});
    out.push_back({std::string(kMirrorAnchor.name), 0, 1, "reflect the anchor across the mirror plane (0/1)"});
    return out;
}

Status PoseMirror::doSetParameter(std::string_view name, double value) {
    const bool on = value >= 0.5;
    std::array<bool, 3> negate = options_.negate;
    bool mirrorAnchor = options_.mirrorAnchor;
    if (name == kMirrorAnchor.name)
        mirrorAnchor = on;
    else if (const auto axis = mirrorAxis(name))
        negate[*axis] = on;
    return applyAxes(negate, mirrorAnchor);
}

std::optional<double> PoseMirror::doGetParameter(std::string_view name) const {
    if (name == kMirrorAnchor.name) return options_.mirrorAnchor ? 1.0 : 0.0;
    if (const auto axis = mirrorAxis(name)) return options_.negate[*axis] ? 1.0 : 0.0;
    return std::nullopt;
}

// ---------------------------------------------------------------------------------------------
// PoseDelayer

PoseDelayer::PoseDelayer(std::string name, std::string input, std::string output, Options options)
    : ConverterType(std::move(name), {std::move(input)}, std::move(output)), options_(options) {}

Status PoseDelayer::doBind(const BindContext& context, WriteMask& writes) {
    if (auto s = requireSameShape(*this, context); !s) return s;
    const std::string who = "delay '" + name() + "'";
    constexpr size_t kMaxCapacity = 100000;
    size_t capacity = 0;
    if (options_.mode == Mode::Frames) {
        if (options_.maxFrames == 0) options_.maxFrames = std::max<uint32_t>(options_.frames, 1000);
        if (options_.frames > options_.maxFrames)
            return Status::error(who + ": frames (" + std::to_string(options_.frames) + ") exceeds max_frames (" +
                                 std::to_string(options_.maxFrames) + ")");
        capacity = size_t{options_.maxFrames} + 1;
    } else if (options_.mode == Mode::Milliseconds) {
        if (!std::isfinite(options_.milliseconds) || options_.milliseconds < 0.0)
            return Status::error(who + ": ms must be a non-negative number");
        if (!(options_.maxRateHz > 0.0) || !std::isfinite(options_.maxRateHz))
            return Status::error(who + ": max_rate_hz must be positive");
        if (options_.maxMilliseconds <= 0.0) options_.maxMilliseconds = std::max(options_.milliseconds, 5000.0);
        if (options_.milliseconds > options_.maxMilliseconds)
            return Status::error(who + ": ms exceeds max_ms");
        capacity = static_cast<size_t>(std::ceil(options_.maxMilliseconds / 1000.0 * options_.maxRateHz)) + 2;
    } else {
        return Status::error(who + ": unknown delay mode");
    }
    if (capacity > kMaxCapacity)
        return Status::error(who + ": the history would hold " + std::to_string(capacity) + " Poses (limit " +
                             std::to_string(kMaxCapacity) + "); lower the maximum delay or rate");
    ring_.assign(capacity, Sample{0.0, Pose::rest(context.inputLayouts[0])});
    reset();
    writes.writeAll();
    return Status::ok();
}

void PoseDelayer::reset() {
    head_ = 0;
    size_ = 0;
}

void PoseDelayer::doRun(const EvalContext& context, std::span<const Pose* const> inputs, Pose& output) {
    const double now = context.timeSeconds;
    if (size_ > 0 && now < at(0).time) reset();  // the clock went back: an old history is meaningless
    if (size_ == 0 || now > at(0).time) {
        head_ = (head_ + 1) % ring_.size();
        size_ = std::min(size_ + 1, ring_.size());
    }
    Sample& newest = ring_[head_];
    newest.time = now;
    copyPoseValues(*inputs[0], newest.pose);

    if (options_.mode == Mode::Frames) {
        const size_t age = std::min<size_t>(options_.frames, size_ - 1);
        copyPoseValues(at(age).pose, output);
        return;
    }
    const double target = now - options_.milliseconds / 1000.0;
    // Smallest age whose time is <= target; times decrease with age.
    size_t lo = 0, hi = size_;
    while (lo < hi) {
        const size_t mid = (lo + hi) / 2;
        if (at(mid).time <= target) hi = mid;
        else lo = mid + 1;
    }
    if (lo == size_) {
        copyPoseValues(at(size_ - 1).pose, output);  // history does not reach back yet: oldest frame
    } else if (lo == 0) {
        copyPoseValues(at(0).pose, output);
    } else {
        const Sample& older = at(lo);
        const Sample& newer = at(lo - 1);
        const double span = newer.time - older.time;
        const float u = span > 0.0 ? static_cast<float>((target - older.time) / span) : 1.0f;
        interpolate(older.pose, newer.pose, u, output);
    }
}

std::vector<ParameterInfo> PoseDelayer::parameters() const {
    if (options_.mode == Mode::Frames)
        return {{std::string(kFrames.name), 0.0, double(options_.maxFrames), "delay in frames"}};
    return {{std::string(kMilliseconds.name), 0.0, options_.maxMilliseconds, "delay in milliseconds"}};
}

Status PoseDelayer::doSetParameter(std::string_view name, double value) {
    if (name == kFrames.name)
        options_.frames = static_cast<uint32_t>(std::lround(value));
    else options_.milliseconds = value;
    return Status::ok();
}

std::optional<double> PoseDelayer::doGetParameter(std::string_view name) const {
    if (name == kFrames.name && options_.mode == Mode::Frames) return options_.frames;
    if (name == kMilliseconds.name && options_.mode == Mode::Milliseconds) return options_.milliseconds;
    return std::nullopt;
}

// ---------------------------------------------------------------------------------------------
// PoseOffset

PoseOffset::PoseOffset(std::string name, std::string input, std::string output, Options options)
    : ConverterType(std::move(name), {std::move(input)}, std::move(output)), options_(options) {}

Status PoseOffset::doBind(const BindContext& context, WriteMask& writes) {
    if (auto s = requireSameShape(*this, context); !s) return s;
    if (!isFinite(options_.position) || !isFinite(options_.rotationDegrees) || !isFinite(options_.pivot))
        return Status::error("offset '" + name() + "': position, rotation and pivot must be finite");
    rotation_ = quatFromEulerDegrees(options_.rotationDegrees);
    writes.writeAll();
    return Status::ok();
}

void PoseOffset::doRun(const EvalContext&, std::span<const Pose* const> inputs, Pose& output) {
    const Pose& in = *inputs[0];
    copyPoseValues(in, output);
    if (options_.frame == Frame::World) {
        output.anchorPosition = options_.pivot + rotation_ * (in.anchorPosition - options_.pivot) + options_.position;
        output.anchorRotation = rotation_ * in.anchorRotation;
    } else {
        output.anchorPosition = in.anchorPosition + in.anchorRotation * options_.position;
        output.anchorRotation = in.anchorRotation * rotation_;
    }
}

std::vector<ParameterInfo> PoseOffset::parameters() const {
    return placementParameters("anchor offset", "", "rotation");
}

Status PoseOffset::doSetParameter(std::string_view name, double value) {
    if (float* f = offsetField(name, options_.position, options_.rotationDegrees)) *f = static_cast<float>(value);
    rotation_ = quatFromEulerDegrees(options_.rotationDegrees);
    return Status::ok();
}

std::optional<double> PoseOffset::doGetParameter(std::string_view name) const {
    if (const float* f = offsetField(name, options_.position, options_.rotationDegrees)) return *f;
    return std::nullopt;
}

// ---------------------------------------------------------------------------------------------
// PoseCopy

PoseCopy::PoseCopy(std::string name, std::string input, std::string output, Options options)
    : ConverterType(std::move(name), {std::move(input)}, std::move(output)), options_(std::move(options)) {}

Status PoseCopy::doBind(const BindContext& context, WriteMask& writes) {
    const PoseLayout& in = *context.inputLayouts[0];
    const PoseLayout& out = *context.outputLayout;
    const std::string who = "copy '" + name() + "'";
    pairs_.clear();
    auto addGroup = [&](size_t gi, size_t go) {
        for (uint32_t k = 0; k < in.groups()[gi].count; ++k)
            pairs_.emplace_back(in.groups()[gi].first + k, out.groups()[go].first + k);
    };
    if (options_.groups.empty() && options_.joints.empty()) {
        for (size_t go = 0; go < out.groupCount(); ++go) {
            const auto gi = in.findGroup(out.groups()[go].label);
            if (gi && in.groups()[*gi].count == out.groups()[go].count) addGroup(*gi, go);
        }
        if (pairs_.empty() && !options_.anchor && !options_.pelvis)
            return Status::error(who + ": layouts '" + in.name() + "' and '" + out.name() +
                                 "' share no joint group (same label and joint count); name groups or joints");
    }
    for (const std::string& label : options_.groups) {
        const auto gi = in.findGroup(label);
        const auto go = out.findGroup(label);
        if (!gi) return Status::error(who + ": input '" + inputs()[0] + "' (layout '" + in.name() + "') has no group '" + label + "'");
        if (!go) return Status::error(who + ": output '" + output() + "' (layout '" + out.name() + "') has no group '" + label + "'");
        if (in.groups()[*gi].count != out.groups()[*go].count)
            return Status::error(who + ": group '" + label + "' has " + std::to_string(in.groups()[*gi].count) +
                                 " joints in the input but " + std::to_string(out.groups()[*go].count) + " in the output");
        addGroup(*gi, *go);
    }
    for (const std::string& joint : options_.joints) {
        const auto ji = in.findJoint(joint);
        const auto jo = out.findJoint(joint);
        if (!ji) return Status::error(who + ": input '" + inputs()[0] + "' (layout '" + in.name() + "') has no joint '" + joint + "'");
        if (!jo) return Status::error(who + ": output '" + output() + "' (layout '" + out.name() + "') has no joint '" + joint + "'");
        pairs_.emplace_back(static_cast<uint32_t>(*ji), static_cast<uint32_t>(*jo));
    }
    for (const auto& [from, to] : pairs_) writes.joints[to] = 1;
    writes.anchor = options_.anchor;
    writes.pelvis = options_.pelvis;
    return Status::ok();
}

void PoseCopy::doRun(const EvalContext&, std::span<const Pose* const> inputs, Pose& output) {
    const Pose& in = *inputs[0];
    for (const auto& [from, to] : pairs_) output.joints[to] = in.joints[from];
    if (options_.anchor) {
        output.anchorPosition = in.anchorPosition;
        output.anchorRotation = in.anchorRotation;
    }
    if (options_.pelvis) output.pelvisOffset = in.pelvisOffset;
}

// ---------------------------------------------------------------------------------------------
// RotationTransform

RotationTransform::RotationTransform(std::string name, std::string input, std::string output, std::vector<Rule> rules)
    : ConverterType(std::move(name), {std::move(input)}, std::move(output)), rules_(std::move(rules)) {}

Status RotationTransform::doBind(const BindContext& context, WriteMask& writes) {
    if (auto s = requireSameShape(*this, context); !s) return s;
    const PoseLayout& layout = *context.outputLayout;
    ops_.assign(layout.jointCount(), JointOp{kIdentityQuat, kIdentityQuat, kIdentityQuat});
    std::vector<uint32_t> selected;
    for (const Rule& rule : rules_) {
        if (!isFinite(rule.a) || !isFinite(rule.b) || glm::length(rule.a) < 1e-6f || glm::length(rule.b) < 1e-6f)
            return Status::error("rotation_transform '" + name() + "': rotations must be finite and non-zero");
        if (auto s = resolveJoints("rotation_transform '" + name() + "'", layout, rule.groups, rule.joints, selected); !s)
            return s;
        const Quat a = glm::normalize(rule.a);
        for (uint32_t j : selected) ops_[j] = JointOp{glm::conjugate(a), a, glm::normalize(rule.b)};  // later rules win
    }
    writes.writeAll();
    return Status::ok();
}

void RotationTransform::doRun(const EvalContext&, std::span<const Pose* const> inputs, Pose& output) {
    const Pose& in = *inputs[0];
    output.anchorPosition = in.anchorPosition;
    output.anchorRotation = in.anchorRotation;
    output.pelvisOffset = in.pelvisOffset;
    for (size_t j = 0; j < ops_.size(); ++j) {
        const JointOp& op = ops_[j];
        output.joints[j] = op.aInverse * in.joints[j] * op.a * op.b;
    }
}

// ---------------------------------------------------------------------------------------------
// PoseSmoother

PoseSmoother::PoseSmoother(std::string name, std::string input, std::string output, Options options)
    : ConverterType(std::move(name), {std::move(input)}, std::move(output)), options_(options) {}

Status PoseSmoother::doBind(const BindContext& context, WriteMask& writes) {
    if (auto s = requireSameShape(*this, context); !s) return s;
    if (!(options_.minCutoffHz > 0.0) || !(options_.derivativeCutoffHz > 0.0) || !(options_.beta >= 0.0) ||
        !std::isfinite(options_.minCutoffHz + options_.derivativeCutoffHz + options_.beta))
        return Status::error("smooth '" + name() + "': min_cutoff and d_cutoff must be > 0 and beta >= 0");
    state_ = Pose::rest(context.inputLayouts[0]);
    speed_.assign(state_.joints.size() + 3, 0.0f);
    reset();
    writes.writeAll();
    return Status::ok();
}

void PoseSmoother::reset() {
    primed_ = false;
    std::fill(speed_.begin(), speed_.end(), 0.0f);
}

float PoseSmoother::alpha(double cutoffHz, double dt) const {
    const double tau = 1.0 / (2.0 * std::numbers::pi * cutoffHz);
    return static_cast<float>(1.0 / (1.0 + tau / dt));
}

void PoseSmoother::doRun(const EvalContext& context, std::span<const Pose* const> inputs, Pose& output) {
    const Pose& in = *inputs[0];
    const double dt = context.timeSeconds - lastTime_;
    if (!primed_ || dt < 0.0 || dt > 1.0) {  // first frame, clock reset, or a long gap: restart
        copyPoseValues(in, state_);
        std::fill(speed_.begin(), speed_.end(), 0.0f);
        primed_ = true;
        lastTime_ = context.timeSeconds;
        copyPoseValues(state_, output);
        return;
    }
    if (dt > 0.0) {
        lastTime_ = context.timeSeconds;
        const float aD = alpha(options_.derivativeCutoffHz, dt);
        auto cutoffAlpha = [&](size_t channel, float rawSpeed) {
            speed_[channel] += aD * (rawSpeed - speed_[channel]);
            return alpha(options_.minCutoffHz + options_.beta * std::abs(speed_[channel]), dt);
        };
        const float fdt = static_cast<float>(dt);
        float a = cutoffAlpha(0, glm::length(in.anchorPosition - state_.anchorPosition) / fdt);
        state_.anchorPosition += a * (in.anchorPosition - state_.anchorPosition);
        a = cutoffAlpha(1, glm::length(in.pelvisOffset - state_.pelvisOffset) / fdt);
        state_.pelvisOffset += a * (in.pelvisOffset - state_.pelvisOffset);
        a = cutoffAlpha(2, angleBetween(state_.anchorRotation, in.anchorRotation) / fdt);
        state_.anchorRotation = slerpShortest(state_.anchorRotation, in.anchorRotation, a);
        for (size_t j = 0; j < state_.joints.size(); ++j) {
            a = cutoffAlpha(3 + j, angleBetween(state_.joints[j], in.joints[j]) / fdt);
            state_.joints[j] = slerpShortest(state_.joints[j], in.joints[j], a);
        }
    }
    copyPoseValues(state_, output);
}

std::vector<ParameterInfo> PoseSmoother::parameters() const {
    return {{std::string(kMinCutoff.name), 1e-3, 1000, "minimum cutoff frequency (Hz)"},
            {std::string(kBeta.name), 0, 1000, "speed coefficient"},
            {std::string(kDerivativeCutoff.name), 1e-3, 1000, "cutoff for the speed estimate (Hz)"}};
}

Status PoseSmoother::doSetParameter(std::string_view name, double value) {
    if (name == kMinCutoff.name)
        options_.minCutoffHz = value;
    else if (name == kBeta.name)
        options_.beta = value;
    else options_.derivativeCutoffHz = value;
    return Status::ok();
}

std::optional<double> PoseSmoother::doGetParameter(std::string_view name) const {
    if (name == kMinCutoff.name) return options_.minCutoffHz;
    if (name == kBeta.name) return options_.beta;
    if (name == kDerivativeCutoff.name) return options_.derivativeCutoffHz;
    return std::nullopt;
}

// ---------------------------------------------------------------------------------------------
// PoseAttach

PoseAttach::PoseAttach(std::string name, std::string input, std::string output, Options options)
    : ConverterType(std::move(name), {std::move(input)}, std::move(output)), options_(std::move(options)) {}

Status PoseAttach::doBind(const BindContext& context, WriteMask& writes) {
    const PoseLayout& in = *context.inputLayouts[0];
    const auto joint = in.findJoint(options_.joint);
    if (!joint)
        return Status::error("attach '" + name() + "': input '" + inputs()[0] + "' (layout '" + in.name() +
                             "') has no joint '" + options_.joint + "'");
    if (!isFinite(options_.position) || !isFinite(options_.rotationDegrees))
        return Status::error("attach '" + name() + "': offset must be finite");
    chain_.clear();
    for (int32_t j = static_cast<int32_t>(*joint); j != PoseLayout::kRoot; j = in.parent(static_cast<size_t>(j)))
        chain_.push_back(static_cast<uint32_t>(j));
    std::reverse(chain_.begin(), chain_.end());
    offset_ = {options_.position, quatFromEulerDegrees(options_.rotationDegrees)};
    writes.anchor = true;
    return Status::ok();
}

void PoseAttach::doRun(const EvalContext&, std::span<const Pose* const> inputs, Pose& output) {
    const Pose& in = *inputs[0];
    const PoseLayout& layout = *in.layout;
    Transform t = in.anchor();
    for (uint32_t j : chain_) {
        Vec3 offset = layout.restOffset(j);
        if (layout.parent(j) == PoseLayout::kRoot) offset += in.pelvisOffset;
        t = t * Transform{offset, in.joints[j]};
    }
    const Transform placed = t * offset_;
    output.anchorPosition = placed.position;
    output.anchorRotation = placed.rotation;
}

std::vector<ParameterInfo> PoseAttach::parameters() const {
    return placementParameters("offset", " in the joint's frame", "offset rotation");
}

Status PoseAttach::doSetParameter(std::string_view name, double value) {
    if (float* f = offsetField(name, options_.position, options_.rotationDegrees)) *f = static_cast<float>(value);
    offset_ = {options_.position, quatFromEulerDegrees(options_.rotationDegrees)};
    return Status::ok();
}

std::optional<double> PoseAttach::doGetParameter(std::string_view name) const {
    if (const float* f = offsetField(name, options_.position, options_.rotationDegrees)) return *f;
    return std::nullopt;
}

// ---------------------------------------------------------------------------------------------
// KeyframeSource

KeyframeSource::KeyframeSource(std::string name, std::string output, Options options)
    : ConverterType(std::move(name), {}, std::move(output)), options_(std::move(options)) {}

Status KeyframeSource::doBind(const BindContext& context, WriteMask& writes) {
    const std::string who = "keyframes '" + name() + "'";
    if (options_.keys.empty()) return Status::error(who + ": needs at least one key");
    if (!std::isfinite(options_.timeOffset)) return Status::error(who + ": time_offset must be finite");
    const LayoutPtr& layout = context.outputLayout;
    resolved_.assign(options_.keys.size(), Pose::rest(layout));
    for (size_t k = 0; k < options_.keys.size(); ++k) {
        const Key& key = options_.keys[k];
        const std::string where = who + ", key " + std::to_string(k + 1);
        if (!std::isfinite(key.time)) return Status::error(where + ": time must be finite");
        if (k > 0 && !(key.time > options_.keys[k - 1].time))
            return Status::error(where + ": times must increase strictly (" + std::to_string(key.time) +
                                 " follows " + std::to_string(options_.keys[k - 1].time) + ")");
        Pose& pose = resolved_[k];
        pose.anchorPosition = key.anchorPosition;
        pose.anchorRotation = glm::normalize(key.anchorRotation);
        pose.pelvisOffset = key.pelvisOffset;
        for (const JointKey& jk : key.joints) {
            const auto j = layout->findJoint(jk.joint);
            if (!j) return Status::error(where + ": layout '" + layout->name() + "' has no joint '" + jk.joint + "'");
            pose.joints[*j] = glm::normalize(jk.rotation);
        }
    }
    writes.writeAll();
    return Status::ok();
}

void KeyframeSource::doRun(const EvalContext& context, std::span<const Pose* const>, Pose& output) {
    const auto& keys = options_.keys;
    double t = context.timeSeconds + options_.timeOffset;
    const double start = keys.front().time;
    const double end = keys.back().time;
    if (options_.loop && end > start) {
        t = std::fmod(t - start, end - start);
        if (t < 0.0) t += end - start;
        t += start;
    }
    if (t <= start || keys.size() == 1) return copyPoseValues(resolved_.front(), output);
    if (t >= end) return copyPoseValues(resolved_.back(), output);
    size_t k = 1;
    while (keys[k].time < t) ++k;
    const float u = static_cast<float>((t - keys[k - 1].time) / (keys[k].time - keys[k - 1].time));
    interpolate(resolved_[k - 1], resolved_[k], u, output);
}

std::vector<ParameterInfo> KeyframeSource::parameters() const {
    return {{std::string(kTimeOffset.name), -1e6, 1e6, "seconds added to the clock"}};
}

Status KeyframeSource::doSetParameter(std::string_view, double value) {
    options_.timeOffset = value;
    return Status::ok();
}

std::optional<double> KeyframeSource::doGetParameter(std::string_view name) const {
    if (name == kTimeOffset.name) return options_.timeOffset;
    return std::nullopt;
}

}  // namespace posesynth::core
