// The experiment-file side of the ik converter (type "ik"): its factory, registered as a built-in
// type of config's converter registry by a static initialiser, so that config itself does not
// link runtime/ik. Linked whole (CMake: WHOLE_ARCHIVE) into every program that loads
// experiments: nothing refers to this file by name. docs/experiment-format.md documents the fields.
#include "posesynth/config/experiment.hpp"
#include "posesynth/ik/ik_mapper.hpp"

namespace posesynth::ik {

namespace {

std::unique_ptr<core::Converter> makeIk(config::ConverterSpec& s) {
    ik::SolverSettings o;
    const std::string user = s.string("user", "");
    if (user.empty()) s.error("user", "missing: the user whose tracked rig drives this body", "user = \"A\"");
    // The experiment file's keys are the run-time parameters' names.
    o.calibration.userEyeHeight = static_cast<float>(s.number(ik::IkMapper::kEyeHeight.name, 0.0, 0.0, 3.0));
    o.calibration.userGripSpan = static_cast<float>(s.number(ik::IkMapper::kGripSpan.name, 0.0, 0.0, 3.5));
    o.holdSeconds = static_cast<float>(s.number("hold_seconds", o.holdSeconds, 0.0, 60.0));
    o.blendSeconds = static_cast<float>(s.number("blend_seconds", o.blendSeconds, 0.0, 60.0));
    o.stepDistance = static_cast<float>(s.number("step_distance", o.stepDistance, 0.01, 2.0));
    o.stepAngleDegrees = static_cast<float>(s.number("step_angle", o.stepAngleDegrees, 1.0, 180.0));
    o.stepSeconds = static_cast<float>(s.number("step_seconds", o.stepSeconds, 0.05, 5.0));
    return std::make_unique<ik::IkMapper>(s.name(), user, s.output(), o);
}

void registerIkConverter(config::ConverterRegistry& r) {
    r.add<IkMapper>("full-body IK PoseMapper: a user's tracked rig (HMD, hands, trackers) -> humanoid Pose", makeIk);
}

[[maybe_unused]] const bool kRegistered = config::ConverterRegistry::addBuiltin(registerIkConverter);

}  // namespace

}  // namespace posesynth::ik
