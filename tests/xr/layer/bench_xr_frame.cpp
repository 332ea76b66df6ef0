// Cost of the xr layer's per-frame calls through the Khronos loader against xr/sim (fixed step,
// headless, scripted head, hands, two trackers, hand tracking): what the app pays per frame before
// the graph runs. The runtime's own work is included; it is small for the sim.
#include "posesynth/xr/context.hpp"

#include <benchmark/benchmark.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <unistd.h>

using namespace posesynth;

namespace {

const char* kMotion = R"(version = 1
loop = true
[[device]]
name = "head"
keys = [ { t = 0.0, position = [0, 1.6, 0] }, { t = 2.0, position = [0.3, 1.6, -0.2], rotation = [0, 40, 0] } ]
[[device]]
name = "left_hand"
keys = [ { t = 0.0, position = [-0.2, 1.0, -0.3] }, { t = 2.0, position = [-0.4, 1.2, -0.3], rotation = [20, 0, 0] } ]
[[device]]
name = "right_hand"
keys = [ { t = 0.0, position = [0.2, 1.0, -0.3] }, { t = 2.0, position = [0.4, 1.2, -0.3], rotation = [0, 0, 20] } ]
[[device]]
name = "waist"
keys = [ { t = 0.0, position = [0, 1.0, 0] }, { t = 2.0, position = [0.1, 1.0, 0] } ]
[[device]]
name = "left_foot"
keys = [ { t = 0.0, position = [-0.1, 0.05, 0] }, { t = 2.0, position = [-0.1, 0.05, 0.2] } ]
[[input]]
name = "right_hand"
keys = [ { t = 0.0, trigger = 0.0 }, { t = 2.0, trigger = 1.0 } ]
)";

struct Session {
    std::filesystem::path dir;
    std::unique_ptr<xr::Context> ctx;
    core::Rig rig;
    xr::FrameInput input;

    Session() {
        dir = std::filesystem::temp_directory_path() / ("posesynth_xr_bench_" + std::to_string(::getpid()));
        std::filesystem::create_directories(dir);
        std::ofstream(dir / "motion.toml") << kMotion;
        ::setenv("XR_RUNTIME_JSON", POSESYNTH_SIM_MANIFEST_PATH, 1);
        ::setenv("POSESYNTH_SIM_FIXED_STEP", "1", 1);
        ::setenv("POSESYNTH_SIM_MOTION", (dir / "motion.toml").c_str(), 1);
        xr::ContextOptions o;
        o.headless = true;
        auto created = xr::Context::create(o);
        if (!created || !created.value()->beginHeadlessSession()) {
            std::fprintf(stderr, "cannot start the simulated runtime: %s\n", created ? "session" : created.message().c_str());
            std::exit(1);
        }
        ctx = std::move(created.value());
        for (int i = 0; i < 400 && !input.focused; ++i) frame();
    }
    ~Session() {
        ctx.reset();
        std::filesystem::remove_all(dir);
    }
    void frame() {
        ctx->pollEvents();
        if (!ctx->isRunning()) return;
        const xr::FrameTiming t = ctx->waitFrame();
        ctx->beginFrame();
        ctx->syncInput(t, rig, input);
        ctx->locateViews(t);
        ctx->endFrame(nullptr);
    }
};

Session& session() {
    static Session s;
    return s;
}

void BM_XrWholeFrame(benchmark::State& state) {
    Session& s = session();
    for (auto _ : state) {
        s.frame();
        benchmark::DoNotOptimize(s.rig);
    }
}
BENCHMARK(BM_XrWholeFrame);

// xrSyncActions + 5 binds located + 2 x 26 hand joints + controller inputs (one begun frame).
void BM_XrSyncInput(benchmark::State& state) {
    Session& s = session();
    s.ctx->pollEvents();
    const xr::FrameTiming t = s.ctx->waitFrame();
    s.ctx->beginFrame();
    for (auto _ : state) {
        s.ctx->syncInput(t, s.rig, s.input);
        benchmark::DoNotOptimize(s.rig);
    }
    s.ctx->endFrame(nullptr);
}
BENCHMARK(BM_XrSyncInput);

void BM_XrLocateViews(benchmark::State& state) {
    Session& s = session();
    s.ctx->pollEvents();
    const xr::FrameTiming t = s.ctx->waitFrame();
    s.ctx->beginFrame();
    for (auto _ : state) benchmark::DoNotOptimize(s.ctx->locateViews(t));
    s.ctx->endFrame(nullptr);
}
BENCHMARK(BM_XrLocateViews);

}  // namespace

BENCHMARK_MAIN();
