// Headless pixel tests of the renderer on lavapipe, validation layer on (zero errors required).
#include "render_test_support.hpp"

#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <cstdlib>
#include <map>

namespace posesynth::render::testing {
namespace {

const core::LayoutPtr& humanoid() { return core::humanoidLayout(); }

size_t joint(const char* name) {
    auto j = humanoid()->findJoint(name);
    EXPECT_TRUE(j.has_value()) << name;
    return j.value_or(0);
}

// Which group colour a linear pixel is, by direction (lighting scales a colour, it does not turn it).
int classify(const uint8_t* p) {
    const glm::vec3 c(p[0], p[1], p[2]);
    if (glm::length(c) < 20.0f) return -1;
    const glm::vec3 dir = glm::normalize(c);
    int best = -1;
    float bestCos = 0.97f;
    for (size_t g = 0; g < humanoid()->groupCount(); ++g) {
        const glm::vec3 ref = glm::normalize(glm::vec3(avatars::groupColorFor(*humanoid(), g)));
        const float cosine = glm::dot(dir, ref);
        if (cosine > bestCos) {
            bestCos = cosine;
            best = int(g);
        }
    }
    return best;
}

core::Pose asymmetricPose() {
    core::Pose pose = core::Pose::rest(humanoid());
    pose.joints[joint("LeftUpperArm")] = core::quatFromEulerDegrees({0, 0, -70});   // left arm down
    pose.joints[joint("RightLowerArm")] = core::quatFromEulerDegrees({0, 80, 0});   // right forearm forward
    pose.joints[joint("LeftUpperLeg")] = core::quatFromEulerDegrees({0, 0, -25});   // left leg out to the side
    pose.joints[joint("Head")] = core::quatFromEulerDegrees({0, 0, 20});             // head tilted
    pose.joints[joint("Spine")] = core::quatFromEulerDegrees({0, 0, 8});
    return pose;
}

// The humanoid's left/right mirror image: Left* and Right* joints swap, rotations reflect across
// the avatar's YZ plane (negate y and z), the anchor's x flips.
core::Pose mirrored(const core::Pose& pose) {
    core::Pose out = pose;
    for (size_t j = 0; j < pose.jointCount(); ++j) {
        std::string name = humanoid()->jointName(j);
        std::string other = name;
        if (name.rfind("Left", 0) == 0) other = "Right" + name.substr(4);
        else if (name.rfind("Right", 0) == 0) other = "Left" + name.substr(5);
        const size_t src = humanoid()->findJoint(other).value();
        const core::Quat q = pose.joints[src];
        out.joints[j] = core::Quat(q.w, q.x, -q.y, -q.z);
    }
    out.anchorPosition.x = -pose.anchorPosition.x;
    const core::Quat a = pose.anchorRotation;
    out.anchorRotation = core::Quat(a.w, a.x, -a.y, -a.z);
    out.pelvisOffset.x = -pose.pelvisOffset.x;
    return out;
}

class RenderPixels : public RenderTest {};

TEST_F(RenderPixels, SilhouetteFollowsTheAnchor) {
    core::Pose pose = core::Pose::rest(humanoid());
    const InstanceId avatar = addMannequin(pose);
    const ViewParams view = camera({0.0f, 1.0f, 3.5f}, {0.0f, 1.0f, 0.0f});

    const Mask before = foreground(snapshot(view), background());
    ASSERT_GT(before.count(), 500u);
    const glm::vec2 c0 = centroid(before);
    const glm::vec3 hips0 = jointPositions(pose)[joint("Hips")];
    const glm::vec2 hipsPx0 = projectToPixel(view, hips0, kWidth, kHeight);
    // The T-posed body is left-right symmetric in shape: the silhouette centre is on the hips' column.
    EXPECT_NEAR(c0.x, hipsPx0.x, 1.5f);
    // ... and between the projected feet and head.
    EXPECT_LT(c0.y, projectToPixel(view, jointPositions(pose)[joint("LeftFoot")], kWidth, kHeight).y);
    EXPECT_GT(c0.y, projectToPixel(view, jointPositions(pose)[joint("Head")], kWidth, kHeight).y);

    pose.anchorPosition = {0.5f, 0.0f, 0.0f};
    pose_(avatar, pose);
    const Mask after = foreground(snapshot(view), background());
    const glm::vec2 c1 = centroid(after);
    const glm::vec2 hipsPx1 = projectToPixel(view, jointPositions(pose)[joint("Hips")], kWidth, kHeight);
    const glm::vec2 expectedShift = hipsPx1 - hipsPx0;
    EXPECT_GT(expectedShift.x, 15.0f);  // the move is visible at this size
    EXPECT_NEAR(c1.x - c0.x, expectedShift.x, 1.5f);
    EXPECT_NEAR(c1.y - c0.y, expectedShift.y, 1.5f);
    // Same body, seen a little from the side: about the same area.
    EXPECT_NEAR(double(after.count()), double(before.count()), 0.1 * double(before.count()));
}

TEST_F(RenderPixels, MirroredPoseGivesTheMirrorImage) {
    const core::Pose pose = asymmetricPose();
    const InstanceId avatar = addMannequin(pose);
    const ViewParams view = camera({0.0f, 1.0f, 3.0f}, {0.0f, 1.0f, 0.0f});  // on the avatar's symmetry plane
    const Mask original = foreground(snapshot(view), background());
    pose_(avatar, mirrored(pose));
    const Mask mirror = foreground(snapshot(view), background());

    const double flippedIou = iou(mirror, flipHorizontal(original));
    EXPECT_GE(flippedIou, 0.9);
    // Not vacuous: the pose is asymmetric, so the silhouette is not its own mirror image.
    EXPECT_LT(iou(original, flipHorizontal(original)), 0.8);
    EXPECT_LT(iou(original, mirror), 0.8);
}

TEST_F(RenderPixels, GroupColoursAppearWhereExpected) {
    const core::Pose pose = core::Pose::rest(humanoid());
    addMannequin(pose);
    const ViewParams view = camera({0.0f, 1.2f, 2.6f}, {0.0f, 1.2f, 0.0f});
    const RgbaImage image = snapshot(view);
    const std::vector<glm::vec3> joints = jointPositions(pose);
    const size_t headGroup = humanoid()->findGroup("Head").value();
    const size_t leftArm = humanoid()->findGroup("Left Arm").value();
    const size_t rightArm = humanoid()->findGroup("Right Arm").value();
    const size_t leftLeg = humanoid()->findGroup("Left Leg").value();

    // The head's colour dominates a window around the projected head (a little above the joint,
    // inside the head ellipsoid).
    const glm::vec2 head = projectToPixel(view, joints[joint("Head")] + glm::vec3(0, 0.06f, 0), kWidth, kHeight);
    std::map<int, int> votes;
    for (int dy = -2; dy <= 2; ++dy)
        for (int dx = -2; dx <= 2; ++dx) ++votes[classify(image.pixel(uint32_t(head.x) + dx, uint32_t(head.y) + dy))];
    EXPECT_GE(votes[int(headGroup)], 20) << "head colour missing near the projected head";

    // The left arm (red) is on the avatar's left, +X, which faces us on the image's right.
    const float hipsX = projectToPixel(view, joints[joint("Hips")], kWidth, kHeight).x;
    double sumX[3] = {0, 0, 0};
    int count[3] = {0, 0, 0};
    const size_t groups[3] = {leftArm, rightArm, leftLeg};
    for (uint32_t y = 0; y < kHeight; ++y)
        for (uint32_t x = 0; x < kWidth; ++x) {
            const int g = classify(image.pixel(x, y));
            for (int k = 0; k < 3; ++k)
                if (g == int(groups[k])) {
                    sumX[k] += x + 0.5;
                    ++count[k];
                }
        }
    ASSERT_GT(count[0], 50);
    ASSERT_GT(count[1], 50);
    ASSERT_GT(count[2], 50);
    const glm::vec2 leftElbow = projectToPixel(view, joints[joint("LeftLowerArm")], kWidth, kHeight);
    const glm::vec2 rightElbow = projectToPixel(view, joints[joint("RightLowerArm")], kWidth, kHeight);
    EXPECT_GT(sumX[0] / count[0], hipsX + 20.0);
    EXPECT_LT(sumX[1] / count[1], hipsX - 20.0);
    EXPECT_GT(sumX[2] / count[2], hipsX);  // left leg on the left too
    EXPECT_EQ(classify(image.pixel(uint32_t(leftElbow.x), uint32_t(leftElbow.y))), int(leftArm));
    EXPECT_EQ(classify(image.pixel(uint32_t(rightElbow.x), uint32_t(rightElbow.y))), int(rightArm));
}

TEST_F(RenderPixels, FourAvatarsInARingAreFourBlobs) {
    std::vector<glm::vec3> anchors;
    for (int i = 0; i < 4; ++i) {
        const float angle = float(i) * 1.5707963f;
        core::Pose pose = core::Pose::rest(humanoid());
        pose.anchorPosition = {1.5f * std::sin(angle), 0.0f, 1.5f * std::cos(angle)};
        pose.anchorRotation = core::quatFromAxisAngle({0, 1, 0}, angle + 3.14159265f);  // facing the centre
        anchors.push_back(pose.anchorPosition);
        addMannequin(pose);
    }
    const ViewParams view = camera({0.0f, 7.0f, 0.0f}, {0.0f, 0.0f, 0.0f}, {0.0f, 0.0f, -1.0f});
    const Mask mask = foreground(snapshot(view), background());
    const std::vector<glm::vec2> found = blobs(mask, 30);
    ASSERT_EQ(found.size(), 4u);
    for (const glm::vec3& a : anchors) {
        const glm::vec2 expected = projectToPixel(view, a + glm::vec3(0, 1.0f, 0), kWidth, kHeight);
        float nearest = 1e9f;
        for (const glm::vec2& b : found) nearest = std::min(nearest, glm::length(b - expected));
        EXPECT_LT(nearest, 6.0f) << "no blob near the avatar at " << a.x << "," << a.z;
    }
}

TEST_F(RenderPixels, TintMultipliesAndVisibilityHides) {
    core::Pose left = core::Pose::rest(humanoid());
    left.anchorPosition = {-0.9f, 0.0f, 0.0f};
    core::Pose right = core::Pose::rest(humanoid());
    right.anchorPosition = {0.9f, 0.0f, 0.0f};
    // Arms down so the two bodies do not touch in the image.
    for (core::Pose* p : {&left, &right}) {
        p->joints[joint("LeftUpperArm")] = core::quatFromEulerDegrees({0, 0, -80});
        p->joints[joint("RightUpperArm")] = core::quatFromEulerDegrees({0, 0, 80});
    }
    SceneParams scene = renderer->scene();
    scene.lightColor = glm::vec3(0.5f);  // light + ambient < 1: no channel saturates untinted
    renderer->setScene(scene);
    const InstanceId a = addMannequin(left);
    const InstanceId b = addMannequin(right);
    const ViewParams view = camera({0.0f, 1.0f, 3.5f}, {0.0f, 1.0f, 0.0f});
    const uint32_t half = kWidth / 2;
    // Sums of the pixels the untinted avatar covers in one half of the image.
    const auto sums = [&](const RgbaImage& image, const Mask& mask, bool rightHalf) {
        glm::dvec3 s(0.0);
        size_t n = 0;
        for (uint32_t y = 0; y < kHeight; ++y)
            for (uint32_t x = rightHalf ? half : 0; x < (rightHalf ? kWidth : half); ++x) {
                if (!mask.at(x, y)) continue;
                const uint8_t* p = image.pixel(x, y);
                s += glm::dvec3(p[0], p[1], p[2]);
                ++n;
            }
        return std::pair{s, n};
    };
    const RgbaImage plain = snapshot(view);
    const Mask plainMask = foreground(plain, background());
    const auto [plainA, countA] = sums(plain, plainMask, false);
    const auto [plainB, countB] = sums(plain, plainMask, true);
    ASSERT_GT(countA, 300u);
    ASSERT_GT(countB, 300u);

    renderer->setTint(a, {0.5f, 0.5f, 0.5f, 1.0f});
    renderer->setTint(b, {1.0f, 0.0f, 0.0f, 1.0f});
    const RgbaImage tinted = snapshot(view);
    const auto [tintA, nA] = sums(tinted, plainMask, false);
    const auto [tintB, nB] = sums(tinted, plainMask, true);
    // Grey tint halves every channel of the lit colour.
    EXPECT_NEAR(tintA.r / plainA.r, 0.5, 0.03);
    EXPECT_NEAR(tintA.g / plainA.g, 0.5, 0.03);
    EXPECT_NEAR(tintA.b / plainA.b, 0.5, 0.03);
    // Red tint keeps red, removes green and blue.
    EXPECT_NEAR(tintB.r / plainB.r, 1.0, 0.01);
    EXPECT_LT(tintB.g / double(nB), 0.5);
    EXPECT_LT(tintB.b / double(nB), 0.5);
    EXPECT_GT(plainB.b / double(countB), 20.0);  // there was blue to remove (right arm, violet leg)

    const auto visibleIn = [&](const RgbaImage& image, bool rightHalf) {
        const Mask m = foreground(image, background());
        size_t n = 0;
        for (uint32_t y = 0; y < kHeight; ++y)
            for (uint32_t x = rightHalf ? half : 0; x < (rightHalf ? kWidth : half); ++x) n += m.at(x, y) ? 1 : 0;
        return n;
    };
    renderer->setTint(a, glm::vec4(1.0f));
    renderer->setVisible(b, false);
    const RgbaImage hidden = snapshot(view);
    EXPECT_EQ(visibleIn(hidden, true), 0u);
    EXPECT_EQ(visibleIn(hidden, false), countA);
    renderer->setVisible(b, true);
    EXPECT_EQ(visibleIn(snapshot(view), true), countB);
}

// Per-view instance masks: an instance shows only in views whose mask shares a bit with its own.
TEST_F(RenderPixels, ViewMaskSelectsTheInstancesOfEachView) {
    core::Pose left = core::Pose::rest(humanoid());
    left.anchorPosition = {-0.9f, 0.0f, 0.0f};
    core::Pose right = core::Pose::rest(humanoid());
    right.anchorPosition = {0.9f, 0.0f, 0.0f};
    for (core::Pose* p : {&left, &right}) {
        p->joints[joint("LeftUpperArm")] = core::quatFromEulerDegrees({0, 0, -80});
        p->joints[joint("RightUpperArm")] = core::quatFromEulerDegrees({0, 0, 80});
    }
    const InstanceId a = addMannequin(left);
    const InstanceId b = addMannequin(right);
    renderer->setViewMask(a, 1u);
    renderer->setViewMask(b, 2u);
    ViewParams view = camera({0.0f, 1.0f, 3.5f}, {0.0f, 1.0f, 0.0f});
    const auto counts = [&](const RgbaImage& image) {
        const Mask m = foreground(image, background());
        std::pair<size_t, size_t> n{0, 0};
        for (uint32_t y = 0; y < kHeight; ++y)
            for (uint32_t x = 0; x < kWidth; ++x)
                if (m.at(x, y)) ++(x < kWidth / 2 ? n.first : n.second);
        return n;
    };
    const auto both = counts(snapshot(view));  // default view mask: every instance
    ASSERT_GT(both.first, 300u);
    ASSERT_GT(both.second, 300u);
    view.viewMask = 1u;
    const auto onlyA = counts(snapshot(view));
    EXPECT_EQ(onlyA.first, both.first);
    EXPECT_EQ(onlyA.second, 0u);
    view.viewMask = 2u;
    const auto onlyB = counts(snapshot(view));
    EXPECT_EQ(onlyB.first, 0u);
    EXPECT_EQ(onlyB.second, both.second);
    EXPECT_EQ(renderer->context().validationErrors(), 0u);
}

// A tint alpha below 1 draws a ghost: blended over what lies behind it, the image stays opaque.
TEST_F(RenderPixels, TranslucentTintBlendsOverTheBackground) {
    core::Pose pose = core::Pose::rest(humanoid());
    const InstanceId a = addMannequin(pose);
    const ViewParams view = camera({0.0f, 1.0f, 3.5f}, {0.0f, 1.0f, 0.0f});
    const RgbaImage plain = snapshot(view);
    const Mask mask = foreground(plain, background());
    renderer->setTint(a, {1.0f, 1.0f, 1.0f, 0.5f});
    const RgbaImage ghost = snapshot(view);
    const glm::ivec3 bg = background();
    size_t between = 0, compared = 0;
    for (uint32_t y = 0; y < kHeight; ++y)
        for (uint32_t x = 0; x < kWidth; ++x) {
            EXPECT_EQ(ghost.pixel(x, y)[3], 255) << "the target stays opaque at " << x << "," << y;
            if (!mask.at(x, y)) continue;
            for (int c = 0; c < 3; ++c) {
                const int p = plain.pixel(x, y)[c], g = ghost.pixel(x, y)[c];
                if (std::abs(p - bg[c]) < 40) continue;
                ++compared;
                between += (g > std::min(p, bg[c]) + 5 && g < std::max(p, bg[c]) - 5) ? 1 : 0;
            }
        }
    ASSERT_GT(compared, 300u);
    EXPECT_GT(double(between) / double(compared), 0.95) << "ghost pixels lie between the avatar and the background";
    EXPECT_EQ(renderer->context().validationErrors(), 0u);
}

// Base colour x texture, the 1x1 white default for a material without texture, two primitives.
TEST_F(RenderPixels, BaseColourTimesTextureAndWhiteDefault) {
    avatars::AvatarModel model;
    model.name = "two_quads";
    const auto quad = [](float cx, uint32_t material) {
        avatars::Primitive p;
        const glm::vec2 corners[4] = {{-0.5f, -0.5f}, {0.5f, -0.5f}, {0.5f, 0.5f}, {-0.5f, 0.5f}};
        for (const glm::vec2& c : corners) {
            avatars::Vertex v;
            v.position = {cx + c.x, 1.0f + c.y, 0.0f};
            v.normal = {0.0f, 0.0f, 1.0f};
            v.uv = {c.x + 0.5f, 0.5f - c.y};  // glTF: v = 0 is the top row
            p.vertices.push_back(v);
        }
        p.indices = {0, 1, 2, 0, 2, 3};  // counter-clockwise seen from +Z
        p.material = material;
        return p;
    };
    model.primitives = {quad(-0.6f, 0), quad(0.6f, 1)};
    avatars::Material textured;
    textured.baseColor = {0.5f, 1.0f, 1.0f, 1.0f};
    textured.baseColorTexture = 0;
    avatars::Material plain;
    plain.baseColor = {0.0f, 0.0f, 1.0f, 1.0f};
    model.materials = {textured, plain};
    avatars::Texture texture;  // 2x1: red | green
    texture.width = 2;
    texture.height = 1;
    texture.rgba = {255, 0, 0, 255, 0, 255, 0, 255};
    model.textures = {texture};
    auto id = renderer->addModel(model);
    ASSERT_TRUE(id) << id.message();
    ASSERT_TRUE(renderer->addInstance(id.value()));  // default palette: identity

    SceneParams scene = renderer->scene();
    scene.lightDirection = {0.0f, 0.0f, -1.0f};  // straight onto the quads
    scene.lightColor = glm::vec3(0.6f);
    scene.ambientColor = glm::vec3(0.2f);
    renderer->setScene(scene);
    const ViewParams view = camera({0.0f, 1.0f, 2.5f}, {0.0f, 1.0f, 0.0f});
    const RgbaImage image = snapshot(view);
    const auto at = [&](glm::vec3 p) {
        const glm::vec2 px = projectToPixel(view, p, kWidth, kHeight);
        const uint8_t* c = image.pixel(uint32_t(px.x), uint32_t(px.y));
        return glm::ivec3(c[0], c[1], c[2]);
    };
    const int lit = int(std::lround(0.8 * 255));  // ambient 0.2 + light 0.6
    const glm::ivec3 red = at({-0.85f, 1.0f, 0.0f});    // left texel (u = 0.25)
    const glm::ivec3 green = at({-0.35f, 1.0f, 0.0f});  // right texel (u = 0.75)
    const glm::ivec3 blue = at({0.6f, 1.0f, 0.0f});     // untextured: white default x blue
    EXPECT_NEAR(red.r, lit / 2, 3);
    EXPECT_LE(red.g + red.b, 4);
    EXPECT_NEAR(green.g, lit, 3);
    EXPECT_LE(green.r + green.b, 4);
    EXPECT_NEAR(blue.b, lit, 3);
    EXPECT_LE(blue.r + blue.g, 4);
}

// A flat white quad tilted 20 degrees: with 1 sample every pixel is either background or white;
// with 4 samples the edge pixels are coverage blends k/4 between the two.
avatars::AvatarModel tiltedQuad() {
    avatars::AvatarModel model;
    model.name = "tilted_quad";
    avatars::Primitive p;
    const glm::vec2 corners[4] = {{-0.5f, -0.5f}, {0.5f, -0.5f}, {0.5f, 0.5f}, {-0.5f, 0.5f}};
    const float a = 0.349f;  // 20 degrees about the view axis
    for (const glm::vec2& c : corners) {
        avatars::Vertex v;
        v.position = {c.x * std::cos(a) - c.y * std::sin(a), 1.0f + c.x * std::sin(a) + c.y * std::cos(a), 0.0f};
        v.normal = {0.0f, 0.0f, 1.0f};
        p.vertices.push_back(v);
    }
    p.indices = {0, 1, 2, 0, 2, 3};
    model.primitives = {p};
    return model;
}

// Counts pixels that are neither background nor white; checks each is near a k/4 blend.
std::pair<size_t, size_t> coverageBlends(const RgbaImage& image, glm::ivec3 bg) {
    size_t blends = 0, offLevel = 0;
    for (size_t i = 0; i < image.rgba.size(); i += 4) {
        const int g = image.rgba[i + 1];
        if (std::abs(g - bg.g) <= 2 || g >= 253) continue;
        ++blends;
        const float coverage = float(g - bg.g) / float(255 - bg.g);
        const float nearest = std::round(coverage * 4.0f) / 4.0f;
        if (std::abs(coverage - nearest) > 0.03f) ++offLevel;
    }
    return {blends, offLevel};
}

class RenderMsaa : public RenderTest {
protected:
    RendererOptions rendererOptions() const override {
        RendererOptions o;
        o.samples = 4;
        return o;
    }
};

TEST_F(RenderMsaa, FourSamplesBlendEdgesOneSampleDoesNot) {
    SceneParams scene = renderer->scene();
    scene.lightColor = glm::vec3(0.0f);
    scene.ambientColor = glm::vec3(1.0f);  // unlit: covered pixels are exactly white
    renderer->setScene(scene);
    const avatars::AvatarModel quad = tiltedQuad();
    auto id = renderer->addModel(quad);
    ASSERT_TRUE(id) << id.message();
    ASSERT_TRUE(renderer->addInstance(id.value()));
    const ViewParams view = camera({0.0f, 1.0f, 2.0f}, {0.0f, 1.0f, 0.0f});
    const RgbaImage msaa = snapshot(view);

    auto single = Renderer::create(sharedContext());
    ASSERT_TRUE(single) << single.message();
    Renderer& r1 = *single.value();
    r1.setScene(scene);
    auto target1 = r1.createOffscreenTarget({kWidth, kHeight}, 1, VK_FORMAT_R8G8B8A8_UNORM);
    auto id1 = r1.addModel(quad);
    ASSERT_TRUE(target1 && id1);
    ASSERT_TRUE(r1.addInstance(id1.value()));
    auto plain = renderOffscreenSnapshot(r1, target1.value(), 0, view);
    ASSERT_TRUE(plain) << plain.message();

    const auto [blends1, off1] = coverageBlends(plain.value(), background());
    const auto [blends4, off4] = coverageBlends(msaa, background());
    EXPECT_EQ(blends1, 0u);
    // The quad's outline is ~4 x 80 pixels long; most edge pixels are partly covered.
    EXPECT_GT(blends4, 150u);
    EXPECT_LE(off4, blends4 / 20) << "blends should be multiples of 1/4 coverage";
    EXPECT_GE(iou(foreground(msaa, background()), foreground(plain.value(), background())), 0.9);
    ASSERT_TRUE(r1.waitIdle());
}

TEST(RenderOptions, UnsupportedSampleCountIsAnError) {
    RendererOptions o;
    o.samples = 3;
    auto r = Renderer::create(sharedContext(), o);
    ASSERT_FALSE(r);
    EXPECT_NE(r.message().find("samples"), std::string::npos) << r.message();
}

TEST_F(RenderPixels, FloorGridIsVisible) {
    SceneParams scene = renderer->scene();
    scene.floorGrid = true;
    renderer->setScene(scene);
    const ViewParams view = camera({0.3f, 1.6f, 3.0f}, {0.3f, 0.0f, 0.0f});
    const RgbaImage image = snapshot(view);
    const auto brightness = [&](glm::vec3 world) {
        const glm::vec2 px = projectToPixel(view, world, kWidth, kHeight);
        const uint8_t* p = image.pixel(uint32_t(px.x), uint32_t(px.y));
        return int(p[0]) + int(p[1]) + int(p[2]);
    };
    const glm::ivec3 bg = background();
    const int clear = bg.r + bg.g + bg.b;
    // Grid lines every metre are brighter than the cells between them, which are not the clear colour.
    for (glm::vec3 line : {glm::vec3(0, 0, 0), glm::vec3(1, 0, 1), glm::vec3(-1, 0, 0), glm::vec3(0, 0, 1)}) {
        const glm::vec3 cell = line + glm::vec3(0.5f, 0.0f, 0.5f);
        EXPECT_GT(brightness(line), brightness(cell) + 60) << "at grid point " << line.x << "," << line.z;
        EXPECT_GT(brightness(cell), clear + 15);
    }
    // Looking down at 28 degrees the top rows show the floor's far end or the sky, never a line-free black.
    const Mask floorMask = foreground(image, bg);
    EXPECT_GT(floorMask.count(), size_t(kWidth) * kHeight / 2);
}

// Reference for the mirror: the same avatar drawn a second time with the reflected palette (R x
// palette) and no mirror. Back-face culling is off because a reflection turns the winding.
class RenderMirror : public RenderTest {
protected:
    RendererOptions rendererOptions() const override {
        RendererOptions o;
        o.cullBackFaces = false;
        return o;
    }
};

TEST_F(RenderMirror, MirrorPlaneShowsTheReflection) {
    SceneParams scene = renderer->scene();
    scene.lightDirection = {0.0f, -1.0f, 0.0f};  // a reflection about a vertical plane keeps this lighting
    renderer->setScene(scene);
    core::Pose pose = asymmetricPose();
    pose.anchorPosition = {0.8f, 0.0f, -0.2f};
    const InstanceId real = addMannequin(pose);
    // Seen from the side, so that the real body covers only part of its reflection.
    const ViewParams view = camera({-1.2f, 1.2f, 3.0f}, {0.3f, 1.0f, -1.2f});
    const RgbaImage without = snapshot(view);

    MirrorPlane mirror;
    mirror.enabled = true;
    mirror.center = {0.0f, 1.5f, -1.2f};
    mirror.normal = {0.0f, 0.0f, 1.0f};
    mirror.halfSize = {3.0f, 2.0f};
    mirror.surfaceTint = {0, 0, 0, 0};
    renderer->setMirror(mirror);
    const RgbaImage with = snapshot(view);

    // Ground truth: an extra instance skinned with the reflected palette, mirror off.
    renderer->setMirror(MirrorPlane{});
    auto reflectedInstance = renderer->addInstance(mannequinModel());
    ASSERT_TRUE(reflectedInstance);
    glm::mat4 reflect(1.0f);
    reflect[2][2] = -1.0f;
    reflect[3][2] = 2.0f * mirror.center.z;
    std::vector<glm::mat4> palette = paletteOf(pose);
    for (glm::mat4& m : palette) m = reflect * m;
    ASSERT_TRUE(renderer->setPalette(reflectedInstance.value(), palette));
    const RgbaImage expected = snapshot(view);
    (void)real;

    const Mask maskWithout = foreground(without, background());
    const Mask maskWith = foreground(with, background());
    const Mask maskExpected = foreground(expected, background());
    EXPECT_GT(maskWith.count(), maskWithout.count() + 250) << "the mirror shows nothing";
    EXPECT_GE(iou(maskWith, maskExpected), 0.95);
    size_t differing = 0;
    for (size_t i = 0; i < with.rgba.size(); i += 4)
        for (int c = 0; c < 3; ++c)
            if (std::abs(int(with.rgba[i + c]) - int(expected.rgba[i + c])) > 12) {
                ++differing;
                break;
            }
    EXPECT_LT(differing, with.rgba.size() / 4 / 100) << "colours of the reflection differ from the reflected avatar";

    // One-sided: seen from behind the mirror there is no reflection (the ground-truth instance hidden).
    renderer->setVisible(reflectedInstance.value(), false);
    renderer->setMirror(mirror);
    const ViewParams behind = camera({0.0f, 1.2f, -4.0f}, {0.0f, 1.0f, 0.0f});
    const size_t fromBehind = foreground(snapshot(behind), background()).count();
    renderer->setMirror(MirrorPlane{});
    EXPECT_EQ(fromBehind, foreground(snapshot(behind), background()).count());
}

TEST_F(RenderPixels, StereoFrameRendersBothViewsAndWritesPng) {
    addMannequin(core::Pose::rest(humanoid()));
    const ViewParams leftEye = camera({-0.032f, 1.2f, 2.5f}, {-0.032f, 1.2f, 0.0f});
    const ViewParams rightEye = camera({0.032f, 1.2f, 2.5f}, {0.032f, 1.2f, 0.0f});
    ASSERT_TRUE(renderer->beginFrame());
    ASSERT_TRUE(renderer->renderView(target, 0, leftEye));
    ASSERT_TRUE(renderer->renderView(target, 1, rightEye));
    ASSERT_TRUE(renderer->requestReadback(target, 0));
    ASSERT_TRUE(renderer->requestReadback(target, 1));
    ASSERT_TRUE(renderer->endFrame());
    auto l = renderer->readPixels(target, 0);
    auto r = renderer->readPixels(target, 1);
    ASSERT_TRUE(l && r);
    const glm::vec2 cl = centroid(foreground(l.value(), background()));
    const glm::vec2 cr = centroid(foreground(r.value(), background()));
    // The left eye sees the body further right than the right eye does (parallax).
    EXPECT_GT(cl.x - cr.x, 1.0f);
    EXPECT_NEAR(cl.x - cr.x, projectToPixel(leftEye, {0, 1.2f, 0}, kWidth, kHeight).x -
                                 projectToPixel(rightEye, {0, 1.2f, 0}, kWidth, kHeight).x, 1.0f);

    const std::string path = ::testing::TempDir() + "render_stereo_left.png";
    ASSERT_TRUE(writePng(path, l.value()));
    auto back = readPng(path);
    ASSERT_TRUE(back) << back.message();
    EXPECT_EQ(back->width, kWidth);
    EXPECT_EQ(back->rgba, l->rgba);
    EXPECT_GT(renderer->lastFrameStats().frame, 0u);
    EXPECT_GE(renderer->lastFrameStats().cpuRecordMs, 0.0);
}

TEST_F(RenderMirror, MirrorViewMaskChoosesWhatTheReflectionShows) {
    core::Pose pose = asymmetricPose();
    pose.anchorPosition = {0.8f, 0.0f, -0.2f};
    const InstanceId body = addMannequin(pose);
    MirrorPlane mirror;
    mirror.enabled = true;
    mirror.center = {0.0f, 1.5f, -1.2f};
    mirror.normal = {0.0f, 0.0f, 1.0f};
    mirror.halfSize = {3.0f, 2.0f};
    mirror.surfaceTint = {0, 0, 0, 0};
    renderer->setMirror(mirror);
    ViewParams view = camera({-1.2f, 1.2f, 3.0f}, {0.3f, 1.0f, -1.2f});
    view.viewMask = 1u;
    view.mirrorViewMask = 4u;

    renderer->setViewMask(body, 1u | 4u);  // seen directly and in the mirror
    const size_t both = foreground(snapshot(view), background()).count();
    renderer->setViewMask(body, 1u);  // directly only
    const size_t direct = foreground(snapshot(view), background()).count();
    renderer->setViewMask(body, 4u);  // in the mirror only
    const size_t reflected = foreground(snapshot(view), background()).count();
    renderer->setViewMask(body, 2u);  // neither
    const size_t none = foreground(snapshot(view), background()).count();

    EXPECT_EQ(none, 0u);
    EXPECT_GT(direct, 250u);
    EXPECT_GT(reflected, 250u);
    EXPECT_GT(both, direct + 250u) << "the reflection is missing";
    EXPECT_GT(both, reflected + 250u) << "the body itself is missing";
}

}  // namespace
}  // namespace posesynth::render::testing
