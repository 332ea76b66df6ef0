// Rig source "clip": a motion-capture clip (BVH) replayed as the user's devices, at the frame's
// experiment time (ClipUser, clip_user.hpp).
#include "posesynth/app/clip_user.hpp"
#include "posesynth/app/session_parts.hpp"
#include "posesynth/core/clock.hpp"

namespace posesynth::app {

namespace {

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

void addClipSource(RigSourceRegistry& registry) {
    registry.add("clip",
                 [](const config::UserSpec& user, RigSourceContext&) -> core::Result<std::unique_ptr<core::RigSource>> {
                     auto clip = ClipUser::forUser(user);
                     if (!clip) return core::Status::error("user '" + user.name + "' has no clip");
                     if (!*clip) return core::Status::error(clip->message());
                     return clipRigSource(std::move(clip->value()));
                 });
}

}  // namespace posesynth::app
