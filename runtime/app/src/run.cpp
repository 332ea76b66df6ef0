#include "posesynth/app/run.hpp"

#include "posesynth/app/cli.hpp"
#include "posesynth/app/clip_user.hpp"
#include "posesynth/app/frame_stats.hpp"
#include "posesynth/app/pose_csv.hpp"
#include "posesynth/avatars/gltf.hpp"
#include "posesynth/avatars/poser.hpp"
#include "posesynth/avatars/procedural.hpp"
#include "posesynth/config/experiment.hpp"
#include "posesynth/render/renderer.hpp"
#include "posesynth/xr/context.hpp"
#include "posesynth/xr/runtimes.hpp"

#include <glm/gtc/matrix_transform.hpp>

#include <malloc.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <thread>

namespace posesynth::app {

namespace {

using Clock = std::chrono::steady_clock;
const Clock::time_point kProcessStart = Clock::now();  // static init: close enough to exec

std::atomic<bool> gInterrupted{false};

extern "C" void onInterrupt(int) { gInterrupted.store(true); }

double msSince(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

int64_t monotonicNs() {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return int64_t(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

// Sets an environment variable unless the user set it already (their value wins).
void setDefaultEnv(const char* name, const std::string& value) {
    if (!std::getenv(name)) setenv(name, value.c_str(), 1);
}

xr::CalibrateGesture gestureFromName(const std::string& name) {
    if (name == "menu") return xr::CalibrateGesture::MenuClick;
    if (name == "both_triggers") return xr::CalibrateGesture::BothTriggers;
    if (name == "none") return xr::CalibrateGesture::None;
    return xr::CalibrateGesture::BothPrimary;
}

// View-mask bits: headset eyes, and the spectator camera (captures, window).
constexpr uint32_t kEyeViews = 1u;
constexpr uint32_t kSpectatorViews = 2u;

// One avatar in the scene: the Pose that drives it, its model and poser, its renderer instance.
// A first-person avatar has a second instance for the eyes whose head is collapsed to a point.
struct SceneAvatar {
    size_t pose = 0;
    std::shared_ptr<const avatars::AvatarModel> model;
    std::unique_ptr<avatars::AvatarPoser> poser;
    render::InstanceId instance;
    std::vector<glm::mat4> palette;
    render::InstanceId eyeInstance;       // first person only
    std::vector<glm::mat4> eyePalette;    // the palette with headSkinJoints collapsed
    std::vector<uint32_t> headSkinJoints; // skin joints on the head node or below it
    int32_t headNode = -1;
};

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

struct ClipRig {
    size_t rig = 0;
    ClipUser user;
};

// The per-eye render targets registered from the runtime's swapchains.
struct EyeTargets {
    std::array<render::TargetId, 2> target{};
    uint32_t generation = UINT32_MAX;
    VkExtent2D extent{0, 0};
};

render::FovAngles toFov(const xr::Fov& f) { return {f.angleLeft, f.angleRight, f.angleUp, f.angleDown}; }

std::string framePath(const std::string& dir, uint64_t frame, const char* what) {
    char name[64];
    std::snprintf(name, sizeof name, "frame_%06llu_%s.png", static_cast<unsigned long long>(frame), what);
    return (std::filesystem::path(dir) / name).string();
}

class Runner {
public:
    Runner(const RunOptions& o, std::ostream& out, std::ostream& err) : o_(o), out_(out), err_(err) {}

    int run() {
        mallopt(M_TRIM_THRESHOLD, 1 << 30);  // lavapipe: keep glibc from returning per-frame memory
        const int setup = setUp();
        int status = setup;
        if (setup == kExitOk) status = loop();
        finish(status);
        return status;
    }

private:
    // ---- set-up --------------------------------------------------------------------------
    int setUp() {
        auto loaded = config::loadExperimentFile(o_.file);
        size_t errors = 0;
        for (const config::Diagnostic& d : loaded.diagnostics) {
            err_ << d.format() << '\n';
            errors += d.severity == config::Diagnostic::Severity::Error;
        }
        if (!loaded.ok()) {
            err_ << o_.file << ": " << errors << " error(s); nothing run\n";
            stats_.exitReason = "error: experiment file";
            return kExitFailure;
        }
        experiment_ = std::make_unique<config::Experiment>(std::move(*loaded.experiment));
        name_ = experiment_->name.empty() ? o_.file : experiment_->name;

        if (const int s = chooseRuntime(); s != kExitOk) return s;
        if (const int s = setUpUsers(); s != kExitOk) return s;
        if (const int s = setUpXrAndVulkan(); s != kExitOk) return s;
        if (const int s = setUpScene(); s != kExitOk) return s;
        if (!o_.recordFile.empty()) {
            std::error_code ec;
            if (auto parent = std::filesystem::path(o_.recordFile).parent_path(); !parent.empty())
                std::filesystem::create_directories(parent, ec);
            std::vector<size_t> all(experiment_->graph.poseCount());
            for (size_t i = 0; i < all.size(); ++i) all[i] = i;
            recorder_ = std::make_unique<PoseCsvWriter>(o_.recordFile, experiment_->graph, std::move(all));
            if (!recorder_->ok()) {
                err_ << "--record: " << recorder_->error() << '\n';
                stats_.exitReason = "error: record file";
                return kExitFailure;
            }
        }
        if (!o_.captureDir.empty()) {
            std::error_code ec;
            std::filesystem::create_directories(o_.captureDir, ec);
            if (ec) {
                err_ << "--capture: cannot create " << o_.captureDir << ": " << ec.message() << '\n';
                stats_.exitReason = "error: capture directory";
                return kExitFailure;
            }
        }
        return kExitOk;
    }

    int chooseRuntime() {
        std::string wanted = o_.runtime;
        bool fromCommandLine = !wanted.empty();
        if (wanted.empty()) wanted = experiment_->xr.runtime;
        if (wanted.empty() && o_.headless) wanted = "sim";
        if (!wanted.empty()) {
            auto selected = xr::selectRuntime(wanted);
            if (!selected) {
                err_ << (fromCommandLine ? "--runtime: " : experiment_->file + ": [xr] runtime: ") << selected.message()
                     << "\nrun 'posesynth runtimes' to list the runtimes of this machine\n";
                stats_.exitReason = "error: unknown runtime";
                return fromCommandLine ? kExitUsage : kExitFailure;
            }
            runtime_ = selected.value();
        } else if (auto active = xr::activeRuntimeManifest()) {
            runtime_.name = active->stem().string();
            runtime_.manifest = *active;
        } else {
            err_ << "no OpenXR runtime is active on this machine\n"
                 << "  run with a headset runtime: posesynth run FILE --runtime NAME|MANIFEST (see 'posesynth runtimes')\n"
                 << "  or without a headset:       posesynth run FILE --headless\n";
            stats_.exitReason = "error: no runtime";
            return kExitFailure;
        }
        // Our simulated runtime takes its device motion and clock from the environment.
        if (runtime_.name == "sim") {
            for (const config::UserSpec& u : experiment_->users)
                if (u.source == config::UserSpec::Source::Headset && !u.headlessMotion.empty())
                    setDefaultEnv("POSESYNTH_SIM_MOTION", u.headlessMotion);
            if (o_.headless && !o_.realtime) setDefaultEnv("POSESYNTH_SIM_FIXED_STEP", "1");
        }
        out_ << "runtime: " << runtime_.name << " (" << runtime_.manifest.string() << ")\n";
        return kExitOk;
    }

    int setUpUsers() {
        core::Graph& graph = experiment_->graph;
        for (const config::UserSpec& u : experiment_->users) {
            const auto rig = graph.findRig(u.name);
            if (!rig) continue;
            if (u.source == config::UserSpec::Source::Headset) {
                headsetRig_ = *rig;
                out_ << "user " << u.name << " wears the headset\n";
            } else if (u.source == config::UserSpec::Source::Clip) {
                auto clip = *ClipUser::forUser(u);  // a clip user always has one
                if (!clip) {
                    err_ << experiment_->file << ": user '" << u.name << "': " << clip.message() << '\n';
                    stats_.exitReason = "error: user clip";
                    return kExitFailure;
                }
                out_ << "user " << u.name << " replays " << clip->describe() << '\n';
                clipRigs_.push_back({*rig, std::move(clip.value())});
            }
        }
        for (size_t c = 0; c < graph.converterCount(); ++c) {
            core::Converter& conv = graph.converter(c);
            if (headsetRig_ && conv.rigName() == graph.rigName(*headsetRig_) && conv.parameter("calibrate"))
                calibrating_.push_back(&conv);
        }
        return kExitOk;
    }

    int setUpXrAndVulkan() {
        xr::ContextOptions xo;
        xo.applicationName = "PoseSynth";
        xo.binds.trackers = experiment_->xr.trackers;
        xo.binds.handJoints = experiment_->xr.handTracking;
        xo.binds.calibrate = gestureFromName(experiment_->xr.calibrateButton);
        const std::string& space = experiment_->xr.floorSpace;
        xo.floorSpace = space == "local_floor" ? xr::FloorSpace::LocalFloor
                        : space == "stage"     ? xr::FloorSpace::Stage
                        : space == "local"     ? xr::FloorSpace::LocalEstimate
                                               : xr::FloorSpace::Auto;
        for (const auto& [roleName, bindName] : experiment_->xr.trackerBinds) {
            const auto role = xr::trackerRoleFromName(roleName);
            if (!role) {
                std::string roles;
                for (size_t r = 0; r < xr::kTrackerRoleCount; ++r)
                    roles += std::string(r ? ", " : "") + std::string(xr::trackerRoleName(static_cast<xr::TrackerRole>(r)));
                err_ << experiment_->xr.trackerBindsWhere.file << ":" << experiment_->xr.trackerBindsWhere.line
                     << ": error: [xr] tracker_binds: unknown tracker role '" << roleName << "'\n  hint: roles: " << roles << '\n';
                stats_.exitReason = "error: experiment file";
                return kExitFailure;
            }
            xo.binds.trackerBinds[static_cast<size_t>(*role)] =
                bindName == "none" ? core::BindPoint::Invalid : *core::bindFromName(bindName);
        }
        auto xrc = xr::Context::create(xo);
        if (!xrc) {
            err_ << xrc.message() << '\n';
            stats_.exitReason = "error: runtime unavailable";
            return kExitFailure;
        }
        xr_ = std::move(xrc.value());
        out_ << "OpenXR: " << xr_->runtimeName() << ", system " << xr_->systemName() << '\n';

        auto req = xr_->vulkanRequirements();
        if (!req) {
            err_ << "the runtime offers no Vulkan graphics binding: " << req.message() << '\n';
            stats_.exitReason = "error: no Vulkan binding";
            return kExitFailure;
        }
        render::ContextOptions ro;
        ro.validation = o_.validation;
        ro.windowSupport = o_.window;
        ro.instanceExtensions = req->instanceExtensions;
        ro.deviceExtensions = req->deviceExtensions;
        if (req->api == xr::GraphicsApi::VulkanEnable2) {
            xr::Context* x = xr_.get();
            ro.hooks.createInstance = [x](const VkInstanceCreateInfo& info, VkInstance* instance) {
                return x->createVulkanInstance(info, instance) ? VK_SUCCESS : VK_ERROR_INITIALIZATION_FAILED;
            };
            ro.hooks.pickPhysicalDevice = [x](VkInstance instance) {
                auto device = x->physicalDevice(instance);
                return device ? device.value() : VkPhysicalDevice{VK_NULL_HANDLE};
            };
            ro.hooks.createDevice = [x](VkPhysicalDevice physical, const VkDeviceCreateInfo& info, VkDevice* device) {
                return x->createVulkanDevice(physical, info, device) ? VK_SUCCESS : VK_ERROR_INITIALIZATION_FAILED;
            };
        } else if (req->api == xr::GraphicsApi::VulkanEnable) {
            xr::Context* x = xr_.get();
            ro.hooks.pickPhysicalDevice = [x](VkInstance instance) {
                auto device = x->physicalDevice(instance);
                return device ? device.value() : VkPhysicalDevice{VK_NULL_HANDLE};
            };
        }
        auto vk = render::Context::create(ro);
        if (!vk) {
            err_ << "Vulkan: " << vk.message() << '\n';
            if (xr_ && !xr_->lastErrorMessage().empty()) err_ << "OpenXR: " << xr_->lastErrorMessage() << '\n';
            stats_.exitReason = "error: Vulkan";
            return kExitFailure;
        }
        vulkan_ = std::move(vk.value());
        out_ << "Vulkan: " << vulkan_->deviceProperties().deviceName << (o_.validation ? " (validation on)" : "") << '\n';
        auto renderer = render::Renderer::create(*vulkan_);
        if (!renderer) {
            err_ << "renderer: " << renderer.message() << '\n';
            stats_.exitReason = "error: renderer";
            return kExitFailure;
        }
        renderer_ = std::move(renderer.value());
        const xr::VulkanBinding binding{vulkan_->instance(), vulkan_->physicalDevice(), vulkan_->device(),
                                        vulkan_->queueFamily(), 0};
        if (auto s = xr_->beginSession(binding); !s) {
            err_ << "OpenXR session: " << s.message() << '\n';
            stats_.exitReason = "error: session";
            return kExitFailure;
        }
        out_ << "OpenXR session: " << xr_->recommendedWidth() << "x" << xr_->recommendedHeight()
             << " per eye, floor space " << xr_->floorSpaceKind() << '\n';
        return kExitOk;
    }

    int setUpScene() {
        core::Graph& graph = experiment_->graph;
        const config::SceneSpec& scene = experiment_->scene;
        render::SceneParams params;
        params.floorGrid = scene.floorGrid;
        params.clearColor = glm::vec4(scene.background[0], scene.background[1], scene.background[2], 1.0f);
        renderer_->setScene(params);
        if (scene.mirror.enabled) {
            render::MirrorPlane mirror;
            mirror.enabled = true;
            mirror.center = scene.mirror.center;
            mirror.normal = scene.mirror.normal;
            mirror.halfSize = {scene.mirror.width * 0.5f, scene.mirror.height * 0.5f};
            renderer_->setMirror(mirror);
        }
        std::map<const core::PoseLayout*, std::pair<std::shared_ptr<const avatars::AvatarModel>, render::ModelId>> mannequins;
        for (const config::AvatarSpec& spec : experiment_->avatars) {
            const auto pose = graph.findPose(spec.pose);
            if (!pose) continue;  // the loader checked the name
            const core::LayoutPtr layout = graph.pose(*pose).layout;
            SceneAvatar a;
            a.pose = *pose;
            render::ModelId modelId;
            if (spec.model != "mannequin") {
                // A model that cannot be loaded or mapped comes back as the mannequin, with the reason.
                avatars::LoadOptions lo;
                lo.layout = layout;
                for (const auto& [joint, node] : spec.boneMap) lo.jointOverrides[joint] = node;
                avatars::LoadedAvatar loaded = avatars::loadAvatarOrMannequin(spec.modelPath, lo);
                if (loaded.fallback)
                    err_ << "warning: " << loaded.message << "\n  the avatar of Pose '" << spec.pose
                         << "' falls back to the mannequin\n";
                auto shared = std::make_shared<const avatars::AvatarModel>(std::move(loaded.model));
                auto id = renderer_->addModel(*shared);
                if (id) {
                    a.model = shared;
                    modelId = id.value();
                } else {
                    err_ << spec.modelPath << ": " << id.message() << "\n  the avatar of Pose '" << spec.pose
                         << "' falls back to the mannequin\n";
                }
            }
            if (!a.model) {
                auto& entry = mannequins[layout.get()];
                if (!entry.first) {
                    entry.first = std::make_shared<const avatars::AvatarModel>(avatars::makeMannequin(layout));
                    auto id = renderer_->addModel(*entry.first);
                    if (!id) {
                        err_ << "renderer: " << id.message() << '\n';
                        stats_.exitReason = "error: renderer";
                        return kExitFailure;
                    }
                    entry.second = id.value();
                }
                a.model = entry.first;
                modelId = entry.second;
            }
            auto instance = renderer_->addInstance(modelId);
            if (!instance) {
                err_ << "renderer: " << instance.message() << '\n';
                stats_.exitReason = "error: renderer";
                return kExitFailure;
            }
            a.instance = instance.value();
            a.poser = std::make_unique<avatars::AvatarPoser>(*a.model);
            a.palette.resize(std::max<size_t>(1, a.poser->paletteSize()), glm::mat4(1.0f));
            const glm::vec4 tint(spec.tint[0], spec.tint[1], spec.tint[2], spec.tint[3]);
            renderer_->setTint(a.instance, tint);
            renderer_->setVisible(a.instance, spec.visible);
            if (spec.firstPerson) {
                const auto head = layout->findJoint("Head");
                if (head && *head < a.model->nodeOfJoint.size()) a.headNode = a.model->nodeOfJoint[*head];
                if (a.headNode < 0) {
                    err_ << experiment_->file << ": warning: avatar of Pose '" << spec.pose
                         << "': first_person needs a joint 'Head' mapped onto the model; the eyes see it whole\n";
                } else {
                    auto eye = renderer_->addInstance(modelId);
                    if (!eye) {
                        err_ << "renderer: " << eye.message() << '\n';
                        stats_.exitReason = "error: renderer";
                        return kExitFailure;
                    }
                    a.eyeInstance = eye.value();
                    a.eyePalette = a.palette;
                    a.headSkinJoints = skinJointsBelow(*a.model, a.headNode);
                    renderer_->setTint(a.eyeInstance, tint);
                    renderer_->setVisible(a.eyeInstance, spec.visible);
                    renderer_->setViewMask(a.eyeInstance, kEyeViews);
                    renderer_->setViewMask(a.instance, kSpectatorViews);
                }
            }
            avatars_.push_back(std::move(a));
        }
        out_ << "scene: " << avatars_.size() << " avatar(s)" << (scene.mirror.enabled ? ", mirror" : "")
             << (scene.floorGrid ? ", floor grid" : "") << '\n';

        const bool spectator = o_.window || !o_.captureDir.empty();
        if (spectator) {
            const float aspect = float(o_.spectatorWidth) / float(o_.spectatorHeight);
            spectatorView_ = render::makeViewParams(render::lookAt(scene.spectatorPosition, scene.spectatorTarget),
                                                    render::symmetricFov(glm::radians(scene.spectatorFovDegrees), aspect),
                                                    0.05f, 100.0f);
            spectatorView_.viewMask = kSpectatorViews;
        }
        if (!o_.captureDir.empty()) {
            auto t = renderer_->createOffscreenTarget({o_.spectatorWidth, o_.spectatorHeight}, 1);
            if (!t) {
                err_ << "renderer: " << t.message() << '\n';
                return kExitFailure;
            }
            spectatorTarget_ = t.value();
        }
        if (o_.window) {
            auto w = renderer_->openWindow("PoseSynth - " + name_, o_.spectatorWidth, o_.spectatorHeight);
            if (!w) {
                err_ << "--window: " << w.message() << '\n';
                stats_.exitReason = "error: window";
                return kExitFailure;
            }
            window_ = w.value();
        }
        return kExitOk;
    }

    // (Re)registers the runtime's swapchain images as render targets, and the capture targets.
    bool syncTargets() {
        if (eyes_.generation == xr_->swapchainGeneration()) return true;
        renderer_->waitIdle();
        for (render::TargetId& t : eyes_.target)
            if (t.value) renderer_->unregisterTarget(t), t = {};
        for (render::TargetId& t : captureEyes_)
            if (t.value) renderer_->unregisterTarget(t), t = {};
        const auto& chains = xr_->swapchains();
        for (int eye = 0; eye < 2; ++eye) {
            const xr::SwapchainImages& sc = chains[eye];
            auto t = renderer_->registerTargetImages(sc.format, {sc.width, sc.height}, sc.images);
            if (!t) {
                err_ << "renderer: swapchain images of eye " << eye << ": " << t.message() << '\n';
                return false;
            }
            eyes_.target[eye] = t.value();
            if (!o_.captureDir.empty()) {
                auto c = renderer_->createOffscreenTarget({sc.width, sc.height}, 1);
                if (!c) {
                    err_ << "renderer: " << c.message() << '\n';
                    return false;
                }
                captureEyes_[eye] = c.value();
            }
        }
        eyes_.generation = xr_->swapchainGeneration();
        return true;
    }

    // ---- the frame loop ---------------------------------------------------------------------
    bool done(double experimentTime) const {
        if (o_.frames >= 0 && int64_t(stats_.framesSubmitted) >= o_.frames) return true;
        if (o_.seconds >= 0.0 && experimentTime >= o_.seconds) return true;
        return false;
    }

    int loop() {
        core::Graph& graph = experiment_->graph;
        core::Rig rig;
        xr::FrameInput input;
        double experimentTime = 0.0;
        bool exitAsked = false;
        const auto giveUpAfterExit = std::chrono::seconds(5);
        Clock::time_point exitAskedAt{};
        while (true) {
            const auto frameStart = Clock::now();
            if (!exitAsked && (gInterrupted.load() || done(experimentTime) || windowClosed())) {
                stats_.exitReason = gInterrupted.load() ? "interrupted"
                                    : windowClosed()    ? "window closed"
                                    : o_.frames >= 0    ? "frames"
                                                        : "seconds";
                exitAsked = true;
                exitAskedAt = Clock::now();
                if (!xr_->requestExit()) break;  // no running session to stop
            }
            if (exitAsked && Clock::now() - exitAskedAt > giveUpAfterExit) {
                err_ << "the runtime did not end the session within 5 s of the exit request; leaving\n";
                break;
            }
            const xr::PollResult ev = xr_->pollEvents();
            if (ev.stateChanged) out_ << "session: " << xr::stateName(ev.state) << '\n';
            if (ev.lost && !reportedLoss_) {
                err_ << "runtime lost (" << runtime_.name << "): tearing down and retrying with backoff\n";
                reportedLoss_ = true;
            }
            if (ev.recovered) {
                ++stats_.runtimeRecoveries;
                reportedLoss_ = false;
                out_ << "runtime back: session recreated\n";
            }
            if (ev.failed) {
                err_ << "OpenXR: " << xr_->lastErrorMessage() << '\n';
                if (stats_.exitReason.empty() || exitAsked == false) stats_.exitReason = "error: runtime failed";
                return kExitFailure;
            }
            if (ev.exitRequested) {
                if (!exitAsked) stats_.exitReason = "runtime exit";
                break;
            }
            if (!xr_->isRunning()) {
                if (o_.window) renderer_->pollWindowEvents();
                std::this_thread::sleep_for(std::chrono::milliseconds(ev.lost ? 5 : 1));
                continue;
            }
            if (!syncTargets()) {
                stats_.exitReason = "error: render targets";
                return kExitFailure;
            }

            const xr::FrameTiming timing = xr_->waitFrame();
            ++stats_.framesWaited;
            if (!timing.valid) continue;  // lost or stopping: the next pollEvents says which
            auto t0 = Clock::now();
            if (!xr_->beginFrame()) continue;
            if (!timeOriginSet_) {
                timeOrigin_ = timing.predictedDisplayTimeSeconds;
                timeOriginSet_ = true;
            }
            experimentTime = timing.predictedDisplayTimeSeconds - timeOrigin_;

            // Binds at the predicted display time.
            const int64_t sampledAt = monotonicNs();
            if (headsetRig_) {
                rig = core::Rig{};
                xr_->syncInput(timing, rig, input);
                graph.setRig(*headsetRig_, rig);
                if (input.calibrate)
                    for (core::Converter* c : calibrating_) c->setParameter("calibrate", 1.0);
                calibrationToReport_ = input.calibrate;
            }
            stats_.record(Stage::Xr, msSince(t0));
            // Pose-to-display: how far ahead of the bind sampling the frame will be shown. XrTime is
            // CLOCK_MONOTONIC on Linux runtimes (Monado, SteamVR, ours); a fixed-step simulated clock
            // runs ahead of or behind real time, and negative values are not recorded.
            if (!timing.timeFromClock && timing.predictedDisplayTime >= sampledAt)
                stats_.record(Stage::PoseToDisplay, double(timing.predictedDisplayTime - sampledAt) * 1e-6);

            t0 = Clock::now();
            for (ClipRig& c : clipRigs_) {
                core::Rig clipRig;
                c.user.sample(experimentTime, clipRig);
                graph.setRig(c.rig, clipRig);
            }
            graph.evaluate({experimentTime, frame_});
            stats_.record(Stage::Graph, msSince(t0));
            if (recorder_ && recorder_->ok()) recorder_->write({experimentTime, frame_});
            if (calibrationToReport_) {  // the mappers measured the T-pose in this evaluation
                for (core::Converter* c : calibrating_)
                    out_ << "calibrate: " << c->name() << " measured eye height "
                         << c->parameter("eye_height").value_or(0.0) << " m, grip span "
                         << c->parameter("grip_span").value_or(0.0) << " m\n";
                calibrationToReport_ = false;
            }

            t0 = Clock::now();
            for (SceneAvatar& a : avatars_) {
                a.poser->computePalette(graph.pose(a.pose), a.palette);
                renderer_->setPalette(a.instance, a.palette);
                if (a.eyeInstance.value) {
                    // Collapse the head onto the head joint's position: zero-area triangles draw nothing.
                    std::copy(a.palette.begin(), a.palette.end(), a.eyePalette.begin());
                    const glm::vec3 at(a.poser->nodeWorld()[size_t(a.headNode)][3]);
                    const glm::mat4 collapse = glm::translate(glm::mat4(1.0f), at) * glm::scale(glm::mat4(1.0f), glm::vec3(0.0f));
                    for (uint32_t k : a.headSkinJoints) a.eyePalette[k] = collapse;
                    renderer_->setPalette(a.eyeInstance, a.eyePalette);
                }
            }
            stats_.record(Stage::Skinning, msSince(t0));

            bool submitted = false;
            if (timing.shouldRender) {
                const int status = renderFrame(timing);
                if (status != kExitOk) return status;
                submitted = true;
            } else {
                ++stats_.framesSkipped;
                auto tx = Clock::now();
                xr_->endFrame(nullptr);
                stats_.record(Stage::Xr, msSince(tx));
            }
            if (submitted) {
                ++stats_.framesSubmitted;
                if (stats_.startupToFirstFrameMs < 0.0)
                    stats_.startupToFirstFrameMs = std::chrono::duration<double, std::milli>(Clock::now() - kProcessStart).count();
            }
            ++frame_;
            stats_.record(Stage::Frame, msSince(frameStart));
        }
        return kExitOk;
    }

    int renderFrame(const xr::FrameTiming& timing) {
        const xr::Views& views = xr_->locateViews(timing);
        const bool capture = !o_.captureDir.empty() && (frame_ % uint64_t(std::max(1, o_.captureEvery)) == 0);
        auto t0 = Clock::now();
        if (auto s = renderer_->beginFrame(); !s) return renderError(s);
        const double fenceWait = renderer_->lastFrameStats().fenceWaitMs;
        std::array<int32_t, 2> index{-1, -1};
        for (int eye = 0; eye < 2; ++eye) {
            auto tx = Clock::now();
            index[eye] = xr_->acquireImage(eye);
            const bool ok = index[eye] >= 0 && xr_->waitImage(eye);
            xrTime_ += msSince(tx);
            if (!ok) {
                index[eye] = -1;
                continue;
            }
            const xr::View& v = views.eyes[eye];
            render::ViewParams vp = render::makeViewParams(v.pose, toFov(v.fov), 0.05f, 100.0f);
            vp.viewMask = kEyeViews;
            if (auto s = renderer_->renderView(eyes_.target[eye], uint32_t(index[eye]), vp); !s) return renderError(s);
            if (capture) {
                if (auto s = renderer_->renderView(captureEyes_[eye], 0, vp); !s) return renderError(s);
                renderer_->requestReadback(captureEyes_[eye], 0);
            }
        }
        if (spectatorTarget_.value && capture) {
            if (auto s = renderer_->renderView(spectatorTarget_, 0, spectatorView_); !s) return renderError(s);
            renderer_->requestReadback(spectatorTarget_, 0);
        }
        if (window_.value) {
            render::ViewParams wv = spectatorView_;
            if (o_.windowView == "eye" && views.valid) {
                // What the participant sees: the left eye's pose and vertical field of view, at the
                // window's aspect ratio.
                const xr::Fov& f = views.eyes[0].fov;
                const float aspect = float(o_.spectatorWidth) / float(o_.spectatorHeight);
                wv = render::makeViewParams(views.eyes[0].pose, render::symmetricFov(f.angleUp - f.angleDown, aspect), 0.05f,
                                            100.0f);
                wv.viewMask = kEyeViews;
            }
            if (auto s = renderer_->renderWindow(window_, wv); !s) return renderError(s);
        }
        if (auto s = renderer_->endFrame(); !s) return renderError(s);
        stats_.record(Stage::RenderCpu, msSince(t0) - fenceWait);
        stats_.record(Stage::GpuWait, fenceWait);

        auto tx = Clock::now();
        for (int eye = 0; eye < 2; ++eye)
            if (index[eye] >= 0) xr_->releaseImage(eye);
        const bool both = index[0] >= 0 && index[1] >= 0 && views.valid;
        xr_->endFrame(both ? &views : nullptr);
        stats_.record(Stage::Xr, msSince(tx) + xrTime_);
        xrTime_ = 0.0;
        if (window_.value) renderer_->pollWindowEvents();
        if (capture) writeCaptures();
        return kExitOk;
    }

    void writeCaptures() {
        const char* names[2] = {"left", "right"};
        for (int eye = 0; eye < 2; ++eye) {
            if (!captureEyes_[eye].value) continue;
            auto pixels = renderer_->readPixels(captureEyes_[eye], 0);
            if (pixels) saveCapture(framePath(o_.captureDir, frame_, names[eye]), pixels.value());
        }
        if (spectatorTarget_.value) {
            auto pixels = renderer_->readPixels(spectatorTarget_, 0);
            if (pixels) saveCapture(framePath(o_.captureDir, frame_, "spectator"), pixels.value());
        }
    }

    void saveCapture(const std::string& path, const render::RgbaImage& image) {
        if (auto s = render::writePng(path, image); !s) {
            if (!captureFailed_) err_ << "--capture: " << s.message() << '\n';
            captureFailed_ = true;
            return;
        }
        ++capturesWritten_;
    }

    int renderError(const core::Status& s) {
        err_ << "renderer: " << s.message() << '\n';
        stats_.exitReason = "error: render";
        return kExitFailure;
    }

    bool windowClosed() const { return window_.value && renderer_->windowShouldClose(window_); }

    // ---- the end ----------------------------------------------------------------------------
    void finish(int status) {
        if (renderer_) renderer_->waitIdle();
        if (vulkan_) stats_.validationErrors = vulkan_->validationErrors();
        if (stats_.exitReason.empty()) stats_.exitReason = status == kExitOk ? "done" : "error";
        out_ << "experiment: " << name_ << '\n';
        printSummary(stats_, out_);
        if (!o_.captureDir.empty())
            out_ << "captures: " << capturesWritten_ << " PNG file(s) in "
                 << std::filesystem::absolute(o_.captureDir).lexically_normal().string() << '\n';
        if (vulkan_ && vulkan_->validationErrors() > 0)
            err_ << "Vulkan validation: " << vulkan_->validationErrors() << " error(s); first: " << vulkan_->firstValidationError()
                 << '\n';
        if (recorder_) {
            if (!recorder_->close()) err_ << "--record: " << recorder_->error() << '\n';
            else out_ << "recorded Poses: " << std::filesystem::absolute(o_.recordFile).lexically_normal().string() << '\n';
        }
        if (!o_.summaryFile.empty()) {
            std::error_code ec;
            if (auto parent = std::filesystem::path(o_.summaryFile).parent_path(); !parent.empty())
                std::filesystem::create_directories(parent, ec);
            std::ofstream f(o_.summaryFile);
            f << summaryJson(stats_, o_.file, runtime_.name, o_.captureDir);
            if (!f) err_ << "--summary: cannot write " << o_.summaryFile << '\n';
            else out_ << "summary: " << std::filesystem::absolute(o_.summaryFile).lexically_normal().string() << '\n';
        }
        // Tear down in dependency order: renderer and its images before the session that owns the
        // swapchains, the Vulkan device before the instance that made it.
        if (renderer_) {
            for (render::TargetId t : eyes_.target)
                if (t.value) renderer_->unregisterTarget(t);
        }
        renderer_.reset();
        xr_.reset();
        vulkan_.reset();
    }

    const RunOptions& o_;
    std::ostream& out_;
    std::ostream& err_;
    std::unique_ptr<config::Experiment> experiment_;
    std::string name_;
    xr::RuntimeInfo runtime_;
    std::optional<size_t> headsetRig_;
    std::vector<ClipRig> clipRigs_;
    std::vector<core::Converter*> calibrating_;
    std::unique_ptr<xr::Context> xr_;
    std::unique_ptr<render::Context> vulkan_;
    std::unique_ptr<render::Renderer> renderer_;
    std::vector<SceneAvatar> avatars_;
    std::unique_ptr<PoseCsvWriter> recorder_;
    EyeTargets eyes_;
    std::array<render::TargetId, 2> captureEyes_{};
    render::TargetId spectatorTarget_;
    render::WindowId window_;
    render::ViewParams spectatorView_;
    FrameStats stats_;
    uint64_t frame_ = 0;
    double timeOrigin_ = 0.0;
    bool timeOriginSet_ = false;
    double xrTime_ = 0.0;
    bool reportedLoss_ = false;
    bool calibrationToReport_ = false;
    bool captureFailed_ = false;
    uint64_t capturesWritten_ = 0;
};

}  // namespace

void installInterruptHandlers() {
    struct sigaction sa {};
    sa.sa_handler = onInterrupt;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);
}

void requestInterrupt() { gInterrupted.store(true); }

int runExperiment(const RunOptions& options, std::ostream& out, std::ostream& err) {
    gInterrupted.store(false);
    installInterruptHandlers();
    Runner runner(options, out, err);
    return runner.run();
}

}  // namespace posesynth::app
