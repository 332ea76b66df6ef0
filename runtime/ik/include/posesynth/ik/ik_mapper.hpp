#pragma once
// The IK PoseMapper as a graph converter: reads one user's rig, writes a humanoid Pose.
#include "posesynth/core/converter.hpp"
#include "posesynth/ik/full_body.hpp"

namespace posesynth::ik {

class IkMapper final : public core::Converter {
public:
    IkMapper(std::string name, std::string user, std::string output, SolverSettings settings);
    std::string_view typeName() const override { return "ik"; }
    std::string_view rigName() const override { return user_; }
    void reset() override { solver_.reset(); }
    const FullBodySolver& solver() const { return solver_; }

protected:
    InputCount inputCount() const override { return {0, 0}; }
    bool passThroughWhenDisabled() const override { return false; }
    core::Status doBind(const core::BindContext& context, core::WriteMask& writes) override;
    void doRun(const core::EvalContext& context, std::span<const core::Pose* const> inputs, core::Pose& output) override;

private:
    std::string user_;
    SolverSettings settings_;
    FullBodySolver solver_;
    const core::Rig* rig_ = nullptr;
};

}  // namespace posesynth::ik
