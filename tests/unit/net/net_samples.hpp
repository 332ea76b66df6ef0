#pragma once
// Sample messages shared by the net tests: one of each type, with every optional part present.

#include "posesynth/net/bitstream.hpp"
#include "posesynth/net/messages.hpp"

#include <glm/gtc/quaternion.hpp>

#include <cstdint>
#include <optional>
#include <vector>

namespace posesynth::test {

// A hand-built PoseFrame's fields before its Poses: magic, version, type, tick, full or delta
// against `baseline`, time 0, age class 0, `poses` Poses (docs/network.md, the Pose frame).
inline void writePoseFrameStart(net::BitWriter& w, uint32_t tick, std::optional<uint8_t> baseline, uint8_t poses) {
    w.bits('P', 8);
    w.bits('S', 8);
    w.bits(net::kProtocolVersion, 16);
    w.bits(static_cast<uint8_t>(net::MessageType::PoseFrame), 8);
    w.bits(tick, 32);
    w.boolean(baseline.has_value());  // delta
    if (baseline) w.bits(*baseline, 8);
    w.bits(0, 64);      // time
    w.bits(0, 2 + 12);  // age class 0
    w.bits(poses, 8);
}

inline net::Nonce patternBytes(uint8_t seed) {
    net::Nonce n{};
    for (size_t i = 0; i < n.size(); ++i) n[i] = static_cast<uint8_t>(seed + 7 * i);
    return n;
}

inline core::Quat rotationDegrees(float x, float y, float z) {
    return glm::normalize(glm::quat(glm::radians(glm::vec3(x, y, z))));
}

// XR_EXT_hand_tracking finger chains (joints 2..5, 7..10, ...) bent by `curl`, the wrist and
// metacarpals beside them, in the grip's frame: a tracked hand as a headset reports it.
inline void handInGrip(const core::Transform& grip, const float (&curl)[5], float side, core::HandJoints& hand) {
    hand.valid = true;
    hand.joints[0] = grip;
    hand.joints[1] = grip * core::Transform{{0.0f, 0.0f, 0.07f}, rotationDegrees(5, 0, 0)};
    for (size_t f = 0; f < 5; ++f) {
        const size_t first = f == 0 ? 2 : 6 + 5 * (f - 1);
        if (f > 0) hand.joints[first] = grip * core::Transform{{side * (0.03f - 0.015f * float(f)), 0.0f, 0.05f}, {}};
        core::Vec3 at{side * (0.03f - 0.014f * float(f)), -0.01f, 0.0f};
        float bend = 0.0f;
        for (size_t k = 0; k < 4; ++k) {
            const core::Quat q = glm::angleAxis(-bend, core::Vec3{1.0f, 0.0f, 0.0f});
            hand.joints[first + (f > 0 ? 1 : 0) + k] = grip * core::Transform{at, q};
            bend += 1.2f * curl[f];
            at += q * core::Vec3{0.0f, 0.0f, -0.035f + 0.004f * float(k)};
        }
    }
}

// Head and both grips with controller inputs: the 3-point rig of the default experiment.
inline net::RigMessage threePointRig() {
    net::RigMessage m;
    m.sequence = 123456;
    m.sampleHostNs = 987654321012345;
    m.displayHostNs = m.sampleHostNs + 23'456'789;
    m.poseAck = 4242;
    m.rig.set(core::BindPoint::Head, {{0.1f, 1.62f, -0.3f}, rotationDegrees(-10, 35, 2)});
    m.rig.set(core::BindPoint::LeftHand, {{0.35f, 1.1f, -0.1f}, rotationDegrees(20, 60, -30)});
    m.rig.set(core::BindPoint::RightHand, {{-0.3f, 1.05f, 0.05f}, rotationDegrees(-5, -70, 45)});
    m.rig.controllers[0] = {0.5f, 1.0f, -0.25f, 0.75f, true, false};
    m.rig.controllers[1] = {0.0f, 0.2f, 0.0f, -1.0f, false, true};
    return m;
}

inline net::RigMessage fullRig() {
    net::RigMessage m = threePointRig();
    m.lockstepTick = 77;
    m.calibrate = true;
    m.rig.set(core::BindPoint::Waist, {{0.0f, 1.0f, 0.0f}, rotationDegrees(0, 10, 0)});
    m.rig.set(core::BindPoint::LeftFoot, {{5.0f, 0.1f, 3.0f}, rotationDegrees(0, 0, 0)});  // far from the head
    core::TrackedPose inferred;
    inferred.pose = {{0.2f, 1.4f, 0.0f}, rotationDegrees(1, 2, 3)};
    inferred.positionValid = true;
    inferred.orientationValid = false;
    inferred.tracked = false;
    m.rig[core::BindPoint::Chest] = inferred;
    for (size_t side = 0; side < 2; ++side) {
        m.rig.hands[side].valid = true;
        for (size_t j = 0; j < core::kHandJointCount; ++j)
            m.rig.hands[side].joints[j] = {{0.3f + 0.01f * float(j), 1.1f - 0.005f * float(j), 0.02f * float(side)},
                                           rotationDegrees(float(j) * 3.0f, float(side) * 20.0f, -float(j))};
    }
    return m;
}

// One packet of every message type but PoseFrame.
inline std::vector<std::vector<uint8_t>> samplePackets() {
    std::vector<net::Message> messages;
    messages.emplace_back(net::Hello{net::kProtocolVersion, "A", patternBytes(1)});
    messages.emplace_back(net::Challenge{patternBytes(2)});
    messages.emplace_back(net::Auth{patternBytes(3)});
    messages.emplace_back(net::Welcome{1, "B", 90.0, true, patternBytes(4), 1234567});
    messages.emplace_back(net::Refuse{net::RefuseReason::UserTaken, "user 'B' is taken", net::kProtocolVersion});
    messages.emplace_back(net::SceneChunk{100, 400, std::vector<uint8_t>(300, 0x5a)});
    messages.emplace_back(threePointRig());
    messages.emplace_back(fullRig());
    net::RigMessage shortRig = fullRig();  // the short form, with compact hands and a partial time
    shortRig.shortForm = true;
    shortRig.timeFull = false;
    shortRig.compactHands = true;
    messages.emplace_back(shortRig);
    net::Params params;
    params.frame = 9000;
    params.changes.push_back({core::ParameterChange::Kind::Parameter, "mix", "weights.userA", 0.25});
    params.changes.push_back({core::ParameterChange::Kind::Enable, "trackB", "", 0.0});
    messages.emplace_back(params);
    messages.emplace_back(net::UserEvent{net::UserEventKind::Rejoined, 2, "C", net::OnLeave::Hide});
    messages.emplace_back(net::Ping{-5, 17});
    messages.emplace_back(net::Pong{-5, 17, 1000, 2000});
    messages.emplace_back(net::Leave{});
    net::SessionToken token{};
    for (size_t i = 0; i < token.size(); ++i) token[i] = uint8_t(0x30 + i);
    messages.emplace_back(net::Resume{token, patternBytes(5), true, {}});
    messages.emplace_back(net::Resume{});
    messages.emplace_back(net::SessionInfo{token, 5402, false, true, {}});
    messages.emplace_back(net::Resume{token, patternBytes(5), true, {patternBytes(8), patternBytes(9)}});
    messages.emplace_back(net::SessionInfo{token, 7, true, false, {{patternBytes(8), 1838084}}});
    net::RigRelay relay;
    relay.tick = 77;
    relay.evalServerNs = 123'456'789'000;
    relay.rigs.push_back({0, 5'000'000, threePointRig()});
    relay.rigs.push_back({1, 70'000'000, std::nullopt});
    relay.rigs.push_back({3, -2'000, fullRig()});
    messages.emplace_back(relay);
    net::RigRelay forwarded;  // one rig, forwarded on arrival
    forwarded.tick = 78;
    forwarded.evalServerNs = 123'460'000'000;
    forwarded.forwarded = true;
    forwarded.rigs.push_back({2, 400'000, threePointRig()});
    messages.emplace_back(forwarded);
    net::RigRelay compact;  // as the server relays: compact hands, sequence = the tick, sample = eval - age
    compact.tick = 79;
    compact.evalServerNs = 123'470'000'000;
    net::RigMessage handsRig = fullRig();
    handsRig.compactHands = true;
    handsRig.sequence = compact.tick;
    handsRig.sampleHostNs = compact.evalServerNs - 6'000'000;
    handsRig.poseAck.reset();
    handsRig.lockstepTick.reset();
    compact.rigs.push_back({0, 2'000'000, std::nullopt});
    compact.rigs.push_back({5, 6'000'000, handsRig});
    messages.emplace_back(compact);
    std::vector<std::vector<uint8_t>> packets;
    for (const net::Message& m : messages) {
        std::vector<uint8_t> p;
        std::visit([&](const auto& msg) { net::encode(msg, p); }, m);
        packets.push_back(std::move(p));
    }
    return packets;
}

}  // namespace posesynth::test
