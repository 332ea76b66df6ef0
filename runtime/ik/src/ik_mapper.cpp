#include "posesynth/ik/ik_mapper.hpp"

namespace posesynth::ik {

IkMapper::IkMapper(std::string name, std::string user, std::string output, SolverSettings settings)
    : ConverterType(std::move(name), {}, std::move(output)), user_(std::move(user)), settings_(settings) {}

core::Status IkMapper::doBind(const core::BindContext& context, core::WriteMask& writes) {
    if (!context.rig) return core::Status::error("ik '" + name() + "': no user rig");
    if (auto s = solver_.setup(context.outputLayout, settings_); !s)
        return core::Status::error("ik '" + name() + "': " + s.message());
    rig_ = context.rig;
    writes.writeAll();
    return core::Status::ok();
}

void IkMapper::doRun(const core::EvalContext& context, std::span<const core::Pose* const>, core::Pose& output) {
    if (calibrateNext_) {
        const Calibration measured = FullBodySolver::calibrateFromTPose(*rig_);
        Calibration c = solver_.settings().calibration;
        if (measured.userEyeHeight > 0.0f) c.userEyeHeight = measured.userEyeHeight;
        if (measured.userGripSpan > 0.0f) c.userGripSpan = measured.userGripSpan;
        solver_.setCalibration(c);
        calibrateNext_ = false;
    }
    solver_.solve(*rig_, context.timeSeconds, output);
}

std::vector<core::ParameterInfo> IkMapper::parameters() const {
    return {
        {std::string(kEyeHeight.name), 0.0, 3.0, "the user's standing HMD height (m); 0 = no scaling",
         core::ValueType::Float},
        {std::string(kGripSpan.name), 0.0, 3.5, "the user's T-pose grip distance (m); 0 = no arm scaling",
         core::ValueType::Float},
        {std::string(kCalibrate.name), 0.0, 1.0, "1: measure eye height and grip span from the next frame (T-pose)"}};
}

core::Status IkMapper::doSetParameter(std::string_view name, double value) {
    Calibration c = solver_.settings().calibration;
    if (name == kEyeHeight.name)
        c.userEyeHeight = static_cast<float>(value);
    else if (name == kGripSpan.name)
        c.userGripSpan = static_cast<float>(value);
    else calibrateNext_ = value >= 0.5;
    solver_.setCalibration(c);
    return core::Status::ok();
}

std::optional<double> IkMapper::doGetParameter(std::string_view name) const {
    if (name == kEyeHeight.name) return solver_.settings().calibration.userEyeHeight;
    if (name == kGripSpan.name) return solver_.settings().calibration.userGripSpan;
    if (name == kCalibrate.name) return calibrateNext_ ? 1.0 : 0.0;
    return std::nullopt;
}

}  // namespace posesynth::ik
