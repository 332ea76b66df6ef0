// Sessions, the state machine, the frame loop, reference spaces, views, injections.
#include "functions.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <thread>

namespace posesynth::xrsim {

bool actionPoseDevice(const Session& s, const Action& action, XrPath subaction, core::BindPoint& device, bool& aim);

namespace {

void logError(const std::string& message) { std::fprintf(stderr, "[posesynth_xr_sim] %s\n", message.c_str()); }

core::Quat yawOnly(const core::Quat& q) {
    const core::Vec3 forward = q * core::Vec3{0.0f, 0.0f, -1.0f};
    const float yaw = std::atan2(-forward.x, -forward.z);
    return core::quatFromAxisAngle({0.0f, 1.0f, 0.0f}, yaw);
}

void requestExit(Session& s) {
    s.exitRequested = true;
    if (s.state == XR_SESSION_STATE_FOCUSED) setSessionState(s, XR_SESSION_STATE_VISIBLE);
    if (s.state == XR_SESSION_STATE_VISIBLE) setSessionState(s, XR_SESSION_STATE_SYNCHRONIZED);
    if (s.state == XR_SESSION_STATE_READY) setSessionState(s, XR_SESSION_STATE_SYNCHRONIZED);
    if (s.state == XR_SESSION_STATE_SYNCHRONIZED) setSessionState(s, XR_SESSION_STATE_STOPPING);
}

void loseInstance(Instance& inst) {
    inst.lost = true;
    runtime().unavailableUntil = monotonicNow() + static_cast<XrTime>(inst.settings.recoverMs) * 1000000LL;
}

// XR_SESSION_LOSS_PENDING replaces XR_SUCCESS once a loss is pending.
XrResult ok(const Session& s) { return s.instance->lossPending ? XR_SESSION_LOSS_PENDING : XR_SUCCESS; }

}  // namespace

core::Transform devicePose(const Instance& inst, core::BindPoint d, double t, bool& tracked, bool& present) {
    present = inst.motion.present(d);
    const DeviceSample sample = inst.motion.sample(d, t);
    tracked = present && sample.tracked;
    return sample.pose;
}

bool spacePose(const Space& space, XrTime time, core::Transform& out, bool& tracked) {
    const Instance& inst = *space.session->instance;
    const double t = motionTime(inst, time);
    tracked = true;
    bool present = true;
    if (space.isAction) {
        core::BindPoint d = core::BindPoint::Head;
        bool aim = false;
        if (!space.action || !actionPoseDevice(*space.session, *space.action, space.subaction, d, aim)) {
            tracked = false;
            return false;
        }
        core::Transform grip = devicePose(inst, d, t, tracked, present);
        if (aim) grip = grip * core::Transform{{0.0f, 0.0f, -0.05f}, core::quatFromAxisAngle({1.0f, 0.0f, 0.0f}, -0.5235988f)};
        out = grip * space.offset;
        return tracked;
    }
    core::Transform base;
    switch (static_cast<int>(space.reference)) {
        case XR_REFERENCE_SPACE_TYPE_VIEW: base = devicePose(inst, core::BindPoint::Head, t, tracked, present); break;
        case XR_REFERENCE_SPACE_TYPE_LOCAL:
        case static_cast<int>(kReferenceSpaceLocalFloor): {
            bool unused = false;
            const core::Transform head0 = devicePose(inst, core::BindPoint::Head, motionTime(inst, inst.t0), unused, present);
            base = {head0.position, yawOnly(head0.rotation)};
            if (space.reference == kReferenceSpaceLocalFloor) base.position.y = 0.0f;
            break;
        }
        default: break;  // STAGE: identity
    }
    out = base * space.offset;
    return tracked;
}

XrResult xrCreateSession(XrInstance instance, const XrSessionCreateInfo* info, XrSession* out) {
    std::lock_guard lock(runtime().mutex);
    Instance* inst = nullptr;
    if (XrResult r = checkInstance(instance, inst); r != XR_SUCCESS) return r;
    if (!info || !out || info->type != XR_TYPE_SESSION_CREATE_INFO) return XR_ERROR_VALIDATION_FAILURE;
    if (info->systemId != kSystemId) return XR_ERROR_SYSTEM_INVALID;
    const XrGraphicsBindingVulkanKHR* vk = nullptr;
    for (auto* next = static_cast<const XrBaseInStructure*>(info->next); next; next = next->next)
        if (next->type == XR_TYPE_GRAPHICS_BINDING_VULKAN_KHR) vk = reinterpret_cast<const XrGraphicsBindingVulkanKHR*>(next);
    const bool headless = inst->ext[static_cast<size_t>(Ext::Headless)] && !vk;
    if (!vk && !headless) return XR_ERROR_GRAPHICS_DEVICE_INVALID;
    if (vk && !inst->ext[static_cast<size_t>(Ext::VulkanEnable2)] && !inst->ext[static_cast<size_t>(Ext::VulkanEnable)])
        return XR_ERROR_GRAPHICS_DEVICE_INVALID;
    if (vk && !inst->requirementsQueried) return XR_ERROR_GRAPHICS_REQUIREMENTS_CALL_MISSING;
    if (inst->session) return XR_ERROR_LIMIT_REACHED;
    Session* s = create<Session>(Kind::Session);
    s->instance = inst;
    s->headless = headless;
    s->noFrameLoop = headless && inst->settings.headlessFrames == HeadlessFrames::None;
    if (vk) {
        if (XrResult r = initVulkanBinding(*s, *vk); r != XR_SUCCESS) {
            destroyVulkanBinding(*s);
            destroyObject(s);
            return r;
        }
    }
    inst->session = s;
    s->spaces.reserve(16);
    setSessionState(*s, XR_SESSION_STATE_IDLE);
    setSessionState(*s, XR_SESSION_STATE_READY);
    if (inst->ext[static_cast<size_t>(Ext::ViveTracker)]) {
        for (XrViveTrackerPathsHTCX& p : inst->trackerPaths) {
            XrEventDataViveTrackerConnectedHTCX e{XR_TYPE_EVENT_DATA_VIVE_TRACKER_CONNECTED_HTCX};
            e.paths = &p;
            pushEvent(*inst, &e, sizeof(e));
        }
    }
    *out = toHandle<XrSession>(s);
    return XR_SUCCESS;
}

void destroySessionObjects(Session& s) {
    for (Space* sp : s.spaces) destroyObject(sp);
    s.spaces.clear();
    for (Swapchain* sc : s.swapchains) {
        destroySwapchainResources(*sc);
        destroyObject(sc);
    }
    s.swapchains.clear();
    for (HandTracker* h : s.handTrackers) destroyObject(h);
    s.handTrackers.clear();
    for (ActionSet* set : s.attachedSets) set->attached = false;
}

XrResult xrDestroySession(XrSession session) {
    std::lock_guard lock(runtime().mutex);
    Session* s = lookupHandle<Session>(session, Kind::Session);
    if (!s) return XR_ERROR_HANDLE_INVALID;
    destroySessionObjects(*s);
    destroyVulkanBinding(*s);
    s->instance->session = nullptr;
    // Drop queued events that name this session.
    Instance& inst = *s->instance;
    size_t kept = 0;
    std::array<Event, kEventCapacity> events;
    for (size_t i = 0; i < inst.eventCount; ++i) {
        const Event& e = inst.events[(inst.eventHead + i) % kEventCapacity];
        if (e.data.type == XR_TYPE_EVENT_DATA_SESSION_STATE_CHANGED &&
            reinterpret_cast<const XrEventDataSessionStateChanged*>(&e.data)->session == session)
            continue;
        if (e.data.type == XR_TYPE_EVENT_DATA_INTERACTION_PROFILE_CHANGED &&
            reinterpret_cast<const XrEventDataInteractionProfileChanged*>(&e.data)->session == session)
            continue;
        events[kept++] = e;
    }
    inst.events = events;
    inst.eventHead = 0;
    inst.eventCount = kept;
    destroyObject(s);
    return XR_SUCCESS;
}

XrResult xrBeginSession(XrSession session, const XrSessionBeginInfo* info) {
    std::lock_guard lock(runtime().mutex);
    Session* s = nullptr;
    if (XrResult r = checkSession(session, s); r != XR_SUCCESS) return r;
    if (!info || info->type != XR_TYPE_SESSION_BEGIN_INFO) return XR_ERROR_VALIDATION_FAILURE;
    if (!s->headless && info->primaryViewConfigurationType != XR_VIEW_CONFIGURATION_TYPE_PRIMARY_STEREO)
        return XR_ERROR_VIEW_CONFIGURATION_TYPE_UNSUPPORTED;
    if (s->running) return XR_ERROR_SESSION_RUNNING;
    if (s->state != XR_SESSION_STATE_READY) return XR_ERROR_SESSION_NOT_READY;
    s->running = true;
    s->exitRequested = false;
    s->waitsPending = 0;
    s->frameBegun = false;
    return ok(*s);
}

XrResult xrEndSession(XrSession session) {
    std::lock_guard lock(runtime().mutex);
    Session* s = nullptr;
    if (XrResult r = checkSession(session, s); r != XR_SUCCESS) return r;
    if (!s->running) return XR_ERROR_SESSION_NOT_RUNNING;
    if (s->state != XR_SESSION_STATE_STOPPING) return XR_ERROR_SESSION_NOT_STOPPING;
    s->running = false;
    s->frameBegun = false;
    s->waitsPending = 0;
    setSessionState(*s, XR_SESSION_STATE_IDLE);
    if (s->exitRequested) setSessionState(*s, XR_SESSION_STATE_EXITING);
    return ok(*s);
}

XrResult xrRequestExitSession(XrSession session) {
    std::lock_guard lock(runtime().mutex);
    Session* s = nullptr;
    if (XrResult r = checkSession(session, s); r != XR_SUCCESS) return r;
    if (!s->running) return XR_ERROR_SESSION_NOT_RUNNING;
    requestExit(*s);
    return ok(*s);
}

XrResult xrWaitFrame(XrSession session, const XrFrameWaitInfo* info, XrFrameState* state) {
    std::unique_lock lock(runtime().mutex);
    Session* s = nullptr;
    if (XrResult r = checkSession(session, s); r != XR_SUCCESS) return r;
    if ((info && info->type != XR_TYPE_FRAME_WAIT_INFO) || !state || state->type != XR_TYPE_FRAME_STATE)
        return XR_ERROR_VALIDATION_FAILURE;
    if (!s->running) return XR_ERROR_SESSION_NOT_RUNNING;
    Instance& inst = *s->instance;
    const uint64_t n = inst.waitCount++;
    const bool firstOfSession = s->waitCount++ == 0;
    XrTime predicted = 0;
    if (s->noFrameLoop) {
        // No compositor: nothing to wait for and no display time; the session is shown at once so
        // that input reaches it.
        if (firstOfSession && s->state == XR_SESSION_STATE_READY) {
            setSessionState(*s, XR_SESSION_STATE_SYNCHRONIZED);
            setSessionState(*s, XR_SESSION_STATE_VISIBLE);
            setSessionState(*s, XR_SESSION_STATE_FOCUSED);
        }
        for (const Injection& inj : inst.settings.inject) {
            if (inj.frame != n) continue;
            if (inj.kind == Injection::Kind::Exit) requestExit(*s);
            if (inj.kind == Injection::Kind::InstanceLoss) {
                loseInstance(inst);
                return XR_ERROR_INSTANCE_LOST;
            }
        }
        state->predictedDisplayTime = 0;
        state->predictedDisplayPeriod = 0;
        state->shouldRender = XR_FALSE;
        return ok(*s);
    }
    if (inst.settings.fixedStep) {
        predicted = inst.t0 + static_cast<XrTime>(n + 1) * inst.period;
    } else {
        // Just in time (pacing.cpp): the earliest display slot after the last one handed out whose
        // wake, display - (measured frame time + margin), is not already past.
        const XrTime now = runtimeNow(inst);
        const XrTime lead = paceLead(*s, inst.period);
        XrTime display = inst.t0 + ((now + lead - inst.t0) / inst.period + 1) * inst.period;
        if (display <= s->pacedSlot) display = s->pacedSlot + inst.period;
        s->pacedSlot = display;
        const XrTime wake = display - lead;
        const uint64_t id = s->id;
        const bool gpuPending = s->pacing.gpuPending;
        const VulkanBinding vk = s->vk;
        lock.unlock();
        // While asleep: the last frame's GPU mark, if it lands before the wake.
        const XrTime gpuDone = gpuPending ? paceWaitGpu(vk, monotonicNow() + (wake - runtimeNow(inst))) : 0;
        const XrTime wait = wake - runtimeNow(inst);
        if (wait > 0) std::this_thread::sleep_for(std::chrono::nanoseconds(wait));
        lock.lock();
        s = lookup<Session>(id, Kind::Session);
        if (!s) return XR_ERROR_HANDLE_INVALID;
        if (gpuPending && gpuDone) {
            paceRecord(*s, gpuDone - s->pacing.gpuWake);
            s->pacing.gpuPending = false;
        }
        s->pacing.lastWake = monotonicNow();
        predicted = display;
    }
    if (inst.motionFromFirstFrame && n == 0) inst.motionShift = static_cast<double>(predicted - inst.t0) * 1e-9;
    s->lastPredicted = predicted;
    ++s->waitsPending;
    if (firstOfSession && s->state == XR_SESSION_STATE_READY) setSessionState(*s, XR_SESSION_STATE_SYNCHRONIZED);
    for (const Injection& inj : inst.settings.inject) {
        if (inj.frame != n) continue;
        switch (inj.kind) {
            case Injection::Kind::Exit: requestExit(*s); break;
            case Injection::Kind::LossPending:
                if (!inst.lossPending) {
                    setSessionState(*s, XR_SESSION_STATE_LOSS_PENDING);
                    XrEventDataInstanceLossPending e{XR_TYPE_EVENT_DATA_INSTANCE_LOSS_PENDING};
                    e.lossTime = predicted;
                    pushEvent(inst, &e, sizeof(e));
                    inst.lossPending = true;
                    runtime().unavailableUntil =
                        monotonicNow() + static_cast<XrTime>(inst.settings.recoverMs) * 1000000LL;
                }
                break;
            case Injection::Kind::InstanceLoss: loseInstance(inst); return XR_ERROR_INSTANCE_LOST;
        }
    }
    state->predictedDisplayTime = predicted;
    state->predictedDisplayPeriod = inst.period;
    state->shouldRender = (s->state == XR_SESSION_STATE_VISIBLE || s->state == XR_SESSION_STATE_FOCUSED) ? XR_TRUE : XR_FALSE;
    return ok(*s);
}

XrResult xrBeginFrame(XrSession session, const XrFrameBeginInfo* info) {
    std::lock_guard lock(runtime().mutex);
    Session* s = nullptr;
    if (XrResult r = checkSession(session, s); r != XR_SUCCESS) return r;
    if (info && info->type != XR_TYPE_FRAME_BEGIN_INFO) return XR_ERROR_VALIDATION_FAILURE;
    if (!s->running) return XR_ERROR_SESSION_NOT_RUNNING;
    if (s->noFrameLoop || s->waitsPending == 0) return XR_ERROR_CALL_ORDER_INVALID;
    --s->waitsPending;
    s->pacing.beganWake = s->pacing.lastWake;
    const bool discarded = s->frameBegun;
    s->frameBegun = true;
    if (discarded) return XR_FRAME_DISCARDED;
    return ok(*s);
}

namespace {

XrResult checkSubImage(const XrSwapchainSubImage& sub, Swapchain*& out) {
    Swapchain* sc = lookupHandle<Swapchain>(sub.swapchain, Kind::Swapchain);
    if (!sc) return XR_ERROR_HANDLE_INVALID;
    if (sc->lastReleased < 0) return XR_ERROR_LAYER_INVALID;
    const XrRect2Di& r = sub.imageRect;
    if (r.offset.x < 0 || r.offset.y < 0 || r.extent.width <= 0 || r.extent.height <= 0 ||
        static_cast<int64_t>(r.offset.x) + r.extent.width > static_cast<int64_t>(sc->info.width) ||
        static_cast<int64_t>(r.offset.y) + r.extent.height > static_cast<int64_t>(sc->info.height))
        return XR_ERROR_SWAPCHAIN_RECT_INVALID;
    if (sub.imageArrayIndex >= sc->info.arraySize) return XR_ERROR_VALIDATION_FAILURE;
    out = sc;
    return XR_SUCCESS;
}

XrResult checkLayer(const Session& s, const XrCompositionLayerBaseHeader* layer) {
    if (!layer) return XR_ERROR_LAYER_INVALID;
    if (!lookupHandle<Space>(layer->space, Kind::Space)) return XR_ERROR_HANDLE_INVALID;
    Swapchain* sc = nullptr;
    if (layer->type == XR_TYPE_COMPOSITION_LAYER_PROJECTION) {
        const auto* proj = reinterpret_cast<const XrCompositionLayerProjection*>(layer);
        if (proj->viewCount != 2 || !proj->views) return XR_ERROR_VALIDATION_FAILURE;
        for (uint32_t v = 0; v < 2; ++v) {
            const XrCompositionLayerProjectionView& view = proj->views[v];
            if (view.type != XR_TYPE_COMPOSITION_LAYER_PROJECTION_VIEW) return XR_ERROR_VALIDATION_FAILURE;
            if (!validPose(view.pose)) return XR_ERROR_POSE_INVALID;
            if (XrResult r = checkSubImage(view.subImage, sc); r != XR_SUCCESS) return r;
            if (sc->depth) return XR_ERROR_LAYER_INVALID;
            for (auto* next = static_cast<const XrBaseInStructure*>(view.next); next; next = next->next) {
                if (next->type != XR_TYPE_COMPOSITION_LAYER_DEPTH_INFO_KHR) continue;
                if (!s.instance->ext[static_cast<size_t>(Ext::CompositionLayerDepth)]) return XR_ERROR_VALIDATION_FAILURE;
                const auto* depth = reinterpret_cast<const XrCompositionLayerDepthInfoKHR*>(next);
                Swapchain* dsc = nullptr;
                if (XrResult r = checkSubImage(depth->subImage, dsc); r != XR_SUCCESS) return r;
                if (!dsc->depth) return XR_ERROR_LAYER_INVALID;
                if (depth->minDepth < 0.0f || depth->minDepth > 1.0f || depth->maxDepth < 0.0f || depth->maxDepth > 1.0f ||
                    depth->minDepth > depth->maxDepth || depth->nearZ == depth->farZ)
                    return XR_ERROR_VALIDATION_FAILURE;
            }
        }
        return XR_SUCCESS;
    }
    if (layer->type == XR_TYPE_COMPOSITION_LAYER_QUAD) {
        const auto* quad = reinterpret_cast<const XrCompositionLayerQuad*>(layer);
        if (!validPose(quad->pose)) return XR_ERROR_POSE_INVALID;
        return checkSubImage(quad->subImage, sc);
    }
    return XR_ERROR_LAYER_INVALID;
}

}  // namespace

XrResult xrEndFrame(XrSession session, const XrFrameEndInfo* info) {
    std::lock_guard lock(runtime().mutex);
    Session* s = nullptr;
    if (XrResult r = checkSession(session, s); r != XR_SUCCESS) return r;
    if (!info || info->type != XR_TYPE_FRAME_END_INFO) return XR_ERROR_VALIDATION_FAILURE;
    if (!s->running) return XR_ERROR_SESSION_NOT_RUNNING;
    if (!s->frameBegun) return XR_ERROR_CALL_ORDER_INVALID;
    if (info->displayTime <= 0) return XR_ERROR_TIME_INVALID;
    if (info->environmentBlendMode != XR_ENVIRONMENT_BLEND_MODE_OPAQUE) return XR_ERROR_ENVIRONMENT_BLEND_MODE_UNSUPPORTED;
    if (info->layerCount > kMaxLayers) return XR_ERROR_LAYER_LIMIT_EXCEEDED;
    if (info->layerCount > 0 && !info->layers) return XR_ERROR_LAYER_INVALID;
    for (uint32_t i = 0; i < info->layerCount; ++i)
        if (XrResult r = checkLayer(*s, info->layers[i]); r != XR_SUCCESS) return r;
    s->frameBegun = false;
    if (!s->instance->settings.fixedStep) paceFrameEnded(*s, monotonicNow());
    const uint64_t frame = s->endCount++;
    if (s->state == XR_SESSION_STATE_SYNCHRONIZED && !s->exitRequested) {
        setSessionState(*s, XR_SESSION_STATE_VISIBLE);
        setSessionState(*s, XR_SESSION_STATE_FOCUSED);
    }
    const Settings& settings = s->instance->settings;
    if (!settings.captureDir.empty() && s->vk.valid && frame % settings.captureEvery == 0) {
        for (uint32_t i = 0; i < info->layerCount; ++i) {
            if (info->layers[i]->type != XR_TYPE_COMPOSITION_LAYER_PROJECTION) continue;
            const auto* proj = reinterpret_cast<const XrCompositionLayerProjection*>(info->layers[i]);
            std::error_code ec;
            std::filesystem::create_directories(settings.captureDir, ec);
            for (uint32_t v = 0; v < 2; ++v) {
                const XrSwapchainSubImage& sub = proj->views[v].subImage;
                Swapchain* sc = lookupHandle<Swapchain>(sub.swapchain, Kind::Swapchain);
                char name[64];
                std::snprintf(name, sizeof(name), "frame_%06llu_eye%u.png", static_cast<unsigned long long>(frame), v);
                const std::string file = (std::filesystem::path(settings.captureDir) / name).string();
                std::string error;
                if (!captureImage(*s, *sc, static_cast<uint32_t>(sc->lastReleased), sub.imageRect, sub.imageArrayIndex, file, error))
                    logError("capture " + file + ": " + error);
            }
            break;
        }
    }
    return ok(*s);
}

XrResult xrEnumerateReferenceSpaces(XrSession session, uint32_t capacity, uint32_t* count, XrReferenceSpaceType* spaces) {
    std::lock_guard lock(runtime().mutex);
    Session* s = nullptr;
    if (XrResult r = checkSession(session, s); r != XR_SUCCESS) return r;
    const bool floor = s->instance->ext[static_cast<size_t>(Ext::LocalFloor)];
    const XrReferenceSpaceType types[] = {XR_REFERENCE_SPACE_TYPE_VIEW, XR_REFERENCE_SPACE_TYPE_LOCAL, XR_REFERENCE_SPACE_TYPE_STAGE,
                                          kReferenceSpaceLocalFloor};
    return twoCall(capacity, count, spaces, floor ? 4u : 3u, [&](XrReferenceSpaceType& t, uint32_t i) { t = types[i]; });
}

XrResult xrCreateReferenceSpace(XrSession session, const XrReferenceSpaceCreateInfo* info, XrSpace* out) {
    std::lock_guard lock(runtime().mutex);
    Session* s = nullptr;
    if (XrResult r = checkSession(session, s); r != XR_SUCCESS) return r;
    if (!info || !out || info->type != XR_TYPE_REFERENCE_SPACE_CREATE_INFO) return XR_ERROR_VALIDATION_FAILURE;
    const auto type = info->referenceSpaceType;
    const bool known = type == XR_REFERENCE_SPACE_TYPE_VIEW || type == XR_REFERENCE_SPACE_TYPE_LOCAL ||
                       type == XR_REFERENCE_SPACE_TYPE_STAGE ||
                       (type == kReferenceSpaceLocalFloor && s->instance->ext[static_cast<size_t>(Ext::LocalFloor)]);
    if (!known) return XR_ERROR_REFERENCE_SPACE_UNSUPPORTED;
    if (!validPose(info->poseInReferenceSpace)) return XR_ERROR_POSE_INVALID;
    Space* sp = create<Space>(Kind::Space);
    sp->session = s;
    sp->reference = type;
    sp->offset = fromXr(info->poseInReferenceSpace);
    sp->offset.rotation = glm::normalize(sp->offset.rotation);
    s->spaces.push_back(sp);
    *out = toHandle<XrSpace>(sp);
    return ok(*s);
}

XrResult xrGetReferenceSpaceBoundsRect(XrSession session, XrReferenceSpaceType type, XrExtent2Df* bounds) {
    std::lock_guard lock(runtime().mutex);
    Session* s = nullptr;
    if (XrResult r = checkSession(session, s); r != XR_SUCCESS) return r;
    if (!bounds) return XR_ERROR_VALIDATION_FAILURE;
    const bool known = type == XR_REFERENCE_SPACE_TYPE_VIEW || type == XR_REFERENCE_SPACE_TYPE_LOCAL ||
                       type == XR_REFERENCE_SPACE_TYPE_STAGE ||
                       (type == kReferenceSpaceLocalFloor && s->instance->ext[static_cast<size_t>(Ext::LocalFloor)]);
    if (!known) return XR_ERROR_REFERENCE_SPACE_UNSUPPORTED;
    if (type == XR_REFERENCE_SPACE_TYPE_STAGE) {
        bounds->width = 4.0f;
        bounds->height = 4.0f;
        return ok(*s);
    }
    bounds->width = bounds->height = 0.0f;
    return XR_SPACE_BOUNDS_UNAVAILABLE;
}

XrResult xrDestroySpace(XrSpace space) {
    std::lock_guard lock(runtime().mutex);
    Space* sp = lookupHandle<Space>(space, Kind::Space);
    if (!sp) return XR_ERROR_HANDLE_INVALID;
    auto& list = sp->session->spaces;
    list.erase(std::remove(list.begin(), list.end(), sp), list.end());
    destroyObject(sp);
    return XR_SUCCESS;
}

XrResult xrLocateSpace(XrSpace space, XrSpace baseSpace, XrTime time, XrSpaceLocation* location) {
    std::lock_guard lock(runtime().mutex);
    Space* sp = lookupHandle<Space>(space, Kind::Space);
    Space* base = lookupHandle<Space>(baseSpace, Kind::Space);
    if (!sp || !base) return XR_ERROR_HANDLE_INVALID;
    if (sp->session != base->session) return XR_ERROR_VALIDATION_FAILURE;
    if (sp->session->instance->lost) return XR_ERROR_INSTANCE_LOST;
    if (!location || location->type != XR_TYPE_SPACE_LOCATION) return XR_ERROR_VALIDATION_FAILURE;
    if (time <= 0) return XR_ERROR_TIME_INVALID;
    XrSpaceVelocity* velocity = nullptr;
    for (auto* next = static_cast<XrBaseOutStructure*>(location->next); next; next = next->next)
        if (next->type == XR_TYPE_SPACE_VELOCITY) velocity = reinterpret_cast<XrSpaceVelocity*>(next);
    auto relative = [&](XrTime t, core::Transform& out) {
        core::Transform a, b;
        bool ta = false, tb = false;
        spacePose(*sp, t, a, ta);
        spacePose(*base, t, b, tb);
        out = inverse(b) * a;
        out.rotation = glm::normalize(out.rotation);
        return ta && tb;
    };
    core::Transform pose;
    const bool tracked = relative(time, pose);
    if (!tracked) {
        location->locationFlags = 0;
        location->pose = {{0, 0, 0, 1}, {0, 0, 0}};
        if (velocity) velocity->velocityFlags = 0;
        return ok(*sp->session);
    }
    location->pose = toXr(pose);
    location->locationFlags = XR_SPACE_LOCATION_POSITION_VALID_BIT | XR_SPACE_LOCATION_ORIENTATION_VALID_BIT |
                              XR_SPACE_LOCATION_POSITION_TRACKED_BIT | XR_SPACE_LOCATION_ORIENTATION_TRACKED_BIT;
    if (velocity) {
        constexpr XrTime dt = 1000000;  // 1 ms central difference
        core::Transform before, after;
        relative(time - dt, before);
        relative(time + dt, after);
        const core::Vec3 v = (after.position - before.position) / (2e-3f);
        core::Quat dq = after.rotation * glm::conjugate(before.rotation);
        if (dq.w < 0.0f) dq = -dq;
        const float sinHalf = std::sqrt(dq.x * dq.x + dq.y * dq.y + dq.z * dq.z);
        core::Vec3 w{0.0f};
        if (sinHalf > 1e-9f) {
            const float angle = 2.0f * std::atan2(sinHalf, dq.w);
            w = core::Vec3{dq.x, dq.y, dq.z} * (angle / sinHalf / 2e-3f);
        }
        velocity->linearVelocity = {v.x, v.y, v.z};
        velocity->angularVelocity = {w.x, w.y, w.z};
        velocity->velocityFlags = XR_SPACE_VELOCITY_LINEAR_VALID_BIT | XR_SPACE_VELOCITY_ANGULAR_VALID_BIT;
    }
    return ok(*sp->session);
}

XrResult xrLocateViews(XrSession session, const XrViewLocateInfo* info, XrViewState* viewState, uint32_t capacity,
                       uint32_t* count, XrView* views) {
    std::lock_guard lock(runtime().mutex);
    Session* s = nullptr;
    if (XrResult r = checkSession(session, s); r != XR_SUCCESS) return r;
    if (!info || info->type != XR_TYPE_VIEW_LOCATE_INFO || !viewState || viewState->type != XR_TYPE_VIEW_STATE || !count)
        return XR_ERROR_VALIDATION_FAILURE;
    if (info->viewConfigurationType != XR_VIEW_CONFIGURATION_TYPE_PRIMARY_STEREO) return XR_ERROR_VIEW_CONFIGURATION_TYPE_UNSUPPORTED;
    if (info->displayTime <= 0) return XR_ERROR_TIME_INVALID;
    Space* base = lookupHandle<Space>(info->space, Kind::Space);
    if (!base) return XR_ERROR_HANDLE_INVALID;
    *count = 2;
    if (capacity == 0) return XR_SUCCESS;
    if (capacity < 2) return XR_ERROR_SIZE_INSUFFICIENT;
    if (!views) return XR_ERROR_VALIDATION_FAILURE;
    for (uint32_t i = 0; i < 2; ++i)
        if (views[i].type != XR_TYPE_VIEW) return XR_ERROR_VALIDATION_FAILURE;
    Instance& inst = *s->instance;
    bool headTracked = false, present = false;
    const core::Transform head = devicePose(inst, core::BindPoint::Head, motionTime(inst, info->displayTime), headTracked, present);
    core::Transform b;
    bool baseTracked = false;
    spacePose(*base, info->displayTime, b, baseTracked);
    const bool tracked = headTracked && baseTracked;
    viewState->viewStateFlags = tracked ? (XR_VIEW_STATE_POSITION_VALID_BIT | XR_VIEW_STATE_ORIENTATION_VALID_BIT |
                                           XR_VIEW_STATE_POSITION_TRACKED_BIT | XR_VIEW_STATE_ORIENTATION_TRACKED_BIT)
                                        : 0;
    const float halfIpd = inst.settings.ipdMm * 0.0005f;
    constexpr float kDeg = 3.14159265358979f / 180.0f;
    const auto& fov = inst.settings.fovDegrees;
    for (uint32_t i = 0; i < 2; ++i) {
        const core::Transform eye = head * core::Transform{{i == 0 ? -halfIpd : halfIpd, 0.0f, 0.0f}, core::kIdentityQuat};
        core::Transform rel = inverse(b) * eye;
        rel.rotation = glm::normalize(rel.rotation);
        views[i].pose = toXr(rel);
        // Mirror-symmetric eyes: the left eye's inner (right) side is the right eye's inner (left) side.
        const float left = i == 0 ? fov[0] : -fov[1];
        const float right = i == 0 ? fov[1] : -fov[0];
        views[i].fov = {left * kDeg, right * kDeg, fov[2] * kDeg, fov[3] * kDeg};
    }
    return ok(*s);
}

}  // namespace posesynth::xrsim
