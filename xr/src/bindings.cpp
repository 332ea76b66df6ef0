#include "posesynth/xr/binds.hpp"

namespace posesynth::xr {

namespace {
constexpr std::array<std::string_view, static_cast<size_t>(InteractionProfile::Count)> kProfilePaths{
    "",
    "/interaction_profiles/khr/simple_controller",
    "/interaction_profiles/microsoft/motion_controller",
    "/interaction_profiles/oculus/touch_controller",
    "/interaction_profiles/valve/index_controller",
    "/interaction_profiles/htc/vive_controller",
    "(other)"};
}  // namespace

core::BindPoint defaultBindPoint(TrackerRole role) {
    const size_t i = static_cast<size_t>(role);
    return i < core::kTrackerSites.size() ? core::kTrackerSites[i] : core::BindPoint::Invalid;
}

std::string_view trackerRoleName(TrackerRole role) { return core::snakeName(defaultBindPoint(role)); }

std::optional<TrackerRole> trackerRoleOf(core::BindPoint point) {
    for (size_t i = 0; i < core::kTrackerSites.size(); ++i)
        if (core::kTrackerSites[i] == point) return static_cast<TrackerRole>(i);
    return std::nullopt;
}

std::optional<TrackerRole> trackerRoleFromName(std::string_view name) {
    const auto point = core::bindFromSnakeName(name);
    return point ? trackerRoleOf(*point) : std::nullopt;
}

std::string_view interactionProfileName(InteractionProfile profile) {
    const size_t i = static_cast<size_t>(profile);
    return i < kProfilePaths.size() ? kProfilePaths[i] : std::string_view();
}

}  // namespace posesynth::xr
