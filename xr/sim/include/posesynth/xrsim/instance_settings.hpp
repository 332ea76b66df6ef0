#pragma once
// How an application hands the simulated runtime its settings without touching the process
// environment: an XrSimSettingsPOSESYNTH, named in the instance's engine name
// (XrApplicationInfo::engineName "PoseSynth posesynth-sim-settings=0x<address>", see
// InstanceSettings::engineName). It carries key = value
// pairs with the keys and value spelling of the POSESYNTH_SIM_CONFIG file (xr/sim/README.md,
// "Settings"): e.g. {"motion", "/path/clip.bvh"}, {"fixed_step", "1"}. Read once, by
// xrCreateInstance; every instance reads its own, so nothing carries over from one instance (or
// run) to the next. Precedence: the config file, then these settings, then the POSESYNTH_SIM_*
// environment variables (a user's environment wins over what the app asks for).
// Not chained to XrInstanceCreateInfo::next: the OpenXR validation layer refuses a structure it
// does not know in a next chain, while an engine name is free text to every runtime and layer. The
// address is only meaningful in-process, which the simulated runtime always is (a shared library
// the loader loads). Not a registered OpenXR extension: the structure type is from an unused range.
#include <openxr/openxr.h>

#include <cstdint>
#include <cstdio>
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

namespace posesynth::xrsim {

// The application's side: owns the strings and the struct to chain (valid while it lives and is
// not changed; move-safe because the struct is rebuilt by chain()).
class InstanceSettings {
public:
    void set(std::string key, std::string value) {
        for (auto& [k, v] : settings_)
            if (k == key) {
                v = std::move(value);
                return;
            }
        settings_.emplace_back(std::move(key), std::move(value));
    }
    bool empty() const { return settings_.empty(); }
    const std::vector<std::pair<std::string, std::string>>& settings() const { return settings_; }
    // "`base` posesynth-sim-settings=0x<address of chain()>" (`base` alone when empty): the
    // engine name that names these settings. Valid while this object lives and is not changed.
    std::string engineName(const std::string& base) {
        const XrSimSettingsPOSESYNTH* c = chain();
        if (!c) return base;
        char text[64];
        std::snprintf(text, sizeof text, " %s0x%llx", kEngineNameKey,
                      static_cast<unsigned long long>(reinterpret_cast<uintptr_t>(c)));
        return base + text;
    }
    static constexpr const char* kEngineNameKey = "posesynth-sim-settings=";

    // The struct the engine name points at (its `next`: `next`); null when empty.
    const XrSimSettingsPOSESYNTH* chain(const void* next = nullptr) {
        if (settings_.empty()) return nullptr;
        keys_.clear();
        values_.clear();
        for (const auto& [k, v] : settings_) {
            keys_.push_back(k.c_str());
            values_.push_back(v.c_str());
        }
        chain_ = {XR_TYPE_SIM_SETTINGS_POSESYNTH, next, static_cast<uint32_t>(settings_.size()), keys_.data(),
                  values_.data()};
        return &chain_;
    }

private:
    std::vector<std::pair<std::string, std::string>> settings_;
    std::vector<const char*> keys_, values_;
    XrSimSettingsPOSESYNTH chain_{};
};

}  // namespace posesynth::xrsim
