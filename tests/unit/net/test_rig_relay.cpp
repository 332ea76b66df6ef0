// The RigRelay message's rigs (docs/network.md, "Self view"): a relayed rig is the rig the server
// decoded, bit for bit, in the short form's body (compact hands), with exact sizes for a 3-point
// and a hands rig; truncated and malformed relays are refused with the field (and the rig) named;
// decoding allocates nothing.
#include "../../support/allocation_counter.hpp"
#include "net_samples.hpp"

#include "posesynth/net/bitstream.hpp"
#include "posesynth/net/messages.hpp"

#include <gtest/gtest.h>

#include <glm/gtc/quaternion.hpp>

#include <bit>
#include <random>
#include <string>

using namespace posesynth;
using namespace posesynth::net;

namespace {

// A client's rig: head, grips, waist and feet (far from the head), controller inputs, both hands.
RigMessage clientRig(std::mt19937& rng) {
    std::uniform_real_distribution<float> u(-1.0f, 1.0f);
    const auto angle = [&] { return test::rotationDegrees(180 * u(rng), 180 * u(rng), 180 * u(rng)); };
    RigMessage m;
    m.sequence = 1000 + uint32_t(rng() % 1000);
    m.sampleHostNs = 5'000'000'000 + int64_t(rng() % 1'000'000'000);
    m.displayHostNs = m.sampleHostNs + 20'000'000;
    m.poseAck = 900;
    const core::Vec3 head{3 * u(rng), 1.6f + 0.2f * u(rng), 3 * u(rng)};
    m.rig.set(core::BindPoint::Head, {head, angle()});
    m.rig.set(core::BindPoint::LeftHand, {head + 0.6f * core::Vec3{u(rng), u(rng), u(rng)}, angle()});
    m.rig.set(core::BindPoint::RightHand, {head + 0.6f * core::Vec3{u(rng), u(rng), u(rng)}, angle()});
    m.rig.set(core::BindPoint::Waist, {head + core::Vec3{0.1f * u(rng), -0.6f, 0.1f * u(rng)}, angle()});
    m.rig.set(core::BindPoint::LeftFoot, {head + core::Vec3{0.2f, -1.55f, 0.1f * u(rng)}, angle()});
    m.rig.set(core::BindPoint::RightFoot, {head + core::Vec3{-0.2f, -1.55f, 0.1f * u(rng)}, angle()});
    m.rig.controllers[0] = {0.5f + 0.5f * u(rng), 0.3f, u(rng), 0.0f, true, false};
    for (size_t side = 0; side < 2; ++side) {
        float curl[5];
        for (float& c : curl) c = 0.5f + 0.5f * u(rng);
        test::handInGrip(m.rig.points[size_t(side == 0 ? core::BindPoint::LeftHand : core::BindPoint::RightHand)].pose,
                         curl, side == 0 ? 1.0f : -1.0f, m.rig.hands[side]);
    }
    return m;
}

// What the server holds of a client's rig: the short form (the client's hands compact or full)
// decoded and completed against the server's references.
RigMessage serverCopy(RigMessage m, bool compactHands) {
    m.shortForm = true;
    m.timeFull = true;
    m.compactHands = compactHands;
    std::vector<uint8_t> packet;
    EXPECT_TRUE(encode(m, packet));
    RigMessage got;
    EXPECT_TRUE(decode(packet, got));
    EXPECT_TRUE(completeShortRig(got, std::nullopt, std::nullopt, std::nullopt));
    return got;
}

// A relay of one rig as Server::broadcastRigs builds it (forwardRig: `forwarded`, the client's
// sequence).
RigRelay relayOf(const core::Rig& rig, uint32_t tick, int64_t ageNs, bool forwarded, uint32_t sequence) {
    RigRelay relay;
    relay.tick = tick;
    relay.evalServerNs = 7'000'000'000'123;
    relay.forwarded = forwarded;
    RelayedRig r;
    r.rigIndex = 2;
    r.ageNs = ageNs;
    r.rig.emplace();
    r.rig->sequence = sequence;
    r.rig->sampleHostNs = relay.evalServerNs - ageNs;
    r.rig->rig = rig;
    r.rig->compactHands = true;
    relay.rigs.push_back(r);
    return relay;
}

bool same(float a, float b) {
    return std::bit_cast<uint32_t>(a) == std::bit_cast<uint32_t>(b);
}
bool same(const core::Vec3& a, const core::Vec3& b) {
    return same(a.x, b.x) && same(a.y, b.y) && same(a.z, b.z);
}
bool same(const core::Quat& a, const core::Quat& b) {
    return same(a.w, b.w) && same(a.x, b.x) && same(a.y, b.y) && same(a.z, b.z);
}

// Every value the graph can read of a rig, bit for bit (core::Rig::sampleTime is sent by neither).
std::string differs(const core::Rig& a, const core::Rig& b) {
    for (size_t i = 0; i < core::kBindPointCount; ++i) {
        const core::TrackedPose &p = a.points[i], &q = b.points[i];
        if (p.positionValid != q.positionValid || p.orientationValid != q.orientationValid || p.tracked != q.tracked ||
            !same(p.pose.position, q.pose.position) || !same(p.pose.rotation, q.pose.rotation))
            return "point " + std::to_string(i);
    }
    for (size_t s = 0; s < 2; ++s) {
        const core::ControllerInput &c = a.controllers[s], &d = b.controllers[s];
        if (!same(c.trigger, d.trigger) || !same(c.grip, d.grip) || !same(c.thumbstickX, d.thumbstickX) ||
            !same(c.thumbstickY, d.thumbstickY) || c.primaryButton != d.primaryButton ||
            c.secondaryButton != d.secondaryButton)
            return "controller " + std::to_string(s);
        if (a.hands[s].valid != b.hands[s].valid) return "hand " + std::to_string(s) + " validity";
        for (size_t j = 0; j < core::kHandJointCount; ++j)
            if (!same(a.hands[s].joints[j].position, b.hands[s].joints[j].position) ||
                !same(a.hands[s].joints[j].rotation, b.hands[s].joints[j].rotation))
                return "hand " + std::to_string(s) + " joint " + std::to_string(j);
    }
    return {};
}

}  // namespace

// The client's own compact hands (and full ones) as the server decoded them go through the relay
// bit for bit: what a client's local view evaluates is what the server's graph evaluated.
TEST(RigRelayMessage, ARelayedRigIsBitForBitTheRigTheServerDecoded) {
    std::mt19937 rng(2026);
    std::vector<uint8_t> packet;
    RigRelay back;
    for (int i = 0; i < 3000; ++i) {
        const RigMessage sent = clientRig(rng);
        for (bool compact : {true, false}) {
            const RigMessage held = serverCopy(sent, compact);
            RigRelay relay = relayOf(held.rig, 500 + uint32_t(i), 4'000'000 + i, i % 2 == 1, held.sequence);
            relay.rigs[0].rig->compactHands = compact;
            packet.clear();
            ASSERT_TRUE(encode(relay, packet));
            ASSERT_TRUE(decode(packet, back)) << decode(packet, back).message();
            ASSERT_EQ(back.rigs.size(), 1u);
            ASSERT_TRUE(back.rigs[0].rig);
            const RigMessage& got = *back.rigs[0].rig;
            const std::string where = differs(got.rig, held.rig);
            ASSERT_TRUE(where.empty()) << "rig " << i << (compact ? " (compact)" : " (full hands)") << ": " << where;
            EXPECT_EQ(got.sampleHostNs, relay.rigs[0].rig->sampleHostNs);
            EXPECT_EQ(got.sequence, held.sequence);
            EXPECT_EQ(got.compactHands, compact);
            EXPECT_FALSE(got.shortForm);
        }
    }
}

// A hand that is not compact (a host headset's, every joint tracked) relayed compactly keeps the
// finger chains, all the graph reads of a hand, within the compact quantisation.
TEST(RigRelayMessage, AFullHandRelayedCompactlyKeepsItsFingerChains) {
    std::mt19937 rng(7);
    const RigMessage raw = clientRig(rng);
    std::vector<uint8_t> packet;
    ASSERT_TRUE(encode(relayOf(raw.rig, 3, 1'000'000, false, 3), packet));
    RigRelay back;
    ASSERT_TRUE(decode(packet, back));
    const core::Rig& got = back.rigs[0].rig->rig;
    for (size_t s = 0; s < 2; ++s)
        for (size_t f = 0; f < 5; ++f)
            for (size_t k = 0; k < 4; ++k) {
                const size_t j = (f == 0 ? 2 : 7 + 5 * (f - 1)) + k;
                // 1/2048 m per axis per step, summed along the chain, and the frame's rotation.
                EXPECT_LT(glm::length(got.hands[s].joints[j].position - raw.rig.hands[s].joints[j].position), 0.004f)
                    << "hand " << s << " joint " << j;
            }
}

// Exact sizes (docs/network.md, "Size. RigRelay"): the relay of the tick (sequence = the tick,
// sample time = evaluation - age) and a forwarded rig (the client's sequence), for a 3-point rig
// and for one with two tracked hands.
TEST(RigRelayMessage, ExactSizesOfAThreePointAndAHandsRig) {
    const RigMessage threePoint = serverCopy(test::threePointRig(), true);
    RigMessage hands = serverCopy(test::threePointRig(), true);
    for (size_t side = 0; side < 2; ++side) {
        const float curl[5] = {0.2f, 0.3f, 0.4f, 0.5f, 0.6f};
        test::handInGrip(
            hands.rig.points[size_t(side == 0 ? core::BindPoint::LeftHand : core::BindPoint::RightHand)].pose, curl,
            side == 0 ? 1.0f : -1.0f, hands.rig.hands[side]);
    }
    hands = serverCopy(hands, true);
    const auto size = [](const RigRelay& r) {
        std::vector<uint8_t> p;
        EXPECT_TRUE(encode(r, p));
        return p.size();
    };
    // Header 40, tick 32, evaluation time 64, forwarded 1, count 7 = 144 bits; the rig: index 6,
    // age 30 (5 ms: the 28-bit class), follows 1, sequence 1, sample time 1, lockstep 1, ack 1,
    // calibrate 1 = 42; the 3-point body 297 (points 225, controllers 70, hands 2): 483 bits.
    EXPECT_EQ(size(relayOf(threePoint.rig, 9, 5'000'000, false, 9)), 61u);
    // Forwarded: age 22 (0.3 ms: the 20-bit class), the client's sequence 1 + 32: 507 bits.
    EXPECT_EQ(size(relayOf(threePoint.rig, 9, 300'000, true, 123456)), 64u);
    // Two compact hands instead of 2 bits: per hand valid 1, compact 1, palm 48, "in the grip" 1,
    // five chains of 27 + 3 x 24 = 546 bits. 483 - 2 + 1092 = 1573 bits; forwarded 1597.
    EXPECT_EQ(size(relayOf(hands.rig, 9, 5'000'000, false, 9)), 197u);
    EXPECT_EQ(size(relayOf(hands.rig, 9, 300'000, true, 123456)), 200u);
    // With the receiver's own rig as an age (index 6, age 30, follows 1): 37 bits more.
    RigRelay two = relayOf(hands.rig, 9, 5'000'000, false, 9);
    two.rigs.insert(two.rigs.begin(), RelayedRig{0, 3'000'000, std::nullopt});
    EXPECT_EQ(size(two), 202u);
    // The layout before (a whole long-form Rig message per rig, full hands): 25 bytes and the
    // message, 2.9 times as large.
    RigMessage longForm = hands;
    longForm.poseAck.reset();
    std::vector<uint8_t> whole;
    ASSERT_TRUE(encode(longForm, whole));
    EXPECT_GT(25 + whole.size(), 2 * 197u) << whole.size();
}

// Every truncation fails; one inside a rig names the rig; a rig body's own errors name the field.
TEST(RigRelayMessage, TruncatedAndMalformedRelaysNameTheFieldAndTheRig) {
    std::vector<uint8_t> packet;
    ASSERT_TRUE(encode(relayOf(serverCopy(test::fullRig(), true).rig, 9, 5'000'000, false, 9), packet));
    RigRelay back;
    for (size_t n = 0; n < packet.size(); ++n) {
        const core::Status st = decode(std::span(packet).first(n), back);
        ASSERT_FALSE(st) << n;
        if (n >= kHeaderBytes) {
            EXPECT_EQ(st.message().rfind("rig relay message: ", 0), 0u) << st.message();
        }
        // The rig's fields start at bit 181 (byte 22): a truncation there is inside rig 2.
        if (n > 22) {
            EXPECT_NE(st.message().find("(relayed rig 2)"), std::string::npos) << n << ": " << st.message();
        }
    }
    EXPECT_EQ(decode(std::span(packet).first(60), back).message(),
              "rig relay message: truncated at byte 59 of 60 (Waist) (relayed rig 2)");

    // A rig whose head is sent with no flag set.
    std::vector<uint8_t> bad;
    BitWriter w(bad);
    for (uint8_t b : {uint8_t('P'), uint8_t('S')}) w.bits(b, 8);
    w.bits(kProtocolVersion, 16);
    w.bits(uint8_t(MessageType::RigRelay), 8);
    w.bits(9, 32);                // tick
    w.signedBits(1'000'000, 64);  // evaluation time
    w.boolean(false);             // forwarded
    w.bits(1, 7);                 // one rig
    w.bits(4, 6);                 // index 4
    w.bits(0, 2);                 // age: the 12-bit class
    w.signedBits(100, 12);
    w.boolean(true);                               // the rig follows
    for (int i = 0; i < 5; ++i) w.boolean(i < 2);  // sequence = tick, sample = age, no lockstep, ack, calibrate
    w.boolean(false);                              // not the usual point set: the mask
    for (size_t i = 1; i < core::kBindPointCount; ++i) w.boolean(i == size_t(core::BindPoint::Head));
    for (int i = 0; i < 4; ++i) w.boolean(false);  // not "all three", and each flag clear
    w.bits(0, 8);
    EXPECT_EQ(decode(bad, back).message(), "rig relay message: point HMD is sent with no flag set (relayed rig 4)");
}

TEST(RigRelayMessage, EncodeAndDecodeAllocateNothing) {
    RigRelay relay = relayOf(serverCopy(test::fullRig(), true).rig, 9, 5'000'000, false, 9);
    relay.rigs.insert(relay.rigs.begin(), RelayedRig{0, 3'000'000, test::threePointRig()});
    std::vector<uint8_t> out;
    out.reserve(4096);
    RigRelay back;
    back.rigs.reserve(kMaxUsers);
    ASSERT_TRUE(encode(relay, out));
    ASSERT_TRUE(decode(out, back));  // the rigs' optionals hold their values now
    test::AllocationCounter counter;
    for (int i = 0; i < 10; ++i) {
        out.clear();
        encode(relay, out);
        ASSERT_TRUE(decode(out, back));
    }
    EXPECT_EQ(counter.stop(), 0u);
}
