#pragma once
// render::Renderer: GPU-skinned avatars, a floor grid and an optional reflective mirror, drawn
// into external images (OpenXR swapchain images), offscreen images (headless, read back to the
// CPU) or a desktop window.
//
// Per frame:  beginFrame();  renderView(...) for every view / target;  endFrame();
// Every view of a frame is recorded into one command buffer and submitted once, with one fence
// per frame in flight. The per-frame calls allocate nothing and never throw; failures come back
// as a Status naming the Vulkan call and source line. After a failed renderView / renderWindow,
// either endFrame (submits what was recorded) or cancelFrame. A GPU that does not finish a frame
// within 10 s makes beginFrame / readPixels fail (no hang).

#include "posesynth/avatars/model.hpp"
#include "posesynth/core/result.hpp"
#include "posesynth/render/camera.hpp"
#include "posesynth/render/context.hpp"
#include "posesynth/render/headset_panel.hpp"
#include "posesynth/render/image_io.hpp"

#include <glm/mat4x4.hpp>
#include <glm/vec4.hpp>
#include <vulkan/vulkan.h>

#include <memory>
#include <span>
#include <string>

namespace posesynth::render {

// Handles: value 0 is invalid.
struct ModelId {
    uint32_t value = 0;
};
struct InstanceId {
    uint32_t value = 0;
};
struct TargetId {
    uint32_t value = 0;
};
struct WindowId {
    uint32_t value = 0;
};

// A rectangle of a window in pixels, origin at the top left.
struct WindowRect {
    int32_t x = 0;
    int32_t y = 0;
    uint32_t width = 0;  // 0: the whole window
    uint32_t height = 0;
};

// A pointer state handed to a UI frame instead of the window's mouse (tests drive the UI with it).
struct UiPointer {
    float x = -1.0f;  // window pixels; negative: outside the window
    float y = -1.0f;
    bool down = false;  // primary button
};

struct SceneParams {
    glm::vec3 lightDirection{-0.3f, -1.0f, -0.5f};  // direction the light travels (normalised on use)
    glm::vec3 lightColor{0.75f};
    glm::vec3 ambientColor{0.3f};
    glm::vec4 clearColor{0.05f, 0.06f, 0.08f, 1.0f};  // linear
    bool floorGrid = true;
    glm::vec3 floorColor{0.18f};
    float gridStrength = 1.0f;
};

// A one-sided rectangular mirror: everything on its front side (where `normal` points) is drawn
// again reflected about its plane, seen through the rectangle only.
struct MirrorPlane {
    bool enabled = false;
    glm::vec3 center{0.0f, 1.0f, 2.0f};
    glm::vec3 normal{0.0f, 0.0f, -1.0f};  // unit, pointing towards the viewer side
    glm::vec3 up{0.0f, 1.0f, 0.0f};       // in-plane up direction (made orthogonal to normal)
    glm::vec2 halfSize{1.0f, 1.0f};       // half width (along up x normal) and half height
    glm::vec4 surfaceTint{0.8f, 0.85f, 0.9f, 0.1f};  // blended over the reflection with its alpha
};

struct RendererOptions {
    uint32_t framesInFlight = 2;
    bool cullBackFaces = true;  // meshes are counter-clockwise front faces (glTF convention)
    // Multisample anti-aliasing: 1 (off), 2, 4 or 8 samples, resolved into the target images.
    uint32_t samples = 1;
    // A VkPipelineCache file: read at create when this driver and device wrote it (else ignored),
    // written back when the renderer is destroyed (a failed write is logged, not fatal). Empty: none.
    std::string pipelineCacheFile;
};

// Where `posesynth run` keeps its pipeline cache: $XDG_CACHE_HOME/posesynth/vk_pipeline_cache.bin,
// else ~/.cache/posesynth/...; empty when neither variable is set.
std::string defaultPipelineCacheFile();

// Times of the most recently completed frame.
struct FrameStats {
    uint64_t frame = 0;         // frames begun so far
    double cpuRecordMs = 0.0;   // beginFrame() .. vkEndCommandBuffer in endFrame(), minus the fence wait
    double submitMs = 0.0;      // palette upload + vkQueueSubmit2 + presents (lavapipe does much of
                                // its rasterisation work inside the submit)
    double fenceWaitMs = 0.0;   // time beginFrame() blocked waiting for this slot's previous frame
                                // (its fence and its timestamp results): the GPU-wait time.
                                // Set by beginFrame (readable right after it), the rest by endFrame.
    double gpuMs = -1.0;        // GPU time between the frame's first and last command (timestamps); -1 unknown
    bool gpuFresh = false;      // the last beginFrame read gpuMs of a finished frame (one value per frame)
};

class Renderer {
public:
    static core::Result<std::unique_ptr<Renderer>> create(Context& context, const RendererOptions& options = {});
    ~Renderer();
    Renderer(const Renderer&) = delete;
    Renderer& operator=(const Renderer&) = delete;

    // --- scene content (control path: may allocate, may wait for the GPU) ---
    // Uploads the model's meshes, materials and textures once; instances share them.
    core::Result<ModelId> addModel(const avatars::AvatarModel& model);
    core::Result<InstanceId> addInstance(ModelId model);
    // Number of skinning matrices an instance takes (the model's skin joints, at least 1).
    uint32_t paletteSize(InstanceId instance) const;
    // World-from-bind skinning matrices (avatars::AvatarPoser::computePalette). Allowed at any
    // time; copied to the GPU at the next renderView. Allocates nothing.
    core::Status setPalette(InstanceId instance, std::span<const glm::mat4> palette);
    void setTint(InstanceId instance, const glm::vec4& tint);  // multiplies the material colour
    void setVisible(InstanceId instance, bool visible);
    // The views that show the instance: drawn where (mask & ViewParams::viewMask) != 0. Default all.
    void setViewMask(InstanceId instance, uint32_t mask);
    void setScene(const SceneParams& scene);
    void setMirror(const MirrorPlane& mirror);
    const SceneParams& scene() const;
    const MirrorPlane& mirror() const;
    // The participant's panel (headset_panel.hpp), drawn in every view of the following frames
    // (eye targets, offscreen targets, windows) as a textured quad, depth-tested against the scene
    // and seen from its front only (not in the mirror). Call each frame (between or inside frames).
    // Not visible: nothing is drawn or made. The first visible panel makes its texture (and builds
    // the font atlas); after that, a panel whose text, kind, highlighted option, slider value or
    // aspect ratio changed is drawn again on the CPU (~1 ms) and copied to the GPU in the next
    // view; placement and pointer dot changes cost nothing. Steady state: no allocation, no throw.
    // An error (only when making the texture, or out of memory) leaves the panel hidden.
    core::Status setHeadsetPanel(const HeadsetPanel& panel);
    // How many times the panel's content has been drawn on the CPU (tests; changes only).
    uint64_t headsetPanelRedraws() const;

    // --- targets ---
    // External images (e.g. OpenXR swapchain images): they arrive in
    // VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL and are left in it. Creates image views and a
    // depth/stencil buffer. The images must outlive the target (or unregisterTarget). For an array
    // swapchain (one image, a layer per eye) register the same images once per layer.
    core::Result<TargetId> registerTargetImages(VkFormat format, VkExtent2D extent, std::span<const VkImage> images,
                                                uint32_t arrayLayer = 0);
    // Images the renderer owns, one per view (e.g. 2 for stereo), readable with readPixels.
    core::Result<TargetId> createOffscreenTarget(VkExtent2D extent, uint32_t imageCount,
                                                 VkFormat format = VK_FORMAT_R8G8B8A8_SRGB);
    core::Status unregisterTarget(TargetId target);  // waits for the GPU

    // Desktop window (Context created with windowSupport): a GLFW window with a swapchain.
    core::Result<WindowId> openWindow(const std::string& title, uint32_t width, uint32_t height);
    bool windowShouldClose(WindowId window) const;
    void pollWindowEvents() const;
    VkExtent2D windowExtent(WindowId window) const;  // the swapchain's extent
    // Asks the window system for a new client size; the swapchain follows at the next renderWindow.
    core::Status resizeWindow(WindowId window, uint32_t width, uint32_t height);
    core::Status closeWindow(WindowId window);
    // renderWindow draws its 3D view into this part of the window (clamped to it); the rest shows
    // the clear colour and the UI. A zero width restores the whole window.
    core::Status setWindowViewArea(WindowId window, const WindowRect& area);

    // Dear ImGui over one window (one only: ImGui's backends keep global state). Creates the ImGui
    // context, its GLFW input backend and its Vulkan backend, which draws in a render pass of its
    // own over the window image after the 3D view. Between frames.
    core::Status enableWindowUi(WindowId window);
    // Starts a UI frame (ImGui::NewFrame) with the window's input, or with `pointer` in place of the
    // mouse. The caller then issues ImGui calls; the next renderWindow of that window ends the UI
    // frame and records its draw data into the window image only (never into other targets).
    core::Status beginWindowUi(WindowId window, const UiPointer* pointer = nullptr);
    bool windowUiEnabled(WindowId window) const;
    // Copies the window image as presented (3D view and UI) at the next renderWindow;
    // readWindowPixels waits for that frame and returns it as RGBA8. Test and screenshot path.
    core::Status requestWindowReadback(WindowId window);
    core::Result<RgbaImage> readWindowPixels(WindowId window);

    // --- one frame ---
    // Waits (bounded, like beginFrame) until the GPU has finished the last frame submitted, so that
    // the next frame starts on an idle GPU: called before the frame's inputs are sampled, the wait
    // falls outside the time from sampling to display. Between frames; allocates nothing.
    core::Status waitForPreviousFrame();
    core::Status beginFrame();
    core::Status renderView(TargetId target, uint32_t imageIndex, const ViewParams& view);
    // Acquires the window's next image, draws the view into it; presented after endFrame's submit.
    // An out-of-date or minimised window is skipped (Status ok) and its swapchain rebuilt.
    core::Status renderWindow(WindowId window, const ViewParams& view);
    // Offscreen targets: records a copy of the image to the CPU-visible readback buffer (after the
    // views recorded so far in this frame).
    core::Status requestReadback(TargetId target, uint32_t imageIndex);
    core::Status endFrame();
    // Abandons the frame being recorded (nothing is submitted), e.g. after a renderView error;
    // beginFrame can be called again. A window drawn in it gets its swapchain rebuilt.
    void cancelFrame();
    // Waits for the frame holding the latest readback of that image, then converts to RGBA8.
    // (Allocates: test and screenshot path, not the per-frame path.)
    core::Result<RgbaImage> readPixels(TargetId target, uint32_t imageIndex);
    core::Status waitIdle();

    // Rebuilds every device-level object on another Context, e.g. after an OpenXR runtime loss, when
    // the new XrInstance must make the Vulkan instance and device again (a real runtime refuses the
    // old ones). Between frames. Ids keep their meaning: models are uploaded again from the copies
    // kept by addModel, instances keep their palette, tint, visibility and view mask, offscreen
    // targets are made again (their contents and readbacks are lost), windows keep their GLFW
    // window with a new surface and swapchain, and the UI is set up again (a fresh ImGui context).
    // Targets of external images (swapchain images of the old device) are dropped: register the
    // new images (unregisterTarget on a dropped id answers an error and does nothing). Waits for
    // the old device; the old Context may be destroyed afterwards. On failure the renderer is only
    // fit to be destroyed.
    core::Status moveToContext(Context& next);
    // Builds the pipelines for these colour formats and draws the current scene once into a small
    // offscreen image of each (then waits), so that neither pipeline creation nor a driver's
    // draw-time shader variants (lavapipe builds them at the first draw with each state) fall in
    // the first frames. Formats that are not readable offscreen get their pipelines only. Between
    // frames; the scene's models, instances and mirror should be set up first.
    core::Status warmUp(std::span<const VkFormat> colorFormats);

    const FrameStats& lastFrameStats() const;
    Context& context();

private:
    struct Impl;
    explicit Renderer(std::unique_ptr<Impl> impl);
    std::unique_ptr<Impl> impl_;
};

// The usual headless snapshot: one frame into an offscreen target, read back. For tests/tools.
core::Result<RgbaImage> renderOffscreenSnapshot(Renderer& renderer, TargetId target, uint32_t imageIndex,
                                                const ViewParams& view);

}  // namespace posesynth::render
