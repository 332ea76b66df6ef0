#pragma once
// Shared set-up for tests that run the xr layer through the Khronos loader against xr/sim:
// a temporary directory, the sim's environment (fixed step, scripted motion) and a frame driver.

#include "posesynth/xr/context.hpp"

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace simtest {

// Points XR_RUNTIME_JSON at the built sim, turns on the fixed step and clears every other
// POSESYNTH_SIM_* variable; removes the directory at the end.
class SimEnvironment {
public:
    SimEnvironment();
    ~SimEnvironment();
    const std::filesystem::path& dir() const { return dir_; }
    // Writes a motion file into dir() and sets POSESYNTH_SIM_MOTION to it.
    std::filesystem::path setMotion(const std::string& toml, const std::string& name = "motion.toml");

private:
    std::filesystem::path dir_;
};

struct FrameRecord {
    posesynth::xr::FrameTiming timing;
    posesynth::core::Rig rig;
    posesynth::xr::FrameInput input;
};

// Drives one poll + (when running) one frame per step, like the app's loop.
class Driver {
public:
    explicit Driver(posesynth::xr::Context& ctx) : ctx_(ctx) {}
    // onFrame is called between beginFrame and endFrame with the frame's timing, rig and input;
    // it returns the views to submit (nullptr: no layers).
    using FrameFn = std::function<const posesynth::xr::Views*(const FrameRecord&)>;
    posesynth::xr::PollResult step(const FrameFn& onFrame = {});
    // Steps until pred() or maxSteps; returns whether pred() held.
    bool runUntil(const std::function<bool()>& pred, int maxSteps, const FrameFn& onFrame = {});

    std::vector<posesynth::xr::SessionState> states;  // every state reported, in order
    std::vector<FrameRecord> frames;
    int lostPolls = 0;
    int recoveries = 0;
    bool exitRequested = false;

private:
    posesynth::xr::Context& ctx_;
};

}  // namespace simtest
