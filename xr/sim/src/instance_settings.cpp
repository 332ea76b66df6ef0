// The application's side of the simulated runtime's settings channel (instance_settings.hpp).
#include "posesynth/xrsim/instance_settings.hpp"

#include <dlfcn.h>

#include <cstdio>

namespace posesynth::xrsim {

InstanceSettings& InstanceSettings::operator=(InstanceSettings&& other) noexcept {
    if (this == &other) return *this;
    unregister();
    settings_ = std::move(other.settings_);
    library_ = std::exchange(other.library_, nullptr);
    unregister_ = std::exchange(other.unregister_, nullptr);
    token_ = std::exchange(other.token_, 0);
    return *this;
}

void InstanceSettings::set(std::string key, std::string value) {
    unregister();
    for (auto& [k, v] : settings_)
        if (k == key) {
            v = std::move(value);
            return;
        }
    settings_.emplace_back(std::move(key), std::move(value));
}

void InstanceSettings::unregister() {
    if (token_ != 0 && unregister_) unregister_(token_);
    token_ = 0;
    unregister_ = nullptr;
    // The runtime is linked with -z nodelete: closing our handle never unloads it under the loader.
    if (library_) dlclose(library_);
    library_ = nullptr;
}

core::Result<std::string> InstanceSettings::engineName(const std::string& base,
                                                       const std::filesystem::path& runtimeLibrary) {
    unregister();
    if (settings_.empty()) return base;
    const std::string where = runtimeLibrary.string();
    void* library = dlopen(where.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (!library) {
        const char* why = dlerror();
        return core::Result<std::string>::failure("simulated runtime " + where +
                                                  ": cannot be loaded to pass it its settings (" +
                                                  (why ? why : "unknown error") + ")");
    }
    const auto registerFn =
        reinterpret_cast<posesynth_sim_register_settings_fn>(dlsym(library, kRegisterSettingsSymbol));
    const auto unregisterFn =
        reinterpret_cast<posesynth_sim_unregister_settings_fn>(dlsym(library, kUnregisterSettingsSymbol));
    if (!registerFn || !unregisterFn) {
        dlclose(library);
        return core::Result<std::string>::failure(
            "runtime library " + where + " has no " + kRegisterSettingsSymbol +
            ": it is not PoseSynth's simulated runtime, which alone takes these settings");
    }
    std::vector<const char*> keys, values;
    for (const auto& [k, v] : settings_) {
        keys.push_back(k.c_str());
        values.push_back(v.c_str());
    }
    const XrSimSettingsPOSESYNTH block{XR_TYPE_SIM_SETTINGS_POSESYNTH, nullptr, static_cast<uint32_t>(settings_.size()),
                                       keys.data(), values.data()};
    const uint64_t token = registerFn(&block);
    if (token == 0) {
        dlclose(library);
        return core::Result<std::string>::failure("simulated runtime " + where + " refused the settings");
    }
    library_ = library;
    unregister_ = unregisterFn;
    token_ = token;
    char text[64];
    std::snprintf(text, sizeof text, " %s%016llx", kEngineNameKey, static_cast<unsigned long long>(token));
    return base + text;
}

}  // namespace posesynth::xrsim
