// The simulated runtime's settings named by the instance's engine name
// (posesynth/xrsim/instance_settings.hpp) instead of the process environment: each instance gets
// its own, nothing leaks into the environment or into the next instance, a setting the user put
// in the environment still wins, and a recovered instance keeps its settings.
#include "posesynth/xr/context.hpp"
#include "posesynth/xrsim/instance_settings.hpp"
#include "sim_fixture.hpp"

#include <gtest/gtest.h>

#include <cstdlib>

using namespace posesynth;
using simtest::Driver;
using simtest::SimEnvironment;

namespace {

constexpr int64_t kPeriod90 = 11'111'111;  // round(1e9 / 90)
constexpr int64_t kPeriod60 = 16'666'667;  // round(1e9 / 60)

// A headless session on the sim with `settings` chained; the display period of its 5th frame.
int64_t periodWith(xrsim::InstanceSettings* settings) {
    xr::ContextOptions options;
    options.headless = true;
    if (settings) options.engineName = settings->engineName("PoseSynth test");
    auto ctx = xr::Context::create(options);
    EXPECT_TRUE(ctx) << ctx.message();
    if (!ctx) return -1;
    core::Status s = ctx.value()->beginHeadlessSession();
    EXPECT_TRUE(s) << s.message();
    Driver d(*ctx.value());
    EXPECT_TRUE(d.runUntil([&] { return d.frames.size() >= 5; }, 200)) << ctx.value()->lastErrorMessage();
    return d.frames.empty() ? -1 : d.frames.back().timing.predictedDisplayPeriod;
}

}  // namespace

TEST(XrLayerSimSettings, TwoInstancesInOneProcessKeepTheirOwnSettings) {
    SimEnvironment env;
    xrsim::InstanceSettings sixty;
    sixty.set("refresh_hz", "60");
    EXPECT_EQ(periodWith(&sixty), kPeriod60);
    // Nothing went into the environment, and the next instance without the chain is at 90 Hz again.
    EXPECT_EQ(std::getenv("POSESYNTH_SIM_REFRESH_HZ"), nullptr);
    EXPECT_EQ(periodWith(nullptr), kPeriod90);
    xrsim::InstanceSettings seventyTwo;
    seventyTwo.set("refresh_hz", "72");
    EXPECT_EQ(periodWith(&seventyTwo), 13'888'889);
    EXPECT_EQ(periodWith(&sixty), kPeriod60);
}

TEST(XrLayerSimSettings, TheUsersEnvironmentStillWins) {
    SimEnvironment env;
    ::setenv("POSESYNTH_SIM_REFRESH_HZ", "72", 1);  // the user's own setting
    xrsim::InstanceSettings sixty;
    sixty.set("refresh_hz", "60");
    EXPECT_EQ(periodWith(&sixty), 13'888'889);
    ::unsetenv("POSESYNTH_SIM_REFRESH_HZ");
}

TEST(XrLayerSimSettings, ABadSettingFailsTheInstance) {
    SimEnvironment env;
    xrsim::InstanceSettings bad;  // a rate that is not a number
    bad.set("refresh_hz", "fast");
    xr::ContextOptions options;
    options.headless = true;
    options.engineName = bad.engineName("PoseSynth test");
    auto ctx = xr::Context::create(options);
    EXPECT_FALSE(ctx);
}
