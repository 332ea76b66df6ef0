#pragma once
// What is drawn and with what: the Vulkan device and renderer (Graphics), the avatars of the
// experiment's Poses with their posers and renderer instances (Scene), and the spectator camera
// with its capture target (Spectator).
#include "loop/run_env.hpp"
#include "posesynth/app/spectator.hpp"
#include "posesynth/avatars/poser.hpp"
#include "posesynth/render/camera.hpp"
#include "posesynth/render/context.hpp"
#include "posesynth/render/renderer.hpp"
#include "posesynth/xr/context.hpp"

#include <map>
#include <memory>
#include <optional>
#include <vector>

namespace posesynth::app {

// View-mask bits: headset eyes, the spectator camera (captures, window), and the scene mirror's
// reflection (seen from either), so that `[[avatars]] views` can pick any subset.
inline constexpr uint32_t kEyeViews = 1u;
inline constexpr uint32_t kSpectatorViews = 2u;
inline constexpr uint32_t kMirrorViews = 4u;

// The Vulkan instance and device (on the runtime's, with OpenXR) and the renderer on them.
class Graphics {
public:
    explicit Graphics(RunEnv& env) : env_(env) {}
    // With OpenXR (req, xr): on the device and through the hooks the runtime asks for.
    int setUp(const xr::VulkanRequirements* req, xr::Context* xr);
    // Pipelines and lavapipe's draw-time variants before the first frame (the formats of the
    // spectator/capture targets and of the runtime's swapchain).
    void warmUp(const xr::Context* xr);
    // Before xrWaitFrame: the GPU done with the previous frame, so that the binds are sampled on an
    // idle GPU (the wait does not need them). Its time goes into the eye path's gpu_wait.
    bool waitForPreviousFrame();
    double idleWaitMs() const { return idleWaitMs_; }
    render::Renderer* renderer() const { return renderer_.get(); }
    const render::Context& vulkan() const { return *vulkan_; }
    bool ready() const { return renderer_ != nullptr; }
    // The window's events (while no frame is made); nothing without a renderer.
    void pollWindow() const {
        if (renderer_ && env_.options.window) renderer_->pollWindowEvents();
    }
    // The renderer idle, the validation errors into the statistics; reportValidation() says them.
    void finish();
    void reportValidation() const;
    void closeRenderer() { renderer_.reset(); }
    void close() { vulkan_.reset(); }

private:
    render::ContextOptions vulkanOptions(const xr::VulkanRequirements* req, xr::Context* xr) const;
    // After a runtime loss: the new XrInstance makes the Vulkan instance and device again (Monado
    // refuses the old ones) and the renderer moves every device-level object onto them.
    core::Result<xr::VulkanBinding> rebuild(xr::Context& xr);

    RunEnv& env_;
    std::unique_ptr<render::Context> vulkan_;
    std::unique_ptr<render::Renderer> renderer_;
    uint32_t validationErrorsBefore_ = 0;  // counted by the Contexts a runtime recovery replaced
    double idleWaitMs_ = 0.0;              // the last waitForPreviousFrame
};

// The avatars: one per `[[avatars]]` entry whose Pose exists, posed from it every frame.
class Scene {
public:
    explicit Scene(RunEnv& env) : env_(env) {}
    int setUp(render::Renderer& renderer);
    // Every avatar's skinning palette from its Pose; those the session hides (a remote user away)
    // hidden; a mirror that follows a user moved to that user at `experimentTime`.
    void pose(render::Renderer& renderer, const PoseVisibility* visibility, double experimentTime);

private:
    // One avatar in the scene: the Pose that drives it, its model and poser, its renderer instance.
    // A first-person avatar has a second instance for the eyes whose head is collapsed to a point.
    struct Avatar {
        size_t pose = 0;
        std::shared_ptr<const avatars::AvatarModel> model;
        std::unique_ptr<avatars::AvatarPoser> poser;
        render::InstanceId instance;
        std::vector<glm::mat4> palette;
        render::InstanceId eyeInstance;        // first person only
        std::vector<glm::mat4> eyePalette;     // the palette with headSkinJoints collapsed
        std::vector<uint32_t> headSkinJoints;  // skin joints on the head node or below it
        int32_t headNode = -1;
        bool visible = true;  // as the experiment says
        bool hidden = false;  // by the session (a remote user away)
    };
    using Mannequins =
        std::map<const core::PoseLayout*, std::pair<std::shared_ptr<const avatars::AvatarModel>, render::ModelId>>;
    void setUpBackdrop(render::Renderer& renderer);
    void followMirror(render::Renderer& renderer, double experimentTime);
    int addAvatar(render::Renderer& renderer, const config::AvatarSpec& spec, Mannequins& mannequins);
    int loadModel(render::Renderer& renderer, const config::AvatarSpec& spec, const core::LayoutPtr& layout,
                  Mannequins& mannequins, Avatar& a, render::ModelId& modelId);
    int addEyeInstance(render::Renderer& renderer, const config::AvatarSpec& spec, const core::LayoutPtr& layout,
                       render::ModelId modelId, Avatar& a);

    RunEnv& env_;
    std::vector<Avatar> avatars_;
    render::MirrorPlane mirror_;
    std::optional<MirrorFollow> mirrorFollow_;  // [scene] mirror follow = "A"
    std::optional<size_t> mirrorRig_;
};

// The spectator camera (captures and the window): where the file puts it, or following a user.
class Spectator {
public:
    explicit Spectator(RunEnv& env) : env_(env) {}
    int setUp(render::Renderer& renderer);
    // [scene] spectator_follow: the camera keeps its offset from the followed user's anchor.
    void follow(double experimentTime);
    const render::ViewParams& view() const { return view_; }
    render::TargetId captureTarget() const { return target_; }

private:
    void place(const core::Vec3& position, const core::Vec3& target);

    RunEnv& env_;
    render::FovAngles fov_{};
    render::ViewParams view_;
    std::optional<SpectatorFollow> follow_;
    std::optional<size_t> followRig_;
    render::TargetId target_;  // --capture: the spectator's image
};

}  // namespace posesynth::app
