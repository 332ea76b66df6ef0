// Timings of the avatar path: the per-frame palette (mannequin and a retargeted model) and loading
// a .glb. Not a test: speed targets live here, not in CTest.

#include "posesynth/avatars/gltf.hpp"
#include "posesynth/avatars/poser.hpp"
#include "posesynth/avatars/procedural.hpp"

#include "test_models.hpp"

#include <benchmark/benchmark.h>

#include <filesystem>
#include <fstream>
#include <iterator>

namespace {

namespace av = posesynth::avatars;
namespace core = posesynth::core;

void BM_PaletteMannequin(benchmark::State& state) {
    const av::AvatarModel m = av::makeMannequin(core::humanoidLayout());
    av::AvatarPoser poser(m);
    const core::Pose pose = posesynth::test::randomPose(core::humanoidLayout(), 1, 40.0f);
    std::vector<glm::mat4> palette(poser.paletteSize());
    for (auto _ : state) {
        poser.computePalette(pose, palette);
        benchmark::DoNotOptimize(palette.data());
    }
}
BENCHMARK(BM_PaletteMannequin);

void BM_PaletteRetargetedAPose(benchmark::State& state) {
    posesynth::test::VariantOptions o;
    o.aPoseDegrees = 40.0f;
    const av::AvatarModel m = posesynth::test::variantHumanoid(o);
    av::AvatarPoser poser(m);
    const core::Pose pose = posesynth::test::randomPose(core::humanoidLayout(), 1, 40.0f);
    std::vector<glm::mat4> palette(poser.paletteSize());
    for (auto _ : state) {
        poser.computePalette(pose, palette);
        benchmark::DoNotOptimize(palette.data());
    }
}
BENCHMARK(BM_PaletteRetargetedAPose);

void BM_LoadMannequinGlb(benchmark::State& state) {
    const std::filesystem::path p = std::filesystem::temp_directory_path() / "posesynth_bench_mannequin.glb";
    av::WriteOptions wo;
    wo.binary = true;
    if (!av::writeGltf(av::makeMannequin(core::humanoidLayout()), p, wo)) {
        state.SkipWithError("cannot write the test model");
        return;
    }
    std::ifstream in(p, std::ios::binary);
    const std::vector<uint8_t> bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
    for (auto _ : state) {
        auto r = av::loadAvatarFromMemory(bytes, "mannequin.glb");
        benchmark::DoNotOptimize(r);
    }
}
BENCHMARK(BM_LoadMannequinGlb)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
