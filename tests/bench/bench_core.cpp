// Benchmarks of the per-frame core path: the mixer (and one weight change through its control
// path), forward kinematics, and every example
// experiment's whole graph (one benchmark per config/experiments/*.toml, registered at start-up).
//
//   ./build/tests/posesynth_bench --benchmark_min_time=0.2
//
// Prints Google Benchmark's report and nothing else. An example that fails to load shows up as a
// benchmark that reports the error instead of a time.

#include "posesynth/config/experiment.hpp"
#include "posesynth/core/mixer.hpp"
#include "posesynth/core/pose.hpp"

#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <memory>
#include <random>
#include <string>
#include <system_error>
#include <vector>

#ifndef POSESYNTH_SOURCE_DIR
#error "POSESYNTH_SOURCE_DIR must name the source root"
#endif

namespace {

using namespace posesynth;

core::Quat randomRotation(std::mt19937& rng) {
    std::normal_distribution<float> n(0.0f, 1.0f);
    core::Quat q{n(rng), n(rng), n(rng), n(rng)};
    const float len = std::sqrt(glm::dot(q, q));
    return len > 1e-3f ? q / len : core::kIdentityQuat;
}

core::Pose randomHumanoidPose(std::mt19937& rng) {
    core::Pose pose = core::Pose::rest(core::humanoidLayout());
    for (core::Quat& q : pose.joints) q = randomRotation(rng);
    std::uniform_real_distribution<float> u(-1.0f, 1.0f);
    pose.anchorPosition = {u(rng), 0.0f, u(rng)};
    pose.anchorRotation = randomRotation(rng);
    pose.pelvisOffset = {0.0f, 0.1f * u(rng), 0.0f};
    return pose;
}

// The full 65-joint mixer over N humanoid Poses with random rotations and weights, run through the
// Converter API after bind (what the graph does each frame).
void BM_Mix(benchmark::State& state) {
    const auto n = static_cast<size_t>(state.range(0));
    std::mt19937 rng(42);
    std::vector<std::string> names;
    for (size_t i = 0; i < n; ++i) names.push_back("user" + std::to_string(i));
    core::PoseMixer mixer("mix", names, "fused");
    const std::vector<core::LayoutPtr> layouts(n, core::humanoidLayout());
    if (core::Status s = mixer.bind(core::BindContext{layouts, core::humanoidLayout()}); !s) {
        state.SkipWithError(s.message().c_str());
        return;
    }
    std::uniform_real_distribution<float> weight(0.1f, 1.0f);
    for (size_t i = 0; i < n; ++i)
        for (size_t g = 0; g < core::humanoidLayout()->groupCount(); ++g) mixer.setWeightAt(i, g, weight(rng));
    std::vector<core::Pose> inputs;
    for (size_t i = 0; i < n; ++i) inputs.push_back(randomHumanoidPose(rng));
    std::vector<const core::Pose*> ptrs;
    for (const core::Pose& p : inputs) ptrs.push_back(&p);
    core::Pose output = core::Pose::rest(core::humanoidLayout());
    const core::EvalContext context{};
    // range(1) = 1: a weight of every group changes every frame (a cross-fade), so the mixer
    // rebuilds its slerp tables each time; 0: weights stay (the usual case).
    const bool changing = state.range(1) != 0;
    float phase = 0.0f;
    for (auto _ : state) {
        if (changing) {
            phase += 0.001f;
            for (size_t g = 0; g < core::humanoidLayout()->groupCount(); ++g)
                mixer.setWeightAt(n - 1, g, 0.5f + 0.4f * std::sin(phase + static_cast<float>(g)));
        }
        mixer.run(context, ptrs, output);
        benchmark::DoNotOptimize(output.joints.data());
        benchmark::ClobberMemory();
    }
    state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_Mix)->Args({2, 0})->Args({4, 0})->Args({8, 0})->Args({2, 1})->ArgNames({"inputs", "changing_weights"});

// One mixer weight change through the control path, as the parameter path applies it
// (Converter::setParameter: name lookup, range check, then the weight), on a bound 2-input mixer.
void BM_MixerSetParameter(benchmark::State& state) {
    core::PoseMixer mixer("mix", {"userA", "userB"}, "fused");
    const std::vector<core::LayoutPtr> layouts(2, core::humanoidLayout());
    if (core::Status s = mixer.bind(core::BindContext{layouts, core::humanoidLayout()}); !s) {
        state.SkipWithError(s.message().c_str());
        return;
    }
    double value = 0.25;
    for (auto _ : state) {
        value = value > 0.9 ? 0.1 : value + 0.001;
        core::Status s = mixer.setParameter("weight/userB/Left Arm", value);
        benchmark::DoNotOptimize(s);
    }
    state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_MixerSetParameter);

void BM_ForwardKinematics(benchmark::State& state) {
    std::mt19937 rng(7);
    const core::Pose pose = randomHumanoidPose(rng);
    std::vector<core::Transform> world(pose.jointCount());
    for (auto _ : state) {
        core::computeWorldTransforms(pose, world);
        benchmark::DoNotOptimize(world.data());
        benchmark::ClobberMemory();
    }
    state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_ForwardKinematics);

// One benchmark per example experiment: Graph::evaluate on the experiment's own clock.
void registerExampleGraphs() {
    namespace fs = std::filesystem;
    const fs::path dir = fs::path(POSESYNTH_SOURCE_DIR) / "config" / "experiments";
    std::error_code ec;
    std::vector<fs::path> files;
    for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec))
        if (it->is_regular_file() && it->path().extension() == ".toml") files.push_back(it->path());
    std::sort(files.begin(), files.end());  // a stable report order

    for (const fs::path& file : files) {
        const std::string name = "BM_ExampleGraph/" + file.stem().string();
        config::LoadResult loaded = config::loadExperimentFile(file.string());
        if (!loaded.ok()) {
            std::string why = "does not load: " + file.filename().string();
            if (!loaded.diagnostics.empty()) why = loaded.diagnostics.front().format();
            benchmark::RegisterBenchmark(name.c_str(), [why](benchmark::State& state) {
                state.SkipWithError(why.c_str());
                for (auto _ : state) {
                }
            });
            continue;
        }
        auto experiment = std::make_shared<config::Experiment>(std::move(*loaded.experiment));
        benchmark::RegisterBenchmark(name.c_str(), [experiment](benchmark::State& state) {
            const double dt = 1.0 / (experiment->rateHz > 0.0 ? experiment->rateHz : 90.0);
            experiment->graph.reset();
            uint64_t frame = 0;
            for (auto _ : state) {
                experiment->graph.evaluate(core::EvalContext{static_cast<double>(frame) * dt, frame});
                ++frame;
            }
            state.SetItemsProcessed(state.iterations());
            state.counters["converters"] = static_cast<double>(experiment->graph.converterCount());
        });
    }
}

}  // namespace

int main(int argc, char** argv) {
    benchmark::Initialize(&argc, argv);
    if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
    registerExampleGraphs();
    benchmark::RunSpecifiedBenchmarks();
    benchmark::Shutdown();
    return 0;
}
