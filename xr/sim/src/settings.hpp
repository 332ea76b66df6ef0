#pragma once
// The simulated runtime's settings: optionally a TOML file (POSESYNTH_SIM_CONFIG), then what the
// application chained to xrCreateInstance (posesynth/xrsim/instance_settings.hpp), then the
// environment variables POSESYNTH_SIM_* (same keys in upper case); the later wins. No OpenXR types.

#include "posesynth/core/result.hpp"

#include <array>
#include <cstdint>
#include <string>
#include <utility>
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

// One setting as the application gave it (key as in the config file, value as the variable spells it).
using SettingText = std::pair<std::string, std::string>;

// Reads the config file the environment names, then `fromApp`, then the environment. Errors name
// the variable, the file:line and key, or the application's setting.
core::Result<Settings> loadSettings(const std::vector<SettingText>& fromApp = {});

}  // namespace posesynth::xrsim
