#pragma once
// How an application hands the simulated runtime its settings without touching the process
// environment, and without the runtime ever trusting an address it was given.
//
// The application registers its settings with the runtime library itself before xrCreateInstance:
// InstanceSettings::engineName() dlopen()s the library the runtime's manifest names (the loader's
// later dlopen of the same file gets the same, already loaded library), calls its exported
// posesynth_sim_register_settings, which copies the settings and answers a random 64-bit token,
// and returns the engine name "`base` posesynth-sim-settings=<16 hex digits>" for
// XrApplicationInfo::engineName. xrCreateInstance looks the token up among the blocks registered
// in this process; a token it does not know (a foreign application's engine name, a guess, a
// block already unregistered) is ignored with one log line, and that instance gets the defaults.
// The block stays registered while the InstanceSettings lives, so an instance the app re-creates
// after a loss (same engine name) gets the same settings; the destructor unregisters it, so
// nothing carries over from one run to the next, and two InstanceSettings are two blocks.
//
// Settings are key = value pairs with the keys and value spelling of the POSESYNTH_SIM_CONFIG file
// (xr/sim/README.md, "Settings"): e.g. {"motion", "/path/clip.bvh"}, {"fixed_step", "1"}.
// Precedence: the config file, then these settings, then the POSESYNTH_SIM_* environment variables
// (a user's environment wins over what the app asks for). Not chained to XrInstanceCreateInfo::next:
// the OpenXR validation layer refuses a structure it does not know in a next chain, while an engine
// name is free text to every runtime and layer. Not a registered OpenXR extension: the structure
// type is from an unused range.
#include "posesynth/core/result.hpp"

#include <openxr/openxr.h>

#include <cstdint>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

inline constexpr XrStructureType XR_TYPE_SIM_SETTINGS_POSESYNTH = static_cast<XrStructureType>(1000999001);

struct XrSimSettingsPOSESYNTH {
    XrStructureType type;  // XR_TYPE_SIM_SETTINGS_POSESYNTH
    const void* next;
    uint32_t settingCount;
    const char* const* keys;    // settingCount keys, as in the config file
    const char* const* values;  // settingCount values, as the environment variables spell them
};

extern "C" {
// Exported by libposesynth_xr_sim.so. Copies the settings (the caller's may go away at once) and
// returns a random non-zero token naming the copy; 0 when `settings` is null or not of the type.
using posesynth_sim_register_settings_fn = uint64_t (*)(const XrSimSettingsPOSESYNTH* settings);
// Forgets the block a token names; an unknown token is ignored.
using posesynth_sim_unregister_settings_fn = void (*)(uint64_t token);
}

namespace posesynth::xrsim {

inline constexpr const char* kRegisterSettingsSymbol = "posesynth_sim_register_settings";
inline constexpr const char* kUnregisterSettingsSymbol = "posesynth_sim_unregister_settings";
inline constexpr const char* kEngineNameKey = "posesynth-sim-settings=";

// The application's side: the settings, and their registration with the runtime library.
class InstanceSettings {
public:
    InstanceSettings() = default;
    InstanceSettings(InstanceSettings&& other) noexcept { *this = std::move(other); }
    InstanceSettings& operator=(InstanceSettings&& other) noexcept;
    InstanceSettings(const InstanceSettings&) = delete;
    InstanceSettings& operator=(const InstanceSettings&) = delete;
    ~InstanceSettings() { unregister(); }

    // Changing the settings forgets an earlier registration (engineName() registers them again).
    void set(std::string key, std::string value);
    bool empty() const { return settings_.empty(); }
    const std::vector<std::pair<std::string, std::string>>& settings() const { return settings_; }

    // Registers the settings with the simulated runtime whose library is `runtimeLibrary` (the
    // manifest's runtime.library_path as resolved: xr::RuntimeInfo::library) and returns the
    // engine name that names them: "`base` posesynth-sim-settings=<token>"; `base` alone when
    // there are no settings. Errors name the library: it cannot be loaded, or it is not
    // PoseSynth's simulated runtime (no registration entry point).
    core::Result<std::string> engineName(const std::string& base, const std::filesystem::path& runtimeLibrary);

    // The registered token; 0 when not registered.
    uint64_t token() const { return token_; }

private:
    void unregister();

    std::vector<std::pair<std::string, std::string>> settings_;
    void* library_ = nullptr;  // the dlopen handle the registration came from
    posesynth_sim_unregister_settings_fn unregister_ = nullptr;
    uint64_t token_ = 0;
};

}  // namespace posesynth::xrsim
