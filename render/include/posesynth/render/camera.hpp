#pragma once
// View and projection helpers for the renderer, in our own types (no XrFovf / XrPosef).
// Conventions: world right-handed, +Y up (docs/pose.md); a view space looks down -Z with +Y up
// and +X right (as OpenXR's); Vulkan clip space: Y points down, depth 0 (near) .. 1 (far).

#include "posesynth/core/math.hpp"

#include <cstdint>

#include <glm/mat4x4.hpp>
#include <glm/vec3.hpp>

namespace posesynth::render {

// Asymmetric field of view, OpenXR style: radians from the view axis, left and down negative
// for a typical eye (angleLeft < 0 < angleRight, angleDown < 0 < angleUp).
struct FovAngles {
    float angleLeft = -0.785398f;
    float angleRight = 0.785398f;
    float angleUp = 0.785398f;
    float angleDown = -0.785398f;
};

// Perspective projection for Vulkan (Y down, depth 0..1) from asymmetric angles; far > near > 0.
glm::mat4 projectionFromFov(const FovAngles& fov, float nearZ, float farZ);
// Symmetric helper: vertical field of view in radians, aspect = width / height.
FovAngles symmetricFov(float verticalFovRadians, float aspect);

// View matrix (view-from-world) for an eye whose pose in the world is T_world_eye.
glm::mat4 viewFromEye(const core::Transform& T_world_eye);
// An eye pose at `eye` looking at `target` with the given up vector (not parallel to the view).
core::Transform lookAt(const core::Vec3& eye, const core::Vec3& target, const core::Vec3& up = {0.0f, 1.0f, 0.0f});

// What renderView needs for one view.
struct ViewParams {
    glm::mat4 view{1.0f};  // view-from-world
    glm::mat4 proj{1.0f};  // clip-from-view (Vulkan conventions above)
    glm::vec3 eye{0.0f};   // eye position in the world (mirror side test)
    // Which instances this view shows: those whose view mask (Renderer::setViewMask) shares a bit
    // with it. E.g. headset eyes and the spectator camera as two bits, so a first-person body
    // without its head is drawn in the eyes only and the whole body for the spectator.
    uint32_t viewMask = 0xFFFFFFFFu;
    // Which instances the scene mirror's reflection shows in this view (the same test, against this
    // mask), so that a body can be seen in the mirror and not directly, or the other way round.
    uint32_t mirrorViewMask = 0xFFFFFFFFu;
};

ViewParams makeViewParams(const core::Transform& T_world_eye, const FovAngles& fov, float nearZ, float farZ);

}  // namespace posesynth::render
