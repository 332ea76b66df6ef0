// Golden image: the humanoid mannequin with floor grid and mirror, compared with a stored PNG with
// a tolerance (lavapipe's rasterisation is deterministic; other drivers may differ slightly).
// Refresh after an intended change of the look:
//   POSESYNTH_UPDATE_GOLDENS=1 build-render/tests/render/posesynth_render_tests --gtest_filter='RenderGolden.*'
#include "render_test_support.hpp"

#include <cstdlib>

namespace posesynth::render::testing {
namespace {

class RenderGolden : public RenderTest {};

TEST_F(RenderGolden, MannequinSceneMatchesTheGoldenImage) {
    SceneParams scene = renderer->scene();
    scene.floorGrid = true;
    renderer->setScene(scene);
    MirrorPlane mirror;
    mirror.enabled = true;
    mirror.center = {0.0f, 1.2f, -1.5f};
    mirror.normal = {0.0f, 0.0f, 1.0f};
    mirror.halfSize = {1.2f, 1.2f};
    renderer->setMirror(mirror);
    core::Pose pose = core::Pose::rest(core::humanoidLayout());
    pose.joints[*core::humanoidLayout()->findJoint("LeftUpperArm")] = core::quatFromEulerDegrees({0, 0, -60});
    addMannequin(pose);
    const RgbaImage image = snapshot(camera({1.0f, 1.6f, 3.0f}, {0.0f, 1.0f, -0.5f}));

    const std::string path = std::string(POSESYNTH_RENDER_GOLDEN_DIR) + "/mannequin_mirror_floor.png";
    if (const char* update = std::getenv("POSESYNTH_UPDATE_GOLDENS"); update && *update == '1') {
        ASSERT_TRUE(writePng(path, image));
        GTEST_SKIP() << "golden image rewritten: " << path;
    }
    auto golden = readPng(path);
    ASSERT_TRUE(golden) << golden.message() << " (refresh with POSESYNTH_UPDATE_GOLDENS=1)";
    ASSERT_EQ(golden->width, image.width);
    ASSERT_EQ(golden->height, image.height);
    size_t differing = 0;
    for (size_t i = 0; i < image.rgba.size(); i += 4)
        for (int c = 0; c < 3; ++c)
            if (std::abs(int(image.rgba[i + c]) - int(golden->rgba[i + c])) > 24) {
                ++differing;
                break;
            }
    // Tolerance: up to 1% of the pixels may differ by more than 24/255 in some channel.
    EXPECT_LE(differing, image.rgba.size() / 4 / 100) << differing << " pixels differ from " << path;
}

}  // namespace
}  // namespace posesynth::render::testing
