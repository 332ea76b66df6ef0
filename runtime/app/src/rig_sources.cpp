// The built-in rig sources: the local headset (the OpenXR runtime's binds at the frame's predicted
// display time) and a motion-capture clip replayed as a user's devices.
#include "posesynth/app/clip_user.hpp"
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

class ClipSource final : public core::RigSource {
public:
    explicit ClipSource(ClipUser user) : user_(std::move(user)) {}
    std::string_view kind() const override { return "clip"; }
    std::string describe() const override { return "replays " + user_.describe(); }
    bool sample(const core::SampleRequest& request, core::RigSample& out) override {
        out.rig = core::Rig{};
        user_.sample(request.experimentTime, out.rig);
        out.hostTimeNs = core::monotonicNs();
        out.displayTimeNs = request.displayTimeNs;
        out.calibrate = false;
        return true;
    }

private:
    ClipUser user_;
};

}  // namespace

std::unique_ptr<core::RigSource> clipRigSource(ClipUser user) {
    return std::make_unique<ClipSource>(std::move(user));
}

RigSourceRegistry RigSourceRegistry::builtin() {
    RigSourceRegistry r;
    r.add(config::UserSpec::Source::Headset,
          [](const config::UserSpec&, RigSourceContext& context) -> core::Result<std::unique_ptr<core::RigSource>> {
              return std::unique_ptr<core::RigSource>(std::make_unique<HeadsetSource>(context));
          });
    r.add(config::UserSpec::Source::Clip,
          [](const config::UserSpec& user, RigSourceContext&) -> core::Result<std::unique_ptr<core::RigSource>> {
              auto clip = ClipUser::forUser(user);
              if (!clip) return core::Status::error("user '" + user.name + "' has no clip");
              if (!*clip) return core::Status::error(clip->message());
              return clipRigSource(std::move(clip->value()));
          });
    return r;
}

core::Result<std::unique_ptr<core::RigSource>> RigSourceRegistry::create(const config::UserSpec& user,
                                                                         RigSourceContext& context) const {
    const auto it = factories_.find(user.source);
    if (it == factories_.end()) return std::unique_ptr<core::RigSource>{};
    return it->second(user, context);
}

}  // namespace posesynth::app
