#include "posesynth/app/frame_stats.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <ostream>

namespace posesynth::app {

const char* stageName(Stage stage) {
    switch (stage) {
    case Stage::Xr: return "xr";
    case Stage::Graph: return "graph";
    case Stage::Skinning: return "skinning";
    case Stage::RenderCpu: return "render_cpu";
    case Stage::GpuWait: return "gpu_wait";
    case Stage::Frame: return "frame";
    case Stage::PoseToDisplay: return "pose_to_display";
    case Stage::Panel: return "panel";
    case Stage::Gpu: return "gpu";
    case Stage::Count: break;
    }
    return "?";
}

namespace {
const double kLogRatio = std::log(LogHistogram::kRatio);
const size_t kBinCount =
    static_cast<size_t>(std::ceil(std::log(LogHistogram::kMaxMs / LogHistogram::kMinMs) / kLogRatio)) + 1;
}  // namespace

LogHistogram::LogHistogram() : bins_(kBinCount, 0u) {}

void LogHistogram::add(double ms) {
    if (!std::isfinite(ms)) return;
    const double clamped = std::clamp(ms, kMinMs, kMaxMs);
    const auto bin = static_cast<size_t>(std::log(clamped / kMinMs) / kLogRatio);
    ++bins_[std::min(bin, bins_.size() - 1)];
    ++count_;
    sum_ += ms;
    max_ = std::max(max_, ms);
}

double LogHistogram::quantile(double q) const {
    if (count_ == 0) return 0.0;
    // The rank-th smallest sample (nearest rank), reported as the geometric middle of its bin.
    const auto rank = static_cast<size_t>(std::ceil(std::clamp(q, 0.0, 1.0) * double(count_)));
    size_t seen = 0;
    for (size_t b = 0; b < bins_.size(); ++b) {
        seen += bins_[b];
        if (seen >= std::max<size_t>(rank, 1))
            return std::min(max_, kMinMs * std::exp((double(b) + 0.5) * kLogRatio));
    }
    return max_;
}

void FrameStats::record(Stage stage, double milliseconds) { stages_[static_cast<size_t>(stage)].add(milliseconds); }

void FrameStats::skip(Stage stage, const char* reason) {
    Skips& s = skips_[static_cast<size_t>(stage)];
    ++s.count;
    if (s.reason == nullptr) s.reason = reason;
}

StageSummary FrameStats::summary(Stage stage) const {
    const LogHistogram& h = stages_[static_cast<size_t>(stage)];
    StageSummary out;
    out.samples = h.count();
    out.skipped = skipped(stage);
    out.skipReason = skipReason(stage);
    if (out.samples == 0) return out;
    out.medianMs = h.quantile(0.5);
    out.p99Ms = h.quantile(0.99);
    out.maxMs = h.max();
    out.meanMs = h.mean();
    return out;
}

std::string summaryJson(const FrameStats& stats, const std::string& experiment, const std::string& runtime,
                        const std::string& captureDir) {
    nlohmann::ordered_json j;
    j["experiment"] = experiment;
    j["runtime"] = runtime;
    j["frames_submitted"] = stats.framesSubmitted;
    j["frames_skipped"] = stats.framesSkipped;
    j["frames_waited"] = stats.framesWaited;
    j["ticks"] = stats.ticks;
    j["startup_to_first_frame_ms"] = stats.startupToFirstFrameMs;
    j["runtime_recoveries"] = stats.runtimeRecoveries;
    j["validation_errors"] = stats.validationErrors;
    j["exit_reason"] = stats.exitReason;
    if (!captureDir.empty()) j["capture_dir"] = captureDir;
    nlohmann::ordered_json stages = nlohmann::ordered_json::object();
    for (size_t i = 0; i < kStageCount; ++i) {
        const StageSummary s = stats.summary(static_cast<Stage>(i));
        nlohmann::ordered_json stage = {
            {"samples", s.samples}, {"median_ms", s.medianMs}, {"p99_ms", s.p99Ms}, {"max_ms", s.maxMs}, {"mean_ms", s.meanMs}};
        // A stage with no sample and a reason was not measured at all (e.g. pose_to_display on a
        // runtime whose XrTime cannot be related to the host clock): say so rather than show zeros.
        // A stage with neither (the panel without --window, gpu without a renderer) is not part
        // of this run: not measured either, rather than "measured" with no sample.
        stage["measured"] = s.samples > 0;
        if (s.skipped > 0) {
            stage["unmeasured_frames"] = s.skipped;
            stage["unmeasured_reason"] = s.skipReason ? s.skipReason : "";
        } else if (s.samples == 0) {
            stage["unmeasured_reason"] = "not part of this run";
        }
        stages[stageName(static_cast<Stage>(i))] = std::move(stage);
    }
    j["stages"] = std::move(stages);
    return j.dump(2) + "\n";
}

void printSummary(const FrameStats& stats, std::ostream& out) {
    const char* end = stats.exitReason.empty() ? "?" : stats.exitReason.c_str();
    if (stats.framesWaited == 0 && stats.ticks > 0)  // no OpenXR session: the loop ran on fixed ticks
        out << "ticks: " << stats.ticks << " (no OpenXR session, no frames submitted), ended by " << end << '\n';
    else
        out << "frames submitted: " << stats.framesSubmitted << " (skipped " << stats.framesSkipped << "), ended by "
            << end << '\n';
    if (stats.startupToFirstFrameMs >= 0.0)
        out << "startup to first frame: " << std::fixed << std::setprecision(1) << stats.startupToFirstFrameMs << " ms\n";
    bool any = false;
    for (size_t i = 0; i < kStageCount; ++i) {
        const StageSummary s = stats.summary(static_cast<Stage>(i));
        any |= s.samples > 0 || s.skipped > 0;
    }
    if (!any) return;
    out << "stage            median ms    p99 ms\n";
    for (size_t i = 0; i < kStageCount; ++i) {
        const StageSummary s = stats.summary(static_cast<Stage>(i));
        const char* reason = s.skipReason ? s.skipReason : "?";
        if (s.samples == 0 && s.skipped > 0) {
            out << "  " << std::left << std::setw(15) << stageName(static_cast<Stage>(i)) << std::right << "  not measured: " << reason
                << '\n';
            continue;
        }
        if (s.samples == 0) continue;
        out << "  " << std::left << std::setw(15) << stageName(static_cast<Stage>(i)) << std::right << std::fixed
            << std::setprecision(3) << std::setw(9) << s.medianMs << std::setw(10) << s.p99Ms;
        if (s.skipped > 0) out << "  (not measured in " << s.skipped << " frame(s): " << reason << ")";
        out << '\n';
    }
    out.unsetf(std::ios::floatfield);
}

}  // namespace posesynth::app
