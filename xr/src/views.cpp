#include "posesynth/xr/views.hpp"

#include <cmath>

namespace posesynth::xr {

glm::mat4 viewMatrix(const core::Transform& eyePose) {
    const core::Transform inv = core::inverse(eyePose);
    glm::mat4 m = glm::mat4_cast(inv.rotation);
    m[3] = glm::vec4(inv.position, 1.0f);
    return m;
}

glm::mat4 projectionMatrix(const Fov& fov, float nearZ, float farZ) {
    const float tanL = std::tan(fov.angleLeft);
    const float tanR = std::tan(fov.angleRight);
    const float tanU = std::tan(fov.angleUp);
    const float tanD = std::tan(fov.angleDown);
    const float w = tanR - tanL;
    const float h = tanU - tanD;
    glm::mat4 m(0.0f);
    // x_ndc = (2 x/(-z) - (tanR + tanL)) / w; Vulkan's y points down, so y is flipped.
    m[0][0] = 2.0f / w;
    m[2][0] = (tanR + tanL) / w;
    m[1][1] = -2.0f / h;
    m[2][1] = -(tanU + tanD) / h;
    m[2][3] = -1.0f;
    if (farZ <= nearZ) {
        m[2][2] = -1.0f;
        m[3][2] = -nearZ;
    } else {
        m[2][2] = farZ / (nearZ - farZ);
        m[3][2] = nearZ * farZ / (nearZ - farZ);
    }
    return m;
}

}  // namespace posesynth::xr
