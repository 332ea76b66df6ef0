// posesynth_panel_bench: the frame-time cost of the participant's headset panel (issue 19) in a
// stereo eye pair (two 720x800 offscreen views, as the simulated runtime's eyes; lavapipe by
// default), with two mannequins and the floor grid behind a 5-option questionnaire panel.
// Frames alternate in blocks of 10 between three modes, so that a busy machine slows all alike:
//   off       the panel not visible (setHeadsetPanel with visible = false): the baseline
//   steady    the panel visible, its content unchanged (the pointer dot moves): the usual frame
//   changing  the highlighted option changes every frame: a CPU redraw and a texture upload each
// For each mode: median and p99 of the frame's wall time, of setHeadsetPanel, of the renderer's
// CPU record, submit and GPU times (Renderer::lastFrameStats).
//   posesynth_panel_bench [--frames N] [--validation]
#include "posesynth/avatars/poser.hpp"
#include "posesynth/avatars/procedural.hpp"
#include "posesynth/render/renderer.hpp"

#include <malloc.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

using namespace posesynth;

namespace {

using Clock = std::chrono::steady_clock;

double ms(Clock::time_point a, Clock::time_point b) {
    return std::chrono::duration<double, std::milli>(b - a).count();
}

double percentile(std::vector<double> v, double p) {
    if (v.empty()) return -1.0;
    std::sort(v.begin(), v.end());
    return v[std::min(v.size() - 1, size_t(std::ceil(p * double(v.size()))) - 1)];
}

struct Samples {
    std::vector<double> wall, set, record, submit, gpu;
};

render::HeadsetPanel questionnaire() {
    render::HeadsetPanel p;
    p.visible = true;
    p.kind = render::HeadsetPanel::Kind::Choices;
    p.center = {0.0f, 1.5f, 0.5f};
    p.orientation = glm::quat(1.0f, 0.0f, 0.0f, 0.0f);
    p.title = "Question 2 of 5";
    p.body = "It felt as if the virtual body I saw when I looked down was my own body.";
    p.options = {"strongly disagree", "disagree", "neutral", "agree", "strongly agree"};
    p.footer = "Point and pull the trigger to answer";
    return p;
}

void print(const char* mode, const Samples& s) {
    std::printf("%9s | %9.2f %8.2f | %9.3f %8.3f | %9.3f %8.3f | %9.2f | %8.2f %8.2f\n", mode, percentile(s.wall, 0.5),
                percentile(s.wall, 0.99), percentile(s.set, 0.5), percentile(s.set, 0.99), percentile(s.record, 0.5),
                percentile(s.record, 0.99), percentile(s.submit, 0.5), percentile(s.gpu, 0.5), percentile(s.gpu, 0.99));
}

struct Scene {
    std::vector<render::InstanceId> instances;
    std::vector<core::Pose> poses;
};

core::Status addAvatars(render::Renderer& r, const avatars::AvatarModel& model, Scene& scene) {
    auto id = r.addModel(model);
    if (!id) return id.status();
    for (int i = 0; i < 2; ++i) {
        auto instance = r.addInstance(id.value());
        if (!instance) return instance.status();
        scene.instances.push_back(instance.value());
        core::Pose pose = core::Pose::rest(core::humanoidLayout());
        pose.anchorPosition = {i == 0 ? -0.6f : 0.6f, 0.0f, -1.0f};
        scene.poses.push_back(pose);
    }
    return core::Status::ok();
}

// Runs the frames and sorts their timings by mode.
int run(render::Renderer& r, render::TargetId target, const avatars::AvatarModel& model, int frames,
        std::array<Samples, 3>& out) {
    Scene scene;
    if (core::Status s = addAvatars(r, model, scene); !s) {
        std::fprintf(stderr, "%s\n", s.message().c_str());
        return 1;
    }
    avatars::AvatarPoser poser(model);
    std::vector<glm::mat4> palette(poser.paletteSize());
    const render::FovAngles fov{-0.785f, 0.70f, 0.80f, -0.87f};  // a typical headset eye
    const core::Transform head = render::lookAt({0.0f, 1.6f, 1.5f}, {0.0f, 1.45f, 0.0f});
    const render::ViewParams eyes[2] = {
        render::makeViewParams(head * core::Transform{{-0.032f, 0, 0}, {}}, fov, 0.05f, 100.0f),
        render::makeViewParams(head * core::Transform{{0.032f, 0, 0}, {}}, fov, 0.05f, 100.0f)};
    render::HeadsetPanel panel = questionnaire();
    const size_t elbow = *core::humanoidLayout()->findJoint("LeftLowerArm");
    const int warmup = 30;
    for (int f = 0; f < warmup + frames; ++f) {
        const int mode = (f / 10) % 3;
        const auto start = Clock::now();
        for (size_t i = 0; i < scene.instances.size(); ++i) {
            scene.poses[i].joints[elbow] = core::quatFromAxisAngle({0, 1, 0}, 0.8f * std::sin(0.05f * float(f)));
            poser.computePalette(scene.poses[i], palette);
            (void)r.setPalette(scene.instances[i], palette);
        }
        panel.visible = mode != 0;
        panel.pointerHit = panel.center + glm::vec3(0.2f * std::sin(0.1f * float(f)), -0.08f, 0.0f);
        if (mode == 2) panel.highlighted = f % 5;
        const auto beforeSet = Clock::now();
        core::Status s = r.setHeadsetPanel(panel);
        const auto afterSet = Clock::now();
        if (s) s = r.beginFrame();
        if (s) s = r.renderView(target, 0, eyes[0]);
        if (s) s = r.renderView(target, 1, eyes[1]);
        if (s) s = r.endFrame();
        if (!s) {
            std::fprintf(stderr, "frame %d: %s\n", f, s.message().c_str());
            return 1;
        }
        if (f < warmup) continue;
        Samples& m = out[size_t(mode)];
        m.wall.push_back(ms(start, Clock::now()));
        m.set.push_back(ms(beforeSet, afterSet));
        m.record.push_back(r.lastFrameStats().cpuRecordMs);
        m.submit.push_back(r.lastFrameStats().submitMs);
        if (r.lastFrameStats().gpuFresh) m.gpu.push_back(r.lastFrameStats().gpuMs);
    }
    return r.waitIdle() ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
    mallopt(M_TRIM_THRESHOLD, 1 << 30);  // as posesynth_render_bench: keep lavapipe's frees in the process
    int frames = 600;
    bool validation = false;
    for (int i = 1; i < argc; ++i) {
        if (!std::strcmp(argv[i], "--frames") && i + 1 < argc)
            frames = std::atoi(argv[++i]);
        else if (!std::strcmp(argv[i], "--validation"))
            validation = true;
        else {
            std::fprintf(stderr, "usage: %s [--frames N] [--validation]\n", argv[0]);
            return 2;
        }
    }
    if (frames < 30) {
        std::fprintf(stderr, "--frames must be at least 30\n");
        return 2;
    }
    render::ContextOptions options;
    options.validation = validation;
    auto context = render::Context::create(options);
    if (!context) {
        std::fprintf(stderr, "%s\n", context.message().c_str());
        return 1;
    }
    auto renderer = render::Renderer::create(*context.value());
    if (!renderer) {
        std::fprintf(stderr, "%s\n", renderer.message().c_str());
        return 1;
    }
    auto target = renderer.value()->createOffscreenTarget({720, 800}, 2, VK_FORMAT_R8G8B8A8_SRGB);
    if (!target) {
        std::fprintf(stderr, "%s\n", target.message().c_str());
        return 1;
    }
    std::printf("device: %s; stereo 720x800 offscreen, 2 mannequins + floor, %d frames (a third per mode)\n",
                context.value()->deviceProperties().deviceName, frames);
    const avatars::AvatarModel model = avatars::makeMannequin(core::humanoidLayout());
    std::array<Samples, 3> samples;
    if (const int rc = run(*renderer.value(), target.value(), model, frames, samples); rc != 0) return rc;
    std::printf("%9s | %9s %8s | %9s %8s | %9s %8s | %9s | %8s %8s\n", "panel", "frame ms", "p99", "set ms", "p99",
                "record ms", "p99", "submit ms", "gpu ms", "p99");
    print("off", samples[0]);
    print("steady", samples[1]);
    print("changing", samples[2]);
    std::printf("CPU redraws of the panel: %llu\n", (unsigned long long)renderer.value()->headsetPanelRedraws());
    if (validation && context.value()->validationErrors() > 0) {
        std::fprintf(stderr, "%u validation errors; first: %s\n", context.value()->validationErrors(),
                     context.value()->firstValidationError().c_str());
        return 1;
    }
    return 0;
}
