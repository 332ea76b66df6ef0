// xr::Context, frames: waitFrame (times, layer pacing), beginFrame/endFrame, spaces and views.
#include "context_impl.hpp"
#include "posesynth/core/clock.hpp"

#include <ctime>
#include <thread>

namespace posesynth::xr {

namespace {

constexpr float kLocalFloorEstimate = 1.6f;  // LOCAL fallback: the floor is this far below the first head pose

}  // namespace

FrameTiming Context::Impl::waitFrame() {
    FrameTiming t;
    if (!running || session == XR_NULL_HANDLE) return t;
    XrFrameWaitInfo wi{XR_TYPE_FRAME_WAIT_INFO};
    XrFrameState fs{XR_TYPE_FRAME_STATE};
    if (XR_FAILED(PS_XR(log, xrWaitFrame(session, &wi, &fs)))) {
        checkLoss();
        return t;
    }
    t.valid = true;
    t.shouldRender = fs.shouldRender == XR_TRUE;
    t.predictedDisplayPeriod = fs.predictedDisplayPeriod;
    runtimeDisplayTime = fs.predictedDisplayTime;
    XrTime time = fs.predictedDisplayTime;
    // A headless session whose runtime answers 0 has no frame loop at all (no compositor): such
    // a runtime returns at once and refuses xrBeginFrame, so the layer paces the frames itself.
    pacedByLayer = sessionHeadless && time == 0;
    if (time == 0) {
        // Some headless runtimes answer 0: predict "now + one period" on the runtime's clock.
        const int64_t period = fs.predictedDisplayPeriod > 0 ? fs.predictedDisplayPeriod : 11'111'111;
        if (pacedByLayer) {
            const int64_t now = hostNowNs();
            if (nextPacedSlotNs == 0 || nextPacedSlotNs < now - period)
                nextPacedSlotNs = now;  // first frame, or fell behind
            if (nextPacedSlotNs > now) std::this_thread::sleep_for(std::chrono::nanoseconds(nextPacedSlotNs - now));
            nextPacedSlotNs += period;
        }
        const int64_t hostNs = core::monotonicNs();
        timespec ts = core::toTimespec(hostNs);
        XrTime now = 0;
        if (convertTimespec != nullptr && XR_SUCCEEDED(PS_XR(log, convertTimespec(instance, &ts, &now))))
            time = now + period;
        else
            time = lastDisplayTime > 0 ? lastDisplayTime + period
                                       : static_cast<XrTime>(hostNs) + period;
        t.timeFromClock = true;
    }
    lastDisplayTime = time;
    t.predictedDisplayTime = time;
    t.predictedDisplayTimeSeconds = static_cast<double>(time) * 1e-9;
    if (t.timeFromClock) {
        t.hostTimeMissing = "the runtime predicts no display time (xrWaitFrame answered 0)";
    } else if (convertToTimespec == nullptr) {
        t.hostTimeMissing = hostClockMissing();
    } else if (xrTimeToHostNs(time, t.predictedDisplayHostNs)) {
        t.hostTimeValid = true;
        t.hostTimeMissing = nullptr;
    } else {
        t.hostTimeMissing = "xrConvertTimeToTimespecTimeKHR failed for the predicted display time";
    }
    return t;
}

bool Context::Impl::beginFrame() {
    if (!running || session == XR_NULL_HANDLE) return false;
    if (pacedByLayer) {  // the runtime has no frame loop to begin
        frameBegun = true;
        ++stats.framesBegun;
        return true;
    }
    XrFrameBeginInfo bi{XR_TYPE_FRAME_BEGIN_INFO};
    if (XR_FAILED(PS_XR(log, xrBeginFrame(session, &bi)))) {
        checkLoss();
        return false;
    }
    frameBegun = true;
    ++stats.framesBegun;
    return true;
}

core::TrackedPose Context::Impl::locate(XrSpace space, XrTime time) {
    core::TrackedPose out;
    if (space == XR_NULL_HANDLE || floorSpace == XR_NULL_HANDLE) return out;
    XrSpaceLocation loc{XR_TYPE_SPACE_LOCATION};
    if (XR_FAILED(PS_XR(log, xrLocateSpace(space, floorSpace, time, &loc)))) return out;
    out.positionValid = (loc.locationFlags & XR_SPACE_LOCATION_POSITION_VALID_BIT) != 0;
    out.orientationValid = (loc.locationFlags & XR_SPACE_LOCATION_ORIENTATION_VALID_BIT) != 0;
    out.tracked = out.positionValid && out.orientationValid &&
                  (loc.locationFlags & XR_SPACE_LOCATION_POSITION_TRACKED_BIT) != 0 &&
                  (loc.locationFlags & XR_SPACE_LOCATION_ORIENTATION_TRACKED_BIT) != 0;
    if (out.positionValid || out.orientationValid) out.pose = toTransform(loc.pose);
    return out;
}

// LOCAL fallback: once the head is first seen, re-create LOCAL shifted so that the floor is
// kLocalFloorEstimate below that head pose (y = 0 at the floor, like STAGE).
void Context::Impl::estimateFloor(XrTime time) {
    const core::TrackedPose head = locate(viewSpace, time);
    if (!head.positionValid) return;
    XrReferenceSpaceCreateInfo rs{XR_TYPE_REFERENCE_SPACE_CREATE_INFO};
    rs.referenceSpaceType = XR_REFERENCE_SPACE_TYPE_LOCAL;
    rs.poseInReferenceSpace = identityPose();
    rs.poseInReferenceSpace.position.y = head.pose.position.y - kLocalFloorEstimate;
    XrSpace shifted = XR_NULL_HANDLE;
    if (XR_FAILED(PS_XR(log, xrCreateReferenceSpace(session, &rs, &shifted)))) return;
    PS_XR(log, xrDestroySpace(floorSpace));
    floorSpace = shifted;
    floorEstimatePending = false;
}

const Views& Context::Impl::locateViews(const FrameTiming& t) {
    views.valid = false;
    if (!running || session == XR_NULL_HANDLE || !t.valid) return views;
    XrViewLocateInfo li{XR_TYPE_VIEW_LOCATE_INFO};
    li.viewConfigurationType = kViewConfig;
    li.displayTime = t.predictedDisplayTime;
    li.space = floorSpace;
    XrViewState vs{XR_TYPE_VIEW_STATE};
    XrView xv[2]{{XR_TYPE_VIEW}, {XR_TYPE_VIEW}};
    uint32_t n = 0;
    if (XR_FAILED(PS_XR(log, xrLocateViews(session, &li, &vs, 2, &n, xv))) || n != 2) {
        checkLoss();
        return views;
    }
    constexpr XrViewStateFlags need = XR_VIEW_STATE_POSITION_VALID_BIT | XR_VIEW_STATE_ORIENTATION_VALID_BIT;
    views.valid = (vs.viewStateFlags & need) == need;
    views.positionTracked = (vs.viewStateFlags & XR_VIEW_STATE_POSITION_TRACKED_BIT) != 0;
    views.orientationTracked = (vs.viewStateFlags & XR_VIEW_STATE_ORIENTATION_TRACKED_BIT) != 0;
    for (int eye = 0; eye < 2; ++eye) {
        views.eyes[eye].pose = toTransform(xv[eye].pose);
        views.eyes[eye].fov = {xv[eye].fov.angleLeft, xv[eye].fov.angleRight, xv[eye].fov.angleUp,
                               xv[eye].fov.angleDown};
    }
    return views;
}

bool Context::Impl::endFrame(const Views* rendered) {
    if (!frameBegun || session == XR_NULL_HANDLE) return false;
    frameBegun = false;
    if (pacedByLayer) {
        ++stats.framesEnded;
        return true;
    }
    XrCompositionLayerProjectionView pv[2]{{XR_TYPE_COMPOSITION_LAYER_PROJECTION_VIEW},
                                           {XR_TYPE_COMPOSITION_LAYER_PROJECTION_VIEW}};
    XrCompositionLayerProjection layer{XR_TYPE_COMPOSITION_LAYER_PROJECTION};
    const XrCompositionLayerBaseHeader* layers[1] = {reinterpret_cast<const XrCompositionLayerBaseHeader*>(&layer)};
    XrFrameEndInfo ei{XR_TYPE_FRAME_END_INFO};
    ei.displayTime = runtimeDisplayTime;
    ei.environmentBlendMode = blendMode;
    ei.layerCount = 0;
    ei.layers = nullptr;
    if (rendered != nullptr && !sessionHeadless && swapchainHandles[0] != XR_NULL_HANDLE) {
        for (int eye = 0; eye < 2; ++eye) {
            pv[eye].pose = toPosef(rendered->eyes[eye].pose);
            const Fov& f = rendered->eyes[eye].fov;
            pv[eye].fov = {f.angleLeft, f.angleRight, f.angleUp, f.angleDown};
            pv[eye].subImage.swapchain = swapchainHandles[eye];
            pv[eye].subImage.imageRect.offset = {0, 0};
            pv[eye].subImage.imageRect.extent = {static_cast<int32_t>(swapchains[eye].width),
                                                 static_cast<int32_t>(swapchains[eye].height)};
            pv[eye].subImage.imageArrayIndex = 0;
        }
        layer.space = floorSpace;
        layer.viewCount = 2;
        layer.views = pv;
        ei.layerCount = 1;
        ei.layers = layers;
    }
    if (XR_FAILED(PS_XR(log, xrEndFrame(session, &ei)))) {
        checkLoss();
        return false;
    }
    ++stats.framesEnded;
    return true;
}

}  // namespace posesynth::xr
