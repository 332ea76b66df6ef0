#include "settings.hpp"

#include <algorithm>

#include "posesynth/core/file_read.hpp"

#include "posesynth/tomlread/reader.hpp"

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <optional>

namespace posesynth::xrsim {
namespace {

struct Source {
    std::string name;  // "POSESYNTH_SIM_X" or "file.toml:12: x"
};

bool parseBool(const std::string& text, bool& out) {
    if (text == "1" || text == "true" || text == "yes" || text == "on") return out = true, true;
    if (text == "0" || text == "false" || text == "no" || text == "off" || text.empty()) return out = false, true;
    return false;
}

bool parseNumber(const std::string& text, double& out) {
    if (text.empty()) return false;
    char* end = nullptr;
    errno = 0;
    out = std::strtod(text.c_str(), &end);
    return errno == 0 && end && *end == '\0' && std::isfinite(out);
}

bool parseUnsigned(const std::string& text, uint64_t& out) {
    if (text.empty() || text[0] == '-' || text[0] == '+') return false;
    char* end = nullptr;
    errno = 0;
    out = std::strtoull(text.c_str(), &end, 10);
    return errno == 0 && end && *end == '\0';
}

std::string trim(std::string s) {
    while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.pop_back();
    size_t i = 0;
    while (i < s.size() && (s[i] == ' ' || s[i] == '\t')) ++i;
    return s.substr(i);
}

// Applies one setting given as text. Returns an error message (without the source prefix) or "".
std::string apply(Settings& s, const std::string& key, const std::string& value) {
    if (key == "motion") {
        s.motion = value;
    } else if (key == "fixed_step") {
        if (!parseBool(value, s.fixedStep)) return "expected 0 or 1, got \"" + value + "\"";
    } else if (key == "refresh_hz") {
        double hz = 0.0;
        if (!parseNumber(value, hz) || hz < 1.0 || hz > 1000.0) return "expected a rate in Hz in [1, 1000], got \"" + value + "\"";
        s.refreshHz = hz;
    } else if (key == "resolution") {
        const size_t x = value.find('x');
        uint64_t w = 0, h = 0;
        if (x == std::string::npos || !parseUnsigned(value.substr(0, x), w) || !parseUnsigned(value.substr(x + 1), h) ||
            w == 0 || h == 0 || w > 8192 || h > 8192)
            return "expected WxH per eye (1..8192), got \"" + value + "\"";
        s.width = static_cast<uint32_t>(w);
        s.height = static_cast<uint32_t>(h);
    } else if (key == "capture_dir") {
        s.captureDir = value;
    } else if (key == "capture_every") {
        uint64_t n = 0;
        if (!parseUnsigned(value, n) || n == 0 || n > 1000000) return "expected a frame count >= 1, got \"" + value + "\"";
        s.captureEvery = static_cast<uint32_t>(n);
    } else if (key == "inject") {
        s.inject.clear();
        size_t start = 0;
        while (start <= value.size()) {
            size_t comma = value.find(',', start);
            if (comma == std::string::npos) comma = value.size();
            const std::string item = trim(value.substr(start, comma - start));
            start = comma + 1;
            if (item.empty()) {
                if (comma == value.size()) break;
                continue;
            }
            const size_t at = item.find('@');
            uint64_t frame = 0;
            if (at == std::string::npos || !parseUnsigned(item.substr(at + 1), frame))
                return "\"" + item + "\": expected kind@frame (exit@F, loss_pending@F, instance_loss@F)";
            const std::string kind = item.substr(0, at);
            Injection inj;
            inj.frame = frame;
            if (kind == "exit") inj.kind = Injection::Kind::Exit;
            else if (kind == "loss_pending") inj.kind = Injection::Kind::LossPending;
            else if (kind == "instance_loss") inj.kind = Injection::Kind::InstanceLoss;
            else return "\"" + item + "\": unknown kind \"" + kind + "\" (exit, loss_pending, instance_loss)";
            s.inject.push_back(inj);
        }
    } else if (key == "recover_ms") {
        uint64_t ms = 0;
        if (!parseUnsigned(value, ms) || ms > 600000) return "expected milliseconds in [0, 600000], got \"" + value + "\"";
        s.recoverMs = static_cast<uint32_t>(ms);
    } else if (key == "unavailable") {
        if (!parseBool(value, s.unavailable)) return "expected 0 or 1, got \"" + value + "\"";
    } else if (key == "ipd_mm") {
        double mm = 0.0;
        if (!parseNumber(value, mm) || mm < 0.0 || mm > 200.0) return "expected millimetres in [0, 200], got \"" + value + "\"";
        s.ipdMm = static_cast<float>(mm);
    } else if (key == "fov") {
        std::array<float, 4> f{};
        size_t start = 0;
        for (int i = 0; i < 4; ++i) {
            size_t comma = value.find(',', start);
            if ((i < 3) == (comma == std::string::npos)) return "expected left,right,up,down in degrees, got \"" + value + "\"";
            if (comma == std::string::npos) comma = value.size();
            double v = 0.0;
            if (!parseNumber(trim(value.substr(start, comma - start)), v) || std::abs(v) >= 89.0)
                return "expected left,right,up,down in degrees (|angle| < 89), got \"" + value + "\"";
            f[static_cast<size_t>(i)] = static_cast<float>(v);
            start = comma + 1;
        }
        if (f[0] >= f[1] || f[3] >= f[2]) return "left must be < right and down < up, got \"" + value + "\"";
        s.fovDegrees = f;
    } else if (key == "clock") {
        if (value == "monotonic") s.clock = ClockMode::Monotonic;
        else if (value == "offset") s.clock = ClockMode::Offset;
        else return "expected \"monotonic\" or \"offset\", got \"" + value + "\"";
    } else if (key == "clock_offset_ms") {
        uint64_t ms = 0;
        // Up to about 31 years: XrTime (ns) stays far from overflow.
        if (!parseUnsigned(value, ms) || ms > 1'000'000'000'000ULL)
            return "expected milliseconds in [0, 1000000000000] (0 = random), got \"" + value + "\"";
        s.clockOffsetMs = ms;
    } else if (key == "hide_extensions") {
        s.hideExtensions.clear();
        size_t start = 0;
        while (start <= value.size()) {
            size_t comma = value.find(',', start);
            if (comma == std::string::npos) comma = value.size();
            std::string item = trim(value.substr(start, comma - start));
            start = comma + 1;
            if (!item.empty()) s.hideExtensions.push_back(std::move(item));
        }
    } else if (key == "headless_frames") {
        if (value == "loop") s.headlessFrames = HeadlessFrames::Loop;
        else if (value == "none") s.headlessFrames = HeadlessFrames::None;
        else return "expected \"loop\" or \"none\", got \"" + value + "\"";
    } else {
        return "unknown key";
    }
    return {};
}

constexpr const char* kKeys[] = {"motion",     "fixed_step", "refresh_hz", "resolution", "capture_dir", "capture_every",
                                 "inject",     "recover_ms", "unavailable", "ipd_mm",     "fov",
                                 "clock",      "clock_offset_ms", "hide_extensions", "headless_frames"};

// A number as the environment variable would spell it: whole numbers without an exponent (the
// millisecond settings read them as integers), others exactly (shortest round trip).
std::string settingText(double v) {
    if (v == std::floor(v)) return std::to_string(static_cast<int64_t>(v));
    char buf[32];
    return std::string(buf, std::to_chars(buf, buf + sizeof buf, v).ptr);
}

std::string envName(const std::string& key) {
    std::string n = "POSESYNTH_SIM_";
    for (char c : key) n += static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
    return n;
}

}  // namespace

core::Result<Settings> loadSettings(const std::vector<SettingText>& fromApp) {
    Settings s;
    if (const char* file = std::getenv("POSESYNTH_SIM_CONFIG"); file && *file) {
        // Bounded and checked like every input file: a directory or a device is an error, not
        // an empty configuration.
        auto content = core::readFileBounded(file, core::kMaxExperimentBytes, "simulated-runtime configuration");
        if (!content) return core::Result<Settings>::failure(content.message());
        // The same reader as experiment and motion files: every problem, each at file:line:column.
        tomlread::Diagnostics diagnostics;
        const std::optional<tomlread::Document> doc = tomlread::parse(content.value(), file, diagnostics);
        const tomlread::Node root = doc ? doc->root() : tomlread::Node{};
        for (const std::string& key : root.exists() ? root.keys() : std::vector<std::string>{}) {
            const tomlread::Node v = root[key];
            const tomlread::SourceLocation at = root.keyLocation(key);
            std::string text;
            std::string problem;
            if (auto str = v.asString()) text = *str;
            else if (auto b = v.asBool()) text = *b ? "1" : "0";
            else if (v.isNumber()) {
                if (auto n = tomlread::checkNumber(v, -1e15, 1e15, problem)) text = settingText(*n);
            } else if (v.isArray() && key == "fov") {
                for (size_t i = 0; problem.empty() && i < v.size(); ++i) {
                    std::string why;
                    if (auto n = tomlread::checkNumber(v.at(i), -180.0, 180.0, why))
                        text += (i ? "," : "") + settingText(*n);
                    else
                        problem = "expected 4 angles in degrees: element " + std::to_string(i + 1) + " " + why;
                }
            } else if (v.isArray() && (key == "inject" || key == "hide_extensions")) {
                for (size_t i = 0; problem.empty() && i < v.size(); ++i) {
                    if (auto n = v.at(i).asString()) text += (i ? "," : "") + *n;
                    else problem = key == "inject" ? "expected strings like \"exit@120\"" : "expected extension names";
                }
            } else {
                problem = "unsupported value type " + v.typeName();
            }
            if (problem.empty()) {
                if (key == "motion" && !text.empty() && std::filesystem::path(text).is_relative())
                    text = (std::filesystem::path(file).parent_path() / text).string();
                problem = apply(s, key, text);
            }
            if (!problem.empty())
                diagnostics.error(at, key + ": " + problem,
                                  problem == "unknown key" ? "the keys: motion, fixed_step, refresh_hz, resolution, "
                                                             "capture_dir, capture_every, inject, recover_ms, unavailable, "
                                                             "ipd_mm, fov, clock, clock_offset_ms, hide_extensions, "
                                                             "headless_frames"
                                                           : "");
        }
        if (diagnostics.hasErrors()) return core::Result<Settings>::failure(diagnostics.formatAll());
    }
    for (const auto& [key, value] : fromApp) {
        if (std::find(std::begin(kKeys), std::end(kKeys), key) == std::end(kKeys))
            return core::Result<Settings>::failure("application setting '" + key + "': unknown key");
        if (std::string err = apply(s, key, value); !err.empty())
            return core::Result<Settings>::failure("application setting '" + key + "': " + err);
    }
    for (const char* key : kKeys) {
        const std::string name = envName(key);
        if (const char* value = std::getenv(name.c_str())) {
            if (std::string err = apply(s, key, value); !err.empty())
                return core::Result<Settings>::failure(name + ": " + err);
        }
    }
    return s;
}

}  // namespace posesynth::xrsim
