#pragma once
// Eye views in our own types (the renderer never sees XrPosef / XrFovf).

#include "posesynth/core/math.hpp"


#include <array>

namespace posesynth::xr {

// Half-angles of an eye's frustum in radians; left and down are usually negative (OpenXR XrFovf).
struct Fov {
    float angleLeft = 0.0f;
    float angleRight = 0.0f;
    float angleUp = 0.0f;
    float angleDown = 0.0f;
};

struct View {
    core::Transform pose;  // T_floor_eye: the eye in the floor-level world frame (-Z forward, +Y up)
    Fov fov;
};

struct Views {
    bool valid = false;  // located this frame with both position and orientation valid
    bool positionTracked = false;
    bool orientationTracked = false;
    std::array<View, 2> eyes{};  // 0 left, 1 right
};

// View and projection matrices are the renderer's job: render::makeViewParams(view.pose,
// {fov.angleLeft, fov.angleRight, fov.angleUp, fov.angleDown}, near, far) (render/camera.hpp).

}  // namespace posesynth::xr
