#include "posesynth/xrsim/motion_check.hpp"

#include "motion.hpp"

namespace posesynth::xrsim {

bool checkMotionToml(std::string_view text, const std::string& sourceName, tomlread::Diagnostics& diagnostics) {
    return MotionSource::parseToml(text, sourceName, diagnostics).has_value();
}

}  // namespace posesynth::xrsim
