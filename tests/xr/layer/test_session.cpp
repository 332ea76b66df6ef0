// The xr layer through the real Khronos loader against the simulated runtime (headless sessions):
// binds equal the scripted device poses at the predicted display time, validity flags, inputs and
// the calibrate gesture, exit, loss with recovery, and an unavailable runtime.
#include "alloc_attribution.hpp"
#include "posesynth/xr/context.hpp"
#include "posesynth/xr/runtimes.hpp"
#include "sim_fixture.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>

using namespace posesynth;
using simtest::Driver;
using simtest::FrameRecord;
using simtest::SimEnvironment;

namespace {

constexpr int64_t kPeriod90 = 11'111'111;  // round(1e9 / 90)

std::unique_ptr<xr::Context> makeHeadless(xr::ContextOptions options = {}) {
    options.headless = true;
    core::Result<std::unique_ptr<xr::Context>> ctx = xr::Context::create(options);
    EXPECT_TRUE(ctx) << ctx.message();
    if (!ctx) return nullptr;
    core::Status s = ctx.value()->beginHeadlessSession();
    EXPECT_TRUE(s) << s.message();
    if (!s) return nullptr;
    return std::move(ctx.value());
}

core::Vec3 lerp(const core::Vec3& a, const core::Vec3& b, float u) {
    return a + (b - a) * u;
}

void expectPose(const core::TrackedPose& got, const core::Vec3& pos, const core::Quat& rot, const char* what,
                double t) {
    ASSERT_TRUE(got.usable()) << what << " at t=" << t;
    EXPECT_NEAR(got.pose.position.x, pos.x, 1e-4) << what << " at t=" << t;
    EXPECT_NEAR(got.pose.position.y, pos.y, 1e-4) << what << " at t=" << t;
    EXPECT_NEAR(got.pose.position.z, pos.z, 1e-4) << what << " at t=" << t;
    const float sign = glm::dot(got.pose.rotation, rot) < 0.0f ? -1.0f : 1.0f;
    EXPECT_NEAR(sign * got.pose.rotation.w, rot.w, 1e-4) << what << " at t=" << t;
    EXPECT_NEAR(sign * got.pose.rotation.x, rot.x, 1e-4) << what << " at t=" << t;
    EXPECT_NEAR(sign * got.pose.rotation.y, rot.y, 1e-4) << what << " at t=" << t;
    EXPECT_NEAR(sign * got.pose.rotation.z, rot.z, 1e-4) << what << " at t=" << t;
}

// The head starts at the STAGE origin's vertical with yaw 0, so LOCAL_FLOOR (if the runtime has
// it) coincides with STAGE and the scripted poses are the expected rig poses in either.
const char* kMotion = R"(version = 1
[[device]]
name = "head"
keys = [ { t = 0.0, position = [0, 1.6, 0], rotation = [1, 0, 0, 0] },
         { t = 1.0, position = [0.5, 1.7, -0.2], rotation = [0, 30, 0] } ]
[[device]]
name = "left_hand"
keys = [ { t = 0.0, position = [-0.2, 1.0, -0.3] },
         { t = 1.0, position = [-0.4, 1.2, -0.3], rotation = [20, 0, 0] } ]
[[device]]
name = "right_hand"
keys = [ { t = 0.0, position = [0.25, 0.9, -0.1] },
         { t = 0.4, position = [0.25, 0.9, -0.1], tracked = false },
         { t = 0.6, position = [0.25, 0.9, -0.1] } ]
[[device]]
name = "waist"
keys = [ { t = 0.0, position = [0, 1.0, 0] },
         { t = 1.0, position = [0.1, 1.0, 0], rotation = [0, 45, 0] } ]
[[device]]
name = "left_foot"
keys = [ { t = 0.0, position = [-0.1, 0.05, 0] },
         { t = 0.3, position = [-0.1, 0.05, 0], tracked = false } ]
[[input]]
name = "right_hand"
keys = [ { t = 0.0, trigger = 0.0, a = false }, { t = 0.5, trigger = 0.5, a = true }, { t = 1.0, trigger = 1.0 } ]
[[input]]
name = "left_hand"
keys = [ { t = 0.0, squeeze = 0.0, x = false, a = false }, { t = 0.5, squeeze = 0.5, x = true, a = true }, { t = 1.0, squeeze = 1.0 } ]
)";

std::string motionText() {
    return kMotion;
}

}  // namespace

TEST(XrLayerSim, HeadlessSessionRunsFixedStepFrames) {
    SimEnvironment env;
    auto ctx = makeHeadless();
    ASSERT_NE(ctx, nullptr);
    EXPECT_EQ(ctx->graphicsApi(), xr::GraphicsApi::Headless);
    EXPECT_TRUE(ctx->extensionEnabled("XR_MND_headless"));
    Driver d(*ctx);
    ASSERT_TRUE(d.runUntil([&] { return d.frames.size() >= 20; }, 200)) << ctx->lastErrorMessage();
    EXPECT_TRUE(std::find(d.states.begin(), d.states.end(), xr::SessionState::Ready) != d.states.end());
    EXPECT_TRUE(std::find(d.states.begin(), d.states.end(), xr::SessionState::Focused) != d.states.end());
    for (size_t i = 1; i < d.frames.size(); ++i) {
        EXPECT_EQ(d.frames[i].timing.predictedDisplayTime - d.frames[i - 1].timing.predictedDisplayTime, kPeriod90);
        EXPECT_EQ(d.frames[i].timing.predictedDisplayPeriod, kPeriod90);
        EXPECT_FALSE(d.frames[i].timing.timeFromClock);
    }
    EXPECT_EQ(ctx->stats().framesEnded, d.frames.size());
    EXPECT_EQ(ctx->stats().framesBegun, d.frames.size());
}

TEST(XrLayerSim, BindsEqualTheScriptedPosesAtThePredictedDisplayTime) {
    SimEnvironment env;
    env.setMotion(motionText());
    auto ctx = makeHeadless();
    ASSERT_NE(ctx, nullptr);
    Driver d(*ctx);
    ASSERT_TRUE(d.runUntil([&] { return d.frames.size() >= 80; }, 400)) << ctx->lastErrorMessage();

    // Fixed step: frame n is at t0 + (n+1) period; motion time = (T - t0) / 1e9.
    const int64_t t0 = d.frames[0].timing.predictedDisplayTime - kPeriod90;
    int calibrations = 0;
    for (const FrameRecord& f : d.frames) {
        const double t = static_cast<double>(f.timing.predictedDisplayTime - t0) * 1e-9;
        const float u = static_cast<float>(std::min(t, 1.0));
        EXPECT_DOUBLE_EQ(f.rig.sampleTime, f.timing.predictedDisplayTimeSeconds);

        expectPose(f.rig[core::BindPoint::Head], lerp({0, 1.6f, 0}, {0.5f, 1.7f, -0.2f}, u),
                   core::quatFromEulerDegrees({0, 30.0f * u, 0}), "HMD", t);
        const core::Quat leftRot = core::quatFromEulerDegrees({20.0f * u, 0, 0});
        const core::Vec3 leftPos = lerp({-0.2f, 1.0f, -0.3f}, {-0.4f, 1.2f, -0.3f}, u);
        expectPose(f.rig[core::BindPoint::LeftHand], leftPos, leftRot, "Left Hand", t);
        // Aim = grip * (0, 0, -0.05) rotated -30 degrees about X (xr/sim/README.md).
        const core::Transform aimOffset{{0, 0, -0.05f}, core::quatFromEulerDegrees({-30.0f, 0, 0})};
        const core::Transform aim = core::Transform{leftPos, leftRot} * aimOffset;
        expectPose(f.rig[core::BindPoint::LeftAim], aim.position, aim.rotation, "Left Aim", t);
        expectPose(f.rig[core::BindPoint::Waist], lerp({0, 1.0f, 0}, {0.1f, 1.0f, 0}, u),
                   core::quatFromEulerDegrees({0, 45.0f * u, 0}), "Waist", t);

        // Validity: the right hand is untracked in [0.4, 0.6), the left foot from 0.3 on, no chest tracker.
        const bool rightTracked = t < 0.4 - 1e-9 || t >= 0.6 - 1e-9;
        if (std::abs(t - 0.4) > 1e-6 && std::abs(t - 0.6) > 1e-6) {
            EXPECT_EQ(f.rig[core::BindPoint::RightHand].tracked, rightTracked) << "t=" << t;
            EXPECT_EQ(f.rig[core::BindPoint::RightHand].usable(), rightTracked) << "t=" << t;
        }
        if (std::abs(t - 0.3) > 1e-6) {
            EXPECT_EQ(f.rig[core::BindPoint::LeftFoot].usable(), t < 0.3) << "t=" << t;
        }
        EXPECT_FALSE(f.rig[core::BindPoint::Chest].positionValid);
        EXPECT_FALSE(f.rig[core::BindPoint::Chest].orientationValid);

        // Inputs (live once FOCUSED): right trigger ramps 0 -> 1; left squeeze 0 -> 0.5 -> 1.
        if (f.input.focused && f.input.hands[1].profile != xr::InteractionProfile::None) {
            EXPECT_NEAR(f.rig.controllers[1].trigger, u, 1e-4) << "t=" << t;
            if (f.input.hands[0].profile != xr::InteractionProfile::KhrSimple) {
                EXPECT_NEAR(f.rig.controllers[0].grip, u, 1e-4) << "t=" << t;
            }
            EXPECT_EQ(f.rig.controllers[1].primaryButton, t >= 0.5 - 1e-9) << "t=" << t;
        }
        // Articulated hands (XR_EXT_hand_tracking) sit at the grips.
        for (int h = 0; h < 2; ++h) {
            if (h == 1 && !f.rig[core::BindPoint::RightHand].usable()) continue;
            ASSERT_TRUE(f.rig.hands[h].valid) << "hand " << h << " t=" << t;
            const core::Vec3 grip =
                f.rig[h == 0 ? core::BindPoint::LeftHand : core::BindPoint::RightHand].pose.position;
            EXPECT_LT(glm::length(f.rig.hands[h].joints[0].position - grip), 0.15f)
                << "palm " << h << " t=" << t;  // palm
        }
        if (f.input.calibrate) {
            ++calibrations;
            EXPECT_GE(t, 0.5 - 1e-9);
        }
    }
    EXPECT_TRUE(d.frames.back().input.focused);
    EXPECT_NE(d.frames.back().input.hands[1].profile, xr::InteractionProfile::None) << "no interaction profile bound";
    // Primary on both hands (x on the left, a on the right) from t = 0.5: calibrate fires once.
    EXPECT_EQ(calibrations, 1);
}

TEST(XrLayerSim, EyeViewsFollowTheHead) {
    SimEnvironment env;
    env.setMotion(motionText());
    auto ctx = makeHeadless();
    ASSERT_NE(ctx, nullptr);
    Driver d(*ctx);
    std::vector<xr::Views> views;
    auto onFrame = [&](const FrameRecord& f) -> const xr::Views* {
        views.push_back(ctx->locateViews(f.timing));
        return nullptr;
    };
    ASSERT_TRUE(d.runUntil([&] { return d.frames.size() >= 30; }, 300, onFrame));
    for (size_t i = 0; i < views.size(); ++i) {
        const xr::Views& v = views[i];
        ASSERT_TRUE(v.valid);
        const core::TrackedPose& head = d.frames[i].rig[core::BindPoint::Head];
        for (int eye = 0; eye < 2; ++eye) {
            // Eyes: the head pose shifted by -+IPD/2 (63 mm) along the head's X.
            const core::Vec3 expected = core::transformPoint(head.pose, {eye == 0 ? -0.0315f : 0.0315f, 0, 0});
            EXPECT_NEAR(v.eyes[eye].pose.position.x, expected.x, 1e-4);
            EXPECT_NEAR(v.eyes[eye].pose.position.y, expected.y, 1e-4);
            EXPECT_NEAR(v.eyes[eye].pose.position.z, expected.z, 1e-4);
            EXPECT_NEAR(std::abs(glm::dot(v.eyes[eye].pose.rotation, head.pose.rotation)), 1.0f, 1e-5f);
            EXPECT_NEAR(v.eyes[eye].fov.angleLeft, -0.785398f, 1e-4f);
            EXPECT_NEAR(v.eyes[eye].fov.angleUp, 0.785398f, 1e-4f);
        }
    }
}

TEST(XrLayerSim, InjectedExitGoesStoppingThenExitingAndShutsDownCleanly) {
    SimEnvironment env;
    ::setenv("POSESYNTH_SIM_INJECT", "exit@5", 1);
    auto ctx = makeHeadless();
    ASSERT_NE(ctx, nullptr);
    Driver d(*ctx);
    ASSERT_TRUE(d.runUntil([&] { return d.exitRequested; }, 300)) << ctx->lastErrorMessage();
    auto at = [&](xr::SessionState s) { return std::find(d.states.begin(), d.states.end(), s) - d.states.begin(); };
    const auto focused = at(xr::SessionState::Focused), stopping = at(xr::SessionState::Stopping),
               exiting = at(xr::SessionState::Exiting);
    ASSERT_LT(stopping, static_cast<long>(d.states.size()));
    ASSERT_LT(exiting, static_cast<long>(d.states.size()));
    EXPECT_LT(focused, stopping);
    EXPECT_LT(stopping, exiting);
    EXPECT_EQ(ctx->state(), xr::SessionState::Exiting);
    EXPECT_FALSE(ctx->isRunning());
    EXPECT_GE(d.frames.size(), 6u);  // frames 0..5 were waited for
    EXPECT_EQ(ctx->stats().framesBegun, ctx->stats().framesEnded);
    // Nothing more happens after EXITING.
    const xr::PollResult after = ctx->pollEvents();
    EXPECT_TRUE(after.exitRequested);
    EXPECT_FALSE(ctx->waitFrame().valid);
    ctx.reset();  // destroys the instance
}

TEST(XrLayerSim, AppRequestedExitFollowsTheSamePath) {
    SimEnvironment env;
    auto ctx = makeHeadless();
    ASSERT_NE(ctx, nullptr);
    Driver d(*ctx);
    ASSERT_TRUE(d.runUntil([&] { return d.frames.size() >= 3; }, 200));
    ASSERT_TRUE(ctx->requestExit()) << ctx->lastErrorMessage();
    ASSERT_TRUE(d.runUntil([&] { return d.exitRequested; }, 200)) << ctx->lastErrorMessage();
    EXPECT_NE(std::find(d.states.begin(), d.states.end(), xr::SessionState::Stopping), d.states.end());
    EXPECT_EQ(ctx->state(), xr::SessionState::Exiting);
}

TEST(XrLayerSim, LossPendingTearsDownRetriesAndFramesContinue) {
    SimEnvironment env;
    env.setMotion(motionText());
    ::setenv("POSESYNTH_SIM_INJECT", "loss_pending@5", 1);
    ::setenv("POSESYNTH_SIM_RECOVER_MS", "400", 1);
    auto ctx = makeHeadless();
    ASSERT_NE(ctx, nullptr);
    Driver d(*ctx);
    bool sawLossPendingOrLost = false;
    size_t framesAtLoss = 0;
    auto lostNow = [&] {
        if (d.lostPolls > 0 && !sawLossPendingOrLost) {
            sawLossPendingOrLost = true;
            framesAtLoss = d.frames.size();
            ::unsetenv("POSESYNTH_SIM_INJECT");  // the recreated instance reads the settings again
        }
        return d.recoveries > 0;
    };
    ASSERT_TRUE(d.runUntil(lostNow, 3000)) << ctx->lastErrorMessage();
    EXPECT_EQ(framesAtLoss, 6u);
    EXPECT_EQ(ctx->stats().losses, 1u);
    EXPECT_EQ(ctx->stats().instancesCreated, 2u);
    EXPECT_GE(ctx->stats().recoveryAttempts, 2u);  // the runtime refused for 400 ms: retried with backoff
    // Frames continue on the new instance, with binds.
    ASSERT_TRUE(d.runUntil([&] { return d.frames.size() >= framesAtLoss + 10; }, 500)) << ctx->lastErrorMessage();
    EXPECT_TRUE(ctx->isRunning());
    EXPECT_TRUE(d.frames.back().rig[core::BindPoint::Head].usable());
}

TEST(XrLayerSim, InstanceLossWithoutEventsIsDetectedFromCallResults) {
    SimEnvironment env;
    ::setenv("POSESYNTH_SIM_INJECT", "instance_loss@4", 1);
    ::setenv("POSESYNTH_SIM_RECOVER_MS", "50", 1);
    auto ctx = makeHeadless();
    ASSERT_NE(ctx, nullptr);
    Driver d(*ctx);
    ASSERT_TRUE(d.runUntil(
        [&] {
            if (d.lostPolls > 0) ::unsetenv("POSESYNTH_SIM_INJECT");
            return d.recoveries > 0;
        },
        3000))
        << ctx->lastErrorMessage();
    EXPECT_EQ(ctx->stats().losses, 1u);
    const size_t before = d.frames.size();
    ASSERT_TRUE(d.runUntil([&] { return d.frames.size() >= before + 5; }, 300));
}

TEST(XrLayerSim, UnavailableRuntimeNamesTheManifestAndHowToChooseAnother) {
    SimEnvironment env;
    ::setenv("POSESYNTH_SIM_UNAVAILABLE", "1", 1);
    xr::ContextOptions options;
    options.headless = true;
    core::Result<std::unique_ptr<xr::Context>> ctx = xr::Context::create(options);
    ASSERT_FALSE(ctx);
    EXPECT_NE(ctx.message().find("OpenXR runtime 'sim'"), std::string::npos) << ctx.message();
    EXPECT_NE(ctx.message().find(POSESYNTH_SIM_MANIFEST_PATH), std::string::npos) << ctx.message();
    EXPECT_NE(ctx.message().find("XR_ERROR_RUNTIME_UNAVAILABLE"), std::string::npos) << ctx.message();
    EXPECT_NE(ctx.message().find("--runtime"), std::string::npos) << ctx.message();
    EXPECT_NE(ctx.message().find("posesynth runtimes"), std::string::npos) << ctx.message();
}

TEST(XrLayerSim, ManifestWithAMissingLibraryNamesTheRuntimeAndTheLibrary) {
    SimEnvironment env;
    const std::filesystem::path manifest = env.dir() / "ghost.json";
    std::ofstream(manifest) << R"({ "file_format_version": "1.0.0",
      "runtime": { "name": "Ghost Runtime", "library_path": "./libghost_runtime.so" } })";
    ::setenv("XR_RUNTIME_JSON", manifest.c_str(), 1);
    xr::ContextOptions options;
    options.headless = true;
    core::Result<std::unique_ptr<xr::Context>> ctx = xr::Context::create(options);
    ASSERT_FALSE(ctx);
    EXPECT_NE(ctx.message().find("'Ghost Runtime'"), std::string::npos) << ctx.message();
    EXPECT_NE(ctx.message().find(manifest.string()), std::string::npos) << ctx.message();
    EXPECT_NE(ctx.message().find("libghost_runtime.so not found"), std::string::npos) << ctx.message();
    EXPECT_NE(ctx.message().find("--runtime"), std::string::npos) << ctx.message();
}

TEST(XrLayerSim, DisabledBindsStayInvalid) {
    SimEnvironment env;
    env.setMotion(motionText());
    xr::ContextOptions options;
    options.binds.aim = false;
    options.binds.trackerBinds[static_cast<size_t>(*xr::trackerRoleOf(core::BindPoint::Waist))] =
        core::BindPoint::Chest;  // remap
    auto ctx = makeHeadless(options);
    ASSERT_NE(ctx, nullptr);
    Driver d(*ctx);
    ASSERT_TRUE(d.runUntil([&] { return d.frames.size() >= 5; }, 200));
    const core::Rig& rig = d.frames.back().rig;
    EXPECT_FALSE(rig[core::BindPoint::LeftAim].positionValid);
    EXPECT_FALSE(rig[core::BindPoint::RightAim].positionValid);
    EXPECT_TRUE(rig[core::BindPoint::LeftHand].usable());
    // The waist tracker now fills "Chest"; "Waist" is unbound.
    EXPECT_TRUE(rig[core::BindPoint::Chest].usable());
    EXPECT_FALSE(rig[core::BindPoint::Waist].positionValid);
}

// The per-frame path (poll without events, wait, begin, sync + locate binds, views, end) makes no
// heap allocation in steady state. Allocations made inside the simulated runtime's own functions
// are counted apart (they are the runtime's business, not the layer's) and printed.
TEST(XrLayerSim, SteadyStateFramesDoNotAllocateInTheLayer) {
    SimEnvironment env;
    env.setMotion(motionText());
    auto ctx = makeHeadless();
    ASSERT_NE(ctx, nullptr);
    core::Rig rig;
    xr::FrameInput input;
    int frames = 0;
    auto frame = [&] {
        ctx->pollEvents();
        if (!ctx->isRunning()) return;
        const xr::FrameTiming t = ctx->waitFrame();
        ctx->beginFrame();
        ctx->syncInput(t, rig, input);
        ctx->locateViews(t);
        ctx->endFrame(nullptr);
        ++frames;
    };
    for (int i = 0; i < 400 && frames < 30; ++i) frame();  // warm up: states settle, profiles bound
    ASSERT_GE(frames, 30);
    ASSERT_TRUE(input.focused);
    xrtest::startCountingAllocations();
    for (int i = 0; i < 100; ++i) frame();
    const xrtest::AllocationTally tally = xrtest::stopCountingAllocations();
    EXPECT_EQ(tally.outsideRuntime(), 0u);
    std::printf("100 frames: %llu allocations inside the simulated runtime, %llu in the layer\n",
                static_cast<unsigned long long>(tally.insideRuntime),
                static_cast<unsigned long long>(tally.outsideRuntime()));
    EXPECT_GE(frames, 130);
    EXPECT_TRUE(rig[core::BindPoint::Head].usable());
}

// The tally above is only worth something if it sees allocations on both sides.
TEST(XrLayerSim, AllocationTallySeesTheLayerAndTheRuntime) {
    SimEnvironment env;
    env.setMotion(motionText());
    xrtest::startCountingAllocations();
    auto ctx = makeHeadless();  // the layer allocates (vectors, strings) and so does the runtime (instance state)
    const xrtest::AllocationTally tally = xrtest::stopCountingAllocations();
    ASSERT_NE(ctx, nullptr);
    EXPECT_GT(tally.outsideRuntime(), 0u);
    EXPECT_GT(tally.insideRuntime, 0u);
}

TEST(XrLayerSim, StageFloorSpaceGivesTheScriptedPoses) {
    SimEnvironment env;
    env.setMotion(motionText());
    xr::ContextOptions options;
    options.floorSpace = xr::FloorSpace::Stage;
    auto ctx = makeHeadless(options);
    ASSERT_NE(ctx, nullptr);
    EXPECT_STREQ(ctx->floorSpaceKind(), "STAGE");
    Driver d(*ctx);
    ASSERT_TRUE(d.runUntil([&] { return d.frames.size() >= 20; }, 300));
    const int64_t t0 = d.frames[0].timing.predictedDisplayTime - kPeriod90;
    for (const FrameRecord& f : d.frames) {
        const double t = static_cast<double>(f.timing.predictedDisplayTime - t0) * 1e-9;
        const float u = static_cast<float>(t);
        expectPose(f.rig[core::BindPoint::Head], lerp({0, 1.6f, 0}, {0.5f, 1.7f, -0.2f}, u),
                   core::quatFromEulerDegrees({0, 30.0f * u, 0}), "HMD", t);
    }
}

// Without a floor-level space the layer takes LOCAL and puts the floor 1.6 m below the first head
// pose it sees. The sim's LOCAL origin is the head at motion time 0 (yaw 0 here).
TEST(XrLayerSim, LocalFloorEstimateIsOnePointSixMetresBelowTheFirstHeadPose) {
    SimEnvironment env;
    env.setMotion(R"(version = 1
[[device]]
name = "head"
keys = [ { t = 0.0, position = [0.3, 1.5, 0.2] }, { t = 1.0, position = [0.4, 1.8, 0.2] } ]
)");
    xr::ContextOptions options;
    options.floorSpace = xr::FloorSpace::LocalEstimate;
    auto ctx = makeHeadless(options);
    ASSERT_NE(ctx, nullptr);
    EXPECT_STREQ(ctx->floorSpaceKind(), "LOCAL-1.6m");
    Driver d(*ctx);
    ASSERT_TRUE(d.runUntil([&] { return d.frames.size() >= 20; }, 300));
    const int64_t t0 = d.frames[0].timing.predictedDisplayTime - kPeriod90;
    auto scripted = [](double t) { return lerp({0.3f, 1.5f, 0.2f}, {0.4f, 1.8f, 0.2f}, static_cast<float>(t)); };
    const double t1 = static_cast<double>(d.frames[0].timing.predictedDisplayTime - t0) * 1e-9;
    for (const FrameRecord& f : d.frames) {
        const double t = static_cast<double>(f.timing.predictedDisplayTime - t0) * 1e-9;
        const core::Vec3 p = scripted(t);
        const core::Vec3 expected{p.x - 0.3f, 1.6f + (p.y - scripted(t1).y), p.z - 0.2f};
        expectPose(f.rig[core::BindPoint::Head], expected, core::kIdentityQuat, "HMD", t);
    }
}

// Calls out of order or with bad arguments come back as false / an error, never a crash.
TEST(XrLayerSim, MisuseIsReportedNotFatal) {
    SimEnvironment env;
    xr::ContextOptions options;
    options.headless = true;
    core::Result<std::unique_ptr<xr::Context>> created = xr::Context::create(options);
    ASSERT_TRUE(created) << created.message();
    xr::Context& ctx = *created.value();
    // No session yet.
    EXPECT_FALSE(ctx.isRunning());
    EXPECT_FALSE(ctx.waitFrame().valid);
    EXPECT_FALSE(ctx.beginFrame());
    EXPECT_FALSE(ctx.endFrame(nullptr));
    EXPECT_EQ(ctx.acquireImage(0), -1);
    core::Rig rig;
    xr::FrameInput input;
    EXPECT_FALSE(ctx.syncInput(xr::FrameTiming{}, rig, input));
    EXPECT_FALSE(ctx.locateViews(xr::FrameTiming{}).valid);
    // A headless context has no Vulkan binding.
    core::Status s = ctx.beginSession({});
    ASSERT_FALSE(s);
    EXPECT_NE(s.message().find("headless"), std::string::npos) << s.message();
    EXPECT_FALSE(ctx.vulkanRequirements());
    VkInstance vk = VK_NULL_HANDLE;
    EXPECT_FALSE(ctx.createVulkanInstance(VkInstanceCreateInfo{}, &vk));

    ASSERT_TRUE(ctx.beginHeadlessSession());
    s = ctx.beginHeadlessSession();
    ASSERT_FALSE(s);
    EXPECT_NE(s.message().find("exists already"), std::string::npos) << s.message();
    Driver d(ctx);
    ASSERT_TRUE(d.runUntil([&] { return d.frames.size() >= 2; }, 200));
    // Headless: no swapchains; eyes out of range; endFrame without beginFrame.
    EXPECT_EQ(ctx.acquireImage(0), -1);
    EXPECT_EQ(ctx.acquireImage(7), -1);
    EXPECT_FALSE(ctx.releaseImage(-1));
    EXPECT_FALSE(ctx.endFrame(nullptr));
    // Calling out of order reaches the runtime, which refuses (XR_ERROR_CALL_ORDER_INVALID); the
    // check macro records the call and where it was made.
    ASSERT_TRUE(ctx.waitFrame().valid);
    ASSERT_TRUE(ctx.beginFrame());
    EXPECT_FALSE(ctx.beginFrame());  // a second xrBeginFrame without xrWaitFrame
    EXPECT_NE(ctx.lastErrorMessage().find("xrBeginFrame"), std::string::npos) << ctx.lastErrorMessage();
    EXPECT_NE(ctx.lastErrorMessage().find("XR_ERROR_CALL_ORDER_INVALID"), std::string::npos) << ctx.lastErrorMessage();
    EXPECT_NE(ctx.lastErrorMessage().find("context_frame.cpp:"), std::string::npos)
        << ctx.lastErrorMessage();       // the frame part of the layer
    EXPECT_TRUE(ctx.endFrame(nullptr));  // the frame begun first can still end
}

TEST(XrLayerSim, NoRuntimeConfiguredSaysSoAndHowToChooseOne) {
    if (std::filesystem::exists("/etc/openxr/1/active_runtime.json"))
        GTEST_SKIP() << "this machine has a system runtime";
    SimEnvironment env;
    ::unsetenv("XR_RUNTIME_JSON");
    ::setenv("HOME", env.dir().c_str(), 1);
    ::setenv("XDG_CONFIG_HOME", (env.dir() / "config").c_str(), 1);
    ::setenv("XDG_CONFIG_DIRS", (env.dir() / "etcxdg").c_str(), 1);
    xr::ContextOptions options;
    options.headless = true;
    core::Result<std::unique_ptr<xr::Context>> ctx = xr::Context::create(options);
    ASSERT_FALSE(ctx);
    EXPECT_NE(ctx.message().find("none configured"), std::string::npos) << ctx.message();
    EXPECT_NE(ctx.message().find("--runtime"), std::string::npos) << ctx.message();
}

// The loader reads XR_RUNTIME_JSON again at the next Context::create once no instance is left
// (what a program's start-up sets, here set by the test itself); requireRuntime says which one
// that is, and never changes it.
TEST(XrLayerSim, TheLoaderReadsXrRuntimeJsonAtEachContextAndRequireRuntimeOnlyChecks) {
    SimEnvironment env;
    { ASSERT_NE(makeHeadless(), nullptr); }
    const std::filesystem::path ghost = env.dir() / "ghost.json";
    std::ofstream(ghost) << R"({ "file_format_version": "1.0.0", "runtime": { "library_path": "./libghost.so" } })";
    EXPECT_FALSE(xr::requireRuntime(ghost.string()));  // the environment names the sim
    ::setenv("XR_RUNTIME_JSON", ghost.c_str(), 1);
    core::Result<xr::RuntimeInfo> sel = xr::requireRuntime(ghost.string());
    ASSERT_TRUE(sel) << sel.message();
    xr::ContextOptions options;
    options.headless = true;
    core::Result<std::unique_ptr<xr::Context>> ctx = xr::Context::create(options);
    ASSERT_FALSE(ctx);
    EXPECT_NE(ctx.message().find(ghost.string()), std::string::npos) << ctx.message();
    EXPECT_FALSE(xr::requireRuntime("sim"));  // the environment names the ghost now
    // And back to the simulated runtime.
    ::setenv("XR_RUNTIME_JSON", POSESYNTH_SIM_MANIFEST_PATH, 1);
    ASSERT_TRUE(xr::requireRuntime("sim"));
    EXPECT_NE(makeHeadless(), nullptr);
}

// Each suggested profile on its own: the runtime binds it, and the trigger ramp arrives through it.
TEST(XrLayerSim, EverySuggestedProfileBindsOnItsOwn) {
    for (xr::InteractionProfile only :
         {xr::InteractionProfile::KhrSimple, xr::InteractionProfile::MicrosoftMotion,
          xr::InteractionProfile::OculusTouch, xr::InteractionProfile::ValveIndex, xr::InteractionProfile::HtcVive}) {
        SCOPED_TRACE(std::string(xr::interactionProfileName(only)));
        SimEnvironment env;
        env.setMotion(motionText());
        xr::ContextOptions options;
        options.binds.profiles.fill(false);
        options.binds.profiles[static_cast<size_t>(only)] = true;
        auto ctx = makeHeadless(options);
        ASSERT_NE(ctx, nullptr);
        Driver d(*ctx);
        ASSERT_TRUE(d.runUntil([&] { return d.frames.size() >= 30; }, 300));
        const FrameRecord& f = d.frames.back();
        ASSERT_TRUE(f.input.focused);
        EXPECT_EQ(f.input.hands[0].profile, only);
        EXPECT_EQ(f.input.hands[1].profile, only);
        EXPECT_TRUE(f.rig[core::BindPoint::LeftHand].usable());
        EXPECT_TRUE(f.rig[core::BindPoint::LeftAim].usable());
        if (only != xr::InteractionProfile::KhrSimple) {
            const int64_t t0 = d.frames[0].timing.predictedDisplayTime - kPeriod90;
            const double t = static_cast<double>(f.timing.predictedDisplayTime - t0) * 1e-9;
            EXPECT_NEAR(f.rig.controllers[1].trigger, t, 1e-4);
        }
    }
}

// The other calibrate gestures: a menu click (Touch's left menu button) and both triggers pressed.
TEST(XrLayerSim, CalibrateGesturesFireOnceOnTheirEdge) {
    struct Case {
        xr::CalibrateGesture gesture;
        double firesAt;  // < 0: never
    };
    for (const Case c : {Case{xr::CalibrateGesture::MenuClick, 0.3}, Case{xr::CalibrateGesture::BothTriggers, 0.75},
                         Case{xr::CalibrateGesture::None, -1.0}}) {
        SCOPED_TRACE(static_cast<int>(c.gesture));
        SimEnvironment env;
        env.setMotion(R"(version = 1
[[input]]
name = "left_hand"
keys = [ { t = 0.0, trigger = 0.0, menu = false }, { t = 0.3, trigger = 0.3, menu = true }, { t = 1.0, trigger = 1.0 } ]
[[input]]
name = "right_hand"
keys = [ { t = 0.0, trigger = 0.0 }, { t = 1.0, trigger = 1.0 } ]
)");
        xr::ContextOptions options;
        options.binds.profiles.fill(false);
        options.binds.profiles[static_cast<size_t>(xr::InteractionProfile::OculusTouch)] = true;
        options.binds.calibrate = c.gesture;
        auto ctx = makeHeadless(options);
        ASSERT_NE(ctx, nullptr);
        Driver d(*ctx);
        ASSERT_TRUE(d.runUntil([&] { return d.frames.size() >= 100; }, 500));
        const int64_t t0 = d.frames[0].timing.predictedDisplayTime - kPeriod90;
        std::vector<double> fired;
        for (const FrameRecord& f : d.frames)
            if (f.input.calibrate) fired.push_back(static_cast<double>(f.timing.predictedDisplayTime - t0) * 1e-9);
        if (c.firesAt < 0.0) {
            EXPECT_TRUE(fired.empty());
        } else {
            ASSERT_EQ(fired.size(), 1u);
            EXPECT_GE(fired[0], c.firesAt - 1e-6);
            EXPECT_LT(fired[0], c.firesAt + 1.5 / 90.0);  // the first frame at or after the edge
        }
    }
}

// ---- time on runtimes whose XrTime is not CLOCK_MONOTONIC -----------------------------------

namespace {

int64_t hostNowNs() {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return int64_t(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

}  // namespace

TEST(XrLayerSim, OffsetClockIsConvertedToTheHostMonotonicClock) {
    SimEnvironment env;  // fixed step: XrTime of frame n is t0 + (n + 1) period exactly
    ::setenv("POSESYNTH_SIM_CLOCK", "offset", 1);
    // 10^8 s: far from any CLOCK_MONOTONIC value this machine can have, so mistaking one clock
    // for the other is off by years.
    ::setenv("POSESYNTH_SIM_CLOCK_OFFSET_MS", "100000000000", 1);
    constexpr int64_t kOffset = int64_t(100'000'000) * 1'000'000'000;
    const int64_t before = hostNowNs();
    auto ctx = makeHeadless();
    const int64_t after = hostNowNs();
    ASSERT_NE(ctx, nullptr);
    EXPECT_TRUE(ctx->extensionEnabled("XR_KHR_convert_timespec_time"));
    EXPECT_EQ(ctx->hostClockMissing(), nullptr);
    Driver d(*ctx);
    ASSERT_TRUE(d.runUntil([&] { return d.frames.size() >= 10; }, 100)) << ctx->lastErrorMessage();
    const int64_t first = d.frames[0].timing.predictedDisplayTime;
    for (size_t i = 0; i < d.frames.size(); ++i) {
        const xr::FrameTiming& t = d.frames[i].timing;
        ASSERT_TRUE(t.hostTimeValid) << (t.hostTimeMissing ? t.hostTimeMissing : "");
        EXPECT_EQ(t.hostTimeMissing, nullptr);
        // XrTime counts from the offset at instance start.
        const int64_t sinceStart = t.predictedDisplayTime - kOffset;
        EXPECT_EQ(t.predictedDisplayTime - first, int64_t(i) * kPeriod90);
        EXPECT_GT(sinceStart, 0);
        EXPECT_LT(sinceStart, int64_t(3600) * 1'000'000'000);
        // On the host clock that is the instance's creation (between `before` and `after`) plus
        // the same time since the start: the conversion removes exactly the offset.
        EXPECT_GE(t.predictedDisplayHostNs - sinceStart, before) << "frame " << i;
        EXPECT_LE(t.predictedDisplayHostNs - sinceStart, after) << "frame " << i;
        // And it is exact both ways.
        int64_t back = 0;
        ASSERT_TRUE(ctx->hostNsToXrTime(t.predictedDisplayHostNs, back));
        EXPECT_EQ(back, t.predictedDisplayTime);
    }
}

TEST(XrLayerSim, WithoutTheConvertExtensionHostTimeIsMissingWithTheReason) {
    SimEnvironment env;
    ::setenv("POSESYNTH_SIM_CLOCK", "offset", 1);
    ::setenv("POSESYNTH_SIM_HIDE_EXTENSIONS", "XR_KHR_convert_timespec_time", 1);
    auto ctx = makeHeadless();
    ASSERT_NE(ctx, nullptr);
    EXPECT_FALSE(ctx->extensionEnabled("XR_KHR_convert_timespec_time"));
    ASSERT_NE(ctx->hostClockMissing(), nullptr);
    EXPECT_NE(std::string(ctx->hostClockMissing()).find("XR_KHR_convert_timespec_time"), std::string::npos);
    int64_t host = 0;
    EXPECT_FALSE(ctx->xrTimeToHostNs(1'000'000'000, host));
    Driver d(*ctx);
    ASSERT_TRUE(d.runUntil([&] { return d.frames.size() >= 3; }, 100)) << ctx->lastErrorMessage();
    for (const FrameRecord& f : d.frames) {
        EXPECT_FALSE(f.timing.hostTimeValid);
        ASSERT_NE(f.timing.hostTimeMissing, nullptr);
        EXPECT_STREQ(f.timing.hostTimeMissing, ctx->hostClockMissing());
    }
}

TEST(XrLayerSim, HiddenExtensionsAreReportedAsMissingFeatures) {
    SimEnvironment env;
    ::setenv("POSESYNTH_SIM_HIDE_EXTENSIONS", "XR_HTCX_vive_tracker_interaction, XR_EXT_hand_tracking", 1);
    auto ctx = makeHeadless();
    ASSERT_NE(ctx, nullptr);
    ASSERT_NE(ctx->trackersMissing(), nullptr);
    EXPECT_NE(std::string(ctx->trackersMissing()).find("XR_HTCX_vive_tracker_interaction"), std::string::npos);
    ASSERT_NE(ctx->handTrackingMissing(), nullptr);
    EXPECT_NE(std::string(ctx->handTrackingMissing()).find("XR_EXT_hand_tracking"), std::string::npos);

    SimEnvironment all;  // nothing hidden
    ctx.reset();
    auto full = makeHeadless();
    ASSERT_NE(full, nullptr);
    EXPECT_EQ(full->trackersMissing(), nullptr);
    EXPECT_EQ(full->handTrackingMissing(), nullptr);
    // Features the experiment does not ask for are never missing.
    full.reset();
    ::setenv("POSESYNTH_SIM_HIDE_EXTENSIONS", "XR_HTCX_vive_tracker_interaction", 1);
    xr::ContextOptions noTrackers;
    noTrackers.binds.trackers = false;
    auto without = makeHeadless(noTrackers);
    ASSERT_NE(without, nullptr);
    EXPECT_EQ(without->trackersMissing(), nullptr);
}

TEST(XrLayerSim, UnknownHiddenExtensionFailsInstanceCreation) {
    SimEnvironment env;
    ::setenv("POSESYNTH_SIM_HIDE_EXTENSIONS", "XR_NOT_an_extension", 1);
    xr::ContextOptions options;
    options.headless = true;
    auto ctx = xr::Context::create(options);
    EXPECT_FALSE(ctx);
}

// A runtime without a compositor (Monado's XR_MND_headless): xrWaitFrame returns at once with
// shouldRender = false and time 0, and xrBeginFrame answers XR_ERROR_CALL_ORDER_INVALID.
TEST(XrLayerSim, HeadlessSessionWithoutARuntimeFrameLoopIsPacedByTheLayer) {
    SimEnvironment env;
    ::unsetenv("POSESYNTH_SIM_FIXED_STEP");
    ::setenv("POSESYNTH_SIM_HEADLESS_FRAMES", "none", 1);
    ::setenv("POSESYNTH_SIM_CLOCK", "offset", 1);
    // The head walks along x at 0.5 m/s for 100 s: long enough for a loaded machine.
    env.setMotion(
        "version = 1\n[[device]]\nname = \"head\"\nkeys = [ { t = 0.0, position = [0, 1.6, 0] },\n"
        "         { t = 100.0, position = [50, 1.6, 0] } ]\n");
    auto ctx = makeHeadless();
    ASSERT_NE(ctx, nullptr);
    Driver d(*ctx);
    const int64_t start = hostNowNs();
    ASSERT_TRUE(d.runUntil([&] { return d.frames.size() >= 12; }, 200)) << ctx->lastErrorMessage();
    const int64_t elapsed = hostNowNs() - start;
    EXPECT_TRUE(ctx->pacedByLayer());
    EXPECT_EQ(ctx->stats().failedCalls, 0u) << ctx->lastErrorMessage();
    EXPECT_TRUE(ctx->lastErrorMessage().empty()) << ctx->lastErrorMessage();
    EXPECT_EQ(ctx->stats().framesBegun, d.frames.size());
    EXPECT_EQ(ctx->stats().framesEnded, d.frames.size());
    // Paced at the default 90 Hz instead of spinning: 12 frames take at least 11 periods.
    EXPECT_GE(elapsed, 11 * kPeriod90 - 2'000'000);
    int64_t t0 = 0;
    for (size_t i = 0; i < d.frames.size(); ++i) {
        const FrameRecord& f = d.frames[i];
        EXPECT_TRUE(f.timing.timeFromClock);
        EXPECT_FALSE(f.timing.shouldRender);
        EXPECT_FALSE(f.timing.hostTimeValid);  // a time the layer made up is no display time
        ASSERT_NE(f.timing.hostTimeMissing, nullptr);
        // The time is on the runtime's (offset) clock, so binds are located where the motion is.
        if (i > 0) {
            EXPECT_GT(f.timing.predictedDisplayTime, d.frames[i - 1].timing.predictedDisplayTime);
        }
        ASSERT_TRUE(f.rig[core::BindPoint::Head].usable()) << "frame " << i;
        if (i == 0) t0 = f.timing.predictedDisplayTime;
    }
    // The head moves along x at 0.5 m/s of motion time: the poses were located at those times.
    const FrameRecord& last = d.frames.back();
    const double dt = double(last.timing.predictedDisplayTime - t0) * 1e-9;
    EXPECT_NEAR(
        last.rig[core::BindPoint::Head].pose.position.x - d.frames[0].rig[core::BindPoint::Head].pose.position.x,
        0.5 * dt, 1e-3);
    // Exit works without a frame loop too.
    ASSERT_TRUE(ctx->requestExit());
    ASSERT_TRUE(d.runUntil([&] { return d.exitRequested; }, 100)) << ctx->lastErrorMessage();
}
