#include "posesynth/render/camera.hpp"

#include <glm/gtc/matrix_transform.hpp>

#include <cmath>

namespace posesynth::render {

glm::mat4 projectionFromFov(const FovAngles& fov, float nearZ, float farZ) {
    const float l = std::tan(fov.angleLeft);
    const float r = std::tan(fov.angleRight);
    const float u = std::tan(fov.angleUp);
    const float d = std::tan(fov.angleDown);
    glm::mat4 m(0.0f);  // m[column][row]
    m[0][0] = 2.0f / (r - l);
    m[2][0] = (r + l) / (r - l);
    // Vulkan clip space: +Y is down, so view-space up maps to negative y.
    m[1][1] = -2.0f / (u - d);
    m[2][1] = -(u + d) / (u - d);
    // Depth 0 at the near plane, 1 at the far plane.
    m[2][2] = farZ / (nearZ - farZ);
    m[3][2] = nearZ * farZ / (nearZ - farZ);
    m[2][3] = -1.0f;
    return m;
}

FovAngles symmetricFov(float verticalFovRadians, float aspect) {
    const float halfV = 0.5f * verticalFovRadians;
    const float halfH = std::atan(std::tan(halfV) * aspect);
    return {-halfH, halfH, halfV, -halfV};
}

glm::mat4 viewFromEye(const core::Transform& T_world_eye) {
    const core::Transform T_eye_world = core::inverse(T_world_eye);
    glm::mat4 m = glm::mat4_cast(T_eye_world.rotation);
    m[3] = glm::vec4(T_eye_world.position, 1.0f);
    return m;
}

core::Transform lookAt(const core::Vec3& eye, const core::Vec3& target, const core::Vec3& up) {
    const glm::vec3 back = glm::normalize(eye - target);  // view +Z points away from what it looks at
    const glm::vec3 right = glm::normalize(glm::cross(up, back));
    const glm::vec3 trueUp = glm::cross(back, right);
    const glm::mat3 basis(right, trueUp, back);
    return {eye, glm::normalize(glm::quat_cast(basis))};
}

ViewParams makeViewParams(const core::Transform& T_world_eye, const FovAngles& fov, float nearZ, float farZ) {
    return {viewFromEye(T_world_eye), projectionFromFov(fov, nearZ, farZ), T_world_eye.position};
}

}  // namespace posesynth::render
