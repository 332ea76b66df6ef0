// The Rig message's codec (docs/network.md, "The Rig message"): bind points, controller inputs and
// hand joints, quantised. Split from messages.cpp by concern.
#include "posesynth/net/messages.hpp"

#include "wire.hpp"

#include <algorithm>
#include <cmath>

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

}  // namespace

Encoded encode(const RigMessage& msg, std::vector<uint8_t>& out) {
    Out o(out);
    BitWriter& w = o.w;
    uint32_t clamped = 0;
    wire::writeHeader(w, kProtocolVersion, MessageType::Rig);
    w.bits(msg.sequence, 32);
    w.boolean(msg.lockstepTick.has_value());
    if (msg.lockstepTick) w.bits(*msg.lockstepTick, 32);
    w.signedBits(msg.sampleHostNs, 64);
    // Wrapping difference: exact for any pair of times, short when they are close.
    wire::writeVarSigned(
        w, static_cast<int64_t>(static_cast<uint64_t>(msg.displayHostNs) - static_cast<uint64_t>(msg.sampleHostNs)));
    w.boolean(msg.poseAck.has_value());
    if (msg.poseAck) w.bits(*msg.poseAck, 32);
    w.boolean(msg.calibrate);

    const core::Rig& rig = msg.rig;
    auto present = [&](size_t i) {
        const core::TrackedPose& p = rig.points[i];
        return p.positionValid || p.orientationValid || p.tracked;
    };
    // One bit for the usual set (HMD and both grips, nothing else), else one bit per point.
    bool usualSet = true;
    for (size_t i = 1; i <= kSentPoints; ++i) usualSet = usualSet && present(i) == isUsualPoint(i);
    w.boolean(usualSet);
    if (!usualSet)
        for (size_t i = 1; i <= kSentPoints; ++i) w.boolean(present(i));

    std::optional<core::Vec3> head;  // the head's position as the receiver will have it
    for (size_t i = 1; i <= kSentPoints; ++i) {
        if (!present(i)) continue;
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
            if (i != kHead && head) nearQ = quantisePosition(p.pose.position - *head, kNearPositionBits, &nearClamped);
            if (i != kHead && head && !nearClamped) {
                w.boolean(true);
                wire::writePosition(w, nearQ, kNearPositionBits);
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
            wire::writeRotation(w, quantiseRotation(p.pose.rotation, &c));
            countClamp(c, clamped);
        }
    }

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

    for (const core::HandJoints& hand : rig.hands) {
        w.boolean(hand.valid);
        if (!hand.valid) continue;
        bool c = false;
        const QuantPosition palm = quantisePosition(hand.joints[0].position, kWorldPositionBits, &c);
        countClamp(c, clamped);
        wire::writePosition(w, palm, kWorldPositionBits);
        const core::Vec3 palmAt = dequantisePosition(palm);
        for (size_t j = 0; j < core::kHandJointCount; ++j) {
            if (j > 0) {
                c = false;
                wire::writePosition(w, quantisePosition(hand.joints[j].position - palmAt, kHandJointBits, &c),
                                    kHandJointBits);
                countClamp(c, clamped);
            }
            c = false;
            wire::writeRotation(w, quantiseRotation(hand.joints[j].rotation, &c));
            countClamp(c, clamped);
        }
    }
    return o.done(clamped);
}

core::Status decode(std::span<const uint8_t> packet, RigMessage& msg) {
    In in(packet, MessageType::Rig);
    msg.sequence = static_cast<uint32_t>(in.u(32, "sequence"));
    msg.lockstepTick.reset();
    if (in.flag("lockstep flag")) msg.lockstepTick = static_cast<uint32_t>(in.u(32, "lockstep tick"));
    msg.sampleHostNs = in.s(64, "sample time");
    const int64_t displayDelta = in.varSigned("display time");
    msg.displayHostNs =
        static_cast<int64_t>(static_cast<uint64_t>(msg.sampleHostNs) + static_cast<uint64_t>(displayDelta));
    msg.poseAck.reset();
    if (in.flag("pose ack flag")) msg.poseAck = static_cast<uint32_t>(in.u(32, "pose ack"));
    msg.calibrate = in.flag("calibrate flag");

    core::Rig& rig = msg.rig;
    rig = core::Rig{};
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
                p.pose.position = *head + dequantisePosition(in.position(kNearPositionBits, name));
            } else {
                p.pose.position = dequantisePosition(in.position(kWorldPositionBits, name));
                if (i == kHead) head = p.pose.position;
            }
        }
        if (p.orientationValid) p.pose.rotation = dequantiseRotation(in.rotation(name));
    }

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

    for (size_t side = 0; side < 2 && in.ok(); ++side) {
        const char* field = side == 0 ? "left hand" : "right hand";
        core::HandJoints& hand = rig.hands[side];
        hand.valid = in.flag(field);
        if (!hand.valid) continue;
        const core::Vec3 palm = dequantisePosition(in.position(kWorldPositionBits, field));
        for (size_t j = 0; j < core::kHandJointCount; ++j) {
            hand.joints[j].position = j == 0 ? palm : palm + dequantisePosition(in.position(kHandJointBits, field));
            hand.joints[j].rotation = dequantiseRotation(in.rotation(field));
        }
    }
    core::Status st = in.finish();
    if (!st) rig = core::Rig{};
    return st;
}

}  // namespace posesynth::net
