// Desktop window: GLFW window + VK_KHR_surface + swapchain, integrated in the renderer's frame.

#include "renderer_impl.hpp"

#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>

#include <algorithm>

namespace posesynth::render {

core::Status Renderer::Impl::buildSwapchain(Window& w) {
    VkPhysicalDevice gpu = context->physicalDevice();
    VkBool32 supported = VK_FALSE;
    PS_VK_CHECK(vkGetPhysicalDeviceSurfaceSupportKHR(gpu, context->queueFamily(), w.surface, &supported));
    if (!supported) return core::Status::error("the renderer's queue cannot present to this window");
    VkSurfaceCapabilitiesKHR caps{};
    PS_VK_CHECK(vkGetPhysicalDeviceSurfaceCapabilitiesKHR(gpu, w.surface, &caps));
    uint32_t count = 0;
    PS_VK_CHECK(vkGetPhysicalDeviceSurfaceFormatsKHR(gpu, w.surface, &count, nullptr));
    std::vector<VkSurfaceFormatKHR> formats(count);
    PS_VK_CHECK(vkGetPhysicalDeviceSurfaceFormatsKHR(gpu, w.surface, &count, formats.data()));
    if (formats.empty()) return core::Status::error("the window surface offers no formats");
    VkSurfaceFormatKHR chosen = formats[0];
    for (const VkSurfaceFormatKHR& f : formats)
        if ((f.format == VK_FORMAT_B8G8R8A8_SRGB || f.format == VK_FORMAT_R8G8B8A8_SRGB) &&
            f.colorSpace == VK_COLOR_SPACE_SRGB_NONLINEAR_KHR) {
            chosen = f;
            break;
        }

    VkExtent2D extent = caps.currentExtent;
    if (extent.width == UINT32_MAX) {
        int fw = 0, fh = 0;
        glfwGetFramebufferSize(w.glfw, &fw, &fh);
        extent = {std::clamp(uint32_t(fw), caps.minImageExtent.width, caps.maxImageExtent.width),
                  std::clamp(uint32_t(fh), caps.minImageExtent.height, caps.maxImageExtent.height)};
    }
    if (extent.width == 0 || extent.height == 0) {  // minimised: try again later
        w.needsRebuild = true;
        return core::Status::ok();
    }
    uint32_t imageCount = std::max(caps.minImageCount + 1, 2u);
    if (caps.maxImageCount > 0) imageCount = std::min(imageCount, caps.maxImageCount);

    VkSwapchainCreateInfoKHR info{VK_STRUCTURE_TYPE_SWAPCHAIN_CREATE_INFO_KHR};
    info.surface = w.surface;
    info.minImageCount = imageCount;
    info.imageFormat = chosen.format;
    info.imageColorSpace = chosen.colorSpace;
    info.imageExtent = extent;
    info.imageArrayLayers = 1;
    info.imageUsage = VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT;
    info.imageSharingMode = VK_SHARING_MODE_EXCLUSIVE;
    info.preTransform = caps.currentTransform;
    info.compositeAlpha = (caps.supportedCompositeAlpha & VK_COMPOSITE_ALPHA_OPAQUE_BIT_KHR)
                              ? VK_COMPOSITE_ALPHA_OPAQUE_BIT_KHR
                              : VK_COMPOSITE_ALPHA_INHERIT_BIT_KHR;
    info.presentMode = VK_PRESENT_MODE_FIFO_KHR;  // always available
    info.clipped = VK_TRUE;
    info.oldSwapchain = w.swapchain;
    VkSwapchainKHR swapchain = VK_NULL_HANDLE;
    PS_VK_CHECK(vkCreateSwapchainKHR(device, &info, nullptr, &swapchain));
    destroySwapchain(w);
    w.swapchain = swapchain;
    w.format = chosen.format;
    w.extent = extent;

    PS_VK_CHECK(vkGetSwapchainImagesKHR(device, w.swapchain, &count, nullptr));
    w.images.resize(count);
    PS_VK_CHECK(vkGetSwapchainImagesKHR(device, w.swapchain, &count, w.images.data()));
    for (VkImage image : w.images) {
        VkImageViewCreateInfo view{VK_STRUCTURE_TYPE_IMAGE_VIEW_CREATE_INFO};
        view.image = image;
        view.viewType = VK_IMAGE_VIEW_TYPE_2D;
        view.format = w.format;
        view.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
        VkImageView v = VK_NULL_HANDLE;
        PS_VK_CHECK(vkCreateImageView(device, &view, nullptr, &v));
        w.views.push_back(v);
        VkSemaphoreCreateInfo semInfo{VK_STRUCTURE_TYPE_SEMAPHORE_CREATE_INFO};
        VkSemaphore sem = VK_NULL_HANDLE;
        PS_VK_CHECK(vkCreateSemaphore(device, &semInfo, nullptr, &sem));
        w.renderFinished.push_back(sem);
    }
    PS_TRY(createAttachments(extent, w.format, w.depth, w.msaa));
    auto pipelines = pipelinesFor(w.format);
    if (!pipelines) return pipelines.status();
    w.pipelines = pipelines.value();
    w.needsRebuild = false;
    return core::Status::ok();
}

// Everything that depends on the swapchain, and the swapchain itself (not the surface).
void Renderer::Impl::destroySwapchain(Window& w) {
    for (VkImageView v : w.views) vkDestroyImageView(device, v, nullptr);
    for (VkSemaphore s : w.renderFinished) vkDestroySemaphore(device, s, nullptr);
    w.views.clear();
    w.renderFinished.clear();
    w.images.clear();
    destroyImage(w.depth);
    destroyImage(w.msaa);
    if (w.swapchain) vkDestroySwapchainKHR(device, w.swapchain, nullptr);
    w.swapchain = VK_NULL_HANDLE;
}

void Renderer::Impl::destroyWindow(Window& w) {
    if (!w.alive) return;
    destroySwapchain(w);
    for (VkSemaphore& s : w.acquired)
        if (s) vkDestroySemaphore(device, s, nullptr);
    if (w.surface) vkDestroySurfaceKHR(context->instance(), w.surface, nullptr);
    if (w.glfw) glfwDestroyWindow(w.glfw);
    w = Window{};
}

core::Result<WindowId> Renderer::openWindow(const std::string& title, uint32_t width, uint32_t height) {
    Impl& s = *impl_;
    using R = core::Result<WindowId>;
    if (!s.context->windowSupport()) return R::failure("openWindow: the Context was created without windowSupport");
    if (s.recording) return R::failure("openWindow inside a frame");
    if (width == 0 || height == 0) return R::failure("openWindow: empty size");
    uint32_t alive = 0;
    for (const Window& w : s.windows) alive += w.alive ? 1 : 0;
    if (alive >= kMaxWindows) return R::failure("openWindow: at most " + std::to_string(kMaxWindows) + " windows");
    glfwWindowHint(GLFW_CLIENT_API, GLFW_NO_API);
    Window w;
    w.alive = true;
    w.glfw = glfwCreateWindow(int(width), int(height), title.c_str(), nullptr, nullptr);
    if (!w.glfw) {
        const char* why = nullptr;
        glfwGetError(&why);
        return R::failure(std::string("openWindow: glfwCreateWindow failed: ") + (why ? why : "unknown"));
    }
    core::Status st;
    if (VkResult r = glfwCreateWindowSurface(s.context->instance(), w.glfw, nullptr, &w.surface); r != VK_SUCCESS)
        st = detail::vkFailure("glfwCreateWindowSurface", r, __FILE__, __LINE__);
    for (uint32_t i = 0; st && i < s.options.framesInFlight; ++i) {
        VkSemaphoreCreateInfo semInfo{VK_STRUCTURE_TYPE_SEMAPHORE_CREATE_INFO};
        if (VkResult r = vkCreateSemaphore(s.device, &semInfo, nullptr, &w.acquired[i]); r != VK_SUCCESS)
            st = detail::vkFailure("vkCreateSemaphore", r, __FILE__, __LINE__);
    }
    if (st) st = s.buildSwapchain(w);
    if (!st) {
        s.destroyWindow(w);
        return R::failure("openWindow: " + st.message());
    }
    for (size_t i = 0; i < s.windows.size(); ++i)
        if (!s.windows[i].alive) {
            s.windows[i] = std::move(w);
            return WindowId{static_cast<uint32_t>(i + 1)};
        }
    s.windows.push_back(std::move(w));
    return WindowId{static_cast<uint32_t>(s.windows.size())};
}

bool Renderer::windowShouldClose(WindowId window) const {
    if (window.value == 0 || window.value > impl_->windows.size() || !impl_->windows[window.value - 1].alive) return true;
    return glfwWindowShouldClose(impl_->windows[window.value - 1].glfw) != 0;
}

void Renderer::pollWindowEvents() const {
    if (impl_->context->windowSupport()) glfwPollEvents();
}

VkExtent2D Renderer::windowExtent(WindowId window) const {
    if (window.value == 0 || window.value > impl_->windows.size()) return {0, 0};
    return impl_->windows[window.value - 1].extent;
}

core::Status Renderer::resizeWindow(WindowId window, uint32_t width, uint32_t height) {
    Impl& s = *impl_;
    if (window.value == 0 || window.value > s.windows.size() || !s.windows[window.value - 1].alive)
        return core::Status::error("resizeWindow: invalid WindowId " + std::to_string(window.value));
    if (width == 0 || height == 0) return core::Status::error("resizeWindow: empty size");
    Window& w = s.windows[window.value - 1];
    glfwSetWindowSize(w.glfw, int(width), int(height));
    w.needsRebuild = true;  // also when the surface does not report out-of-date
    return core::Status::ok();
}

core::Status Renderer::closeWindow(WindowId window) {
    Impl& s = *impl_;
    if (window.value == 0 || window.value > s.windows.size() || !s.windows[window.value - 1].alive)
        return core::Status::error("closeWindow: invalid WindowId " + std::to_string(window.value));
    if (s.recording) return core::Status::error("closeWindow inside a frame");
    PS_VK_CHECK(vkDeviceWaitIdle(s.device));
    s.destroyWindow(s.windows[window.value - 1]);
    return core::Status::ok();
}

core::Status Renderer::renderWindow(WindowId window, const ViewParams& view) {
    Impl& s = *impl_;
    PS_TRY(s.checkFrame("renderWindow"));
    if (window.value == 0 || window.value > s.windows.size() || !s.windows[window.value - 1].alive)
        return core::Status::error("renderWindow: invalid WindowId " + std::to_string(window.value));
    Window& w = s.windows[window.value - 1];
    for (uint32_t i = 0; i < s.presentCount; ++i)
        if (s.presentWindows[i] == window.value - 1)
            return core::Status::error("renderWindow: window already drawn in this frame");
    if (w.needsRebuild) {
        // Rare (resize): waiting for the GPU and reallocating is acceptable here.
        PS_VK_CHECK(vkDeviceWaitIdle(s.device));
        if (w.staleAcquireSemaphores) {
            for (uint32_t i = 0; i < s.options.framesInFlight; ++i) {
                vkDestroySemaphore(s.device, w.acquired[i], nullptr);
                w.acquired[i] = VK_NULL_HANDLE;
                VkSemaphoreCreateInfo semInfo{VK_STRUCTURE_TYPE_SEMAPHORE_CREATE_INFO};
                PS_VK_CHECK(vkCreateSemaphore(s.device, &semInfo, nullptr, &w.acquired[i]));
            }
            w.staleAcquireSemaphores = false;
        }
        PS_TRY(s.buildSwapchain(w));
        if (w.needsRebuild) return core::Status::ok();  // still minimised
    }
    uint32_t imageIndex = 0;
    const VkResult r = vkAcquireNextImageKHR(s.device, w.swapchain, UINT64_MAX, w.acquired[s.frameSlot],
                                             VK_NULL_HANDLE, &imageIndex);
    if (r == VK_ERROR_OUT_OF_DATE_KHR) {
        w.needsRebuild = true;
        return core::Status::ok();
    }
    if (r == VK_SUBOPTIMAL_KHR) w.needsRebuild = true;  // the image is acquired: draw it, rebuild after
    else PS_VK_CHECK(r);
    s.recordView(w.images[imageIndex], 0, w.views[imageIndex], VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_PRESENT_SRC_KHR,
                 w.extent, w.depth, w.msaa, s.pipelineSets[w.pipelines], view);
    s.presentWindows[s.presentCount] = window.value - 1;
    s.presentImages[s.presentCount] = imageIndex;
    ++s.presentCount;
    return core::Status::ok();
}

}  // namespace posesynth::render
