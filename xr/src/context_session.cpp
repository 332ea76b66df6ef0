// xr::Context, session lifecycle: creation, the state machine, loss and recovery with backoff.
#include "context_impl.hpp"

#include <thread>

namespace posesynth::xr {

namespace {

SessionState fromXr(XrSessionState s) {
    switch (s) {
        case XR_SESSION_STATE_IDLE:
            return SessionState::Idle;
        case XR_SESSION_STATE_READY:
            return SessionState::Ready;
        case XR_SESSION_STATE_SYNCHRONIZED:
            return SessionState::Synchronized;
        case XR_SESSION_STATE_VISIBLE:
            return SessionState::Visible;
        case XR_SESSION_STATE_FOCUSED:
            return SessionState::Focused;
        case XR_SESSION_STATE_STOPPING:
            return SessionState::Stopping;
        case XR_SESSION_STATE_LOSS_PENDING:
            return SessionState::LossPending;
        case XR_SESSION_STATE_EXITING:
            return SessionState::Exiting;
        default:
            return SessionState::Unknown;
    }
}

}  // namespace

core::Status Context::Impl::createSession() {
    if (instance == XR_NULL_HANDLE) return core::Status::error("no OpenXR instance");
    XrSessionCreateInfo ci{XR_TYPE_SESSION_CREATE_INFO};
    ci.systemId = systemId;
    XrGraphicsBindingVulkan2KHR gb{XR_TYPE_GRAPHICS_BINDING_VULKAN2_KHR};
    if (!sessionHeadless) {
        if (core::Status s = ensureRequirements(); !s) return s;
        // After a recovery the runtime must still want the renderer's device.
        core::Result<VkPhysicalDevice> pd = physicalDevice(binding.instance);
        if (!pd) return pd.status();
        if (pd.value() != binding.physicalDevice)
            return core::Status::error(
                "the OpenXR runtime wants a different VkPhysicalDevice than the renderer's; "
                "recreate the Vulkan device with Context::physicalDevice()");
        gb.instance = binding.instance;
        gb.physicalDevice = binding.physicalDevice;
        gb.device = binding.device;
        gb.queueFamilyIndex = binding.queueFamilyIndex;
        gb.queueIndex = binding.queueIndex;
        ci.next = &gb;
    }
    if (XR_FAILED(PS_XR(log, xrCreateSession(instance, &ci, &session)))) {
        session = XR_NULL_HANDLE;
        return core::Status::error("cannot create the OpenXR session: " + describe(log.lastFailure));
    }
    state = SessionState::Idle;
    running = false;
    frameBegun = false;

    XrReferenceSpaceCreateInfo rs{XR_TYPE_REFERENCE_SPACE_CREATE_INFO};
    rs.poseInReferenceSpace = identityPose();
    rs.referenceSpaceType = XR_REFERENCE_SPACE_TYPE_VIEW;
    PS_XR(log, xrCreateReferenceSpace(session, &rs, &viewSpace));

    uint32_t n = 0;
    XrReferenceSpaceType types[16];
    PS_XR(log, xrEnumerateReferenceSpaces(session, 16, &n, types));
    auto offers = [&](XrReferenceSpaceType t) { return std::find(types, types + n, t) != types + n; };
    // LOCAL_FLOOR, else STAGE, else LOCAL with the floor estimated at the first head pose. A
    // space the runtime lists but refuses (e.g. an API layer that predates XR_EXT_local_floor)
    // falls through to the next.
    floorEstimatePending = false;
    floorSpace = XR_NULL_HANDLE;
    struct Candidate {
        XrReferenceSpaceType type;
        const char* kind;
        bool usable;
    };
    const Candidate candidates[] = {
        {XR_REFERENCE_SPACE_TYPE_LOCAL_FLOOR_EXT, "LOCAL_FLOOR",
         hasLocalFloor && offers(XR_REFERENCE_SPACE_TYPE_LOCAL_FLOOR_EXT) &&
             (options.floorSpace == FloorSpace::Auto || options.floorSpace == FloorSpace::LocalFloor)},
        {XR_REFERENCE_SPACE_TYPE_STAGE, "STAGE",
         offers(XR_REFERENCE_SPACE_TYPE_STAGE) && options.floorSpace != FloorSpace::LocalEstimate},
        {XR_REFERENCE_SPACE_TYPE_LOCAL, "LOCAL-1.6m", true}};
    for (const Candidate& c : candidates) {
        if (!c.usable) continue;
        rs.referenceSpaceType = c.type;
        if (XR_SUCCEEDED(PS_XR(log, xrCreateReferenceSpace(session, &rs, &floorSpace)))) {
            floorKind = c.kind;
            floorEstimatePending = c.type == XR_REFERENCE_SPACE_TYPE_LOCAL;
            break;
        }
        floorSpace = XR_NULL_HANDLE;
    }
    if (floorSpace == XR_NULL_HANDLE)
        return core::Status::error("cannot create the floor-level space: " + describe(log.lastFailure));

    auto actionSpace = [&](XrAction a, XrPath sub, XrSpace& out) {
        if (a == XR_NULL_HANDLE) return;
        XrActionSpaceCreateInfo as{XR_TYPE_ACTION_SPACE_CREATE_INFO};
        as.action = a;
        as.subactionPath = sub;
        as.poseInActionSpace = identityPose();
        PS_XR(log, xrCreateActionSpace(session, &as, &out));
    };
    for (int h = 0; h < 2; ++h) {
        actionSpace(gripAction, handPaths[h], gripSpaces[h]);
        actionSpace(aimAction, handPaths[h], aimSpaces[h]);
    }
    for (size_t i = 0; i < kTrackerRoleCount; ++i)
        if (roleBound[i]) actionSpace(trackerAction, rolePaths[i], trackerSpaces[i]);

    XrSessionActionSetsAttachInfo ai{XR_TYPE_SESSION_ACTION_SETS_ATTACH_INFO};
    ai.countActionSets = 1;
    ai.actionSets = &actionSet;
    PS_XR(log, xrAttachSessionActionSets(session, &ai));

    if (systemHandTracking && options.binds.handJoints && createHandTracker != nullptr) {
        for (int h = 0; h < 2; ++h) {
            XrHandTrackerCreateInfoEXT hi{XR_TYPE_HAND_TRACKER_CREATE_INFO_EXT};
            hi.hand = h == 0 ? XR_HAND_LEFT_EXT : XR_HAND_RIGHT_EXT;
            hi.handJointSet = XR_HAND_JOINT_SET_DEFAULT_EXT;
            PS_XR(log, createHandTracker(session, &hi, &handTrackers[h]));
        }
    }
    if (!sessionHeadless) {
        core::Status s = createSwapchains();
        if (!s) return s;
    }
    profiles = {InteractionProfile::None, InteractionProfile::None};
    profilesQueried = false;
    buttons = {};
    calibrateHeld = false;
    return core::Status::ok();
}

void Context::Impl::destroySession() {
    if (session == XR_NULL_HANDLE) return;
    for (XrHandTrackerEXT& h : handTrackers) {
        if (h != XR_NULL_HANDLE && destroyHandTracker != nullptr) PS_XR(log, destroyHandTracker(h));
        h = XR_NULL_HANDLE;
    }
    auto destroySpace = [&](XrSpace& s) {
        if (s != XR_NULL_HANDLE) PS_XR(log, xrDestroySpace(s));
        s = XR_NULL_HANDLE;
    };
    for (XrSpace& s : gripSpaces) destroySpace(s);
    for (XrSpace& s : aimSpaces) destroySpace(s);
    for (XrSpace& s : trackerSpaces) destroySpace(s);
    destroySpace(viewSpace);
    destroySpace(floorSpace);
    for (XrSwapchain& s : swapchainHandles) {
        if (s != XR_NULL_HANDLE) PS_XR(log, xrDestroySwapchain(s));
        s = XR_NULL_HANDLE;
    }
    for (SwapchainImages& s : swapchains) s = SwapchainImages{};
    PS_XR(log, xrDestroySession(session));
    session = XR_NULL_HANDLE;
    running = false;
    frameBegun = false;
    pacedByLayer = false;
    nextPacedSlotNs = 0;
}

void Context::Impl::markLost(PollResult* r) {
    if (lost) return;
    ++stats.losses;
    destroySession();
    destroyInstance();
    log.lost = false;
    log.lossPending = false;
    lost = true;
    state = SessionState::Lost;
    lostSince = Clock::now();
    retryDelayMs = std::max(1, options.recoveryInitialDelayMs);
    nextRetry = lostSince + std::chrono::milliseconds(retryDelayMs);
    lossReported = r != nullptr;
    if (r != nullptr) {
        r->lost = true;
        r->stateChanged = true;
        if (r->transitionCount < r->transitions.size()) r->transitions[r->transitionCount++] = SessionState::Lost;
    }
}

// A real runtime takes only the Vulkan instance and device its new XrInstance made: the app's
// hook rebuilds them through it (setGraphicsRebuild).
core::Status Context::Impl::rebuildBinding() {
    if (sessionHeadless || !rebuildGraphics) return core::Status::ok();
    if (core::Status s = ensureRequirements(); !s) return s;
    core::Result<VulkanBinding> b = rebuildGraphics();
    if (!b) return core::Status::error("rebuilding the Vulkan device through the new instance: " + b.message());
    if (!b->instance || !b->physicalDevice || !b->device)
        return core::Status::error("rebuilding the Vulkan device: the new binding has a null handle");
    binding = b.value();
    ++stats.graphicsRebuilds;
    return core::Status::ok();
}

void Context::Impl::tryRecover(PollResult& r) {
    r.lost = true;
    const Clock::time_point now = Clock::now();
    if (now < nextRetry) return;
    ++stats.recoveryAttempts;
    core::Status s = createInstance();
    if (s && sessionWanted) {
        s = rebuildBinding();
        if (s) s = createSession();
        if (!s) {
            destroySession();
            destroyInstance();
            // A session that cannot be made on a working instance will not get better by waiting.
            recoveryError = "while recovering from the runtime loss (new instance made): " + s.message();
            r.failed = true;
            r.exitRequested = true;
            return;
        }
    }
    if (s) {
        lost = false;
        r.lost = false;
        r.recovered = true;
        r.stateChanged = true;
        r.state = state;
        r.transitions[r.transitionCount++] = state;
        return;
    }
    recoveryError = s.message();
    if (options.recoveryGiveUpMs > 0 && now - lostSince > std::chrono::milliseconds(options.recoveryGiveUpMs)) {
        r.failed = true;
        r.exitRequested = true;
        return;
    }
    retryDelayMs = std::min(retryDelayMs * 2, std::max(retryDelayMs, options.recoveryMaxDelayMs));
    nextRetry = now + std::chrono::milliseconds(retryDelayMs);
}

void Context::Impl::handleState(XrSessionState s, PollResult& r) {
    state = fromXr(s);
    r.stateChanged = true;
    if (r.transitionCount < r.transitions.size()) r.transitions[r.transitionCount++] = state;
    switch (s) {
        case XR_SESSION_STATE_READY: {
            XrSessionBeginInfo bi{XR_TYPE_SESSION_BEGIN_INFO};
            bi.primaryViewConfigurationType = kViewConfig;
            if (XR_SUCCEEDED(PS_XR(log, xrBeginSession(session, &bi)))) running = true;
            break;
        }
        case XR_SESSION_STATE_STOPPING:
            if (running) PS_XR(log, xrEndSession(session));
            running = false;
            frameBegun = false;
            break;
        case XR_SESSION_STATE_LOSS_PENDING:
            markLost(&r);
            break;
        case XR_SESSION_STATE_EXITING:
            destroySession();
            state = SessionState::Exiting;
            sessionWanted = false;
            r.exitRequested = true;
            break;
        default:
            break;
    }
}

PollResult Context::Impl::pollEvents() {
    PollResult r;
    if (lost) {
        if (!lossReported) {  // lost inside a frame call: report it with the next poll
            lossReported = true;
            r.stateChanged = true;
            r.transitions[r.transitionCount++] = SessionState::Lost;
        }
        tryRecover(r);
        r.state = state;
        return r;
    }
    if (instance == XR_NULL_HANDLE || (session == XR_NULL_HANDLE && state == SessionState::Exiting)) {
        r.state = state;
        r.exitRequested = state == SessionState::Exiting;  // sticky: the session is gone
        return r;
    }
    while (true) {
        XrEventDataBuffer ev{XR_TYPE_EVENT_DATA_BUFFER};
        const XrResult pr = PS_XR(log, xrPollEvent(instance, &ev));
        if (pr != XR_SUCCESS) break;  // XR_EVENT_UNAVAILABLE, or a failure (loss is checked below)
        switch (ev.type) {
            case XR_TYPE_EVENT_DATA_EVENTS_LOST:
                r.eventsLost += reinterpret_cast<const XrEventDataEventsLost&>(ev).lostEventCount;
                break;
            case XR_TYPE_EVENT_DATA_INSTANCE_LOSS_PENDING:
                markLost(&r);
                break;
            case XR_TYPE_EVENT_DATA_INTERACTION_PROFILE_CHANGED:
                updateProfiles();
                r.interactionProfileChanged = true;
                break;
            case XR_TYPE_EVENT_DATA_SESSION_STATE_CHANGED: {
                const auto& sc = reinterpret_cast<const XrEventDataSessionStateChanged&>(ev);
                if (sc.session == session) handleState(sc.state, r);
                break;
            }
            default:
                break;  // reference space changes: the floor space is re-read by the runtime itself
        }
        if (lost || instance == XR_NULL_HANDLE) break;
    }
    if (!lost && (log.lost || log.lossPending)) markLost(&r);
    r.state = state;
    return r;
}

bool Context::Impl::requestExit() {
    if (session == XR_NULL_HANDLE) return false;
    if (running) return XR_SUCCEEDED(PS_XR(log, xrRequestExitSession(session)));
    // Not begun: there is nothing to stop; leave at once.
    destroySession();
    state = SessionState::Exiting;
    sessionWanted = false;
    return true;
}

void Context::Impl::checkLoss() {
    if (log.lost) markLost();
}

}  // namespace posesynth::xr
