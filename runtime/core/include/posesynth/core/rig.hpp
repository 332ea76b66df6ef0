#pragma once
// A Rig is one user's tracked points under vendor-neutral bind names (paper §3.3): the xr layer
// fills it from whichever OpenXR runtime is active, a recording or a motion-capture clip can fill
// it too, and PoseMappers (IK) turn it into a Pose. Plain data, no OpenXR types.

#include "posesynth/core/math.hpp"

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

namespace posesynth::core {

// Tracked points. Value 0 is invalid. The values are the rig's array index and go on the wire
// (runtime/net) and into recordings: add a new site at the end, before Count. What each site is
// called and how each layer treats it lives in kBodySites below, not here.
enum class BindPoint : uint8_t {
    Invalid = 0,
    Head,      // the view (between the eyes); -Z forward, +Y up (OpenXR VIEW space)
    LeftHand,  // controller grip pose
    RightHand,
    LeftAim,  // controller aim (pointing) pose
    RightAim,
    Waist,  // a pelvis tracker
    Chest,
    LeftFoot,
    RightFoot,
    LeftKnee,
    RightKnee,
    LeftElbow,
    RightElbow,
    LeftShoulder,
    RightShoulder,
    Count
};
inline constexpr size_t kBindPointCount = static_cast<size_t>(BindPoint::Count);

// Where a site's pose comes from; decides how the xr layer binds it and whether the simulated
// runtime (xr/sim) has a device for it.
enum class SiteKind : uint8_t {
    Headset,  // the HMD's VIEW pose
    Grip,     // a controller's grip pose (a device of its own)
    Aim,      // a controller's aim pose: derived from the same controller as the grip, so no device
    Tracker,  // an XR_HTCX_vive_tracker_interaction role
};

// One row per body site: the single list every naming of a site is derived from. Adding a site
// (say a neck tracker) is a BindPoint value before Count and a row here; a Tracker row becomes an
// xr tracker role (BindConfig::trackerBinds) and an xr/sim device by itself, and rigs.csv gains
// its columns. What stays per site: where a solver uses it (runtime/ik), and the wire format of
// runtime/net, which sends every point (a new one changes the rig message).
struct BodySite {
    BindPoint point;
    // What experiment files and the UI call it ("HMD", "Left Hand"); rigs.csv lower-cases it.
    std::string_view bindName;
    // Motion files' device names and, for trackers, the HTCX role ("/user/vive_tracker_htcx/role/<name>").
    std::string_view snakeName;
    SiteKind kind;
    int8_t hand;  // 0 left, 1 right: the controller of a Grip or Aim site; -1 for the others

    // The simulated runtime (xr/sim) has a device for it: everything but the aim poses.
    constexpr bool hasOwnDevice() const { return kind != SiteKind::Aim; }
    constexpr bool isTracker() const { return kind == SiteKind::Tracker; }
};

inline constexpr std::array<BodySite, kBindPointCount - 1> kBodySites{{
    {BindPoint::Head, "HMD", "head", SiteKind::Headset, -1},
    {BindPoint::LeftHand, "Left Hand", "left_hand", SiteKind::Grip, 0},
    {BindPoint::RightHand, "Right Hand", "right_hand", SiteKind::Grip, 1},
    {BindPoint::LeftAim, "Left Aim", "left_aim", SiteKind::Aim, 0},
    {BindPoint::RightAim, "Right Aim", "right_aim", SiteKind::Aim, 1},
    {BindPoint::Waist, "Waist", "waist", SiteKind::Tracker, -1},
    {BindPoint::Chest, "Chest", "chest", SiteKind::Tracker, -1},
    {BindPoint::LeftFoot, "Left Foot", "left_foot", SiteKind::Tracker, -1},
    {BindPoint::RightFoot, "Right Foot", "right_foot", SiteKind::Tracker, -1},
    {BindPoint::LeftKnee, "Left Knee", "left_knee", SiteKind::Tracker, -1},
    {BindPoint::RightKnee, "Right Knee", "right_knee", SiteKind::Tracker, -1},
    {BindPoint::LeftElbow, "Left Elbow", "left_elbow", SiteKind::Tracker, -1},
    {BindPoint::RightElbow, "Right Elbow", "right_elbow", SiteKind::Tracker, -1},
    {BindPoint::LeftShoulder, "Left Shoulder", "left_shoulder", SiteKind::Tracker, -1},
    {BindPoint::RightShoulder, "Right Shoulder", "right_shoulder", SiteKind::Tracker, -1},
}};

namespace detail {
constexpr bool sitesInEnumOrder() {
    for (size_t i = 0; i < kBodySites.size(); ++i)
        if (static_cast<size_t>(kBodySites[i].point) != i + 1 || kBodySites[i].bindName.empty() ||
            kBodySites[i].snakeName.empty())
            return false;
    return true;
}
inline constexpr BodySite kNoSite{BindPoint::Invalid, {}, {}, SiteKind::Headset, -1};
constexpr size_t trackerSiteCount() {
    size_t n = 0;
    for (const BodySite& s : kBodySites) n += s.isTracker() ? 1 : 0;
    return n;
}
}  // namespace detail
// A BindPoint without a row (or rows out of order) would leave a gap in every derived view.
static_assert(detail::sitesInEnumOrder(), "kBodySites needs one row per BindPoint, in enum order, with both names");

// The row of a valid point (Invalid and Count have none: a row with empty names and kind Headset).
constexpr const BodySite& bodySite(BindPoint point) {
    const auto i = static_cast<size_t>(point);
    return i >= 1 && i <= kBodySites.size() ? kBodySites[i - 1] : detail::kNoSite;
}

// The tracker sites in table order: index i is xr's TrackerRole i and the sim's tracker i.
inline constexpr size_t kTrackerSiteCount = detail::trackerSiteCount();
inline constexpr std::array<BindPoint, kTrackerSiteCount> kTrackerSites = [] {
    std::array<BindPoint, kTrackerSiteCount> out{};
    size_t n = 0;
    for (const BodySite& s : kBodySites)
        if (s.isTracker()) out[n++] = s.point;
    return out;
}();

// The grip site of controller `hand` (0 left, 1 right); Invalid for any other number.
constexpr BindPoint gripSite(int hand) {
    for (const BodySite& s : kBodySites)
        if (s.kind == SiteKind::Grip && s.hand == hand) return s.point;
    return BindPoint::Invalid;
}

std::string_view bindName(BindPoint point);  // "HMD", "Left Hand", ...; empty for Invalid
std::optional<BindPoint> bindFromName(std::string_view name);
std::string_view snakeName(BindPoint point);  // "head", "left_hand", ...; empty for Invalid
std::optional<BindPoint> bindFromSnakeName(std::string_view name);

struct TrackedPose {
    Transform pose;  // in the floor-level world frame, metres
    bool positionValid = false;
    bool orientationValid = false;
    bool tracked = false;  // valid and currently tracked (not inferred or held by the runtime)
    bool usable() const { return positionValid && orientationValid; }
};

struct ControllerInput {
    float trigger = 0.0f;  // [0, 1]
    float grip = 0.0f;     // [0, 1]
    float thumbstickX = 0.0f;
    float thumbstickY = 0.0f;
    bool primaryButton = false;
    bool secondaryButton = false;
};

// Articulated hand tracking (XR_EXT_hand_tracking): 26 joints per hand in the extension's order:
// palm, wrist, thumb metacarpal/proximal/distal/tip, then index, middle, ring and little each
// metacarpal/proximal/intermediate/distal/tip.
inline constexpr size_t kHandJointCount = 26;
struct HandJoints {
    bool valid = false;  // every joint's position is valid this frame
    std::array<Transform, kHandJointCount> joints{};
};

struct Rig {
    double sampleTime = 0.0;  // the time the poses are for (predicted display time)
    std::array<TrackedPose, kBindPointCount> points{};
    std::array<ControllerInput, 2> controllers{};  // 0 left, 1 right
    std::array<HandJoints, 2> hands{};             // 0 left, 1 right

    TrackedPose& operator[](BindPoint p) { return points[static_cast<size_t>(p)]; }
    const TrackedPose& operator[](BindPoint p) const { return points[static_cast<size_t>(p)]; }
    void set(BindPoint p, const Transform& pose) { (*this)[p] = TrackedPose{pose, true, true, true}; }
};

}  // namespace posesynth::core
