#include "posesynth/core/rig.hpp"

namespace posesynth::core {

std::string_view bindName(BindPoint point) { return bodySite(point).bindName; }

std::string_view snakeName(BindPoint point) { return bodySite(point).snakeName; }

std::optional<BindPoint> bindFromName(std::string_view name) {
    for (const BodySite& s : kBodySites)
        if (s.bindName == name) return s.point;
    return std::nullopt;
}

std::optional<BindPoint> bindFromSnakeName(std::string_view name) {
    for (const BodySite& s : kBodySites)
        if (s.snakeName == name) return s.point;
    return std::nullopt;
}

}  // namespace posesynth::core
