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
};

// Reads the environment (and the config file it names). Errors name the variable or file:line and key.
core::Result<Settings> loadSettings();

}  // namespace posesynth::xrsim
