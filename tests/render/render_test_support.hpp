#pragma once
// Helpers for the renderer's pixel tests: a validated Context, silhouettes, centroids, blobs.

#include "posesynth/avatars/model.hpp"
#include "posesynth/avatars/poser.hpp"
#include "posesynth/avatars/procedural.hpp"
#include "posesynth/core/pose.hpp"
#include "posesynth/render/renderer.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <string>
#include <memory>
#include <vector>

namespace posesynth::render::testing {

// One Context per test process (lavapipe, validation on), shared by the tests of that process.
inline Context& sharedContext() {
    static std::unique_ptr<Context> context = [] {
        ContextOptions options;
        options.applicationName = "posesynth render tests";
        options.validation = true;
        options.synchronizationValidation = true;
        options.log = [](MessageSeverity severity, std::string_view message) {
            if (severity == MessageSeverity::Error || severity == MessageSeverity::Warning)
                std::fprintf(stderr, "[validation] %.*s\n", int(message.size()), message.data());
        };
        auto result = Context::create(options);
        if (!result) {
            std::fprintf(stderr, "%s\n", result.message().c_str());
            std::abort();
        }
        return std::move(result.value());
    }();
    return *context;
}

struct Mask {
    uint32_t width = 0, height = 0;
    std::vector<uint8_t> on;
    size_t count() const {
        size_t n = 0;
        for (uint8_t v : on) n += v;
        return n;
    }
    bool at(uint32_t x, uint32_t y) const { return on[size_t(y) * width + x] != 0; }
};

// Pixels that differ from `background` (RGB, 0..255) by more than `tolerance` in some channel.
inline Mask foreground(const RgbaImage& image, glm::ivec3 background, int tolerance = 3) {
    Mask m{image.width, image.height, std::vector<uint8_t>(size_t(image.width) * image.height, 0)};
    for (uint32_t y = 0; y < image.height; ++y)
        for (uint32_t x = 0; x < image.width; ++x) {
            const uint8_t* p = image.pixel(x, y);
            const bool differs = std::abs(p[0] - background.r) > tolerance || std::abs(p[1] - background.g) > tolerance ||
                                 std::abs(p[2] - background.b) > tolerance;
            m.on[size_t(y) * image.width + x] = differs ? 1 : 0;
        }
    return m;
}

inline glm::vec2 centroid(const Mask& m) {
    double sx = 0, sy = 0;
    size_t n = 0;
    for (uint32_t y = 0; y < m.height; ++y)
        for (uint32_t x = 0; x < m.width; ++x)
            if (m.at(x, y)) {
                sx += x + 0.5;
                sy += y + 0.5;
                ++n;
            }
    return n ? glm::vec2(float(sx / n), float(sy / n)) : glm::vec2(-1.0f);
}

inline Mask flipHorizontal(const Mask& m) {
    Mask f = m;
    for (uint32_t y = 0; y < m.height; ++y)
        for (uint32_t x = 0; x < m.width; ++x) f.on[size_t(y) * m.width + x] = m.on[size_t(y) * m.width + (m.width - 1 - x)];
    return f;
}

inline double iou(const Mask& a, const Mask& b) {
    size_t inter = 0, uni = 0;
    for (size_t i = 0; i < a.on.size(); ++i) {
        inter += (a.on[i] && b.on[i]) ? 1 : 0;
        uni += (a.on[i] || b.on[i]) ? 1 : 0;
    }
    return uni ? double(inter) / double(uni) : 1.0;
}

// 4-connected components with at least `minArea` pixels; returns their centroids.
inline std::vector<glm::vec2> blobs(const Mask& m, size_t minArea) {
    std::vector<int> label(m.on.size(), -1);
    std::vector<glm::vec2> out;
    std::vector<uint32_t> stack;
    for (uint32_t start = 0; start < m.on.size(); ++start) {
        if (!m.on[start] || label[start] >= 0) continue;
        stack.assign(1, start);
        label[start] = 1;
        double sx = 0, sy = 0;
        size_t n = 0;
        while (!stack.empty()) {
            const uint32_t i = stack.back();
            stack.pop_back();
            const uint32_t x = i % m.width, y = i / m.width;
            sx += x + 0.5;
            sy += y + 0.5;
            ++n;
            const auto visit = [&](uint32_t j) {
                if (m.on[j] && label[j] < 0) {
                    label[j] = 1;
                    stack.push_back(j);
                }
            };
            if (x > 0) visit(i - 1);
            if (x + 1 < m.width) visit(i + 1);
            if (y > 0) visit(i - m.width);
            if (y + 1 < m.height) visit(i + m.width);
        }
        if (n >= minArea) out.emplace_back(float(sx / n), float(sy / n));
    }
    return out;
}

// Pixel position (x right, y down) of a world point.
inline glm::vec2 projectToPixel(const ViewParams& view, const glm::vec3& world, uint32_t width, uint32_t height) {
    const glm::vec4 clip = view.proj * view.view * glm::vec4(world, 1.0f);
    const glm::vec2 ndc(clip.x / clip.w, clip.y / clip.w);
    return {(ndc.x * 0.5f + 0.5f) * float(width), (ndc.y * 0.5f + 0.5f) * float(height)};
}

inline glm::ivec3 toUnorm8(const glm::vec4& linear) {
    return glm::ivec3(int(std::lround(linear.r * 255.0f)), int(std::lround(linear.g * 255.0f)),
                      int(std::lround(linear.b * 255.0f)));
}

// World joint positions of a Pose.
inline std::vector<glm::vec3> jointPositions(const core::Pose& pose) {
    std::vector<core::Transform> world(pose.jointCount());
    core::computeWorldTransforms(pose, world);
    std::vector<glm::vec3> out;
    for (const core::Transform& t : world) out.push_back(t.position);
    return out;
}

// Fixture: a fresh Renderer on the shared validated Context; any validation error fails the test.
class RenderTest : public ::testing::Test {
protected:
    static constexpr uint32_t kWidth = 192;
    static constexpr uint32_t kHeight = 192;

    void SetUp() override {
        errorsBefore_ = sharedContext().validationErrors();
        warningsBefore_ = sharedContext().validationWarnings();
        auto r = Renderer::create(sharedContext(), rendererOptions());
        ASSERT_TRUE(r) << r.message();
        renderer = std::move(r.value());
        auto t = renderer->createOffscreenTarget({kWidth, kHeight}, 2, VK_FORMAT_R8G8B8A8_UNORM);
        ASSERT_TRUE(t) << t.message();
        target = t.value();
        SceneParams scene;
        scene.floorGrid = false;
        renderer->setScene(scene);
    }
    void TearDown() override {
        if (renderer) {
            EXPECT_TRUE(renderer->waitIdle());
        }
        renderer.reset();
        EXPECT_EQ(sharedContext().validationErrors(), errorsBefore_)
            << "validation errors; first: " << sharedContext().firstValidationError();
        EXPECT_EQ(sharedContext().validationWarnings(), warningsBefore_) << "validation warnings (printed above)";
    }
    virtual RendererOptions rendererOptions() const { return {}; }

    glm::ivec3 background() const { return toUnorm8(renderer->scene().clearColor); }

    RgbaImage snapshot(const ViewParams& view, uint32_t image = 0) {
        auto r = renderOffscreenSnapshot(*renderer, target, image, view);
        EXPECT_TRUE(r) << r.message();
        // POSESYNTH_RENDER_TEST_OUT=DIR keeps every snapshot as a PNG, for looking at failures.
        if (const char* dir = std::getenv("POSESYNTH_RENDER_TEST_OUT"); r && dir && *dir) {
            const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
            const std::string path = std::string(dir) + "/" + info->test_suite_name() + "." + info->name() + "." +
                                     std::to_string(snapshotCount_++) + ".png";
            EXPECT_TRUE(writePng(path, r.value()));
        }
        return r ? std::move(r.value()) : RgbaImage{};
    }

    // A humanoid mannequin instance posed with `pose`.
    struct Avatar {
        InstanceId instance;
    };
    ModelId mannequinModel() {
        if (mannequin_.value == 0) {
            model_ = std::make_unique<avatars::AvatarModel>(avatars::makeMannequin(core::humanoidLayout()));
            poser_ = std::make_unique<avatars::AvatarPoser>(*model_);
            auto id = renderer->addModel(*model_);
            EXPECT_TRUE(id) << id.message();
            mannequin_ = id ? id.value() : ModelId{};
        }
        return mannequin_;
    }
    InstanceId addMannequin(const core::Pose& pose) {
        auto inst = renderer->addInstance(mannequinModel());
        EXPECT_TRUE(inst) << inst.message();
        pose_(inst.value(), pose);
        return inst.value();
    }
    void pose_(InstanceId instance, const core::Pose& pose) {
        std::vector<glm::mat4> palette(poser_->paletteSize());
        poser_->computePalette(pose, palette);
        EXPECT_TRUE(renderer->setPalette(instance, palette));
    }
    std::vector<glm::mat4> paletteOf(const core::Pose& pose) {
        std::vector<glm::mat4> palette(poser_->paletteSize());
        poser_->computePalette(pose, palette);
        return palette;
    }

    // Camera at `eye` looking at `target` with a 60 degree vertical field of view.
    static ViewParams camera(glm::vec3 eye, glm::vec3 at, glm::vec3 up = {0, 1, 0}) {
        return makeViewParams(lookAt(eye, at, up), symmetricFov(1.0472f, float(kWidth) / float(kHeight)), 0.05f, 50.0f);
    }

    std::unique_ptr<Renderer> renderer;
    TargetId target;

private:
    uint32_t errorsBefore_ = 0;
    uint32_t warningsBefore_ = 0;
    int snapshotCount_ = 0;
    std::unique_ptr<avatars::AvatarModel> model_;
    std::unique_ptr<avatars::AvatarPoser> poser_;
    ModelId mannequin_;
};

}  // namespace posesynth::render::testing
