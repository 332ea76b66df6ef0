#pragma once
// The IK PoseMapper as a graph converter: reads one user's rig, writes a humanoid Pose.
#include "posesynth/core/converter.hpp"
#include "posesynth/ik/full_body.hpp"

namespace posesynth::ik {

class IkMapper final : public core::ConverterType<IkMapper> {
public:
    IkMapper(std::string name, std::string user, std::string output, SolverSettings settings);
    static constexpr std::string_view kTypeName = "ik";
    static constexpr InputCount kInputCount{0, 0};
    static constexpr core::ParameterId kEyeHeight{"eye_height"};  // the user's standing HMD height (m), float
    static constexpr core::ParameterId kGripSpan{"grip_span"};    // the user's T-pose grip distance (m), float
    static constexpr core::ParameterId kCalibrate = core::kCalibrateParameter;
    std::string_view rigName() const override { return user_; }
    void reset() override { solver_.reset(); }
    const FullBodySolver& solver() const { return solver_; }
    // Parameters: eye_height, grip_span (the user's, m; 0 = no scaling) and calibrate: set it to 1
    // while the user stands in a T-pose and the next frame measures both from the rig (then it
    // reads 0 again). The action an experimenter's button or GUI triggers.
    std::vector<core::ParameterInfo> parameters() const override;

protected:
    bool passThroughWhenDisabled() const override { return false; }
    core::Status doBind(const core::BindContext& context, core::WriteMask& writes) override;
    void doRun(const core::EvalContext& context, std::span<const core::Pose* const> inputs, core::Pose& output) override;
    core::Status doSetParameter(std::string_view name, double value) override;
    std::optional<double> doGetParameter(std::string_view name) const override;

private:
    std::string user_;
    SolverSettings settings_;
    FullBodySolver solver_;
    const core::Rig* rig_ = nullptr;
    bool calibrateNext_ = false;
};

}  // namespace posesynth::ik
