// Costs of the simulated runtime's per-frame calls through the Khronos loader (headless, fixed step,
// scripted motion): a whole empty frame, xrLocateSpace, xrLocateViews, xrLocateHandJointsEXT.
#include <time.h>
#include <openxr/openxr.h>

#include <benchmark/benchmark.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>

namespace {

struct Sim {
    XrInstance instance = XR_NULL_HANDLE;
    XrSession session = XR_NULL_HANDLE;
    XrSpace stage = XR_NULL_HANDLE, view = XR_NULL_HANDLE;
    XrHandTrackerEXT hand = XR_NULL_HANDLE;
    PFN_xrLocateHandJointsEXT locateHand = nullptr;
    XrTime lastTime = 0;

    Sim() {
        setenv("XR_RUNTIME_JSON", POSESYNTH_SIM_MANIFEST_PATH, 1);
        setenv("POSESYNTH_SIM_FIXED_STEP", "1", 1);
        const auto motion = std::filesystem::temp_directory_path() / "posesynth_xr_sim_bench.toml";
        std::ofstream(motion) << "version = 1\nloop = true\n[[device]]\nname = \"head\"\n"
                                 "keys = [ { t = 0.0, position = [0, 1.6, 0] }, { t = 1.0, position = [1, 1.6, 0], rotation = [0, 90, 0] },"
                                 " { t = 2.0, position = [0, 1.6, 0] } ]\n";
        setenv("POSESYNTH_SIM_MOTION", motion.c_str(), 1);
        const char* exts[] = {XR_MND_HEADLESS_EXTENSION_NAME, XR_EXT_HAND_TRACKING_EXTENSION_NAME};
        XrInstanceCreateInfo ci{XR_TYPE_INSTANCE_CREATE_INFO, nullptr, 0, {}, 0, nullptr, 2, exts};
        std::snprintf(ci.applicationInfo.applicationName, sizeof(ci.applicationInfo.applicationName), "xr_sim_bench");
        ci.applicationInfo.apiVersion = XR_MAKE_VERSION(1, 0, 0);
        if (xrCreateInstance(&ci, &instance) != XR_SUCCESS) std::abort();
        XrSystemGetInfo gi{XR_TYPE_SYSTEM_GET_INFO, nullptr, XR_FORM_FACTOR_HEAD_MOUNTED_DISPLAY};
        XrSystemId sys = 0;
        xrGetSystem(instance, &gi, &sys);
        XrSessionCreateInfo si{XR_TYPE_SESSION_CREATE_INFO, nullptr, 0, sys};
        if (xrCreateSession(instance, &si, &session) != XR_SUCCESS) std::abort();
        XrReferenceSpaceCreateInfo rs{XR_TYPE_REFERENCE_SPACE_CREATE_INFO, nullptr, XR_REFERENCE_SPACE_TYPE_STAGE,
                                      {{0, 0, 0, 1}, {0, 0, 0}}};
        xrCreateReferenceSpace(session, &rs, &stage);
        rs.referenceSpaceType = XR_REFERENCE_SPACE_TYPE_VIEW;
        xrCreateReferenceSpace(session, &rs, &view);
        XrSessionBeginInfo bi{XR_TYPE_SESSION_BEGIN_INFO, nullptr, XR_VIEW_CONFIGURATION_TYPE_PRIMARY_STEREO};
        xrBeginSession(session, &bi);
        PFN_xrVoidFunction fn = nullptr;
        xrGetInstanceProcAddr(instance, "xrCreateHandTrackerEXT", &fn);
        XrHandTrackerCreateInfoEXT hci{XR_TYPE_HAND_TRACKER_CREATE_INFO_EXT, nullptr, XR_HAND_LEFT_EXT,
                                       XR_HAND_JOINT_SET_DEFAULT_EXT};
        reinterpret_cast<PFN_xrCreateHandTrackerEXT>(fn)(session, &hci, &hand);
        xrGetInstanceProcAddr(instance, "xrLocateHandJointsEXT", &fn);
        locateHand = reinterpret_cast<PFN_xrLocateHandJointsEXT>(fn);
        for (int i = 0; i < 3; ++i) frame();
    }
    ~Sim() {
        xrDestroySession(session);
        xrDestroyInstance(instance);
    }
    void frame() {
        XrFrameState fs{XR_TYPE_FRAME_STATE};
        xrWaitFrame(session, nullptr, &fs);
        xrBeginFrame(session, nullptr);
        XrFrameEndInfo ei{XR_TYPE_FRAME_END_INFO, nullptr, fs.predictedDisplayTime, XR_ENVIRONMENT_BLEND_MODE_OPAQUE, 0, nullptr};
        xrEndFrame(session, &ei);
        XrEventDataBuffer e{XR_TYPE_EVENT_DATA_BUFFER};
        while (xrPollEvent(instance, &e) == XR_SUCCESS) e = XrEventDataBuffer{XR_TYPE_EVENT_DATA_BUFFER};
        lastTime = fs.predictedDisplayTime;
    }
};

Sim& sim() {
    static Sim s;
    return s;
}

void BM_FixedStepEmptyFrame(benchmark::State& state) {
    Sim& s = sim();
    for (auto _ : state) s.frame();
}
BENCHMARK(BM_FixedStepEmptyFrame);

void BM_LocateViewInStage(benchmark::State& state) {
    Sim& s = sim();
    XrSpaceLocation loc{XR_TYPE_SPACE_LOCATION};
    XrTime t = s.lastTime;
    for (auto _ : state) {
        xrLocateSpace(s.view, s.stage, t += 1000, &loc);
        benchmark::DoNotOptimize(loc.pose.position.x);
    }
}
BENCHMARK(BM_LocateViewInStage);

void BM_LocateViews(benchmark::State& state) {
    Sim& s = sim();
    XrViewLocateInfo vi{XR_TYPE_VIEW_LOCATE_INFO, nullptr, XR_VIEW_CONFIGURATION_TYPE_PRIMARY_STEREO, s.lastTime, s.stage};
    XrViewState vs{XR_TYPE_VIEW_STATE};
    XrView views[2] = {{XR_TYPE_VIEW}, {XR_TYPE_VIEW}};
    uint32_t n = 0;
    for (auto _ : state) {
        vi.displayTime += 1000;
        xrLocateViews(s.session, &vi, &vs, 2, &n, views);
        benchmark::DoNotOptimize(views[1].pose.position.x);
    }
}
BENCHMARK(BM_LocateViews);

void BM_LocateHandJoints(benchmark::State& state) {
    Sim& s = sim();
    XrHandJointLocationEXT joints[XR_HAND_JOINT_COUNT_EXT];
    XrHandJointLocationsEXT locs{XR_TYPE_HAND_JOINT_LOCATIONS_EXT, nullptr, XR_FALSE, XR_HAND_JOINT_COUNT_EXT, joints};
    XrHandJointsLocateInfoEXT li{XR_TYPE_HAND_JOINTS_LOCATE_INFO_EXT, nullptr, s.stage, s.lastTime};
    for (auto _ : state) {
        li.time += 1000;
        s.locateHand(s.hand, &li, &locs);
        benchmark::DoNotOptimize(joints[10].pose.position.x);
    }
}
BENCHMARK(BM_LocateHandJoints);

}  // namespace

BENCHMARK_MAIN();
