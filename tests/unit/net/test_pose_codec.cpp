// The Pose frame codec: decoded Poses equal the sender's quantised values bit for bit, full and
// delta, under loss, reordering and late acknowledgements; a missing baseline fails cleanly;
// unchanged Poses cost a bit; nothing allocates per frame; malformed frames fail.

#include "../../support/allocation_counter.hpp"
#include "../../support/pose_compare.hpp"
#include "net_samples.hpp"

#include "posesynth/net/bitstream.hpp"
#include "posesynth/net/pose_codec.hpp"

#include <gtest/gtest.h>

#include <glm/gtc/quaternion.hpp>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <deque>
#include <functional>
#include <random>

using namespace posesynth;
using namespace posesynth::net;
using posesynth::test::angleDegrees;
using posesynth::test::bitIdentical;
using posesynth::test::pointers;
using posesynth::test::writePoseFrameStart;

namespace {

std::vector<core::LayoutPtr> layouts() {
    return {core::humanoidLayout(), core::leftArmLayout()};
}

// Body joints swing, fingers stay at rest, the avatar walks slowly: like tracked motion.
void moveTo(double t, std::vector<core::Pose>& poses) {
    for (size_t p = 0; p < poses.size(); ++p) {
        core::Pose& pose = poses[p];
        const float s = static_cast<float>(t);
        pose.anchorPosition = {0.3f * s, 0.0f, 2.0f - 0.2f * s};
        pose.anchorRotation = glm::angleAxis(0.3f * std::sin(0.5f * s), glm::vec3(0, 1, 0));
        pose.pelvisOffset = {0.0f, -0.05f * (1.0f + std::sin(2.0f * s)), 0.01f * float(p)};
        const auto& layout = *pose.layout;
        for (size_t j = 0; j < pose.joints.size(); ++j) {
            const bool finger = layout.groups()[layout.groupOf(j)].label.find("Finger") != std::string::npos;
            if (finger) continue;
            const float a = 0.6f * std::sin(1.3f * s + 0.7f * float(j));
            pose.joints[j] =
                glm::normalize(glm::angleAxis(a, glm::normalize(glm::vec3(1.0f, 0.3f * float(j % 3), 0.5f))));
        }
    }
}

std::vector<core::Pose> restPoses() {
    std::vector<core::Pose> poses;
    for (const auto& l : layouts()) poses.push_back(core::Pose::rest(l));
    return poses;
}

// What the encoder says every receiver will see for its current tick.
std::vector<core::Pose> expected(const PoseFrameEncoder& enc) {
    std::vector<core::Pose> out = restPoses();
    for (size_t i = 0; i < out.size(); ++i) enc.reconstruct(i, out[i]);
    return out;
}

}  // namespace

TEST(PoseCodec, FullFrameDecodesToTheQuantisedValuesBitForBit) {
    PoseFrameEncoder enc(layouts());
    PoseFrameDecoder dec(layouts());
    std::vector<core::Pose> src = restPoses();
    moveTo(1.7, src);
    EXPECT_EQ(enc.setFrame(10, pointers(src)), 0u);
    std::vector<uint8_t> packet;
    ASSERT_TRUE(enc.encode({5000, 4000}, std::nullopt, packet));

    std::vector<core::Pose> got = restPoses();
    PoseFrameInfo info;
    const core::Status st = dec.decode(packet, info, pointers(got));
    ASSERT_TRUE(st) << st.message();
    EXPECT_EQ(info.tick, 10u);
    EXPECT_FALSE(info.baselineTick);
    EXPECT_EQ(info.times.evalServerNs, 5000);
    EXPECT_EQ(info.times.oldestRigServerNs, 4000);
    EXPECT_EQ(dec.newestTick(), 10u);

    const auto want = expected(enc);
    for (size_t i = 0; i < got.size(); ++i) {
        EXPECT_TRUE(bitIdentical(got[i], want[i])) << "Pose " << i;
        // And within the documented precision of the source.
        for (int k = 0; k < 3; ++k) {
            EXPECT_NEAR(got[i].anchorPosition[k], src[i].anchorPosition[k], 0.001f);
            EXPECT_NEAR(got[i].pelvisOffset[k], src[i].pelvisOffset[k], 0.001f);
        }
        EXPECT_LT(angleDegrees(got[i].anchorRotation, src[i].anchorRotation), 0.1f);
        for (size_t j = 0; j < got[i].joints.size(); ++j)
            EXPECT_LT(angleDegrees(got[i].joints[j], src[i].joints[j]), 0.1f) << "Pose " << i << " joint " << j;
    }
}

TEST(PoseCodec, DeltaFramesUnderLossReorderingAndLateAcksReconstructExactly) {
    PoseFrameEncoder enc(layouts());
    PoseFrameDecoder dec(layouts());
    std::vector<core::Pose> src = restPoses();
    std::vector<core::Pose> got = restPoses();
    std::mt19937 rng(42);
    std::deque<std::optional<uint32_t>> acksInFlight(2);  // acknowledgements arrive 2 ticks late
    struct Sent {
        uint32_t tick;
        std::vector<uint8_t> packet;
        std::vector<core::Pose> want;
    };
    std::optional<Sent> held;  // one packet held back a tick to reorder it
    size_t deltas = 0, fulls = 0, decoded = 0;
    size_t deltaBytes = 0, fullBytes = 0;
    for (uint32_t tick = 100; tick < 400; ++tick) {
        moveTo(tick / 90.0, src);
        enc.setFrame(tick, pointers(src));
        const std::optional<uint32_t> ack = acksInFlight.front();
        acksInFlight.pop_front();
        Sent sent{tick, {}, expected(enc)};
        ASSERT_TRUE(
            enc.encode({int64_t(tick) * 11'111'111, int64_t(tick) * 11'111'111 - 30'000'000}, ack, sent.packet));

        std::vector<Sent> arriving;
        const unsigned roll = rng() % 10;
        if (roll == 0) {
            // lost
        } else if (roll == 1 && !held) {
            held = std::move(sent);
        } else {
            arriving.push_back(std::move(sent));
        }
        if (held && held->tick + 1 < tick) {
            arriving.push_back(std::move(*held));  // after a newer one
            held.reset();
        }
        for (Sent& s : arriving) {
            PoseFrameInfo info;
            const core::Status st = dec.decode(s.packet, info, pointers(got));
            ASSERT_TRUE(st) << "tick " << s.tick << ": " << st.message();
            ASSERT_EQ(info.tick, s.tick);
            ++decoded;
            (info.baselineTick ? deltas : fulls) += 1;
            (info.baselineTick ? deltaBytes : fullBytes) += s.packet.size();
            for (size_t i = 0; i < got.size(); ++i)
                ASSERT_TRUE(bitIdentical(got[i], s.want[i])) << "tick " << s.tick << " Pose " << i;
        }
        acksInFlight.push_back(dec.newestTick());
    }
    EXPECT_GT(decoded, 240u);
    EXPECT_GT(deltas, 200u);
    EXPECT_GE(fulls, 1u);
    std::printf("full frames %zu (mean %zu bytes), delta frames %zu (mean %zu bytes)\n", fulls,
                fulls ? fullBytes / fulls : 0, deltas, deltas ? deltaBytes / deltas : 0);
    EXPECT_LT(deltaBytes / deltas, fullBytes / fulls);
}

TEST(PoseCodec, UnchangedPosesCostOneBitEach) {
    PoseFrameEncoder enc(layouts());
    std::vector<core::Pose> src = restPoses();
    moveTo(0.5, src);
    enc.setFrame(1, pointers(src));
    enc.setFrame(2, pointers(src));
    std::vector<uint8_t> delta;
    ASSERT_TRUE(enc.encode({0, 0}, 1u, delta));
    // header 40 + tick 32 + baseline flag and distance 9 + time 64 + age 14 + count 8 + 2 Pose bits
    EXPECT_EQ(delta.size(), (40u + 32u + 9u + 64u + 14u + 8u + 2u + 7u) / 8u);

    // The rest Pose as a full frame: every part and group unchanged against rest.
    PoseFrameEncoder restEnc(layouts());
    const std::vector<core::Pose> rest = restPoses();
    restEnc.setFrame(1, pointers(rest));
    std::vector<uint8_t> full;
    ASSERT_TRUE(restEnc.encode({0, 0}, std::nullopt, full));
    EXPECT_EQ(full.size(), (40u + 32u + 1u + 64u + 14u + 8u + 2u + 7u) / 8u);
}

TEST(PoseCodec, TheEncoderFallsBackToFullFramesForAcksItDoesNotHold) {
    PoseFrameEncoder enc(layouts(), 8);
    std::vector<core::Pose> src = restPoses();
    for (uint32_t t = 1; t <= 20; ++t) {
        moveTo(t / 90.0, src);
        enc.setFrame(t, pointers(src));
    }
    EXPECT_TRUE(enc.holds(19));
    EXPECT_TRUE(enc.holds(13));
    EXPECT_FALSE(enc.holds(12));  // fell out of the 8-tick ring
    EXPECT_FALSE(enc.holds(20));  // the current tick is no baseline
    EXPECT_FALSE(enc.holds(25));  // from the future

    PoseFrameDecoder dec(layouts(), 8);
    std::vector<core::Pose> got = restPoses();
    for (uint32_t ack : {12u, 25u}) {
        std::vector<uint8_t> packet;
        ASSERT_TRUE(enc.encode({0, 0}, ack, packet));
        PoseFrameInfo info;
        ASSERT_TRUE(dec.decode(packet, info, pointers(got)));
        EXPECT_FALSE(info.baselineTick) << "ack " << ack;
    }
}

TEST(PoseCodec, AFrameWhoseBaselineIsNotHeldFailsAndChangesNothing) {
    PoseFrameEncoder enc(layouts());
    std::vector<core::Pose> src = restPoses();
    moveTo(0.1, src);
    enc.setFrame(3, pointers(src));
    moveTo(0.2, src);
    enc.setFrame(5, pointers(src));
    std::vector<uint8_t> packet;
    ASSERT_TRUE(enc.encode({0, 0}, 3u, packet));

    PoseFrameDecoder dec(layouts());  // never saw tick 3
    std::vector<core::Pose> got = restPoses();
    const std::vector<core::Pose> before = got;
    PoseFrameInfo info;
    EXPECT_EQ(dec.decode(packet, info, pointers(got)).message(), "pose frame 5: baseline tick 3 is not held");
    for (size_t i = 0; i < got.size(); ++i) EXPECT_TRUE(bitIdentical(got[i], before[i]));
    EXPECT_FALSE(dec.newestTick());
}

TEST(PoseCodec, OutOfRangeValuesAreClampedAndCounted) {
    PoseFrameEncoder enc(layouts());
    std::vector<core::Pose> src = restPoses();
    src[0].anchorPosition = {50.0f, 0.0f, 0.0f};
    src[0].pelvisOffset = {0.0f, NAN, 0.0f};
    src[1].joints[2] = core::Quat(0, 0, 0, 0);
    EXPECT_EQ(enc.setFrame(1, pointers(src)), 3u);
    core::Pose back = core::Pose::rest(core::humanoidLayout());
    enc.reconstruct(0, back);
    EXPECT_NEAR(back.anchorPosition.x, 32.0f, 0.002f);
    EXPECT_EQ(back.pelvisOffset.y, 0.0f);
}

TEST(PoseCodec, NothingAllocatesPerFrame) {
    PoseFrameEncoder enc(layouts());
    PoseFrameDecoder dec(layouts());
    std::vector<core::Pose> src = restPoses();
    std::vector<core::Pose> got = restPoses();
    const auto srcPtr = pointers(src);
    const auto gotPtr = pointers(got);
    std::vector<uint8_t> packet;
    packet.reserve(4096);
    PoseFrameInfo info;
    test::AllocationCounter counter;
    for (uint32_t t = 1; t < 50; ++t) {
        moveTo(t / 90.0, src);
        enc.setFrame(t, srcPtr);
        packet.clear();
        enc.encode({0, 0}, dec.newestTick(), packet);
        ASSERT_TRUE(dec.decode(packet, info, gotPtr).isOk());
        enc.reconstruct(0, src[0]);
    }
    EXPECT_EQ(counter.stop(), 0u);
}

TEST(PoseCodec, MalformedFramesFailCleanly) {
    PoseFrameEncoder enc(layouts());
    std::vector<core::Pose> src = restPoses();
    moveTo(0.3, src);
    enc.setFrame(7, pointers(src));
    moveTo(0.35, src);
    enc.setFrame(8, pointers(src));
    std::vector<uint8_t> full, delta;
    ASSERT_TRUE(enc.encode({0, 0}, std::nullopt, full));
    ASSERT_TRUE(enc.encode({0, 0}, 7u, delta));

    std::vector<core::Pose> got = restPoses();
    for (const auto* packet : {&full, &delta}) {
        for (size_t n = 0; n < packet->size(); ++n) {
            PoseFrameDecoder dec(layouts());
            PoseFrameInfo info;
            if (packet == &delta) {  // give it the baseline
                std::vector<uint8_t> base;
                PoseFrameEncoder e7(layouts());
                moveTo(0.3, src);
                e7.setFrame(7, pointers(src));
                e7.encode({0, 0}, std::nullopt, base);
                ASSERT_TRUE(dec.decode(base, info, pointers(got)));
            }
            ASSERT_FALSE(dec.decode(std::span(*packet).first(n), info, pointers(got))) << n << " bytes";
        }
        auto longer = *packet;
        longer.push_back(0);
        PoseFrameDecoder dec(layouts());
        PoseFrameInfo info;
        if (packet == &full) {
            EXPECT_NE(dec.decode(longer, info, pointers(got)).message().find("trailing byte"), std::string::npos);
        }
    }

    // Another receiver's Pose list.
    PoseFrameDecoder one({core::humanoidLayout()});
    std::vector<core::Pose> single{core::Pose::rest(core::humanoidLayout())};
    PoseFrameInfo info;
    EXPECT_EQ(one.decode(full, info, pointers(single)).message(),
              "pose frame message: tick 8: 2 Poses, this receiver expects 1");

    // A full frame whose anchor rotation component lands outside the grid.
    auto bad = [&](int32_t difference) {
        std::vector<uint8_t> out;
        BitWriter w(out);
        writePoseFrameStart(w, 9, std::nullopt, 1);  // full, one Pose
        w.boolean(true);                             // changed
        w.boolean(false);                            // anchor position
        w.boolean(true);                             // anchor rotation
        w.boolean(false);                            // same largest component
        w.bits(7, 3);                                // full-width difference
        w.signedBits(difference, 12);
        w.bits(0, 2 * 4);  // two zero differences ('0' + 3 bits each)
        w.boolean(false);  // pelvis
        for (size_t g = 0; g < core::humanoidLayout()->groupCount(); ++g) w.boolean(false);
        return out;
    };
    EXPECT_TRUE(one.decode(bad(1000), info, pointers(single)))
        << one.decode(bad(1000), info, pointers(single)).message();
    EXPECT_EQ(one.decode(bad(1500), info, pointers(single)).message(),
              "pose frame message: anchor rotation: rotation component 1500 outside [-1023, 1023]");
}

TEST(PoseCodec, ResetStartsASessionAfresh) {
    // A server restart: ticks start again at 0. Without reset the client's old ticks would hide the
    // new ones (they stay newest, and their ring slots would not take the new frames).
    PoseFrameEncoder enc(layouts());
    PoseFrameDecoder dec(layouts());
    std::vector<core::Pose> src = restPoses();
    std::vector<core::Pose> got = restPoses();
    std::vector<uint8_t> packet;
    PoseFrameInfo info;
    for (uint32_t t = 5000; t < 5010; ++t) {
        moveTo(t / 90.0, src);
        enc.setFrame(t, pointers(src));
        packet.clear();
        enc.encode({0, 0}, dec.newestTick(), packet);
        ASSERT_TRUE(dec.decode(packet, info, pointers(got)));
    }
    PoseFrameEncoder fresh(layouts());  // the restarted server
    dec.reset();
    EXPECT_FALSE(dec.newestTick());
    for (uint32_t t = 0; t < 5; ++t) {
        moveTo(t / 90.0, src);
        fresh.setFrame(t, pointers(src));
        packet.clear();
        fresh.encode({0, 0}, dec.newestTick(), packet);
        ASSERT_TRUE(dec.decode(packet, info, pointers(got)));
        EXPECT_EQ(dec.newestTick(), t);
        EXPECT_EQ(info.baselineTick.has_value(), t > 0);  // deltas again from the second tick
        const auto want = expected(fresh);
        for (size_t i = 0; i < got.size(); ++i) EXPECT_TRUE(bitIdentical(got[i], want[i]));
    }
    enc.reset();
    EXPECT_FALSE(enc.tick());
    EXPECT_FALSE(enc.holds(5009));
}

namespace {

// A Pose whose joints sit exactly on the quantisation grid, so a test can set their integers.
core::Quat onGrid(QuantRotation q) {
    return dequantiseRotation(q);
}

// The humanoid's Spine joints (its first group) at the given integers; everything else at rest.
core::Pose spinePose(const std::array<QuantRotation, 4>& spine) {
    core::Pose p = core::Pose::rest(core::humanoidLayout());
    for (size_t j = 0; j < 4; ++j) p.joints[j] = onGrid(spine[j]);
    return p;
}

QuantRotation rot(uint8_t largest, int16_t a, int16_t b, int16_t c) {
    QuantRotation q;
    q.largest = largest;
    q.c[0] = a;
    q.c[1] = b;
    q.c[2] = c;
    return q;
}

struct DeltaCase {
    std::vector<uint8_t> packet;
    core::Status decoded;
    bool exact = false;
};

// Sets tick 1 to `from`, tick 2 to `to`, codes tick 2 against tick 1 and decodes it.
DeltaCase deltaOf(const core::Pose& from, const core::Pose& to) {
    const std::vector<core::LayoutPtr> one{core::humanoidLayout()};
    PoseFrameEncoder enc(one);
    PoseFrameDecoder dec(one);
    core::Pose got = core::Pose::rest(one[0]), want = core::Pose::rest(one[0]);
    core::Pose* gotPtr = &got;
    const core::Pose* fromPtr = &from;
    const core::Pose* toPtr = &to;
    DeltaCase out;
    std::vector<uint8_t> first;
    PoseFrameInfo info;
    enc.setFrame(1, std::span(&fromPtr, 1));
    EXPECT_TRUE(enc.encode({0, 0}, std::nullopt, first));
    EXPECT_TRUE(dec.decode(first, info, std::span(&gotPtr, 1)));
    enc.setFrame(2, std::span(&toPtr, 1));
    EXPECT_TRUE(enc.encode({0, 0}, 1u, out.packet));
    enc.reconstruct(0, want);
    out.decoded = dec.decode(out.packet, info, std::span(&gotPtr, 1));
    out.exact = out.decoded.isOk() && info.baselineTick == 1u && bitIdentical(got, want);
    return out;
}

// The frame's fields before the Poses: header 40, tick 32, baseline 1 + 8, time 64, age 2 + 12,
// count 8.
constexpr size_t kDeltaFrameBits = 40 + 32 + 9 + 64 + 14 + 8;
// One changed humanoid Pose whose only changes are joints: changed, anchor position, anchor
// rotation, pelvis offset, the dropped-component bit, the 8 group bits.
constexpr size_t kJointsOnlyPoseBits = 4 + 1 + 8;

size_t bytesFor(size_t bits) {
    return (bits + 7) / 8;
}

}  // namespace

TEST(PoseCodec, TheJointCodeIsTheDocumentedOne) {
    const std::array<QuantRotation, 4> base{rot(0, 100, -200, 300), rot(0, 10, 20, 30), rot(0, -5, 0, 7),
                                            rot(0, 0, 0, 400)};
    for (const QuantRotation& q : base) ASSERT_EQ(quantiseRotation(onGrid(q)), q) << "not on the grid";
    const core::Pose from = spinePose(base);

    // Every Spine joint changes one component by one step: cheapest is the Rice code of
    // parameter 3, masked ('1' + '00' + '1' + the usual mask 001), 1 bit "every joint changed", no
    // joint bits, and per joint '0' (the usual mask) and the difference as '0' + 3 bits (the table
    // would cost '10' + 5 bits and '0' '0' for the unchanged components).
    std::array<QuantRotation, 4> all = base;
    for (QuantRotation& q : all) q.c[0] = static_cast<int16_t>(q.c[0] + 1);
    DeltaCase d = deltaOf(from, spinePose(all));
    ASSERT_TRUE(d.exact) << d.decoded.message();
    EXPECT_EQ(d.packet.size(), bytesFor(kDeltaFrameBits + kJointsOnlyPoseBits + 7 + 1 + 4 * (1 + 1 + 3)));

    // Two of the four: the table ('0'; the Rice codes cost as much or more), "every joint
    // changed" is 0, four joint bits follow.
    std::array<QuantRotation, 4> two = base;
    two[1].c[2] = static_cast<int16_t>(two[1].c[2] - 16);  // '110' + 6 bits
    two[3].c[1] = static_cast<int16_t>(two[3].c[1] + 15);  // '10' + 5 bits
    d = deltaOf(from, spinePose(two));
    ASSERT_TRUE(d.exact) << d.decoded.message();
    EXPECT_EQ(d.packet.size(), bytesFor(kDeltaFrameBits + kJointsOnlyPoseBits + 1 + 1 + 4 + (1 + 1 + 9) + (1 + 7 + 1)));

    // Each class at its edges, and the full width: 7 and 8 bits, then '11111' + 12 bits.
    std::array<QuantRotation, 4> wide = base;
    wide[0] = rot(0, int16_t(100 + 63), int16_t(-200 - 64), int16_t(300 + 127));  // 1110+7, 1110+7, 11110+8
    wide[1] = rot(0, int16_t(10 - 128), int16_t(20 + 128), 30);                   // 11110+8, 11111+12, 0
    wide[2] = rot(0, int16_t(-5 + 600), int16_t(-400), 7);                        // 11111+12 twice, 0
    wide[3] = rot(0, 0, 0, int16_t(400 - 700));                                   // 0, 0, 11111+12
    for (const QuantRotation& q : wide) ASSERT_EQ(quantiseRotation(onGrid(q)), q) << "not on the grid";
    d = deltaOf(from, spinePose(wide));
    ASSERT_TRUE(d.exact) << d.decoded.message();
    const size_t wideBits = (11 + 11 + 13) + (13 + 17 + 1) + (17 + 17 + 1) + (1 + 1 + 17);
    EXPECT_EQ(d.packet.size(), bytesFor(kDeltaFrameBits + kJointsOnlyPoseBits + 1 + 1 + wideBits));  // '0': the table
}

TEST(PoseCodec, AJointWhoseDroppedComponentChangesIsSentWhole) {
    const std::array<QuantRotation, 4> base{rot(0, 100, -200, 300), rot(0, 10, 20, 30), rot(0, -5, 0, 7),
                                            rot(0, 0, 0, 400)};
    const core::Pose from = spinePose(base);
    std::array<QuantRotation, 4> to = base;
    to[2] = rot(1, 700, -30, 40);  // x is now the largest: the rotation goes whole (35 bits)
    to[0].c[0] = 101;              // and another joint changes a little
    for (const QuantRotation& q : to) ASSERT_EQ(quantiseRotation(onGrid(q)), q) << "not on the grid";
    const DeltaCase d = deltaOf(from, spinePose(to));
    ASSERT_TRUE(d.exact) << d.decoded.message();
    // The dropped-component bit is set, so each changed joint says whether its own changed.
    EXPECT_EQ(d.packet.size(),
              bytesFor(kDeltaFrameBits + kJointsOnlyPoseBits + 1 + 1 + 4 + (1 + 7 + 1 + 1) + (1 + kRotationBits)));

    // Through the dropped component and back, in a ring of three ticks and with lost frames:
    // whatever baseline the receiver acknowledged, the Poses come out bit for bit.
    const std::vector<core::LayoutPtr> one{core::humanoidLayout()};
    PoseFrameEncoder enc(one, 3);
    PoseFrameDecoder dec(one, 3);
    core::Pose got = core::Pose::rest(one[0]), want = core::Pose::rest(one[0]);
    core::Pose* gotPtr = &got;
    std::optional<uint32_t> ack;
    for (uint32_t t = 0; t < 40; ++t) {
        std::array<QuantRotation, 4> q = base;
        q[t % 4] = t % 3 == 0 ? rot(uint8_t(1 + t % 3), int16_t(600 - int(t)), 5, -9) : base[t % 4];
        q[(t + 1) % 4].c[1] = static_cast<int16_t>(q[(t + 1) % 4].c[1] + int(t));
        const core::Pose pose = spinePose(q);
        const core::Pose* ptr = &pose;
        enc.setFrame(t, std::span(&ptr, 1));
        enc.reconstruct(0, want);
        std::vector<uint8_t> packet;
        ASSERT_TRUE(enc.encode({0, 0}, ack, packet));
        if (t % 5 == 3) continue;  // lost
        PoseFrameInfo info;
        const core::Status st = dec.decode(packet, info, std::span(&gotPtr, 1));
        ASSERT_TRUE(st) << "tick " << t << ": " << st.message();
        ASSERT_TRUE(bitIdentical(got, want)) << "tick " << t;
        ack = dec.newestTick();
    }
}

TEST(PoseCodec, MalformedJointCodesFailWithTheirField) {
    // A delta frame against tick 1 (rest) of one humanoid Pose whose Spine joints follow `joints`.
    const std::vector<core::LayoutPtr> one{core::humanoidLayout()};
    auto frame = [&](bool largestBits, const std::function<void(BitWriter&)>& joints) {
        std::vector<uint8_t> out;
        BitWriter w(out);
        writePoseFrameStart(w, 2, 1, 1);  // tick 2 against tick 1, one Pose
        w.boolean(true);                  // changed
        w.bits(0, 3);                     // anchor position, anchor rotation, pelvis offset
        w.boolean(largestBits);
        w.boolean(true);   // Spine changed
        w.boolean(false);  // its table code
        w.boolean(true);   // every joint
        joints(w);
        return out;
    };
    auto decodeAfterRest = [&](const std::vector<uint8_t>& packet) {
        PoseFrameEncoder enc(one);
        PoseFrameDecoder dec(one);
        const core::Pose rest = core::Pose::rest(one[0]);
        const core::Pose* restPtr = &rest;
        enc.setFrame(1, std::span(&restPtr, 1));
        std::vector<uint8_t> first;
        enc.encode({0, 0}, std::nullopt, first);
        core::Pose got = core::Pose::rest(one[0]);
        core::Pose* gotPtr = &got;
        PoseFrameInfo info;
        EXPECT_TRUE(dec.decode(first, info, std::span(&gotPtr, 1)));
        const core::Pose before = got;
        const core::Status st = dec.decode(packet, info, std::span(&gotPtr, 1));
        if (!st) {
            EXPECT_TRUE(bitIdentical(got, before)) << "a failed frame changed the output";
        }
        return st;
    };
    auto otherGroups = [](BitWriter& w) {
        for (size_t g = 1; g < core::humanoidLayout()->groupCount(); ++g) w.boolean(false);
    };
    // Four joints, each '0' '0' '0' except the first component of the first: '11111' + 12 bits.
    auto fullWidth = [&](int32_t difference) {
        return frame(false, [&](BitWriter& w) {
            w.bits(31, 5);
            w.signedBits(difference, 12);
            w.bits(0, 2 + 3 * 3);
            otherGroups(w);
        });
    };
    EXPECT_TRUE(decodeAfterRest(fullWidth(1023))) << decodeAfterRest(fullWidth(1023)).message();
    EXPECT_EQ(decodeAfterRest(fullWidth(1500)).message(),
              "pose frame message: joint rotation: rotation component 1500 outside [-1023, 1023]");
    EXPECT_EQ(decodeAfterRest(fullWidth(-1024)).message(),
              "pose frame message: joint rotation: rotation component -1024 outside [-1023, 1023]");

    // With the dropped-component bit: a whole rotation whose component is off the grid.
    const auto whole = frame(true, [&](BitWriter& w) {
        w.boolean(true);  // this joint's dropped component changed
        w.bits(2, 2);
        w.signedBits(-1024, 11);
        w.bits(0, 22);
        for (int j = 1; j < 4; ++j) w.bits(0, 1 + 3);  // unchanged dropped component, '0' x 3
        otherGroups(w);
    });
    EXPECT_EQ(decodeAfterRest(whole).message(), "pose frame message: joint rotation: rotation component -1024 < -1023");

    // Cut inside a class prefix and inside a difference: truncated, naming the field.
    const auto cut = frame(false, [&](BitWriter& w) { w.bits(15, 4); });
    for (size_t n : {cut.size(), cut.size() - 1}) {
        const std::string message = decodeAfterRest(std::vector<uint8_t>(cut.begin(), cut.begin() + long(n))).message();
        EXPECT_NE(message.find("truncated"), std::string::npos) << message;
    }
    const std::string cutMessage = decodeAfterRest(cut).message();
    EXPECT_NE(cutMessage.find("joint rotation"), std::string::npos) << cutMessage;
}
