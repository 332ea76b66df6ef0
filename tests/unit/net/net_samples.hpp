#pragma once
// Sample messages shared by the net tests: one of each type, with every optional part present.

#include "posesynth/net/messages.hpp"

#include <glm/gtc/quaternion.hpp>

#include <cstdint>
#include <vector>

namespace posesynth::test {

inline net::Nonce patternBytes(uint8_t seed) {
    net::Nonce n{};
    for (size_t i = 0; i < n.size(); ++i) n[i] = static_cast<uint8_t>(seed + 7 * i);
    return n;
}

inline core::Quat rotationDegrees(float x, float y, float z) {
    return glm::normalize(glm::quat(glm::radians(glm::vec3(x, y, z))));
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
    std::vector<std::vector<uint8_t>> packets;
    for (const net::Message& m : messages) {
        std::vector<uint8_t> p;
        std::visit([&](const auto& msg) { net::encode(msg, p); }, m);
        packets.push_back(std::move(p));
    }
    return packets;
}

}  // namespace posesynth::test
