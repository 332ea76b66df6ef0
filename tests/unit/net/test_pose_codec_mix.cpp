// The Pose frame codec's version-3 paths: a Pose that blends earlier Poses of its frame (a mixer's
// output) coded against their weighted moves, and the per-group choice of the joint code (the
// table or a Rice code). Decoded Poses equal the encoder's reconstruction bit for bit under loss,
// reordering, late acknowledgements and baselines that switch to full frames; the mix makes a
// blended Pose cheap; the Rice code is the documented one; bad mix headers fail with their field;
// nothing allocates per frame.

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
#include <utility>

using namespace posesynth;
using namespace posesynth::net;
using posesynth::test::angleDegrees;
using posesynth::test::bitIdentical;
using posesynth::test::pointers;
using posesynth::test::writePoseFrameStart;

namespace {

// Two tracked users, their 70/30 blend, an arm of another shape, and a humanoid of its own
// motion (a same-shape Pose that no mix predicts well).
std::vector<core::LayoutPtr> mixLayouts() {
    return {core::humanoidLayout(), core::humanoidLayout(), core::humanoidLayout(), core::leftArmLayout(),
            core::humanoidLayout()};
}

std::vector<core::Pose> restOf(const std::vector<core::LayoutPtr>& layouts) {
    std::vector<core::Pose> poses;
    for (const auto& l : layouts) poses.push_back(core::Pose::rest(l));
    return poses;
}

// One user's tracked humanoid at time t: every joint swings, fingers flex, with tick-to-tick
// noise from `rng` (what the IK does with quantised hand joints).
void userPose(double t, float phase, std::mt19937& rng, core::Pose& pose) {
    std::uniform_real_distribution<float> noise(-0.01f, 0.01f);
    const float s = static_cast<float>(t);
    pose.anchorPosition = {0.3f * s + phase, 0.0f, 2.0f - 0.2f * s};
    pose.anchorRotation = glm::angleAxis(0.3f * std::sin(0.5f * s + phase), glm::vec3(0, 1, 0));
    pose.pelvisOffset = {0.0f, -0.05f * (1.0f + std::sin(2.0f * s + phase)), 0.01f};
    for (size_t j = 0; j < pose.joints.size(); ++j) {
        const float a = 0.6f * std::sin((1.3f + 0.1f * float(j % 5)) * s + 0.7f * float(j) + phase) + noise(rng);
        const glm::vec3 axis = glm::normalize(glm::vec3(0.2f * float(j % 3), 1.0f, 0.5f + noise(rng)));
        pose.joints[j] = glm::angleAxis(a, axis);
    }
}

// A mixer's output: each value slerped/lerped 30 % of the way from a to b.
void blend(const core::Pose& a, const core::Pose& b, core::Pose& out) {
    out.anchorPosition = glm::mix(a.anchorPosition, b.anchorPosition, 0.3f);
    out.anchorRotation = glm::slerp(a.anchorRotation, b.anchorRotation, 0.3f);
    out.pelvisOffset = glm::mix(a.pelvisOffset, b.pelvisOffset, 0.3f);
    for (size_t j = 0; j < out.joints.size(); ++j) out.joints[j] = glm::slerp(a.joints[j], b.joints[j], 0.3f);
}

void moveAll(double t, std::mt19937& rng, std::vector<core::Pose>& poses) {
    userPose(t, 0.0f, rng, poses[0]);
    userPose(t, 1.9f, rng, poses[1]);
    blend(poses[0], poses[1], poses[2]);
    for (size_t j = 0; j < poses[3].joints.size(); ++j) poses[3].joints[j] = poses[0].joints[j];
    userPose(1.7 * t, 4.2f, rng, poses[4]);
}

std::vector<core::Pose> expected(const PoseFrameEncoder& enc) {
    std::vector<core::LayoutPtr> layouts(enc.layouts().begin(), enc.layouts().end());
    std::vector<core::Pose> out = restOf(layouts);
    for (size_t i = 0; i < out.size(); ++i) enc.reconstruct(i, out[i]);
    return out;
}

}  // namespace

TEST(PoseCodecMix, MixedFramesUnderLossReorderingAndSwitchingBaselinesReconstructExactly) {
    const auto layouts = mixLayouts();
    PoseFrameEncoder enc(layouts, 16);
    PoseFrameDecoder dec(layouts, 16);
    std::vector<core::Pose> src = restOf(layouts), got = restOf(layouts);
    std::mt19937 rng(7);
    std::deque<std::optional<uint32_t>> acksInFlight(3);
    struct Sent {
        uint32_t tick;
        std::vector<uint8_t> packet;
        std::vector<core::Pose> want;
    };
    std::optional<Sent> held;
    size_t decoded = 0, deltas = 0, fulls = 0;
    for (uint32_t tick = 1; tick < 500; ++tick) {
        moveAll(tick / 90.0, rng, src);
        enc.setFrame(tick, pointers(std::as_const(src)));
        std::optional<uint32_t> ack = acksInFlight.front();
        acksInFlight.pop_front();
        const unsigned ackRoll = rng() % 20;
        if (ackRoll == 0) ack = tick - 20;        // older than the ring: a full frame
        if (ackRoll == 1 && ack) ack = *ack - 3;  // an older acknowledgement arrives late
        if (ackRoll == 2) ack.reset();            // none yet (a rejoin): a full frame
        Sent sent{tick, {}, expected(enc)};
        ASSERT_TRUE(enc.encode({int64_t(tick), int64_t(tick)}, ack, sent.packet));

        std::vector<Sent> arriving;
        const unsigned roll = rng() % 10;
        if (roll < 2) {
            // lost
        } else if (roll == 2 && !held) {
            held = std::move(sent);
        } else {
            arriving.push_back(std::move(sent));
        }
        if (held && held->tick + 2 < tick) {
            arriving.push_back(std::move(*held));  // after newer ones
            held.reset();
        }
        std::optional<uint32_t> lastDecoded;
        for (Sent& s : arriving) {
            PoseFrameInfo info;
            const core::Status st = dec.decode(s.packet, info, pointers(got));
            if (!st) {
                // Only a reordered frame whose baseline the receiver never decoded may fail.
                ASSERT_NE(st.message().find("is not held"), std::string::npos) << st.message();
                continue;
            }
            ++decoded;
            lastDecoded = s.tick;
            (info.baselineTick ? deltas : fulls) += 1;
            for (size_t i = 0; i < got.size(); ++i)
                ASSERT_TRUE(bitIdentical(got[i], s.want[i])) << "tick " << s.tick << " Pose " << i;
        }
        // The quantisation promise holds for every Pose, the blended one included.
        if (lastDecoded == tick) {
            for (size_t i = 0; i < got.size(); ++i) {
                for (size_t j = 0; j < got[i].joints.size(); ++j) {
                    ASSERT_LT(angleDegrees(got[i].joints[j], src[i].joints[j]), 0.1f) << "Pose " << i << " joint " << j;
                }
            }
        }
        acksInFlight.push_back(dec.newestTick());
    }
    EXPECT_GT(decoded, 300u);
    EXPECT_GT(deltas, 250u);
    EXPECT_GT(fulls, 10u);
}

TEST(PoseCodecMix, RandomPosesAndRandomBaselinesReconstructExactly) {
    // Every value random from tick to tick in some way: joints kept, nudged by a few steps, moved
    // far, or turned anywhere (their dropped component changes); parts jumping; the blend of
    // two of them; acknowledgements of any tick the receiver decoded, or none.
    const auto layouts = mixLayouts();
    PoseFrameEncoder enc(layouts, 12);
    PoseFrameDecoder dec(layouts, 12);
    std::vector<core::Pose> src = restOf(layouts), got = restOf(layouts);
    std::mt19937 rng(11);
    std::uniform_real_distribution<float> unit(-1.0f, 1.0f);
    auto randomRotation = [&] {
        return glm::normalize(core::Quat(unit(rng), unit(rng), unit(rng), unit(rng)) + core::Quat(1e-3f, 0, 0, 0));
    };
    auto change = [&](core::Quat& q) {
        switch (rng() % 5) {
            case 0:
                break;
            case 1:
                q = glm::normalize(q * glm::angleAxis(0.002f * unit(rng), glm::vec3(unit(rng), unit(rng), 1.0f)));
                break;
            case 2:
                q = glm::normalize(q * glm::angleAxis(0.3f * unit(rng), glm::vec3(1.0f, unit(rng), unit(rng))));
                break;
            case 3:
                q = randomRotation();
                break;
            default:
                q = core::kIdentityQuat;  // at rest
        }
    };
    std::vector<uint32_t> decodedTicks;
    size_t decoded = 0;
    for (uint32_t tick = 1; tick < 400; ++tick) {
        for (size_t i : {0u, 1u, 3u, 4u}) {
            core::Pose& p = src[i];
            if (rng() % 4 == 0) p.anchorPosition = {10.0f * unit(rng), unit(rng), 10.0f * unit(rng)};
            if (rng() % 4 == 0) p.anchorRotation = randomRotation();
            if (rng() % 4 == 0) p.pelvisOffset = {0.1f * unit(rng), unit(rng), 0.1f * unit(rng)};
            for (core::Quat& q : p.joints) change(q);
        }
        blend(src[0], src[1], src[2]);
        enc.setFrame(tick, pointers(std::as_const(src)));
        std::optional<uint32_t> ack;
        if (!decodedTicks.empty() && rng() % 8 != 0) ack = decodedTicks[rng() % decodedTicks.size()];
        const std::vector<core::Pose> want = expected(enc);
        std::vector<uint8_t> packet;
        ASSERT_TRUE(enc.encode({0, 0}, ack, packet));
        if (rng() % 5 == 0) continue;  // lost
        PoseFrameInfo info;
        const core::Status st = dec.decode(packet, info, pointers(got));
        ASSERT_TRUE(st) << "tick " << tick << ": " << st.message();
        ++decoded;
        for (size_t i = 0; i < got.size(); ++i)
            ASSERT_TRUE(bitIdentical(got[i], want[i])) << "tick " << tick << " Pose " << i;
        decodedTicks.push_back(tick);
        if (decodedTicks.size() > 8) decodedTicks.erase(decodedTicks.begin());  // held by both rings
    }
    EXPECT_GT(decoded, 280u);
}

TEST(PoseCodecMix, ABlendedPoseCostsAFractionOfItsSizeAlone) {
    // The same ticks in one frame of [A, B, blend] and in frames of [A, B] and [blend]: the
    // blend's share of the first is its moves' rounding only.
    const std::vector<core::LayoutPtr> three{core::humanoidLayout(), core::humanoidLayout(), core::humanoidLayout()};
    const std::vector<core::LayoutPtr> two{three[0], three[1]};
    const std::vector<core::LayoutPtr> one{three[2]};
    PoseFrameEncoder encThree(three), encTwo(two), encOne(one);
    std::vector<core::Pose> src = restOf(three);
    std::mt19937 rng(3);
    size_t bytesThree = 0, bytesTwo = 0, bytesOne = 0, fullThree = 0, fullTwo = 0, fullOne = 0;
    for (uint32_t tick = 1; tick < 200; ++tick) {
        userPose(tick / 90.0, 0.0f, rng, src[0]);
        userPose(tick / 90.0, 1.9f, rng, src[1]);
        blend(src[0], src[1], src[2]);
        const core::Pose* p[3] = {&src[0], &src[1], &src[2]};
        encThree.setFrame(tick, std::span(p, 3));
        encTwo.setFrame(tick, std::span(p, 2));
        encOne.setFrame(tick, std::span(p + 2, 1));
        const std::optional<uint32_t> ack = tick > 2 ? std::optional<uint32_t>(tick - 2) : std::nullopt;
        std::vector<uint8_t> a, b, c;
        ASSERT_TRUE(encThree.encode({0, 0}, ack, a));
        ASSERT_TRUE(encTwo.encode({0, 0}, ack, b));
        ASSERT_TRUE(encOne.encode({0, 0}, ack, c));
        bytesThree += a.size();
        bytesTwo += b.size();
        bytesOne += c.size() - 21;  // the frame's fields, 167 bits, counted once
        a.clear(), b.clear(), c.clear();
        ASSERT_TRUE(encThree.encode({0, 0}, std::nullopt, a));  // full frames: against the rest Pose
        ASSERT_TRUE(encTwo.encode({0, 0}, std::nullopt, b));
        ASSERT_TRUE(encOne.encode({0, 0}, std::nullopt, c));
        fullThree += a.size();
        fullTwo += b.size();
        fullOne += c.size() - 21;
    }
    std::printf("blend: %zu B in [A, B, blend] - [A, B] vs %zu B alone; full frames %zu vs %zu\n",
                bytesThree - bytesTwo, bytesOne, fullThree - fullTwo, fullOne);
    EXPECT_LT(double(bytesThree - bytesTwo), 0.5 * double(bytesOne))
        << bytesThree << " " << bytesTwo << " " << bytesOne;
    EXPECT_LT(double(fullThree - fullTwo), 0.5 * double(fullOne)) << fullThree << " " << fullTwo << " " << fullOne;
}

TEST(PoseCodecMix, NothingAllocatesPerMixedFrame) {
    const auto layouts = mixLayouts();
    PoseFrameEncoder enc(layouts);
    PoseFrameDecoder dec(layouts);
    std::vector<core::Pose> src = restOf(layouts), got = restOf(layouts);
    const auto srcPtr = pointers(std::as_const(src));
    const auto gotPtr = pointers(got);
    std::mt19937 rng(5);
    std::vector<uint8_t> packet;
    packet.reserve(8192);
    PoseFrameInfo info;
    moveAll(0.0, rng, src);  // glm allocates nothing; the first frame as every later one
    test::AllocationCounter counter;
    for (uint32_t t = 1; t < 60; ++t) {
        moveAll(t / 90.0, rng, src);
        enc.setFrame(t, srcPtr);
        packet.clear();
        enc.encode({0, 0}, t % 7 == 0 ? std::nullopt : dec.newestTick(), packet);
        ASSERT_TRUE(dec.decode(packet, info, gotPtr).isOk());
    }
    EXPECT_EQ(counter.stop(), 0u);
}

namespace {

// A frame's fields before the Poses: header 40, tick 32, baseline 1 + 8, time 64, age 2 + 12,
// count 8. One changed humanoid Pose whose only changes are joints: changed, anchor position,
// anchor rotation, pelvis offset, the dropped-component bit, the 8 group bits.
constexpr size_t kDeltaFrameBits = 40 + 32 + 9 + 64 + 14 + 8;
constexpr size_t kJointsOnlyPoseBits = 4 + 1 + 8;

QuantRotation rot(int16_t a, int16_t b, int16_t c) {
    QuantRotation q;
    q.c[0] = a;
    q.c[1] = b;
    q.c[2] = c;
    return q;
}

// Codes `to` against `from` (humanoid Poses on the grid) and decodes it: the packet's size.
size_t deltaBytes(const core::Pose& a, const core::Pose& b) {
    const std::vector<core::LayoutPtr> one{core::humanoidLayout()};
    PoseFrameEncoder enc(one);
    PoseFrameDecoder dec(one);
    core::Pose got = core::Pose::rest(one[0]), want = core::Pose::rest(one[0]);
    core::Pose* gotPtr = &got;
    const core::Pose* aPtr = &a;
    const core::Pose* bPtr = &b;
    PoseFrameInfo info;
    std::vector<uint8_t> first, packet;
    enc.setFrame(1, std::span(&aPtr, 1));
    EXPECT_TRUE(enc.encode({0, 0}, std::nullopt, first));
    EXPECT_TRUE(dec.decode(first, info, std::span(&gotPtr, 1)));
    enc.setFrame(2, std::span(&bPtr, 1));
    EXPECT_TRUE(enc.encode({0, 0}, 1u, packet));
    enc.reconstruct(0, want);
    const core::Status st = dec.decode(packet, info, std::span(&gotPtr, 1));
    EXPECT_TRUE(st) << st.message();
    EXPECT_TRUE(info.baselineTick == 1u);
    EXPECT_TRUE(bitIdentical(got, want));
    return packet.size();
}

core::Pose onGrid(const std::vector<std::pair<size_t, QuantRotation>>& joints) {
    core::Pose p = core::Pose::rest(core::humanoidLayout());
    for (const auto& [j, q] : joints) {
        p.joints[j] = dequantiseRotation(q);
        EXPECT_EQ(quantiseRotation(p.joints[j]), q) << "not on the grid";
    }
    return p;
}

// Codes the humanoid's Spine at `to` against `from` (everything else at rest).
size_t spineDeltaBytes(const std::array<QuantRotation, 4>& from, const std::array<QuantRotation, 4>& to) {
    std::vector<std::pair<size_t, QuantRotation>> a, b;
    for (size_t j = 0; j < 4; ++j) {
        a.emplace_back(j, from[j]);
        b.emplace_back(j, to[j]);
    }
    return deltaBytes(onGrid(a), onGrid(b));
}

size_t bytesFor(size_t bits) {
    return (bits + 7) / 8;
}

}  // namespace

TEST(PoseCodecMix, TheRiceCodeIsTheDocumentedOne) {
    const std::array<QuantRotation, 4> from{rot(100, -200, 300), rot(10, 20, 30), rot(-5, 0, 7), rot(0, 0, 400)};
    // Components move by 31 or -32 (the table: '110' + 6 bits each), the Spine's joints each a
    // different set of them: the Rice code of parameter 5, not masked ('1' + '10' + '0'); each
    // moved component '1', u >> 5 = 1 as '10', 5 bits; each other one '0'.
    const uint8_t masks[4] = {3, 5, 6, 7};
    auto moved = [&](const uint8_t(&m)[4]) {
        std::array<QuantRotation, 4> to = from;
        for (size_t j = 0; j < 4; ++j)
            for (int c = 0; c < 3; ++c)
                if (m[j] & (1 << c)) to[j].c[c] = static_cast<int16_t>(to[j].c[c] + ((j + c) % 2 ? 31 : -32));
        return to;
    };
    EXPECT_EQ(spineDeltaBytes(from, moved(masks)),
              bytesFor(kDeltaFrameBits + kJointsOnlyPoseBits + 4 + 1 + 3 * 1 + 9 * 8));

    // Every component of every joint moves: masked ('1' + '10' + '1' + the usual mask 111); per
    // joint '0' (the usual mask), then each component without its leading '1': '10' + 5 bits.
    const uint8_t all[4] = {7, 7, 7, 7};
    std::array<QuantRotation, 4> to = moved(all);
    EXPECT_EQ(spineDeltaBytes(from, to), bytesFor(kDeltaFrameBits + kJointsOnlyPoseBits + 7 + 1 + 4 * (1 + 3 * 7)));

    // One of them by 700 instead: past the Rice code's 8 ones it is the full 12-bit difference.
    to[2].c[1] = static_cast<int16_t>(from[2].c[1] + 700);
    EXPECT_EQ(spineDeltaBytes(from, to), bytesFor(kDeltaFrameBits + kJointsOnlyPoseBits + 7 + 1 + 4 + 11 * 7 + 8 + 12));
}

TEST(PoseCodecMix, JointsAtRestInTheBaselineSkipTheirBitsWhenNoneChanged) {
    // The left hand's group (joints 15..34) at rest but its thumb's first two joints.
    const core::LayoutPtr humanoid = core::humanoidLayout();
    const size_t first = humanoid->groups()[*humanoid->findGroup("Left Finger")].first;
    ASSERT_EQ(first, 15u);
    const core::Pose from = onGrid({{15, rot(100, -200, 300)}, {16, rot(10, 20, 30)}});
    // One of the two moves (the table: '10' + 5 bits, '0', '0'): the group's bits are changed, the
    // table ('0'), every joint 0, rest joints 0, and only the two joints' bits.
    const core::Pose moved = onGrid({{15, rot(100, -200, 300)}, {16, rot(25, 20, 30)}});
    EXPECT_EQ(deltaBytes(from, moved), bytesFor(kDeltaFrameBits + kJointsOnlyPoseBits + 1 + 1 + 1 + 2 + 9));
    // A joint at rest moves too: rest joints 1, and all 20 joint bits.
    const core::Pose restMoved = onGrid({{15, rot(100, -200, 300)}, {16, rot(25, 20, 30)}, {20, rot(15, 0, 0)}});
    EXPECT_EQ(deltaBytes(from, restMoved), bytesFor(kDeltaFrameBits + kJointsOnlyPoseBits + 1 + 1 + 1 + 20 + 2 * 9));
}

TEST(PoseCodecMix, BadMixHeadersFailWithTheirField) {
    // Two humanoid Poses against rest (tick 1): Pose 0 unchanged, Pose 1 mixed from `distance`
    // Poses back; then its joints, all groups unchanged.
    const std::vector<core::LayoutPtr> two{core::humanoidLayout(), core::humanoidLayout()};
    auto frame = [&](uint32_t distance, bool complete) {
        std::vector<uint8_t> out;
        BitWriter w(out);
        writePoseFrameStart(w, 2, 1, 2);  // tick 2 against tick 1, two Poses
        w.boolean(false);                 // Pose 0 unchanged
        w.boolean(true);                  // Pose 1 changed
        w.boolean(true);                  // mixed
        w.boolean(false);                 // one source
        w.bits(distance, 8);
        if (!complete) return out;
        w.signedBits(16, 7);  // weight 1/2
        w.boolean(false);     // the anchor and the pelvis offset against the baseline
        w.bits(0, 3);         // anchor position, anchor rotation, pelvis offset: unchanged
        w.boolean(false);     // no dropped component changed
        for (size_t g = 0; g < two[1]->groupCount(); ++g) w.bits(0, 2);  // not mixed, unchanged
        return out;
    };
    auto decodeAfterRest = [&](const std::vector<uint8_t>& packet) {
        PoseFrameEncoder enc(two);
        PoseFrameDecoder dec(two);
        const std::vector<core::Pose> rest = restOf(two);
        const core::Pose* restPtr[2] = {&rest[0], &rest[1]};
        enc.setFrame(1, std::span(restPtr, 2));
        std::vector<uint8_t> first;
        enc.encode({0, 0}, std::nullopt, first);
        std::vector<core::Pose> got = restOf(two);
        PoseFrameInfo info;
        EXPECT_TRUE(dec.decode(first, info, pointers(got)));
        return dec.decode(packet, info, pointers(got));
    };
    EXPECT_TRUE(decodeAfterRest(frame(1, true))) << decodeAfterRest(frame(1, true)).message();
    for (uint32_t distance : {0u, 2u, 200u})
        EXPECT_EQ(decodeAfterRest(frame(distance, true)).message(),
                  "pose frame message: Pose 1: mix source " + std::to_string(distance) +
                      " Poses back is not an earlier Pose of the same layout shape");
    const std::string cut = decodeAfterRest(frame(1, false)).message();
    EXPECT_NE(cut.find("truncated"), std::string::npos) << cut;
    EXPECT_NE(cut.find("mix weight"), std::string::npos) << cut;

    // A humanoid after a Pose of another shape has no mix header: the encoder's frames decode.
    const std::vector<core::LayoutPtr> mixed{core::leftArmLayout(), core::humanoidLayout()};
    PoseFrameEncoder enc(mixed);
    PoseFrameDecoder dec(mixed);
    std::vector<core::Pose> src = restOf(mixed), got = restOf(mixed), want = restOf(mixed);
    std::mt19937 rng(1);
    userPose(0.4, 0.0f, rng, src[1]);
    for (size_t j = 0; j < src[0].joints.size(); ++j) src[0].joints[j] = src[1].joints[j];
    enc.setFrame(1, pointers(std::as_const(src)));
    std::vector<uint8_t> packet;
    ASSERT_TRUE(enc.encode({0, 0}, std::nullopt, packet));
    PoseFrameInfo info;
    ASSERT_TRUE(dec.decode(packet, info, pointers(got)));
    for (size_t i = 0; i < 2; ++i) {
        enc.reconstruct(i, want[i]);
        EXPECT_TRUE(bitIdentical(got[i], want[i]));
    }
}
