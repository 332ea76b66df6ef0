// The one time base (core/clock.hpp): timespec conversions, the fixed-step clock.

#include "posesynth/core/clock.hpp"

#include <gtest/gtest.h>

#include <ctime>

using namespace posesynth::core;

TEST(Clock, TimespecRoundTrips) {
    const int64_t ns = 1'234'567'890'123;
    const timespec ts = toTimespec(ns);
    EXPECT_EQ(ts.tv_sec, 1234);
    EXPECT_EQ(ts.tv_nsec, 567'890'123);
    EXPECT_EQ(fromTimespec(ts), ns);
}

TEST(Clock, MonotonicNsIsClockMonotonic) {
    timespec before{};
    clock_gettime(CLOCK_MONOTONIC, &before);
    const int64_t now = monotonicNs();
    timespec after{};
    clock_gettime(CLOCK_MONOTONIC, &after);
    EXPECT_LE(fromTimespec(before), now);
    EXPECT_GE(fromTimespec(after), now);
}

TEST(Clock, Conversions) {
    EXPECT_DOUBLE_EQ(nsToSeconds(2'500'000'000), 2.5);
    EXPECT_DOUBLE_EQ(nsToMs(1'500'000), 1.5);
    EXPECT_GE(msSince(monotonicNs()), 0.0);
}

TEST(FixedStepClock, PeriodOfRate) {
    EXPECT_EQ(FixedStepClock::periodOf(90.0), 11'111'111);  // truncated to whole ns
    EXPECT_EQ(FixedStepClock::periodOf(0.0), 11'111'111);   // no rate: the fallback
    EXPECT_EQ(FixedStepClock::periodOf(-1.0, 50.0), 20'000'000);
    EXPECT_EQ(FixedStepClock::periodOf(1000.0), 1'000'000);
}

TEST(FixedStepClock, FramesAreWholePeriodsFromTheOrigin) {
    FixedStepClock clock(FixedStepClock::periodOf(90.0));
    EXPECT_FALSE(clock.started());
    clock.start(5'000'000'000);
    EXPECT_TRUE(clock.started());
    EXPECT_EQ(clock.dueNs(0), 5'000'000'000);
    EXPECT_EQ(clock.dueNs(9), 5'000'000'000 + 9 * 11'111'111);
    EXPECT_DOUBLE_EQ(clock.seconds(0), 0.0);
    // The experiment time is whole periods of the truncated period, not frame / rate.
    EXPECT_EQ(clock.seconds(90), double(90) * double(11'111'111) * 1e-9);
    EXPECT_NE(clock.seconds(90), 1.0);
}
