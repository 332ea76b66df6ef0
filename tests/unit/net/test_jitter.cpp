// The jitter buffer's depth estimator (jitter.hpp) on synthetic arrival times: deterministic, no
// clock. It must sit at one send interval on a clean link, grow with injected jitter, stay within
// its bounds, and shrink back when the jitter stops. The rig buffer of a local self view holds no
// interval: on a clean link it is the rigs' transit alone, and grows with jitter within its bounds.
// And the RigRelay message that feeds the self view round-trips (a forwarded one too).
#include "net_samples.hpp"

#include "posesynth/net/jitter.hpp"
#include "posesynth/net/messages.hpp"

#include <gtest/gtest.h>

#include <random>

using namespace posesynth;
using namespace posesynth::net;

namespace {

constexpr double kIntervalMs = 1000.0 / 90.0;
constexpr int64_t kIntervalNs = 11'111'111;

// `frames` frames sent every interval from `firstTick`, each delayed by 0.2 ms plus a uniform
// 0..jitterMs (seeded), fed in arrival order as a receiver would see them.
void feed(JitterEstimator& e, int64_t firstTick, int frames, double jitterMs, uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> jitter(0.0, jitterMs);
    std::vector<std::pair<int64_t, int64_t>> arrivals;  // (arrival, send)
    for (int i = 0; i < frames; ++i) {
        const int64_t send = (firstTick + i) * kIntervalNs;
        arrivals.emplace_back(send + 200'000 + int64_t(jitter(rng) * 1e6), send);
    }
    std::sort(arrivals.begin(), arrivals.end());
    for (const auto& [arrival, send] : arrivals) e.arrival(arrival, send);
}

}  // namespace

TEST(JitterBuffer, CleanLinkHoldsOneInterval) {
    JitterEstimator e(kIntervalMs);
    feed(e, 0, 500, 0.0, 1);
    EXPECT_NEAR(e.deviationMs(), 0.0, 1e-9);
    EXPECT_NEAR(e.depthMs(), kIntervalMs, 1e-9);
    EXPECT_DOUBLE_EQ(e.minDepthMs(), kIntervalMs);
}

TEST(JitterBuffer, DepthGrowsWithInjectedJitterAndShrinksBack) {
    JitterEstimator e(kIntervalMs);
    feed(e, 0, 300, 0.0, 1);
    const double clean = e.depthMs();
    feed(e, 300, 600, 30.0, 2);  // 0-30 ms of random delay (reordering included)
    const double jittery = e.depthMs();
    // Mean |difference| of two uniform 0..30 ms delays is 10 ms: about interval + 3 x 10 (late,
    // reordered frames do not count, which lowers it somewhat).
    EXPECT_GT(jittery, clean + 15.0);
    EXPECT_LT(jittery, kIntervalMs + 3.0 * 15.0);
    feed(e, 900, 60, 60.0, 3);  // more jitter: deeper still
    EXPECT_GT(e.depthMs(), jittery);
    feed(e, 960, 300, 0.0, 4);  // clean again: back to one interval
    EXPECT_LT(e.depthMs(), clean + 0.5);
}

TEST(JitterBuffer, DepthStaysWithinItsBounds) {
    JitterEstimator e(kIntervalMs, JitterBufferBounds{3.0, 1.0, 40.0});
    feed(e, 0, 600, 200.0, 5);
    EXPECT_DOUBLE_EQ(e.depthMs(), 40.0);
    EXPECT_DOUBLE_EQ(e.maxDepthMs(), 40.0);
    e.reset();
    EXPECT_DOUBLE_EQ(e.depthMs(), kIntervalMs);
}

TEST(JitterBuffer, LateAndRepeatedFramesAreNoNewInterval) {
    JitterEstimator e(kIntervalMs);
    e.arrival(1'000'000, 0);
    e.arrival(1'000'000 + kIntervalNs, kIntervalNs);
    e.arrival(90'000'000, 0);  // a repeat of the first, very late
    e.arrival(1'000'000 + 2 * kIntervalNs, 2 * kIntervalNs);
    EXPECT_NEAR(e.deviationMs(), 0.0, 1e-9);
}

TEST(RigRelayMessage, RoundTripsItsRigsAndAges) {
    RigRelay relay;
    relay.tick = 4242;
    relay.evalServerNs = 987'654'321'000;
    relay.rigs.push_back({0, 4'500'000, test::threePointRig()});
    relay.rigs.push_back({2, 12'000'000, std::nullopt});
    std::vector<uint8_t> packet;
    ASSERT_TRUE(encode(relay, packet));
    RigRelay back;
    ASSERT_TRUE(decode(packet, back));
    EXPECT_EQ(back.tick, 4242u);
    EXPECT_EQ(back.evalServerNs, relay.evalServerNs);
    ASSERT_EQ(back.rigs.size(), 2u);
    EXPECT_EQ(back.rigs[0].rigIndex, 0);
    EXPECT_EQ(back.rigs[0].ageNs, 4'500'000);
    ASSERT_TRUE(back.rigs[0].rig);
    EXPECT_EQ(back.rigs[0].rig->sampleHostNs, relay.rigs[0].rig->sampleHostNs);
    // Header 40 bits, tick 32, evaluation time 64, forwarded 1, count 7 = 144; rig 0: index 6, age 30
    // (a 28-bit class), flag 1, sequence 1 + 32 (not the tick), sample time 1 + 66 (not the
    // evaluation time minus the age: a 64-bit class), lockstep 1, ack 1 + 32, calibrate 1, then the
    // short form's body of a 3-point rig with both controllers: 297 (points 225, controllers 70,
    // hands 2) = 468; rig 1: index 6, age 30, flag 1 = 37. 649 bits: 82 bytes.
    EXPECT_EQ(packet.size(), 82u);
    EXPECT_EQ(back.rigs[1].rigIndex, 2);
    EXPECT_FALSE(back.rigs[1].rig);
    // Indices must increase: a relay naming a rig twice is refused by both sides.
    relay.rigs[1].rigIndex = 0;
    std::vector<uint8_t> bad;
    EXPECT_FALSE(encode(relay, bad));
    EXPECT_TRUE(bad.empty());
}

namespace {

// Rigs sampled every interval from `first`, each arriving after `transitMs` plus a uniform
// 0..jitterMs (seeded), fed in arrival order; returns the transits (ms).
std::vector<double> feedRigs(RigBufferEstimator& e, int64_t first, int rigs, double transitMs, double jitterMs,
                             uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> jitter(0.0, jitterMs);
    std::vector<std::pair<int64_t, int64_t>> arrivals;  // (arrival, sample)
    std::vector<double> transits;
    for (int i = 0; i < rigs; ++i) {
        const int64_t sample = (first + i) * kIntervalNs;
        const double t = transitMs + jitter(rng);
        arrivals.emplace_back(sample + int64_t(t * 1e6), sample);
        transits.push_back(double(arrivals.back().first - sample) * 1e-6);
    }
    std::sort(arrivals.begin(), arrivals.end());
    for (const auto& [arrival, sample] : arrivals) e.arrival(arrival, sample);
    return transits;
}

double fractionAtMost(const std::vector<double>& values, double limit) {
    return double(std::count_if(values.begin(), values.end(), [&](double v) { return v <= limit; })) /
           double(values.size());
}

}  // namespace

// Rigs forwarded per packet: no tick is held back. On a clean link the depth is the transit
// alone (0.3 ms here), far below the Pose frames' floor of one interval.
TEST(RigBuffer, CleanLinkHoldsTheTransitAloneNotAnInterval) {
    RigBufferEstimator e;
    EXPECT_FALSE(e.measured());
    feedRigs(e, 0, 500, 0.3, 0.0, 1);
    EXPECT_TRUE(e.measured());
    EXPECT_NEAR(e.transitMs(), 0.3, 1e-6);
    EXPECT_NEAR(e.holdMs(), 0.0, 1e-6);
    EXPECT_NEAR(e.depthMs(), 0.3, 1e-6);
    EXPECT_LT(e.depthMs(), kIntervalMs / 10.0);
    // A clock estimate that is off shows up in the transit (it cancels: the same offset converts
    // the sample times the buffer compares), never as a hold.
    RigBufferEstimator skewed;
    feedRigs(skewed, 0, 500, -4.0, 0.0, 1);
    EXPECT_NEAR(skewed.depthMs(), -4.0, 1e-6);
}

// Behind 0-30 ms of random delay (reordering included) the depth covers most rigs' transits (a
// rig sampled one depth ago has arrived) without holding the whole worst case; more jitter, a
// deeper buffer; clean again, back to the transit.
TEST(RigBuffer, DepthFollowsTheJitterAndShrinksBack) {
    RigBufferEstimator e;
    feedRigs(e, 0, 300, 0.3, 0.0, 1);
    const std::vector<double> jittery = feedRigs(e, 300, 600, 0.3, 30.0, 2);
    EXPECT_GT(e.holdMs(), 10.0);
    EXPECT_NEAR(e.transitMs(), 15.3, 4.0);  // the mean delay is in the transit
    EXPECT_GE(fractionAtMost(jittery, e.depthMs()), 0.85) << e.depthMs();
    EXPECT_LT(e.depthMs(), 30.3 + 5.0) << "deeper than the worst transit";
    const double depth30 = e.depthMs();
    feedRigs(e, 900, 300, 0.3, 60.0, 3);
    EXPECT_GT(e.depthMs(), depth30 + 10.0);
    feedRigs(e, 1200, 300, 0.3, 0.0, 4);
    EXPECT_LT(e.holdMs(), 0.5);
    EXPECT_NEAR(e.transitMs(), 0.3, 0.5);
}

TEST(RigBuffer, HoldStaysWithinItsBounds) {
    RigBufferEstimator e(RigBufferBounds{1.5, 40.0});
    feedRigs(e, 0, 600, 0.3, 300.0, 5);
    EXPECT_DOUBLE_EQ(e.holdMs(), 40.0);
    EXPECT_DOUBLE_EQ(e.bounds().maxMs, 40.0);
    e.reset();
    EXPECT_FALSE(e.measured());
    EXPECT_DOUBLE_EQ(e.depthMs(), 0.0);
}

TEST(RigRelayMessage, AForwardedRigSaysSo) {
    RigRelay relay;
    relay.tick = 17;
    relay.evalServerNs = 5'000'000'000;
    relay.forwarded = true;
    relay.rigs.push_back({1, 300'000, test::threePointRig()});
    std::vector<uint8_t> packet;
    ASSERT_TRUE(encode(relay, packet));
    RigRelay back;
    ASSERT_TRUE(decode(packet, back));
    EXPECT_TRUE(back.forwarded);
    // Header 40, tick 32, evaluation time 64, forwarded 1, count 7; index 6, age 22 (a 20-bit
    // class: under 0.5 ms, as a forwarded rig's on a LAN), flag 1, sequence 33, sample time 67,
    // lockstep 1, ack 33, calibrate 1, the 3-point body 297: 604 bits, 76 bytes.
    EXPECT_EQ(packet.size(), 76u);
    ASSERT_EQ(back.rigs.size(), 1u);
    EXPECT_EQ(back.rigs[0].rigIndex, 1);
    relay.forwarded = false;
    std::vector<uint8_t> tick;
    ASSERT_TRUE(encode(relay, tick));
    ASSERT_TRUE(decode(tick, back));
    EXPECT_FALSE(back.forwarded);
    EXPECT_EQ(tick.size(), packet.size());
    EXPECT_NE(tick, packet);
}
