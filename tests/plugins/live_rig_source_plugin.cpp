// A plugin whose rig source kind does not say it works offline (RigSourceKind::offline left at its
// default, false), and has no key check: evaluate and offline replays must leave its user at
// rest, and a bad key is only refused by its factory, when the session starts. Its source moves
// the head with the experiment time, so a user it drove would not stay still.
#include "posesynth/config/plugin.hpp"
#include "posesynth/core/rig.hpp"

#include <memory>

namespace {

using namespace posesynth;

class SlideSource final : public core::RigSource {
public:
    std::string_view kind() const override { return "test_live_tracker"; }
    std::string describe() const override { return "slides along x (test plugin)"; }
    bool sample(const core::SampleRequest& request, core::RigSample& out) override {
        out.rig = core::Rig{};
        out.rig.set(core::BindPoint::Head,
                    core::Transform{{static_cast<float>(request.experimentTime), 1.7f, 0.0f}, core::kIdentityQuat});
        out.displayTimeNs = request.displayTimeNs;
        return true;
    }
};

core::Result<std::unique_ptr<core::RigSource>> makeSlide(const config::UserSpec& user,
                                                         const config::PluginRigSourceContext&) {
    if (user.sourceOptions.count("port") && user.sourceOptions.at("port") != "1")
        return core::Status::error("'port' must be 1 (source = \"test_live_tracker\", test plugin)");
    return std::unique_ptr<core::RigSource>(std::make_unique<SlideSource>());
}

void registerTypes(config::PluginRegistrar& r) {
    r.addRigSource({"test_live_tracker", "a live device (test plugin): not offline", {"port"}}, makeSlide);
}

}  // namespace

POSESYNTH_PLUGIN(registerTypes)
