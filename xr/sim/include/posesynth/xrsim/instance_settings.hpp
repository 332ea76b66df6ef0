#pragma once
// How an application hands the simulated runtime its settings without touching the process
// environment: an XrSimSettingsPOSESYNTH chained to XrInstanceCreateInfo::next. It carries
// key = value pairs with the keys and value spelling of the POSESYNTH_SIM_CONFIG file
// (xr/sim/README.md, "Settings"): e.g. {"motion", "/path/clip.bvh"}, {"fixed_step", "1"}.
// Read once, by xrCreateInstance; every instance reads its own chain, so nothing carries over
// from one instance (or run) to the next. Precedence: the config file, then this chain, then the
// POSESYNTH_SIM_* environment variables (a user's environment wins over what the app asks for).
// Other runtimes never see the struct: chain it only to the simulated runtime ("sim").
// Not a registered OpenXR extension: the structure type is taken from an unused range.
#include <openxr/openxr.h>

#include <cstdint>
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
    // The struct for XrInstanceCreateInfo::next (its own next: `next`); null when empty.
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
