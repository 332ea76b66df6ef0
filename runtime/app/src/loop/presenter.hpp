#pragma once
// The frame's images: the runtime's swapchain images registered as render targets (again after
// the runtime recreates them), every eye rendered into them and the frame ended, the spectator
// view and the window, and the --capture images read back and handed to Outputs. Without a
// runtime only the spectator and the window are drawn.
#include "loop/run_env.hpp"
#include "posesynth/render/renderer.hpp"

#include <array>
#include <cstdint>

namespace posesynth::app {

class Graphics;
class Outputs;
class Session;
class Spectator;
class StudyToolsPart;

class Presenter {
public:
    Presenter(RunEnv& env, Session& session, Graphics& graphics, Spectator& spectator, StudyToolsPart& tools,
              Outputs& outputs)
        : env_(env), session_(session), graphics_(graphics), spectator_(spectator), tools_(tools), outputs_(outputs) {}

    // (Re)registers the runtime's swapchain images as render targets, and the eyes' capture targets.
    bool syncTargets();
    // The eyes into the runtime's swapchain (or an empty frame), else the spectator views alone.
    int present(const FrameTime& now);
    // Before the renderer goes: the swapchain targets unregistered.
    void release();

private:
    int renderEyes(const FrameTime& now);
    int renderSpectatorOnly(const FrameTime& now);
    int renderEye(int eye, const render::ViewParams& view, bool capture, std::array<int32_t, 2>& index);
    void writeCaptures(uint64_t frame);
    int renderError(const core::Status& s);

    RunEnv& env_;
    Session& session_;
    Graphics& graphics_;
    Spectator& spectator_;
    StudyToolsPart& tools_;
    Outputs& outputs_;
    struct EyeTargets {
        std::array<render::TargetId, 2> target{};   // the swapchain images
        std::array<render::TargetId, 2> capture{};  // --capture: a copy of each eye's image
        uint32_t generation = UINT32_MAX;
    } eyes_;
    double xrMs_ = 0.0;  // this frame's time in acquire/wait image (part of the xr stage)
};

}  // namespace posesynth::app
