#include "posesynth/app/run.hpp"

#include "posesynth/app/cli.hpp"
#include "posesynth/app/clip_user.hpp"
#include "posesynth/app/frame_stats.hpp"
#include "posesynth/app/output_file.hpp"
#include "posesynth/app/panel.hpp"
#include "posesynth/app/pose_csv.hpp"
#include "posesynth/app/session_parts.hpp"
#include "posesynth/app/spectator.hpp"
#include "posesynth/avatars/gltf.hpp"
#include "posesynth/avatars/poser.hpp"
#include "posesynth/avatars/procedural.hpp"
#include "posesynth/config/experiment.hpp"
#include "posesynth/ik/ik_mapper.hpp"
#include "posesynth/render/renderer.hpp"
#include "posesynth/xr/context.hpp"
#include "posesynth/xr/runtimes.hpp"
#include "study.hpp"

#include <nlohmann/json.hpp>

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
#include <optional>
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

// The control panel's column at the left of the window; the view keeps its size beside it.
constexpr uint32_t kPanelWidth = 440;
constexpr uint32_t kPanelMinHeight = 640;

// View-mask bits: headset eyes, the spectator camera (captures, window), and the scene mirror's
// reflection (seen from either), so that `[[avatars]] views` can pick any subset.
constexpr uint32_t kEyeViews = 1u;
constexpr uint32_t kSpectatorViews = 2u;
constexpr uint32_t kMirrorViews = 4u;

uint32_t viewMaskOf(const config::AvatarSpec::Views& v) {
    return (v.eyes ? kEyeViews : 0u) | (v.spectator ? kSpectatorViews : 0u) | (v.mirror ? kMirrorViews : 0u);
}

bool truthy(const char* value) {
    const std::string v = value ? value : "";
    return v == "1" || v == "true" || v == "yes" || v == "on";
}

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
    bool visible = true;  // as the experiment says
    bool hidden = false;  // by the session (a remote user away)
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

// One user of the graph and where its rig comes from.
struct UserFeed {
    std::optional<size_t> rig;  // none: a client's own user, whose rig goes to the server
    std::string name;
    std::unique_ptr<core::RigSource> source;
    core::RigSample sample;
    bool local = false;  // the headset of this machine
};

// --record FILE.csv: every Pose of every frame, as a sink of the frame's Poses.
class CsvRecorder final : public PoseSink {
public:
    CsvRecorder(const std::string& path, const core::Graph& graph) : writer_(path, graph, allPoses(graph)) {}
    void consume(const FrameOutput& frame) override {
        if (writer_.ok()) writer_.write(frame.context);
    }
    PoseCsvWriter& writer() { return writer_; }

private:
    static std::vector<size_t> allPoses(const core::Graph& graph) {
        std::vector<size_t> all(graph.poseCount());
        for (size_t i = 0; i < all.size(); ++i) all[i] = i;
        return all;
    }
    PoseCsvWriter writer_;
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
    Runner(const RunOptions& o, SessionParts& parts, std::ostream& out, std::ostream& err)
        : o_(o), parts_(parts), out_(out), err_(err) {}

    int run() {
        mallopt(M_TRIM_THRESHOLD, 1 << 30);  // lavapipe: keep glibc from returning per-frame memory
        const int setup = setUp();
        int status = setup;
        if (setup == kExitOk) status = loop();
        finish(status);
        // Outputs that could not be written fail the run, whatever else went right.
        if (outputFailures_.any()) {
            err_ << "error: " << outputFailures_.messages().size() << " output(s) not written completely:\n";
            for (const std::string& m : outputFailures_.messages()) err_ << "  " << m << '\n';
            if (status == kExitOk) status = kExitFailure;
        }
        return status;
    }

private:
    // ---- set-up --------------------------------------------------------------------------
    int setUp() {
        if (parts_.experiment) {
            experiment_ = std::move(parts_.experiment);
        } else {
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
        }
        name_ = experiment_->name.empty() ? o_.file : experiment_->name;
        if (const int s = checkOutputs(); s != kExitOk) return s;
        parameters_ = std::make_unique<core::ParameterPath>(experiment_->graph);
        if (parts_.onGraph) parts_.onGraph(experiment_->graph, *parameters_);

        useXr_ = parts_.needsXr;
        for (const config::UserSpec& u : experiment_->users) useXr_ = useXr_ || u.source == config::UserSpec::Source::Headset;
        if (useXr_)
            if (const int s = chooseRuntime(); s != kExitOk) return s;
        if (const int s = setUpUsers(); s != kExitOk) return s;
        if (useXr_) {
            if (const int s = setUpXrAndVulkan(); s != kExitOk) return s;
        } else if (o_.window || !o_.captureDir.empty()) {
            if (const int s = setUpVulkan(nullptr); s != kExitOk) return s;
        }
        if (renderer_)
            if (const int s = setUpScene(); s != kExitOk) return s;
        if (!o_.recordFile.empty() && std::filesystem::path(o_.recordFile).extension() == ".csv") {
            recorder_ = std::make_unique<CsvRecorder>(o_.recordFile, experiment_->graph);
            if (!recorder_->writer().ok()) {
                err_ << "--record: " << recorder_->writer().error() << '\n';
                stats_.exitReason = "error: record file";
                return kExitFailure;
            }
            sinks_.push_back(recorder_.get());
        }
        if (const int s = setUpStudyTools(); s != kExitOk) return s;
        for (PoseSink* sink : parts_.sinks) sinks_.push_back(sink);
        for (RigObserver* o : parts_.rigObservers) rigObservers_.push_back(o);
        return kExitOk;
    }

    // Every output is checked before the session starts, so that a wrong path fails in a second,
    // not after the participant's session. --record is a CSV file or a recording folder.
    int checkOutputs() {
        core::Status s;
        if (!o_.summaryFile.empty()) s = checkOutputFile(o_.summaryFile, "--summary");
        if (s && !o_.recordFile.empty())
            s = std::filesystem::path(o_.recordFile).extension() == ".csv" ? checkOutputFile(o_.recordFile, "--record")
                                                                           : checkOutputDirectory(o_.recordFile, "--record");
        if (s && !o_.captureDir.empty()) s = checkOutputDirectory(o_.captureDir, "--capture");
        if (s) return kExitOk;
        err_ << s.message() << '\n';
        stats_.exitReason = "error: output file";
        return kExitFailure;
    }

    // --record DIR and the control API (study.hpp).
    int setUpStudyTools() {
        StudyOptions so;
        if (!o_.recordFile.empty() && std::filesystem::path(o_.recordFile).extension() != ".csv") so.recordDir = o_.recordFile;
        so.controlPort = o_.controlPort;
        so.controlTokenFile = o_.controlTokenFile;
        so.experimentText = parts_.experimentText;
        so.command = parts_.command;
        so.replayOf = parts_.replayOf;
        std::vector<std::string> users;
        for (const UserFeed& f : feeds_) users.push_back(f.name);
        auto study = StudyTools::create(so, *experiment_, *parameters_, std::move(users), out_, err_);
        if (!study) {
            err_ << study.message() << '\n';
            stats_.exitReason = "error: study tools";
            return kExitFailure;
        }
        study_ = std::move(study.value());
        if (study_) {
            sinks_.push_back(study_.get());
            rigObservers_.push_back(study_.get());
            if (ControlServer* c = study_->control())
                parts_.clientEvent = [c](bool joined, const std::string& user) { c->clientChanged(joined, user); };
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
        } else if (auto active = xr::activeRuntime()) {
            // The loader would read it too: a directory or /dev/zero must be an error here, not there.
            if (auto read = xr::readRuntimeManifest(active->manifest); !read) {
                err_ << "the active OpenXR runtime cannot be used: " << read.message()
                     << "\n  fix XR_RUNTIME_JSON / active_runtime.json, or name one: --runtime NAME|MANIFEST\n";
                stats_.exitReason = "error: no runtime";
                return kExitFailure;
            }
            runtime_ = *active;  // named as `posesynth runtimes` lists it, not after active_runtime.json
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
            fixedStepClock_ = truthy(std::getenv("POSESYNTH_SIM_FIXED_STEP"));
        }
        out_ << "runtime: " << runtime_.name << " (" << runtime_.manifest.string() << ")\n";
        if (o_.headless && runtime_.name != "sim")
            out_ << "note: --headless with runtime '" << runtime_.name
                 << "': fixed-step time and headless_motion are features of PoseSynth's simulated runtime only, so this\n"
                    "  is an ordinary real-time session on that runtime (its own devices, its own pace; --realtime changes nothing)\n";
        return kExitOk;
    }

    // Every user of the graph gets the rig source its kind is registered with.
    int setUpUsers() {
        core::Graph& graph = experiment_->graph;
        sourceContext_.experiment = experiment_.get();
        for (const config::UserSpec& u : experiment_->users) {
            const auto rig = graph.findRig(u.name);
            const bool local = u.source == config::UserSpec::Source::Headset;
            if (!rig && !(local && parts_.localRig)) continue;
            if (!parts_.sources.has(u.source)) {
                if (u.source == config::UserSpec::Source::None) continue;
                err_ << experiment_->file << ": user '" << u.name << "': source = \"" << config::sourceName(u.source)
                     << "\" is not available in this command"
                     << (u.source == config::UserSpec::Source::Remote ? " (remote users join a 'posesynth serve' session)" : "")
                     << '\n';
                stats_.exitReason = "error: user source";
                return kExitFailure;
            }
            auto source = parts_.sources.create(u, sourceContext_);
            if (!source) {
                err_ << experiment_->file << ": user '" << u.name << "': " << source.message() << '\n';
                stats_.exitReason = "error: user source";
                return kExitFailure;
            }
            if (!source.value()) continue;
            UserFeed feed;
            feed.rig = rig;
            feed.name = u.name;
            feed.local = local;
            feed.source = std::move(source.value());
            out_ << "user " << u.name << ' ' << feed.source->describe() << '\n';
            feeds_.push_back(std::move(feed));
        }
        for (size_t c = 0; c < graph.converterCount(); ++c) {
            core::Converter& conv = graph.converter(c);
            if (!conv.parameter(core::kCalibrateParameter)) continue;
            for (size_t f = 0; f < feeds_.size(); ++f)
                if (conv.rigName() == feeds_[f].name) calibrating_.push_back({f, &conv});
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
        // Said once, here: what the experiment asks for and this runtime cannot give.
        if (const char* why = xr_->trackersMissing())
            out_ << "note: " << why << ": the Vive tracker roles of [xr] stay unbound and the ik converters solve without\n"
                 << "  waist, chest or foot trackers ([xr] trackers = false stops asking for them)\n";
        if (const char* why = xr_->handTrackingMissing())
            out_ << "note: " << why << ": fingers follow the controllers' trigger and grip instead\n"
                 << "  ([xr] hand_tracking = false stops asking for it)\n";
        if (const char* why = xr_->hostClockMissing())
            out_ << "note: pose_to_display cannot be measured: " << why << '\n';

        auto req = xr_->vulkanRequirements();
        if (!req) {
            err_ << "the runtime offers no Vulkan graphics binding: " << req.message() << '\n';
            stats_.exitReason = "error: no Vulkan binding";
            return kExitFailure;
        }
        if (const int s = setUpVulkan(&req.value()); s != kExitOk) return s;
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

    // Vulkan and the renderer; with OpenXR (req), on the device and through the hooks the runtime asks for.
    int setUpVulkan(const xr::VulkanRequirements* req) {
        render::ContextOptions ro;
        ro.validation = o_.validation;
        ro.windowSupport = o_.window;
        if (req) {
            ro.instanceExtensions = req->instanceExtensions;
            ro.deviceExtensions = req->deviceExtensions;
        }
        if (req && req->api == xr::GraphicsApi::VulkanEnable2) {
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
        } else if (req && req->api == xr::GraphicsApi::VulkanEnable) {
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
                else
                    for (const std::string& w : loaded.model.warnings)
                        err_ << "warning: avatar of Pose '" << spec.pose << "': " << w << '\n';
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
            a.visible = spec.visible;
            renderer_->setViewMask(a.instance, viewMaskOf(spec.views));
            if (spec.firstPerson && spec.views.eyes) {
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
                    // The eyes see the body without its head; the spectator and the mirror see it whole.
                    renderer_->setViewMask(a.eyeInstance, kEyeViews);
                    renderer_->setViewMask(a.instance, viewMaskOf(spec.views) & ~kEyeViews);
                }
            }
            avatars_.push_back(std::move(a));
        }
        out_ << "scene: " << avatars_.size() << " avatar(s)" << (scene.mirror.enabled ? ", mirror" : "")
             << (scene.floorGrid ? ", floor grid" : "") << '\n';

        const bool spectator = o_.window || !o_.captureDir.empty();
        if (spectator) {
            const float aspect = float(o_.spectatorWidth) / float(o_.spectatorHeight);
            spectatorFov_ = render::symmetricFov(glm::radians(scene.spectatorFovDegrees), aspect);
            setSpectatorView(scene.spectatorPosition, scene.spectatorTarget);
            if (!scene.spectatorFollow.empty()) {
                followRig_ = graph.findRig(scene.spectatorFollow);
                if (followRig_) follow_.emplace(scene.spectatorPosition, scene.spectatorTarget);
                out_ << "spectator: follows user " << scene.spectatorFollow << " at an offset of [" << scene.spectatorPosition.x
                     << ", " << scene.spectatorPosition.y << ", " << scene.spectatorPosition.z << "] m from the floor below the head\n";
            }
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
            const uint32_t width = o_.spectatorWidth + (o_.panel ? kPanelWidth : 0);
            const uint32_t height = o_.panel ? std::max(o_.spectatorHeight, kPanelMinHeight) : o_.spectatorHeight;
            auto w = renderer_->openWindow("PoseSynth - " + name_, width, height);
            if (!w) {
                err_ << "--window: " << w.message() << '\n';
                stats_.exitReason = "error: window";
                return kExitFailure;
            }
            window_ = w.value();
            if (o_.panel) setUpPanel();
        }
        return kExitOk;
    }

    void setSpectatorView(const core::Vec3& position, const core::Vec3& target) {
        spectatorView_ = render::makeViewParams(render::lookAt(position, target), spectatorFov_, 0.05f, 100.0f);
        spectatorView_.viewMask = kSpectatorViews;
        spectatorView_.mirrorViewMask = kMirrorViews;
    }

    // [scene] spectator_follow: the camera keeps its offset from the followed user's anchor.
    void followUser() {
        if (!follow_ || !followRig_) return;
        follow_->update(experiment_->graph.rig(*followRig_), experimentTime_);
        setSpectatorView(follow_->position(), follow_->target());
    }

    // The control panel beside the view. Without it the run goes on, showing the view alone.
    void setUpPanel() {
        if (auto s = renderer_->enableWindowUi(window_); !s) {
            err_ << "warning: --window: no control panel: " << s.message() << '\n';
            return;
        }
        (void)renderer_->setWindowViewArea(window_, {int32_t(kPanelWidth), 0, o_.spectatorWidth, o_.spectatorHeight});
        panel_ = std::make_unique<ControlPanel>(experiment_->graph, *parameters_, parts_.panelClients);
    }

    // The panel's UI frame, before the window is drawn (renderWindow records it over the view).
    core::Status drawPanel() {
        if (!panel_) return core::Status::ok();
        const auto t0 = Clock::now();
        PanelProbe* probe = parts_.panelProbe;
        render::UiPointer pointer;
        const bool inject = probe && probe->pointer(frame_, *panel_, pointer.x, pointer.y, pointer.down);
        if (auto s = renderer_->beginWindowUi(window_, inject ? &pointer : nullptr); !s) return s;
        PanelStatus status;
        status.experiment = name_.c_str();
        status.runtime = runtime_.name.c_str();
        status.session = xr_ ? xr::stateName(xr_->state()) : "tick clock";
        status.frame = frame_;
        status.experimentTime = experimentTime_;
        panel_->draw(status, 0.0f, 0.0f, float(kPanelWidth), float(renderer_->windowExtent(window_).height));
        stats_.record(Stage::Panel, msSince(t0));
        if (probe && probe->wantsWindow(frame_)) windowReadback_ = bool(renderer_->requestWindowReadback(window_));
        return core::Status::ok();
    }

    // After the frame's submit: the window image the probe asked for.
    void deliverWindowPixels() {
        if (!windowReadback_) return;
        windowReadback_ = false;
        auto pixels = renderer_->readWindowPixels(window_);
        if (!pixels) {
            err_ << "window readback: " << pixels.message() << '\n';
            return;
        }
        parts_.panelProbe->windowPixels(frame_, pixels.value().width, pixels.value().height, pixels.value().rgba);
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
    // One frame: poll the session (or wait for the tick), sample every user's rig, apply the
    // parameter changes due, evaluate, hand the Poses to the sinks, pose the avatars, render.
    bool done(double experimentTime) const {
        if (clockOver()) return true;
        const uint64_t frames = xr_ ? stats_.framesSubmitted : frame_;
        if (o_.frames >= 0 && int64_t(frames) >= o_.frames) return true;
        if (o_.seconds >= 0.0 && experimentTime >= o_.seconds) return true;
        return false;
    }

    enum class Step { Frame, Again, Stop, Fail };

    int loop() {
        bool exitAsked = false;
        const auto giveUpAfterExit = std::chrono::seconds(5);
        Clock::time_point exitAskedAt{};
        while (true) {
            const auto frameStart = Clock::now();
            std::string pumpReason;
            const bool pumpExit = parts_.pump && parts_.pump->wantsExit(pumpReason);
            if (!exitAsked && (gInterrupted.load() || done(experimentTime_) || windowClosed() || pumpExit)) {
                stats_.exitReason = gInterrupted.load() ? "interrupted"
                                    : windowClosed()    ? "window closed"
                                    : pumpExit          ? pumpReason
                                    : o_.frames >= 0    ? "frames"
                                                        : "seconds";
                exitAsked = true;
                exitAskedAt = Clock::now();
                if (parts_.pump) parts_.pump->stopping();
                if (!xr_ || !xr_->requestExit()) break;  // no running session to stop
            }
            if (exitAsked && Clock::now() - exitAskedAt > giveUpAfterExit) {
                err_ << "the runtime did not end the session within 5 s of the exit request; leaving\n";
                break;
            }
            const Step step = xr_ ? beginXrFrame(exitAsked) : beginTick();
            if (step == Step::Again) continue;
            if (step == Step::Stop) break;
            if (step == Step::Fail) return kExitFailure;

            auto t0 = Clock::now();
            sampleRigs();
            stats_.record(Stage::Xr, msSince(t0));
            recordPoseToDisplay();
            followUser();

            t0 = Clock::now();
            parameters_->applyDue(frame_);
            evaluate();
            stats_.record(Stage::Graph, msSince(t0));
            emitPoses();
            reportCalibration();

            t0 = Clock::now();
            poseAvatars();
            stats_.record(Stage::Skinning, msSince(t0));

            if (const int status = present(); status != kExitOk) return status;
            ++frame_;
            const double frameMs = msSince(frameStart);
            stats_.record(Stage::Frame, frameMs);
            if (panel_) panel_->addFrameTime(float(frameMs));
        }
        return kExitOk;
    }

    // The session's events, then xrWaitFrame and xrBeginFrame: the frame's predicted display time.
    Step beginXrFrame(bool exitAsked) {
        const xr::PollResult ev = xr_->pollEvents();
        if (ev.stateChanged) out_ << "session: " << xr::stateName(ev.state) << '\n';
        if (ev.lost && !reportedLoss_) {
            err_ << "runtime lost (" << runtime_.name << "): tearing down and retrying with backoff";
            if (o_.runtimeTimeoutSeconds > 0) err_ << " for up to " << o_.runtimeTimeoutSeconds << " s (--runtime-timeout)";
            err_ << '\n';
            reportedLoss_ = true;
        }
        // Down = no frame since the loss: a runtime lost again right after each recovery stays down.
        if (ev.lost && !downSince_) downSince_ = Clock::now();
        if (downSince_) {
            const double down = std::chrono::duration<double>(Clock::now() - *downSince_).count();
            if (o_.runtimeTimeoutSeconds > 0 && down >= o_.runtimeTimeoutSeconds) {
                err_ << "runtime down for " << int(down) << " s: giving up (--runtime-timeout " << o_.runtimeTimeoutSeconds << ")\n";
                stats_.exitReason = "error: runtime lost";
                return Step::Fail;
            }
            if (down >= nextDownReport_) {
                if (nextDownReport_ > 0) err_ << "runtime down for " << int(down) << " s, still retrying\n";
                nextDownReport_ += 5.0;
            }
        }
        if (ev.recovered) {
            ++stats_.runtimeRecoveries;
            reportedLoss_ = false;
            out_ << "runtime back: session recreated\n";
        }
        if (ev.failed) {
            err_ << "OpenXR: " << xr_->lastErrorMessage() << '\n';
            if (stats_.exitReason.empty() || exitAsked == false) stats_.exitReason = "error: runtime failed";
            return Step::Fail;
        }
        if (ev.exitRequested) {
            if (!exitAsked) stats_.exitReason = "runtime exit";
            return Step::Stop;
        }
        if (parts_.pump) parts_.pump->pump(0);
        if (!xr_->isRunning()) {
            if (o_.window) renderer_->pollWindowEvents();
            std::this_thread::sleep_for(std::chrono::milliseconds(ev.lost ? 5 : 1));
            return Step::Again;
        }
        if (!syncTargets()) {
            stats_.exitReason = "error: render targets";
            return Step::Fail;
        }
        timing_ = xr_->waitFrame();
        ++stats_.framesWaited;
        if (!timing_.valid) return Step::Again;  // lost or stopping: the next pollEvents says which
        if (!xr_->beginFrame()) return Step::Again;
        if (downSince_) {
            downSince_.reset();
            nextDownReport_ = 0.0;
        }
        if (!timeOriginSet_) {
            timeOrigin_ = timing_.predictedDisplayTimeSeconds;
            timeOriginSet_ = true;
        }
        experimentTime_ = timing_.predictedDisplayTimeSeconds - timeOrigin_;
        // XrTime has its own epoch on some runtimes (Monado's counts from instance start): only the
        // display time converted to this host's CLOCK_MONOTONIC compares with the bind sampling.
        displayTimeNs_ = timing_.hostTimeValid ? timing_.predictedDisplayHostNs : 0;
        poseToDisplayMissing_ = fixedStepClock_ ? "the simulated runtime runs in fixed steps (--headless without --realtime): "
                                                  "its display times are not real time"
                                                : timing_.hostTimeValid ? nullptr
                                                                        : timing_.hostTimeMissing;
        if (clockOver()) {  // a replay past its last recorded frame: nothing more to evaluate
            xr_->endFrame(nullptr);
            return Step::Again;
        }
        takeRecordedClock();
        return Step::Frame;
    }

    // SessionParts::clock: this frame is evaluated as the recorded one.
    bool clockOver() const { return !parts_.clock.empty() && clockNext_ >= parts_.clock.size(); }
    void takeRecordedClock() {
        if (parts_.clock.empty()) return;
        frame_ = parts_.clock[clockNext_].frame;
        experimentTime_ = parts_.clock[clockNext_].timeSeconds;
        ++clockNext_;
    }

    // Without OpenXR (a server with no headset user): fixed ticks at the experiment's rate, paced
    // in real time; in lockstep a tick waits until the pump has every client's rig for it.
    Step beginTick() {
        const double rate = experiment_->rateHz > 0.0 ? experiment_->rateHz : 90.0;
        const int64_t period = int64_t(1e9 / rate);
        if (tickOrigin_ == 0) tickOrigin_ = monotonicNs();
        const int64_t deadline = tickOrigin_ + int64_t(frame_) * period;
        if (parts_.pump) {
            parts_.pump->pump(deadline);
            if (!parts_.pump->readyFor(frame_)) {
                parts_.pump->pump(monotonicNs() + 2'000'000);
                if (o_.window) renderer_->pollWindowEvents();
                return gInterrupted.load() ? Step::Again : (parts_.pump->readyFor(frame_) ? tickNow(period) : Step::Again);
            }
        } else {
            const int64_t wait = deadline - monotonicNs();
            if (wait > 0) std::this_thread::sleep_for(std::chrono::nanoseconds(wait));
        }
        return tickNow(period);
    }
    Step tickNow(int64_t period) {
        experimentTime_ = double(frame_) * double(period) * 1e-9;
        displayTimeNs_ = monotonicNs();
        if (clockOver()) return Step::Stop;
        takeRecordedClock();
        return Step::Frame;
    }

    core::SampleRequest request() const { return {experimentTime_, frame_, displayTimeNs_}; }

    // Every user's rig from its source; calibrate gestures go through the parameter path.
    void sampleRigs() {
        core::Graph& graph = experiment_->graph;
        sourceContext_.xr = xr_.get();
        sourceContext_.timing = &timing_;
        const core::SampleRequest req = request();
        oldestRigNs_ = 0;
        for (size_t f = 0; f < feeds_.size(); ++f) {
            UserFeed& feed = feeds_[f];
            if (!feed.source->sample(req, feed.sample)) continue;
            for (RigObserver* o : rigObservers_) o->observeRig(req, f, feed.name, feed.sample);
            if (feed.rig) graph.setRig(*feed.rig, feed.sample.rig);
            if (feed.sample.hostTimeNs && (oldestRigNs_ == 0 || feed.sample.hostTimeNs < oldestRigNs_))
                oldestRigNs_ = feed.sample.hostTimeNs;
            if (feed.local && parts_.localRig) parts_.localRig(feed.sample, frame_);
            if (feed.sample.calibrate)
                for (const auto& [user, conv] : calibrating_)
                    if (user == f)
                        if (auto s = parameters_->submit({{core::ParameterChange::Kind::Parameter, conv->name(),
                                                           std::string(core::kCalibrateParameter.name), 1.0}},
                                                         frame_, "gesture");
                            !s)
                            err_ << "calibrate: " << s.message() << '\n';
            calibrationToReport_ = calibrationToReport_ || feed.sample.calibrate;
        }
        sourceContext_.timing = nullptr;
    }

    // Pose-to-display: how far ahead of the bind sampling the frame will be shown, on the host
    // clock. A frame it cannot be measured in is counted with the reason (the summary says why).
    void recordPoseToDisplay() {
        for (const UserFeed& feed : feeds_) {
            if (!feed.local) continue;
            if (poseToDisplayMissing_) stats_.skip(Stage::PoseToDisplay, poseToDisplayMissing_);
            else if (displayTimeNs_ < feed.sample.hostTimeNs)
                stats_.skip(Stage::PoseToDisplay, "the display time had passed when the binds were sampled (a late frame)");
            else stats_.record(Stage::PoseToDisplay, double(displayTimeNs_ - feed.sample.hostTimeNs) * 1e-6);
        }
    }

    void evaluate() {
        core::Graph& graph = experiment_->graph;
        if (parts_.pump && parts_.pump->fillPoses(graph, request())) return;
        graph.evaluate({experimentTime_, frame_});
    }

    void emitPoses() {
        if (sinks_.empty()) return;
        FrameOutput frame;
        frame.graph = &experiment_->graph;
        frame.context = {experimentTime_, frame_};
        frame.displayTimeNs = displayTimeNs_;
        frame.oldestRigNs = oldestRigNs_;
        for (PoseSink* sink : sinks_) sink->consume(frame);
    }

    void reportCalibration() {
        if (!calibrationToReport_) return;  // the mappers measured the T-pose in this evaluation
        for (const auto& [user, conv] : calibrating_)
            out_ << "calibrate: " << conv->name() << " measured eye height "
                 << conv->parameter(ik::IkMapper::kEyeHeight).value_or(0.0) << " m, grip span "
                 << conv->parameter(ik::IkMapper::kGripSpan).value_or(0.0) << " m\n";
        calibrationToReport_ = false;
    }

    void poseAvatars() {
        if (!renderer_) return;
        const core::Graph& graph = experiment_->graph;
        for (SceneAvatar& a : avatars_) {
            const bool hidden = parts_.pump && parts_.pump->poseHidden(a.pose);
            if (hidden != a.hidden) {
                a.hidden = hidden;
                renderer_->setVisible(a.instance, a.visible && !hidden);
                if (a.eyeInstance.value) renderer_->setVisible(a.eyeInstance, a.visible && !hidden);
            }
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
    }

    // The eyes into the runtime's swapchain (or an empty frame), else the spectator views alone.
    int present() {
        if (!xr_) return renderer_ ? renderSpectatorOnly() : kExitOk;
        bool submitted = false;
        if (timing_.shouldRender) {
            const int status = renderFrame(timing_);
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
        return kExitOk;
    }

    int renderSpectatorOnly() {
        const bool capture = !o_.captureDir.empty() && (frame_ % uint64_t(std::max(1, o_.captureEvery)) == 0);
        if (!capture && !window_.value) return kExitOk;
        auto t0 = Clock::now();
        if (auto s = renderer_->beginFrame(); !s) return renderError(s);
        const double fenceWait = renderer_->lastFrameStats().fenceWaitMs;
        if (spectatorTarget_.value && capture) {
            if (auto s = renderer_->renderView(spectatorTarget_, 0, spectatorView_); !s) return renderError(s);
            renderer_->requestReadback(spectatorTarget_, 0);
        }
        if (window_.value) {
            if (auto s = drawPanel(); !s) return renderError(s);
            if (auto s = renderer_->renderWindow(window_, spectatorView_); !s) return renderError(s);
        }
        if (auto s = renderer_->endFrame(); !s) return renderError(s);
        stats_.record(Stage::RenderCpu, msSince(t0) - fenceWait);
        stats_.record(Stage::GpuWait, fenceWait);
        if (window_.value) renderer_->pollWindowEvents();
        deliverWindowPixels();
        if (capture) writeCaptures();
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
            vp.mirrorViewMask = kMirrorViews;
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
                wv.mirrorViewMask = kMirrorViews;
            }
            if (auto s = drawPanel(); !s) return renderError(s);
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
        deliverWindowPixels();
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
            ++capturesFailed_;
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
        nlohmann::json network = nlohmann::json::object();
        if (parts_.pump) parts_.pump->summarize(out_, network);
        if (!o_.captureDir.empty())
            out_ << "captures: " << capturesWritten_ << " PNG file(s) in "
                 << std::filesystem::absolute(o_.captureDir).lexically_normal().string() << '\n';
        if (capturesFailed_ > 0)
            outputFailures_.add("--capture: " + std::to_string(capturesFailed_) + " PNG file(s) could not be written in " +
                                o_.captureDir);
        if (vulkan_ && vulkan_->validationErrors() > 0)
            err_ << "Vulkan validation: " << vulkan_->validationErrors() << " error(s); first: " << vulkan_->firstValidationError()
                 << '\n';
        parts_.clientEvent = nullptr;
        if (study_) study_->finish();
        if (recorder_) {
            if (!recorder_->writer().close()) outputFailures_.add("--record: " + recorder_->writer().error());
            else out_ << "recorded Poses: " << std::filesystem::absolute(o_.recordFile).lexically_normal().string() << '\n';
        }
        if (!o_.summaryFile.empty()) {
            std::string json = summaryJson(stats_, o_.file, runtime_.name, o_.captureDir);
            if (!network.empty()) {  // the session's network figures as one more member
                nlohmann::json j = nlohmann::json::parse(json, nullptr, false);
                if (!j.is_discarded()) {
                    j["network"] = network;
                    json = j.dump(2) + "\n";
                }
            }
            if (auto s = writeWholeFile(o_.summaryFile, json); !s) outputFailures_.add("--summary: " + s.message());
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
    SessionParts& parts_;
    std::ostream& out_;
    std::ostream& err_;
    std::unique_ptr<config::Experiment> experiment_;
    std::string name_;
    xr::RuntimeInfo runtime_;
    std::unique_ptr<core::ParameterPath> parameters_;
    bool useXr_ = true;
    RigSourceContext sourceContext_;
    std::vector<UserFeed> feeds_;
    std::vector<std::pair<size_t, core::Converter*>> calibrating_;  // (feed, converter with a calibrate action)
    std::vector<PoseSink*> sinks_;
    xr::FrameTiming timing_;
    double experimentTime_ = 0.0;
    int64_t displayTimeNs_ = 0;
    int64_t oldestRigNs_ = 0;
    int64_t tickOrigin_ = 0;
    std::unique_ptr<xr::Context> xr_;
    std::unique_ptr<render::Context> vulkan_;
    std::unique_ptr<render::Renderer> renderer_;
    std::vector<SceneAvatar> avatars_;
    std::unique_ptr<CsvRecorder> recorder_;
    std::unique_ptr<StudyTools> study_;
    std::vector<RigObserver*> rigObservers_;
    std::unique_ptr<ControlPanel> panel_;
    bool windowReadback_ = false;
    EyeTargets eyes_;
    std::array<render::TargetId, 2> captureEyes_{};
    render::TargetId spectatorTarget_;
    render::WindowId window_;
    render::ViewParams spectatorView_;
    render::FovAngles spectatorFov_{};
    std::optional<SpectatorFollow> follow_;
    std::optional<size_t> followRig_;
    bool fixedStepClock_ = false;          // our simulated runtime in fixed steps: XrTime is not real time
    const char* poseToDisplayMissing_ = nullptr;  // why this frame's pose-to-display cannot be measured
    FrameStats stats_;
    uint64_t frame_ = 0;
    size_t clockNext_ = 0;  // the next frame of SessionParts::clock
    double timeOrigin_ = 0.0;
    bool timeOriginSet_ = false;
    double xrTime_ = 0.0;
    bool reportedLoss_ = false;
    bool calibrationToReport_ = false;
    bool captureFailed_ = false;
    uint64_t capturesWritten_ = 0;
    uint64_t capturesFailed_ = 0;
    std::optional<Clock::time_point> downSince_;  // runtime lost, no frame since
    double nextDownReport_ = 0.0;                 // seconds of downtime of the next "still down" line
    OutputFailures outputFailures_;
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
    SessionParts parts;
    return runSession(options, parts, out, err);
}

int runSession(const RunOptions& options, SessionParts& parts, std::ostream& out, std::ostream& err) {
    // Line-buffered even into a pipe or file: a killed run keeps its log up to the last line.
    // Called before the session writes anything to stdout.
    std::setvbuf(stdout, nullptr, _IOLBF, BUFSIZ);
    gInterrupted.store(false);
    installInterruptHandlers();
    Runner runner(options, parts, out, err);
    return runner.run();
}

}  // namespace posesynth::app
