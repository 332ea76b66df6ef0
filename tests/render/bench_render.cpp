// posesynth_render_bench: ms per stereo frame (two 720x800 views, offscreen, lavapipe by default)
// for 1, 4 and 16 procedural humanoid mannequins. Each frame: pose every avatar (AvatarPoser),
// setPalette, beginFrame (waits for the frame in flight), two renderView, endFrame. The table shows
// the wall time per frame in steady state (median, p99), and the CPU record and fence-wait parts.
//   posesynth_render_bench [--frames N] [--warmup N] [--counts 1,4,16] [--mirror] [--no-floor] [--samples N] [--validation] [--png PATH]
// --mirror adds a 3 m x 2 m reflective mirror behind the avatars (the scene is drawn twice).
#include "posesynth/avatars/poser.hpp"
#include "posesynth/avatars/procedural.hpp"
#include "posesynth/render/renderer.hpp"

#include <malloc.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

using namespace posesynth;

namespace {

double percentile(std::vector<double> v, double p) {
    std::sort(v.begin(), v.end());
    const size_t i = std::min(v.size() - 1, size_t(std::ceil(p * double(v.size()))) - (p > 0 ? 1 : 0));
    return v[i];
}

}  // namespace

int main(int argc, char** argv) {
    // glibc otherwise returns lavapipe's per-frame allocations to the OS every frame (2x slower).
    mallopt(M_TRIM_THRESHOLD, 1 << 30);
    int frames = 200, warmup = 20;
    std::vector<int> counts{1, 4, 16};
    bool validation = false;
    bool mirror = false;
    bool floor = true;
    uint32_t samples = 1;
    std::string png;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        const auto next = [&]() -> const char* {
            if (i + 1 >= argc) {
                std::fprintf(stderr, "%s needs a value\n", a.c_str());
                std::exit(2);
            }
            return argv[++i];
        };
        if (a == "--frames") frames = std::atoi(next());
        else if (a == "--warmup") warmup = std::atoi(next());
        else if (a == "--validation") validation = true;
        else if (a == "--mirror") mirror = true;
        else if (a == "--no-floor") floor = false;
        else if (a == "--samples") samples = uint32_t(std::atoi(next()));
        else if (a == "--png") png = next();
        else if (a == "--counts") {
            counts.clear();
            std::string list = next();
            for (size_t p = 0; p < list.size();) {
                const size_t e = list.find(',', p);
                counts.push_back(std::atoi(list.substr(p, e - p).c_str()));
                p = e == std::string::npos ? list.size() : e + 1;
            }
        } else {
            std::fprintf(stderr, "usage: %s [--frames N] [--warmup N] [--counts 1,4,16] [--mirror] [--no-floor] [--samples N] [--validation] [--png PATH]\n", argv[0]);
            return 2;
        }
    }
    if (frames < 1 || warmup < 0 || counts.empty()) {
        std::fprintf(stderr, "bad --frames/--warmup/--counts\n");
        return 2;
    }

    render::ContextOptions options;
    options.validation = validation;
    auto context = render::Context::create(options);
    if (!context) {
        std::fprintf(stderr, "%s\n", context.message().c_str());
        return 1;
    }
    std::printf("device: %s; stereo 720x800 offscreen, %s%s, %u sample(s), %d frames after %d warm-up\n",
                context.value()->deviceProperties().deviceName, floor ? "floor grid" : "no floor",
                mirror ? " + mirror" : "", samples, frames, warmup);
    std::printf("%8s | %10s %8s | %10s %10s %9s | %8s\n", "avatars", "median ms", "p99 ms", "record ms", "submit ms",
                "fence ms", "gpu ms");
    const avatars::AvatarModel model = avatars::makeMannequin(core::humanoidLayout());
    avatars::AvatarPoser poser(model);
    bool failed = false;
    for (int count : counts) {
        render::RendererOptions rendererOptions;
        rendererOptions.samples = samples;
        auto rendererResult = render::Renderer::create(*context.value(), rendererOptions);
        if (!rendererResult) {
            std::fprintf(stderr, "%s\n", rendererResult.message().c_str());
            return 1;
        }
        render::Renderer& r = *rendererResult.value();
        auto target = r.createOffscreenTarget({720, 800}, 2);
        auto modelId = r.addModel(model);
        if (!target || !modelId) {
            std::fprintf(stderr, "%s%s\n", target.message().c_str(), modelId.message().c_str());
            return 1;
        }
        render::SceneParams scene;
        scene.floorGrid = floor;
        r.setScene(scene);
        if (mirror) {
            render::MirrorPlane plane;
            plane.enabled = true;
            plane.center = {0.0f, 1.2f, -3.5f - 0.1f * float(count)};
            plane.normal = {0.0f, 0.0f, 1.0f};
            plane.halfSize = {1.5f, 1.0f};
            r.setMirror(plane);
        }
        std::vector<render::InstanceId> instances;
        std::vector<core::Pose> poses;
        for (int i = 0; i < count; ++i) {
            instances.push_back(r.addInstance(modelId.value()).value());
            core::Pose pose = core::Pose::rest(core::humanoidLayout());
            const float angle = 6.2831853f * float(i) / float(count);
            const float radius = count == 1 ? 0.0f : 1.2f + 0.1f * float(count);
            pose.anchorPosition = {radius * std::sin(angle), 0.0f, radius * std::cos(angle) - 1.0f};
            pose.anchorRotation = core::quatFromAxisAngle({0, 1, 0}, angle + 3.14159265f);
            poses.push_back(pose);
        }
        std::vector<glm::mat4> palette(poser.paletteSize());
        const render::FovAngles fov{-0.785f, 0.70f, 0.80f, -0.87f};  // a typical headset eye
        const core::Transform head = render::lookAt({0.0f, 1.7f, 3.5f + 0.15f * float(count)}, {0.0f, 1.0f, -1.0f});
        const render::ViewParams left = render::makeViewParams(head * core::Transform{{-0.032f, 0, 0}, {}}, fov, 0.05f, 100.0f);
        const render::ViewParams right = render::makeViewParams(head * core::Transform{{0.032f, 0, 0}, {}}, fov, 0.05f, 100.0f);

        std::vector<double> wall, record, submit, fence, gpu;
        const size_t elbow = *core::humanoidLayout()->findJoint("LeftLowerArm");
        for (int f = 0; f < warmup + frames; ++f) {
            const auto start = std::chrono::steady_clock::now();
            for (int i = 0; i < count; ++i) {
                poses[i].joints[elbow] = core::quatFromAxisAngle({0, 1, 0}, 0.8f * std::sin(0.05f * float(f + i)));
                poser.computePalette(poses[i], palette);
                (void)r.setPalette(instances[i], palette);
            }
            core::Status s = r.beginFrame();
            if (s) s = r.renderView(target.value(), 0, left);
            if (s) s = r.renderView(target.value(), 1, right);
            if (s && !png.empty() && f == warmup + frames - 1) s = r.requestReadback(target.value(), 0);
            if (s) s = r.endFrame();
            if (!s) {
                std::fprintf(stderr, "frame %d: %s\n", f, s.message().c_str());
                return 1;
            }
            const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
            if (f >= warmup) {
                wall.push_back(ms);
                record.push_back(r.lastFrameStats().cpuRecordMs);
                submit.push_back(r.lastFrameStats().submitMs);
                fence.push_back(r.lastFrameStats().fenceWaitMs);
                gpu.push_back(r.lastFrameStats().gpuMs);
            }
        }
        (void)r.waitIdle();
        std::printf("%8d | %10.2f %8.2f | %10.3f %10.2f %9.2f | %8.2f\n", count, percentile(wall, 0.5),
                    percentile(wall, 0.99), percentile(record, 0.5), percentile(submit, 0.5), percentile(fence, 0.5),
                    percentile(gpu, 0.5));
        std::fflush(stdout);
        if (!png.empty()) {
            auto image = r.readPixels(target.value(), 0);
            const std::string path = png + "." + std::to_string(count) + ".png";
            if (!image || !render::writePng(path, image.value())) failed = true;
            else std::printf("         wrote %s\n", path.c_str());
        }
    }
    if (validation && context.value()->validationErrors() > 0) {
        std::fprintf(stderr, "%u validation errors; first: %s\n", context.value()->validationErrors(),
                     context.value()->firstValidationError().c_str());
        return 1;
    }
    return failed ? 1 : 0;
}
