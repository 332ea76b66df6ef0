// The example plugin's rig source (docs/converters.md, "Plugins"): a rig source kind a lab could
// add without rebuilding PoseSynth. `source = "example_circle"` walks the user's devices round a
// circle about the floor origin, facing the way they go:
//
//   [users.A]
//   source = "example_circle"
//   radius = 1.5      # metres, (0, 100]; default 1
//   period_s = 6      # seconds per lap, [0.1, 3600]; default 4
//   height = 1.7      # the head above the floor, metres, [0.5, 2.5]; default 1.7
//
// A rig source is one class (core::RigSource) plus one registration (addRigSource below), here
// with a key check (run by posesynth validate and every command's load) and offline = true.
#include "posesynth/config/plugin.hpp"
#include "posesynth/core/math.hpp"
#include "posesynth/core/rig.hpp"
#include "posesynth/core/rig_source.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

namespace example {

using namespace posesynth;

class CircleSource final : public core::RigSource {
public:
    static constexpr std::string_view kKind = "example_circle";

    CircleSource(float radius, float periodSeconds, float height)
        : radius_(radius), period_(periodSeconds), height_(height) {}

    std::string_view kind() const override { return kKind; }
    std::string describe() const override {
        char text[96];
        std::snprintf(text, sizeof text, "walks a circle of radius %g m every %g s (example plugin)", radius_, period_);
        return text;
    }

    // Allocates nothing: a fixed-size rig from the experiment time alone.
    bool sample(const core::SampleRequest& request, core::RigSample& out) override {
        const float angle = 6.2831853f * static_cast<float>(std::fmod(request.experimentTime / period_, 1.0));
        const core::Vec3 at{radius_ * std::sin(angle), 0.0f, radius_ * std::cos(angle)};
        // Anticlockwise seen from above: the walking direction is the tangent (cos, 0, -sin). The
        // head looks along its -Z, so its yaw turns -Z onto that direction.
        const float yaw = angle + 3.14159265f * 0.5f;
        const core::Quat facing = core::quatFromAxisAngle({0.0f, 1.0f, 0.0f}, yaw);
        auto place = [&](const core::Vec3& local) { return at + facing * local; };  // local: +X right, -Z ahead
        out.rig = core::Rig{};
        out.rig.set(core::BindPoint::Head, core::Transform{place({0.0f, height_, 0.0f}), facing});
        out.rig.set(core::BindPoint::LeftHand, core::Transform{place({-0.25f, height_ - 0.6f, -0.2f}), facing});
        out.rig.set(core::BindPoint::RightHand, core::Transform{place({0.25f, height_ - 0.6f, -0.2f}), facing});
        out.hostTimeNs = 0;
        out.displayTimeNs = request.displayTimeNs;
        out.calibrate = false;
        return true;
    }

private:
    float radius_, period_, height_;
};

// One of the kind's keys as a number in [lo, hi], else the fallback; false with an error (naming
// the key and what was written) added to `errors` when the text is not such a number.
bool numberKey(const config::UserSpec& user, const std::string& key, double lo, double hi, bool openLow, double& value,
               std::vector<config::RigSourceKeyError>& errors) {
    const auto it = user.sourceOptions.find(key);
    if (it == user.sourceOptions.end()) return true;
    const char* text = it->second.c_str();
    char* end = nullptr;
    const double v = std::strtod(text, &end);
    const bool inRange = std::isfinite(v) && (openLow ? v > lo : v >= lo) && v <= hi;
    if (end == text || *end != '\0' || !inRange) {
        char range[64];
        std::snprintf(range, sizeof range, "%s%g, %g]", openLow ? "(" : "[", lo, hi);
        errors.push_back({key, "'" + key + "' must be a number in " + range + ", found " + it->second +
                                   " (source = \"" + std::string(CircleSource::kKind) + "\", example plugin)"});
        return false;
    }
    value = v;
    return true;
}

struct CircleKeys {
    double radius = 1.0, period = 4.0, height = 1.7;
};

// The user's keys, each checked: what the factory refuses and what the check reports are one code.
std::vector<config::RigSourceKeyError> readKeys(const config::UserSpec& user, CircleKeys& keys) {
    std::vector<config::RigSourceKeyError> errors;
    numberKey(user, "radius", 0.0, 100.0, true, keys.radius, errors);
    numberKey(user, "period_s", 0.1, 3600.0, false, keys.period, errors);
    numberKey(user, "height", 0.5, 2.5, false, keys.height, errors);
    return errors;
}

std::vector<config::RigSourceKeyError> checkCircle(const config::UserSpec& user) {
    CircleKeys keys;
    return readKeys(user, keys);
}

core::Result<std::unique_ptr<core::RigSource>> makeCircle(const config::UserSpec& user,
                                                          const config::PluginRigSourceContext&) {
    CircleKeys keys;
    if (const auto errors = readKeys(user, keys); !errors.empty()) return core::Status::error(errors.front().message);
    return std::unique_ptr<core::RigSource>(std::make_unique<CircleSource>(
        static_cast<float>(keys.radius), static_cast<float>(keys.period), static_cast<float>(keys.height)));
}

// offline = true: the rig is a function of the experiment time and the keys alone (no headset, no
// wall clock), so evaluate and offline replays drive the user with it, deterministically.
void registerCircleSource(config::PluginRegistrar& r) {
    r.addRigSource({std::string(CircleSource::kKind),
                    "example plugin: the devices walk a circle about the floor origin",
                    {"radius", "period_s", "height"},
                    /*offline=*/true},
                   makeCircle, checkCircle);
}

}  // namespace example
