#include "pipeline_cache.hpp"
#include "renderer_impl.hpp"
#include "shaders.hpp"

#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstring>

namespace posesynth::render {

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
    imageBarrier(cmd, image, VkImageSubresourceRange{aspect, 0, 1, layer, 1}, srcStage, srcAccess, dstStage, dstAccess,
                 oldLayout, newLayout);
}

void imageBarrier(VkCommandBuffer cmd, VkImage image, const VkImageSubresourceRange& range,
                  VkPipelineStageFlags2 srcStage, VkAccessFlags2 srcAccess, VkPipelineStageFlags2 dstStage,
                  VkAccessFlags2 dstAccess, VkImageLayout oldLayout, VkImageLayout newLayout) {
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
    barrier.subresourceRange = range;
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
    PS_VK_CHECK(vkCreateGraphicsPipelines(device, pipelineCache, 1, &info, nullptr, &out));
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
        for (VkPipeline p : {set.avatar, set.avatarBlend, set.floor, set.mirrorMark, set.mirrorSurface, set.panel})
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
    if (s) s = createPipeline(colorFormat, modules[6], modules[7], false, VK_PRIMITIVE_TOPOLOGY_TRIANGLE_STRIP, false,
                              true, set.panel);
    if (!s) return fail(s);
    pipelineSets.push_back(set);
    return static_cast<uint32_t>(pipelineSets.size() - 1);
}

// ---------------------------------------------------------------------------------------------
// Creation

// Sample count, depth/stencil format and timestamp support of this device.
core::Status Renderer::Impl::chooseDeviceFeatures() {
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
    return core::Status::ok();
}

core::Status Renderer::Impl::init() {
    device = context->device();
    if (options.framesInFlight < 1 || options.framesInFlight > kMaxFramesInFlight)
        return core::Status::error("RendererOptions::framesInFlight must be 1.." + std::to_string(kMaxFramesInFlight) +
                                   ", got " + std::to_string(options.framesInFlight));

    PS_TRY(chooseDeviceFeatures());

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

    const std::span<const uint32_t> code[8] = {shaders::skinnedVert(), shaders::skinnedFrag(), shaders::floorVert(),
                                               shaders::floorFrag(),   shaders::mirrorVert(),  shaders::mirrorFrag(),
                                               shaders::panelVert(),   shaders::panelFrag()};
    for (size_t i = 0; i < 8; ++i) {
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
    bool loaded = false;
    pipelineCache = loadPipelineCache(device, context->deviceProperties(), options.pipelineCacheFile, loaded);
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
    destroyPanelResources();
    for (PipelineSet& p : pipelineSets)
        for (VkPipeline pipeline : {p.avatar, p.avatarBlend, p.floor, p.mirrorMark, p.mirrorSurface, p.panel})
            if (pipeline) vkDestroyPipeline(device, pipeline, nullptr);
    if (core::Status s = savePipelineCache(device, pipelineCache, options.pipelineCacheFile); !s)
        context->log(MessageSeverity::Warning, s.message());
    if (pipelineCache) vkDestroyPipelineCache(device, pipelineCache, nullptr);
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

}  // namespace posesynth::render
