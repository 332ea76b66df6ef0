// Desktop window: GLFW window + VK_KHR_surface + swapchain, integrated in the renderer's frame.

#include "renderer_impl.hpp"

#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>

#include <algorithm>
#include <cstring>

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
    // Transfer source where offered: readWindowPixels copies the presented image.
    info.imageUsage = VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT | (caps.supportedUsageFlags & VK_IMAGE_USAGE_TRANSFER_SRC_BIT);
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
    w.canCopy = (caps.supportedUsageFlags & VK_IMAGE_USAGE_TRANSFER_SRC_BIT) != 0;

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
    PS_TRY(createUiFramebuffers(w));
    w.needsRebuild = false;
    return core::Status::ok();
}

// Everything that depends on the swapchain, and the swapchain itself (not the surface).
void Renderer::Impl::destroySwapchain(Window& w) {
    destroyUiFramebuffers(w);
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
    if (ui.enabled && &windows[ui.window] == &w) destroyUi();  // the backends hold the GLFW window
    destroySwapchain(w);
    destroyBuffer(w.readback);
    for (VkSemaphore& s : w.acquired)
        if (s) vkDestroySemaphore(device, s, nullptr);
    if (w.surface) vkDestroySurfaceKHR(context->instance(), w.surface, nullptr);
    if (w.glfw) glfwDestroyWindow(w.glfw);
    w = Window{};
}

core::Status Renderer::Impl::attachWindow(Window& w) {
    core::Status st;
    if (VkResult r = glfwCreateWindowSurface(context->instance(), w.glfw, nullptr, &w.surface); r != VK_SUCCESS)
        st = detail::vkFailure("glfwCreateWindowSurface", r, __FILE__, __LINE__);
    for (uint32_t i = 0; st && i < options.framesInFlight; ++i) {
        VkSemaphoreCreateInfo semInfo{VK_STRUCTURE_TYPE_SEMAPHORE_CREATE_INFO};
        if (VkResult r = vkCreateSemaphore(device, &semInfo, nullptr, &w.acquired[i]); r != VK_SUCCESS)
            st = detail::vkFailure("vkCreateSemaphore", r, __FILE__, __LINE__);
    }
    if (st) st = buildSwapchain(w);
    return st;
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
    if (core::Status st = s.attachWindow(w); !st) {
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

core::Status Renderer::setWindowViewArea(WindowId window, const WindowRect& area) {
    Impl& s = *impl_;
    if (window.value == 0 || window.value > s.windows.size() || !s.windows[window.value - 1].alive)
        return core::Status::error("setWindowViewArea: invalid WindowId " + std::to_string(window.value));
    if (area.width > 0 && (area.x < 0 || area.y < 0 || area.height == 0))
        return core::Status::error("setWindowViewArea: the area must start inside the window and be non-empty");
    s.windows[window.value - 1].viewArea = area;
    return core::Status::ok();
}

core::Status Renderer::requestWindowReadback(WindowId window) {
    Impl& s = *impl_;
    if (window.value == 0 || window.value > s.windows.size() || !s.windows[window.value - 1].alive)
        return core::Status::error("requestWindowReadback: invalid WindowId " + std::to_string(window.value));
    Window& w = s.windows[window.value - 1];
    if (!w.canCopy) return core::Status::error("requestWindowReadback: the window's swapchain images cannot be copied");
    w.readbackRequested = true;
    return core::Status::ok();
}

core::Result<RgbaImage> Renderer::readWindowPixels(WindowId window) {
    Impl& s = *impl_;
    using R = core::Result<RgbaImage>;
    if (window.value == 0 || window.value > s.windows.size() || !s.windows[window.value - 1].alive)
        return R::failure("readWindowPixels: invalid WindowId " + std::to_string(window.value));
    Window& w = s.windows[window.value - 1];
    const uint64_t wanted = w.readbackSerial;
    if (wanted == 0) return R::failure("readWindowPixels: no window image was copied yet (requestWindowReadback first)");
    if (s.recording && wanted == s.serial) return R::failure("readWindowPixels: the readback's frame has not been ended");
    for (uint32_t i = 0; i < s.options.framesInFlight; ++i)
        if (s.frames[i].submittedSerial == wanted)
            if (core::Status st = s.waitForSlot(s.frames[i]); !st) return R(st);
    RgbaImage image;
    image.width = w.readbackExtent.width;
    image.height = w.readbackExtent.height;
    image.rgba.resize(size_t(image.width) * image.height * 4);
    std::memcpy(image.rgba.data(), w.readback.mapped, image.rgba.size());
    if (w.readbackFormat == VK_FORMAT_B8G8R8A8_SRGB || w.readbackFormat == VK_FORMAT_B8G8R8A8_UNORM)
        for (size_t p = 0; p < image.rgba.size(); p += 4) std::swap(image.rgba[p], image.rgba[p + 2]);
    return image;
}

core::Status Renderer::renderWindow(WindowId window, const ViewParams& view) {
    Impl& s = *impl_;
    PS_TRY(s.checkFrame("renderWindow"));
    if (window.value == 0 || window.value > s.windows.size() || !s.windows[window.value - 1].alive)
        return core::Status::error("renderWindow: invalid WindowId " + std::to_string(window.value));
    Window& w = s.windows[window.value - 1];
    const bool ui = s.ui.enabled && s.ui.window == window.value - 1;
    // A skipped window still closes its UI frame, so the next one starts clean.
    struct CloseUi {
        Renderer::Impl& s;
        bool open;
        ~CloseUi() {
            if (open) s.finishUiFrame(nullptr, 0);
        }
    } closeUi{s, ui && s.ui.frameOpen};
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
    VkRect2D area{{0, 0}, w.extent};
    if (w.viewArea.width > 0) {
        const uint32_t x = std::min(uint32_t(w.viewArea.x), w.extent.width - 1);
        const uint32_t y = std::min(uint32_t(w.viewArea.y), w.extent.height - 1);
        area = {{int32_t(x), int32_t(y)},
                {std::min(w.viewArea.width, w.extent.width - x), std::min(w.viewArea.height, w.extent.height - y)}};
    }
    const bool drawUi = closeUi.open && !w.uiFramebuffers.empty();
    const bool copy = w.readbackRequested && w.canCopy;
    VkCommandBuffer cmd = s.frames[s.frameSlot].cmd;
    s.recordView(w.images[imageIndex], 0, w.views[imageIndex], VK_IMAGE_LAYOUT_UNDEFINED,
                 drawUi || copy ? VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL : VK_IMAGE_LAYOUT_PRESENT_SRC_KHR, w.extent,
                 w.depth, w.msaa, s.pipelineSets[w.pipelines], view, &area);
    if (drawUi) {
        closeUi.open = false;
        s.finishUiFrame(&w, imageIndex);
    }
    if (copy) {
        const VkDeviceSize bytes = VkDeviceSize(w.extent.width) * w.extent.height * 4;
        if (w.readback.size < bytes) {  // first request or a bigger window: the test path may allocate
            s.destroyBuffer(w.readback);
            PS_TRY(s.createBuffer(bytes, VK_BUFFER_USAGE_TRANSFER_DST_BIT, true, w.readback));
        }
        imageBarrier(cmd, w.images[imageIndex], VK_IMAGE_ASPECT_COLOR_BIT, VK_PIPELINE_STAGE_2_COLOR_ATTACHMENT_OUTPUT_BIT,
                     VK_ACCESS_2_COLOR_ATTACHMENT_WRITE_BIT, VK_PIPELINE_STAGE_2_COPY_BIT, VK_ACCESS_2_TRANSFER_READ_BIT,
                     VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL);
        VkBufferImageCopy region{};
        region.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
        region.imageExtent = {w.extent.width, w.extent.height, 1};
        vkCmdCopyImageToBuffer(cmd, w.images[imageIndex], VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, w.readback.buffer, 1,
                               &region);
        imageBarrier(cmd, w.images[imageIndex], VK_IMAGE_ASPECT_COLOR_BIT, VK_PIPELINE_STAGE_2_COPY_BIT,
                     VK_ACCESS_2_TRANSFER_READ_BIT, VK_PIPELINE_STAGE_2_NONE, VK_ACCESS_2_NONE,
                     VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, VK_IMAGE_LAYOUT_PRESENT_SRC_KHR);
        copyToHostBarrier(cmd);
        w.readbackRequested = false;
        w.readbackSerial = s.serial;
        w.readbackExtent = w.extent;
        w.readbackFormat = w.format;
    } else if (drawUi) {
        imageBarrier(cmd, w.images[imageIndex], VK_IMAGE_ASPECT_COLOR_BIT, VK_PIPELINE_STAGE_2_COLOR_ATTACHMENT_OUTPUT_BIT,
                     VK_ACCESS_2_COLOR_ATTACHMENT_WRITE_BIT, VK_PIPELINE_STAGE_2_NONE, VK_ACCESS_2_NONE,
                     VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL, VK_IMAGE_LAYOUT_PRESENT_SRC_KHR);
    }
    s.presentWindows[s.presentCount] = window.value - 1;
    s.presentImages[s.presentCount] = imageIndex;
    ++s.presentCount;
    return core::Status::ok();
}

}  // namespace posesynth::render
