// CPU-only: projection from asymmetric FOV angles, view matrices.
#include "posesynth/render/camera.hpp"
#include "posesynth/render/context.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace posesynth::render {
namespace {

glm::vec3 toNdc(const glm::mat4& m, glm::vec3 p) {
    const glm::vec4 c = m * glm::vec4(p, 1.0f);
    return glm::vec3(c) / c.w;
}

TEST(RenderCamera, AsymmetricFovMapsItsEdgesToTheClipBorders) {
    const FovAngles fov{-0.6f, 0.8f, 0.7f, -0.5f};
    const float nearZ = 0.1f, farZ = 100.0f;
    const glm::mat4 p = projectionFromFov(fov, nearZ, farZ);
    const float d = 2.0f;  // a distance in front of the eye (view looks down -Z)
    EXPECT_NEAR(toNdc(p, {std::tan(fov.angleLeft) * d, 0, -d}).x, -1.0f, 1e-5f);
    EXPECT_NEAR(toNdc(p, {std::tan(fov.angleRight) * d, 0, -d}).x, 1.0f, 1e-5f);
    // Vulkan: up is -1 in y.
    EXPECT_NEAR(toNdc(p, {0, std::tan(fov.angleUp) * d, -d}).y, -1.0f, 1e-5f);
    EXPECT_NEAR(toNdc(p, {0, std::tan(fov.angleDown) * d, -d}).y, 1.0f, 1e-5f);
    EXPECT_NEAR(toNdc(p, {0, 0, -nearZ}).z, 0.0f, 1e-5f);
    EXPECT_NEAR(toNdc(p, {0, 0, -farZ}).z, 1.0f, 1e-4f);
    EXPECT_GT(toNdc(p, {0, 0, -10.0f}).z, toNdc(p, {0, 0, -1.0f}).z);
}

TEST(RenderCamera, ViewFromEyeIsTheInverseEyePose) {
    core::Transform eye{{1.0f, 1.6f, 2.0f}, core::quatFromAxisAngle({0, 1, 0}, 0.5f)};
    const glm::mat4 v = viewFromEye(eye);
    // The eye's own position maps to the origin, a point ahead of it (eye's -Z) to -Z.
    const glm::vec3 origin = glm::vec3(v * glm::vec4(eye.position, 1.0f));
    EXPECT_NEAR(glm::length(origin), 0.0f, 1e-5f);
    const glm::vec3 ahead = core::transformPoint(eye, {0, 0, -3});
    const glm::vec3 inView = glm::vec3(v * glm::vec4(ahead, 1.0f));
    EXPECT_NEAR(inView.x, 0.0f, 1e-5f);
    EXPECT_NEAR(inView.y, 0.0f, 1e-5f);
    EXPECT_NEAR(inView.z, -3.0f, 1e-5f);

    const core::Transform look = lookAt({0, 2, 5}, {0, 1, 0});
    const glm::vec3 target = glm::vec3(viewFromEye(look) * glm::vec4(0, 1, 0, 1));
    EXPECT_NEAR(target.x, 0.0f, 1e-5f);
    EXPECT_NEAR(target.y, 0.0f, 1e-5f);
    EXPECT_LT(target.z, 0.0f);
    const ViewParams params = makeViewParams(look, symmetricFov(1.0f, 1.5f), 0.1f, 10.0f);
    EXPECT_EQ(params.eye, glm::vec3(0, 2, 5));
}

TEST(RenderCamera, SymmetricFovHasTheRequestedAspect) {
    const FovAngles f = symmetricFov(1.0f, 2.0f);
    EXPECT_NEAR(std::tan(f.angleRight) / std::tan(f.angleUp), 2.0f, 1e-5f);
    EXPECT_NEAR(f.angleLeft, -f.angleRight, 1e-6f);
    EXPECT_NEAR(f.angleDown, -f.angleUp, 1e-6f);
}

TEST(RenderContextHelpers, SplitsAVulkanEnable1ExtensionList) {
    EXPECT_EQ(splitExtensionList("VK_KHR_external_memory_capabilities  VK_KHR_get_physical_device_properties2 "),
              (std::vector<std::string>{"VK_KHR_external_memory_capabilities", "VK_KHR_get_physical_device_properties2"}));
    EXPECT_TRUE(splitExtensionList("").empty());
    EXPECT_EQ(splitExtensionList("A").size(), 1u);
}

}  // namespace
}  // namespace posesynth::render
