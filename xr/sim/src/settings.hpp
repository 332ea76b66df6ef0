#pragma once
// The simulated runtime's settings: environment variables POSESYNTH_SIM_*, optionally a TOML file
// (POSESYNTH_SIM_CONFIG) with the same keys in lower case; the environment wins. No OpenXR types.

#include "posesynth/core/result.hpp"

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace posesynth::xrsim {

struct Injection {
    enum class Kind : uint8_t { Exit = 1, LossPending, InstanceLoss };
    Kind kind = Kind::Exit;
    uint64_t frame = 0;  // 0-based xrWaitFrame count
};

// The runtime's XrTime: CLOCK_MONOTONIC (as SteamVR and in-process Monado builds on Linux), or
// counted from instance start plus an offset (as monado-service does), so that apps which assume
// XrTime == CLOCK_MONOTONIC are caught and XR_KHR_convert_timespec_time is exercised.
enum class ClockMode : uint8_t { Monotonic = 0, Offset };

// How headless (XR_MND_headless) sessions run frames: a normal frame loop, or none at all, as a
// runtime without a compositor does (xrWaitFrame returns at once with shouldRender = false and
// predictedDisplayTime = 0; xrBeginFrame and xrEndFrame return XR_ERROR_CALL_ORDER_INVALID).
enum class HeadlessFrames : uint8_t { Loop = 0, None };

struct Settings {
    std::string motion;  // empty: neutral pose
    bool fixedStep = false;
    double refreshHz = 90.0;
    uint32_t width = 720, height = 800;  // per eye
    std::string captureDir;
    uint32_t captureEvery = 1;
    std::vector<Injection> inject;
    uint32_t recoverMs = 500;
    bool unavailable = false;
    float ipdMm = 63.0f;
    std::array<float, 4> fovDegrees{-45.0f, 45.0f, 45.0f, -45.0f};  // left, right, up, down
    ClockMode clock = ClockMode::Monotonic;
    uint64_t clockOffsetMs = 0;  // offset clock: XrTime at instance start; 0 = random
    std::vector<std::string> hideExtensions;  // extensions not offered (to test apps without them)
    HeadlessFrames headlessFrames = HeadlessFrames::Loop;
};

// Reads the environment (and the config file it names). Errors name the variable or file:line and key.
core::Result<Settings> loadSettings();

}  // namespace posesynth::xrsim
