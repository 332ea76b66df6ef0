#include "loop/scene.hpp"

#include "posesynth/app/avatar_options.hpp"

#include "posesynth/avatars/gltf.hpp"
#include "posesynth/avatars/procedural.hpp"
#include "posesynth/core/clock.hpp"

#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <iostream>

namespace posesynth::app {

namespace {

uint32_t viewMaskOf(const config::AvatarSpec::Views& v) {
    return (v.eyes ? kEyeViews : 0u) | (v.spectator ? kSpectatorViews : 0u) | (v.mirror ? kMirrorViews : 0u);
}

// The skin joints that follow `headNode` or a node below it.
std::vector<uint32_t> skinJointsBelow(const avatars::AvatarModel& model, int32_t headNode) {
    std::vector<uint32_t> out;
    for (uint32_t k = 0; k < model.skinJoints.size(); ++k) {
        for (int32_t n = int32_t(model.skinJoints[k].node); n >= 0; n = model.nodes[size_t(n)].parent)
            if (n == headNode) {
                out.push_back(k);
                break;
            }
    }
    return out;
}

render::ContextHooks xrHooks(const xr::VulkanRequirements& req, xr::Context* x) {
    render::ContextHooks hooks;
    auto pick = [x](VkInstance instance) {
        auto device = x->physicalDevice(instance);
        return device ? device.value() : VkPhysicalDevice{VK_NULL_HANDLE};
    };
    if (req.api == xr::GraphicsApi::VulkanEnable2) {
        hooks.createInstance = [x](const VkInstanceCreateInfo& info, VkInstance* instance) {
            return x->createVulkanInstance(info, instance) ? VK_SUCCESS : VK_ERROR_INITIALIZATION_FAILED;
        };
        hooks.pickPhysicalDevice = pick;
        hooks.createDevice = [x](VkPhysicalDevice physical, const VkDeviceCreateInfo& info, VkDevice* device) {
            return x->createVulkanDevice(physical, info, device) ? VK_SUCCESS : VK_ERROR_INITIALIZATION_FAILED;
        };
    } else if (req.api == xr::GraphicsApi::VulkanEnable) {
        hooks.pickPhysicalDevice = pick;
    }
    return hooks;
}

}  // namespace

// ---- Graphics ---------------------------------------------------------------------------------

render::ContextOptions Graphics::vulkanOptions(const xr::VulkanRequirements* req, xr::Context* xr) const {
    render::ContextOptions ro;
    ro.validation = env_.options.validation;
    ro.windowSupport = env_.options.window;
    if (req) {
        ro.instanceExtensions = req->instanceExtensions;
        ro.deviceExtensions = req->deviceExtensions;
        ro.hooks = xrHooks(*req, xr);
    }
    return ro;
}

int Graphics::setUp(const xr::VulkanRequirements* req, xr::Context* xr) {
    auto vk = render::Context::create(vulkanOptions(req, xr));
    if (!vk) {
        env_.err << "Vulkan: " << vk.message() << '\n';
        if (xr && !xr->lastErrorMessage().empty()) env_.err << "OpenXR: " << xr->lastErrorMessage() << '\n';
        return env_.fail("error: Vulkan");
    }
    vulkan_ = std::move(vk.value());
    env_.out << "Vulkan: " << vulkan_->deviceProperties().deviceName
             << (env_.options.validation ? " (validation on)" : "") << '\n';
    render::RendererOptions rendererOptions;
    rendererOptions.pipelineCacheFile = render::defaultPipelineCacheFile();
    auto renderer = render::Renderer::create(*vulkan_, rendererOptions);
    if (!renderer) {
        env_.err << "renderer: " << renderer.message() << '\n';
        return env_.fail("error: renderer");
    }
    renderer_ = std::move(renderer.value());
    if (xr) xr->setGraphicsRebuild([this, xr] { return rebuild(*xr); });
    return kExitOk;
}

core::Result<xr::VulkanBinding> Graphics::rebuild(xr::Context& xr) {
    auto req = xr.vulkanRequirements();
    if (!req) return req.status();
    auto vk = render::Context::create(vulkanOptions(&req.value(), &xr));
    if (!vk) return core::Status::error("Vulkan: " + vk.message());
    if (auto s = renderer_->moveToContext(*vk.value()); !s) return s;
    validationErrorsBefore_ += vulkan_->validationErrors();
    vulkan_ = std::move(vk.value());
    return xr::VulkanBinding{vulkan_->instance(), vulkan_->physicalDevice(), vulkan_->device(), vulkan_->queueFamily(),
                             0};
}

void Graphics::warmUp(const xr::Context* xr) {
    if (!renderer_) return;
    std::vector<VkFormat> formats{VK_FORMAT_R8G8B8A8_SRGB};  // spectator and capture targets
    if (xr && xr->swapchains()[0].format != formats[0]) formats.push_back(xr->swapchains()[0].format);
    if (auto s = renderer_->warmUp(formats); !s) env_.err << "renderer: " << s.message() << '\n';
}

bool Graphics::waitForPreviousFrame() {
    const int64_t t0 = core::monotonicNs();
    if (auto s = renderer_ ? renderer_->waitForPreviousFrame() : core::Status::ok(); !s) {
        env_.err << "renderer: " << s.message() << '\n';
        env_.fail("error: renderer");
        return false;
    }
    idleWaitMs_ = core::msSince(t0);
    return true;
}

void Graphics::finish() {
    if (renderer_) renderer_->waitIdle();
    if (vulkan_) env_.stats.validationErrors = validationErrorsBefore_ + vulkan_->validationErrors();
}

void Graphics::reportValidation() const {
    if (vulkan_ && vulkan_->validationErrors() > 0)
        env_.err << "Vulkan validation: " << vulkan_->validationErrors()
                 << " error(s); first: " << vulkan_->firstValidationError() << '\n';
}

// ---- Scene ------------------------------------------------------------------------------------

void Scene::setUpBackdrop(render::Renderer& renderer) {
    const config::SceneSpec& scene = env_.experiment->scene;
    render::SceneParams params;
    params.floorGrid = scene.floorGrid;
    params.clearColor = glm::vec4(scene.background[0], scene.background[1], scene.background[2], 1.0f);
    renderer.setScene(params);
    if (scene.mirror.enabled) {
        mirror_.enabled = true;
        mirror_.center = scene.mirror.center;
        mirror_.normal = scene.mirror.normal;
        mirror_.halfSize = {scene.mirror.width * 0.5f, scene.mirror.height * 0.5f};
        renderer.setMirror(mirror_);
        if (!scene.mirror.follow.empty()) {
            mirrorRig_ = env_.experiment->graph.findRig(scene.mirror.follow);
            if (mirrorRig_) mirrorFollow_.emplace(scene.mirror.center);
            const core::Vec3& c = scene.mirror.center;
            env_.out << "mirror: follows user " << scene.mirror.follow << ", its centre at [" << c.x << ", " << c.y
                     << ", " << c.z << "] m from the floor below the head\n";
        }
    }
}

void Scene::followMirror(render::Renderer& renderer, double experimentTime) {
    if (!mirrorFollow_ || !mirrorRig_) return;
    mirrorFollow_->update(env_.experiment->graph.rig(*mirrorRig_), experimentTime);
    mirror_.center = mirrorFollow_->center();
    renderer.setMirror(mirror_);
}

int Scene::setUp(render::Renderer& renderer) {
    setUpBackdrop(renderer);
    Mannequins mannequins;
    for (const config::AvatarSpec& spec : env_.experiment->avatars)
        if (const int s = addAvatar(renderer, spec, mannequins); s != kExitOk) return s;
    const config::SceneSpec& scene = env_.experiment->scene;
    env_.out << "scene: " << avatars_.size() << " avatar(s)" << (scene.mirror.enabled ? ", mirror" : "")
             << (scene.floorGrid ? ", floor grid" : "") << '\n';
    return kExitOk;
}

// The avatar's model: its file, or (when it cannot be loaded or mapped) the mannequin of its layout.
int Scene::loadModel(render::Renderer& renderer, const config::AvatarSpec& spec, const core::LayoutPtr& layout,
                     Mannequins& mannequins, Avatar& a, render::ModelId& modelId) {
    if (spec.model != "mannequin") {
        // A model that cannot be loaded or mapped comes back as the mannequin, with the reason.
        avatars::LoadedAvatar loaded = avatars::loadAvatarOrMannequin(spec.modelPath, avatarLoadOptions(spec, layout));
        if (loaded.fallback)
            env_.err << "warning: " << loaded.message << "\n  the avatar of Pose '" << spec.pose
                     << "' falls back to the mannequin\n";
        else
            for (const std::string& w : loaded.model.warnings)
                env_.err << "warning: avatar of Pose '" << spec.pose << "': " << w << '\n';
        auto shared = std::make_shared<const avatars::AvatarModel>(std::move(loaded.model));
        auto id = renderer.addModel(*shared);
        if (id) {
            a.model = shared;
            modelId = id.value();
        } else {
            env_.err << spec.modelPath << ": " << id.message() << "\n  the avatar of Pose '" << spec.pose
                     << "' falls back to the mannequin\n";
        }
    }
    if (a.model) return kExitOk;
    auto& entry = mannequins[layout.get()];
    if (!entry.first) {
        entry.first = std::make_shared<const avatars::AvatarModel>(avatars::makeMannequin(layout));
        auto id = renderer.addModel(*entry.first);
        if (!id) {
            env_.err << "renderer: " << id.message() << '\n';
            return env_.fail("error: renderer");
        }
        entry.second = id.value();
    }
    a.model = entry.first;
    modelId = entry.second;
    return kExitOk;
}

int Scene::addAvatar(render::Renderer& renderer, const config::AvatarSpec& spec, Mannequins& mannequins) {
    const core::Graph& graph = env_.experiment->graph;
    const auto pose = graph.findPose(spec.pose);
    if (!pose) return kExitOk;  // the loader checked the name
    const core::LayoutPtr layout = graph.pose(*pose).layout;
    Avatar a;
    a.pose = *pose;
    render::ModelId modelId;
    if (const int s = loadModel(renderer, spec, layout, mannequins, a, modelId); s != kExitOk) return s;
    auto instance = renderer.addInstance(modelId);
    if (!instance) {
        env_.err << "renderer: " << instance.message() << '\n';
        return env_.fail("error: renderer");
    }
    a.instance = instance.value();
    a.poser = std::make_unique<avatars::AvatarPoser>(*a.model);
    a.palette.resize(std::max<size_t>(1, a.poser->paletteSize()), glm::mat4(1.0f));
    renderer.setTint(a.instance, glm::vec4(spec.tint[0], spec.tint[1], spec.tint[2], spec.tint[3]));
    renderer.setVisible(a.instance, spec.visible);
    a.visible = spec.visible;
    renderer.setViewMask(a.instance, viewMaskOf(spec.views));
    if (spec.firstPerson && spec.views.eyes)
        if (const int s = addEyeInstance(renderer, spec, layout, modelId, a); s != kExitOk) return s;
    avatars_.push_back(std::move(a));
    return kExitOk;
}

// first_person: the eyes see the body without its head; the spectator and the mirror see it whole.
int Scene::addEyeInstance(render::Renderer& renderer, const config::AvatarSpec& spec, const core::LayoutPtr& layout,
                          render::ModelId modelId, Avatar& a) {
    const auto head = layout->findJoint("Head");
    if (head && *head < a.model->nodeOfJoint.size()) a.headNode = a.model->nodeOfJoint[*head];
    if (a.headNode < 0) {
        env_.err << env_.experiment->file << ": warning: avatar of Pose '" << spec.pose
                 << "': first_person needs a joint 'Head' mapped onto the model; the eyes see it whole\n";
        return kExitOk;
    }
    auto eye = renderer.addInstance(modelId);
    if (!eye) {
        env_.err << "renderer: " << eye.message() << '\n';
        return env_.fail("error: renderer");
    }
    a.eyeInstance = eye.value();
    a.eyePalette = a.palette;
    a.headSkinJoints = skinJointsBelow(*a.model, a.headNode);
    renderer.setTint(a.eyeInstance, glm::vec4(spec.tint[0], spec.tint[1], spec.tint[2], spec.tint[3]));
    renderer.setVisible(a.eyeInstance, spec.visible);
    renderer.setViewMask(a.eyeInstance, kEyeViews);
    renderer.setViewMask(a.instance, viewMaskOf(spec.views) & ~kEyeViews);
    return kExitOk;
}

void Scene::pose(render::Renderer& renderer, const PoseVisibility* visibility, double experimentTime) {
    followMirror(renderer, experimentTime);
    const core::Graph& graph = env_.experiment->graph;
    for (Avatar& a : avatars_) {
        const bool hidden = visibility && visibility->poseHidden(a.pose);
        if (hidden != a.hidden) {
            a.hidden = hidden;
            renderer.setVisible(a.instance, a.visible && !hidden);
            if (a.eyeInstance.value) renderer.setVisible(a.eyeInstance, a.visible && !hidden);
        }
        a.poser->computePalette(graph.pose(a.pose), a.palette);
        renderer.setPalette(a.instance, a.palette);
        if (a.eyeInstance.value) {
            // Collapse the head onto the head joint's position: zero-area triangles draw nothing.
            std::copy(a.palette.begin(), a.palette.end(), a.eyePalette.begin());
            const glm::vec3 at(a.poser->nodeWorld()[size_t(a.headNode)][3]);
            const glm::mat4 collapse =
                glm::translate(glm::mat4(1.0f), at) * glm::scale(glm::mat4(1.0f), glm::vec3(0.0f));
            for (uint32_t k : a.headSkinJoints) a.eyePalette[k] = collapse;
            renderer.setPalette(a.eyeInstance, a.eyePalette);
        }
    }
}

// ---- Spectator --------------------------------------------------------------------------------

int Spectator::setUp(render::Renderer& renderer) {
    const RunOptions& o = env_.options;
    const config::SceneSpec& scene = env_.experiment->scene;
    if (o.window || !o.captureDir.empty()) {
        const float aspect = float(o.spectatorWidth) / float(o.spectatorHeight);
        fov_ = render::symmetricFov(glm::radians(scene.spectatorFovDegrees), aspect);
        place(scene.spectatorPosition, scene.spectatorTarget);
        if (!scene.spectatorFollow.empty()) {
            followRig_ = env_.experiment->graph.findRig(scene.spectatorFollow);
            if (followRig_) follow_.emplace(scene.spectatorPosition, scene.spectatorTarget);
            env_.out << "spectator: follows user " << scene.spectatorFollow << " at an offset of ["
                     << scene.spectatorPosition.x << ", " << scene.spectatorPosition.y << ", "
                     << scene.spectatorPosition.z << "] m from the floor below the head\n";
        }
    }
    if (!o.captureDir.empty()) {
        auto t = renderer.createOffscreenTarget({o.spectatorWidth, o.spectatorHeight}, 1);
        if (!t) {
            env_.err << "renderer: " << t.message() << '\n';
            return kExitFailure;
        }
        target_ = t.value();
    }
    return kExitOk;
}

void Spectator::place(const core::Vec3& position, const core::Vec3& target) {
    view_ = render::makeViewParams(render::lookAt(position, target), fov_, 0.05f, 100.0f);
    view_.viewMask = kSpectatorViews;
    view_.mirrorViewMask = kMirrorViews;
}

void Spectator::follow(double experimentTime) {
    if (!follow_ || !followRig_) return;
    follow_->update(env_.experiment->graph.rig(*followRig_), experimentTime);
    place(follow_->position(), follow_->target());
}

}  // namespace posesynth::app
