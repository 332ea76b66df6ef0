#include "client_impl.hpp"

namespace posesynth::net {

namespace {

// Slerp along the shortest arc for any t (t > 1 extrapolates).
core::Quat slerpAny(core::Quat a, core::Quat b, float t) {
    if (glm::dot(a, b) < 0.0f) b = -b;
    if (t >= 0.0f && t <= 1.0f) return core::slerpShortest(a, b, t);
    return glm::normalize(glm::slerp(a, b, t));
}

}  // namespace

bool Client::posesAt(int64_t displayNs, std::span<core::Pose* const> poses, double* ageMs, uint32_t* tickShown) {
    Impl& m = *impl_;
    // The two newest frames around the target time (server clock), by evaluation time.
    const Impl::Frame* newest = nullptr;
    for (const Impl::Frame& f : m.frames)
        if (f.tick && (!newest || *f.tick > *newest->tick)) newest = &f;
    if (!newest) return false;
    const double delayNs = m.delayNs();
    const double target = double(displayNs) + m.offsetNs - delayNs;
    const Impl::Frame* before = nullptr;
    const Impl::Frame* after = nullptr;
    for (const Impl::Frame& f : m.frames) {
        if (!f.tick) continue;
        if (double(f.evalServerNs) <= target && (!before || f.evalServerNs > before->evalServerNs)) before = &f;
        if (double(f.evalServerNs) > target && (!after || f.evalServerNs < after->evalServerNs)) after = &f;
    }
    const Impl::Frame* a = before;
    const Impl::Frame* b = after;
    float t = 0.0f;
    if (a && b) {
        t = float((target - double(a->evalServerNs)) / double(std::max<int64_t>(1, b->evalServerNs - a->evalServerNs)));
    } else if (a) {
        // Late: extrapolate from the frame before it, at most maxExtrapolationMs.
        const Impl::Frame* prev = nullptr;
        for (const Impl::Frame& f : m.frames)
            if (f.tick && f.evalServerNs < a->evalServerNs && (!prev || f.evalServerNs > prev->evalServerNs)) prev = &f;
        if (prev) {
            const double ahead = std::min(target - double(a->evalServerNs), m.options.maxExtrapolationMs * 1e6);
            // Along the pair's span, at least its ticks at the nominal rate: two ticks a slow server
            // evaluated close together are not extrapolated far beyond them.
            const double tickNs = 1e9 / std::max(1.0, m.welcome.tickRateHz);
            const double span =
                std::max(double(a->evalServerNs - prev->evalServerNs), double(*a->tick - *prev->tick) * tickNs);
            t = 1.0f + float(ahead / std::max(1.0, span));
            b = a;
            a = prev;
        } else {
            b = a;
        }
    } else {
        a = b;  // everything is newer than the target: show the oldest
    }
    for (size_t i = 0; i < poses.size() && i < a->poses.size(); ++i) {
        const core::Pose& pa = a->poses[i];
        const core::Pose& pb = b->poses[i];
        core::Pose& out = *poses[i];
        if (a == b || t == 0.0f) {
            out.anchorPosition = pa.anchorPosition;
            out.anchorRotation = pa.anchorRotation;
            out.pelvisOffset = pa.pelvisOffset;
            std::copy(pa.joints.begin(), pa.joints.end(), out.joints.begin());
            continue;
        }
        out.anchorPosition = pa.anchorPosition + (pb.anchorPosition - pa.anchorPosition) * t;
        out.anchorRotation = slerpAny(pa.anchorRotation, pb.anchorRotation, t);
        out.pelvisOffset = pa.pelvisOffset + (pb.pelvisOffset - pa.pelvisOffset) * t;
        for (size_t j = 0; j < out.joints.size() && j < pa.joints.size(); ++j)
            out.joints[j] = slerpAny(pa.joints[j], pb.joints[j], t);
    }
    if (tickShown) *tickShown = *(t > 0.0f ? b : a)->tick;
    if (ageMs) {
        const Impl::Frame* used = t > 0.0f ? b : a;
        *ageMs =
            used->oldestRigServerNs ? (double(displayNs) + m.offsetNs - double(used->oldestRigServerNs)) * 1e-6 : -1.0;
    }
    return true;
}

bool Client::posesForTick(uint32_t tick, std::span<core::Pose* const> poses) {
    const Impl::Frame* f = impl_->find(tick);
    if (!f) return false;
    for (size_t i = 0; i < poses.size() && i < f->poses.size(); ++i) {
        poses[i]->anchorPosition = f->poses[i].anchorPosition;
        poses[i]->anchorRotation = f->poses[i].anchorRotation;
        poses[i]->pelvisOffset = f->poses[i].pelvisOffset;
        std::copy(f->poses[i].joints.begin(), f->poses[i].joints.end(), poses[i]->joints.begin());
    }
    return true;
}

}  // namespace posesynth::net
