#pragma once
// Private state of render::Renderer, shared by renderer.cpp and renderer_window.cpp.

#include "headset_panel_raster.hpp"
#include "posesynth/render/renderer.hpp"
#include "vk_check.hpp"

#include <array>
#include <chrono>
#include <functional>
#include <string>
#include <memory>
#include <vector>

struct GLFWwindow;

namespace posesynth::render {

inline constexpr uint32_t kMaxFramesInFlight = 4;
inline constexpr uint32_t kMaxWindows = 4;

// Matches FrameData's header in shaders/common.glsl (std430).
struct FrameHeader {
    glm::vec4 lightDirection;
    glm::vec4 lightColor;
    glm::vec4 ambientColor;
    glm::vec4 floorColor;
};
static_assert(sizeof(FrameHeader) == 64);

// Matches DrawPush in shaders/common.glsl: the view part is pushed once per pass, the draw part per draw.
struct ViewPush {
    glm::mat4 viewProj;
    glm::vec4 clipPlane;
};
struct DrawPush {
    glm::vec4 color;
    uint32_t paletteOffset;
    uint32_t flags;
};
static_assert(sizeof(ViewPush) == 80 && sizeof(DrawPush) == 24);
// Matches MirrorPush in shaders/mirror.*.
struct MirrorPush {
    glm::mat4 viewProj;
    glm::vec4 center, halfU, halfV, color;
};
static_assert(sizeof(MirrorPush) == 128);

struct Buffer {
    VkBuffer buffer = VK_NULL_HANDLE;
    VkDeviceMemory memory = VK_NULL_HANDLE;
    VkDeviceSize size = 0;
    void* mapped = nullptr;
};

struct Image {
    VkImage image = VK_NULL_HANDLE;
    VkDeviceMemory memory = VK_NULL_HANDLE;
    VkImageView view = VK_NULL_HANDLE;
};

struct GpuModel {
    struct Draw {
        uint32_t firstIndex = 0;
        uint32_t indexCount = 0;
        int32_t vertexOffset = 0;
        uint32_t material = 0;
    };
    struct Material {
        glm::vec4 baseColor{1.0f};
        VkDescriptorSet set = VK_NULL_HANDLE;
    };
    std::string name;
    Buffer vertices;
    Buffer indices;
    std::vector<Draw> draws;
    std::vector<Material> materials;
    std::vector<Image> textures;
    VkDescriptorPool pool = VK_NULL_HANDLE;
    uint32_t paletteSize = 1;
};

struct GpuInstance {
    uint32_t model = 0;  // index into models
    uint32_t paletteOffset = 0;
    uint32_t paletteSize = 1;
    glm::vec4 tint{1.0f};
    bool visible = true;
    uint32_t viewMask = 0xFFFFFFFFu;
};

struct PipelineSet {
    VkFormat colorFormat = VK_FORMAT_UNDEFINED;
    VkPipeline avatar = VK_NULL_HANDLE;
    VkPipeline avatarBlend = VK_NULL_HANDLE;  // translucent instances (tint alpha < 1), after the opaque scene
    VkPipeline floor = VK_NULL_HANDLE;
    VkPipeline mirrorMark = VK_NULL_HANDLE;     // writes stencil only
    VkPipeline mirrorSurface = VK_NULL_HANDLE;  // blends the tint, resets depth to the mirror plane
    VkPipeline panel = VK_NULL_HANDLE;          // the headset panel's textured quad
};

struct Target {
    bool alive = false;
    bool owned = false;  // offscreen: the renderer created the images
    VkFormat format = VK_FORMAT_UNDEFINED;
    VkExtent2D extent{};
    uint32_t pipelines = 0;  // index into pipelineSets
    uint32_t arrayLayer = 0;  // layer of the (array) images drawn into
    std::vector<VkImage> images;
    std::vector<VkImageView> views;
    std::vector<Image> ownedImages;
    std::vector<Buffer> readback;
    std::vector<uint64_t> readbackSerial;  // frame serial that last copied into readback[i] (0: never)
    Image depth;
    Image msaa;  // multisampled colour, resolved into the target image (samples > 1 only)
};

struct Window {
    bool alive = false;
    GLFWwindow* glfw = nullptr;
    VkSurfaceKHR surface = VK_NULL_HANDLE;
    VkSwapchainKHR swapchain = VK_NULL_HANDLE;
    VkFormat format = VK_FORMAT_UNDEFINED;
    VkExtent2D extent{};
    uint32_t pipelines = 0;
    std::vector<VkImage> images;
    std::vector<VkImageView> views;
    std::vector<VkSemaphore> renderFinished;  // per swapchain image
    std::array<VkSemaphore, kMaxFramesInFlight> acquired{};  // per frame in flight
    Image depth;
    Image msaa;
    bool needsRebuild = false;
    bool staleAcquireSemaphores = false;  // a cancelled frame left one signalled
    WindowRect viewArea;                  // where the 3D view goes; width 0 = everywhere
    bool canCopy = false;                 // swapchain images allow TRANSFER_SRC
    std::vector<VkFramebuffer> uiFramebuffers;  // per swapchain image, for the UI render pass
    bool readbackRequested = false;
    Buffer readback;
    uint64_t readbackSerial = 0;  // frame that copied the image into `readback` (0: none)
    VkExtent2D readbackExtent{};
    VkFormat readbackFormat = VK_FORMAT_UNDEFINED;
};

// Dear ImGui state (renderer_ui.cpp); at most one window has it.
struct UiState {
    bool enabled = false;
    uint32_t window = 0;  // index into windows
    VkRenderPass renderPass = VK_NULL_HANDLE;
    VkFormat format = VK_FORMAT_UNDEFINED;  // the render pass's colour format
    VkDescriptorPool pool = VK_NULL_HANDLE;
    bool backendsUp = false;
    bool frameOpen = false;  // NewFrame called, draw data not produced yet
};

// The participant's headset panel (renderer_panel.cpp): the content last drawn on the CPU, its
// texture and one staging buffer per frame in flight, made at the first visible panel.
struct PanelState {
    bool visible = false;  // draw it in this frame's views
    HeadsetPanel content;  // what `pixels` shows (compared, not redrawn, when unchanged)
    bool drawn = false;    // `content` / `pixels` hold a drawing
    uint64_t redraws = 0;  // CPU drawings so far
    // This frame's placement, the part of the texture in use (texture uv) and the pointer's dot
    // (panel uv; negative: none).
    glm::vec3 center{0.0f}, halfU{0.0f}, halfV{0.0f}, normal{0.0f};
    glm::vec2 texelExtent{1.0f};
    glm::vec2 pointerUv{-1.0f};
    // CPU only, kept by moveToContext: the font atlas and the drawing (kTexels^2 RGBA8, sRGB).
    std::unique_ptr<PanelRaster> raster;
    std::vector<uint8_t> pixels;
    bool uploadPending = false;  // `pixels` not yet copied to `image`
    bool gpuReady = false;       // image, staging, set made on this device
    bool imageWritten = false;   // `image` is in SHADER_READ_ONLY_OPTIMAL
    Image image;                 // kTexels square, `mipLevels` levels (made by blits at each upload)
    uint32_t mipLevels = 1;
    VkSampler sampler = VK_NULL_HANDLE;  // trilinear, clamped
    std::array<Buffer, kMaxFramesInFlight> staging{};
    VkDescriptorPool pool = VK_NULL_HANDLE;
    VkDescriptorSet set = VK_NULL_HANDLE;
};

// Matches PanelPush in shaders/panel.*.
struct PanelPush {
    glm::mat4 viewProj;
    glm::vec4 center, halfU, halfV;
    glm::vec4 uv;  // xy: the texture uv of the panel's bottom right corner; zw: the pointer's panel uv (negative: none)
};
static_assert(sizeof(PanelPush) == 128);

struct Frame {
    VkCommandBuffer cmd = VK_NULL_HANDLE;
    VkFence fence = VK_NULL_HANDLE;
    Buffer data;  // FrameHeader + palettes, host visible
    VkDescriptorSet set = VK_NULL_HANDLE;
    VkQueryPool timestamps = VK_NULL_HANDLE;
    uint64_t submittedSerial = 0;  // serial of the last frame submitted from this slot
    bool pending = false;          // a submission signals `fence` (reset only right before a submit)
    bool timestampsPending = false;
};

// Small helpers shared by the renderer's files.
using Clock = std::chrono::steady_clock;

inline double msSince(Clock::time_point start) {
    return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

inline core::Status notInFrame(const char* call) {
    return core::Status::error(std::string("Renderer::") + call + " called outside beginFrame()/endFrame()");
}

// Reflection about the plane through `point` with unit normal `n`: p' = p - 2 (n.(p - point)) n.
inline glm::mat4 reflectionMatrix(const glm::vec3& point, const glm::vec3& n) {
    glm::mat4 m(1.0f);
    for (int c = 0; c < 3; ++c)
        for (int r = 0; r < 3; ++r) m[c][r] -= 2.0f * n[c] * n[r];
    m[3] = glm::vec4(2.0f * glm::dot(n, point) * n, 1.0f);
    return m;
}

inline bool isReadableFormat(VkFormat f) {
    return f == VK_FORMAT_R8G8B8A8_SRGB || f == VK_FORMAT_R8G8B8A8_UNORM || f == VK_FORMAT_B8G8R8A8_SRGB ||
           f == VK_FORMAT_B8G8R8A8_UNORM;
}

// Makes a finished transfer write visible to the host once the frame's fence signals.
void copyToHostBarrier(VkCommandBuffer cmd);
// One image layout transition / dependency (synchronization2).
void imageBarrier(VkCommandBuffer cmd, VkImage image, VkImageAspectFlags aspect, VkPipelineStageFlags2 srcStage,
                  VkAccessFlags2 srcAccess, VkPipelineStageFlags2 dstStage, VkAccessFlags2 dstAccess,
                  VkImageLayout oldLayout, VkImageLayout newLayout, uint32_t layer = 0);
// The same over any subresource range (e.g. a run of mip levels).
void imageBarrier(VkCommandBuffer cmd, VkImage image, const VkImageSubresourceRange& range,
                  VkPipelineStageFlags2 srcStage, VkAccessFlags2 srcAccess, VkPipelineStageFlags2 dstStage,
                  VkAccessFlags2 dstAccess, VkImageLayout oldLayout, VkImageLayout newLayout);

struct Renderer::Impl {
    Context* context = nullptr;
    VkDevice device = VK_NULL_HANDLE;
    RendererOptions options;
    VkFormat depthFormat = VK_FORMAT_UNDEFINED;
    VkSampleCountFlagBits samples = VK_SAMPLE_COUNT_1_BIT;
    bool timestampsSupported = false;
    float timestampPeriodNs = 1.0f;

    VkCommandPool commandPool = VK_NULL_HANDLE;
    VkCommandPool uploadPool = VK_NULL_HANDLE;
    VkDescriptorSetLayout frameSetLayout = VK_NULL_HANDLE;
    VkDescriptorSetLayout materialSetLayout = VK_NULL_HANDLE;
    VkPipelineLayout pipelineLayout = VK_NULL_HANDLE;
    VkDescriptorPool framePool = VK_NULL_HANDLE;
    VkSampler sampler = VK_NULL_HANDLE;
    Image whiteTexture;
    std::array<VkShaderModule, 8> modules{};
    VkPipelineCache pipelineCache = VK_NULL_HANDLE;  // RendererOptions::pipelineCacheFile (pipeline_cache.cpp)

    std::vector<PipelineSet> pipelineSets;
    std::vector<GpuModel> models;
    // CPU copies of the added models, uploaded again by moveToContext (renderer_rebuild.cpp).
    std::vector<std::shared_ptr<const avatars::AvatarModel>> modelSources;
    std::vector<GpuInstance> instances;
    std::vector<glm::mat4> palettes;  // CPU copy, written by setPalette, copied at endFrame
    uint32_t paletteCapacity = 0;     // matrices each frame buffer holds
    std::vector<Target> targets;
    std::vector<Window> windows;

    std::array<Frame, kMaxFramesInFlight> frames{};
    uint32_t frameSlot = 0;
    uint64_t serial = 0;  // frames begun
    bool recording = false;
    std::chrono::steady_clock::time_point frameStart{};
    double pendingFenceWaitMs = 0.0;
    FrameStats stats;

    // Windows acquired in the frame being recorded (presented after submit).
    std::array<uint32_t, kMaxWindows> presentWindows{};
    std::array<uint32_t, kMaxWindows> presentImages{};
    uint32_t presentCount = 0;

    SceneParams scene;
    MirrorPlane mirror;
    UiState ui;
    PanelState panel;
    glm::vec3 currentEye{0.0f};  // ViewParams::eye of the view being recorded

    ~Impl();
    core::Status init();
    core::Status chooseDeviceFeatures();  // init's first step
    core::Status createBuffer(VkDeviceSize size, VkBufferUsageFlags usage, bool hostVisible, Buffer& out);
    void destroyBuffer(Buffer& b);
    core::Status createImage(VkFormat format, VkExtent2D extent, VkImageUsageFlags usage, VkImageAspectFlags aspect,
                             Image& out, VkSampleCountFlagBits imageSamples = VK_SAMPLE_COUNT_1_BIT);
    void destroyImage(Image& image);
    core::Status submitOnce(const std::function<void(VkCommandBuffer)>& record);
    core::Status uploadBuffer(const void* data, VkDeviceSize size, VkBufferUsageFlags usage, Buffer& out);
    core::Status uploadTexture(const avatars::Texture& texture, Image& out);
    core::Status ensurePaletteCapacity(uint32_t matrices);
    core::Result<uint32_t> pipelinesFor(VkFormat colorFormat);
    // Draws the visible instances that are opaque (tint alpha 1) or translucent (0 < alpha < 1)
    // with the pipeline and view constants bound by the caller.
    void drawInstances(VkCommandBuffer cmd, bool translucent);
    uint32_t currentViewMask = 0xFFFFFFFFu;  // ViewParams::viewMask of the view being recorded
    core::Status createPipeline(VkFormat colorFormat, VkShaderModule vert, VkShaderModule frag, bool meshInput,
                                VkPrimitiveTopology topology, bool blend, bool writeColor, VkPipeline& out);
    // Depth/stencil (and with multisampling the multisampled colour image) of a target or window.
    core::Status createAttachments(VkExtent2D extent, VkFormat colorFormat, Image& depth, Image& msaa);
    // Records one view into the current frame's command buffer. The colour image is in
    // `colorLayout` before and `finalLayout` after.
    // `area`: the part of the image the view is drawn into (the whole image is cleared).
    void recordView(VkImage colorImage, uint32_t colorLayer, VkImageView colorView, VkImageLayout colorLayout,
                    VkImageLayout finalLayout, VkExtent2D extent, const Image& depth, const Image& msaa,
                    const PipelineSet& pipelines, const ViewParams& view, const VkRect2D* area = nullptr);
    // recordView's steps (renderer_frame.cpp).
    void beginViewRendering(VkCommandBuffer cmd, VkImage colorImage, uint32_t colorLayer, VkImageView colorView,
                            VkImageLayout colorLayout, VkExtent2D extent, const Image& depth, const Image& msaa);
    void setViewState(VkCommandBuffer cmd, const VkRect2D& scissor);
    // The mirror's stencil mark, the reflected scene and the mirror surface (nothing when the
    // mirror is off or not seen from its front); leaves the scissor for the caller to reset.
    void recordMirror(VkCommandBuffer cmd, const PipelineSet& pipelines, const ViewParams& view, const glm::mat4& viewProj,
                      const VkRect2D& scissor);
    void recordScene(VkCommandBuffer cmd, const PipelineSet& pipelines, const glm::mat4& viewProj,
                     const glm::vec4& clipPlane, bool reflected);
    core::Status checkFrame(const char* call) const;
    // Waits (bounded) for the slot's last submission; VK_TIMEOUT becomes an error, not a hang.
    core::Status waitForSlot(Frame& frame);

    // Window pieces (renderer_window.cpp).
    // The surface, semaphores and swapchain of a window whose GLFW window `window.glfw` exists.
    core::Status attachWindow(Window& window);
    // moveToContext: the GLFW windows of `old` with new surfaces and swapchains here.
    core::Status adoptWindows(Impl& old);
    core::Status buildSwapchain(Window& window);
    void destroySwapchain(Window& window);
    void destroyWindow(Window& window);

    // Headset panel pieces (renderer_panel.cpp).
    core::Status createPanelResources();
    core::Status createPanelImage();  // createPanelResources' texture and sampler
    void destroyPanelResources();
    // moveToContext: the CPU side of `old` (drawing, font atlas) here, and its GPU side made again.
    core::Status adoptPanel(PanelState& old);
    // Copies a changed panel drawing into its texture (outside rendering, before the view's pass).
    void recordPanelUpload(VkCommandBuffer cmd);
    // The panel's quad, depth-tested against the scene (inside the view's rendering).
    void recordPanel(VkCommandBuffer cmd, const PipelineSet& pipelines, const glm::mat4& viewProj);

    // UI pieces (renderer_ui.cpp).
    core::Status createUiFramebuffers(Window& window);
    void destroyUiFramebuffers(Window& window);
    // Ends the open UI frame; with `record`, draws it over the window image (in COLOR_ATTACHMENT_OPTIMAL, left in it).
    void finishUiFrame(Window* window, uint32_t imageIndex);
    void destroyUi();
};

}  // namespace posesynth::render
