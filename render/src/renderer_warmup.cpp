// render::Renderer::warmUp: pipelines and the driver's draw-time variants before the first frame;
// and where the pipeline cache file lives.
#include "renderer_impl.hpp"

#include <cstdlib>

namespace posesynth::render {

std::string defaultPipelineCacheFile() {
    const char* xdg = std::getenv("XDG_CACHE_HOME");
    const char* home = std::getenv("HOME");
    std::string dir;
    if (xdg && *xdg)
        dir = xdg;
    else if (home && *home)
        dir = std::string(home) + "/.cache";
    else
        return {};
    return dir + "/posesynth/vk_pipeline_cache.bin";
}

core::Status Renderer::warmUp(std::span<const VkFormat> colorFormats) {
    Impl& s = *impl_;
    if (s.recording) return core::Status::error("warmUp inside a frame");
    // A view that sees the scene, from the mirror's front side when there is a mirror.
    const MirrorPlane& m = s.mirror;
    const glm::vec3 centre = m.enabled ? m.center : glm::vec3(0.0f, 1.0f, 0.0f);
    const glm::vec3 eye = m.enabled ? m.center + 2.0f * m.normal : glm::vec3(0.0f, 1.6f, 3.0f);
    const ViewParams view = makeViewParams(lookAt(eye, centre), symmetricFov(1.2f, 1.0f), 0.05f, 100.0f);
    for (VkFormat format : colorFormats) {
        if (auto p = s.pipelinesFor(format); !p) return core::Status::error("warmUp: " + p.message());
        auto image = createOffscreenTarget({64, 64}, 1, format);
        if (!image) continue;  // not an offscreen format: its pipelines are built, that is all
        core::Status st = beginFrame();
        if (st) st = renderView(image.value(), 0, view);
        if (st)
            st = endFrame();
        else
            cancelFrame();
        if (st) st = waitIdle();
        // The warm-up frame's GPU time is not one of the session's frames.
        for (Frame& f : s.frames) f.timestampsPending = false;
        (void)unregisterTarget(image.value());
        if (!st) return core::Status::error("warmUp: " + st.message());
    }
    return core::Status::ok();
}

}  // namespace posesynth::render
