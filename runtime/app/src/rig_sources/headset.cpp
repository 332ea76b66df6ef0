// Rig source "headset": this machine's OpenXR runtime, its binds located at the frame's predicted
// display time (the headset, controllers and trackers; docs/architecture.md, "How to add a rig source").
#include "posesynth/app/session_parts.hpp"
#include "posesynth/core/clock.hpp"
#include "posesynth/xr/context.hpp"

namespace posesynth::app {

namespace {

class HeadsetSource final : public core::RigSource {
public:
    explicit HeadsetSource(RigSourceContext& context) : context_(context) {}
    std::string_view kind() const override { return "headset"; }
    std::string describe() const override { return "wears the headset"; }
    bool sample(const core::SampleRequest& request, core::RigSample& out) override {
        if (!context_.xr || !context_.timing) return false;
        out.rig = core::Rig{};
        out.hostTimeNs = core::monotonicNs();
        context_.xr->syncInput(*context_.timing, out.rig, input_);
        out.displayTimeNs = request.displayTimeNs;
        out.calibrate = input_.calibrate;
        return true;
    }

private:
    RigSourceContext& context_;
    xr::FrameInput input_;
};

}  // namespace

void addHeadsetSource(RigSourceRegistry& registry) {
    registry.add(
        "headset",
        [](const config::UserSpec&, RigSourceContext& context) -> core::Result<std::unique_ptr<core::RigSource>> {
            return std::unique_ptr<core::RigSource>(std::make_unique<HeadsetSource>(context));
        });
}

}  // namespace posesynth::app
