// Wire-format measurements on the default experiment's motion
// (config/experiments/coembodiment_weighted.toml: every Pose as `posesynth evaluate` computes it,
// user A replaying its headless clip, user B its recording):
//   - bytes per humanoid Pose on the wire (mean, max), each Pose in its own PoseFrame packet
//     (header and frame fields included) and all three in one packet, with acknowledgements
//     arriving 2 ticks late (each frame is a delta against the tick 2 before it);
//   - bytes per 3-point rig message (HMD and grips with controller inputs, from user A's clip);
//   - encode and decode time per Pose (Google Benchmark).
//
//   ./build/tests/posesynth_net_bench                       (summary, then the timings)
//   ./build/tests/posesynth_net_bench --benchmark_filter=none   (summary only)

#include "../support/experiment_motion.hpp"

#include "posesynth/net/messages.hpp"
#include "posesynth/net/pose_codec.hpp"

#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <deque>
#include <string>
#include <vector>

#ifndef POSESYNTH_SOURCE_DIR
#error "POSESYNTH_SOURCE_DIR must name the source root"
#endif

namespace {

using namespace posesynth;

constexpr double kSeconds = 20.0;  // of experiment time
constexpr size_t kAckDelay = 2;    // ticks

using Motion = test::ExperimentMotion;

const Motion& motion() {
    static const Motion m = test::experimentMotion(
        std::string(POSESYNTH_SOURCE_DIR) + "/config/experiments/coembodiment_weighted.toml", kSeconds);
    return m;
}

struct Sizes {
    size_t first = 0;  // the first (full) frame
    double meanAll = 0.0, meanDelta = 0.0;
    size_t maxDelta = 0;
    double meanFull = 0.0;  // every tick coded without a baseline
    size_t maxFull = 0;
};

// PoseFrame packets carrying the Poses `which`, acknowledgements kAckDelay ticks late.
Sizes measure(const Motion& m, const std::vector<size_t>& which) {
    std::vector<core::LayoutPtr> layouts;
    for (size_t i : which) layouts.push_back(m.ticks[0][i].layout);
    net::PoseFrameEncoder enc(layouts);
    net::PoseFrameDecoder dec(layouts);
    std::vector<core::Pose> got;
    for (size_t i : which) got.push_back(core::Pose::rest(m.ticks[0][i].layout));
    std::vector<core::Pose*> gotPtr;
    for (auto& p : got) gotPtr.push_back(&p);
    std::deque<std::optional<uint32_t>> acks(kAckDelay);
    Sizes s;
    size_t total = 0, deltas = 0, deltaTotal = 0, fullTotal = 0;
    std::vector<uint8_t> packet, full;
    for (size_t t = 0; t < m.ticks.size(); ++t) {
        std::vector<const core::Pose*> poses;
        for (size_t i : which) poses.push_back(&m.ticks[t][i]);
        enc.setFrame(static_cast<uint32_t>(t), poses);
        packet.clear();
        enc.encode({int64_t(t), int64_t(t)}, acks.front(), packet);
        acks.pop_front();
        full.clear();
        enc.encode({int64_t(t), int64_t(t)}, std::nullopt, full);
        net::PoseFrameInfo info;
        if (!dec.decode(packet, info, gotPtr)) std::abort();  // the tests cover this; never here
        acks.push_back(dec.newestTick());
        total += packet.size();
        fullTotal += full.size();
        s.maxFull = std::max(s.maxFull, full.size());
        if (t == 0) s.first = packet.size();
        if (info.baselineTick) {
            ++deltas;
            deltaTotal += packet.size();
            s.maxDelta = std::max(s.maxDelta, packet.size());
        }
    }
    s.meanAll = double(total) / double(m.ticks.size());
    s.meanDelta = deltas ? double(deltaTotal) / double(deltas) : 0.0;
    s.meanFull = double(fullTotal) / double(m.ticks.size());
    return s;
}

net::RigMessage rigMessage(const core::Rig& rig, size_t t) {
    net::RigMessage msg;
    msg.sequence = static_cast<uint32_t>(t);
    msg.sampleHostNs = 1'000'000'000'000 + int64_t(t) * 11'111'111;
    msg.displayHostNs = msg.sampleHostNs + 25'000'000;
    msg.poseAck = static_cast<uint32_t>(t > 2 ? t - 2 : 0);
    msg.rig = rig;
    // The clip has no controller inputs: give both controllers some, as a real user's would.
    const float phase = float(t) * 0.05f;
    for (size_t side = 0; side < 2; ++side) {
        core::ControllerInput& c = msg.rig.controllers[side];
        c.trigger = 0.5f + 0.5f * std::sin(phase + float(side));
        c.grip = 1.0f;
        c.thumbstickX = 0.3f * std::cos(phase);
        c.thumbstickY = -0.2f;
        c.primaryButton = (t / 30) % 2 == 0;
    }
    return msg;
}

void printSummary() {
    const Motion& m = motion();
    if (!m.error.empty()) {
        std::printf("motion: %s\n", m.error.c_str());
        return;
    }
    std::printf("PoseFrame sizes over %zu ticks (%.0f s at %.0f Hz) of the default experiment, acks %zu ticks late\n",
                m.ticks.size(), kSeconds, m.rate, kAckDelay);
    std::printf("%-24s %8s %10s %10s %9s %10s %9s\n", "packet", "first", "mean", "mean delta", "max delta", "mean full",
                "max full");
    auto row = [&](const std::string& name, const Sizes& s, double per) {
        std::printf("%-24s %8.1f %10.1f %10.1f %9.1f %10.1f %9.1f\n", name.c_str(), double(s.first) / per,
                    s.meanAll / per, s.meanDelta / per, double(s.maxDelta) / per, s.meanFull / per,
                    double(s.maxFull) / per);
    };
    std::vector<size_t> all;
    for (size_t i = 0; i < m.names.size(); ++i) {
        row("Pose '" + m.names[i] + "' alone", measure(m, {i}), 1.0);
        all.push_back(i);
    }
    row("all " + std::to_string(all.size()) + " in one, per Pose", measure(m, all), double(all.size()));

    size_t rigTotal = 0, rigMax = 0, rigMin = SIZE_MAX;
    std::vector<uint8_t> packet;
    for (size_t t = 0; t < m.firstUserRigs.size(); ++t) {
        packet.clear();
        net::encode(rigMessage(m.firstUserRigs[t], t), packet);
        rigTotal += packet.size();
        rigMax = std::max(rigMax, packet.size());
        rigMin = std::min(rigMin, packet.size());
    }
    std::printf("rig message, user A's 3 points + controller inputs: mean %.1f, min %zu, max %zu bytes\n",
                double(rigTotal) / double(std::max<size_t>(1, m.firstUserRigs.size())), rigMin, rigMax);
}

// One humanoid Pose (the fused one) per iteration: quantise, then code against the tick 2 before.
void BM_PoseEncode(benchmark::State& state) {
    const Motion& m = motion();
    if (!m.error.empty()) {
        state.SkipWithError(m.error.c_str());
        return;
    }
    const size_t index = m.names.size() - 1;
    net::PoseFrameEncoder enc({m.ticks[0][index].layout});
    std::vector<uint8_t> packet;
    packet.reserve(2048);
    uint32_t tick = 0;
    size_t bytes = 0;
    for (auto _ : state) {
        const core::Pose* pose = &m.ticks[tick % m.ticks.size()][index];
        enc.setFrame(tick, std::span(&pose, 1));
        packet.clear();
        enc.encode({0, 0}, tick >= kAckDelay ? std::optional<uint32_t>(tick - kAckDelay) : std::nullopt, packet);
        bytes += packet.size();
        benchmark::DoNotOptimize(packet.data());
        ++tick;
    }
    state.counters["bytes"] = benchmark::Counter(double(bytes), benchmark::Counter::kAvgIterations);
}
BENCHMARK(BM_PoseEncode);

void BM_PoseDecode(benchmark::State& state) {
    const Motion& m = motion();
    if (!m.error.empty()) {
        state.SkipWithError(m.error.c_str());
        return;
    }
    const size_t index = m.names.size() - 1;
    const std::vector<core::LayoutPtr> layouts{m.ticks[0][index].layout};
    std::vector<std::vector<uint8_t>> packets;
    {
        net::PoseFrameEncoder enc(layouts);
        for (uint32_t t = 0; t < m.ticks.size(); ++t) {
            const core::Pose* pose = &m.ticks[t][index];
            enc.setFrame(t, std::span(&pose, 1));
            packets.emplace_back();
            enc.encode({0, 0}, t >= kAckDelay ? std::optional<uint32_t>(t - kAckDelay) : std::nullopt, packets.back());
        }
    }
    auto dec = std::make_unique<net::PoseFrameDecoder>(layouts);
    core::Pose out = core::Pose::rest(layouts[0]);
    core::Pose* outPtr = &out;
    net::PoseFrameInfo info;
    size_t i = 0;
    for (auto _ : state) {
        if (i == packets.size()) {  // the ticks start again: a fresh receiver
            state.PauseTiming();
            dec = std::make_unique<net::PoseFrameDecoder>(layouts);
            i = 0;
            state.ResumeTiming();
        }
        if (!dec->decode(packets[i++], info, std::span(&outPtr, 1))) {
            state.SkipWithError("decode failed");
            break;
        }
        benchmark::DoNotOptimize(out.joints.data());
    }
}
BENCHMARK(BM_PoseDecode);

void BM_RigEncodeDecode(benchmark::State& state) {
    const Motion& m = motion();
    if (!m.error.empty() || m.firstUserRigs.empty()) {
        state.SkipWithError("no motion");
        return;
    }
    std::vector<net::RigMessage> msgs;
    for (size_t t = 0; t < std::min<size_t>(m.firstUserRigs.size(), 256); ++t)
        msgs.push_back(rigMessage(m.firstUserRigs[t], t));
    std::vector<uint8_t> packet;
    packet.reserve(512);
    net::RigMessage back;
    size_t i = 0, bytes = 0;
    for (auto _ : state) {
        packet.clear();
        net::encode(msgs[i++ % msgs.size()], packet);
        bytes += packet.size();
        benchmark::DoNotOptimize(net::decode(packet, back).isOk());
    }
    state.counters["bytes"] = benchmark::Counter(double(bytes), benchmark::Counter::kAvgIterations);
}
BENCHMARK(BM_RigEncodeDecode);

}  // namespace

int main(int argc, char** argv) {
    printSummary();
    benchmark::Initialize(&argc, argv);
    if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
    benchmark::RunSpecifiedBenchmarks();
    benchmark::Shutdown();
    return 0;
}
