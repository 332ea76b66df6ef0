// The simulated runtime's settings registered with the runtime library and named in the
// instance's engine name by a token (posesynth/xrsim/instance_settings.hpp) instead of the process
// environment: each instance gets its own, nothing leaks into the environment or into the next
// instance, a setting the user put in the environment still wins, and a forged or stale engine
// name (an address, a token no one registered) neither crashes the runtime nor sets anything.
#include "posesynth/xr/context.hpp"
#include "posesynth/xr/runtimes.hpp"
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

// The simulated runtime's library, as its manifest names it (what the app registers with).
std::filesystem::path simLibrary() {
    auto info = xr::readRuntimeManifest(POSESYNTH_SIM_MANIFEST_PATH);
    EXPECT_TRUE(info) << info.message();
    return info ? info->library : std::filesystem::path();
}

std::string engineNameOf(xrsim::InstanceSettings& settings) {
    auto name = settings.engineName("PoseSynth test", simLibrary());
    EXPECT_TRUE(name) << name.message();
    return name ? name.value() : std::string();
}

// A headless session on the sim with this engine name; the display period of its 5th frame.
int64_t periodNamed(const std::string& engineName) {
    xr::ContextOptions options;
    options.headless = true;
    options.engineName = engineName;
    auto ctx = xr::Context::create(options);
    EXPECT_TRUE(ctx) << ctx.message();
    if (!ctx) return -1;
    core::Status s = ctx.value()->beginHeadlessSession();
    EXPECT_TRUE(s) << s.message();
    Driver d(*ctx.value());
    EXPECT_TRUE(d.runUntil([&] { return d.frames.size() >= 5; }, 200)) << ctx.value()->lastErrorMessage();
    return d.frames.empty() ? -1 : d.frames.back().timing.predictedDisplayPeriod;
}

int64_t periodWith(xrsim::InstanceSettings* settings) {
    return periodNamed(settings ? engineNameOf(*settings) : std::string("PoseSynth test"));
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
    options.engineName = engineNameOf(bad);
    auto ctx = xr::Context::create(options);
    EXPECT_FALSE(ctx);
}

// Issue 17: the engine name used to carry the raw address of the settings, which the runtime
// dereferenced: a foreign application (or a typo) with such a name crashed it. Now the name
// carries a token the runtime checks against what was registered in this process.
TEST(XrLayerSimSettings, AForgedEngineNameNeitherCrashesNorSetsAnything) {
    SimEnvironment env;
    for (const char* forged : {"Foreign posesynth-sim-settings=0x10", "Foreign posesynth-sim-settings=0xdeadbeefcafe",
                               "Foreign posesynth-sim-settings=0123456789abcdef",
                               "Foreign posesynth-sim-settings=", "Foreign posesynth-sim-settings=zz not hex",
                               "posesynth-sim-settings=1234567890abcdef00"}) {
        SCOPED_TRACE(forged);
        EXPECT_EQ(periodNamed(forged), kPeriod90);  // the defaults
    }
}

TEST(XrLayerSimSettings, ATokenIsTheRegisteredBlockOnlyWhileItsSettingsLive) {
    SimEnvironment env;
    std::string stale;
    {
        xrsim::InstanceSettings sixty;
        sixty.set("refresh_hz", "60");
        stale = engineNameOf(sixty);
        EXPECT_NE(stale.find(" posesynth-sim-settings="), std::string::npos) << stale;
        EXPECT_EQ(stale.find("0x"), std::string::npos) << stale;  // no address
        EXPECT_NE(sixty.token(), 0u);
        EXPECT_EQ(periodNamed(stale), kPeriod60);
        EXPECT_EQ(periodNamed(stale), kPeriod60);  // a re-created instance (after a loss) gets them again
    }
    EXPECT_EQ(periodNamed(stale), kPeriod90);  // unregistered with its settings: the defaults
    // Changing a setting forgets the old registration; registering again gives a new token.
    xrsim::InstanceSettings s;
    s.set("refresh_hz", "60");
    const std::string first = engineNameOf(s);
    s.set("refresh_hz", "72");
    EXPECT_EQ(periodNamed(first), kPeriod90);
    const std::string second = engineNameOf(s);
    EXPECT_NE(first, second);
    EXPECT_EQ(periodNamed(second), 13'888'889);
    // No settings: the base name alone, nothing registered.
    xrsim::InstanceSettings none;
    EXPECT_EQ(engineNameOf(none), "PoseSynth test");
}

TEST(XrLayerSimSettings, ALibraryThatIsNotTheSimulatedRuntimeIsAnError) {
    xrsim::InstanceSettings s;
    s.set("fixed_step", "1");
    auto missing = s.engineName("PoseSynth test", "/nonexistent/libnothing.so");
    ASSERT_FALSE(missing);
    EXPECT_NE(missing.message().find("/nonexistent/libnothing.so"), std::string::npos) << missing.message();
    auto other = s.engineName("PoseSynth test", "libm.so.6");  // loads, but has no registration entry
    ASSERT_FALSE(other);
    EXPECT_NE(other.message().find("not PoseSynth's simulated runtime"), std::string::npos) << other.message();
    EXPECT_EQ(s.token(), 0u);
}
