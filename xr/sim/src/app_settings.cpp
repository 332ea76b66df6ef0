// The runtime's side of the settings channel (posesynth/xrsim/instance_settings.hpp): an
// application registers a settings block through an exported C function and names it in the
// instance's engine name by the random token it got back; xrCreateInstance looks the token up.
// Nothing an application writes in an engine name is ever dereferenced.
#include "posesynth/xrsim/instance_settings.hpp"
#include "runtime.hpp"

#include <cstdio>
#include <mutex>
#include <random>

using posesynth::xrsim::runtime;
using posesynth::xrsim::SettingText;

extern "C" {
__attribute__((visibility("default"))) uint64_t posesynth_sim_register_settings(const XrSimSettingsPOSESYNTH* settings);
__attribute__((visibility("default"))) void posesynth_sim_unregister_settings(uint64_t token);
}

uint64_t posesynth_sim_register_settings(const XrSimSettingsPOSESYNTH* settings) {
    if (!settings || settings->type != XR_TYPE_SIM_SETTINGS_POSESYNTH) return 0;
    if (settings->settingCount > 0 && (!settings->keys || !settings->values)) return 0;
    std::vector<SettingText> copy;
    for (uint32_t i = 0; i < settings->settingCount; ++i)
        if (settings->keys[i] && settings->values[i]) copy.emplace_back(settings->keys[i], settings->values[i]);
    std::lock_guard lock(runtime().mutex);
    static std::mt19937_64 tokens{(uint64_t{std::random_device{}()} << 32) ^ std::random_device{}()};
    uint64_t token = 0;
    while (token == 0 || runtime().appSettings.count(token) != 0) token = tokens();
    runtime().appSettings.emplace(token, std::move(copy));
    return token;
}

void posesynth_sim_unregister_settings(uint64_t token) {
    std::lock_guard lock(runtime().mutex);
    runtime().appSettings.erase(token);
}

namespace posesynth::xrsim {

std::vector<SettingText> registeredAppSettings(std::string_view engineName) {
    const std::string_view key = kEngineNameKey;
    const size_t at = engineName.find(key);
    if (at == std::string_view::npos) return {};
    // The token: 1 to 16 hex digits, up to the end of the name or a space.
    const std::string_view rest = engineName.substr(at + key.size());
    const std::string_view text = rest.substr(0, rest.find(' '));
    uint64_t token = 0;
    bool wellFormed = !text.empty() && text.size() <= 16;
    for (char c : text) {
        const int digit = c >= '0' && c <= '9'   ? c - '0'
                          : c >= 'a' && c <= 'f' ? c - 'a' + 10
                          : c >= 'A' && c <= 'F' ? c - 'A' + 10
                                                 : -1;
        wellFormed = wellFormed && digit >= 0;
        token = token << 4 | static_cast<uint64_t>(digit < 0 ? 0 : digit);
    }
    std::lock_guard lock(runtime().mutex);
    const auto found = wellFormed ? runtime().appSettings.find(token) : runtime().appSettings.end();
    if (found == runtime().appSettings.end()) {
        std::fprintf(
            stderr,
            "[posesynth_xr_sim] the engine name names settings \"%.*s\" that no one registered in this process "
            "(a foreign application, a stale or forged name): ignored, this instance has the default settings\n",
            static_cast<int>(std::min<size_t>(text.size(), 40)), text.data());
        return {};
    }
    return found->second;
}

}  // namespace posesynth::xrsim
