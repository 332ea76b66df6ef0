#pragma once
// Per-stage timings of the frame loop (xr, graph, skinning, render CPU, GPU wait) and the
// pose-to-display estimate, kept for the run summary (`posesynth run --summary FILE`).
// Each stage keeps a log-spaced histogram (1 us to 100 s, bins 1 % apart) plus exact count,
// mean and max: recording allocates nothing and a run of any length fits, with quantiles
// accurate to 1 %.
#include <array>
#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

namespace posesynth::app {

// Panel: the control panel's UI frame on the CPU (its widgets; part of render_cpu).
enum class Stage : uint8_t { Xr = 0, Graph, Skinning, RenderCpu, GpuWait, Frame, PoseToDisplay, Panel, Gpu, Count };
inline constexpr size_t kStageCount = static_cast<size_t>(Stage::Count);
const char* stageName(Stage stage);  // "xr", "graph", "skinning", "render_cpu", "gpu_wait", "frame", "pose_to_display", "panel", "gpu"
// (gpu: the GPU's own time per frame, from Vulkan timestamps at the first and last command)

struct StageSummary {
    size_t samples = 0;
    uint64_t skipped = 0;           // frames this stage could not be measured in
    const char* skipReason = nullptr;
    double medianMs = 0.0;
    double p99Ms = 0.0;
    double maxMs = 0.0;
    double meanMs = 0.0;
};

class LogHistogram {
public:
    static constexpr double kMinMs = 1e-3;
    static constexpr double kMaxMs = 1e5;
    static constexpr double kRatio = 1.01;  // bin width
    LogHistogram();
    void add(double ms);
    size_t count() const { return count_; }
    double quantile(double q) const;  // q in [0, 1]; 0 when empty
    double mean() const { return count_ ? sum_ / double(count_) : 0.0; }
    double max() const { return max_; }

private:
    std::vector<uint32_t> bins_;
    size_t count_ = 0;
    double sum_ = 0.0;
    double max_ = 0.0;
};

class FrameStats {
public:
    FrameStats() = default;
    void record(Stage stage, double milliseconds);
    // A frame whose stage could not be measured, and why (a string that outlives the stats, e.g. a
    // literal; the first reason is kept). No allocation: per-frame path.
    void skip(Stage stage, const char* reason);
    StageSummary summary(Stage stage) const;
    uint64_t skipped(Stage stage) const { return skips_[static_cast<size_t>(stage)].count; }
    const char* skipReason(Stage stage) const { return skips_[static_cast<size_t>(stage)].reason; }

    uint64_t framesSubmitted = 0;   // xrEndFrame calls that carried a projection layer
    uint64_t framesSkipped = 0;     // frames the runtime said not to render (shouldRender = false)
    uint64_t framesWaited = 0;      // xrWaitFrame calls
    uint64_t ticks = 0;             // fixed ticks evaluated without an OpenXR session (a server with no headset user)
    double startupToFirstFrameMs = -1.0;  // process start to the first submitted frame
    uint32_t runtimeRecoveries = 0; // sessions rebuilt after a runtime loss
    uint32_t validationErrors = 0;  // Vulkan validation errors (when validation is on)
    std::string exitReason;         // "frames", "seconds", "runtime exit", "interrupted", "error: ..."

private:
    struct Skips {
        uint64_t count = 0;
        const char* reason = nullptr;
    };
    std::array<LogHistogram, kStageCount> stages_;
    std::array<Skips, kStageCount> skips_{};
};

// The summary as JSON (machine-readable) and as a few lines for the console.
std::string summaryJson(const FrameStats& stats, const std::string& experiment, const std::string& runtime,
                        const std::string& captureDir);
void printSummary(const FrameStats& stats, std::ostream& out);

}  // namespace posesynth::app
