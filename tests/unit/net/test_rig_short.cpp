// The Rig message's short form (what a streaming client sends): its size, its round trip through
// completeShortRig against the receiver's references (wrapping sequence, ack and time), and the
// compact hand joints.
#include "net_samples.hpp"

#include "posesynth/net/messages.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <optional>

using namespace posesynth;
using namespace posesynth::net;
using posesynth::test::fullRig;
using posesynth::test::threePointRig;

namespace {

std::vector<uint8_t> packetOf(const RigMessage& msg) {
    std::vector<uint8_t> out;
    EXPECT_TRUE(encode(msg, out).status.isOk());
    return out;
}

RigMessage shortOf(RigMessage m, bool timeFull) {
    m.shortForm = true;
    m.timeFull = timeFull;
    return m;
}

RigMessage decoded(const std::vector<uint8_t>& packet) {
    RigMessage back;
    const core::Status st = decode(packet, back);
    EXPECT_TRUE(st.isOk()) << st.message();
    return back;
}

}  // namespace

TEST(RigShortForm, ThreePointRigWithInputsIs54BytesSoADatagramStaysWithin64) {
    // ENet adds 10 bytes to an unsequenced packet alone in its datagram (2 header + 8 command).
    const auto partial = packetOf(shortOf(threePointRig(), false));
    const auto full = packetOf(shortOf(threePointRig(), true));
    std::printf("short-form 3-point rig: %zu bytes (%zu with the whole time); long form %zu\n", partial.size(),
                full.size(), packetOf(threePointRig()).size());
    EXPECT_LE(partial.size(), 54u);
    EXPECT_LT(partial.size(), packetOf(threePointRig()).size());
    EXPECT_EQ(partial[4], static_cast<uint8_t>(MessageType::RigShort));
}

TEST(RigShortForm, PartialFieldsCompleteAgainstTheReceiversReferences) {
    RigMessage m = shortOf(threePointRig(), false);
    m.sequence = 0x0001'0003;  // just past a 16-bit wrap
    m.poseAck = 0x0002'fffe;   // just before one
    // The sample time 3 s past a reference across a wrap of the 32-bit microsecond field.
    const int64_t reference = (int64_t(1) << 32) * 1000 * 5 - 1'000'000'000;
    m.sampleHostNs = reference + 3'000'000'000 + 123'000;
    m.displayHostNs = m.sampleHostNs + 12'345'000;
    RigMessage back = decoded(packetOf(m));
    EXPECT_TRUE(back.shortForm);
    EXPECT_FALSE(completeShortRig(back, std::nullopt, std::nullopt, std::nullopt)) << "no time reference";
    ASSERT_TRUE(completeShortRig(back, 0x0000'fff0, 0x0003'0001, reference));
    EXPECT_EQ(back.sequence, m.sequence);
    EXPECT_EQ(back.poseAck, m.poseAck);
    EXPECT_EQ(back.sampleHostNs, m.sampleHostNs);
    EXPECT_EQ(back.displayHostNs, m.displayHostNs);
    EXPECT_FALSE(back.shortForm);

    // A whole time needs no reference, and gives its nanoseconds exactly.
    RigMessage whole = shortOf(threePointRig(), true);
    RigMessage b2 = decoded(packetOf(whole));
    ASSERT_TRUE(completeShortRig(b2, std::nullopt, std::nullopt, std::nullopt));
    EXPECT_EQ(b2.sampleHostNs, whole.sampleHostNs);
    // The display time goes as a delta in whole microseconds (rounded down).
    EXPECT_LE(b2.displayHostNs, whole.displayHostNs);
    EXPECT_GT(b2.displayHostNs, whole.displayHostNs - 1000);
    EXPECT_EQ(b2.sequence, whole.sequence & 0xffffu);
}

TEST(RigShortForm, PointsAndInputsAsTheLongForm) {
    const RigMessage m = fullRig();
    RigMessage s = decoded(packetOf(shortOf(m, true)));
    for (size_t i = 1; i < core::kBindPointCount; ++i) {
        EXPECT_EQ(s.rig.points[i].positionValid, m.rig.points[i].positionValid) << i;
        if (!m.rig.points[i].positionValid) continue;
        for (int k = 0; k < 3; ++k)
            EXPECT_NEAR(s.rig.points[i].pose.position[k], m.rig.points[i].pose.position[k], 0.001f);
    }
    EXPECT_NEAR(s.rig.controllers[0].trigger, m.rig.controllers[0].trigger, 1.0f / 255.0f);
    EXPECT_EQ(s.rig.controllers[1].secondaryButton, m.rig.controllers[1].secondaryButton);
    EXPECT_EQ(s.lockstepTick, m.lockstepTick);
    EXPECT_TRUE(s.calibrate);
}

TEST(RigShortForm, CompactHandsKeepTheFingerChainPositionsWithinAMillimetre) {
    RigMessage m = shortOf(fullRig(), true);
    m.compactHands = true;
    const size_t compactSize = packetOf(m).size();
    RigMessage fullHands = m;
    fullHands.compactHands = false;
    const size_t fullSize = packetOf(fullHands).size();
    std::printf("rig with two hands: %zu bytes compact, %zu with every joint and rotation\n", compactSize, fullSize);
    EXPECT_LT(compactSize * 2, fullSize);
    const RigMessage back = decoded(packetOf(m));
    EXPECT_TRUE(back.compactHands);
    const uint32_t chains[] = {2, 3, 4, 5, 7, 8, 9, 10, 12, 13, 14, 15, 17, 18, 19, 20, 22, 23, 24, 25};
    for (size_t side = 0; side < 2; ++side) {
        ASSERT_TRUE(back.rig.hands[side].valid);
        for (uint32_t j : chains)
            EXPECT_LT(glm::length(back.rig.hands[side].joints[j].position - m.rig.hands[side].joints[j].position),
                      0.0015f)
                << "hand " << side << " joint " << j;
        // The joints the IK does not read are at the palm.
        EXPECT_LT(glm::length(back.rig.hands[side].joints[1].position - m.rig.hands[side].joints[0].position), 0.001f);
    }
}

TEST(RigShortForm, MalformedShortRigsAreRefusedWithTheirField) {
    RigMessage m = shortOf(threePointRig(), false);
    auto packet = packetOf(m);
    packet.pop_back();
    RigMessage back;
    const core::Status st = decode(packet, back);
    EXPECT_FALSE(st.isOk());
    EXPECT_NE(st.message().find("rig message"), std::string::npos) << st.message();
}

TEST(RigShortForm, AnyReferenceAClientSendsCompletesWithoutOverflow) {
    // The references come from the client (its pings): extreme ones must not be undefined behaviour.
    for (const int64_t ref : {std::numeric_limits<int64_t>::max(), std::numeric_limits<int64_t>::min(), int64_t(0)}) {
        RigMessage back = decoded(packetOf(shortOf(threePointRig(), false)));
        EXPECT_TRUE(completeShortRig(back, std::numeric_limits<uint32_t>::max(), 0u, ref));
    }
}

TEST(RigShortForm, ACompactHandMovingRigidlyKeepsItsShape) {
    // A hand fixed in its grip's frame, carried through the world's 1/1024 m grid in steps of a
    // fraction of a step: the palm's rounding changes, the fingers' positions relative to the
    // palm (what the IK aims the fingers along) must not. Coded from the rounded palm, they moved
    // by up to a grid step (about a millimetre, degrees on a finger bone) whenever the palm's
    // rounding did.
    const uint32_t chains[] = {2, 3, 4, 5, 7, 8, 9, 10, 12, 13, 14, 15, 17, 18, 19, 20, 22, 23, 24, 25};
    const RigMessage base = shortOf(fullRig(), true);
    const core::Transform grip = base.rig[core::BindPoint::LeftHand].pose;
    std::array<core::Vec3, core::kHandJointCount> local{};
    for (size_t j = 0; j < core::kHandJointCount; ++j)
        local[j] = glm::conjugate(grip.rotation) * (base.rig.hands[0].joints[j].position - grip.position);
    std::optional<std::array<core::Vec3, core::kHandJointCount>> firstShape;
    float worstChange = 0.0f, worstError = 0.0f;
    for (int step = 0; step < 64; ++step) {
        RigMessage m = base;
        m.compactHands = true;
        const core::Vec3 shift = core::Vec3{0.37f, 0.23f, -0.51f} * (float(step) / 1024.0f / 7.0f);
        core::Transform moved = grip;
        moved.position += shift;
        m.rig.set(core::BindPoint::LeftHand, moved);
        for (size_t j = 0; j < core::kHandJointCount; ++j)
            m.rig.hands[0].joints[j].position = moved.position + moved.rotation * local[j];
        const RigMessage back = decoded(packetOf(m));
        ASSERT_TRUE(back.rig.hands[0].valid);
        const core::Transform& g = back.rig[core::BindPoint::LeftHand].pose;
        std::array<core::Vec3, core::kHandJointCount> shape{};
        for (uint32_t j : chains) {
            shape[j] = glm::conjugate(g.rotation) *
                       (back.rig.hands[0].joints[j].position - back.rig.hands[0].joints[0].position);
            worstError = std::max(
                worstError, glm::length(back.rig.hands[0].joints[j].position - m.rig.hands[0].joints[j].position));
        }
        if (!firstShape) firstShape = shape;
        for (uint32_t j : chains) worstChange = std::max(worstChange, glm::length(shape[j] - (*firstShape)[j]));
    }
    EXPECT_LT(worstChange, 1e-5f) << "the hand's shape changed by " << worstChange * 1000.0f << " mm";
    EXPECT_LT(worstError, 0.0015f);  // still within the compact form's accuracy (the test above)
}
