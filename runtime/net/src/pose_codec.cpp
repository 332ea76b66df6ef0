#include "posesynth/net/pose_codec.hpp"

#include "wire.hpp"

#include <algorithm>
#include <cassert>

namespace posesynth::net {

uint32_t quantisePose(const core::Pose& pose, QuantPose& q) {
    assert(q.joints.size() == pose.joints.size());
    uint32_t clamped = 0;
    bool c = false;
    q.anchorPosition = quantisePosition(pose.anchorPosition, kWorldPositionBits, &c);
    clamped += c ? 1 : 0;
    c = false;
    q.anchorRotation = quantiseRotation(pose.anchorRotation, &c);
    clamped += c ? 1 : 0;
    c = false;
    q.pelvisOffset = quantisePosition(pose.pelvisOffset, kPelvisOffsetBits, &c);
    clamped += c ? 1 : 0;
    for (size_t j = 0; j < pose.joints.size(); ++j) {
        c = false;
        q.joints[j] = quantiseRotation(pose.joints[j], &c);
        clamped += c ? 1 : 0;
    }
    return clamped;
}

void dequantisePose(const QuantPose& q, core::Pose& out) {
    assert(q.joints.size() == out.joints.size());
    out.anchorPosition = dequantisePosition(q.anchorPosition);
    out.anchorRotation = dequantiseRotation(q.anchorRotation);
    out.pelvisOffset = dequantisePosition(q.pelvisOffset);
    for (size_t j = 0; j < q.joints.size(); ++j) out.joints[j] = dequantiseRotation(q.joints[j]);
}

namespace {

// A changed integer is sent as its difference from the baseline in a prefix code: '0' + 3 bits,
// '10' + 6 bits, '110' + 9 bits, '111' + the full difference. The widths fit the default
// experiment's motion at 90 Hz with acknowledgements a few ticks old (docs/network.md).
constexpr unsigned kDeltaBits[3] = {3, 6, 9};
constexpr unsigned kRotationDeltaBits = kRotationComponentBits + 1;  // any difference of two components
constexpr unsigned kWorldDeltaBits = kWorldPositionBits + 1;
constexpr unsigned kPelvisDeltaBits = kPelvisOffsetBits + 1;

bool fits(int32_t v, unsigned bits) {
    const int32_t lim = int32_t{1} << (bits - 1);
    return v >= -lim && v < lim;
}

void writeDelta(BitWriter& w, int32_t d, unsigned fullBits) {
    for (unsigned cls = 0; cls < 3; ++cls) {
        if (fits(d, kDeltaBits[cls])) {
            w.bits((1u << cls) - 1, cls + 1);  // cls ones, then a zero
            w.signedBits(d, kDeltaBits[cls]);
            return;
        }
    }
    w.bits(7, 3);
    w.signedBits(d, fullBits);
}

int32_t readDelta(wire::In& in, unsigned fullBits, const char* field) {
    unsigned cls = 0;
    while (cls < 3 && in.flag(field)) ++cls;
    return static_cast<int32_t>(in.s(cls < 3 ? kDeltaBits[cls] : fullBits, field));
}

void writePositionDelta(BitWriter& w, const QuantPosition& v, const QuantPosition& base, unsigned fullBits) {
    for (int i = 0; i < 3; ++i) writeDelta(w, v.c[i] - base.c[i], fullBits);
}

bool readPositionDelta(wire::In& in, QuantPosition& v, unsigned bits, const char* field) {
    const int32_t hi = positionMax(bits);
    for (int i = 0; i < 3; ++i) {
        const int64_t value = int64_t{v.c[i]} + readDelta(in, bits + 1, field);
        if (!in.ok()) return false;
        if (value > hi || value < -hi - 1) {
            in.fail(std::string(field) + ": position " + std::to_string(value) + " outside the " +
                    std::to_string(bits) + "-bit range");
            return false;
        }
        v.c[i] = static_cast<int32_t>(value);
    }
    return true;
}

void writeRotationDelta(BitWriter& w, const QuantRotation& v, const QuantRotation& base) {
    if (v.largest == base.largest) {
        w.boolean(false);
        for (int i = 0; i < 3; ++i) writeDelta(w, v.c[i] - base.c[i], kRotationDeltaBits);
    } else {
        w.boolean(true);
        wire::writeRotation(w, v);
    }
}

// v's component i moved by d, refused (the field named) when it leaves the rotation grid.
bool addToComponent(wire::In& in, QuantRotation& v, int i, int32_t d, const char* field) {
    const int32_t value = v.c[i] + d;
    if (value > kRotationMax || value < -kRotationMax) {
        in.fail(std::string(field) + ": rotation component " + std::to_string(value) + " outside [-" +
                std::to_string(kRotationMax) + ", " + std::to_string(kRotationMax) + "]");
        return false;
    }
    v.c[i] = static_cast<int16_t>(value);
    return true;
}

bool readRotationDelta(wire::In& in, QuantRotation& v, const char* field) {
    if (in.flag(field)) {
        v = in.rotation(field);
        return in.ok();
    }
    for (int i = 0; i < 3; ++i) {
        const int32_t d = readDelta(in, kRotationDeltaBits, field);
        if (!in.ok() || !addToComponent(in, v, i, d, field)) return false;
    }
    return true;
}

// A joint's rotation difference has its own code, fitted to the humanoid's motion at 90 Hz with
// acknowledgements a few ticks old (posesynth_net_bench: about a third of the components of a
// changed joint do not change, most others by 4 to 31 steps): '0' = no change, '10' + 5 bits,
// '110' + 6, '1110' + 7, '11110' + 8, '11111' + the full difference.
constexpr unsigned kJointDeltaBits[5] = {0, 5, 6, 7, 8};
constexpr unsigned kJointDeltaClasses = 5;

void writeJointDelta(BitWriter& w, int32_t d) {
    for (unsigned cls = 0; cls < kJointDeltaClasses; ++cls) {
        const unsigned bits = kJointDeltaBits[cls];
        if (bits == 0 ? d == 0 : fits(d, bits)) {
            w.bits((1u << cls) - 1, cls + 1);  // cls ones, then a zero
            if (bits > 0) w.signedBits(d, bits);
            return;
        }
    }
    w.bits((1u << kJointDeltaClasses) - 1, kJointDeltaClasses);
    w.signedBits(d, kRotationDeltaBits);
}

int32_t readJointDelta(wire::In& in, const char* field) {
    unsigned cls = 0;
    while (cls < kJointDeltaClasses && in.flag(field)) ++cls;
    const unsigned bits = cls < kJointDeltaClasses ? kJointDeltaBits[cls] : kRotationDeltaBits;
    return bits == 0 ? 0 : static_cast<int32_t>(in.s(bits, field));
}

// A joint's rotation against the baseline's. `largestBits`: the Pose has a joint whose dropped
// component changed, so every changed joint says with 1 bit whether its own did (then the full
// rotation follows); without it the dropped component is the baseline's.
void writeJointRotation(BitWriter& w, const QuantRotation& v, const QuantRotation& base, bool largestBits) {
    if (largestBits) {
        w.boolean(v.largest != base.largest);
        if (v.largest != base.largest) {
            wire::writeRotation(w, v);
            return;
        }
    }
    for (int i = 0; i < 3; ++i) writeJointDelta(w, v.c[i] - base.c[i]);
}

bool readJointRotation(wire::In& in, QuantRotation& v, bool largestBits) {
    const char* field = "joint rotation";
    if (largestBits && in.flag(field)) {
        v = in.rotation(field);
        return in.ok();
    }
    for (int i = 0; i < 3; ++i) {
        const int32_t d = readJointDelta(in, field);
        if (!in.ok() || !addToComponent(in, v, i, d, field)) return false;
    }
    return true;
}

bool sameValues(const QuantPose& a, const QuantPose& b) {
    return a.anchorPosition == b.anchorPosition && a.anchorRotation == b.anchorRotation &&
           a.pelvisOffset == b.pelvisOffset && a.joints == b.joints;
}

void writeJoints(BitWriter& w, const core::PoseLayout& layout, const QuantPose& v, const QuantPose& base) {
    bool largestBits = false;
    for (size_t j = 0; j < v.joints.size(); ++j)
        largestBits = largestBits || v.joints[j].largest != base.joints[j].largest;
    w.boolean(largestBits);
    for (const core::JointGroup& g : layout.groups()) {
        uint32_t changed = 0;
        for (uint32_t j = g.first; j < g.first + g.count; ++j) changed += v.joints[j] != base.joints[j] ? 1 : 0;
        w.boolean(changed > 0);
        if (changed == 0) continue;
        // In a one-joint group the group's bit already says it; else 1 bit "every joint changed",
        // and when not, 1 bit per joint.
        const bool every = changed == g.count;
        if (g.count > 1) w.boolean(every);
        for (uint32_t j = g.first; j < g.first + g.count; ++j) {
            const bool jointChanged = v.joints[j] != base.joints[j];
            if (!every) w.boolean(jointChanged);
            if (jointChanged) writeJointRotation(w, v.joints[j], base.joints[j], largestBits);
        }
    }
}

bool readJoints(wire::In& in, const core::PoseLayout& layout, QuantPose& v) {
    const bool largestBits = in.flag("dropped component bit");
    for (const core::JointGroup& g : layout.groups()) {
        if (!in.flag("group bit")) continue;
        const bool every = g.count == 1 || in.flag("every joint bit");
        for (uint32_t j = g.first; j < g.first + g.count; ++j) {
            const bool jointChanged = every || in.flag("joint bit");
            if (jointChanged && !readJointRotation(in, v.joints[j], largestBits)) return false;
        }
    }
    return in.ok();
}

void writePose(BitWriter& w, const core::PoseLayout& layout, const QuantPose& v, const QuantPose& base) {
    const bool changed = !sameValues(v, base);
    w.boolean(changed);
    if (!changed) return;
    w.boolean(v.anchorPosition != base.anchorPosition);
    if (v.anchorPosition != base.anchorPosition)
        writePositionDelta(w, v.anchorPosition, base.anchorPosition, kWorldDeltaBits);
    w.boolean(v.anchorRotation != base.anchorRotation);
    if (v.anchorRotation != base.anchorRotation) writeRotationDelta(w, v.anchorRotation, base.anchorRotation);
    w.boolean(v.pelvisOffset != base.pelvisOffset);
    if (v.pelvisOffset != base.pelvisOffset) writePositionDelta(w, v.pelvisOffset, base.pelvisOffset, kPelvisDeltaBits);
    writeJoints(w, layout, v, base);
}

// v holds the baseline's values on entry.
bool readPose(wire::In& in, const core::PoseLayout& layout, QuantPose& v) {
    if (!in.flag("pose changed")) return in.ok();
    if (in.flag("anchor position") && !readPositionDelta(in, v.anchorPosition, kWorldPositionBits, "anchor position"))
        return false;
    if (in.flag("anchor rotation") && !readRotationDelta(in, v.anchorRotation, "anchor rotation")) return false;
    if (in.flag("pelvis offset") && !readPositionDelta(in, v.pelvisOffset, kPelvisOffsetBits, "pelvis offset"))
        return false;
    return readJoints(in, layout, v);
}

std::vector<QuantPose> makeFrame(const std::vector<core::LayoutPtr>& layouts) {
    std::vector<QuantPose> frame(layouts.size());
    for (size_t i = 0; i < layouts.size(); ++i) frame[i].joints.assign(layouts[i]->jointCount(), kIdentityRotation);
    return frame;
}

// Is a newer than b (ticks wrap at 2^32)?
bool newer(uint32_t a, uint32_t b) {
    return static_cast<int32_t>(a - b) > 0;
}

}  // namespace

// --- encoder ---------------------------------------------------------------------------------

PoseFrameEncoder::PoseFrameEncoder(std::vector<core::LayoutPtr> layouts, size_t history)
    : layouts_(std::move(layouts)) {
    assert(!layouts_.empty() && layouts_.size() <= kMaxFramePoses);
    assert(history >= 2 && history <= kMaxPoseHistory);
    ring_.resize(std::clamp<size_t>(history, 2, kMaxPoseHistory));
    for (Slot& s : ring_) s.poses = makeFrame(layouts_);
    rest_ = makeFrame(layouts_);
}

uint32_t PoseFrameEncoder::setFrame(uint32_t tick, std::span<const core::Pose* const> poses) {
    assert(poses.size() == layouts_.size());
    assert(!current_ || newer(tick, *current_));
    Slot& slot = ring_[tick % ring_.size()];
    uint32_t clamped = 0;
    for (size_t i = 0; i < layouts_.size(); ++i) clamped += quantisePose(*poses[i], slot.poses[i]);
    slot.tick = tick;
    current_ = tick;
    return clamped;
}

std::optional<uint32_t> PoseFrameEncoder::tick() const {
    return current_;
}

void PoseFrameEncoder::reset() {
    for (Slot& s : ring_) s.tick.reset();
    current_.reset();
}

bool PoseFrameEncoder::holds(uint32_t ackedTick) const {
    if (!current_ || ackedTick == *current_) return false;
    const uint32_t distance = *current_ - ackedTick;
    const Slot& slot = ring_[ackedTick % ring_.size()];
    return distance < ring_.size() && slot.tick == ackedTick;
}

void PoseFrameEncoder::reconstruct(size_t index, core::Pose& out) const {
    assert(current_ && index < layouts_.size());
    dequantisePose(ring_[*current_ % ring_.size()].poses[index], out);
}

const QuantPose& PoseFrameEncoder::quantised(size_t index) const {
    assert(current_ && index < layouts_.size());
    return ring_[*current_ % ring_.size()].poses[index];
}

Encoded PoseFrameEncoder::encode(const PoseFrameTimes& times, std::optional<uint32_t> ackedTick,
                                 std::vector<uint8_t>& out) const {
    wire::Out o(out);
    if (!current_) return o.failed("pose frame message: no frame set yet");
    const Slot& slot = ring_[*current_ % ring_.size()];
    const bool delta = ackedTick && holds(*ackedTick);

    BitWriter& w = o.w;
    wire::writeHeader(w, kProtocolVersion, MessageType::PoseFrame);
    w.bits(*current_, 32);
    w.boolean(delta);
    if (delta) w.bits(*current_ - *ackedTick, 8);
    w.signedBits(times.evalServerNs, 64);
    wire::writeVarSigned(w, static_cast<int64_t>(static_cast<uint64_t>(times.evalServerNs) -
                                                 static_cast<uint64_t>(times.oldestRigServerNs)));
    w.bits(layouts_.size(), 8);
    // A full frame is a delta against the rest Pose: groups at rest cost one bit.
    const std::vector<QuantPose>& base = delta ? ring_[*ackedTick % ring_.size()].poses : rest_;
    for (size_t i = 0; i < layouts_.size(); ++i) writePose(w, *layouts_[i], slot.poses[i], base[i]);
    return o.done();
}

// --- decoder ---------------------------------------------------------------------------------

PoseFrameDecoder::PoseFrameDecoder(std::vector<core::LayoutPtr> layouts, size_t history)
    : layouts_(std::move(layouts)) {
    assert(!layouts_.empty() && layouts_.size() <= kMaxFramePoses);
    assert(history >= 2 && history <= kMaxPoseHistory);
    ring_.resize(std::clamp<size_t>(history, 2, kMaxPoseHistory));
    for (Slot& s : ring_) s.poses = makeFrame(layouts_);
    scratch_ = makeFrame(layouts_);
    rest_ = makeFrame(layouts_);
}

void PoseFrameDecoder::reset() {
    for (Slot& s : ring_) s.tick.reset();
    newest_.reset();
}

core::Status PoseFrameDecoder::decode(std::span<const uint8_t> packet, PoseFrameInfo& info,
                                      std::span<core::Pose* const> poses) {
    if (poses.size() != layouts_.size())
        return core::Status::error("pose frame: " + std::to_string(poses.size()) + " output Poses for " +
                                   std::to_string(layouts_.size()) + " layouts");
    for (size_t i = 0; i < poses.size(); ++i)
        if (poses[i] == nullptr || poses[i]->joints.size() != layouts_[i]->jointCount())
            return core::Status::error("pose frame: output Pose " + std::to_string(i) + " does not have layout '" +
                                       layouts_[i]->name() + "''s joint count");

    wire::In in(packet, MessageType::PoseFrame);
    PoseFrameInfo got;
    got.tick = static_cast<uint32_t>(in.u(32, "tick"));
    if (in.flag("baseline flag")) {
        const auto distance = static_cast<uint32_t>(in.u(8, "baseline distance"));
        if (in.ok() && distance == 0) in.fail("tick " + std::to_string(got.tick) + ": baseline distance 0");
        got.baselineTick = got.tick - distance;
    }
    got.times.evalServerNs = in.s(64, "evaluation time");
    const int64_t age = in.varSigned("oldest rig time");
    got.times.oldestRigServerNs =
        static_cast<int64_t>(static_cast<uint64_t>(got.times.evalServerNs) - static_cast<uint64_t>(age));
    const auto count = in.u(8, "pose count");
    if (in.ok() && count != layouts_.size())
        in.fail("tick " + std::to_string(got.tick) + ": " + std::to_string(count) + " Poses, this receiver expects " +
                std::to_string(layouts_.size()));
    if (!in.ok()) return in.status();

    const std::vector<QuantPose>* base = &rest_;
    if (got.baselineTick) {
        const Slot& slot = ring_[*got.baselineTick % ring_.size()];
        if (slot.tick != got.baselineTick)
            return core::Status::error("pose frame " + std::to_string(got.tick) + ": baseline tick " +
                                       std::to_string(*got.baselineTick) + " is not held");
        base = &slot.poses;
    }
    for (size_t i = 0; i < layouts_.size(); ++i) {
        scratch_[i] = (*base)[i];  // same sizes: copies without allocating
        if (!readPose(in, *layouts_[i], scratch_[i])) break;
    }
    core::Status st = in.finish();
    if (!st) return st;

    Slot& slot = ring_[got.tick % ring_.size()];
    if (!slot.tick || newer(got.tick, *slot.tick)) {
        for (size_t i = 0; i < layouts_.size(); ++i) slot.poses[i] = scratch_[i];
        slot.tick = got.tick;
    }
    if (!newest_ || newer(got.tick, *newest_)) newest_ = got.tick;
    for (size_t i = 0; i < layouts_.size(); ++i) dequantisePose(scratch_[i], *poses[i]);
    info = got;
    return st;
}

}  // namespace posesynth::net
