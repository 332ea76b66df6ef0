#include "posesynth/ik/ik_mapper.hpp"

namespace posesynth::ik {

IkMapper::IkMapper(std::string name, std::string user, std::string output, SolverSettings settings)
    : Converter(std::move(name), {}, std::move(output)), user_(std::move(user)), settings_(settings) {}

core::Status IkMapper::doBind(const core::BindContext& context, core::WriteMask& writes) {
    if (!context.rig) return core::Status::error("ik '" + name() + "': no user rig");
    if (auto s = solver_.setup(context.outputLayout, settings_); !s)
        return core::Status::error("ik '" + name() + "': " + s.message());
    rig_ = context.rig;
    writes.writeAll();
    return core::Status::ok();
}

void IkMapper::doRun(const core::EvalContext& context, std::span<const core::Pose* const>, core::Pose& output) {
    solver_.solve(*rig_, context.timeSeconds, output);
}

}  // namespace posesynth::ik
