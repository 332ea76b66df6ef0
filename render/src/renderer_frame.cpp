// render::Renderer, one frame: beginFrame (the slot's fence and timestamps), the views recorded into
// one command buffer (scene, mirror), readbacks, endFrame's submit and presents.
#include "renderer_impl.hpp"

#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>

namespace posesynth::render {

// ---------------------------------------------------------------------------------------------
// Frames

// A frame that takes longer than this on the GPU is treated as a lost device.
constexpr uint64_t kFenceTimeoutNs = 10'000'000'000ull;

core::Status Renderer::Impl::waitForSlot(Frame& f) {
    if (!f.pending) return core::Status::ok();
    const VkResult r = vkWaitForFences(device, 1, &f.fence, VK_TRUE, kFenceTimeoutNs);
    if (r == VK_TIMEOUT)
        return core::Status::error("vkWaitForFences: frame " + std::to_string(f.submittedSerial) +
                                   " did not finish on the GPU within 10 s (device hung or lost?)");
    PS_VK_CHECK(r);
    f.pending = false;
    return core::Status::ok();
}

core::Status Renderer::Impl::checkFrame(const char* call) const {
    if (!recording) return notInFrame(call);
    return core::Status::ok();
}

core::Status Renderer::waitForPreviousFrame() {
    Impl& s = *impl_;
    if (s.recording) return core::Status::error("waitForPreviousFrame inside a frame");
    if (s.serial == 0) return core::Status::ok();
    return s.waitForSlot(s.frames[(s.serial - 1) % s.options.framesInFlight]);
}

core::Status Renderer::beginFrame() {
    Impl& s = *impl_;
    if (s.recording) return core::Status::error("beginFrame: the previous frame was not ended (call endFrame)");
    s.frameStart = Clock::now();
    s.frameSlot = static_cast<uint32_t>(s.serial % s.options.framesInFlight);
    Frame& f = s.frames[s.frameSlot];
    PS_TRY(s.waitForSlot(f));
    s.stats.gpuFresh = false;
    if (f.timestampsPending) {
        // lavapipe (Mesa 22.3) may report the fence before the work is done; the query results
        // then block until it is, so this wait is part of the GPU wait too.
        uint64_t ticks[2] = {0, 0};
        if (vkGetQueryPoolResults(s.device, f.timestamps, 0, 2, sizeof(ticks), ticks, sizeof(uint64_t),
                                  VK_QUERY_RESULT_64_BIT | VK_QUERY_RESULT_WAIT_BIT) == VK_SUCCESS) {
            s.stats.gpuMs = double(ticks[1] - ticks[0]) * s.timestampPeriodNs * 1e-6;
            s.stats.gpuFresh = true;
        }
        f.timestampsPending = false;
    }
    s.pendingFenceWaitMs = msSince(s.frameStart);
    s.stats.fenceWaitMs = s.pendingFenceWaitMs;  // readable right after beginFrame
    PS_VK_CHECK(vkResetCommandBuffer(f.cmd, 0));
    VkCommandBufferBeginInfo begin{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
    begin.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
    PS_VK_CHECK(vkBeginCommandBuffer(f.cmd, &begin));
    if (f.timestamps) {
        vkCmdResetQueryPool(f.cmd, f.timestamps, 0, 2);
        vkCmdWriteTimestamp2(f.cmd, VK_PIPELINE_STAGE_2_TOP_OF_PIPE_BIT, f.timestamps, 0);
    }
    ++s.serial;
    s.presentCount = 0;
    s.recording = true;
    return core::Status::ok();
}

void Renderer::Impl::recordScene(VkCommandBuffer cmd, const PipelineSet& pipelines, const glm::mat4& viewProj,
                                 const glm::vec4& clipPlane, bool reflected) {
    const ViewPush viewPush{viewProj, clipPlane};
    vkCmdSetFrontFace(cmd, reflected ? VK_FRONT_FACE_CLOCKWISE : VK_FRONT_FACE_COUNTER_CLOCKWISE);

    // Avatars first: they cover little of the view and the floor behind them fails the depth test.
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pipelines.avatar);
    vkCmdSetCullMode(cmd, options.cullBackFaces ? VK_CULL_MODE_BACK_BIT : VK_CULL_MODE_NONE);
    vkCmdPushConstants(cmd, pipelineLayout, VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT, 0,
                       sizeof(ViewPush), &viewPush);
    drawInstances(cmd, false);

    if (scene.floorGrid) {
        vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pipelines.floor);
        vkCmdSetCullMode(cmd, VK_CULL_MODE_NONE);
        vkCmdPushConstants(cmd, pipelineLayout, VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT, 0,
                           sizeof(ViewPush), &viewPush);
        vkCmdDraw(cmd, 6, 1, 0, 0);
    }
    // The participant's panel: opaque, after the opaque scene (not in the mirror's reflection).
    if (!reflected && panel.visible) recordPanel(cmd, pipelines, viewProj);

    // Translucent avatars (ghosts) last, blended over everything opaque, without writing depth
    // so that they do not hide one another. Both passes enter and leave with depth writes on.
    bool anyTranslucent = false;
    for (const GpuInstance& inst : instances)
        anyTranslucent |= inst.visible && (inst.viewMask & currentViewMask) && inst.tint.a > 0.0f && inst.tint.a < 1.0f;
    if (anyTranslucent) {
        vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pipelines.avatarBlend);
        vkCmdSetCullMode(cmd, options.cullBackFaces ? VK_CULL_MODE_BACK_BIT : VK_CULL_MODE_NONE);
        vkCmdSetDepthWriteEnable(cmd, VK_FALSE);
        vkCmdPushConstants(cmd, pipelineLayout, VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT, 0,
                           sizeof(ViewPush), &viewPush);
        drawInstances(cmd, true);
        vkCmdSetDepthWriteEnable(cmd, VK_TRUE);
    }
}

void Renderer::Impl::drawInstances(VkCommandBuffer cmd, bool translucent) {
    uint32_t boundModel = UINT32_MAX;
    for (const GpuInstance& inst : instances) {
        if (!inst.visible || inst.tint.a <= 0.0f || !(inst.viewMask & currentViewMask)) continue;
        if ((inst.tint.a < 1.0f) != translucent) continue;
        const GpuModel& model = models[inst.model];
        if (inst.model != boundModel) {
            const VkDeviceSize offset = 0;
            vkCmdBindVertexBuffers(cmd, 0, 1, &model.vertices.buffer, &offset);
            vkCmdBindIndexBuffer(cmd, model.indices.buffer, 0, VK_INDEX_TYPE_UINT32);
            boundModel = inst.model;
        }
        uint32_t boundMaterial = UINT32_MAX;
        for (const GpuModel::Draw& draw : model.draws) {
            if (draw.material != boundMaterial) {
                vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pipelineLayout, 1, 1,
                                        &model.materials[draw.material].set, 0, nullptr);
                boundMaterial = draw.material;
            }
            const DrawPush push{model.materials[draw.material].baseColor * inst.tint, inst.paletteOffset, 0u};
            vkCmdPushConstants(cmd, pipelineLayout, VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT,
                               sizeof(ViewPush), sizeof(DrawPush), &push);
            vkCmdDrawIndexed(cmd, draw.indexCount, 1, draw.firstIndex, draw.vertexOffset, 0);
        }
    }
}

// The colour image (and the multisampled one) and the shared depth buffer made attachments and
// cleared: dynamic rendering begun.
void Renderer::Impl::beginViewRendering(VkCommandBuffer cmd, VkImage colorImage, uint32_t colorLayer, VkImageView colorView,
                                        VkImageLayout colorLayout, VkExtent2D extent, const Image& depth,
                                        const Image& msaa) {
    imageBarrier(cmd, colorImage, VK_IMAGE_ASPECT_COLOR_BIT, VK_PIPELINE_STAGE_2_COLOR_ATTACHMENT_OUTPUT_BIT,
                 VK_ACCESS_2_COLOR_ATTACHMENT_WRITE_BIT, VK_PIPELINE_STAGE_2_COLOR_ATTACHMENT_OUTPUT_BIT,
                 VK_ACCESS_2_COLOR_ATTACHMENT_WRITE_BIT | VK_ACCESS_2_COLOR_ATTACHMENT_READ_BIT, colorLayout,
                 VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL, colorLayer);
    // The depth buffer is shared by every view of a target: wait for the previous view's tests.
    imageBarrier(cmd, depth.image, VK_IMAGE_ASPECT_DEPTH_BIT | VK_IMAGE_ASPECT_STENCIL_BIT,
                 VK_PIPELINE_STAGE_2_EARLY_FRAGMENT_TESTS_BIT | VK_PIPELINE_STAGE_2_LATE_FRAGMENT_TESTS_BIT,
                 VK_ACCESS_2_DEPTH_STENCIL_ATTACHMENT_WRITE_BIT,
                 VK_PIPELINE_STAGE_2_EARLY_FRAGMENT_TESTS_BIT | VK_PIPELINE_STAGE_2_LATE_FRAGMENT_TESTS_BIT,
                 VK_ACCESS_2_DEPTH_STENCIL_ATTACHMENT_WRITE_BIT | VK_ACCESS_2_DEPTH_STENCIL_ATTACHMENT_READ_BIT,
                 VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_DEPTH_STENCIL_ATTACHMENT_OPTIMAL);

    VkRenderingAttachmentInfo color{VK_STRUCTURE_TYPE_RENDERING_ATTACHMENT_INFO};
    color.imageView = colorView;
    color.imageLayout = VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL;
    color.loadOp = VK_ATTACHMENT_LOAD_OP_CLEAR;
    color.storeOp = VK_ATTACHMENT_STORE_OP_STORE;
    if (samples != VK_SAMPLE_COUNT_1_BIT) {
        // Draw into the multisampled image (shared by the target's views, like depth) and resolve
        // into the target image at the end of the rendering.
        imageBarrier(cmd, msaa.image, VK_IMAGE_ASPECT_COLOR_BIT, VK_PIPELINE_STAGE_2_COLOR_ATTACHMENT_OUTPUT_BIT,
                     VK_ACCESS_2_COLOR_ATTACHMENT_WRITE_BIT, VK_PIPELINE_STAGE_2_COLOR_ATTACHMENT_OUTPUT_BIT,
                     VK_ACCESS_2_COLOR_ATTACHMENT_WRITE_BIT | VK_ACCESS_2_COLOR_ATTACHMENT_READ_BIT,
                     VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL);
        color.imageView = msaa.view;
        color.storeOp = VK_ATTACHMENT_STORE_OP_DONT_CARE;
        color.resolveMode = VK_RESOLVE_MODE_AVERAGE_BIT;
        color.resolveImageView = colorView;
        color.resolveImageLayout = VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL;
    }
    color.clearValue.color = {{scene.clearColor.r, scene.clearColor.g, scene.clearColor.b, scene.clearColor.a}};
    VkRenderingAttachmentInfo depthStencil{VK_STRUCTURE_TYPE_RENDERING_ATTACHMENT_INFO};
    depthStencil.imageView = depth.view;
    depthStencil.imageLayout = VK_IMAGE_LAYOUT_DEPTH_STENCIL_ATTACHMENT_OPTIMAL;
    depthStencil.loadOp = VK_ATTACHMENT_LOAD_OP_CLEAR;
    depthStencil.storeOp = VK_ATTACHMENT_STORE_OP_DONT_CARE;
    depthStencil.clearValue.depthStencil = {1.0f, 0};
    VkRenderingInfo rendering{VK_STRUCTURE_TYPE_RENDERING_INFO};
    rendering.renderArea = {{0, 0}, extent};
    rendering.layerCount = 1;
    rendering.colorAttachmentCount = 1;
    rendering.pColorAttachments = &color;
    rendering.pDepthAttachment = &depthStencil;
    rendering.pStencilAttachment = &depthStencil;
    vkCmdBeginRendering(cmd, &rendering);
}

// Viewport and scissor (the view's area), the frame's descriptor set and the default dynamic state.
void Renderer::Impl::setViewState(VkCommandBuffer cmd, const VkRect2D& scissor) {
    const VkViewport viewport{float(scissor.offset.x), float(scissor.offset.y), float(scissor.extent.width),
                              float(scissor.extent.height), 0.0f, 1.0f};
    vkCmdSetViewport(cmd, 0, 1, &viewport);
    vkCmdSetScissor(cmd, 0, 1, &scissor);
    vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pipelineLayout, 0, 1, &frames[frameSlot].set, 0,
                            nullptr);
    vkCmdSetDepthTestEnable(cmd, VK_TRUE);
    vkCmdSetDepthWriteEnable(cmd, VK_TRUE);
    vkCmdSetDepthCompareOp(cmd, VK_COMPARE_OP_LESS);
    vkCmdSetStencilTestEnable(cmd, VK_FALSE);
    vkCmdSetStencilCompareMask(cmd, VK_STENCIL_FACE_FRONT_AND_BACK, 0xff);
    vkCmdSetStencilWriteMask(cmd, VK_STENCIL_FACE_FRONT_AND_BACK, 0xff);
    vkCmdSetStencilReference(cmd, VK_STENCIL_FACE_FRONT_AND_BACK, 1);
    vkCmdSetStencilOp(cmd, VK_STENCIL_FACE_FRONT_AND_BACK, VK_STENCIL_OP_KEEP, VK_STENCIL_OP_KEEP, VK_STENCIL_OP_KEEP,
                      VK_COMPARE_OP_ALWAYS);

}

void Renderer::Impl::recordMirror(VkCommandBuffer cmd, const PipelineSet& pipelines, const ViewParams& view,
                                  const glm::mat4& viewProj, const VkRect2D& scissor) {
    // Mirror: (1) mark the visible mirror rectangle in the stencil; (2) draw the scene reflected
    // about the mirror plane (winding flipped, clipped to the front side of the plane) where the
    // stencil is set; (3) blend the surface tint there and reset depth to the mirror plane, so
    // (4) the real scene is depth-tested against the mirror surface, not against reflections.
    const MirrorPlane& m = mirror;
    const float normalLength = glm::length(m.normal);
    bool mirrorOn = m.enabled && normalLength > 1e-6f && m.halfSize.x > 0.0f && m.halfSize.y > 0.0f;
    glm::vec3 n(0.0f), u(0.0f), v(0.0f);
    if (mirrorOn) {
        n = m.normal / normalLength;
        v = m.up - glm::dot(m.up, n) * n;
        mirrorOn = glm::length(v) > 1e-6f && glm::dot(view.eye - m.center, n) > 0.0f;  // one-sided
    }
    if (mirrorOn) {
        v = glm::normalize(v);
        u = glm::cross(v, n);
        MirrorPush mp{viewProj, glm::vec4(m.center, 1.0f), glm::vec4(u * m.halfSize.x, 0.0f),
                      glm::vec4(v * m.halfSize.y, 0.0f), m.surfaceTint};
        // Scissor the mirror passes to the mirror's screen rectangle (when all corners are in front
        // of the eye; otherwise the whole view): the reflected scene is rasterised only there.
        VkRect2D mirrorRect = scissor;
        bool allInFront = true;
        const glm::vec2 origin(float(scissor.offset.x), float(scissor.offset.y));
        const glm::vec2 size(float(scissor.extent.width), float(scissor.extent.height));
        glm::vec2 lo = origin + size, hi = origin;
        for (int corner = 0; corner < 4; ++corner) {
            const glm::vec3 p = m.center + ((corner & 1) ? 1.0f : -1.0f) * glm::vec3(mp.halfU) +
                                ((corner & 2) ? 1.0f : -1.0f) * glm::vec3(mp.halfV);
            const glm::vec4 clip = viewProj * glm::vec4(p, 1.0f);
            if (clip.w <= 1e-4f) {
                allInFront = false;
                break;
            }
            const glm::vec2 px = origin + glm::vec2(clip.x / clip.w * 0.5f + 0.5f, clip.y / clip.w * 0.5f + 0.5f) * size;
            lo = glm::min(lo, px);
            hi = glm::max(hi, px);
        }
        if (allInFront) {
            const int32_t left = scissor.offset.x, top = scissor.offset.y;
            const int32_t right = left + int32_t(scissor.extent.width), bottom = top + int32_t(scissor.extent.height);
            const int32_t x0 = std::clamp(int32_t(std::floor(lo.x)), left, right);
            const int32_t y0 = std::clamp(int32_t(std::floor(lo.y)), top, bottom);
            const int32_t x1 = std::clamp(int32_t(std::ceil(hi.x)), left, right);
            const int32_t y1 = std::clamp(int32_t(std::ceil(hi.y)), top, bottom);
            mirrorRect = {{x0, y0}, {uint32_t(std::max(0, x1 - x0)), uint32_t(std::max(0, y1 - y0))}};
        }
        mirrorOn = mirrorRect.extent.width > 0 && mirrorRect.extent.height > 0;
        vkCmdSetScissor(cmd, 0, 1, &mirrorRect);
    }
    if (mirrorOn) {
        MirrorPush mp{viewProj, glm::vec4(m.center, 1.0f), glm::vec4(u * m.halfSize.x, 0.0f),
                      glm::vec4(v * m.halfSize.y, 0.0f), m.surfaceTint};
        vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pipelines.mirrorMark);
        vkCmdSetCullMode(cmd, VK_CULL_MODE_NONE);
        vkCmdSetDepthWriteEnable(cmd, VK_FALSE);
        vkCmdSetStencilTestEnable(cmd, VK_TRUE);
        vkCmdSetStencilOp(cmd, VK_STENCIL_FACE_FRONT_AND_BACK, VK_STENCIL_OP_KEEP, VK_STENCIL_OP_REPLACE,
                          VK_STENCIL_OP_KEEP, VK_COMPARE_OP_ALWAYS);
        vkCmdPushConstants(cmd, pipelineLayout, VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT, 0,
                           sizeof(MirrorPush), &mp);
        vkCmdDraw(cmd, 4, 1, 0, 0);

        vkCmdSetDepthWriteEnable(cmd, VK_TRUE);
        vkCmdSetStencilOp(cmd, VK_STENCIL_FACE_FRONT_AND_BACK, VK_STENCIL_OP_KEEP, VK_STENCIL_OP_KEEP,
                          VK_STENCIL_OP_KEEP, VK_COMPARE_OP_EQUAL);
        const glm::vec4 frontSide(n, -glm::dot(n, m.center));
        currentViewMask = view.mirrorViewMask;
        recordScene(cmd, pipelines, viewProj * reflectionMatrix(m.center, n), frontSide, true);
        currentViewMask = view.viewMask;

        vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pipelines.mirrorSurface);
        vkCmdSetCullMode(cmd, VK_CULL_MODE_NONE);
        vkCmdSetDepthCompareOp(cmd, VK_COMPARE_OP_ALWAYS);
        vkCmdPushConstants(cmd, pipelineLayout, VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT, 0,
                           sizeof(MirrorPush), &mp);
        vkCmdDraw(cmd, 4, 1, 0, 0);

        vkCmdSetDepthCompareOp(cmd, VK_COMPARE_OP_LESS);
        vkCmdSetStencilTestEnable(cmd, VK_FALSE);
    }
}

void Renderer::Impl::recordView(VkImage colorImage, uint32_t colorLayer, VkImageView colorView,
                                VkImageLayout colorLayout, VkImageLayout finalLayout, VkExtent2D extent,
                                const Image& depth, const Image& msaa, const PipelineSet& pipelines,
                                const ViewParams& view, const VkRect2D* area) {
    VkCommandBuffer cmd = frames[frameSlot].cmd;
    currentViewMask = view.viewMask;
    currentEye = view.eye;
    if (panel.visible && panel.uploadPending) recordPanelUpload(cmd);  // a transfer: before the rendering
    beginViewRendering(cmd, colorImage, colorLayer, colorView, colorLayout, extent, depth, msaa);
    const VkRect2D scissor = area ? *area : VkRect2D{{0, 0}, extent};
    setViewState(cmd, scissor);
    const glm::mat4 viewProj = view.proj * view.view;
    const glm::vec4 noClip(0.0f, 0.0f, 0.0f, 1.0f);
    recordMirror(cmd, pipelines, view, viewProj, scissor);
    vkCmdSetScissor(cmd, 0, 1, &scissor);
    recordScene(cmd, pipelines, viewProj, noClip, false);
    vkCmdEndRendering(cmd);

    if (finalLayout != VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL)
        imageBarrier(cmd, colorImage, VK_IMAGE_ASPECT_COLOR_BIT, VK_PIPELINE_STAGE_2_COLOR_ATTACHMENT_OUTPUT_BIT,
                     VK_ACCESS_2_COLOR_ATTACHMENT_WRITE_BIT, VK_PIPELINE_STAGE_2_NONE, VK_ACCESS_2_NONE,
                     VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL, finalLayout, colorLayer);
}

core::Status Renderer::renderView(TargetId target, uint32_t imageIndex, const ViewParams& view) {
    Impl& s = *impl_;
    PS_TRY(s.checkFrame("renderView"));
    if (target.value == 0 || target.value > s.targets.size() || !s.targets[target.value - 1].alive)
        return core::Status::error("renderView: invalid TargetId " + std::to_string(target.value));
    const Target& t = s.targets[target.value - 1];
    if (imageIndex >= t.images.size())
        return core::Status::error("renderView: imageIndex " + std::to_string(imageIndex) + " >= image count " +
                                   std::to_string(t.images.size()));
    s.recordView(t.images[imageIndex], t.arrayLayer, t.views[imageIndex], VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL,
                 VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL, t.extent, t.depth, t.msaa, s.pipelineSets[t.pipelines], view);
    return core::Status::ok();
}

core::Status Renderer::requestReadback(TargetId target, uint32_t imageIndex) {
    Impl& s = *impl_;
    PS_TRY(s.checkFrame("requestReadback"));
    if (target.value == 0 || target.value > s.targets.size() || !s.targets[target.value - 1].alive)
        return core::Status::error("requestReadback: invalid TargetId " + std::to_string(target.value));
    Target& t = s.targets[target.value - 1];
    if (!t.owned) return core::Status::error("requestReadback: only offscreen targets can be read back");
    if (imageIndex >= t.images.size())
        return core::Status::error("requestReadback: imageIndex " + std::to_string(imageIndex) + " out of range");
    VkCommandBuffer cmd = s.frames[s.frameSlot].cmd;
    imageBarrier(cmd, t.images[imageIndex], VK_IMAGE_ASPECT_COLOR_BIT, VK_PIPELINE_STAGE_2_COLOR_ATTACHMENT_OUTPUT_BIT,
                 VK_ACCESS_2_COLOR_ATTACHMENT_WRITE_BIT, VK_PIPELINE_STAGE_2_COPY_BIT, VK_ACCESS_2_TRANSFER_READ_BIT,
                 VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL);
    VkBufferImageCopy region{};
    region.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
    region.imageExtent = {t.extent.width, t.extent.height, 1};
    vkCmdCopyImageToBuffer(cmd, t.images[imageIndex], VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL,
                           t.readback[imageIndex].buffer, 1, &region);
    imageBarrier(cmd, t.images[imageIndex], VK_IMAGE_ASPECT_COLOR_BIT, VK_PIPELINE_STAGE_2_COPY_BIT,
                 VK_ACCESS_2_TRANSFER_READ_BIT, VK_PIPELINE_STAGE_2_COLOR_ATTACHMENT_OUTPUT_BIT,
                 VK_ACCESS_2_COLOR_ATTACHMENT_WRITE_BIT, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL,
                 VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL);
    // Make the copy visible to the host once the fence signals.
    copyToHostBarrier(cmd);
    t.readbackSerial[imageIndex] = s.serial;
    return core::Status::ok();
}

core::Status Renderer::endFrame() {
    Impl& s = *impl_;
    PS_TRY(s.checkFrame("endFrame"));
    s.recording = false;
    Frame& f = s.frames[s.frameSlot];
    if (f.timestamps) vkCmdWriteTimestamp2(f.cmd, VK_PIPELINE_STAGE_2_BOTTOM_OF_PIPE_BIT, f.timestamps, 1);
    PS_VK_CHECK(vkEndCommandBuffer(f.cmd));
    const Clock::time_point recorded = Clock::now();

    // Scene constants and every palette, as they are now (host-coherent memory; the submit makes
    // the writes visible to the GPU).
    FrameHeader header;
    const glm::vec3 light = glm::length(s.scene.lightDirection) > 0.0f ? glm::normalize(s.scene.lightDirection)
                                                                        : glm::vec3(0.0f, -1.0f, 0.0f);
    header.lightDirection = glm::vec4(light, 0.0f);
    header.lightColor = glm::vec4(s.scene.lightColor, 0.0f);
    header.ambientColor = glm::vec4(s.scene.ambientColor, 0.0f);
    const glm::vec3 floorLit = s.scene.floorColor * (s.scene.ambientColor + s.scene.lightColor * std::max(-light.y, 0.0f));
    header.floorColor = glm::vec4(floorLit, s.scene.gridStrength);
    auto* bytes = static_cast<uint8_t*>(f.data.mapped);
    std::memcpy(bytes, &header, sizeof(header));
    if (!s.palettes.empty())
        std::memcpy(bytes + sizeof(header), s.palettes.data(), s.palettes.size() * sizeof(glm::mat4));

    std::array<VkSemaphoreSubmitInfo, kMaxWindows> waits{};
    std::array<VkSemaphoreSubmitInfo, kMaxWindows> signals{};
    for (uint32_t i = 0; i < s.presentCount; ++i) {
        const Window& w = s.windows[s.presentWindows[i]];
        waits[i] = {VK_STRUCTURE_TYPE_SEMAPHORE_SUBMIT_INFO, nullptr, w.acquired[s.frameSlot], 0,
                    VK_PIPELINE_STAGE_2_COLOR_ATTACHMENT_OUTPUT_BIT, 0};
        signals[i] = {VK_STRUCTURE_TYPE_SEMAPHORE_SUBMIT_INFO, nullptr, w.renderFinished[s.presentImages[i]], 0,
                      VK_PIPELINE_STAGE_2_COLOR_ATTACHMENT_OUTPUT_BIT, 0};
    }
    VkCommandBufferSubmitInfo cmdInfo{VK_STRUCTURE_TYPE_COMMAND_BUFFER_SUBMIT_INFO};
    cmdInfo.commandBuffer = f.cmd;
    VkSubmitInfo2 submit{VK_STRUCTURE_TYPE_SUBMIT_INFO_2};
    submit.waitSemaphoreInfoCount = s.presentCount;
    submit.pWaitSemaphoreInfos = waits.data();
    submit.commandBufferInfoCount = 1;
    submit.pCommandBufferInfos = &cmdInfo;
    submit.signalSemaphoreInfoCount = s.presentCount;
    submit.pSignalSemaphoreInfos = signals.data();
    // The fence is reset only here, so an abandoned or failed frame never leaves an unsignalled fence
    // that a later beginFrame would wait on.
    PS_VK_CHECK(vkResetFences(s.device, 1, &f.fence));
    PS_VK_CHECK(vkQueueSubmit2(s.context->queue(), 1, &submit, f.fence));
    f.pending = true;
    f.submittedSerial = s.serial;
    f.timestampsPending = f.timestamps != VK_NULL_HANDLE;

    for (uint32_t i = 0; i < s.presentCount; ++i) {
        Window& w = s.windows[s.presentWindows[i]];
        VkPresentInfoKHR present{VK_STRUCTURE_TYPE_PRESENT_INFO_KHR};
        present.waitSemaphoreCount = 1;
        present.pWaitSemaphores = &w.renderFinished[s.presentImages[i]];
        present.swapchainCount = 1;
        present.pSwapchains = &w.swapchain;
        present.pImageIndices = &s.presentImages[i];
        const VkResult r = vkQueuePresentKHR(s.context->queue(), &present);
        if (r == VK_ERROR_OUT_OF_DATE_KHR || r == VK_SUBOPTIMAL_KHR)
            w.needsRebuild = true;
        else
            PS_VK_CHECK(r);
    }
    s.presentCount = 0;

    s.stats.frame = s.serial;
    s.stats.fenceWaitMs = s.pendingFenceWaitMs;
    s.stats.cpuRecordMs = std::chrono::duration<double, std::milli>(recorded - s.frameStart).count() - s.pendingFenceWaitMs;
    s.stats.submitMs = msSince(recorded);
    return core::Status::ok();
}

void Renderer::cancelFrame() {
    Impl& s = *impl_;
    if (!s.recording) return;
    s.recording = false;
    (void)vkEndCommandBuffer(s.frames[s.frameSlot].cmd);  // reset at the slot's next beginFrame
    for (Target& t : s.targets)
        for (uint64_t& serial : t.readbackSerial)
            if (serial == s.serial) serial = 0;  // that copy never runs
    // A window image acquired in this frame stays acquired and its semaphore signalled: rebuild the
    // swapchain (and the semaphores) at the window's next renderWindow.
    for (uint32_t i = 0; i < s.presentCount; ++i) {
        s.windows[s.presentWindows[i]].needsRebuild = true;
        s.windows[s.presentWindows[i]].staleAcquireSemaphores = true;
    }
    s.presentCount = 0;
}

core::Result<RgbaImage> Renderer::readPixels(TargetId target, uint32_t imageIndex) {
    Impl& s = *impl_;
    using R = core::Result<RgbaImage>;
    if (target.value == 0 || target.value > s.targets.size() || !s.targets[target.value - 1].alive)
        return R::failure("readPixels: invalid TargetId " + std::to_string(target.value));
    Target& t = s.targets[target.value - 1];
    if (!t.owned) return R::failure("readPixels: only offscreen targets can be read back");
    if (imageIndex >= t.images.size()) return R::failure("readPixels: imageIndex out of range");
    const uint64_t wanted = t.readbackSerial[imageIndex];
    if (wanted == 0) return R::failure("readPixels: no readback was requested for this image");
    if (s.recording && wanted == s.serial) return R::failure("readPixels: the readback's frame has not been ended");
    for (uint32_t i = 0; i < s.options.framesInFlight; ++i) {
        Frame& f = s.frames[i];
        if (f.submittedSerial == wanted) {
            if (core::Status st = s.waitForSlot(f); !st) return R(st);
        }
    }
    RgbaImage image;
    image.width = t.extent.width;
    image.height = t.extent.height;
    image.rgba.resize(size_t(image.width) * image.height * 4);
    std::memcpy(image.rgba.data(), t.readback[imageIndex].mapped, image.rgba.size());
    if (t.format == VK_FORMAT_B8G8R8A8_SRGB || t.format == VK_FORMAT_B8G8R8A8_UNORM)
        for (size_t p = 0; p < image.rgba.size(); p += 4) std::swap(image.rgba[p], image.rgba[p + 2]);
    return image;
}

core::Result<RgbaImage> renderOffscreenSnapshot(Renderer& renderer, TargetId target, uint32_t imageIndex,
                                                const ViewParams& view) {
    using R = core::Result<RgbaImage>;
    if (core::Status s = renderer.beginFrame(); !s) return R(s);
    core::Status s = renderer.renderView(target, imageIndex, view);
    if (s) s = renderer.requestReadback(target, imageIndex);
    core::Status e = renderer.endFrame();  // always close the frame
    if (!s) return R(s);
    if (!e) return R(e);
    return renderer.readPixels(target, imageIndex);
}

}  // namespace posesynth::render
