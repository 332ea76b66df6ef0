// View and projection matrices for the renderer, and the bind-config vocabulary.
#include "posesynth/xr/binds.hpp"
#include "posesynth/xr/views.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace posesynth;

namespace {
glm::vec3 project(const glm::mat4& m, const glm::vec3& p) {
    const glm::vec4 c = m * glm::vec4(p, 1.0f);
    return glm::vec3(c) / c.w;
}
}  // namespace

TEST(XrViews, ProjectionMapsTheFrustumEdgesToVulkanClipSpace) {
    const xr::Fov fov{-0.6f, 0.4f, 0.5f, -0.7f};  // asymmetric
    const float n = 0.05f, f = 100.0f;
    const glm::mat4 m = xr::projectionMatrix(fov, n, f);
    const float z = -2.0f;
    // Left edge -> x = -1, right edge -> +1; up -> y = -1 (Vulkan y points down), down -> +1.
    EXPECT_NEAR(project(m, {std::tan(fov.angleLeft) * 2.0f, 0, z}).x, -1.0f, 1e-5f);
    EXPECT_NEAR(project(m, {std::tan(fov.angleRight) * 2.0f, 0, z}).x, 1.0f, 1e-5f);
    EXPECT_NEAR(project(m, {0, std::tan(fov.angleUp) * 2.0f, z}).y, -1.0f, 1e-5f);
    EXPECT_NEAR(project(m, {0, std::tan(fov.angleDown) * 2.0f, z}).y, 1.0f, 1e-5f);
    EXPECT_NEAR(project(m, {0, 0, -n}).z, 0.0f, 1e-5f);
    EXPECT_NEAR(project(m, {0, 0, -f}).z, 1.0f, 1e-4f);
    const glm::mat4 inf = xr::projectionMatrix(fov, n, 0.0f);
    EXPECT_NEAR(project(inf, {0, 0, -n}).z, 0.0f, 1e-5f);
    EXPECT_NEAR(project(inf, {0, 0, -1e6f}).z, 1.0f, 1e-4f);
}

TEST(XrViews, ViewMatrixIsTheInverseOfTheEyePose) {
    core::Transform eye;
    eye.position = {0.3f, 1.6f, -0.5f};
    eye.rotation = core::quatFromEulerDegrees({10.0f, 40.0f, -5.0f});
    const glm::mat4 v = xr::viewMatrix(eye);
    const glm::vec3 inEye{0.1f, -0.2f, -1.0f};
    const glm::vec3 world = core::transformPoint(eye, inEye);
    const glm::vec4 back = v * glm::vec4(world, 1.0f);
    EXPECT_NEAR(back.x, inEye.x, 1e-5f);
    EXPECT_NEAR(back.y, inEye.y, 1e-5f);
    EXPECT_NEAR(back.z, inEye.z, 1e-5f);
}

TEST(XrBinds, TrackerRolesRoundTripAndMapToTheirBindPoints) {
    for (size_t i = 0; i < xr::kTrackerRoleCount; ++i) {
        const auto role = static_cast<xr::TrackerRole>(i);
        const std::string_view name = xr::trackerRoleName(role);
        ASSERT_FALSE(name.empty());
        EXPECT_EQ(xr::trackerRoleFromName(name), role);
        // The default bind point has the same name, written the rig's way ("left_foot" -> "Left Foot").
        std::string expected(name);
        bool upper = true;
        for (char& c : expected) {
            if (c == '_') {
                c = ' ';
                upper = true;
            } else if (upper) {
                c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
                upper = false;
            }
        }
        EXPECT_EQ(core::bindName(xr::defaultBindPoint(role)), expected);
    }
    EXPECT_FALSE(xr::trackerRoleFromName("camera").has_value());
    EXPECT_EQ(xr::interactionProfileName(xr::InteractionProfile::OculusTouch), "/interaction_profiles/oculus/touch_controller");
}
