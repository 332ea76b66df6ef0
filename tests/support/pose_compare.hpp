#pragma once
// Comparing Poses in tests: bit for bit (a codec's or an optimised path's promise) and the angle
// between two rotations in degrees (a quantiser's bound). Header-only; needs posesynth::core.

#include "posesynth/core/pose.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

namespace posesynth::test {

// Every field's bytes equal: anchor, pelvis offset and each joint.
inline bool bitIdentical(const core::Pose& a, const core::Pose& b) {
    auto same = [](const auto& x, const auto& y) { return std::memcmp(&x, &y, sizeof x) == 0; };
    if (!same(a.anchorPosition, b.anchorPosition) || !same(a.anchorRotation, b.anchorRotation) ||
        !same(a.pelvisOffset, b.pelvisOffset) || a.joints.size() != b.joints.size())
        return false;
    for (size_t j = 0; j < a.joints.size(); ++j)
        if (!same(a.joints[j], b.joints[j])) return false;
    return true;
}

// The rotation from a to b in degrees (q and -q are the same rotation).
inline float angleDegrees(const core::Quat& a, const core::Quat& b) {
    const float d = std::fabs(a.w * b.w + a.x * b.x + a.y * b.y + a.z * b.z);
    return 2.0f * std::acos(std::min(1.0f, d)) * 57.29578f;
}

// Pointers to each Pose, for the codec's span-of-pointers interfaces.
inline std::vector<const core::Pose*> pointers(const std::vector<core::Pose>& poses) {
    std::vector<const core::Pose*> out;
    for (const auto& p : poses) out.push_back(&p);
    return out;
}

inline std::vector<core::Pose*> pointers(std::vector<core::Pose>& poses) {
    std::vector<core::Pose*> out;
    for (auto& p : poses) out.push_back(&p);
    return out;
}

}  // namespace posesynth::test
