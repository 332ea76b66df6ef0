// render::Renderer's headset panel (issue 19): the study runner's instructions and questionnaire
// items on a quad in the scene. The content is drawn on the CPU (headset_panel_raster.cpp, Dear
// ImGui's font atlas) only when it changes, copied into a texture in the next recorded view, and
// drawn in every view as one textured quad, depth-tested against the scene.
#include "headset_panel_layout.hpp"
#include "renderer_impl.hpp"

#include <glm/geometric.hpp>

#include <cmath>
#include <cstring>
#include <exception>

namespace posesynth::render {

namespace {

using panel_layout::kTexels;
constexpr VkDeviceSize kPanelBytes = VkDeviceSize(kTexels) * kTexels * 4;

// What the drawing depends on (not the placement, not the pointer). A NaN value draws as "not set"
// (no marker), like any other NaN value: not a change.
bool sameDrawing(const HeadsetPanel& a, const HeadsetPanel& b) {
    const bool sameValue = a.value == b.value || (std::isnan(a.value) && std::isnan(b.value));
    return a.kind == b.kind && panel_layout::texelExtent(a.sizeMetres) == panel_layout::texelExtent(b.sizeMetres) &&
           a.highlighted == b.highlighted && sameValue && a.title == b.title && a.body == b.body &&
           a.footer == b.footer && a.options == b.options;
}

// One barrier over mip levels [level, level + count) of the panel image.
void mipBarrier(VkCommandBuffer cmd, VkImage image, uint32_t level, uint32_t count, VkPipelineStageFlags2 srcStage,
                VkAccessFlags2 srcAccess, VkPipelineStageFlags2 dstStage, VkAccessFlags2 dstAccess,
                VkImageLayout oldLayout, VkImageLayout newLayout) {
    imageBarrier(cmd, image, VkImageSubresourceRange{VK_IMAGE_ASPECT_COLOR_BIT, level, count, 0, 1}, srcStage,
                 srcAccess, dstStage, dstAccess, oldLayout, newLayout);
}

}  // namespace

// The texture with a full mip chain when the format can be blitted with linear filtering (the
// panel is usually seen smaller than its texels: minified text stays legible instead of
// aliasing), else one level; and its trilinear sampler.
core::Status Renderer::Impl::createPanelImage() {
    const VkFormat format = VK_FORMAT_R8G8B8A8_SRGB;
    VkFormatProperties props{};
    vkGetPhysicalDeviceFormatProperties(context->physicalDevice(), format, &props);
    const VkFormatFeatureFlags needed = VK_FORMAT_FEATURE_BLIT_SRC_BIT | VK_FORMAT_FEATURE_BLIT_DST_BIT |
                                        VK_FORMAT_FEATURE_SAMPLED_IMAGE_FILTER_LINEAR_BIT;
    panel.mipLevels = (props.optimalTilingFeatures & needed) == needed ? 11u : 1u;  // 1024 .. 1
    static_assert(kTexels == 1024);
    VkImageCreateInfo info{VK_STRUCTURE_TYPE_IMAGE_CREATE_INFO};
    info.imageType = VK_IMAGE_TYPE_2D;
    info.format = format;
    info.extent = {kTexels, kTexels, 1};
    info.mipLevels = panel.mipLevels;
    info.arrayLayers = 1;
    info.samples = VK_SAMPLE_COUNT_1_BIT;
    info.tiling = VK_IMAGE_TILING_OPTIMAL;
    info.usage = VK_IMAGE_USAGE_SAMPLED_BIT | VK_IMAGE_USAGE_TRANSFER_DST_BIT | VK_IMAGE_USAGE_TRANSFER_SRC_BIT;
    info.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
    info.initialLayout = VK_IMAGE_LAYOUT_UNDEFINED;
    PS_VK_CHECK(vkCreateImage(device, &info, nullptr, &panel.image.image));
    VkMemoryRequirements req{};
    vkGetImageMemoryRequirements(device, panel.image.image, &req);
    const uint32_t type = context->findMemoryType(req.memoryTypeBits, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT);
    if (type == UINT32_MAX) return core::Status::error("no device-local memory type for the panel texture");
    VkMemoryAllocateInfo alloc{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
    alloc.allocationSize = req.size;
    alloc.memoryTypeIndex = type;
    PS_VK_CHECK(vkAllocateMemory(device, &alloc, nullptr, &panel.image.memory));
    PS_VK_CHECK(vkBindImageMemory(device, panel.image.image, panel.image.memory, 0));
    VkImageViewCreateInfo view{VK_STRUCTURE_TYPE_IMAGE_VIEW_CREATE_INFO};
    view.image = panel.image.image;
    view.viewType = VK_IMAGE_VIEW_TYPE_2D;
    view.format = format;
    view.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, panel.mipLevels, 0, 1};
    PS_VK_CHECK(vkCreateImageView(device, &view, nullptr, &panel.image.view));
    VkSamplerCreateInfo samplerInfo{VK_STRUCTURE_TYPE_SAMPLER_CREATE_INFO};
    samplerInfo.magFilter = VK_FILTER_LINEAR;
    samplerInfo.minFilter = VK_FILTER_LINEAR;
    samplerInfo.mipmapMode = VK_SAMPLER_MIPMAP_MODE_LINEAR;
    samplerInfo.addressModeU = VK_SAMPLER_ADDRESS_MODE_CLAMP_TO_EDGE;
    samplerInfo.addressModeV = VK_SAMPLER_ADDRESS_MODE_CLAMP_TO_EDGE;
    samplerInfo.addressModeW = VK_SAMPLER_ADDRESS_MODE_CLAMP_TO_EDGE;
    samplerInfo.maxLod = float(panel.mipLevels - 1);
    PS_VK_CHECK(vkCreateSampler(device, &samplerInfo, nullptr, &panel.sampler));
    return core::Status::ok();
}

core::Status Renderer::Impl::createPanelResources() {
    if (panel.gpuReady) return core::Status::ok();
    if (!panel.raster) panel.raster = std::make_unique<PanelRaster>();
    if (!panel.raster->ok()) return core::Status::error("headset panel: Dear ImGui's font atlas could not be built");
    panel.pixels.resize(size_t(kPanelBytes));
    core::Status st = [&]() -> core::Status {
        PS_TRY(createPanelImage());
        for (uint32_t i = 0; i < options.framesInFlight; ++i)
            PS_TRY(createBuffer(kPanelBytes, VK_BUFFER_USAGE_TRANSFER_SRC_BIT, true, panel.staging[i]));
        const VkDescriptorPoolSize size{VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, 1};
        VkDescriptorPoolCreateInfo poolInfo{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
        poolInfo.maxSets = 1;
        poolInfo.poolSizeCount = 1;
        poolInfo.pPoolSizes = &size;
        PS_VK_CHECK(vkCreateDescriptorPool(device, &poolInfo, nullptr, &panel.pool));
        VkDescriptorSetAllocateInfo alloc{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
        alloc.descriptorPool = panel.pool;
        alloc.descriptorSetCount = 1;
        alloc.pSetLayouts = &materialSetLayout;
        PS_VK_CHECK(vkAllocateDescriptorSets(device, &alloc, &panel.set));
        const VkDescriptorImageInfo imageInfo{panel.sampler, panel.image.view,
                                              VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL};
        VkWriteDescriptorSet write{VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET};
        write.dstSet = panel.set;
        write.descriptorCount = 1;
        write.descriptorType = VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER;
        write.pImageInfo = &imageInfo;
        vkUpdateDescriptorSets(device, 1, &write, 0, nullptr);
        return core::Status::ok();
    }();
    if (!st) {
        destroyPanelResources();
        return core::Status::error("headset panel: " + st.message());
    }
    panel.gpuReady = true;
    panel.imageWritten = false;
    panel.uploadPending = panel.drawn;
    return core::Status::ok();
}

void Renderer::Impl::destroyPanelResources() {
    destroyImage(panel.image);
    if (panel.sampler) vkDestroySampler(device, panel.sampler, nullptr);
    panel.sampler = VK_NULL_HANDLE;
    for (Buffer& b : panel.staging) destroyBuffer(b);
    if (panel.pool) vkDestroyDescriptorPool(device, panel.pool, nullptr);
    panel.pool = VK_NULL_HANDLE;
    panel.set = VK_NULL_HANDLE;
    panel.gpuReady = false;
    panel.imageWritten = false;
}

core::Status Renderer::Impl::adoptPanel(PanelState& old) {
    panel.raster = std::move(old.raster);
    panel.pixels = std::move(old.pixels);
    panel.content = old.content;
    panel.drawn = old.drawn && !panel.pixels.empty();
    panel.redraws = old.redraws;
    panel.visible = old.visible;
    panel.center = old.center;
    panel.halfU = old.halfU;
    panel.halfV = old.halfV;
    panel.normal = old.normal;
    panel.texelExtent = old.texelExtent;
    panel.pointerUv = old.pointerUv;
    if (!old.gpuReady) return core::Status::ok();
    return createPanelResources();  // the drawing is copied again at the next view
}

void Renderer::Impl::recordPanelUpload(VkCommandBuffer cmd) {
    if (!panel.uploadPending || !panel.gpuReady) return;
    // Level 0: the used rows and one more (what linear filtering reads at the bottom edge), the
    // whole level the first time so that nothing is left undefined; then each level blitted from
    // the one above it.
    const uint32_t rows =
        panel.imageWritten ? std::min(kTexels, panel_layout::texelExtent(panel.content.sizeMetres).y + 1) : kTexels;
    const Buffer& staging = panel.staging[frameSlot];
    std::memcpy(staging.mapped, panel.pixels.data(), size_t(rows) * kTexels * 4);
    const VkImage image = panel.image.image;
    const uint32_t levels = panel.mipLevels;
    mipBarrier(cmd, image, 0, levels,
               panel.imageWritten ? VK_PIPELINE_STAGE_2_FRAGMENT_SHADER_BIT : VK_PIPELINE_STAGE_2_NONE,
               panel.imageWritten ? VK_ACCESS_2_SHADER_SAMPLED_READ_BIT : VK_ACCESS_2_NONE,
               VK_PIPELINE_STAGE_2_COPY_BIT | VK_PIPELINE_STAGE_2_BLIT_BIT, VK_ACCESS_2_TRANSFER_WRITE_BIT,
               panel.imageWritten ? VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL : VK_IMAGE_LAYOUT_UNDEFINED,
               VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL);
    VkBufferImageCopy region{};
    region.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
    region.imageExtent = {kTexels, rows, 1};
    vkCmdCopyBufferToImage(cmd, staging.buffer, image, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, 1, &region);
    uint32_t levelRows = rows;
    for (uint32_t level = 1; level < levels; ++level) {
        mipBarrier(cmd, image, level - 1, 1, VK_PIPELINE_STAGE_2_COPY_BIT | VK_PIPELINE_STAGE_2_BLIT_BIT,
                   VK_ACCESS_2_TRANSFER_WRITE_BIT, VK_PIPELINE_STAGE_2_BLIT_BIT, VK_ACCESS_2_TRANSFER_READ_BIT,
                   VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL);
        // The rows in use (and one more) of each level; the whole level the first time.
        const int32_t src = int32_t(kTexels >> (level - 1)), dst = int32_t(kTexels >> level);
        const int32_t dstRows = std::min(dst, int32_t((levelRows + 1) / 2 + 1));  // 2 * dstRows <= src
        levelRows = uint32_t(dstRows);
        VkImageBlit blit{};
        blit.srcSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, level - 1, 0, 1};
        blit.srcOffsets[1] = {src, 2 * dstRows, 1};
        blit.dstSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, level, 0, 1};
        blit.dstOffsets[1] = {dst, dstRows, 1};
        vkCmdBlitImage(cmd, image, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, image, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, 1,
                       &blit, VK_FILTER_LINEAR);
    }
    if (levels > 1)
        mipBarrier(cmd, image, 0, levels - 1, VK_PIPELINE_STAGE_2_BLIT_BIT, VK_ACCESS_2_TRANSFER_READ_BIT,
                   VK_PIPELINE_STAGE_2_FRAGMENT_SHADER_BIT, VK_ACCESS_2_SHADER_SAMPLED_READ_BIT,
                   VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL);
    mipBarrier(cmd, image, levels - 1, 1, VK_PIPELINE_STAGE_2_COPY_BIT | VK_PIPELINE_STAGE_2_BLIT_BIT,
               VK_ACCESS_2_TRANSFER_WRITE_BIT, VK_PIPELINE_STAGE_2_FRAGMENT_SHADER_BIT,
               VK_ACCESS_2_SHADER_SAMPLED_READ_BIT, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL,
               VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL);
    panel.imageWritten = true;
    panel.uploadPending = false;
}

void Renderer::Impl::recordPanel(VkCommandBuffer cmd, const PipelineSet& pipelines, const glm::mat4& viewProj) {
    if (!panel.visible || !panel.imageWritten) return;
    if (glm::dot(currentEye - panel.center, panel.normal) <= 0.0f) return;  // one-sided, seen from its front
    const PanelPush push{viewProj, glm::vec4(panel.center, 1.0f), glm::vec4(panel.halfU, 0.0f),
                         glm::vec4(panel.halfV, 0.0f), glm::vec4(panel.texelExtent, panel.pointerUv)};
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pipelines.panel);
    vkCmdSetCullMode(cmd, VK_CULL_MODE_NONE);
    vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pipelineLayout, 1, 1, &panel.set, 0, nullptr);
    vkCmdPushConstants(cmd, pipelineLayout, VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT, 0,
                       sizeof(PanelPush), &push);
    vkCmdDraw(cmd, 4, 1, 0, 0);
}

core::Status Renderer::setHeadsetPanel(const HeadsetPanel& p) {
    PanelState& ps = impl_->panel;
    const bool placeable = p.sizeMetres.x > 0.0f && p.sizeMetres.y > 0.0f && std::isfinite(p.sizeMetres.x) &&
                           std::isfinite(p.sizeMetres.y);
    if (!p.visible || !placeable) {
        ps.visible = false;  // nothing drawn, nothing made
        return core::Status::ok();
    }
    if (!ps.gpuReady) {
        core::Status st;
        try {
            st = impl_->createPanelResources();  // the font atlas and the 4 MiB drawing allocate
        } catch (const std::exception& e) {
            impl_->destroyPanelResources();
            st = core::Status::error(std::string("headset panel: ") + e.what());
        }
        if (!st) {
            ps.visible = false;
            return st;
        }
    }
    if (!ps.drawn || !sameDrawing(ps.content, p)) {
        try {
            ps.content = p;  // strings reuse their capacity where they can
            ps.raster->draw(ps.content, ps.pixels.data());
        } catch (const std::exception& e) {
            ps.visible = false;
            ps.drawn = false;
            return core::Status::error(std::string("headset panel: ") + e.what());
        }
        ps.drawn = true;
        ++ps.redraws;
        ps.uploadPending = true;
    }
    const glm::quat q = glm::normalize(p.orientation);
    const glm::vec3 right = q * glm::vec3(1.0f, 0.0f, 0.0f), up = q * glm::vec3(0.0f, 1.0f, 0.0f);
    ps.center = p.center;
    ps.normal = q * glm::vec3(0.0f, 0.0f, 1.0f);
    ps.halfU = right * (0.5f * p.sizeMetres.x);
    ps.halfV = up * (0.5f * p.sizeMetres.y);
    ps.texelExtent = glm::vec2(panel_layout::texelExtent(p.sizeMetres)) / float(kTexels);
    ps.pointerUv = glm::vec2(-1.0f);
    if (p.pointerHit) {
        const glm::vec3 local = *p.pointerHit - p.center;
        const glm::vec2 uv(0.5f + glm::dot(local, right) / p.sizeMetres.x, 0.5f - glm::dot(local, up) / p.sizeMetres.y);
        if (uv.x >= 0.0f && uv.x <= 1.0f && uv.y >= 0.0f && uv.y <= 1.0f) ps.pointerUv = uv;
    }
    ps.visible = true;
    return core::Status::ok();
}

uint64_t Renderer::headsetPanelRedraws() const {
    return impl_->panel.redraws;
}

}  // namespace posesynth::render
