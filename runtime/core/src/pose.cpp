#include "posesynth/core/pose.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>

namespace posesynth::core {

Pose Pose::rest(LayoutPtr layout) {
    Pose pose;
    const size_t n = layout ? layout->jointCount() : 0;
    pose.layout = std::move(layout);
    pose.joints.assign(n, kIdentityQuat);
    return pose;
}

void copyPoseValues(const Pose& from, Pose& to) {
    assert(from.joints.size() == to.joints.size());
    to.anchorPosition = from.anchorPosition;
    to.anchorRotation = from.anchorRotation;
    to.pelvisOffset = from.pelvisOffset;
    std::copy(from.joints.begin(), from.joints.end(), to.joints.begin());
}

void computeWorldTransforms(const Pose& pose, std::span<Transform> out) {
    const PoseLayout& layout = *pose.layout;
    assert(out.size() == layout.jointCount() && pose.joints.size() == layout.jointCount());
    const Transform anchor = pose.anchor();
    for (size_t j = 0; j < layout.jointCount(); ++j) {
        const int32_t parent = layout.parent(j);
        if (parent == PoseLayout::kRoot) {
            out[j].position = transformPoint(anchor, layout.restOffset(j) + pose.pelvisOffset);
            out[j].rotation = anchor.rotation * pose.joints[j];
        } else {
            const Transform& p = out[static_cast<size_t>(parent)];
            out[j].position = p.position + p.rotation * layout.restOffset(j);
            out[j].rotation = p.rotation * pose.joints[j];
        }
    }
}

namespace {

bool fixRotation(Quat& q, const Quat& fallback, SanitizeReport& report) {
    const float len2 = glm::dot(q, q);
    if (!isFinite(q) || !(len2 > 1e-12f)) {
        const float fl2 = glm::dot(fallback, fallback);
        q = (isFinite(fallback) && fl2 > 1e-12f) ? fallback / std::sqrt(fl2) : kIdentityQuat;
        ++report.replaced;
        return true;
    }
    if (std::abs(len2 - 1.0f) > 1e-5f) {
        q /= std::sqrt(len2);
        ++report.normalised;
    }
    return false;
}

void fixVector(Vec3& v, const Vec3& fallback, SanitizeReport& report) {
    if (isFinite(v)) return;
    v = isFinite(fallback) ? fallback : Vec3{0.0f};
    ++report.replaced;
}

}  // namespace

SanitizeReport sanitizePose(Pose& pose, const Pose& fallback) {
    assert(pose.joints.size() == fallback.joints.size());
    SanitizeReport report;
    fixVector(pose.anchorPosition, fallback.anchorPosition, report);
    fixVector(pose.pelvisOffset, fallback.pelvisOffset, report);
    fixRotation(pose.anchorRotation, fallback.anchorRotation, report);
    for (size_t j = 0; j < pose.joints.size(); ++j) fixRotation(pose.joints[j], fallback.joints[j], report);
    return report;
}

}  // namespace posesynth::core
