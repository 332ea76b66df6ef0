// xr/sim through the real Khronos loader: raw OpenXR calls, headless sessions.
#include "allocation_counter.hpp"
#include "sim_test_support.hpp"

#include <cmath>
#include <cstring>
#include <thread>

#define XR_USE_TIMESPEC
#include <openxr/openxr_platform.h>

using simtest::SimTest;

namespace {

constexpr float kPi = 3.14159265358979f;

// q = Rz * Ry * Rx (fixed axes X, then Y, then Z), degrees; returns x, y, z, w.
XrQuaternionf eulerXYZ(float xDeg, float yDeg, float zDeg) {
    auto axis = [](float ax, float ay, float az, float deg) {
        const float h = deg * kPi / 360.0f;
        return XrQuaternionf{ax * std::sin(h), ay * std::sin(h), az * std::sin(h), std::cos(h)};
    };
    auto mul = [](XrQuaternionf a, XrQuaternionf b) {
        return XrQuaternionf{a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y, a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x,
                             a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w, a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z};
    };
    return mul(axis(0, 0, 1, zDeg), mul(axis(0, 1, 0, yDeg), axis(1, 0, 0, xDeg)));
}

float quatAngleDeg(XrQuaternionf a, XrQuaternionf b) {
    const float d = std::abs(a.x * b.x + a.y * b.y + a.z * b.z + a.w * b.w);
    return 2.0f * std::acos(std::min(1.0f, d)) * 180.0f / kPi;
}

const char* kWalk = R"(version = 1
[[device]]
name = "head"
keys = [ { t = 0.0, position = [0, 1.6, 0], rotation = [1, 0, 0, 0] },
         { t = 1.0, position = [1.0, 1.7, -2.0], rotation = [0, 90, 0] } ]
[[device]]
name = "left_hand"
keys = [ { t = 0.0, position = [-0.3, 1.0, -0.2] } ]
[[device]]
name = "waist"
keys = [ { t = 0.0, position = [0, 1.0, 0] }, { t = 0.5, position = [0, 0.9, 0], tracked = false } ]
[[input]]
name = "right_hand"
keys = [ { t = 0.0, trigger = 0.0, a = false }, { t = 1.0, trigger = 1.0, a = true } ]
)";

}  // namespace

TEST_F(SimTest, InstanceSystemAndViewProperties) {
    uint32_t count = 0;
    ASSERT_EQ(xrEnumerateInstanceExtensionProperties(nullptr, 0, &count, nullptr), XR_SUCCESS);
    std::vector<XrExtensionProperties> exts(count, {XR_TYPE_EXTENSION_PROPERTIES});
    ASSERT_EQ(xrEnumerateInstanceExtensionProperties(nullptr, count, &count, exts.data()), XR_SUCCESS);
    std::vector<std::string> names;
    for (auto& e : exts) names.push_back(e.extensionName);
    for (const char* want : {"XR_KHR_vulkan_enable2", "XR_MND_headless", "XR_KHR_convert_timespec_time",
                             "XR_HTCX_vive_tracker_interaction", "XR_EXT_hand_tracking", "XR_EXT_local_floor"})
        EXPECT_NE(std::find(names.begin(), names.end(), want), names.end()) << want;

    setenv("POSESYNTH_SIM_RESOLUTION", "640x480", 1);
    ASSERT_EQ(createInstance({XR_MND_HEADLESS_EXTENSION_NAME, XR_EXT_HAND_TRACKING_EXTENSION_NAME}), XR_SUCCESS);
    XrInstanceProperties ip{XR_TYPE_INSTANCE_PROPERTIES};
    ASSERT_EQ(xrGetInstanceProperties(instance_, &ip), XR_SUCCESS);
    EXPECT_STREQ(ip.runtimeName, "PoseSynth simulated runtime");

    XrSystemGetInfo gi{XR_TYPE_SYSTEM_GET_INFO};
    gi.formFactor = XR_FORM_FACTOR_HANDHELD_DISPLAY;
    XrSystemId id = 0;
    EXPECT_EQ(xrGetSystem(instance_, &gi, &id), XR_ERROR_FORM_FACTOR_UNSUPPORTED);
    const XrSystemId sys = system();
    XrSystemHandTrackingPropertiesEXT hand{XR_TYPE_SYSTEM_HAND_TRACKING_PROPERTIES_EXT};
    XrSystemProperties sp{XR_TYPE_SYSTEM_PROPERTIES, &hand};
    ASSERT_EQ(xrGetSystemProperties(instance_, sys, &sp), XR_SUCCESS);
    EXPECT_EQ(hand.supportsHandTracking, XR_TRUE);
    EXPECT_EQ(sp.trackingProperties.positionTracking, XR_TRUE);
    EXPECT_EQ(xrGetSystemProperties(instance_, sys + 7, &sp), XR_ERROR_SYSTEM_INVALID);

    uint32_t n = 0;
    ASSERT_EQ(xrEnumerateViewConfigurations(instance_, sys, 0, &n, nullptr), XR_SUCCESS);
    ASSERT_EQ(n, 1u);
    XrViewConfigurationType vct{};
    ASSERT_EQ(xrEnumerateViewConfigurations(instance_, sys, 1, &n, &vct), XR_SUCCESS);
    EXPECT_EQ(vct, XR_VIEW_CONFIGURATION_TYPE_PRIMARY_STEREO);
    XrViewConfigurationView views[2] = {{XR_TYPE_VIEW_CONFIGURATION_VIEW}, {XR_TYPE_VIEW_CONFIGURATION_VIEW}};
    EXPECT_EQ(xrEnumerateViewConfigurationViews(instance_, sys, vct, 1, &n, views), XR_ERROR_SIZE_INSUFFICIENT);
    ASSERT_EQ(xrEnumerateViewConfigurationViews(instance_, sys, vct, 2, &n, views), XR_SUCCESS);
    EXPECT_EQ(views[1].recommendedImageRectWidth, 640u);
    EXPECT_EQ(views[1].recommendedImageRectHeight, 480u);
    XrEnvironmentBlendMode mode{};
    ASSERT_EQ(xrEnumerateEnvironmentBlendModes(instance_, sys, vct, 1, &n, &mode), XR_SUCCESS);
    EXPECT_EQ(mode, XR_ENVIRONMENT_BLEND_MODE_OPAQUE);

    char buffer[XR_MAX_RESULT_STRING_SIZE];
    ASSERT_EQ(xrResultToString(instance_, XR_ERROR_SESSION_NOT_STOPPING, buffer), XR_SUCCESS);
    EXPECT_STREQ(buffer, "XR_ERROR_SESSION_NOT_STOPPING");
    char sbuf[XR_MAX_STRUCTURE_NAME_SIZE];
    ASSERT_EQ(xrStructureTypeToString(instance_, XR_TYPE_FRAME_STATE, sbuf), XR_SUCCESS);
    EXPECT_STREQ(sbuf, "XR_TYPE_FRAME_STATE");

    XrPath p = path("/user/hand/left");
    char ps[64];
    uint32_t len = 0;
    ASSERT_EQ(xrPathToString(instance_, p, sizeof(ps), &len, ps), XR_SUCCESS);
    EXPECT_STREQ(ps, "/user/hand/left");
    EXPECT_EQ(path("/user/hand/left"), p);
    XrPath bad = 0;
    EXPECT_EQ(xrStringToPath(instance_, "/User/Hand", &bad), XR_ERROR_PATH_FORMAT_INVALID);
    EXPECT_EQ(xrStringToPath(instance_, "/user//hand", &bad), XR_ERROR_PATH_FORMAT_INVALID);
    EXPECT_EQ(xrPathToString(instance_, 987654, sizeof(ps), &len, ps), XR_ERROR_PATH_INVALID);
}

TEST_F(SimTest, UnknownExtensionAndUnavailableRuntime) {
    XrInstance inst = XR_NULL_HANDLE;
    EXPECT_EQ(createInstance({"XR_FAKE_not_an_extension"}, &inst), XR_ERROR_EXTENSION_NOT_PRESENT);
    setenv("POSESYNTH_SIM_UNAVAILABLE", "1", 1);
    EXPECT_EQ(createInstance({}, &inst), XR_ERROR_RUNTIME_UNAVAILABLE);
    unsetenv("POSESYNTH_SIM_UNAVAILABLE");
    setenv("POSESYNTH_SIM_RESOLUTION", "big", 1);
    EXPECT_EQ(createInstance({}, &inst), XR_ERROR_INITIALIZATION_FAILED);
    unsetenv("POSESYNTH_SIM_RESOLUTION");
    setMotion("version = 1\n[[device]]\nname = \"head\"\nkeys = [ { t = -1.0, position = [0, 1, 0] } ]\n");
    EXPECT_EQ(createInstance({}, &inst), XR_ERROR_INITIALIZATION_FAILED);  // stderr names motion.toml:4
    unsetenv("POSESYNTH_SIM_MOTION");
    ASSERT_EQ(createInstance({}), XR_SUCCESS);
    // Extension functions exist only when enabled.
    PFN_xrVoidFunction fn = nullptr;
    EXPECT_EQ(xrGetInstanceProcAddr(instance_, "xrCreateHandTrackerEXT", &fn), XR_ERROR_FUNCTION_UNSUPPORTED);
    EXPECT_EQ(fn, nullptr);
    EXPECT_EQ(xrGetInstanceProcAddr(instance_, "xrNotAFunction", &fn), XR_ERROR_FUNCTION_UNSUPPORTED);
    // Without XR_MND_headless and without a graphics binding there is no session.
    XrSessionCreateInfo si{XR_TYPE_SESSION_CREATE_INFO};
    si.systemId = system();
    EXPECT_EQ(xrCreateSession(instance_, &si, &session_), XR_ERROR_GRAPHICS_DEVICE_INVALID);
}

TEST_F(SimTest, HeadlessSessionStatesInSpecOrder) {
    ASSERT_EQ(createInstance(), XR_SUCCESS);
    ASSERT_EQ(createHeadlessSession(), XR_SUCCESS);
    EXPECT_EQ(pollStates(), (std::vector<XrSessionState>{XR_SESSION_STATE_IDLE, XR_SESSION_STATE_READY}));
    // Call-order errors before the session runs.
    XrFrameState fs{XR_TYPE_FRAME_STATE};
    EXPECT_EQ(xrWaitFrame(session_, nullptr, &fs), XR_ERROR_SESSION_NOT_RUNNING);
    EXPECT_EQ(xrEndSession(session_), XR_ERROR_SESSION_NOT_RUNNING);
    EXPECT_EQ(xrRequestExitSession(session_), XR_ERROR_SESSION_NOT_RUNNING);
    ASSERT_EQ(beginSession(), XR_SUCCESS);
    EXPECT_EQ(beginSession(), XR_ERROR_SESSION_RUNNING);
    XrFrameBeginInfo bi{XR_TYPE_FRAME_BEGIN_INFO};
    EXPECT_EQ(xrBeginFrame(session_, &bi), XR_ERROR_CALL_ORDER_INVALID);
    XrFrameEndInfo ei{XR_TYPE_FRAME_END_INFO};
    ei.displayTime = 1;
    ei.environmentBlendMode = XR_ENVIRONMENT_BLEND_MODE_OPAQUE;
    EXPECT_EQ(xrEndFrame(session_, &ei), XR_ERROR_CALL_ORDER_INVALID);
    EXPECT_EQ(xrEndSession(session_), XR_ERROR_SESSION_NOT_STOPPING);

    const XrFrameState first = frame();
    EXPECT_GT(first.predictedDisplayTime, 0);
    EXPECT_EQ(first.shouldRender, XR_FALSE);  // SYNCHRONIZED, not yet visible
    const XrFrameState second = frame();
    EXPECT_EQ(second.shouldRender, XR_TRUE);
    EXPECT_EQ(pollStates(), (std::vector<XrSessionState>{XR_SESSION_STATE_SYNCHRONIZED, XR_SESSION_STATE_VISIBLE,
                                                         XR_SESSION_STATE_FOCUSED}));
    // A second xrBeginFrame without xrEndFrame discards the first.
    XrFrameWaitInfo wi{XR_TYPE_FRAME_WAIT_INFO};
    ASSERT_EQ(xrWaitFrame(session_, &wi, &fs), XR_SUCCESS);
    ASSERT_EQ(xrBeginFrame(session_, &bi), XR_SUCCESS);
    ASSERT_EQ(xrWaitFrame(session_, &wi, &fs), XR_SUCCESS);
    EXPECT_EQ(xrBeginFrame(session_, &bi), XR_FRAME_DISCARDED);
    ei.displayTime = fs.predictedDisplayTime;
    EXPECT_EQ(xrEndFrame(session_, &ei), XR_SUCCESS);

    ASSERT_EQ(xrRequestExitSession(session_), XR_SUCCESS);
    EXPECT_EQ(pollStates(), (std::vector<XrSessionState>{XR_SESSION_STATE_VISIBLE, XR_SESSION_STATE_SYNCHRONIZED,
                                                         XR_SESSION_STATE_STOPPING}));
    ASSERT_EQ(xrEndSession(session_), XR_SUCCESS);
    EXPECT_EQ(pollStates(), (std::vector<XrSessionState>{XR_SESSION_STATE_IDLE, XR_SESSION_STATE_EXITING}));
    EXPECT_EQ(xrWaitFrame(session_, &wi, &fs), XR_ERROR_SESSION_NOT_RUNNING);
}

TEST_F(SimTest, FixedStepTimesAreExact) {
    setenv("POSESYNTH_SIM_REFRESH_HZ", "72", 1);
    ASSERT_EQ(createInstance({XR_MND_HEADLESS_EXTENSION_NAME, XR_KHR_CONVERT_TIMESPEC_TIME_EXTENSION_NAME}), XR_SUCCESS);
    ASSERT_EQ(createHeadlessSession(), XR_SUCCESS);
    ASSERT_EQ(beginSession(), XR_SUCCESS);
    const XrTime period = std::llround(1e9 / 72.0);
    const XrFrameState f0 = frame();
    EXPECT_EQ(f0.predictedDisplayPeriod, period);
    const XrTime t0 = f0.predictedDisplayTime - period;
    for (int n = 1; n < 200; ++n) {
        const XrFrameState f = frame();
        ASSERT_EQ(f.predictedDisplayTime, t0 + (n + 1) * period) << "frame " << n;
    }
    // t0 is the instance's creation on CLOCK_MONOTONIC: it lies between two readings around it.
    auto toTime = proc<PFN_xrConvertTimespecTimeToTimeKHR>("xrConvertTimespecTimeToTimeKHR");
    auto toSpec = proc<PFN_xrConvertTimeToTimespecTimeKHR>("xrConvertTimeToTimespecTimeKHR");
    timespec now{};
    clock_gettime(CLOCK_MONOTONIC, &now);
    XrTime xrNow = 0;
    ASSERT_EQ(toTime(instance_, &now, &xrNow), XR_SUCCESS);
    EXPECT_LE(t0, xrNow);
    timespec back{};
    ASSERT_EQ(toSpec(instance_, xrNow, &back), XR_SUCCESS);
    EXPECT_EQ(back.tv_sec, now.tv_sec);
    EXPECT_EQ(back.tv_nsec, now.tv_nsec);
    EXPECT_EQ(toSpec(instance_, 0, &back), XR_ERROR_TIME_INVALID);
    // A later session of the same instance continues the count: time never goes back.
    ASSERT_EQ(xrRequestExitSession(session_), XR_SUCCESS);
    ASSERT_EQ(xrEndSession(session_), XR_SUCCESS);
    ASSERT_EQ(xrDestroySession(session_), XR_SUCCESS);
    session_ = XR_NULL_HANDLE;
    ASSERT_EQ(createHeadlessSession(), XR_SUCCESS);
    ASSERT_EQ(beginSession(), XR_SUCCESS);
    EXPECT_EQ(frame().predictedDisplayTime, t0 + 201 * period);
}

TEST_F(SimTest, PacedModeSleepsToTheRefreshRate) {
    unsetenv("POSESYNTH_SIM_FIXED_STEP");
    setenv("POSESYNTH_SIM_REFRESH_HZ", "200", 1);
    ASSERT_EQ(createInstance(), XR_SUCCESS);
    ASSERT_EQ(createHeadlessSession(), XR_SUCCESS);
    ASSERT_EQ(beginSession(), XR_SUCCESS);
    XrTime last = 0;
    for (int n = 0; n < 10; ++n) {
        const XrFrameState f = frame();
        if (last) { EXPECT_GE(f.predictedDisplayTime - last, f.predictedDisplayPeriod); }  // one slot at least
        last = f.predictedDisplayTime;
    }
}

TEST_F(SimTest, ViewInStageFollowsTheScriptedMotion) {
    setMotion(kWalk);
    setenv("POSESYNTH_SIM_IPD_MM", "64", 1);
    ASSERT_EQ(createInstance({XR_MND_HEADLESS_EXTENSION_NAME, "XR_EXT_local_floor"}), XR_SUCCESS);
    ASSERT_EQ(createHeadlessSession(), XR_SUCCESS);
    ASSERT_EQ(beginSession(), XR_SUCCESS);
    const XrSpace stage = referenceSpace(XR_REFERENCE_SPACE_TYPE_STAGE);
    const XrSpace view = referenceSpace(XR_REFERENCE_SPACE_TYPE_VIEW);
    const XrSpace local = referenceSpace(XR_REFERENCE_SPACE_TYPE_LOCAL);
    const XrSpace localFloor = referenceSpace(static_cast<XrReferenceSpaceType>(1000426000));
    const XrSpace offsetStage = referenceSpace(XR_REFERENCE_SPACE_TYPE_STAGE, {{0, 0, 0, 1}, {0, 0.5f, 0}});
    const XrTime period = std::llround(1e9 / 90.0);
    XrTime t0 = 0;
    for (int n = 0; n < 120; ++n) {
        const XrFrameState f = frame();
        if (n == 0) t0 = f.predictedDisplayTime - period;
        const double t = static_cast<double>(f.predictedDisplayTime - t0) * 1e-9;
        const float a = static_cast<float>(std::min(1.0, t));
        XrSpaceVelocity vel{XR_TYPE_SPACE_VELOCITY};
        XrSpaceLocation loc{XR_TYPE_SPACE_LOCATION, &vel};
        ASSERT_EQ(xrLocateSpace(view, stage, f.predictedDisplayTime, &loc), XR_SUCCESS);
        ASSERT_EQ(loc.locationFlags & XR_SPACE_LOCATION_POSITION_TRACKED_BIT, XR_SPACE_LOCATION_POSITION_TRACKED_BIT);
        EXPECT_NEAR(loc.pose.position.x, 1.0f * a, 1e-4);
        EXPECT_NEAR(loc.pose.position.y, 1.6f + 0.1f * a, 1e-4);
        EXPECT_NEAR(loc.pose.position.z, -2.0f * a, 1e-4);
        // Slerp from identity to 90 degrees about Y: a * 90 degrees about Y.
        const XrQuaternionf expect = eulerXYZ(0, 90.0f * a, 0);
        const float sign = loc.pose.orientation.x * expect.x + loc.pose.orientation.y * expect.y +
                                   loc.pose.orientation.z * expect.z + loc.pose.orientation.w * expect.w < 0.0f ? -1.0f : 1.0f;
        EXPECT_NEAR(loc.pose.orientation.x * sign, expect.x, 1e-4) << "t=" << t;
        EXPECT_NEAR(loc.pose.orientation.y * sign, expect.y, 1e-4) << "t=" << t;
        EXPECT_NEAR(loc.pose.orientation.z * sign, expect.z, 1e-4) << "t=" << t;
        EXPECT_NEAR(loc.pose.orientation.w * sign, expect.w, 1e-4) << "t=" << t;
        EXPECT_LT(quatAngleDeg(loc.pose.orientation, expect), 0.1f) << "t=" << t;
        if (t < 0.999) {
            EXPECT_NEAR(vel.linearVelocity.x, 1.0f, 1e-2);
            EXPECT_NEAR(vel.angularVelocity.y, kPi / 2.0f, 1e-2);
        }
        // The same pose seen from a stage space raised by 0.5 m.
        XrSpaceLocation raised{XR_TYPE_SPACE_LOCATION};
        ASSERT_EQ(xrLocateSpace(view, offsetStage, f.predictedDisplayTime, &raised), XR_SUCCESS);
        EXPECT_NEAR(raised.pose.position.y, loc.pose.position.y - 0.5f, 1e-4);
        // Eyes 64 mm apart along the view's x axis.
        XrViewLocateInfo vi{XR_TYPE_VIEW_LOCATE_INFO};
        vi.viewConfigurationType = XR_VIEW_CONFIGURATION_TYPE_PRIMARY_STEREO;
        vi.displayTime = f.predictedDisplayTime;
        vi.space = view;
        XrViewState vs{XR_TYPE_VIEW_STATE};
        XrView views[2] = {{XR_TYPE_VIEW}, {XR_TYPE_VIEW}};
        uint32_t count = 0;
        ASSERT_EQ(xrLocateViews(session_, &vi, &vs, 2, &count, views), XR_SUCCESS);
        EXPECT_NEAR(views[0].pose.position.x, -0.032f, 1e-5);
        EXPECT_NEAR(views[1].pose.position.x, 0.032f, 1e-5);
        EXPECT_NEAR(views[0].fov.angleLeft, -kPi / 4, 1e-5);
    }
    // LOCAL: at the head's t = 0 position (0, 1.6, 0), so at time 0 the view is at its origin.
    XrSpaceLocation loc{XR_TYPE_SPACE_LOCATION};
    ASSERT_EQ(xrLocateSpace(view, local, t0 + 1, &loc), XR_SUCCESS);
    EXPECT_NEAR(loc.pose.position.y, 0.0f, 1e-4);
    ASSERT_EQ(xrLocateSpace(view, localFloor, t0 + 1, &loc), XR_SUCCESS);
    EXPECT_NEAR(loc.pose.position.y, 1.6f, 1e-4);
    // Any time can be located: the pose is held after the last key.
    ASSERT_EQ(xrLocateSpace(view, stage, t0 + 5'000'000'000LL, &loc), XR_SUCCESS);
    EXPECT_NEAR(loc.pose.position.z, -2.0f, 1e-4);
    EXPECT_EQ(xrLocateSpace(view, stage, 0, &loc), XR_ERROR_TIME_INVALID);
    XrExtent2Df bounds{};
    EXPECT_EQ(xrGetReferenceSpaceBoundsRect(session_, XR_REFERENCE_SPACE_TYPE_STAGE, &bounds), XR_SUCCESS);
    EXPECT_FLOAT_EQ(bounds.width, 4.0f);
    EXPECT_EQ(xrGetReferenceSpaceBoundsRect(session_, XR_REFERENCE_SPACE_TYPE_LOCAL, &bounds), XR_SPACE_BOUNDS_UNAVAILABLE);
}

TEST_F(SimTest, InvalidHandlesAndArgumentsGiveCodesNotCrashes) {
    ASSERT_EQ(createInstance(), XR_SUCCESS);
    ASSERT_EQ(createHeadlessSession(), XR_SUCCESS);
    const XrSpace stage = referenceSpace(XR_REFERENCE_SPACE_TYPE_STAGE);
    XrSpaceLocation loc{XR_TYPE_SPACE_LOCATION};
    EXPECT_EQ(xrLocateSpace(reinterpret_cast<XrSpace>(0xdead), stage, 1, &loc), XR_ERROR_HANDLE_INVALID);
    EXPECT_EQ(xrDestroySpace(stage), XR_SUCCESS);
    EXPECT_EQ(xrDestroySpace(stage), XR_ERROR_HANDLE_INVALID);  // stale
    // A space handle is not a session handle.
    const XrSpace view = referenceSpace(XR_REFERENCE_SPACE_TYPE_VIEW);
    EXPECT_EQ(xrBeginSession(reinterpret_cast<XrSession>(view), nullptr), XR_ERROR_HANDLE_INVALID);
    XrReferenceSpaceCreateInfo ci{XR_TYPE_REFERENCE_SPACE_CREATE_INFO};
    ci.referenceSpaceType = XR_REFERENCE_SPACE_TYPE_STAGE;
    ci.poseInReferenceSpace = {{0, 0, 0, 0}, {0, 0, 0}};
    XrSpace s = XR_NULL_HANDLE;
    EXPECT_EQ(xrCreateReferenceSpace(session_, &ci, &s), XR_ERROR_POSE_INVALID);
    ci.poseInReferenceSpace = {{0, 0, 0, 1}, {0, 0, 0}};
    ci.referenceSpaceType = static_cast<XrReferenceSpaceType>(1000426000);  // LOCAL_FLOOR not enabled
    EXPECT_EQ(xrCreateReferenceSpace(session_, &ci, &s), XR_ERROR_REFERENCE_SPACE_UNSUPPORTED);
    // One session per instance; swapchains need graphics.
    XrSession second = XR_NULL_HANDLE;
    XrSessionCreateInfo si{XR_TYPE_SESSION_CREATE_INFO};
    si.systemId = system();
    EXPECT_EQ(xrCreateSession(instance_, &si, &second), XR_ERROR_LIMIT_REACHED);
    XrSwapchainCreateInfo sci{XR_TYPE_SWAPCHAIN_CREATE_INFO};
    XrSwapchain sc = XR_NULL_HANDLE;
    EXPECT_EQ(xrCreateSwapchain(session_, &sci, &sc), XR_ERROR_FEATURE_UNSUPPORTED);
    // End frame validation: layers, rects, time, blend mode.
    ASSERT_EQ(beginSession(), XR_SUCCESS);
    XrFrameState fs{XR_TYPE_FRAME_STATE};
    ASSERT_EQ(xrWaitFrame(session_, nullptr, &fs), XR_SUCCESS);
    ASSERT_EQ(xrBeginFrame(session_, nullptr), XR_SUCCESS);
    XrFrameEndInfo ei{XR_TYPE_FRAME_END_INFO};
    ei.displayTime = 0;
    ei.environmentBlendMode = XR_ENVIRONMENT_BLEND_MODE_OPAQUE;
    EXPECT_EQ(xrEndFrame(session_, &ei), XR_ERROR_TIME_INVALID);
    ei.displayTime = fs.predictedDisplayTime;
    ei.environmentBlendMode = XR_ENVIRONMENT_BLEND_MODE_ADDITIVE;
    EXPECT_EQ(xrEndFrame(session_, &ei), XR_ERROR_ENVIRONMENT_BLEND_MODE_UNSUPPORTED);
    ei.environmentBlendMode = XR_ENVIRONMENT_BLEND_MODE_OPAQUE;
    const XrCompositionLayerBaseHeader* nullLayer = nullptr;
    ei.layerCount = 1;
    ei.layers = &nullLayer;
    EXPECT_EQ(xrEndFrame(session_, &ei), XR_ERROR_LAYER_INVALID);
    XrCompositionLayerProjectionView pv[2] = {{XR_TYPE_COMPOSITION_LAYER_PROJECTION_VIEW}, {XR_TYPE_COMPOSITION_LAYER_PROJECTION_VIEW}};
    pv[0].pose = pv[1].pose = {{0, 0, 0, 1}, {0, 0, 0}};
    pv[0].subImage.swapchain = pv[1].subImage.swapchain = reinterpret_cast<XrSwapchain>(0xbad);
    XrCompositionLayerProjection proj{XR_TYPE_COMPOSITION_LAYER_PROJECTION};
    proj.space = view;
    proj.viewCount = 2;
    proj.views = pv;
    const XrCompositionLayerBaseHeader* layer = reinterpret_cast<const XrCompositionLayerBaseHeader*>(&proj);
    ei.layers = &layer;
    EXPECT_EQ(xrEndFrame(session_, &ei), XR_ERROR_HANDLE_INVALID);
    ei.layerCount = 17;
    EXPECT_EQ(xrEndFrame(session_, &ei), XR_ERROR_LAYER_LIMIT_EXCEEDED);
    ei.layerCount = 0;
    EXPECT_EQ(xrEndFrame(session_, &ei), XR_SUCCESS);
    EXPECT_EQ(xrEndFrame(session_, &ei), XR_ERROR_CALL_ORDER_INVALID);
    // Destroying the instance destroys its children; their handles become invalid.
    ASSERT_EQ(xrDestroyInstance(instance_), XR_SUCCESS);
    const XrSession dead = session_;
    session_ = XR_NULL_HANDLE;
    instance_ = XR_NULL_HANDLE;
    EXPECT_EQ(xrRequestExitSession(dead), XR_ERROR_HANDLE_INVALID);
}

TEST_F(SimTest, ExitInjectionStopsTheSession) {
    setenv("POSESYNTH_SIM_INJECT", "exit@5", 1);
    ASSERT_EQ(createInstance(), XR_SUCCESS);
    ASSERT_EQ(createHeadlessSession(), XR_SUCCESS);
    ASSERT_EQ(beginSession(), XR_SUCCESS);
    std::vector<XrSessionState> states = pollStates();
    int frames = 0;
    while (frames < 50 && (states.empty() || states.back() != XR_SESSION_STATE_STOPPING)) {
        frame();
        ++frames;
        for (XrSessionState s : pollStates()) states.push_back(s);
    }
    EXPECT_EQ(frames, 6);  // wait-frame 5 (the sixth) requested the exit
    ASSERT_EQ(xrEndSession(session_), XR_SUCCESS);
    for (XrSessionState s : pollStates()) states.push_back(s);
    EXPECT_EQ(states, (std::vector<XrSessionState>{XR_SESSION_STATE_IDLE, XR_SESSION_STATE_READY, XR_SESSION_STATE_SYNCHRONIZED,
                                                   XR_SESSION_STATE_VISIBLE, XR_SESSION_STATE_FOCUSED, XR_SESSION_STATE_VISIBLE,
                                                   XR_SESSION_STATE_SYNCHRONIZED, XR_SESSION_STATE_STOPPING,
                                                   XR_SESSION_STATE_IDLE, XR_SESSION_STATE_EXITING}));
}

TEST_F(SimTest, LossPendingThenUnavailableThenRecovery) {
    setenv("POSESYNTH_SIM_INJECT", "loss_pending@3", 1);
    setenv("POSESYNTH_SIM_RECOVER_MS", "800", 1);  // wide, so a loaded machine does not outlast it
    ASSERT_EQ(createInstance(), XR_SUCCESS);
    ASSERT_EQ(createHeadlessSession(), XR_SUCCESS);
    ASSERT_EQ(beginSession(), XR_SUCCESS);
    for (int i = 0; i < 3; ++i) frame();
    XrResult wait = XR_SUCCESS;
    frame(&wait);
    EXPECT_EQ(wait, XR_SESSION_LOSS_PENDING);
    std::vector<XrStructureType> types;
    const auto states = pollStates(&types);
    ASSERT_FALSE(states.empty());
    EXPECT_EQ(states.back(), XR_SESSION_STATE_LOSS_PENDING);
    EXPECT_EQ(types.back(), XR_TYPE_EVENT_DATA_INSTANCE_LOSS_PENDING);
    // Once the app has seen the loss, the instance is lost.
    XrFrameState fs{XR_TYPE_FRAME_STATE};
    EXPECT_EQ(xrWaitFrame(session_, nullptr, &fs), XR_ERROR_INSTANCE_LOST);
    XrEventDataBuffer e{XR_TYPE_EVENT_DATA_BUFFER};
    EXPECT_EQ(xrPollEvent(instance_, &e), XR_ERROR_INSTANCE_LOST);
    EXPECT_EQ(xrDestroySession(session_), XR_SUCCESS);
    session_ = XR_NULL_HANDLE;
    EXPECT_EQ(xrDestroyInstance(instance_), XR_SUCCESS);
    instance_ = XR_NULL_HANDLE;
    unsetenv("POSESYNTH_SIM_INJECT");
    EXPECT_EQ(createInstance(), XR_ERROR_RUNTIME_UNAVAILABLE);
    std::this_thread::sleep_for(std::chrono::milliseconds(850));
    ASSERT_EQ(createInstance(), XR_SUCCESS);
    ASSERT_EQ(createHeadlessSession(), XR_SUCCESS);
}

TEST_F(SimTest, InstanceLossInjection) {
    setenv("POSESYNTH_SIM_INJECT", "instance_loss@2", 1);
    setenv("POSESYNTH_SIM_RECOVER_MS", "800", 1);
    ASSERT_EQ(createInstance(), XR_SUCCESS);
    ASSERT_EQ(createHeadlessSession(), XR_SUCCESS);
    ASSERT_EQ(beginSession(), XR_SUCCESS);
    frame();
    frame();
    XrResult wait = XR_SUCCESS;
    frame(&wait);
    EXPECT_EQ(wait, XR_ERROR_INSTANCE_LOST);
    XrSystemGetInfo gi{XR_TYPE_SYSTEM_GET_INFO};
    gi.formFactor = XR_FORM_FACTOR_HEAD_MOUNTED_DISPLAY;
    XrSystemId id = 0;
    EXPECT_EQ(xrGetSystem(instance_, &gi, &id), XR_ERROR_INSTANCE_LOST);
    xrDestroySession(session_);
    session_ = XR_NULL_HANDLE;
    xrDestroyInstance(instance_);
    instance_ = XR_NULL_HANDLE;
    EXPECT_EQ(createInstance(), XR_ERROR_RUNTIME_UNAVAILABLE);
    std::this_thread::sleep_for(std::chrono::milliseconds(850));
    EXPECT_EQ(createInstance(), XR_SUCCESS);
}

TEST_F(SimTest, ActionsBindingsAndScriptedInputs) {
    setMotion(kWalk);
    ASSERT_EQ(createInstance(), XR_SUCCESS);
    ASSERT_EQ(createHeadlessSession(), XR_SUCCESS);
    XrActionSetCreateInfo asi{XR_TYPE_ACTION_SET_CREATE_INFO};
    std::strcpy(asi.actionSetName, "gameplay");
    std::strcpy(asi.localizedActionSetName, "Gameplay");
    XrActionSet set = XR_NULL_HANDLE;
    ASSERT_EQ(xrCreateActionSet(instance_, &asi, &set), XR_SUCCESS);
    XrActionSet dup = XR_NULL_HANDLE;
    EXPECT_EQ(xrCreateActionSet(instance_, &asi, &dup), XR_ERROR_NAME_DUPLICATED);
    const XrPath hands[2] = {path("/user/hand/left"), path("/user/hand/right")};
    auto action = [&](const char* name, XrActionType type) {
        XrActionCreateInfo ci{XR_TYPE_ACTION_CREATE_INFO};
        std::strcpy(ci.actionName, name);
        std::strcpy(ci.localizedActionName, name);
        ci.actionType = type;
        ci.countSubactionPaths = 2;
        ci.subactionPaths = hands;
        XrAction a = XR_NULL_HANDLE;
        EXPECT_EQ(xrCreateAction(set, &ci, &a), XR_SUCCESS) << name;
        return a;
    };
    const XrAction trigger = action("trigger", XR_ACTION_TYPE_FLOAT_INPUT);
    const XrAction button = action("button", XR_ACTION_TYPE_BOOLEAN_INPUT);
    const XrAction grip = action("grip", XR_ACTION_TYPE_POSE_INPUT);
    const XrAction haptic = action("haptic", XR_ACTION_TYPE_VIBRATION_OUTPUT);
    XrActionCreateInfo bad{XR_TYPE_ACTION_CREATE_INFO};
    std::strcpy(bad.actionName, "Bad Name");
    std::strcpy(bad.localizedActionName, "bad");
    bad.actionType = XR_ACTION_TYPE_BOOLEAN_INPUT;
    XrAction badAction = XR_NULL_HANDLE;
    EXPECT_EQ(xrCreateAction(set, &bad, &badAction), XR_ERROR_PATH_FORMAT_INVALID);

    auto suggest = [&](const char* profile, std::vector<std::pair<XrAction, const char*>> list) {
        std::vector<XrActionSuggestedBinding> b;
        for (auto& [a, p] : list) b.push_back({a, path(p)});
        XrInteractionProfileSuggestedBinding s{XR_TYPE_INTERACTION_PROFILE_SUGGESTED_BINDING};
        s.interactionProfile = path(profile);
        s.countSuggestedBindings = static_cast<uint32_t>(b.size());
        s.suggestedBindings = b.data();
        return xrSuggestInteractionProfileBindings(instance_, &s);
    };
    EXPECT_EQ(suggest("/interaction_profiles/khr/simple_controller",
                      {{trigger, "/user/hand/right/input/trigger/value"}}),
              XR_ERROR_PATH_UNSUPPORTED);  // simple_controller has no trigger
    EXPECT_EQ(suggest("/interaction_profiles/acme/teapot_controller", {{trigger, "/user/hand/right/input/select/click"}}),
              XR_ERROR_PATH_UNSUPPORTED);
    EXPECT_EQ(suggest("/interaction_profiles/oculus/touch_controller", {{button, "/user/hand/left/input/a/click"}}),
              XR_ERROR_PATH_UNSUPPORTED);  // A is on the right Touch controller
    ASSERT_EQ(suggest("/interaction_profiles/khr/simple_controller",
                      {{button, "/user/hand/right/input/select/click"}, {grip, "/user/hand/left/input/grip/pose"},
                       {haptic, "/user/hand/right/output/haptic"}}),
              XR_SUCCESS);
    ASSERT_EQ(suggest("/interaction_profiles/valve/index_controller",
                      {{trigger, "/user/hand/right/input/trigger/value"}, {button, "/user/hand/right/input/a/click"},
                       {grip, "/user/hand/left/input/grip/pose"}, {grip, "/user/hand/right/input/grip"}}),
              XR_SUCCESS);

    XrActionSpaceCreateInfo sci{XR_TYPE_ACTION_SPACE_CREATE_INFO};
    sci.action = grip;
    sci.subactionPath = hands[0];
    sci.poseInActionSpace = {{0, 0, 0, 1}, {0, 0, 0}};
    XrSpace leftGrip = XR_NULL_HANDLE;
    ASSERT_EQ(xrCreateActionSpace(session_, &sci, &leftGrip), XR_SUCCESS);
    sci.action = trigger;
    XrSpace wrong = XR_NULL_HANDLE;
    EXPECT_EQ(xrCreateActionSpace(session_, &sci, &wrong), XR_ERROR_ACTION_TYPE_MISMATCH);

    XrInteractionProfileState ps{XR_TYPE_INTERACTION_PROFILE_STATE};
    EXPECT_EQ(xrGetCurrentInteractionProfile(session_, hands[1], &ps), XR_ERROR_ACTIONSET_NOT_ATTACHED);
    XrSessionActionSetsAttachInfo ai{XR_TYPE_SESSION_ACTION_SETS_ATTACH_INFO};
    ai.countActionSets = 1;
    ai.actionSets = &set;
    ASSERT_EQ(xrAttachSessionActionSets(session_, &ai), XR_SUCCESS);
    EXPECT_EQ(xrAttachSessionActionSets(session_, &ai), XR_ERROR_ACTIONSETS_ALREADY_ATTACHED);
    EXPECT_EQ(suggest("/interaction_profiles/khr/simple_controller", {{button, "/user/hand/right/input/select/click"}}),
              XR_ERROR_ACTIONSETS_ALREADY_ATTACHED);

    ASSERT_EQ(beginSession(), XR_SUCCESS);
    const XrSpace stage = referenceSpace(XR_REFERENCE_SPACE_TYPE_STAGE);
    XrActiveActionSet active{set, XR_NULL_PATH};
    XrActionsSyncInfo sync{XR_TYPE_ACTIONS_SYNC_INFO};
    sync.countActiveActionSets = 1;
    sync.activeActionSets = &active;
    EXPECT_EQ(xrSyncActions(session_, &sync), XR_SESSION_NOT_FOCUSED);  // running, not yet focused
    frame();
    // The index controller is preferred over simple_controller.
    ASSERT_EQ(xrGetCurrentInteractionProfile(session_, hands[1], &ps), XR_SUCCESS);
    EXPECT_EQ(ps.interactionProfile, path("/interaction_profiles/valve/index_controller"));
    std::vector<XrStructureType> types;
    pollStates(&types);
    EXPECT_NE(std::find(types.begin(), types.end(), XR_TYPE_EVENT_DATA_INTERACTION_PROFILE_CHANGED), types.end());

    const XrTime period = std::llround(1e9 / 90.0);
    float lastTrigger = -1.0f;
    for (int n = 1; n < 100; ++n) {
        const XrFrameState f = frame();
        const double t = static_cast<double>(n + 1) * 1e-9 * static_cast<double>(period);
        ASSERT_EQ(xrSyncActions(session_, &sync), XR_SUCCESS);
        XrActionStateGetInfo gi{XR_TYPE_ACTION_STATE_GET_INFO};
        gi.action = trigger;
        XrActionStateFloat fstate{XR_TYPE_ACTION_STATE_FLOAT};
        ASSERT_EQ(xrGetActionStateFloat(session_, &gi, &fstate), XR_SUCCESS);
        EXPECT_TRUE(fstate.isActive);
        EXPECT_NEAR(fstate.currentState, std::min(1.0, t), 1e-4);
        if (lastTrigger >= 0.0f) { EXPECT_TRUE(fstate.changedSinceLastSync || fstate.currentState == lastTrigger); }
        lastTrigger = fstate.currentState;
        gi.subactionPath = hands[0];
        ASSERT_EQ(xrGetActionStateFloat(session_, &gi, &fstate), XR_SUCCESS);
        EXPECT_FALSE(fstate.isActive);  // nothing bound on the left
        gi.subactionPath = path("/user/head");
        EXPECT_EQ(xrGetActionStateFloat(session_, &gi, &fstate), XR_ERROR_PATH_UNSUPPORTED);
        gi.subactionPath = XR_NULL_PATH;
        XrActionStateBoolean bstate{XR_TYPE_ACTION_STATE_BOOLEAN};
        EXPECT_EQ(xrGetActionStateBoolean(session_, &gi, &bstate), XR_ERROR_ACTION_TYPE_MISMATCH);
        gi.action = button;
        ASSERT_EQ(xrGetActionStateBoolean(session_, &gi, &bstate), XR_SUCCESS);
        EXPECT_EQ(bstate.currentState, t >= 1.0 ? XR_TRUE : XR_FALSE) << t;  // a = true from t = 1
        // The left grip space is the scripted left hand.
        XrSpaceLocation loc{XR_TYPE_SPACE_LOCATION};
        ASSERT_EQ(xrLocateSpace(leftGrip, stage, f.predictedDisplayTime, &loc), XR_SUCCESS);
        ASSERT_NE(loc.locationFlags & XR_SPACE_LOCATION_POSITION_VALID_BIT, 0u);
        EXPECT_NEAR(loc.pose.position.x, -0.3f, 1e-5);
        EXPECT_NEAR(loc.pose.position.y, 1.0f, 1e-5);
    }
    XrHapticActionInfo hi{XR_TYPE_HAPTIC_ACTION_INFO};
    hi.action = haptic;
    XrHapticVibration vib{XR_TYPE_HAPTIC_VIBRATION};
    vib.duration = XR_MIN_HAPTIC_DURATION;
    vib.amplitude = 0.5f;
    EXPECT_EQ(xrApplyHapticFeedback(session_, &hi, reinterpret_cast<XrHapticBaseHeader*>(&vib)), XR_SUCCESS);
    hi.action = trigger;
    EXPECT_EQ(xrApplyHapticFeedback(session_, &hi, reinterpret_cast<XrHapticBaseHeader*>(&vib)), XR_ERROR_ACTION_TYPE_MISMATCH);
    XrBoundSourcesForActionEnumerateInfo be{XR_TYPE_BOUND_SOURCES_FOR_ACTION_ENUMERATE_INFO};
    be.action = grip;
    uint32_t count = 0;
    ASSERT_EQ(xrEnumerateBoundSourcesForAction(session_, &be, 0, &count, nullptr), XR_SUCCESS);
    EXPECT_EQ(count, 2u);
    // A destroyed action's space stays a valid handle and locates as untracked.
    ASSERT_EQ(xrDestroyAction(grip), XR_SUCCESS);
    XrSpaceLocation gone{XR_TYPE_SPACE_LOCATION};
    ASSERT_EQ(xrLocateSpace(leftGrip, stage, 1'000'000'000LL, &gone), XR_SUCCESS);
    EXPECT_EQ(gone.locationFlags, 0u);
    EXPECT_EQ(xrEnumerateBoundSourcesForAction(session_, &be, 0, &count, nullptr), XR_ERROR_HANDLE_INVALID);
    ASSERT_EQ(xrDestroyActionSet(set), XR_SUCCESS);
    XrActionStateGetInfo gi{XR_TYPE_ACTION_STATE_GET_INFO};
    gi.action = trigger;  // destroyed with its set
    XrActionStateFloat fstate{XR_TYPE_ACTION_STATE_FLOAT};
    EXPECT_EQ(xrGetActionStateFloat(session_, &gi, &fstate), XR_ERROR_HANDLE_INVALID);
}

TEST_F(SimTest, ViveTrackersAndHandJoints) {
    setMotion(kWalk);
    ASSERT_EQ(createInstance({XR_MND_HEADLESS_EXTENSION_NAME, XR_HTCX_VIVE_TRACKER_INTERACTION_EXTENSION_NAME,
                              XR_EXT_HAND_TRACKING_EXTENSION_NAME}),
              XR_SUCCESS);
    ASSERT_EQ(createHeadlessSession(), XR_SUCCESS);
    auto enumerate = proc<PFN_xrEnumerateViveTrackerPathsHTCX>("xrEnumerateViveTrackerPathsHTCX");
    uint32_t count = 0;
    ASSERT_EQ(enumerate(instance_, 0, &count, nullptr), XR_SUCCESS);
    ASSERT_EQ(count, 1u);  // only the waist is in the motion file
    XrViveTrackerPathsHTCX tp{XR_TYPE_VIVE_TRACKER_PATHS_HTCX};
    ASSERT_EQ(enumerate(instance_, 1, &count, &tp), XR_SUCCESS);
    EXPECT_EQ(tp.rolePath, path("/user/vive_tracker_htcx/role/waist"));
    std::vector<XrStructureType> types;
    pollStates(&types);
    EXPECT_NE(std::find(types.begin(), types.end(), XR_TYPE_EVENT_DATA_VIVE_TRACKER_CONNECTED_HTCX), types.end());

    // The waist tracker through an action space of the tracker profile.
    XrActionSetCreateInfo asi{XR_TYPE_ACTION_SET_CREATE_INFO};
    std::strcpy(asi.actionSetName, "body");
    std::strcpy(asi.localizedActionSetName, "Body");
    XrActionSet set = XR_NULL_HANDLE;
    ASSERT_EQ(xrCreateActionSet(instance_, &asi, &set), XR_SUCCESS);
    XrActionCreateInfo ci{XR_TYPE_ACTION_CREATE_INFO};
    std::strcpy(ci.actionName, "waist_pose");
    std::strcpy(ci.localizedActionName, "Waist");
    ci.actionType = XR_ACTION_TYPE_POSE_INPUT;
    const XrPath role = tp.rolePath;
    ci.countSubactionPaths = 1;
    ci.subactionPaths = &role;
    XrAction waist = XR_NULL_HANDLE;
    ASSERT_EQ(xrCreateAction(set, &ci, &waist), XR_SUCCESS);
    XrActionSuggestedBinding sb{waist, path("/user/vive_tracker_htcx/role/waist/input/grip/pose")};
    XrInteractionProfileSuggestedBinding s{XR_TYPE_INTERACTION_PROFILE_SUGGESTED_BINDING};
    s.interactionProfile = path("/interaction_profiles/htc/vive_tracker_htcx");
    s.countSuggestedBindings = 1;
    s.suggestedBindings = &sb;
    ASSERT_EQ(xrSuggestInteractionProfileBindings(instance_, &s), XR_SUCCESS);
    sb.binding = path("/user/vive_tracker_htcx/role/waist/input/a/click");
    EXPECT_EQ(xrSuggestInteractionProfileBindings(instance_, &s), XR_ERROR_PATH_UNSUPPORTED);
    XrSessionActionSetsAttachInfo ai{XR_TYPE_SESSION_ACTION_SETS_ATTACH_INFO};
    ai.countActionSets = 1;
    ai.actionSets = &set;
    ASSERT_EQ(xrAttachSessionActionSets(session_, &ai), XR_SUCCESS);
    XrActionSpaceCreateInfo asci{XR_TYPE_ACTION_SPACE_CREATE_INFO};
    asci.action = waist;
    asci.subactionPath = role;
    asci.poseInActionSpace = {{0, 0, 0, 1}, {0, 0, 0}};
    XrSpace waistSpace = XR_NULL_HANDLE;
    ASSERT_EQ(xrCreateActionSpace(session_, &asci, &waistSpace), XR_SUCCESS);
    ASSERT_EQ(beginSession(), XR_SUCCESS);
    const XrSpace stage = referenceSpace(XR_REFERENCE_SPACE_TYPE_STAGE);
    XrActiveActionSet active{set, XR_NULL_PATH};
    XrActionsSyncInfo sync{XR_TYPE_ACTIONS_SYNC_INFO};
    sync.countActiveActionSets = 1;
    sync.activeActionSets = &active;
    frame();
    const XrFrameState f = frame();
    ASSERT_EQ(xrSyncActions(session_, &sync), XR_SUCCESS);
    XrInteractionProfileState ps{XR_TYPE_INTERACTION_PROFILE_STATE};
    ASSERT_EQ(xrGetCurrentInteractionProfile(session_, role, &ps), XR_SUCCESS);
    EXPECT_EQ(ps.interactionProfile, path("/interaction_profiles/htc/vive_tracker_htcx"));
    XrSpaceLocation loc{XR_TYPE_SPACE_LOCATION};
    ASSERT_EQ(xrLocateSpace(waistSpace, stage, f.predictedDisplayTime, &loc), XR_SUCCESS);
    ASSERT_NE(loc.locationFlags & XR_SPACE_LOCATION_POSITION_TRACKED_BIT, 0u);
    const double t = 2.0 / 90.0;
    EXPECT_NEAR(loc.pose.position.y, 1.0 - 0.1 * t / 0.5, 1e-4);
    // tracked = false from t = 0.5: no valid flags.
    ASSERT_EQ(xrLocateSpace(waistSpace, stage, f.predictedDisplayTime + 600'000'000LL, &loc), XR_SUCCESS);
    EXPECT_EQ(loc.locationFlags, 0u);

    // Hand joints: 26, at the left grip, with plausible bone lengths.
    auto createHand = proc<PFN_xrCreateHandTrackerEXT>("xrCreateHandTrackerEXT");
    auto locateHand = proc<PFN_xrLocateHandJointsEXT>("xrLocateHandJointsEXT");
    auto destroyHand = proc<PFN_xrDestroyHandTrackerEXT>("xrDestroyHandTrackerEXT");
    XrHandTrackerCreateInfoEXT hci{XR_TYPE_HAND_TRACKER_CREATE_INFO_EXT};
    hci.hand = XR_HAND_LEFT_EXT;
    hci.handJointSet = XR_HAND_JOINT_SET_DEFAULT_EXT;
    XrHandTrackerEXT hand = XR_NULL_HANDLE;
    ASSERT_EQ(createHand(session_, &hci, &hand), XR_SUCCESS);
    XrHandJointLocationEXT joints[XR_HAND_JOINT_COUNT_EXT];
    XrHandJointLocationsEXT locs{XR_TYPE_HAND_JOINT_LOCATIONS_EXT};
    locs.jointCount = XR_HAND_JOINT_COUNT_EXT;
    locs.jointLocations = joints;
    XrHandJointsLocateInfoEXT li{XR_TYPE_HAND_JOINTS_LOCATE_INFO_EXT};
    li.baseSpace = stage;
    li.time = f.predictedDisplayTime;
    ASSERT_EQ(locateHand(hand, &li, &locs), XR_SUCCESS);
    EXPECT_TRUE(locs.isActive);
    EXPECT_NEAR(joints[XR_HAND_JOINT_PALM_EXT].pose.position.x, -0.3f, 1e-5);
    for (const auto& j : joints) {
        EXPECT_NE(j.locationFlags & XR_SPACE_LOCATION_POSITION_VALID_BIT, 0u);
        const float dx = j.pose.position.x + 0.3f, dy = j.pose.position.y - 1.0f, dz = j.pose.position.z + 0.2f;
        EXPECT_LT(std::sqrt(dx * dx + dy * dy + dz * dz), 0.25f);  // within a hand's reach of the grip
        EXPECT_GT(j.radius, 0.0f);
    }
    const auto& tip = joints[XR_HAND_JOINT_INDEX_TIP_EXT].pose.position;
    const auto& meta = joints[XR_HAND_JOINT_INDEX_METACARPAL_EXT].pose.position;
    const float indexLength = std::sqrt((tip.x - meta.x) * (tip.x - meta.x) + (tip.y - meta.y) * (tip.y - meta.y) +
                                        (tip.z - meta.z) * (tip.z - meta.z));
    EXPECT_GT(indexLength, 0.08f);
    EXPECT_LT(indexLength, 0.16f);
    locs.jointCount = 5;
    EXPECT_EQ(locateHand(hand, &li, &locs), XR_ERROR_VALIDATION_FAILURE);
    EXPECT_EQ(destroyHand(hand), XR_SUCCESS);
    EXPECT_EQ(destroyHand(hand), XR_ERROR_HANDLE_INVALID);
}

TEST_F(SimTest, SteadyStateFramesDoNotAllocate) {
    setMotion(kWalk);
    ASSERT_EQ(createInstance({XR_MND_HEADLESS_EXTENSION_NAME, XR_EXT_HAND_TRACKING_EXTENSION_NAME}), XR_SUCCESS);
    ASSERT_EQ(createHeadlessSession(), XR_SUCCESS);
    XrActionSetCreateInfo asi{XR_TYPE_ACTION_SET_CREATE_INFO};
    std::strcpy(asi.actionSetName, "main");
    std::strcpy(asi.localizedActionSetName, "Main");
    XrActionSet set = XR_NULL_HANDLE;
    ASSERT_EQ(xrCreateActionSet(instance_, &asi, &set), XR_SUCCESS);
    const XrPath hands[2] = {path("/user/hand/left"), path("/user/hand/right")};
    XrActionCreateInfo ci{XR_TYPE_ACTION_CREATE_INFO};
    std::strcpy(ci.actionName, "trigger");
    std::strcpy(ci.localizedActionName, "Trigger");
    ci.actionType = XR_ACTION_TYPE_FLOAT_INPUT;
    ci.countSubactionPaths = 2;
    ci.subactionPaths = hands;
    XrAction trigger = XR_NULL_HANDLE, grip = XR_NULL_HANDLE;
    ASSERT_EQ(xrCreateAction(set, &ci, &trigger), XR_SUCCESS);
    std::strcpy(ci.actionName, "grip");
    std::strcpy(ci.localizedActionName, "Grip");
    ci.actionType = XR_ACTION_TYPE_POSE_INPUT;
    ASSERT_EQ(xrCreateAction(set, &ci, &grip), XR_SUCCESS);
    XrActionSuggestedBinding sb[3] = {{trigger, path("/user/hand/right/input/trigger/value")},
                                      {grip, path("/user/hand/left/input/grip/pose")},
                                      {grip, path("/user/hand/right/input/aim/pose")}};
    XrInteractionProfileSuggestedBinding s{XR_TYPE_INTERACTION_PROFILE_SUGGESTED_BINDING};
    s.interactionProfile = path("/interaction_profiles/oculus/touch_controller");
    s.countSuggestedBindings = 3;
    s.suggestedBindings = sb;
    ASSERT_EQ(xrSuggestInteractionProfileBindings(instance_, &s), XR_SUCCESS);
    XrSessionActionSetsAttachInfo ai{XR_TYPE_SESSION_ACTION_SETS_ATTACH_INFO};
    ai.countActionSets = 1;
    ai.actionSets = &set;
    ASSERT_EQ(xrAttachSessionActionSets(session_, &ai), XR_SUCCESS);
    XrActionSpaceCreateInfo sci{XR_TYPE_ACTION_SPACE_CREATE_INFO};
    sci.action = grip;
    sci.subactionPath = hands[1];
    sci.poseInActionSpace = {{0, 0, 0, 1}, {0, 0, 0}};
    XrSpace aim = XR_NULL_HANDLE;
    ASSERT_EQ(xrCreateActionSpace(session_, &sci, &aim), XR_SUCCESS);
    auto createHand = proc<PFN_xrCreateHandTrackerEXT>("xrCreateHandTrackerEXT");
    auto locateHand = proc<PFN_xrLocateHandJointsEXT>("xrLocateHandJointsEXT");
    XrHandTrackerCreateInfoEXT hci{XR_TYPE_HAND_TRACKER_CREATE_INFO_EXT};
    hci.hand = XR_HAND_RIGHT_EXT;
    hci.handJointSet = XR_HAND_JOINT_SET_DEFAULT_EXT;
    XrHandTrackerEXT hand = XR_NULL_HANDLE;
    ASSERT_EQ(createHand(session_, &hci, &hand), XR_SUCCESS);
    ASSERT_EQ(beginSession(), XR_SUCCESS);
    const XrSpace stage = referenceSpace(XR_REFERENCE_SPACE_TYPE_STAGE);
    const XrSpace view = referenceSpace(XR_REFERENCE_SPACE_TYPE_VIEW);
    XrActiveActionSet active{set, XR_NULL_PATH};
    XrActionsSyncInfo sync{XR_TYPE_ACTIONS_SYNC_INFO};
    sync.countActiveActionSets = 1;
    sync.activeActionSets = &active;

    XrHandJointLocationEXT joints[XR_HAND_JOINT_COUNT_EXT];
    XrHandJointVelocityEXT jointVelocities[XR_HAND_JOINT_COUNT_EXT];
    XrHandJointVelocitiesEXT hv{XR_TYPE_HAND_JOINT_VELOCITIES_EXT};
    hv.jointCount = XR_HAND_JOINT_COUNT_EXT;
    hv.jointVelocities = jointVelocities;
    auto oneFrame = [&]() {
        XrFrameState fs{XR_TYPE_FRAME_STATE};
        EXPECT_EQ(xrWaitFrame(session_, nullptr, &fs), XR_SUCCESS);
        EXPECT_EQ(xrBeginFrame(session_, nullptr), XR_SUCCESS);
        xrSyncActions(session_, &sync);
        XrActionStateGetInfo gi{XR_TYPE_ACTION_STATE_GET_INFO};
        gi.action = trigger;
        XrActionStateFloat fstate{XR_TYPE_ACTION_STATE_FLOAT};
        EXPECT_EQ(xrGetActionStateFloat(session_, &gi, &fstate), XR_SUCCESS);
        XrSpaceVelocity vel{XR_TYPE_SPACE_VELOCITY};
        XrSpaceLocation loc{XR_TYPE_SPACE_LOCATION, &vel};
        EXPECT_EQ(xrLocateSpace(view, stage, fs.predictedDisplayTime, &loc), XR_SUCCESS);
        EXPECT_EQ(xrLocateSpace(aim, stage, fs.predictedDisplayTime, &loc), XR_SUCCESS);
        XrViewLocateInfo vi{XR_TYPE_VIEW_LOCATE_INFO};
        vi.viewConfigurationType = XR_VIEW_CONFIGURATION_TYPE_PRIMARY_STEREO;
        vi.displayTime = fs.predictedDisplayTime;
        vi.space = stage;
        XrViewState vs{XR_TYPE_VIEW_STATE};
        XrView views[2] = {{XR_TYPE_VIEW}, {XR_TYPE_VIEW}};
        uint32_t count = 0;
        EXPECT_EQ(xrLocateViews(session_, &vi, &vs, 2, &count, views), XR_SUCCESS);
        XrHandJointLocationsEXT locs{XR_TYPE_HAND_JOINT_LOCATIONS_EXT, &hv};
        locs.jointCount = XR_HAND_JOINT_COUNT_EXT;
        locs.jointLocations = joints;
        XrHandJointsLocateInfoEXT li{XR_TYPE_HAND_JOINTS_LOCATE_INFO_EXT};
        li.baseSpace = stage;
        li.time = fs.predictedDisplayTime;
        EXPECT_EQ(locateHand(hand, &li, &locs), XR_SUCCESS);
        XrFrameEndInfo ei{XR_TYPE_FRAME_END_INFO};
        ei.displayTime = fs.predictedDisplayTime;
        ei.environmentBlendMode = XR_ENVIRONMENT_BLEND_MODE_OPAQUE;
        EXPECT_EQ(xrEndFrame(session_, &ei), XR_SUCCESS);
        XrEventDataBuffer e{XR_TYPE_EVENT_DATA_BUFFER};
        while (xrPollEvent(instance_, &e) == XR_SUCCESS) e = XrEventDataBuffer{XR_TYPE_EVENT_DATA_BUFFER};
    };
    for (int i = 0; i < 10; ++i) oneFrame();
    posesynth::test::AllocationCounter counter;
    for (int i = 0; i < 200; ++i) oneFrame();
    EXPECT_EQ(counter.stop(), 0u);
    // The counter sees the runtime's allocations (a new path is stored): the zero above is real.
    posesynth::test::AllocationCounter control;
    path("/user/a/new/path/to/store");
    EXPECT_GT(control.stop(), 0u);
}

TEST_F(SimTest, BvhClipDrivesHeadAndTrackersDeterministically) {
    const char* clip = "/usr/share/assimp/models/BVH/01_01.bvh";
    if (!std::filesystem::exists(clip)) GTEST_SKIP() << clip << " not installed (assimp-testmodels)";
    setenv("POSESYNTH_SIM_MOTION", clip, 1);
    auto run = [&](std::vector<XrPosef>& heads) {
        ASSERT_EQ(createInstance({XR_MND_HEADLESS_EXTENSION_NAME, XR_HTCX_VIVE_TRACKER_INTERACTION_EXTENSION_NAME}), XR_SUCCESS);
        auto enumerate = proc<PFN_xrEnumerateViveTrackerPathsHTCX>("xrEnumerateViveTrackerPathsHTCX");
        uint32_t count = 0;
        ASSERT_EQ(enumerate(instance_, 0, &count, nullptr), XR_SUCCESS);
        EXPECT_EQ(count, 3u);  // waist, left_foot, right_foot
        ASSERT_EQ(createHeadlessSession(), XR_SUCCESS);
        ASSERT_EQ(beginSession(), XR_SUCCESS);
        const XrSpace stage = referenceSpace(XR_REFERENCE_SPACE_TYPE_STAGE);
        const XrSpace view = referenceSpace(XR_REFERENCE_SPACE_TYPE_VIEW);
        for (int n = 0; n < 90; ++n) {
            const XrFrameState f = frame();
            XrSpaceLocation loc{XR_TYPE_SPACE_LOCATION};
            ASSERT_EQ(xrLocateSpace(view, stage, f.predictedDisplayTime, &loc), XR_SUCCESS);
            ASSERT_NE(loc.locationFlags & XR_SPACE_LOCATION_POSITION_TRACKED_BIT, 0u);
            EXPECT_GT(loc.pose.position.y, 1.2f);
            EXPECT_LT(loc.pose.position.y, 2.0f);
            heads.push_back(loc.pose);
        }
        xrDestroySession(session_);
        session_ = XR_NULL_HANDLE;
        xrDestroyInstance(instance_);
        instance_ = XR_NULL_HANDLE;
    };
    std::vector<XrPosef> first, second;
    run(first);
    run(second);
    ASSERT_EQ(first.size(), second.size());
    float moved = 0.0f;
    for (size_t i = 0; i < first.size(); ++i) {
        EXPECT_EQ(std::memcmp(&first[i], &second[i], sizeof(XrPosef)), 0) << "frame " << i;  // bit-identical
        moved = std::max(moved, std::abs(first[i].position.x - first[0].position.x) +
                                    std::abs(first[i].position.z - first[0].position.z));
    }
    EXPECT_GT(moved, 0.001f);  // the performer moves during the first second
}

TEST_F(SimTest, OffsetClockCountsFromInstanceStartPlusTheOffset) {
    setenv("POSESYNTH_SIM_CLOCK", "offset", 1);
    setenv("POSESYNTH_SIM_CLOCK_OFFSET_MS", "100000000000", 1);  // 10^8 s: more than any uptime
    constexpr XrTime kOffset = 100'000'000LL * 1'000'000'000LL;
    timespec before{};
    clock_gettime(CLOCK_MONOTONIC, &before);
    ASSERT_EQ(createInstance({XR_MND_HEADLESS_EXTENSION_NAME, XR_KHR_CONVERT_TIMESPEC_TIME_EXTENSION_NAME}), XR_SUCCESS);
    ASSERT_EQ(createHeadlessSession(), XR_SUCCESS);
    ASSERT_EQ(beginSession(), XR_SUCCESS);
    const XrTime period = std::llround(1e9 / 90.0);
    const XrFrameState f0 = frame();
    // Fixed step from t0 = the offset itself.
    EXPECT_EQ(f0.predictedDisplayTime, kOffset + period);
    auto toTime = proc<PFN_xrConvertTimespecTimeToTimeKHR>("xrConvertTimespecTimeToTimeKHR");
    auto toSpec = proc<PFN_xrConvertTimeToTimespecTimeKHR>("xrConvertTimeToTimespecTimeKHR");
    // The instance started after `before`: CLOCK_MONOTONIC `before` is at most t0 on the runtime's clock.
    XrTime xrBefore = 0;
    ASSERT_EQ(toTime(instance_, &before, &xrBefore), XR_SUCCESS);
    EXPECT_LE(xrBefore, kOffset);
    EXPECT_GT(xrBefore, kOffset - 1'000'000'000LL);
    // Round trip; an XrTime before this clock's instance start by more than the uptime has no
    // CLOCK_MONOTONIC time.
    timespec back{};
    ASSERT_EQ(toSpec(instance_, xrBefore, &back), XR_SUCCESS);
    EXPECT_EQ(back.tv_sec, before.tv_sec);
    EXPECT_EQ(back.tv_nsec, before.tv_nsec);
    EXPECT_EQ(toSpec(instance_, 1000, &back), XR_ERROR_TIME_INVALID);
}

TEST_F(SimTest, OffsetClockWithoutAnOffsetPicksOneFarFromTheMonotonicClock) {
    setenv("POSESYNTH_SIM_CLOCK", "offset", 1);
    ASSERT_EQ(createInstance(), XR_SUCCESS);
    ASSERT_EQ(createHeadlessSession(), XR_SUCCESS);
    ASSERT_EQ(beginSession(), XR_SUCCESS);
    const XrFrameState f = frame();
    EXPECT_GE(f.predictedDisplayTime, 1000LL * 1'000'000'000LL);
    EXPECT_LT(f.predictedDisplayTime, 100001LL * 1'000'000'000LL);
}

TEST_F(SimTest, HiddenExtensionsAreNotOfferedAndCannotBeEnabled) {
    setenv("POSESYNTH_SIM_HIDE_EXTENSIONS", "XR_KHR_convert_timespec_time,XR_EXT_hand_tracking", 1);
    uint32_t count = 0;
    ASSERT_EQ(xrEnumerateInstanceExtensionProperties(nullptr, 0, &count, nullptr), XR_SUCCESS);
    std::vector<XrExtensionProperties> props(count, {XR_TYPE_EXTENSION_PROPERTIES});
    ASSERT_EQ(xrEnumerateInstanceExtensionProperties(nullptr, count, &count, props.data()), XR_SUCCESS);
    bool headless = false;
    for (const auto& p : props) {
        EXPECT_STRNE(p.extensionName, XR_KHR_CONVERT_TIMESPEC_TIME_EXTENSION_NAME);
        EXPECT_STRNE(p.extensionName, XR_EXT_HAND_TRACKING_EXTENSION_NAME);
        headless |= std::string(p.extensionName) == XR_MND_HEADLESS_EXTENSION_NAME;
    }
    EXPECT_TRUE(headless);
    EXPECT_EQ(createInstance({XR_MND_HEADLESS_EXTENSION_NAME, XR_KHR_CONVERT_TIMESPEC_TIME_EXTENSION_NAME}), XR_ERROR_EXTENSION_NOT_PRESENT);
    EXPECT_EQ(createInstance({XR_MND_HEADLESS_EXTENSION_NAME}), XR_SUCCESS);
}

TEST_F(SimTest, HeadlessWithoutAFrameLoopAnswersLikeARuntimeWithoutACompositor) {
    setenv("POSESYNTH_SIM_HEADLESS_FRAMES", "none", 1);
    ASSERT_EQ(createInstance(), XR_SUCCESS);
    ASSERT_EQ(createHeadlessSession(), XR_SUCCESS);
    pollStates();
    ASSERT_EQ(beginSession(), XR_SUCCESS);
    XrFrameState fs{XR_TYPE_FRAME_STATE};
    XrFrameWaitInfo wi{XR_TYPE_FRAME_WAIT_INFO};
    ASSERT_EQ(xrWaitFrame(session_, &wi, &fs), XR_SUCCESS);
    EXPECT_EQ(fs.predictedDisplayTime, 0);
    EXPECT_EQ(fs.shouldRender, XR_FALSE);
    XrFrameBeginInfo bi{XR_TYPE_FRAME_BEGIN_INFO};
    EXPECT_EQ(xrBeginFrame(session_, &bi), XR_ERROR_CALL_ORDER_INVALID);
    XrFrameEndInfo ei{XR_TYPE_FRAME_END_INFO};
    ei.displayTime = 1;
    ei.environmentBlendMode = XR_ENVIRONMENT_BLEND_MODE_OPAQUE;
    EXPECT_EQ(xrEndFrame(session_, &ei), XR_ERROR_CALL_ORDER_INVALID);
    // Shown at once so that input reaches the session.
    const auto states = pollStates();
    ASSERT_FALSE(states.empty());
    EXPECT_EQ(states.back(), XR_SESSION_STATE_FOCUSED);
}

TEST_F(SimTest, BadClockAndFrameSettingsFailInstanceCreation) {
    setenv("POSESYNTH_SIM_CLOCK", "sundial", 1);
    EXPECT_EQ(createInstance(), XR_ERROR_INITIALIZATION_FAILED);
    unsetenv("POSESYNTH_SIM_CLOCK");
    setenv("POSESYNTH_SIM_HEADLESS_FRAMES", "some", 1);
    EXPECT_EQ(createInstance(), XR_ERROR_INITIALIZATION_FAILED);
}
