// The parameter path under a stream of changes (a report, not a test): a trial script streaming
// weights.set batches for 30 s of a 90 Hz session, then the same with every batch dated 1 s ahead
// (`at_frame`), then frames with many batches scheduled far ahead and none due. Prints the
// resident memory (now and peak), the size of the applied log, and what applyDue costs per frame
// (median, p99, worst).
//
//   ./build/tests/posesynth_parameter_bench [batches per frame, default 10]
//
// Uses only the path's submit / applyDue / applied().size(), so it builds against older versions
// of core::ParameterPath for a before/after comparison.
#include "posesynth/core/graph.hpp"
#include "posesynth/core/mixer.hpp"
#include "posesynth/core/parameters.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <optional>
#include <string>
#include <variant>
#include <vector>

namespace {

using namespace posesynth;
using Clock = std::chrono::steady_clock;

constexpr uint64_t kFramesPerSecond = 90;
constexpr uint64_t kSeconds = 30;

// VmRSS and VmHWM of this process, in MiB.
double procStatusMiB(const char* key) {
    std::ifstream in("/proc/self/status");
    std::string line;
    while (std::getline(in, line))
        if (line.rfind(key, 0) == 0) return std::strtod(line.c_str() + std::string(key).size(), nullptr) / 1024.0;
    return -1.0;
}

core::Graph mixGraph() {
    auto layout = core::humanoidLayout();
    std::vector<core::PoseDecl> poses{{"userA", layout}, {"userB", layout}, {"fused", layout}};
    std::vector<std::unique_ptr<core::Converter>> converters;
    converters.push_back(std::make_unique<core::PoseMixer>("mix", std::vector<std::string>{"userA", "userB"}, "fused"));
    auto built = core::Graph::build(std::move(poses), std::move(converters));
    if (!std::holds_alternative<core::Graph>(built)) {
        std::fprintf(stderr, "graph did not build\n");
        std::exit(1);
    }
    return std::move(std::get<core::Graph>(built));
}

struct Costs {
    double medianUs = 0.0, p99Us = 0.0, worstUs = 0.0;
};

Costs summarise(std::vector<double>& us) {
    std::sort(us.begin(), us.end());
    return {us[us.size() / 2], us[us.size() * 99 / 100], us.back()};
}

// One weights.set of the whole grid: A gets w, B 1 - w, in every group.
std::vector<core::ParameterChange> gridBatch(const std::vector<std::string>& groups, double w) {
    std::vector<core::ParameterChange> batch;
    for (const std::string& g : groups) {
        batch.push_back({core::ParameterChange::Kind::Parameter, "mix", "weight/userA/" + g, w});
        batch.push_back({core::ParameterChange::Kind::Parameter, "mix", "weight/userB/" + g, 1.0 - w});
    }
    return batch;
}

void stream(const char* title, int batchesPerFrame, std::optional<uint64_t> ahead) {
    core::Graph graph = mixGraph();
    core::ParameterPath path(graph);
    uint64_t heard = 0;
    path.addListener([&heard](const core::AppliedChange&) { ++heard; });
    std::vector<std::string> groups;
    for (const core::JointGroup& g : core::humanoidLayout()->groups()) groups.push_back(g.label);

    const double rssBefore = procStatusMiB("VmRSS:");
    std::vector<double> us;
    us.reserve(kSeconds * kFramesPerSecond);
    uint64_t submitted = 0;
    for (uint64_t frame = 0; frame < kSeconds * kFramesPerSecond; ++frame) {
        for (int b = 0; b < batchesPerFrame; ++b) {
            const double w = double((frame * 7 + uint64_t(b) * 13) % 101) / 100.0;
            auto batch = gridBatch(groups, w);
            submitted += batch.size();
            std::optional<uint64_t> at;
            if (ahead) at = frame + *ahead;
            if (!path.submit(std::move(batch), at, "api")) {
                std::fprintf(stderr, "submit refused at frame %llu\n", static_cast<unsigned long long>(frame));
                std::exit(1);
            }
        }
        const auto t0 = Clock::now();
        path.applyDue(frame);
        us.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t0).count());
    }
    const Costs c = summarise(us);
    std::printf("%s\n", title);
    std::printf("  %llu changes submitted (%.0f per second), %llu applied and heard by the listener\n",
                static_cast<unsigned long long>(submitted), double(submitted) / double(kSeconds),
                static_cast<unsigned long long>(heard));
    std::printf("  applied log holds %zu changes\n", path.applied().size());
    std::printf("  RSS %.1f MiB before, %.1f MiB after, peak %.1f MiB\n", rssBefore, procStatusMiB("VmRSS:"),
                procStatusMiB("VmHWM:"));
    std::printf("  applyDue per frame: median %.2f us, p99 %.2f us, worst %.2f us\n", c.medianUs, c.p99Us, c.worstUs);
}

void idleWithScheduled(uint64_t batches) {
    core::Graph graph = mixGraph();
    core::ParameterPath path(graph);
    for (uint64_t i = 0; i < batches; ++i)
        if (!path.submit({{core::ParameterChange::Kind::Parameter, "mix", "weight/userA/Spine", 0.5}},
                         1'000'000'000 + i, "api")) {
            std::fprintf(stderr, "could not schedule %llu batches\n", static_cast<unsigned long long>(batches));
            std::exit(1);
        }
    std::vector<double> us;
    for (uint64_t frame = 0; frame < kSeconds * kFramesPerSecond; ++frame) {
        const auto t0 = Clock::now();
        path.applyDue(frame);
        us.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t0).count());
    }
    const Costs c = summarise(us);
    std::printf(
        "%llu batches scheduled far ahead, none due: applyDue per frame median %.3f us, p99 %.3f us, worst "
        "%.3f us\n",
        static_cast<unsigned long long>(batches), c.medianUs, c.p99Us, c.worstUs);
}

}  // namespace

int main(int argc, char** argv) {
    const int perFrame = argc > 1 ? std::max(1, std::atoi(argv[1])) : 10;
    std::printf("parameter path, %llu s at %llu Hz, %d weights.set batches of the whole grid per frame\n",
                static_cast<unsigned long long>(kSeconds), static_cast<unsigned long long>(kFramesPerSecond), perFrame);
    stream("stream, each batch for the next frame:", perFrame, std::nullopt);
    stream("stream, each batch dated 1 s ahead (at_frame):", perFrame, kFramesPerSecond);
    idleWithScheduled(1000);
    idleWithScheduled(50000);
    return 0;
}
