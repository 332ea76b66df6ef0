#include "posesynth/xr/binds.hpp"

namespace posesynth::xr {

namespace {
constexpr std::array<std::string_view, kTrackerRoleCount> kRoleNames{
    "waist", "chest", "left_foot", "right_foot", "left_knee", "right_knee", "left_elbow", "right_elbow", "left_shoulder",
    "right_shoulder"};
constexpr std::array<std::string_view, static_cast<size_t>(InteractionProfile::Count)> kProfilePaths{
    "",
    "/interaction_profiles/khr/simple_controller",
    "/interaction_profiles/microsoft/motion_controller",
    "/interaction_profiles/oculus/touch_controller",
    "/interaction_profiles/valve/index_controller",
    "/interaction_profiles/htc/vive_controller",
    "(other)"};
}  // namespace

std::string_view trackerRoleName(TrackerRole role) {
    const size_t i = static_cast<size_t>(role);
    return i < kRoleNames.size() ? kRoleNames[i] : std::string_view();
}

std::optional<TrackerRole> trackerRoleFromName(std::string_view name) {
    for (size_t i = 0; i < kRoleNames.size(); ++i)
        if (kRoleNames[i] == name) return static_cast<TrackerRole>(i);
    return std::nullopt;
}

core::BindPoint defaultBindPoint(TrackerRole role) { return BindConfig{}.trackerBinds[static_cast<size_t>(role)]; }

std::string_view interactionProfileName(InteractionProfile profile) {
    const size_t i = static_cast<size_t>(profile);
    return i < kProfilePaths.size() ? kProfilePaths[i] : std::string_view();
}

}  // namespace posesynth::xr
