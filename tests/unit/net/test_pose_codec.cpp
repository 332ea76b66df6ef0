// The Pose frame codec: decoded Poses equal the sender's quantised values bit for bit, full and
// delta, under loss, reordering and late acknowledgements; a missing baseline fails cleanly;
// unchanged Poses cost a bit; nothing allocates per frame; malformed frames fail.

#include "../../support/allocation_counter.hpp"

#include "posesynth/net/bitstream.hpp"
#include "posesynth/net/pose_codec.hpp"

#include <gtest/gtest.h>

#include <glm/gtc/quaternion.hpp>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <deque>
#include <random>

using namespace posesynth;
using namespace posesynth::net;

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

std::vector<const core::Pose*> pointers(const std::vector<core::Pose>& poses) {
    std::vector<const core::Pose*> out;
    for (const auto& p : poses) out.push_back(&p);
    return out;
}

std::vector<core::Pose*> pointers(std::vector<core::Pose>& poses) {
    std::vector<core::Pose*> out;
    for (auto& p : poses) out.push_back(&p);
    return out;
}

bool bitIdentical(const core::Pose& a, const core::Pose& b) {
    auto same = [](const auto& x, const auto& y) { return std::memcmp(&x, &y, sizeof x) == 0; };
    if (!same(a.anchorPosition, b.anchorPosition) || !same(a.anchorRotation, b.anchorRotation) ||
        !same(a.pelvisOffset, b.pelvisOffset) || a.joints.size() != b.joints.size())
        return false;
    for (size_t j = 0; j < a.joints.size(); ++j)
        if (!same(a.joints[j], b.joints[j])) return false;
    return true;
}

float angleDegrees(const core::Quat& a, const core::Quat& b) {
    const float d = std::fabs(a.w * b.w + a.x * b.x + a.y * b.y + a.z * b.z);
    return 2.0f * std::acos(std::min(1.0f, d)) * 57.29578f;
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
        w.bits('P', 8);
        w.bits('S', 8);
        w.bits(kProtocolVersion, 16);
        w.bits(static_cast<uint8_t>(MessageType::PoseFrame), 8);
        w.bits(9, 32);     // tick
        w.boolean(false);  // full
        w.bits(0, 64);     // time
        w.bits(0, 2);      // age class 0
        w.bits(0, 12);
        w.bits(1, 8);      // one Pose
        w.boolean(true);   // changed
        w.boolean(false);  // anchor position
        w.boolean(true);   // anchor rotation
        w.boolean(false);  // same largest component
        w.bits(7, 3);      // full-width difference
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
