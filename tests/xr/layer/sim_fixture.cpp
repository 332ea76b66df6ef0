#include "sim_fixture.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <thread>
#include <unistd.h>

namespace fs = std::filesystem;

namespace simtest {

SimEnvironment::SimEnvironment() {
    dir_ = fs::temp_directory_path() /
           ("posesynth_xr_layer_" + std::to_string(::getpid()) + "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    ::setenv("XR_RUNTIME_JSON", POSESYNTH_SIM_MANIFEST_PATH, 1);
    for (const char* v : {"POSESYNTH_SIM_CONFIG", "POSESYNTH_SIM_MOTION", "POSESYNTH_SIM_REFRESH_HZ", "POSESYNTH_SIM_RESOLUTION",
                          "POSESYNTH_SIM_CAPTURE_DIR", "POSESYNTH_SIM_CAPTURE_EVERY", "POSESYNTH_SIM_INJECT", "POSESYNTH_SIM_RECOVER_MS",
                          "POSESYNTH_SIM_UNAVAILABLE", "POSESYNTH_SIM_IPD_MM", "POSESYNTH_SIM_FOV", "POSESYNTH_SIM_CLOCK",
                          "POSESYNTH_SIM_CLOCK_OFFSET_MS", "POSESYNTH_SIM_HIDE_EXTENSIONS", "POSESYNTH_SIM_HEADLESS_FRAMES"})
        ::unsetenv(v);
    ::setenv("POSESYNTH_SIM_FIXED_STEP", "1", 1);
}

SimEnvironment::~SimEnvironment() {
    std::error_code ec;
    fs::remove_all(dir_, ec);
}

fs::path SimEnvironment::setMotion(const std::string& toml, const std::string& name) {
    const fs::path p = dir_ / name;
    std::ofstream(p) << toml;
    ::setenv("POSESYNTH_SIM_MOTION", p.c_str(), 1);
    return p;
}

posesynth::xr::PollResult Driver::step(const FrameFn& onFrame) {
    const posesynth::xr::PollResult r = ctx_.pollEvents();
    for (uint8_t i = 0; i < r.transitionCount; ++i) states.push_back(r.transitions[i]);
    if (r.lost) ++lostPolls;
    if (r.recovered) ++recoveries;
    if (r.exitRequested) exitRequested = true;
    if (!ctx_.isRunning()) {
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
        return r;
    }
    FrameRecord f;
    f.timing = ctx_.waitFrame();
    if (!f.timing.valid) return r;
    ctx_.beginFrame();
    ctx_.syncInput(f.timing, f.rig, f.input);
    const posesynth::xr::Views* views = onFrame ? onFrame(f) : nullptr;
    ctx_.endFrame(f.timing.shouldRender ? views : nullptr);
    frames.push_back(f);
    return r;
}

bool Driver::runUntil(const std::function<bool()>& pred, int maxSteps, const FrameFn& onFrame) {
    for (int i = 0; i < maxSteps; ++i) {
        if (pred()) return true;
        step(onFrame);
    }
    return pred();
}

}  // namespace simtest
