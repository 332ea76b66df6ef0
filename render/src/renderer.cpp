#include "renderer_impl.hpp"
#include "shaders.hpp"

#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstring>

namespace posesynth::render {
namespace {

using Clock = std::chrono::steady_clock;

double msSince(Clock::time_point start) {
    return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

core::Status notInFrame(const char* call) {
    return core::Status::error(std::string("Renderer::") + call + " called outside beginFrame()/endFrame()");
}

// Reflection about the plane through `point` with unit normal `n`: p' = p - 2 (n.(p - point)) n.
glm::mat4 reflectionMatrix(const glm::vec3& point, const glm::vec3& n) {
    glm::mat4 m(1.0f);
    for (int c = 0; c < 3; ++c)
        for (int r = 0; r < 3; ++r) m[c][r] -= 2.0f * n[c] * n[r];
    m[3] = glm::vec4(2.0f * glm::dot(n, point) * n, 1.0f);
    return m;
}

bool isReadableFormat(VkFormat f) {
    return f == VK_FORMAT_R8G8B8A8_SRGB || f == VK_FORMAT_R8G8B8A8_UNORM || f == VK_FORMAT_B8G8R8A8_SRGB ||
           f == VK_FORMAT_B8G8R8A8_UNORM;
}

}  // namespace

void copyToHostBarrier(VkCommandBuffer cmd) {
    VkMemoryBarrier2 hostBarrier{VK_STRUCTURE_TYPE_MEMORY_BARRIER_2};
    hostBarrier.srcStageMask = VK_PIPELINE_STAGE_2_COPY_BIT;
    hostBarrier.srcAccessMask = VK_ACCESS_2_TRANSFER_WRITE_BIT;
    hostBarrier.dstStageMask = VK_PIPELINE_STAGE_2_HOST_BIT;
    hostBarrier.dstAccessMask = VK_ACCESS_2_HOST_READ_BIT;
    VkDependencyInfo dep{VK_STRUCTURE_TYPE_DEPENDENCY_INFO};
    dep.memoryBarrierCount = 1;
    dep.pMemoryBarriers = &hostBarrier;
    vkCmdPipelineBarrier2(cmd, &dep);
}

void imageBarrier(VkCommandBuffer cmd, VkImage image, VkImageAspectFlags aspect, VkPipelineStageFlags2 srcStage,
                  VkAccessFlags2 srcAccess, VkPipelineStageFlags2 dstStage, VkAccessFlags2 dstAccess,
                  VkImageLayout oldLayout, VkImageLayout newLayout, uint32_t layer) {
    VkImageMemoryBarrier2 barrier{VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER_2};
    barrier.srcStageMask = srcStage;
    barrier.srcAccessMask = srcAccess;
    barrier.dstStageMask = dstStage;
    barrier.dstAccessMask = dstAccess;
    barrier.oldLayout = oldLayout;
    barrier.newLayout = newLayout;
    barrier.srcQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
    barrier.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
    barrier.image = image;
    barrier.subresourceRange = {aspect, 0, 1, layer, 1};
    VkDependencyInfo dep{VK_STRUCTURE_TYPE_DEPENDENCY_INFO};
    dep.imageMemoryBarrierCount = 1;
    dep.pImageMemoryBarriers = &barrier;
    vkCmdPipelineBarrier2(cmd, &dep);
}

// ---------------------------------------------------------------------------------------------
// Resources

core::Status Renderer::Impl::createBuffer(VkDeviceSize size, VkBufferUsageFlags usage, bool hostVisible, Buffer& out) {
    VkBufferCreateInfo info{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
    info.size = size;
    info.usage = usage;
    info.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
    PS_VK_CHECK(vkCreateBuffer(device, &info, nullptr, &out.buffer));
    out.size = size;
    VkMemoryRequirements req{};
    vkGetBufferMemoryRequirements(device, out.buffer, &req);
    const VkMemoryPropertyFlags flags = hostVisible
                                            ? VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT
                                            : VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT;
    const uint32_t type = context->findMemoryType(req.memoryTypeBits, flags);
    if (type == UINT32_MAX) return core::Status::error("no suitable memory type for a buffer");
    VkMemoryAllocateInfo alloc{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
    alloc.allocationSize = req.size;
    alloc.memoryTypeIndex = type;
    PS_VK_CHECK(vkAllocateMemory(device, &alloc, nullptr, &out.memory));
    PS_VK_CHECK(vkBindBufferMemory(device, out.buffer, out.memory, 0));
    if (hostVisible) PS_VK_CHECK(vkMapMemory(device, out.memory, 0, VK_WHOLE_SIZE, 0, &out.mapped));
    return core::Status::ok();
}

void Renderer::Impl::destroyBuffer(Buffer& b) {
    if (b.buffer) vkDestroyBuffer(device, b.buffer, nullptr);
    if (b.memory) vkFreeMemory(device, b.memory, nullptr);  // unmaps
    b = {};
}

core::Status Renderer::Impl::createImage(VkFormat format, VkExtent2D extent, VkImageUsageFlags usage,
                                         VkImageAspectFlags aspect, Image& out, VkSampleCountFlagBits imageSamples) {
    VkImageCreateInfo info{VK_STRUCTURE_TYPE_IMAGE_CREATE_INFO};
    info.imageType = VK_IMAGE_TYPE_2D;
    info.format = format;
    info.extent = {extent.width, extent.height, 1};
    info.mipLevels = 1;
    info.arrayLayers = 1;
    info.samples = imageSamples;
    info.tiling = VK_IMAGE_TILING_OPTIMAL;
    info.usage = usage;
    info.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
    info.initialLayout = VK_IMAGE_LAYOUT_UNDEFINED;
    PS_VK_CHECK(vkCreateImage(device, &info, nullptr, &out.image));
    VkMemoryRequirements req{};
    vkGetImageMemoryRequirements(device, out.image, &req);
    const uint32_t type = context->findMemoryType(req.memoryTypeBits, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT);
    if (type == UINT32_MAX) return core::Status::error("no device-local memory type for an image");
    VkMemoryAllocateInfo alloc{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
    alloc.allocationSize = req.size;
    alloc.memoryTypeIndex = type;
    PS_VK_CHECK(vkAllocateMemory(device, &alloc, nullptr, &out.memory));
    PS_VK_CHECK(vkBindImageMemory(device, out.image, out.memory, 0));
    VkImageViewCreateInfo view{VK_STRUCTURE_TYPE_IMAGE_VIEW_CREATE_INFO};
    view.image = out.image;
    view.viewType = VK_IMAGE_VIEW_TYPE_2D;
    view.format = format;
    view.subresourceRange = {aspect, 0, 1, 0, 1};
    PS_VK_CHECK(vkCreateImageView(device, &view, nullptr, &out.view));
    return core::Status::ok();
}

void Renderer::Impl::destroyImage(Image& image) {
    if (image.view) vkDestroyImageView(device, image.view, nullptr);
    if (image.image) vkDestroyImage(device, image.image, nullptr);
    if (image.memory) vkFreeMemory(device, image.memory, nullptr);
    image = {};
}

core::Status Renderer::Impl::createAttachments(VkExtent2D extent, VkFormat colorFormat, Image& depth, Image& msaa) {
    PS_TRY(createImage(depthFormat, extent, VK_IMAGE_USAGE_DEPTH_STENCIL_ATTACHMENT_BIT,
                       VK_IMAGE_ASPECT_DEPTH_BIT | VK_IMAGE_ASPECT_STENCIL_BIT, depth, samples));
    if (samples != VK_SAMPLE_COUNT_1_BIT)
        PS_TRY(createImage(colorFormat, extent, VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT | VK_IMAGE_USAGE_TRANSIENT_ATTACHMENT_BIT,
                           VK_IMAGE_ASPECT_COLOR_BIT, msaa, samples));
    return core::Status::ok();
}

core::Status Renderer::Impl::submitOnce(const std::function<void(VkCommandBuffer)>& record) {
    VkCommandBufferAllocateInfo alloc{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
    alloc.commandPool = uploadPool;
    alloc.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
    alloc.commandBufferCount = 1;
    VkCommandBuffer cmd = VK_NULL_HANDLE;
    PS_VK_CHECK(vkAllocateCommandBuffers(device, &alloc, &cmd));
    VkCommandBufferBeginInfo begin{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
    begin.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
    core::Status status = [&]() -> core::Status {
        PS_VK_CHECK(vkBeginCommandBuffer(cmd, &begin));
        record(cmd);
        PS_VK_CHECK(vkEndCommandBuffer(cmd));
        VkCommandBufferSubmitInfo cmdInfo{VK_STRUCTURE_TYPE_COMMAND_BUFFER_SUBMIT_INFO};
        cmdInfo.commandBuffer = cmd;
        VkSubmitInfo2 submit{VK_STRUCTURE_TYPE_SUBMIT_INFO_2};
        submit.commandBufferInfoCount = 1;
        submit.pCommandBufferInfos = &cmdInfo;
        PS_VK_CHECK(vkQueueSubmit2(context->queue(), 1, &submit, VK_NULL_HANDLE));
        PS_VK_CHECK(vkQueueWaitIdle(context->queue()));
        return core::Status::ok();
    }();
    vkFreeCommandBuffers(device, uploadPool, 1, &cmd);
    return status;
}

core::Status Renderer::Impl::uploadBuffer(const void* data, VkDeviceSize size, VkBufferUsageFlags usage, Buffer& out) {
    PS_TRY(createBuffer(size, usage | VK_BUFFER_USAGE_TRANSFER_DST_BIT, false, out));
    Buffer staging;
    core::Status status = createBuffer(size, VK_BUFFER_USAGE_TRANSFER_SRC_BIT, true, staging);
    if (status) {
        std::memcpy(staging.mapped, data, size);
        status = submitOnce([&](VkCommandBuffer cmd) {
            const VkBufferCopy region{0, 0, size};
            vkCmdCopyBuffer(cmd, staging.buffer, out.buffer, 1, &region);
        });
    }
    destroyBuffer(staging);
    return status;
}

core::Status Renderer::Impl::uploadTexture(const avatars::Texture& texture, Image& out) {
    const VkExtent2D extent{texture.width, texture.height};
    PS_TRY(createImage(VK_FORMAT_R8G8B8A8_SRGB, extent, VK_IMAGE_USAGE_SAMPLED_BIT | VK_IMAGE_USAGE_TRANSFER_DST_BIT,
                       VK_IMAGE_ASPECT_COLOR_BIT, out));
    Buffer staging;
    const VkDeviceSize size = texture.rgba.size();
    core::Status status = createBuffer(size, VK_BUFFER_USAGE_TRANSFER_SRC_BIT, true, staging);
    if (status) {
        std::memcpy(staging.mapped, texture.rgba.data(), size);
        status = submitOnce([&](VkCommandBuffer cmd) {
            imageBarrier(cmd, out.image, VK_IMAGE_ASPECT_COLOR_BIT, VK_PIPELINE_STAGE_2_NONE, VK_ACCESS_2_NONE,
                         VK_PIPELINE_STAGE_2_COPY_BIT, VK_ACCESS_2_TRANSFER_WRITE_BIT, VK_IMAGE_LAYOUT_UNDEFINED,
                         VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL);
            VkBufferImageCopy region{};
            region.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
            region.imageExtent = {extent.width, extent.height, 1};
            vkCmdCopyBufferToImage(cmd, staging.buffer, out.image, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, 1, &region);
            imageBarrier(cmd, out.image, VK_IMAGE_ASPECT_COLOR_BIT, VK_PIPELINE_STAGE_2_COPY_BIT,
                         VK_ACCESS_2_TRANSFER_WRITE_BIT, VK_PIPELINE_STAGE_2_FRAGMENT_SHADER_BIT,
                         VK_ACCESS_2_SHADER_SAMPLED_READ_BIT, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL,
                         VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL);
        });
    }
    destroyBuffer(staging);
    return status;
}

// Every frame buffer holds the header and `paletteCapacity` matrices. Growing waits for the GPU.
core::Status Renderer::Impl::ensurePaletteCapacity(uint32_t matrices) {
    if (matrices <= paletteCapacity) return core::Status::ok();
    uint32_t capacity = std::max(paletteCapacity, 256u);
    while (capacity < matrices) capacity *= 2;
    PS_VK_CHECK(vkDeviceWaitIdle(device));
    for (uint32_t i = 0; i < options.framesInFlight; ++i) {
        Frame& f = frames[i];
        destroyBuffer(f.data);
        PS_TRY(createBuffer(sizeof(FrameHeader) + VkDeviceSize(capacity) * sizeof(glm::mat4),
                            VK_BUFFER_USAGE_STORAGE_BUFFER_BIT, true, f.data));
        const VkDescriptorBufferInfo bufferInfo{f.data.buffer, 0, VK_WHOLE_SIZE};
        VkWriteDescriptorSet write{VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET};
        write.dstSet = f.set;
        write.dstBinding = 0;
        write.descriptorCount = 1;
        write.descriptorType = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
        write.pBufferInfo = &bufferInfo;
        vkUpdateDescriptorSets(device, 1, &write, 0, nullptr);
    }
    paletteCapacity = capacity;
    return core::Status::ok();
}

// ---------------------------------------------------------------------------------------------
// Pipelines

core::Status Renderer::Impl::createPipeline(VkFormat colorFormat, VkShaderModule vert, VkShaderModule frag,
                                            bool meshInput, VkPrimitiveTopology topology, bool blend, bool writeColor,
                                            VkPipeline& out) {
    const VkPipelineShaderStageCreateInfo stages[2] = {
        {VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO, nullptr, 0, VK_SHADER_STAGE_VERTEX_BIT, vert, "main", nullptr},
        {VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO, nullptr, 0, VK_SHADER_STAGE_FRAGMENT_BIT, frag, "main", nullptr},
    };
    const VkVertexInputBindingDescription binding{0, sizeof(avatars::Vertex), VK_VERTEX_INPUT_RATE_VERTEX};
    const VkVertexInputAttributeDescription attributes[5] = {
        {0, 0, VK_FORMAT_R32G32B32_SFLOAT, offsetof(avatars::Vertex, position)},
        {1, 0, VK_FORMAT_R32G32B32_SFLOAT, offsetof(avatars::Vertex, normal)},
        {2, 0, VK_FORMAT_R32G32_SFLOAT, offsetof(avatars::Vertex, uv)},
        {3, 0, VK_FORMAT_R16G16B16A16_UINT, offsetof(avatars::Vertex, joints)},
        {4, 0, VK_FORMAT_R32G32B32A32_SFLOAT, offsetof(avatars::Vertex, weights)},
    };
    VkPipelineVertexInputStateCreateInfo vertexInput{VK_STRUCTURE_TYPE_PIPELINE_VERTEX_INPUT_STATE_CREATE_INFO};
    if (meshInput) {
        vertexInput.vertexBindingDescriptionCount = 1;
        vertexInput.pVertexBindingDescriptions = &binding;
        vertexInput.vertexAttributeDescriptionCount = 5;
        vertexInput.pVertexAttributeDescriptions = attributes;
    }
    VkPipelineInputAssemblyStateCreateInfo inputAssembly{VK_STRUCTURE_TYPE_PIPELINE_INPUT_ASSEMBLY_STATE_CREATE_INFO};
    inputAssembly.topology = topology;
    VkPipelineViewportStateCreateInfo viewport{VK_STRUCTURE_TYPE_PIPELINE_VIEWPORT_STATE_CREATE_INFO};
    viewport.viewportCount = 1;
    viewport.scissorCount = 1;
    VkPipelineRasterizationStateCreateInfo raster{VK_STRUCTURE_TYPE_PIPELINE_RASTERIZATION_STATE_CREATE_INFO};
    raster.polygonMode = VK_POLYGON_MODE_FILL;
    raster.lineWidth = 1.0f;
    VkPipelineMultisampleStateCreateInfo multisample{VK_STRUCTURE_TYPE_PIPELINE_MULTISAMPLE_STATE_CREATE_INFO};
    multisample.rasterizationSamples = samples;
    VkPipelineDepthStencilStateCreateInfo depthStencil{VK_STRUCTURE_TYPE_PIPELINE_DEPTH_STENCIL_STATE_CREATE_INFO};
    depthStencil.maxDepthBounds = 1.0f;
    VkPipelineColorBlendAttachmentState attachment{};
    attachment.colorWriteMask = writeColor ? (VK_COLOR_COMPONENT_R_BIT | VK_COLOR_COMPONENT_G_BIT |
                                              VK_COLOR_COMPONENT_B_BIT | VK_COLOR_COMPONENT_A_BIT)
                                           : 0;
    if (blend) {
        attachment.blendEnable = VK_TRUE;
        attachment.srcColorBlendFactor = VK_BLEND_FACTOR_SRC_ALPHA;
        attachment.dstColorBlendFactor = VK_BLEND_FACTOR_ONE_MINUS_SRC_ALPHA;
        attachment.colorBlendOp = VK_BLEND_OP_ADD;
        attachment.srcAlphaBlendFactor = VK_BLEND_FACTOR_ZERO;
        attachment.dstAlphaBlendFactor = VK_BLEND_FACTOR_ONE;
        attachment.alphaBlendOp = VK_BLEND_OP_ADD;
    }
    VkPipelineColorBlendStateCreateInfo colorBlend{VK_STRUCTURE_TYPE_PIPELINE_COLOR_BLEND_STATE_CREATE_INFO};
    colorBlend.attachmentCount = 1;
    colorBlend.pAttachments = &attachment;
    // Depth/stencil/culling are dynamic (core in 1.3), so one pipeline serves the normal pass, the
    // mirror's stencil-masked reflected pass (flipped winding) and the mirror surface.
    const VkDynamicState dynamicStates[] = {
        VK_DYNAMIC_STATE_VIEWPORT,           VK_DYNAMIC_STATE_SCISSOR,           VK_DYNAMIC_STATE_CULL_MODE,
        VK_DYNAMIC_STATE_FRONT_FACE,         VK_DYNAMIC_STATE_DEPTH_TEST_ENABLE, VK_DYNAMIC_STATE_DEPTH_WRITE_ENABLE,
        VK_DYNAMIC_STATE_DEPTH_COMPARE_OP,   VK_DYNAMIC_STATE_STENCIL_TEST_ENABLE, VK_DYNAMIC_STATE_STENCIL_OP,
        VK_DYNAMIC_STATE_STENCIL_COMPARE_MASK, VK_DYNAMIC_STATE_STENCIL_WRITE_MASK, VK_DYNAMIC_STATE_STENCIL_REFERENCE,
    };
    VkPipelineDynamicStateCreateInfo dynamic{VK_STRUCTURE_TYPE_PIPELINE_DYNAMIC_STATE_CREATE_INFO};
    dynamic.dynamicStateCount = static_cast<uint32_t>(std::size(dynamicStates));
    dynamic.pDynamicStates = dynamicStates;
    VkPipelineRenderingCreateInfo rendering{VK_STRUCTURE_TYPE_PIPELINE_RENDERING_CREATE_INFO};
    rendering.colorAttachmentCount = 1;
    rendering.pColorAttachmentFormats = &colorFormat;
    rendering.depthAttachmentFormat = depthFormat;
    rendering.stencilAttachmentFormat = depthFormat;

    VkGraphicsPipelineCreateInfo info{VK_STRUCTURE_TYPE_GRAPHICS_PIPELINE_CREATE_INFO};
    info.pNext = &rendering;
    info.stageCount = 2;
    info.pStages = stages;
    info.pVertexInputState = &vertexInput;
    info.pInputAssemblyState = &inputAssembly;
    info.pViewportState = &viewport;
    info.pRasterizationState = &raster;
    info.pMultisampleState = &multisample;
    info.pDepthStencilState = &depthStencil;
    info.pColorBlendState = &colorBlend;
    info.pDynamicState = &dynamic;
    info.layout = pipelineLayout;
    PS_VK_CHECK(vkCreateGraphicsPipelines(device, VK_NULL_HANDLE, 1, &info, nullptr, &out));
    return core::Status::ok();
}

core::Result<uint32_t> Renderer::Impl::pipelinesFor(VkFormat colorFormat) {
    for (uint32_t i = 0; i < pipelineSets.size(); ++i)
        if (pipelineSets[i].colorFormat == colorFormat) return i;
    VkFormatProperties props{};
    vkGetPhysicalDeviceFormatProperties(context->physicalDevice(), colorFormat, &props);
    if (!(props.optimalTilingFeatures & VK_FORMAT_FEATURE_COLOR_ATTACHMENT_BLEND_BIT))
        return core::Result<uint32_t>::failure("format " + std::to_string(int(colorFormat)) +
                                               " is not a blendable colour attachment on this device");
    PipelineSet set;
    set.colorFormat = colorFormat;
    const auto fail = [&](const core::Status& s) -> core::Result<uint32_t> {
        for (VkPipeline p : {set.avatar, set.avatarBlend, set.floor, set.mirrorMark, set.mirrorSurface})
            if (p) vkDestroyPipeline(device, p, nullptr);
        return s;
    };
    core::Status s = createPipeline(colorFormat, modules[0], modules[1], true, VK_PRIMITIVE_TOPOLOGY_TRIANGLE_LIST,
                                    false, true, set.avatar);
    if (s) s = createPipeline(colorFormat, modules[0], modules[1], true, VK_PRIMITIVE_TOPOLOGY_TRIANGLE_LIST, true, true,
                              set.avatarBlend);
    if (s) s = createPipeline(colorFormat, modules[2], modules[3], false, VK_PRIMITIVE_TOPOLOGY_TRIANGLE_LIST, false, true,
                              set.floor);
    if (s) s = createPipeline(colorFormat, modules[4], modules[5], false, VK_PRIMITIVE_TOPOLOGY_TRIANGLE_STRIP, false,
                              false, set.mirrorMark);
    if (s) s = createPipeline(colorFormat, modules[4], modules[5], false, VK_PRIMITIVE_TOPOLOGY_TRIANGLE_STRIP, true,
                              true, set.mirrorSurface);
    if (!s) return fail(s);
    pipelineSets.push_back(set);
    return static_cast<uint32_t>(pipelineSets.size() - 1);
}

// ---------------------------------------------------------------------------------------------
// Creation

core::Status Renderer::Impl::init() {
    device = context->device();
    if (options.framesInFlight < 1 || options.framesInFlight > kMaxFramesInFlight)
        return core::Status::error("RendererOptions::framesInFlight must be 1.." + std::to_string(kMaxFramesInFlight) +
                                   ", got " + std::to_string(options.framesInFlight));

    {
        const VkPhysicalDeviceLimits& limits = context->deviceProperties().limits;
        const VkSampleCountFlags supported = limits.framebufferColorSampleCounts & limits.framebufferDepthSampleCounts &
                                             limits.framebufferStencilSampleCounts;
        const uint32_t n = options.samples;
        if (n != 1 && n != 2 && n != 4 && n != 8)
            return core::Status::error("RendererOptions::samples must be 1, 2, 4 or 8, got " + std::to_string(n));
        samples = static_cast<VkSampleCountFlagBits>(n);
        if (!(supported & samples))
            return core::Status::error("RendererOptions::samples = " + std::to_string(n) +
                                       " is not supported for colour + depth/stencil on this device");
    }
    for (VkFormat f : {VK_FORMAT_D32_SFLOAT_S8_UINT, VK_FORMAT_D24_UNORM_S8_UINT, VK_FORMAT_D16_UNORM_S8_UINT}) {
        VkFormatProperties props{};
        vkGetPhysicalDeviceFormatProperties(context->physicalDevice(), f, &props);
        if (props.optimalTilingFeatures & VK_FORMAT_FEATURE_DEPTH_STENCIL_ATTACHMENT_BIT) {
            depthFormat = f;
            break;
        }
    }
    if (depthFormat == VK_FORMAT_UNDEFINED) return core::Status::error("no depth/stencil attachment format on this device");

    {
        uint32_t count = 0;
        vkGetPhysicalDeviceQueueFamilyProperties(context->physicalDevice(), &count, nullptr);
        std::vector<VkQueueFamilyProperties> families(count);
        vkGetPhysicalDeviceQueueFamilyProperties(context->physicalDevice(), &count, families.data());
        timestampsSupported = families[context->queueFamily()].timestampValidBits > 0 &&
                              context->deviceProperties().limits.timestampPeriod > 0.0f;
        timestampPeriodNs = context->deviceProperties().limits.timestampPeriod;
    }

    VkCommandPoolCreateInfo poolInfo{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
    poolInfo.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
    poolInfo.queueFamilyIndex = context->queueFamily();
    PS_VK_CHECK(vkCreateCommandPool(device, &poolInfo, nullptr, &commandPool));
    poolInfo.flags = VK_COMMAND_POOL_CREATE_TRANSIENT_BIT;
    PS_VK_CHECK(vkCreateCommandPool(device, &poolInfo, nullptr, &uploadPool));

    const VkDescriptorSetLayoutBinding frameBinding{0, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1,
                                                    VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT, nullptr};
    VkDescriptorSetLayoutCreateInfo layoutInfo{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO};
    layoutInfo.bindingCount = 1;
    layoutInfo.pBindings = &frameBinding;
    PS_VK_CHECK(vkCreateDescriptorSetLayout(device, &layoutInfo, nullptr, &frameSetLayout));
    const VkDescriptorSetLayoutBinding materialBinding{0, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, 1,
                                                       VK_SHADER_STAGE_FRAGMENT_BIT, nullptr};
    layoutInfo.pBindings = &materialBinding;
    PS_VK_CHECK(vkCreateDescriptorSetLayout(device, &layoutInfo, nullptr, &materialSetLayout));
    const VkDescriptorSetLayout setLayouts[2] = {frameSetLayout, materialSetLayout};
    const VkPushConstantRange push{VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT, 0, 128};
    VkPipelineLayoutCreateInfo pipelineLayoutInfo{VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO};
    pipelineLayoutInfo.setLayoutCount = 2;
    pipelineLayoutInfo.pSetLayouts = setLayouts;
    pipelineLayoutInfo.pushConstantRangeCount = 1;
    pipelineLayoutInfo.pPushConstantRanges = &push;
    PS_VK_CHECK(vkCreatePipelineLayout(device, &pipelineLayoutInfo, nullptr, &pipelineLayout));

    const std::span<const uint32_t> code[6] = {shaders::skinnedVert(), shaders::skinnedFrag(), shaders::floorVert(),
                                               shaders::floorFrag(),   shaders::mirrorVert(),  shaders::mirrorFrag()};
    for (size_t i = 0; i < 6; ++i) {
        VkShaderModuleCreateInfo info{VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO};
        info.codeSize = code[i].size_bytes();
        info.pCode = code[i].data();
        PS_VK_CHECK(vkCreateShaderModule(device, &info, nullptr, &modules[i]));
    }

    VkSamplerCreateInfo samplerInfo{VK_STRUCTURE_TYPE_SAMPLER_CREATE_INFO};
    samplerInfo.magFilter = VK_FILTER_LINEAR;
    samplerInfo.minFilter = VK_FILTER_LINEAR;
    samplerInfo.mipmapMode = VK_SAMPLER_MIPMAP_MODE_NEAREST;
    samplerInfo.addressModeU = VK_SAMPLER_ADDRESS_MODE_REPEAT;
    samplerInfo.addressModeV = VK_SAMPLER_ADDRESS_MODE_REPEAT;
    samplerInfo.addressModeW = VK_SAMPLER_ADDRESS_MODE_REPEAT;
    samplerInfo.maxLod = 0.0f;
    PS_VK_CHECK(vkCreateSampler(device, &samplerInfo, nullptr, &sampler));

    avatars::Texture white;
    white.width = 1;
    white.height = 1;
    white.rgba = {255, 255, 255, 255};
    PS_TRY(uploadTexture(white, whiteTexture));

    const VkDescriptorPoolSize frameSizes{VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, options.framesInFlight};
    VkDescriptorPoolCreateInfo framePoolInfo{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
    framePoolInfo.maxSets = options.framesInFlight;
    framePoolInfo.poolSizeCount = 1;
    framePoolInfo.pPoolSizes = &frameSizes;
    PS_VK_CHECK(vkCreateDescriptorPool(device, &framePoolInfo, nullptr, &framePool));

    for (uint32_t i = 0; i < options.framesInFlight; ++i) {
        Frame& f = frames[i];
        VkCommandBufferAllocateInfo alloc{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
        alloc.commandPool = commandPool;
        alloc.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
        alloc.commandBufferCount = 1;
        PS_VK_CHECK(vkAllocateCommandBuffers(device, &alloc, &f.cmd));
        VkFenceCreateInfo fenceInfo{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
        fenceInfo.flags = VK_FENCE_CREATE_SIGNALED_BIT;
        PS_VK_CHECK(vkCreateFence(device, &fenceInfo, nullptr, &f.fence));
        VkDescriptorSetAllocateInfo setAlloc{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
        setAlloc.descriptorPool = framePool;
        setAlloc.descriptorSetCount = 1;
        setAlloc.pSetLayouts = &frameSetLayout;
        PS_VK_CHECK(vkAllocateDescriptorSets(device, &setAlloc, &f.set));
        if (timestampsSupported) {
            VkQueryPoolCreateInfo queryInfo{VK_STRUCTURE_TYPE_QUERY_POOL_CREATE_INFO};
            queryInfo.queryType = VK_QUERY_TYPE_TIMESTAMP;
            queryInfo.queryCount = 2;
            PS_VK_CHECK(vkCreateQueryPool(device, &queryInfo, nullptr, &f.timestamps));
        }
    }
    PS_TRY(ensurePaletteCapacity(256));
    return core::Status::ok();
}

Renderer::Impl::~Impl() {
    if (!device) return;
    vkDeviceWaitIdle(device);
    for (Window& w : windows) destroyWindow(w);
    for (Target& t : targets) {
        for (VkImageView v : t.views) vkDestroyImageView(device, v, nullptr);
        for (Image& i : t.ownedImages) {
            i.view = VK_NULL_HANDLE;  // views were destroyed above
            destroyImage(i);
        }
        for (Buffer& b : t.readback) destroyBuffer(b);
        destroyImage(t.depth);
        destroyImage(t.msaa);
    }
    for (GpuModel& m : models) {
        destroyBuffer(m.vertices);
        destroyBuffer(m.indices);
        for (Image& i : m.textures) destroyImage(i);
        if (m.pool) vkDestroyDescriptorPool(device, m.pool, nullptr);
    }
    for (PipelineSet& p : pipelineSets)
        for (VkPipeline pipeline : {p.avatar, p.avatarBlend, p.floor, p.mirrorMark, p.mirrorSurface})
            if (pipeline) vkDestroyPipeline(device, pipeline, nullptr);
    for (Frame& f : frames) {
        destroyBuffer(f.data);
        if (f.fence) vkDestroyFence(device, f.fence, nullptr);
        if (f.timestamps) vkDestroyQueryPool(device, f.timestamps, nullptr);
    }
    destroyImage(whiteTexture);
    if (sampler) vkDestroySampler(device, sampler, nullptr);
    for (VkShaderModule m : modules)
        if (m) vkDestroyShaderModule(device, m, nullptr);
    if (framePool) vkDestroyDescriptorPool(device, framePool, nullptr);
    if (pipelineLayout) vkDestroyPipelineLayout(device, pipelineLayout, nullptr);
    if (frameSetLayout) vkDestroyDescriptorSetLayout(device, frameSetLayout, nullptr);
    if (materialSetLayout) vkDestroyDescriptorSetLayout(device, materialSetLayout, nullptr);
    if (uploadPool) vkDestroyCommandPool(device, uploadPool, nullptr);
    if (commandPool) vkDestroyCommandPool(device, commandPool, nullptr);
}

core::Result<std::unique_ptr<Renderer>> Renderer::create(Context& context, const RendererOptions& options) {
    auto impl = std::make_unique<Impl>();
    impl->context = &context;
    impl->options = options;
    core::Status status = impl->init();
    if (!status) return core::Result<std::unique_ptr<Renderer>>::failure("render::Renderer: " + status.message());
    return std::unique_ptr<Renderer>(new Renderer(std::move(impl)));
}

Renderer::Renderer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Renderer::~Renderer() = default;
Context& Renderer::context() { return *impl_->context; }
const FrameStats& Renderer::lastFrameStats() const { return impl_->stats; }
void Renderer::setScene(const SceneParams& scene) { impl_->scene = scene; }
void Renderer::setMirror(const MirrorPlane& mirror) { impl_->mirror = mirror; }
const SceneParams& Renderer::scene() const { return impl_->scene; }
const MirrorPlane& Renderer::mirror() const { return impl_->mirror; }

core::Status Renderer::waitIdle() {
    PS_VK_CHECK(vkDeviceWaitIdle(impl_->device));
    return core::Status::ok();
}

// ---------------------------------------------------------------------------------------------
// Models and instances

core::Result<ModelId> Renderer::addModel(const avatars::AvatarModel& model) {
    Impl& s = *impl_;
    using R = core::Result<ModelId>;
    const std::string who = "model '" + model.name + "'";
    if (s.recording) return R::failure(who + ": addModel inside a frame (call it between frames)");
    const uint32_t paletteSize = std::max<uint32_t>(1, static_cast<uint32_t>(model.skinJoints.size()));
    const size_t materialCount = std::max<size_t>(1, model.materials.size());
    size_t vertexCount = 0, indexCount = 0;
    if (model.primitives.empty()) return R::failure(who + ": has no primitives");
    for (size_t p = 0; p < model.primitives.size(); ++p) {
        const avatars::Primitive& prim = model.primitives[p];
        const std::string where = who + " primitive " + std::to_string(p);
        if (prim.vertices.empty() || prim.indices.empty()) return R::failure(where + ": no vertices or no indices");
        if (prim.indices.size() % 3 != 0)
            return R::failure(where + ": index count " + std::to_string(prim.indices.size()) + " is not a multiple of 3");
        if (prim.material >= materialCount)
            return R::failure(where + ": material " + std::to_string(prim.material) + " out of range (" +
                              std::to_string(model.materials.size()) + " materials)");
        for (size_t i = 0; i < prim.indices.size(); ++i)
            if (prim.indices[i] >= prim.vertices.size())
                return R::failure(where + ": indices[" + std::to_string(i) + "] = " + std::to_string(prim.indices[i]) +
                                  " >= vertex count " + std::to_string(prim.vertices.size()));
        for (size_t v = 0; v < prim.vertices.size(); ++v)
            for (int k = 0; k < 4; ++k)
                if (prim.vertices[v].weights[k] != 0.0f && prim.vertices[v].joints[k] >= paletteSize)
                    return R::failure(where + ": vertices[" + std::to_string(v) + "].joints[" + std::to_string(k) +
                                      "] = " + std::to_string(prim.vertices[v].joints[k]) + " >= skin joint count " +
                                      std::to_string(paletteSize));
        vertexCount += prim.vertices.size();
        indexCount += prim.indices.size();
    }
    for (size_t m = 0; m < model.materials.size(); ++m) {
        const int32_t t = model.materials[m].baseColorTexture;
        if (t >= static_cast<int32_t>(model.textures.size()))
            return R::failure(who + " material " + std::to_string(m) + ": baseColorTexture " + std::to_string(t) +
                              " out of range (" + std::to_string(model.textures.size()) + " textures)");
    }
    for (size_t t = 0; t < model.textures.size(); ++t) {
        const avatars::Texture& tex = model.textures[t];
        if (tex.width == 0 || tex.height == 0 || tex.rgba.size() != size_t(tex.width) * tex.height * 4)
            return R::failure(who + " texture " + std::to_string(t) + ": size " + std::to_string(tex.width) + "x" +
                              std::to_string(tex.height) + " does not match its " + std::to_string(tex.rgba.size()) +
                              " bytes");
    }

    // One vertex and one index buffer per model; unused joint slots get index 0 so the shader
    // never reads outside the instance's palette.
    std::vector<avatars::Vertex> vertices;
    std::vector<uint32_t> indices;
    vertices.reserve(vertexCount);
    indices.reserve(indexCount);
    GpuModel gpu;
    gpu.name = model.name;
    gpu.paletteSize = paletteSize;
    for (const avatars::Primitive& prim : model.primitives) {
        GpuModel::Draw draw;
        draw.firstIndex = static_cast<uint32_t>(indices.size());
        draw.indexCount = static_cast<uint32_t>(prim.indices.size());
        draw.vertexOffset = static_cast<int32_t>(vertices.size());
        draw.material = prim.material;
        gpu.draws.push_back(draw);
        for (avatars::Vertex v : prim.vertices) {
            for (int k = 0; k < 4; ++k)
                if (v.weights[k] == 0.0f) v.joints[k] = 0;
            vertices.push_back(v);
        }
        indices.insert(indices.end(), prim.indices.begin(), prim.indices.end());
    }
    const auto cleanup = [&](const core::Status& st) -> R {
        s.destroyBuffer(gpu.vertices);
        s.destroyBuffer(gpu.indices);
        for (Image& i : gpu.textures) s.destroyImage(i);
        if (gpu.pool) vkDestroyDescriptorPool(s.device, gpu.pool, nullptr);
        return R::failure(who + ": " + st.message());
    };
    core::Status st = s.uploadBuffer(vertices.data(), vertices.size() * sizeof(avatars::Vertex),
                                     VK_BUFFER_USAGE_VERTEX_BUFFER_BIT, gpu.vertices);
    if (st) st = s.uploadBuffer(indices.data(), indices.size() * sizeof(uint32_t), VK_BUFFER_USAGE_INDEX_BUFFER_BIT,
                                gpu.indices);
    for (size_t t = 0; st && t < model.textures.size(); ++t) {
        gpu.textures.emplace_back();
        st = s.uploadTexture(model.textures[t], gpu.textures.back());
    }
    if (!st) return cleanup(st);

    const VkDescriptorPoolSize size{VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, static_cast<uint32_t>(materialCount)};
    VkDescriptorPoolCreateInfo poolInfo{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
    poolInfo.maxSets = static_cast<uint32_t>(materialCount);
    poolInfo.poolSizeCount = 1;
    poolInfo.pPoolSizes = &size;
    if (VkResult r = vkCreateDescriptorPool(s.device, &poolInfo, nullptr, &gpu.pool); r != VK_SUCCESS)
        return cleanup(detail::vkFailure("vkCreateDescriptorPool", r, __FILE__, __LINE__));
    for (size_t m = 0; m < materialCount; ++m) {
        GpuModel::Material material;
        int32_t texture = -1;
        if (m < model.materials.size()) {
            material.baseColor = model.materials[m].baseColor;
            texture = model.materials[m].baseColorTexture;
        }
        VkDescriptorSetAllocateInfo alloc{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
        alloc.descriptorPool = gpu.pool;
        alloc.descriptorSetCount = 1;
        alloc.pSetLayouts = &s.materialSetLayout;
        if (VkResult r = vkAllocateDescriptorSets(s.device, &alloc, &material.set); r != VK_SUCCESS)
            return cleanup(detail::vkFailure("vkAllocateDescriptorSets", r, __FILE__, __LINE__));
        const VkDescriptorImageInfo imageInfo{s.sampler, texture >= 0 ? gpu.textures[texture].view : s.whiteTexture.view,
                                              VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL};
        VkWriteDescriptorSet write{VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET};
        write.dstSet = material.set;
        write.descriptorCount = 1;
        write.descriptorType = VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER;
        write.pImageInfo = &imageInfo;
        vkUpdateDescriptorSets(s.device, 1, &write, 0, nullptr);
        gpu.materials.push_back(material);
    }
    s.models.push_back(std::move(gpu));
    s.modelSources.push_back(std::make_shared<const avatars::AvatarModel>(model));
    return ModelId{static_cast<uint32_t>(s.models.size())};
}

core::Result<InstanceId> Renderer::addInstance(ModelId model) {
    Impl& s = *impl_;
    using R = core::Result<InstanceId>;
    if (model.value == 0 || model.value > s.models.size())
        return R::failure("addInstance: invalid ModelId " + std::to_string(model.value));
    if (s.recording) return R::failure("addInstance inside a frame (call it between frames)");
    const GpuModel& m = s.models[model.value - 1];
    GpuInstance instance;
    instance.model = model.value - 1;
    instance.paletteOffset = static_cast<uint32_t>(s.palettes.size());
    instance.paletteSize = m.paletteSize;
    core::Status st = s.ensurePaletteCapacity(instance.paletteOffset + instance.paletteSize);
    if (!st) return R::failure("addInstance: " + st.message());
    s.palettes.resize(s.palettes.size() + instance.paletteSize, glm::mat4(1.0f));
    s.instances.push_back(instance);
    return InstanceId{static_cast<uint32_t>(s.instances.size())};
}

uint32_t Renderer::paletteSize(InstanceId instance) const {
    if (instance.value == 0 || instance.value > impl_->instances.size()) return 0;
    return impl_->instances[instance.value - 1].paletteSize;
}

core::Status Renderer::setPalette(InstanceId instance, std::span<const glm::mat4> palette) {
    Impl& s = *impl_;
    if (instance.value == 0 || instance.value > s.instances.size())
        return core::Status::error("setPalette: invalid InstanceId " + std::to_string(instance.value));
    const GpuInstance& inst = s.instances[instance.value - 1];
    if (palette.size() != inst.paletteSize)
        return core::Status::error("setPalette: instance " + std::to_string(instance.value) + " of model '" +
                                   s.models[inst.model].name + "' takes " + std::to_string(inst.paletteSize) +
                                   " matrices, got " + std::to_string(palette.size()));
    std::copy(palette.begin(), palette.end(), s.palettes.begin() + inst.paletteOffset);
    return core::Status::ok();
}

void Renderer::setTint(InstanceId instance, const glm::vec4& tint) {
    if (instance.value == 0 || instance.value > impl_->instances.size()) return;
    impl_->instances[instance.value - 1].tint = tint;
}

void Renderer::setVisible(InstanceId instance, bool visible) {
    if (instance.value == 0 || instance.value > impl_->instances.size()) return;
    impl_->instances[instance.value - 1].visible = visible;
}

void Renderer::setViewMask(InstanceId instance, uint32_t mask) {
    if (instance.value == 0 || instance.value > impl_->instances.size()) return;
    impl_->instances[instance.value - 1].viewMask = mask;
}

// ---------------------------------------------------------------------------------------------
// Targets

core::Result<TargetId> Renderer::registerTargetImages(VkFormat format, VkExtent2D extent, std::span<const VkImage> images,
                                                      uint32_t arrayLayer) {
    Impl& s = *impl_;
    using R = core::Result<TargetId>;
    if (images.empty()) return R::failure("registerTargetImages: no images");
    if (extent.width == 0 || extent.height == 0)
        return R::failure("registerTargetImages: extent " + std::to_string(extent.width) + "x" +
                          std::to_string(extent.height) + " is empty");
    for (size_t i = 0; i < images.size(); ++i)
        if (images[i] == VK_NULL_HANDLE) return R::failure("registerTargetImages: images[" + std::to_string(i) + "] is null");
    auto pipelines = s.pipelinesFor(format);
    if (!pipelines) return R::failure("registerTargetImages: " + pipelines.message());
    Target t;
    t.format = format;
    t.extent = extent;
    t.pipelines = pipelines.value();
    t.arrayLayer = arrayLayer;
    t.images.assign(images.begin(), images.end());
    core::Status st = s.createAttachments(extent, format, t.depth, t.msaa);
    for (size_t i = 0; st && i < images.size(); ++i) {
        VkImageViewCreateInfo view{VK_STRUCTURE_TYPE_IMAGE_VIEW_CREATE_INFO};
        view.image = images[i];
        view.viewType = VK_IMAGE_VIEW_TYPE_2D;
        view.format = format;
        view.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, arrayLayer, 1};
        VkImageView v = VK_NULL_HANDLE;
        if (VkResult r = vkCreateImageView(s.device, &view, nullptr, &v); r != VK_SUCCESS)
            st = detail::vkFailure("vkCreateImageView", r, __FILE__, __LINE__);
        else
            t.views.push_back(v);
    }
    if (!st) {
        for (VkImageView v : t.views) vkDestroyImageView(s.device, v, nullptr);
        s.destroyImage(t.depth);
        s.destroyImage(t.msaa);
        return R::failure("registerTargetImages: " + st.message());
    }
    t.alive = true;
    s.targets.push_back(std::move(t));
    return TargetId{static_cast<uint32_t>(s.targets.size())};
}

core::Result<TargetId> Renderer::createOffscreenTarget(VkExtent2D extent, uint32_t imageCount, VkFormat format) {
    Impl& s = *impl_;
    using R = core::Result<TargetId>;
    if (!isReadableFormat(format))
        return R::failure("createOffscreenTarget: format " + std::to_string(int(format)) +
                          " is not one of R8G8B8A8/B8G8R8A8 UNORM/SRGB");
    if (imageCount == 0) return R::failure("createOffscreenTarget: imageCount is 0");
    if (extent.width == 0 || extent.height == 0) return R::failure("createOffscreenTarget: empty extent");
    std::vector<Image> owned(imageCount);
    std::vector<VkImage> handles;
    core::Status st;
    for (uint32_t i = 0; st && i < imageCount; ++i) {
        st = s.createImage(format, extent, VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT | VK_IMAGE_USAGE_TRANSFER_SRC_BIT,
                           VK_IMAGE_ASPECT_COLOR_BIT, owned[i]);
        handles.push_back(owned[i].image);
    }
    // Same contract as external images: they rest in COLOR_ATTACHMENT_OPTIMAL.
    if (st)
        st = s.submitOnce([&](VkCommandBuffer cmd) {
            for (const Image& image : owned)
                imageBarrier(cmd, image.image, VK_IMAGE_ASPECT_COLOR_BIT, VK_PIPELINE_STAGE_2_NONE, VK_ACCESS_2_NONE,
                             VK_PIPELINE_STAGE_2_COLOR_ATTACHMENT_OUTPUT_BIT, VK_ACCESS_2_COLOR_ATTACHMENT_WRITE_BIT,
                             VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL);
        });
    const auto fail = [&](const core::Status& why) -> R {
        for (Image& i : owned) s.destroyImage(i);
        return R::failure("createOffscreenTarget: " + why.message());
    };
    if (!st) return fail(st);
    auto id = registerTargetImages(format, extent, handles);
    if (!id) return fail(id.status());
    Target& t = s.targets[id->value - 1];
    t.owned = true;
    for (Image& i : owned) {
        vkDestroyImageView(s.device, i.view, nullptr);  // the target made its own views
        i.view = VK_NULL_HANDLE;
    }
    t.ownedImages = std::move(owned);
    t.readback.resize(imageCount);
    t.readbackSerial.assign(imageCount, 0);
    for (uint32_t i = 0; i < imageCount; ++i) {
        st = s.createBuffer(VkDeviceSize(extent.width) * extent.height * 4, VK_BUFFER_USAGE_TRANSFER_DST_BIT, true,
                            t.readback[i]);
        if (!st) {
            (void)unregisterTarget(id.value());
            return R::failure("createOffscreenTarget: " + st.message());
        }
    }
    return id;
}

core::Status Renderer::unregisterTarget(TargetId target) {
    Impl& s = *impl_;
    if (target.value == 0 || target.value > s.targets.size() || !s.targets[target.value - 1].alive)
        return core::Status::error("unregisterTarget: invalid TargetId " + std::to_string(target.value));
    if (s.recording) return core::Status::error("unregisterTarget inside a frame");
    PS_VK_CHECK(vkDeviceWaitIdle(s.device));
    Target& t = s.targets[target.value - 1];
    for (VkImageView v : t.views) vkDestroyImageView(s.device, v, nullptr);
    for (Image& i : t.ownedImages) s.destroyImage(i);
    for (Buffer& b : t.readback) s.destroyBuffer(b);
    s.destroyImage(t.depth);
    s.destroyImage(t.msaa);
    t = Target{};  // stays in the list so other ids keep their meaning
    return core::Status::ok();
}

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

void Renderer::Impl::recordView(VkImage colorImage, uint32_t colorLayer, VkImageView colorView,
                                VkImageLayout colorLayout, VkImageLayout finalLayout, VkExtent2D extent,
                                const Image& depth, const Image& msaa, const PipelineSet& pipelines,
                                const ViewParams& view, const VkRect2D* area) {
    VkCommandBuffer cmd = frames[frameSlot].cmd;
    currentViewMask = view.viewMask;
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

    const VkRect2D scissor = area ? *area : VkRect2D{{0, 0}, extent};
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

    const glm::mat4 viewProj = view.proj * view.view;
    const glm::vec4 noClip(0.0f, 0.0f, 0.0f, 1.0f);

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
