// render::Renderer, scene content: models (meshes, materials, textures uploaded once), instances
// and their palettes, and render targets (external images and offscreen ones).
#include "renderer_impl.hpp"

#include <algorithm>
#include <cstring>

namespace posesynth::render {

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

}  // namespace posesynth::render
