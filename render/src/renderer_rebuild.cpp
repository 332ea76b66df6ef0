// render::Renderer::moveToContext: every device-level object made again on another Context.
#include "renderer_impl.hpp"

namespace posesynth::render {

// The old windows' GLFW windows with a surface and swapchain on this renderer's instance and device.
core::Status Renderer::Impl::adoptWindows(Impl& old) {
    core::Status st;
    for (Window& w : old.windows) {
        Window moved;
        if (w.alive) {
            moved.alive = true;
            moved.glfw = w.glfw;
            moved.viewArea = w.viewArea;
            w.glfw = nullptr;  // the old renderer destroys its surface and swapchain, not the window
        }
        windows.push_back(std::move(moved));
        if (st && windows.back().alive) st = attachWindow(windows.back());
    }
    return st;
}

core::Status Renderer::moveToContext(Context& next) {
    if (impl_->recording) return core::Status::error("moveToContext inside a frame");
    if (&next == impl_->context) return core::Status::ok();
    if (next.windowSupport() != impl_->context->windowSupport() && !impl_->windows.empty())
        return core::Status::error("moveToContext: the new Context has no windowSupport for the open windows");
    std::unique_ptr<Impl> old = std::move(impl_);
    vkDeviceWaitIdle(old->device);
    impl_ = std::make_unique<Impl>();
    Impl& fresh = *impl_;
    fresh.context = &next;
    fresh.options = old->options;
    fresh.scene = old->scene;
    fresh.mirror = old->mirror;
    fresh.serial = old->serial;
    fresh.stats = old->stats;
    core::Status st = fresh.init();
    if (st) st = fresh.adoptPanel(old->panel);
    for (size_t m = 0; st && m < old->modelSources.size(); ++m) {
        auto id = addModel(*old->modelSources[m]);
        if (!id) st = id.status();
    }
    if (st && old->palettes.size() > fresh.paletteCapacity)
        st = fresh.ensurePaletteCapacity(static_cast<uint32_t>(old->palettes.size()));
    fresh.instances = old->instances;
    fresh.palettes = old->palettes;
    // Offscreen targets again at the same ids; external ones become dropped slots.
    for (size_t t = 0; st && t < old->targets.size(); ++t) {
        const Target& target = old->targets[t];
        if (!target.alive || !target.owned) {
            fresh.targets.push_back(Target{});
            continue;
        }
        auto id = createOffscreenTarget(target.extent, static_cast<uint32_t>(target.ownedImages.size()), target.format);
        if (!id) st = id.status();
    }
    const bool uiWasOn = old->ui.enabled;
    const uint32_t uiWindow = old->ui.window;
    old->destroyUi();  // ImGui's backends are global: down on the old device before up on the new
    if (st) st = fresh.adoptWindows(*old);
    old.reset();
    if (st && uiWasOn) st = enableWindowUi(WindowId{uiWindow + 1});
    if (!st) return core::Status::error("moveToContext: " + st.message());
    return core::Status::ok();
}

}  // namespace posesynth::render
