// The Rig message's codec (docs/network.md, "The Rig message"): bind points, controller inputs and
// hand joints, quantised. Split from messages.cpp by concern.
#include "posesynth/net/messages.hpp"

#include "rig_body.hpp"
#include "wire.hpp"

#include <algorithm>
#include <bit>
#include <cmath>

#include <glm/gtc/quaternion.hpp>

namespace posesynth::net {

using wire::In;
using wire::Out;

// --- rig -------------------------------------------------------------------------------------

namespace {

constexpr size_t kSentPoints = core::kBindPointCount - 1;  // every point but Invalid
constexpr size_t kHead = static_cast<size_t>(core::BindPoint::Head);
// The points of a plain 3-point rig: sent as one bit instead of a mask.
constexpr bool isUsualPoint(size_t i) {
    return i == kHead || i == static_cast<size_t>(core::BindPoint::LeftHand) ||
           i == static_cast<size_t>(core::BindPoint::RightHand);
}

uint32_t unitCode(float v, uint32_t& clamped) {  // [0, 1] -> 0..255
    if (!std::isfinite(v) || v < 0.0f || v > 1.0f) {
        ++clamped;
        v = std::isfinite(v) ? std::clamp(v, 0.0f, 1.0f) : 0.0f;
    }
    return static_cast<uint32_t>(std::lround(v * 255.0f));
}

uint32_t stickCode(float v, uint32_t& clamped) {  // [-1, 1] -> 0..254, 127 = zero
    if (!std::isfinite(v) || v < -1.0f || v > 1.0f) {
        ++clamped;
        v = std::isfinite(v) ? std::clamp(v, -1.0f, 1.0f) : 0.0f;
    }
    return static_cast<uint32_t>(std::lround(v * 127.0f) + 127);
}

bool controllerZero(const core::ControllerInput& c) {
    return c.trigger == 0.0f && c.grip == 0.0f && c.thumbstickX == 0.0f && c.thumbstickY == 0.0f && !c.primaryButton &&
           !c.secondaryButton;
}

void countClamp(bool flag, uint32_t& clamped) {
    clamped += flag ? 1 : 0;
}

constexpr unsigned kShortNearBits = 11;  // short form: +-1 m from the head
constexpr unsigned kChainFirstBits = 9;  // compact hands: a finger's first joint from the palm, +-0.25 m
constexpr unsigned kChainNextBits = 8;   // ... each further joint from the one before, +-0.125 m
// XR_EXT_hand_tracking indices of the joints ik::FullBodySolver aims each finger along.
constexpr uint32_t kFingerChains[5][4] = {
    {2, 3, 4, 5}, {7, 8, 9, 10}, {12, 13, 14, 15}, {17, 18, 19, 20}, {22, 23, 24, 25}};

int64_t floorDiv(int64_t a, int64_t b) {
    return a / b - ((a % b != 0) && ((a < 0) != (b < 0)) ? 1 : 0);
}

// The value with these low bits nearest to reference.
uint64_t nearestWithLowBits(uint64_t reference, uint64_t low, unsigned bits) {
    const uint64_t mask = (uint64_t(1) << bits) - 1;
    const uint64_t diff = (low - reference) & mask;
    if (diff >= (uint64_t(1) << (bits - 1))) return reference - ((mask + 1) - diff);
    return reference + diff;
}

bool sameBits(const core::Quat& a, const core::Quat& b) {
    return std::bit_cast<uint32_t>(a.w) == std::bit_cast<uint32_t>(b.w) &&
           std::bit_cast<uint32_t>(a.x) == std::bit_cast<uint32_t>(b.x) &&
           std::bit_cast<uint32_t>(a.y) == std::bit_cast<uint32_t>(b.y) &&
           std::bit_cast<uint32_t>(a.z) == std::bit_cast<uint32_t>(b.z);
}

// A rotation's integers. With `exact` (a relayed rig: rotations that were decoded once), integers
// that decode to the input bit for bit when there are any: quantiseRotation keeps the nearest
// reconstruction, and for a decoded rotation whose dropped component is not the largest any more
// (a near tie) it picks another dropped component, so a second trip would move the rotation.
QuantRotation rotationCode(const core::Quat& r, bool exact, bool* clamped) {
    const QuantRotation q = quantiseRotation(r, clamped);
    if (!exact || sameBits(dequantiseRotation(q), r)) return q;
    constexpr float kStep = 0.70710678118654752f / float(kRotationMax);
    const float v[4] = {r.w, r.x, r.y, r.z};
    if (!core::isFinite(r)) return q;
    for (uint8_t largest = 0; largest < 4; ++largest) {
        if (!(v[largest] >= 0.0f)) continue;  // a decoded rotation's dropped component is positive
        QuantRotation c;
        c.largest = largest;
        int k = 0;
        for (int i = 0; i < 4; ++i)
            if (i != largest)
                c.c[k++] =
                    static_cast<int16_t>(std::clamp<float>(std::nearbyint(v[i] / kStep), -kRotationMax, kRotationMax));
        if (sameBits(dequantiseRotation(c), r)) return c;
    }
    return q;
}

bool present(const core::Rig& rig, size_t i) {
    const core::TrackedPose& p = rig.points[i];
    return p.positionValid || p.orientationValid || p.tracked;
}

void writeTimes(BitWriter& w, const RigMessage& msg) {
    w.bits(msg.shortForm ? msg.sequence & 0xffffu : msg.sequence, msg.shortForm ? 16 : 32);
    w.boolean(msg.lockstepTick.has_value());
    if (msg.lockstepTick) w.bits(*msg.lockstepTick, 32);
    // Wrapping difference: exact for any pair of times, short when they are close.
    const int64_t deltaNs =
        static_cast<int64_t>(static_cast<uint64_t>(msg.displayHostNs) - static_cast<uint64_t>(msg.sampleHostNs));
    if (!msg.shortForm) {
        w.signedBits(msg.sampleHostNs, 64);
        wire::writeVarSigned(w, deltaNs);
    } else {
        w.boolean(msg.timeFull);
        if (msg.timeFull)
            w.signedBits(msg.sampleHostNs, 64);
        else
            w.bits(static_cast<uint64_t>(floorDiv(msg.sampleHostNs, 1000)) & 0xffffffffu, 32);
        wire::writeVarSigned(w, floorDiv(deltaNs, 1000));
    }
    w.boolean(msg.poseAck.has_value());
    if (msg.poseAck) w.bits(msg.shortForm ? *msg.poseAck & 0xffffu : *msg.poseAck, msg.shortForm ? 16 : 32);
    w.boolean(msg.calibrate);
}

void writePoints(BitWriter& w, const core::Rig& rig, bool shortForm, bool exact, uint32_t& clamped) {
    const unsigned nearBits = shortForm ? kShortNearBits : kNearPositionBits;
    // One bit for the usual set (HMD and both grips, nothing else), else one bit per point.
    bool usualSet = true;
    for (size_t i = 1; i <= kSentPoints; ++i) usualSet = usualSet && present(rig, i) == isUsualPoint(i);
    w.boolean(usualSet);
    if (!usualSet)
        for (size_t i = 1; i <= kSentPoints; ++i) w.boolean(present(rig, i));

    std::optional<core::Vec3> head;  // the head's position as the receiver will have it
    for (size_t i = 1; i <= kSentPoints; ++i) {
        if (!present(rig, i)) continue;
        const core::TrackedPose& p = rig.points[i];
        const bool usual = p.positionValid && p.orientationValid && p.tracked;
        w.boolean(usual);
        if (!usual) {
            w.boolean(p.positionValid);
            w.boolean(p.orientationValid);
            w.boolean(p.tracked);
        }
        if (p.positionValid) {
            bool nearClamped = false;
            QuantPosition nearQ;
            if (i != kHead && head) nearQ = quantisePosition(p.pose.position - *head, nearBits, &nearClamped);
            if (i != kHead && head && !nearClamped) {
                w.boolean(true);
                wire::writePosition(w, nearQ, nearBits);
            } else {
                if (i != kHead && head) w.boolean(false);
                bool c = false;
                const QuantPosition q = quantisePosition(p.pose.position, kWorldPositionBits, &c);
                countClamp(c, clamped);
                wire::writePosition(w, q, kWorldPositionBits);
                if (i == kHead) head = dequantisePosition(q);
            }
        }
        if (p.orientationValid) {
            bool c = false;
            wire::writeRotation(w, rotationCode(p.pose.rotation, exact, &c));
            countClamp(c, clamped);
        }
    }
}

void writeControllers(BitWriter& w, const core::Rig& rig, uint32_t& clamped) {
    for (const core::ControllerInput& c : rig.controllers) {
        const bool sent = !controllerZero(c);
        w.boolean(sent);
        if (!sent) continue;
        w.bits(unitCode(c.trigger, clamped), 8);
        w.bits(unitCode(c.grip, clamped), 8);
        w.bits(stickCode(c.thumbstickX, clamped), 8);
        w.bits(stickCode(c.thumbstickY, clamped), 8);
        w.boolean(c.primaryButton);
        w.boolean(c.secondaryButton);
    }
}

// A position relative to from, quantised in bits; returns where the receiver will have it.
core::Vec3 writeRelative(BitWriter& w, const core::Vec3& at, const core::Vec3& from, unsigned bits, uint32_t& clamped) {
    bool c = false;
    const QuantPosition q = quantisePosition(at - from, bits, &c);
    countClamp(c, clamped);
    wire::writePosition(w, q, bits);
    return from + dequantisePosition(q);
}

// The same in the frame of frame (a rotation the receiver has): a hand that moves rigidly keeps
// the same integers, so the fingers the IK aims along them do not flicker with the grid.
core::Vec3 writeRelativeIn(BitWriter& w, const core::Quat& frame, const core::Vec3& at, const core::Vec3& from,
                           unsigned bits, uint32_t& clamped) {
    bool c = false;
    const QuantPosition q = quantisePosition(glm::conjugate(frame) * (at - from), bits, &c);
    countClamp(c, clamped);
    wire::writePosition(w, q, bits);
    return from + frame * dequantisePosition(q);
}

// The frame of a compact hand: its grip's rotation as the receiver decodes it (the IK's hand
// bone follows the grip, so fingers aimed in that frame keep their angles exactly), else none.
std::optional<core::Quat> gripFrame(const core::Rig& rig, size_t side, bool exact) {
    const core::TrackedPose& grip = rig[side == 0 ? core::BindPoint::LeftHand : core::BindPoint::RightHand];
    if (!grip.orientationValid) return std::nullopt;
    return dequantiseRotation(rotationCode(grip.pose.rotation, exact, nullptr));
}

// Compact hand joints: 1 bit "in the grip's frame", else the palm's rotation; then the finger
// chains in that frame. A chain's first joint goes from the palm as tracked, not as rounded to
// the world grid: the hand's shape then keeps its integers while the hand moves rigidly (the
// rounding of the palm shifts the whole hand, it does not bend the fingers the IK aims along).
void writeCompactHand(BitWriter& w, const core::Rig& rig, size_t side, bool exact, uint32_t& clamped) {
    const core::HandJoints& hand = rig.hands[side];
    std::optional<core::Quat> frame = gripFrame(rig, side, exact);
    w.boolean(frame.has_value());
    if (!frame) {
        bool c = false;
        const QuantRotation palmQ = rotationCode(hand.joints[0].rotation, exact, &c);
        countClamp(c, clamped);
        wire::writeRotation(w, palmQ);
        frame = dequantiseRotation(palmQ);
    }
    for (const auto& chain : kFingerChains) {
        core::Vec3 at = writeRelativeIn(w, *frame, hand.joints[chain[0]].position, hand.joints[0].position,
                                        kChainFirstBits, clamped);
        for (size_t k = 1; k < 4; ++k)
            at = writeRelativeIn(w, *frame, hand.joints[chain[k]].position, at, kChainNextBits, clamped);
    }
}

void writeHands(BitWriter& w, const core::Rig& rig, wire::RigBodyForm form, uint32_t& clamped) {
    const bool shortForm = form.shortForm, compactHands = form.compactHands;
    for (size_t side = 0; side < 2; ++side) {
        const core::HandJoints& hand = rig.hands[side];
        w.boolean(hand.valid);
        if (!hand.valid) continue;
        if (shortForm) w.boolean(compactHands);  // the long form has full hands only
        bool c = false;
        const QuantPosition palm = quantisePosition(hand.joints[0].position, kWorldPositionBits, &c);
        countClamp(c, clamped);
        wire::writePosition(w, palm, kWorldPositionBits);
        const core::Vec3 palmAt = dequantisePosition(palm);
        if (shortForm && compactHands) {
            writeCompactHand(w, rig, side, form.exactRotations, clamped);
            continue;
        }
        for (size_t j = 0; j < core::kHandJointCount; ++j) {
            if (j > 0) writeRelative(w, hand.joints[j].position, palmAt, kHandJointBits, clamped);
            c = false;
            wire::writeRotation(w, rotationCode(hand.joints[j].rotation, form.exactRotations, &c));
            countClamp(c, clamped);
        }
    }
}

void readTimes(In& in, RigMessage& msg) {
    msg.sequence = static_cast<uint32_t>(in.u(msg.shortForm ? 16 : 32, "sequence"));
    msg.lockstepTick.reset();
    if (in.flag("lockstep flag")) msg.lockstepTick = static_cast<uint32_t>(in.u(32, "lockstep tick"));
    msg.timeFull = true;
    int64_t displayDelta = 0;
    if (!msg.shortForm) {
        msg.sampleHostNs = in.s(64, "sample time");
        displayDelta = in.varSigned("display time");
    } else {
        msg.timeFull = in.flag("sample time flag");
        msg.sampleHostNs = msg.timeFull ? in.s(64, "sample time") : int64_t(in.u(32, "sample time")) * 1000;
        const int64_t us = in.varSigned("display time");
        constexpr int64_t kMaxUs = int64_t(1) << 40;  // 12.7 days: far beyond any display time
        if (in.ok() && (us > kMaxUs || us < -kMaxUs)) in.fail("display time more than 12 days from the sample time");
        displayDelta = in.ok() ? us * 1000 : 0;
    }
    msg.displayHostNs =
        static_cast<int64_t>(static_cast<uint64_t>(msg.sampleHostNs) + static_cast<uint64_t>(displayDelta));
    msg.poseAck.reset();
    if (in.flag("pose ack flag")) msg.poseAck = static_cast<uint32_t>(in.u(msg.shortForm ? 16 : 32, "pose ack"));
    msg.calibrate = in.flag("calibrate flag");
}

void readPoints(In& in, core::Rig& rig, bool shortForm) {
    const unsigned nearBits = shortForm ? kShortNearBits : kNearPositionBits;
    bool present[core::kBindPointCount] = {};
    if (in.flag("usual point set"))
        for (size_t i = 1; i <= kSentPoints; ++i) present[i] = isUsualPoint(i);
    else
        for (size_t i = 1; i <= kSentPoints; ++i) present[i] = in.flag("presence mask");

    std::optional<core::Vec3> head;
    for (size_t i = 1; i <= kSentPoints && in.ok(); ++i) {
        if (!present[i]) continue;
        const char* name = core::bindName(static_cast<core::BindPoint>(i)).data();
        core::TrackedPose& p = rig.points[i];
        if (in.flag(name)) {
            p.positionValid = p.orientationValid = p.tracked = true;
        } else {
            p.positionValid = in.flag(name);
            p.orientationValid = in.flag(name);
            p.tracked = in.flag(name);
            if (in.ok() && !p.positionValid && !p.orientationValid && !p.tracked)
                in.fail("point " + std::string(name) + " is sent with no flag set");
        }
        if (p.positionValid) {
            if (i != kHead && head && in.flag(name)) {
                p.pose.position = *head + dequantisePosition(in.position(nearBits, name));
            } else {
                p.pose.position = dequantisePosition(in.position(kWorldPositionBits, name));
                if (i == kHead) head = p.pose.position;
            }
        }
        if (p.orientationValid) p.pose.rotation = dequantiseRotation(in.rotation(name));
    }
}

void readControllers(In& in, core::Rig& rig) {
    for (size_t side = 0; side < 2 && in.ok(); ++side) {
        const char* field = side == 0 ? "left controller" : "right controller";
        if (!in.flag(field)) continue;
        core::ControllerInput& c = rig.controllers[side];
        c.trigger = float(in.u(8, field)) / 255.0f;
        c.grip = float(in.u(8, field)) / 255.0f;
        const auto sx = in.u(8, field);
        const auto sy = in.u(8, field);
        if (in.ok() && (sx > 254 || sy > 254)) in.fail(std::string(field) + ": thumbstick code 255 > 254");
        c.thumbstickX = float(int(sx) - 127) / 127.0f;
        c.thumbstickY = float(int(sy) - 127) / 127.0f;
        c.primaryButton = in.flag(field);
        c.secondaryButton = in.flag(field);
        if (in.ok() && controllerZero(c)) in.fail(std::string(field) + " is sent with every input zero");
    }
}

// Returns whether the hands came compact.
bool readHands(In& in, core::Rig& rig, bool shortForm) {
    bool compactHands = false;
    for (size_t side = 0; side < 2 && in.ok(); ++side) {
        const char* field = side == 0 ? "left hand" : "right hand";
        core::HandJoints& hand = rig.hands[side];
        hand.valid = in.flag(field);
        if (!hand.valid) continue;
        const bool compact = shortForm && in.flag(field);
        if (in.ok() && side == 1 && rig.hands[0].valid && compact != compactHands)
            in.fail("right hand: compact flag differs from the left hand's");
        compactHands = compact;
        const core::Vec3 palm = dequantisePosition(in.position(kWorldPositionBits, field));
        if (compact) {
            // The grip as decoded above: the encoder's dequantised rotation, bit for bit.
            const core::TrackedPose& grip = rig[side == 0 ? core::BindPoint::LeftHand : core::BindPoint::RightHand];
            const bool inGrip = in.flag(field);
            if (in.ok() && inGrip && !grip.orientationValid)
                in.fail(std::string(field) + ": in the frame of a grip with no orientation");
            const core::Quat frame = inGrip ? grip.pose.rotation : dequantiseRotation(in.rotation(field));
            for (core::Transform& j : hand.joints) j = core::Transform{palm, frame};
            for (const auto& chain : kFingerChains) {
                core::Vec3 at = palm + frame * dequantisePosition(in.position(kChainFirstBits, field));
                hand.joints[chain[0]].position = at;
                for (size_t k = 1; k < 4; ++k) {
                    at += frame * dequantisePosition(in.position(kChainNextBits, field));
                    hand.joints[chain[k]].position = at;
                }
            }
            continue;
        }
        for (size_t j = 0; j < core::kHandJointCount; ++j) {
            hand.joints[j].position = j == 0 ? palm : palm + dequantisePosition(in.position(kHandJointBits, field));
            hand.joints[j].rotation = dequantiseRotation(in.rotation(field));
        }
    }
    return compactHands;
}

}  // namespace

namespace wire {

void writeRigBody(BitWriter& w, const core::Rig& rig, RigBodyForm form, uint32_t& clamped) {
    writePoints(w, rig, form.shortForm, form.exactRotations, clamped);
    writeControllers(w, rig, clamped);
    writeHands(w, rig, form, clamped);
}

bool readRigBody(In& in, core::Rig& rig, bool shortForm) {
    readPoints(in, rig, shortForm);
    readControllers(in, rig);
    return readHands(in, rig, shortForm);
}

}  // namespace wire

Encoded encode(const RigMessage& msg, std::vector<uint8_t>& out) {
    Out o(out);
    uint32_t clamped = 0;
    wire::writeHeader(o.w, kProtocolVersion, msg.shortForm ? MessageType::RigShort : MessageType::Rig);
    writeTimes(o.w, msg);
    wire::writeRigBody(o.w, msg.rig, {msg.shortForm, msg.compactHands}, clamped);
    return o.done(clamped);
}

core::Status decode(std::span<const uint8_t> packet, RigMessage& msg) {
    // The short form is its own message type; a packet too short for a header fails as a rig.
    msg.shortForm = packet.size() > 4 && packet[4] == static_cast<uint8_t>(MessageType::RigShort);
    In in(packet, msg.shortForm ? MessageType::RigShort : MessageType::Rig);
    msg.rig = core::Rig{};
    readTimes(in, msg);
    msg.compactHands = wire::readRigBody(in, msg.rig, msg.shortForm);
    core::Status st = in.finish();
    if (!st) msg.rig = core::Rig{};
    return st;
}

bool completeShortRig(RigMessage& msg, std::optional<uint32_t> lastSequence, std::optional<uint32_t> newestTick,
                      std::optional<int64_t> senderTimeNs) {
    if (!msg.shortForm) return true;
    if (!msg.timeFull && !senderTimeNs) return false;
    if (lastSequence) msg.sequence = uint32_t(nearestWithLowBits(*lastSequence, msg.sequence, 16));
    if (msg.poseAck && newestTick) msg.poseAck = uint32_t(nearestWithLowBits(*newestTick, *msg.poseAck, 16));
    if (!msg.timeFull) {
        const int64_t delta = msg.displayHostNs - msg.sampleHostNs;
        const uint64_t refUs = static_cast<uint64_t>(floorDiv(*senderTimeNs, 1000));
        const uint64_t lowUs = static_cast<uint64_t>(msg.sampleHostNs / 1000);
        msg.sampleHostNs = static_cast<int64_t>(nearestWithLowBits(refUs, lowUs, 32) * 1000);
        msg.displayHostNs =
            static_cast<int64_t>(static_cast<uint64_t>(msg.sampleHostNs) + static_cast<uint64_t>(delta));
        msg.timeFull = true;
    }
    msg.shortForm = false;
    return true;
}

}  // namespace posesynth::net
