#include "posesynth/core/rig.hpp"

namespace posesynth::core {

namespace {
constexpr std::array<std::string_view, kBindPointCount> kNames{
    "",           "HMD",        "Left Hand",  "Right Hand", "Left Aim",      "Right Aim",
    "Waist",      "Chest",      "Left Foot",  "Right Foot", "Left Knee",     "Right Knee",
    "Left Elbow", "Right Elbow", "Left Shoulder", "Right Shoulder"};
}  // namespace

std::string_view bindName(BindPoint point) {
    const auto i = static_cast<size_t>(point);
    return i < kNames.size() ? kNames[i] : std::string_view{};
}

std::optional<BindPoint> bindFromName(std::string_view name) {
    for (size_t i = 1; i < kNames.size(); ++i)
        if (kNames[i] == name) return static_cast<BindPoint>(i);
    return std::nullopt;
}

}  // namespace posesynth::core
