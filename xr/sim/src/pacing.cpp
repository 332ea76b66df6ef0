// Just-in-time frame pacing in real time, as a compositor paces its apps (Monado wakes an app from
// its measured frame times plus a margin): xrWaitFrame returns at display time - (frame time +
// margin), where the frame time is xrWaitFrame's return to the frame's GPU work done (a fence the
// runtime submits on the app's queue at xrEndFrame), or to xrEndFrame for a session without Vulkan.
// The estimate is the median of the last 16 samples (a running estimate that one slow frame does
// not move); a frame slower than estimate + margin would miss its slot on a real compositor. Until
// a frame has been measured the lead is a whole period, as before. README.md "Time" documents it.
#include "runtime.hpp"

#include <algorithm>

namespace posesynth::xrsim {

XrTime paceLead(const Session& s, XrTime period) {
    const Pacing& p = s.pacing;
    if (p.count == 0) return period;
    std::array<XrTime, kPaceHistory> sorted{};
    std::copy_n(p.frameNs.begin(), p.count, sorted.begin());
    const size_t rank = p.count / 2;
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(rank),
                     sorted.begin() + static_cast<std::ptrdiff_t>(p.count));
    // A lead over a few periods would only pile frames up: past that, the app is simply late.
    return std::min(sorted[rank] + kPaceMarginNs, 4 * period);
}

void paceRecord(Session& s, XrTime frameNs) {
    Pacing& p = s.pacing;
    if (frameNs <= 0) return;
    p.frameNs[p.next] = frameNs;
    p.next = (p.next + 1) % kPaceHistory;
    p.count = std::min(p.count + 1, kPaceHistory);
}

void paceFrameEnded(Session& s, XrTime now) {
    Pacing& p = s.pacing;
    if (p.beganWake == 0) return;
    VulkanBinding& vk = s.vk;
    if (!vk.valid || !vk.paceFence || p.gpuPending) {
        // Without Vulkan (or with the previous mark still out) the CPU part is what is known.
        if (!vk.valid) paceRecord(s, now - p.beganWake);
        return;
    }
    // Signalled once everything the app submitted before xrEndFrame has finished.
    if (vk.fn.resetFences(vk.device, 1, &vk.paceFence) != VK_SUCCESS) return;
    if (vk.fn.queueSubmit(vk.queue, 0, nullptr, vk.paceFence) != VK_SUCCESS) return;
    p.gpuPending = true;
    p.gpuWake = p.beganWake;
}

XrTime paceWaitGpu(const VulkanBinding& vk, XrTime until) {
    const XrTime now = monotonicNow();
    const uint64_t timeout = until > now ? static_cast<uint64_t>(until - now) : 0;
    if (vk.fn.waitForFences(vk.device, 1, &vk.paceFence, VK_TRUE, timeout) != VK_SUCCESS) return 0;
    return monotonicNow();
}

}  // namespace posesynth::xrsim
