#pragma once
// Shared fixture of the xr/sim tests: points the real Khronos loader at the built runtime, resets
// every POSESYNTH_SIM_* variable, and wraps the raw OpenXR calls the tests repeat.

#include <time.h>
#include <openxr/openxr.h>

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace simtest {

inline constexpr const char* kSimVariables[] = {
    "POSESYNTH_SIM_CONFIG",  "POSESYNTH_SIM_MOTION",      "POSESYNTH_SIM_FIXED_STEP", "POSESYNTH_SIM_REFRESH_HZ",
    "POSESYNTH_SIM_RESOLUTION", "POSESYNTH_SIM_CAPTURE_DIR", "POSESYNTH_SIM_CAPTURE_EVERY", "POSESYNTH_SIM_INJECT",
    "POSESYNTH_SIM_RECOVER_MS", "POSESYNTH_SIM_UNAVAILABLE", "POSESYNTH_SIM_IPD_MM",    "POSESYNTH_SIM_FOV",
    "POSESYNTH_SIM_CLOCK",      "POSESYNTH_SIM_CLOCK_OFFSET_MS", "POSESYNTH_SIM_HIDE_EXTENSIONS", "POSESYNTH_SIM_HEADLESS_FRAMES"};

class SimTest : public ::testing::Test {
protected:
    void SetUp() override {
        setenv("XR_RUNTIME_JSON", POSESYNTH_SIM_MANIFEST_PATH, 1);
        for (const char* v : kSimVariables) unsetenv(v);
        setenv("POSESYNTH_SIM_FIXED_STEP", "1", 1);
        const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
        dir_ = std::filesystem::temp_directory_path() /
               (std::string("posesynth_xr_sim_") + info->test_suite_name() + "_" + info->name() + "_" + std::to_string(getpid()));
        std::filesystem::remove_all(dir_);
        std::filesystem::create_directories(dir_);
    }
    void TearDown() override {
        if (session_ != XR_NULL_HANDLE) xrDestroySession(session_);
        if (instance_ != XR_NULL_HANDLE) xrDestroyInstance(instance_);
        std::filesystem::remove_all(dir_);
    }

    std::filesystem::path writeFile(const std::string& name, const std::string& text) {
        const auto path = dir_ / name;
        std::ofstream(path) << text;
        return path;
    }
    void setMotion(const std::string& toml) { setenv("POSESYNTH_SIM_MOTION", writeFile("motion.toml", toml).c_str(), 1); }

    XrResult createInstance(std::vector<const char*> extensions = {XR_MND_HEADLESS_EXTENSION_NAME}, XrInstance* out = nullptr) {
        XrInstanceCreateInfo ci{XR_TYPE_INSTANCE_CREATE_INFO};
        std::snprintf(ci.applicationInfo.applicationName, sizeof(ci.applicationInfo.applicationName), "xr_sim_tests");
        ci.applicationInfo.apiVersion = XR_MAKE_VERSION(1, 0, 0);
        ci.enabledExtensionCount = static_cast<uint32_t>(extensions.size());
        ci.enabledExtensionNames = extensions.data();
        return xrCreateInstance(&ci, out ? out : &instance_);
    }
    XrSystemId system() {
        XrSystemGetInfo gi{XR_TYPE_SYSTEM_GET_INFO};
        gi.formFactor = XR_FORM_FACTOR_HEAD_MOUNTED_DISPLAY;
        XrSystemId id = XR_NULL_SYSTEM_ID;
        EXPECT_EQ(xrGetSystem(instance_, &gi, &id), XR_SUCCESS);
        return id;
    }
    XrResult createHeadlessSession() {
        XrSessionCreateInfo si{XR_TYPE_SESSION_CREATE_INFO};
        si.systemId = system();
        return xrCreateSession(instance_, &si, &session_);
    }
    // Polls every queued event; returns the session states in order.
    std::vector<XrSessionState> pollStates(std::vector<XrStructureType>* types = nullptr) {
        std::vector<XrSessionState> states;
        XrEventDataBuffer e{XR_TYPE_EVENT_DATA_BUFFER};
        while (xrPollEvent(instance_, &e) == XR_SUCCESS) {
            if (types) types->push_back(e.type);
            if (e.type == XR_TYPE_EVENT_DATA_SESSION_STATE_CHANGED)
                states.push_back(reinterpret_cast<XrEventDataSessionStateChanged*>(&e)->state);
            e = XrEventDataBuffer{XR_TYPE_EVENT_DATA_BUFFER};
        }
        return states;
    }
    XrResult beginSession() {
        XrSessionBeginInfo bi{XR_TYPE_SESSION_BEGIN_INFO};
        bi.primaryViewConfigurationType = XR_VIEW_CONFIGURATION_TYPE_PRIMARY_STEREO;
        return xrBeginSession(session_, &bi);
    }
    // One empty frame; returns the frame state.
    XrFrameState frame(XrResult* waitResult = nullptr) {
        XrFrameState fs{XR_TYPE_FRAME_STATE};
        XrFrameWaitInfo wi{XR_TYPE_FRAME_WAIT_INFO};
        const XrResult r = xrWaitFrame(session_, &wi, &fs);
        if (waitResult) *waitResult = r;
        if (XR_FAILED(r)) return fs;
        XrFrameBeginInfo bi{XR_TYPE_FRAME_BEGIN_INFO};
        EXPECT_TRUE(XR_SUCCEEDED(xrBeginFrame(session_, &bi)));
        XrFrameEndInfo ei{XR_TYPE_FRAME_END_INFO};
        ei.displayTime = fs.predictedDisplayTime;
        ei.environmentBlendMode = XR_ENVIRONMENT_BLEND_MODE_OPAQUE;
        EXPECT_TRUE(XR_SUCCEEDED(xrEndFrame(session_, &ei)));
        return fs;
    }
    XrSpace referenceSpace(XrReferenceSpaceType type, XrPosef offset = {{0, 0, 0, 1}, {0, 0, 0}}) {
        XrReferenceSpaceCreateInfo ci{XR_TYPE_REFERENCE_SPACE_CREATE_INFO};
        ci.referenceSpaceType = type;
        ci.poseInReferenceSpace = offset;
        XrSpace space = XR_NULL_HANDLE;
        EXPECT_EQ(xrCreateReferenceSpace(session_, &ci, &space), XR_SUCCESS);
        return space;
    }
    XrPath path(const char* s) {
        XrPath p = XR_NULL_PATH;
        EXPECT_EQ(xrStringToPath(instance_, s, &p), XR_SUCCESS) << s;
        return p;
    }
    template <class PFN>
    PFN proc(const char* name) {
        PFN_xrVoidFunction fn = nullptr;
        EXPECT_EQ(xrGetInstanceProcAddr(instance_, name, &fn), XR_SUCCESS) << name;
        return reinterpret_cast<PFN>(fn);
    }

    std::filesystem::path dir_;
    XrInstance instance_ = XR_NULL_HANDLE;
    XrSession session_ = XR_NULL_HANDLE;
};

}  // namespace simtest
