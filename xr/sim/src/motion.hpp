#pragma once
// The simulated devices' motion: a scripted TOML file, a BVH clip, or the neutral standing pose.
// Plain core types (no OpenXR): poses are in the STAGE frame (floor origin, +Y up, metres), the
// head is the VIEW pose (-Z forward), hands are controller grip poses. Sampling is const, does not
// allocate and may be called at any time (interpolated, held outside the keys, or looped).

#include "posesynth/core/math.hpp"
#include "posesynth/core/result.hpp"
#include "posesynth/core/rig.hpp"
#include "posesynth/tomlread/reader.hpp"

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace posesynth::xrsim {

// The simulated devices are the body sites of core::kBodySites that have a device of their own
// (every site but the aim poses, which follow the grips), named in motion files by their snake
// names ("head", "left_hand", ... "right_shoulder"; the tracker names are the HTCX role names).
std::optional<core::BindPoint> deviceFromName(std::string_view name);

struct DeviceSample {
    core::Transform pose;  // STAGE frame
    bool tracked = false;
};

struct InputSample {
    float trigger = 0.0f;
    float squeeze = 0.0f;
    float thumbstickX = 0.0f;
    float thumbstickY = 0.0f;
    bool a = false, b = false, x = false, y = false, menu = false, thumbstickClick = false;
};

struct PoseKey {
    double t = 0.0;
    core::Transform pose;
    bool tracked = true;
};
struct InputKey {
    double t = 0.0;
    InputSample value;
};
struct CurlKey {
    double t = 0.0;
    float curl = 0.0f;
    std::array<core::Vec3, 26> joints{};  // grip frame; used when the track has explicit joints
};

inline constexpr float kRelaxedCurl = 0.2f;
inline constexpr size_t kHandJointCount = 26;

class MotionSource {
public:
    // Neutral standing pose: head (0, 1.6, 0), grips (-/+0.2, 0.85, 0), no trackers.
    MotionSource();
    // By extension: .toml scripted motion, .bvh clip. A scripted file's errors are all reported,
    // one a line, each as file:line:column: error: message (tomlread::Diagnostic::format).
    static core::Result<MotionSource> load(const std::string& path);
    static core::Result<MotionSource> parseToml(std::string_view text, const std::string& sourceName);
    // The same, adding every problem to `diagnostics`; nullopt when there was an error.
    static std::optional<MotionSource> parseToml(std::string_view text, const std::string& sourceName,
                                                 tomlread::Diagnostics& diagnostics);
    // A session recording's user, "DIR" or "DIR#USER" (recorded_motion.hpp). Errors name the file.
    static core::Result<MotionSource> loadRecording(const std::string& motion);

    bool present(core::BindPoint d) const { return present_[static_cast<size_t>(d)]; }
    DeviceSample sample(core::BindPoint d, double t) const;
    InputSample input(int hand, double t) const;  // hand 0 left, 1 right
    float curl(int hand, double t) const;
    bool hasHandTrack(int hand) const { return !curls_[hand].empty(); }
    // The 26 hand joints (XR_EXT_hand_tracking order) at time t for a grip pose, in grip's frame.
    void handJoints(int hand, double t, const core::Transform& grip, std::array<core::Transform, 26>& joints,
                    std::array<float, 26>& radii) const;
    double duration() const { return duration_; }
    bool looped() const { return loop_; }
    const std::string& description() const { return description_; }

    // For tests and the BVH importer.
    void setTrack(core::BindPoint d, std::vector<PoseKey> keys);

private:
    // parseToml's steps: the [[device]], [[input]] and [[hand]] tables.
    void readDevices(const tomlread::Node& root, tomlread::Diagnostics& d);
    void readInputs(const tomlread::Node& root, tomlread::Diagnostics& d);
    void readHands(const tomlread::Node& root, tomlread::Diagnostics& d);
    double wrap(double t) const;
    void updateDuration();

    std::array<std::vector<PoseKey>, core::kBindPointCount> tracks_{};  // by BindPoint (aims stay empty)
    std::array<bool, core::kBindPointCount> present_{};
    std::array<std::vector<InputKey>, 2> inputs_{};
    std::array<std::vector<CurlKey>, 2> curls_{};
    std::array<bool, 2> explicitJoints_{};  // the hand track has joint positions (curl keys converted)
    bool loop_ = false;
    double duration_ = 0.0;
    std::string description_ = "neutral standing pose";
};

// A procedural hand (XR_EXT_hand_tracking joint order) for a grip pose: 0 open .. 1 fist.
// Joint poses are in the same frame as `grip`; radii in metres.
void proceduralHand(int hand, float curl, const core::Transform& grip, std::array<core::Transform, kHandJointCount>& joints,
                    std::array<float, kHandJointCount>& radii);

}  // namespace posesynth::xrsim
