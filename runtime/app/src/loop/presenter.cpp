#include "loop/presenter.hpp"

#include "loop/outputs.hpp"
#include "loop/scene.hpp"
#include "loop/session.hpp"
#include "loop/study_tools.hpp"
#include "posesynth/app/user_placement.hpp"
#include "posesynth/core/clock.hpp"
#include "posesynth/render/image_io.hpp"

#include <cstdio>
#include <filesystem>
#include <iostream>

namespace posesynth::app {

namespace {

render::FovAngles toFov(const xr::Fov& f) {
    return {f.angleLeft, f.angleRight, f.angleUp, f.angleDown};
}

std::string framePath(const std::string& dir, uint64_t frame, const char* what) {
    char name[64];
    std::snprintf(name, sizeof name, "frame_%06llu_%s.png", static_cast<unsigned long long>(frame), what);
    return (std::filesystem::path(dir) / name).string();
}

// What the participant sees (--window-view eye): the left eye's pose and vertical field of view,
// at the window's aspect ratio.
render::ViewParams eyeWindowView(const xr::Views& views, const core::Transform& placement, const RunOptions& o) {
    const xr::Fov& f = views.eyes[0].fov;
    const float aspect = float(o.spectatorWidth) / float(o.spectatorHeight);
    render::ViewParams wv = render::makeViewParams(
        placement * views.eyes[0].pose, render::symmetricFov(f.angleUp - f.angleDown, aspect), 0.05f, 100.0f);
    wv.viewMask = kEyeViews;
    wv.mirrorViewMask = kMirrorViews;
    return wv;
}

}  // namespace

bool Presenter::syncTargets() {
    xr::Context& xr = *session_.xr();
    render::Renderer& renderer = *graphics_.renderer();
    if (eyes_.generation == xr.swapchainGeneration()) return true;
    renderer.waitIdle();
    for (render::TargetId& t : eyes_.target)
        if (t.value) renderer.unregisterTarget(t), t = {};
    for (render::TargetId& t : eyes_.capture)
        if (t.value) renderer.unregisterTarget(t), t = {};
    const auto& chains = xr.swapchains();
    for (int eye = 0; eye < 2; ++eye) {
        const xr::SwapchainImages& sc = chains[eye];
        auto t = renderer.registerTargetImages(sc.format, {sc.width, sc.height}, sc.images);
        if (!t) {
            env_.err << "renderer: swapchain images of eye " << eye << ": " << t.message() << '\n';
            return false;
        }
        eyes_.target[eye] = t.value();
        if (!env_.options.captureDir.empty()) {
            auto c = renderer.createOffscreenTarget({sc.width, sc.height}, 1);
            if (!c) {
                env_.err << "renderer: " << c.message() << '\n';
                return false;
            }
            eyes_.capture[eye] = c.value();
        }
    }
    eyes_.generation = xr.swapchainGeneration();
    return true;
}

int Presenter::present(const FrameTime& now) {
    xr::Context* xr = session_.xr();
    // The participant's panel (the study runner's; invisible outside a study: nothing drawn).
    if (render::Renderer* renderer = graphics_.renderer())
        if (auto s = renderer->setHeadsetPanel(env_.headsetPanel); !s) return renderError(s);
    if (!xr) return graphics_.ready() ? renderSpectatorOnly(now) : kExitOk;
    if (session_.timing().shouldRender) {
        if (const int status = renderEyes(now); status != kExitOk) return status;
        ++env_.stats.framesSubmitted;
        if (env_.stats.startupToFirstFrameMs < 0.0) env_.stats.startupToFirstFrameMs = processMs();
    } else {
        ++env_.stats.framesSkipped;
        const int64_t tx = core::monotonicNs();
        xr->endFrame(nullptr);
        env_.stats.record(Stage::Xr, core::msSince(tx));
    }
    return kExitOk;
}

int Presenter::renderSpectatorOnly(const FrameTime& now) {
    render::Renderer& renderer = *graphics_.renderer();
    const bool capture = env_.capturing(now.frame);
    if (!capture && !tools_.hasWindow()) return kExitOk;
    const int64_t t0 = core::monotonicNs();
    if (auto s = renderer.beginFrame(); !s) return renderError(s);
    const double fenceWait = renderer.lastFrameStats().fenceWaitMs;
    const render::TargetId spectator = spectator_.captureTarget();
    if (spectator.value && capture) {
        if (auto s = renderer.renderView(spectator, 0, spectator_.view()); !s) return renderError(s);
        renderer.requestReadback(spectator, 0);
    }
    if (tools_.hasWindow())
        if (auto s = tools_.drawWindow(renderer, spectator_.view(), now); !s) return renderError(s);
    if (auto s = renderer.endFrame(); !s) return renderError(s);
    env_.stats.record(Stage::RenderCpu, core::msSince(t0) - fenceWait);
    env_.stats.record(Stage::GpuWait, fenceWait);
    if (renderer.lastFrameStats().gpuFresh) env_.stats.record(Stage::Gpu, renderer.lastFrameStats().gpuMs);
    tools_.afterSubmit(renderer, now.frame);
    if (capture) writeCaptures(now.frame);
    return kExitOk;
}

// One eye: its swapchain image acquired and waited for, the view rendered into it (and its capture).
int Presenter::renderEye(int eye, const render::ViewParams& vp, bool capture, std::array<int32_t, 2>& index) {
    xr::Context& xr = *session_.xr();
    render::Renderer& renderer = *graphics_.renderer();
    const int64_t tx = core::monotonicNs();
    index[eye] = xr.acquireImage(eye);
    const bool ok = index[eye] >= 0 && xr.waitImage(eye);
    xrMs_ += core::msSince(tx);
    if (!ok) {
        index[eye] = -1;
        return kExitOk;
    }
    if (auto s = renderer.renderView(eyes_.target[eye], uint32_t(index[eye]), vp); !s) return renderError(s);
    if (capture) {
        if (auto s = renderer.renderView(eyes_.capture[eye], 0, vp); !s) return renderError(s);
        renderer.requestReadback(eyes_.capture[eye], 0);
    }
    return kExitOk;
}

int Presenter::renderEyes(const FrameTime& now) {
    xr::Context& xr = *session_.xr();
    render::Renderer& renderer = *graphics_.renderer();
    const xr::Views& views = xr.locateViews(session_.timing());
    // A placed headset user's floor space: the eyes move with their devices (user_placement.hpp);
    // the runtime is still given the views as it located them.
    const core::Transform placement = headsetPlacement(*env_.experiment);
    const bool capture = env_.capturing(now.frame);
    const int64_t t0 = core::monotonicNs();
    if (auto s = renderer.beginFrame(); !s) return renderError(s);
    const double fenceWait = renderer.lastFrameStats().fenceWaitMs;
    std::array<int32_t, 2> index{-1, -1};
    for (int eye = 0; eye < 2; ++eye) {
        const xr::View& v = views.eyes[eye];
        render::ViewParams vp = render::makeViewParams(placement * v.pose, toFov(v.fov), 0.05f, 100.0f);
        vp.viewMask = kEyeViews;
        vp.mirrorViewMask = kMirrorViews;
        if (const int s = renderEye(eye, vp, capture, index); s != kExitOk) return s;
    }
    const render::TargetId spectator = spectator_.captureTarget();
    if (spectator.value && capture) {
        if (auto s = renderer.renderView(spectator, 0, spectator_.view()); !s) return renderError(s);
        renderer.requestReadback(spectator, 0);
    }
    if (tools_.hasWindow()) {
        const bool eyeView = env_.options.windowView == "eye" && views.valid;
        if (auto s = tools_.drawWindow(
                renderer, eyeView ? eyeWindowView(views, placement, env_.options) : spectator_.view(), now);
            !s)
            return renderError(s);
    }
    if (auto s = renderer.endFrame(); !s) return renderError(s);
    env_.stats.record(Stage::RenderCpu, core::msSince(t0) - fenceWait);
    env_.stats.record(Stage::GpuWait, fenceWait + graphics_.idleWaitMs());
    if (renderer.lastFrameStats().gpuFresh) env_.stats.record(Stage::Gpu, renderer.lastFrameStats().gpuMs);

    const int64_t tx = core::monotonicNs();
    for (int eye = 0; eye < 2; ++eye)
        if (index[eye] >= 0) xr.releaseImage(eye);
    const bool both = index[0] >= 0 && index[1] >= 0 && views.valid;
    xr.endFrame(both ? &views : nullptr);
    env_.stats.record(Stage::Xr, core::msSince(tx) + xrMs_);
    xrMs_ = 0.0;
    tools_.afterSubmit(renderer, now.frame);
    if (capture) writeCaptures(now.frame);
    return kExitOk;
}

void Presenter::writeCaptures(uint64_t frame) {
    render::Renderer& renderer = *graphics_.renderer();
    const std::string& dir = env_.options.captureDir;
    const char* names[2] = {"left", "right"};
    for (int eye = 0; eye < 2; ++eye) {
        if (!eyes_.capture[eye].value) continue;
        auto pixels = renderer.readPixels(eyes_.capture[eye], 0);
        if (pixels) outputs_.saveCapture(framePath(dir, frame, names[eye]), pixels.value());
    }
    if (const render::TargetId spectator = spectator_.captureTarget(); spectator.value) {
        auto pixels = renderer.readPixels(spectator, 0);
        if (pixels) outputs_.saveCapture(framePath(dir, frame, "spectator"), pixels.value());
    }
}

void Presenter::release() {
    if (render::Renderer* renderer = graphics_.renderer())
        for (render::TargetId t : eyes_.target)
            if (t.value) renderer->unregisterTarget(t);
}

int Presenter::renderError(const core::Status& s) {
    env_.err << "renderer: " << s.message() << '\n';
    return env_.fail("error: render");
}

}  // namespace posesynth::app
