// Dear ImGui over a renderer window: the GLFW input backend and the Vulkan backend of Debian's
// libimgui (1.86). That Vulkan backend needs a VkRenderPass (it predates dynamic rendering), so
// the UI gets a one-subpass render pass of its own that loads the window image the 3D view was
// just drawn into and draws the UI over it. Only renderWindow records it: eye views and offscreen
// targets never see the UI.

#include "renderer_impl.hpp"

#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>
#include <imgui.h>
#include <imgui_impl_glfw.h>
#include <imgui_impl_vulkan.h>

#include <algorithm>
#include <cfloat>
#include <chrono>

namespace posesynth::render {

namespace {

// Pointer state from the window's events. The GLFW backend's own NewFrame asks the X server for
// the window size, focus and cursor position every frame (four round trips, which took ~25 ms a
// frame under a loaded Xvfb); here the UI frame reads only what the events delivered. The
// backend's callbacks still handle keys, characters, scrolling and focus.
struct GlfwPointer {
    GLFWcursorposfun prevPos = nullptr;
    GLFWcursorenterfun prevEnter = nullptr;
    GLFWmousebuttonfun prevButton = nullptr;
    double x = 0.0, y = 0.0;
    bool inside = false;
    std::array<bool, ImGuiMouseButton_COUNT> down{};
    std::array<bool, ImGuiMouseButton_COUNT> pressed{};  // pressed since the last UI frame (a quick click counts)
    std::chrono::steady_clock::time_point lastFrame{};
};
GlfwPointer gPointer;

void onCursorPos(GLFWwindow* window, double x, double y) {
    gPointer.x = x;
    gPointer.y = y;
    gPointer.inside = true;
    if (gPointer.prevPos) gPointer.prevPos(window, x, y);
}
void onCursorEnter(GLFWwindow* window, int entered) {
    gPointer.inside = entered != 0;
    if (gPointer.prevEnter) gPointer.prevEnter(window, entered);
}
void onMouseButton(GLFWwindow* window, int button, int action, int mods) {
    if (button >= 0 && button < ImGuiMouseButton_COUNT) {
        gPointer.down[size_t(button)] = action == GLFW_PRESS;
        if (action == GLFW_PRESS) gPointer.pressed[size_t(button)] = true;
    }
    if (gPointer.prevButton) gPointer.prevButton(window, button, action, mods);
}

// The backend reports Vulkan failures through a plain function pointer; the first one is kept and
// returned by the next call that can fail.
VkResult gUiVkError = VK_SUCCESS;
void onUiVkResult(VkResult r) {
    if (r < 0 && gUiVkError == VK_SUCCESS) gUiVkError = r;
}

core::Status takeUiError(const char* call) {
    const VkResult r = gUiVkError;
    gUiVkError = VK_SUCCESS;
    if (r == VK_SUCCESS) return core::Status::ok();
    return detail::vkFailure(call, r, __FILE__, __LINE__);
}

}  // namespace

core::Status Renderer::Impl::createUiFramebuffers(Window& w) {
    if (!ui.enabled || &windows[ui.window] != &w || !ui.renderPass) return core::Status::ok();
    destroyUiFramebuffers(w);
    if (w.format != ui.format) return core::Status::ok();  // a new surface format: the UI stays off, not wrong
    for (VkImageView view : w.views) {
        VkFramebufferCreateInfo info{VK_STRUCTURE_TYPE_FRAMEBUFFER_CREATE_INFO};
        info.renderPass = ui.renderPass;
        info.attachmentCount = 1;
        info.pAttachments = &view;
        info.width = w.extent.width;
        info.height = w.extent.height;
        info.layers = 1;
        VkFramebuffer fb = VK_NULL_HANDLE;
        PS_VK_CHECK(vkCreateFramebuffer(device, &info, nullptr, &fb));
        w.uiFramebuffers.push_back(fb);
    }
    return core::Status::ok();
}

void Renderer::Impl::destroyUiFramebuffers(Window& w) {
    for (VkFramebuffer fb : w.uiFramebuffers) vkDestroyFramebuffer(device, fb, nullptr);
    w.uiFramebuffers.clear();
}

void Renderer::Impl::finishUiFrame(Window* w, uint32_t imageIndex) {
    if (!ui.frameOpen) return;
    ImGui::Render();
    ui.frameOpen = false;
    if (!w || imageIndex >= w->uiFramebuffers.size()) return;
    VkCommandBuffer cmd = frames[frameSlot].cmd;
    VkRenderPassBeginInfo begin{VK_STRUCTURE_TYPE_RENDER_PASS_BEGIN_INFO};
    begin.renderPass = ui.renderPass;
    begin.framebuffer = w->uiFramebuffers[imageIndex];
    begin.renderArea = {{0, 0}, w->extent};
    vkCmdBeginRenderPass(cmd, &begin, VK_SUBPASS_CONTENTS_INLINE);
    ImGui_ImplVulkan_RenderDrawData(ImGui::GetDrawData(), cmd);
    vkCmdEndRenderPass(cmd);
}

void Renderer::Impl::destroyUi() {
    if (!ui.enabled && !ui.renderPass && !ui.pool) return;
    vkDeviceWaitIdle(device);
    if (ui.backendsUp) {
        if (ui.frameOpen) ImGui::EndFrame();
        ImGui_ImplVulkan_Shutdown();
        if (ui.window < windows.size() && windows[ui.window].glfw) {
            GLFWwindow* w = windows[ui.window].glfw;
            glfwSetCursorPosCallback(w, gPointer.prevPos);
            glfwSetCursorEnterCallback(w, gPointer.prevEnter);
            glfwSetMouseButtonCallback(w, gPointer.prevButton);
        }
        gPointer = GlfwPointer{};
        ImGui_ImplGlfw_Shutdown();
    }
    if (ImGui::GetCurrentContext()) ImGui::DestroyContext();
    if (ui.window < windows.size()) destroyUiFramebuffers(windows[ui.window]);
    if (ui.renderPass) vkDestroyRenderPass(device, ui.renderPass, nullptr);
    if (ui.pool) vkDestroyDescriptorPool(device, ui.pool, nullptr);
    ui = UiState{};
}

core::Status Renderer::enableWindowUi(WindowId window) {
    Impl& s = *impl_;
    if (window.value == 0 || window.value > s.windows.size() || !s.windows[window.value - 1].alive)
        return core::Status::error("enableWindowUi: invalid WindowId " + std::to_string(window.value));
    if (s.recording) return core::Status::error("enableWindowUi inside a frame");
    if (s.ui.enabled) {
        if (s.ui.window == window.value - 1) return core::Status::ok();
        return core::Status::error("enableWindowUi: another window has the UI already (Dear ImGui's backends serve one)");
    }
    Window& w = s.windows[window.value - 1];
    core::Status status = [&]() -> core::Status {
        const VkDescriptorPoolSize sizes{VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, 8};
        VkDescriptorPoolCreateInfo poolInfo{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
        poolInfo.flags = VK_DESCRIPTOR_POOL_CREATE_FREE_DESCRIPTOR_SET_BIT;
        poolInfo.maxSets = 8;
        poolInfo.poolSizeCount = 1;
        poolInfo.pPoolSizes = &sizes;
        PS_VK_CHECK(vkCreateDescriptorPool(s.device, &poolInfo, nullptr, &s.ui.pool));

        // Load what the 3D view drew, draw the UI over it; the image stays a colour attachment
        // (renderWindow moves it on to present or copy).
        VkAttachmentDescription color{};
        color.format = w.format;
        color.samples = VK_SAMPLE_COUNT_1_BIT;
        color.loadOp = VK_ATTACHMENT_LOAD_OP_LOAD;
        color.storeOp = VK_ATTACHMENT_STORE_OP_STORE;
        color.stencilLoadOp = VK_ATTACHMENT_LOAD_OP_DONT_CARE;
        color.stencilStoreOp = VK_ATTACHMENT_STORE_OP_DONT_CARE;
        color.initialLayout = VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL;
        color.finalLayout = VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL;
        const VkAttachmentReference ref{0, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL};
        VkSubpassDescription subpass{};
        subpass.pipelineBindPoint = VK_PIPELINE_BIND_POINT_GRAPHICS;
        subpass.colorAttachmentCount = 1;
        subpass.pColorAttachments = &ref;
        std::array<VkSubpassDependency, 2> deps{};
        deps[0].srcSubpass = VK_SUBPASS_EXTERNAL;
        deps[0].dstSubpass = 0;
        deps[0].srcStageMask = VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT;
        deps[0].srcAccessMask = VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT;
        deps[0].dstStageMask = VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT;
        deps[0].dstAccessMask = VK_ACCESS_COLOR_ATTACHMENT_READ_BIT | VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT;
        deps[1].srcSubpass = 0;
        deps[1].dstSubpass = VK_SUBPASS_EXTERNAL;
        deps[1].srcStageMask = VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT;
        deps[1].srcAccessMask = VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT;
        deps[1].dstStageMask = VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT;
        deps[1].dstAccessMask = VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT;
        VkRenderPassCreateInfo rp{VK_STRUCTURE_TYPE_RENDER_PASS_CREATE_INFO};
        rp.attachmentCount = 1;
        rp.pAttachments = &color;
        rp.subpassCount = 1;
        rp.pSubpasses = &subpass;
        rp.dependencyCount = uint32_t(deps.size());
        rp.pDependencies = deps.data();
        PS_VK_CHECK(vkCreateRenderPass(s.device, &rp, nullptr, &s.ui.renderPass));
        s.ui.format = w.format;

        IMGUI_CHECKVERSION();
        ImGui::CreateContext();
        ImGuiIO& io = ImGui::GetIO();
        io.IniFilename = nullptr;  // no imgui.ini in the user's working directory
        io.LogFilename = nullptr;
        // The GLFW backend would otherwise set the X cursor (a server round trip) every frame.
        io.ConfigFlags |= ImGuiConfigFlags_NoMouseCursorChange;
        ImGui::StyleColorsDark();
        if (!ImGui_ImplGlfw_InitForVulkan(w.glfw, true)) return core::Status::error("ImGui_ImplGlfw_InitForVulkan failed");
        ImGui_ImplVulkan_InitInfo info{};
        info.Instance = s.context->instance();
        info.PhysicalDevice = s.context->physicalDevice();
        info.Device = s.device;
        info.QueueFamily = s.context->queueFamily();
        info.Queue = s.context->queue();
        info.DescriptorPool = s.ui.pool;
        info.Subpass = 0;
        // The backend cycles its vertex buffers per draw: one per frame in flight, plus one spare.
        info.MinImageCount = 2;
        info.ImageCount = std::max(2u, s.options.framesInFlight + 1);
        info.MSAASamples = VK_SAMPLE_COUNT_1_BIT;
        info.CheckVkResultFn = onUiVkResult;
        if (!ImGui_ImplVulkan_Init(&info, s.ui.renderPass)) {
            ImGui_ImplGlfw_Shutdown();
            return core::Status::error("ImGui_ImplVulkan_Init failed");
        }
        s.ui.backendsUp = true;
        gPointer = GlfwPointer{};
        gPointer.prevPos = glfwSetCursorPosCallback(w.glfw, onCursorPos);
        gPointer.prevEnter = glfwSetCursorEnterCallback(w.glfw, onCursorEnter);
        gPointer.prevButton = glfwSetMouseButtonCallback(w.glfw, onMouseButton);
        PS_TRY(takeUiError("ImGui_ImplVulkan_Init"));
        PS_TRY(s.submitOnce([](VkCommandBuffer cmd) { ImGui_ImplVulkan_CreateFontsTexture(cmd); }));
        ImGui_ImplVulkan_DestroyFontUploadObjects();
        PS_TRY(takeUiError("ImGui_ImplVulkan_CreateFontsTexture"));
        s.ui.enabled = true;
        s.ui.window = window.value - 1;
        return s.createUiFramebuffers(w);
    }();
    if (!status) {
        s.ui.enabled = true;  // let destroyUi find everything
        s.ui.window = window.value - 1;
        s.destroyUi();
        return core::Status::error("enableWindowUi: " + status.message());
    }
    return core::Status::ok();
}

bool Renderer::windowUiEnabled(WindowId window) const {
    return impl_->ui.enabled && window.value != 0 && impl_->ui.window == window.value - 1;
}

core::Status Renderer::beginWindowUi(WindowId window, const UiPointer* pointer) {
    Impl& s = *impl_;
    if (!windowUiEnabled(window)) return core::Status::error("beginWindowUi: the window has no UI (enableWindowUi)");
    if (s.ui.frameOpen) ImGui::EndFrame();  // the previous UI frame's window was never drawn
    ImGui_ImplVulkan_NewFrame();
    ImGuiIO& io = ImGui::GetIO();
    const Window& w = s.windows[window.value - 1];
    io.DisplaySize = ImVec2(float(w.extent.width), float(w.extent.height));  // X11: window pixels = framebuffer pixels
    io.DisplayFramebufferScale = ImVec2(1.0f, 1.0f);
    const auto now = std::chrono::steady_clock::now();
    const float dt = gPointer.lastFrame.time_since_epoch().count() == 0
                         ? 1.0f / 60.0f
                         : std::chrono::duration<float>(now - gPointer.lastFrame).count();
    io.DeltaTime = std::max(dt, 1e-4f);  // two frames within the clock's resolution
    gPointer.lastFrame = now;
    io.MousePos = gPointer.inside ? ImVec2(float(gPointer.x), float(gPointer.y)) : ImVec2(-FLT_MAX, -FLT_MAX);
    for (size_t b = 0; b < gPointer.down.size(); ++b) {
        io.MouseDown[b] = gPointer.down[b] || gPointer.pressed[b];
        gPointer.pressed[b] = false;
    }
    if (pointer) {
        io.MousePos = pointer->x < 0.0f || pointer->y < 0.0f ? ImVec2(-FLT_MAX, -FLT_MAX) : ImVec2(pointer->x, pointer->y);
        for (bool& down : io.MouseDown) down = false;
        io.MouseDown[0] = pointer->down;
    }
    ImGui::NewFrame();
    s.ui.frameOpen = true;
    return core::Status::ok();
}

}  // namespace posesynth::render
