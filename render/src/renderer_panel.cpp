// render::Renderer's headset panel (issue 19): the study runner's instructions and questionnaire
// items on a quad in the scene. The content is drawn on the CPU (headset_panel_raster.cpp, Dear
// ImGui's font atlas) only when it changes, copied into a texture in the next recorded view, and
// drawn in every view as one textured quad, depth-tested against the scene.
#include "headset_panel_layout.hpp"
#include "renderer_impl.hpp"

#include <glm/geometric.hpp>

#include <cstring>
#include <exception>

namespace posesynth::render {

namespace {

using panel_layout::kTexels;
constexpr VkDeviceSize kPanelBytes = VkDeviceSize(kTexels) * kTexels * 4;

// What the drawing depends on (not the placement, not the pointer).
bool sameDrawing(const HeadsetPanel& a, const HeadsetPanel& b) {
    return a.kind == b.kind && panel_layout::texelExtent(a.sizeMetres) == panel_layout::texelExtent(b.sizeMetres) &&
           a.highlighted == b.highlighted && a.value == b.value && a.title == b.title && a.body == b.body &&
           a.footer == b.footer && a.options == b.options;
}

}  // namespace

core::Status Renderer::Impl::createPanelResources() {
    if (panel.gpuReady) return core::Status::ok();
    if (!panel.raster) panel.raster = std::make_unique<PanelRaster>();
    if (!panel.raster->ok()) return core::Status::error("headset panel: Dear ImGui's font atlas could not be built");
    panel.pixels.resize(size_t(kPanelBytes));
    core::Status st = [&]() -> core::Status {
        PS_TRY(createImage(VK_FORMAT_R8G8B8A8_SRGB, {kTexels, kTexels},
                           VK_IMAGE_USAGE_SAMPLED_BIT | VK_IMAGE_USAGE_TRANSFER_DST_BIT, VK_IMAGE_ASPECT_COLOR_BIT,
                           panel.image));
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
        const VkDescriptorImageInfo imageInfo{sampler, panel.image.view, VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL};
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
    // The used rows and one more (what linear filtering reads at the bottom edge); the whole image
    // the first time, so that nothing is left undefined.
    const uint32_t rows =
        panel.imageWritten ? std::min(kTexels, panel_layout::texelExtent(panel.content.sizeMetres).y + 1) : kTexels;
    const Buffer& staging = panel.staging[frameSlot];
    std::memcpy(staging.mapped, panel.pixels.data(), size_t(rows) * kTexels * 4);
    imageBarrier(cmd, panel.image.image, VK_IMAGE_ASPECT_COLOR_BIT,
                 panel.imageWritten ? VK_PIPELINE_STAGE_2_FRAGMENT_SHADER_BIT : VK_PIPELINE_STAGE_2_NONE,
                 panel.imageWritten ? VK_ACCESS_2_SHADER_SAMPLED_READ_BIT : VK_ACCESS_2_NONE,
                 VK_PIPELINE_STAGE_2_COPY_BIT, VK_ACCESS_2_TRANSFER_WRITE_BIT,
                 panel.imageWritten ? VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL : VK_IMAGE_LAYOUT_UNDEFINED,
                 VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL);
    VkBufferImageCopy region{};
    region.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
    region.imageExtent = {kTexels, rows, 1};
    vkCmdCopyBufferToImage(cmd, staging.buffer, panel.image.image, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, 1, &region);
    imageBarrier(cmd, panel.image.image, VK_IMAGE_ASPECT_COLOR_BIT, VK_PIPELINE_STAGE_2_COPY_BIT,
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
    if (!p.visible || !(p.sizeMetres.x > 0.0f) || !(p.sizeMetres.y > 0.0f)) {
        ps.visible = false;  // nothing drawn, nothing made
        return core::Status::ok();
    }
    if (!ps.gpuReady) {
        if (core::Status st = impl_->createPanelResources(); !st) {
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
