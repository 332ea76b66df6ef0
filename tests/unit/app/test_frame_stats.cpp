// The run summary's statistics: quantiles from the log histogram, long runs, the JSON.
#include "posesynth/app/frame_stats.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <sstream>

using namespace posesynth::app;

TEST(FrameStats, MedianAndP99OfKnownSamples) {
    FrameStats stats;
    for (int i = 1; i <= 100; ++i) stats.record(Stage::Graph, i * 0.01);  // 0.01 .. 1.00 ms
    const StageSummary s = stats.summary(Stage::Graph);
    EXPECT_EQ(s.samples, 100u);
    EXPECT_NEAR(s.medianMs, 0.50, 0.50 * 0.01);  // bins are 1 % wide
    EXPECT_NEAR(s.p99Ms, 0.99, 0.99 * 0.01);
    EXPECT_NEAR(s.maxMs, 1.00, 1e-6);
    EXPECT_NEAR(s.meanMs, 0.505, 1e-4);
    EXPECT_EQ(stats.summary(Stage::GpuWait).samples, 0u);
}

TEST(FrameStats, NonFiniteSamplesAreIgnored) {
    FrameStats stats;
    stats.record(Stage::Xr, std::nan(""));
    stats.record(Stage::Xr, 2.0);
    EXPECT_EQ(stats.summary(Stage::Xr).samples, 1u);
}

TEST(FrameStats, LongRunsKeepEverySpike) {
    FrameStats stats;
    // A million frames, every 50th slow (2 %): the p99 must be a slow frame, the median a fast one.
    for (int i = 0; i < 1000000; ++i) stats.record(Stage::Frame, (i % 50) == 49 ? 5.0 : 1.0);
    const StageSummary s = stats.summary(Stage::Frame);
    EXPECT_EQ(s.samples, 1000000u);
    EXPECT_NEAR(s.medianMs, 1.0, 0.01);
    EXPECT_NEAR(s.p99Ms, 5.0, 0.05);
    EXPECT_DOUBLE_EQ(s.maxMs, 5.0);
    EXPECT_NEAR(s.meanMs, 1.08, 1e-6);
}

TEST(FrameStats, JsonCarriesCountsAndEveryStage) {
    FrameStats stats;
    stats.framesSubmitted = 42;
    stats.startupToFirstFrameMs = 350.5;
    stats.exitReason = "frames";
    stats.record(Stage::RenderCpu, 3.0);
    const auto j = nlohmann::json::parse(summaryJson(stats, "exp.toml", "sim", "out/frames"));
    EXPECT_EQ(j["frames_submitted"], 42);
    EXPECT_DOUBLE_EQ(j["startup_to_first_frame_ms"].get<double>(), 350.5);
    EXPECT_EQ(j["exit_reason"], "frames");
    EXPECT_EQ(j["capture_dir"], "out/frames");
    ASSERT_TRUE(j["stages"].contains("pose_to_display"));
    EXPECT_NEAR(j["stages"]["render_cpu"]["median_ms"].get<double>(), 3.0, 0.03);
    EXPECT_EQ(j["stages"]["graph"]["samples"], 0);
    std::ostringstream text;
    printSummary(stats, text);
    EXPECT_NE(text.str().find("frames submitted: 42"), std::string::npos);
    EXPECT_NE(text.str().find("render_cpu"), std::string::npos);
}

TEST(FrameStats, AStageThatCouldNotBeMeasuredSaysWhyInJsonAndTable) {
    FrameStats stats;
    stats.record(Stage::Frame, 8.0);
    for (int i = 0; i < 5; ++i) stats.skip(Stage::PoseToDisplay, "the runtime does not offer XR_KHR_convert_timespec_time");
    stats.skip(Stage::PoseToDisplay, "a later reason is not kept");
    const auto j = nlohmann::json::parse(summaryJson(stats, "exp.toml", "Monado", ""));
    const auto& p2d = j["stages"]["pose_to_display"];
    EXPECT_EQ(p2d["samples"], 0);
    EXPECT_EQ(p2d["measured"], false);
    EXPECT_EQ(p2d["unmeasured_frames"], 6);
    EXPECT_EQ(p2d["unmeasured_reason"], "the runtime does not offer XR_KHR_convert_timespec_time");
    EXPECT_EQ(j["stages"]["frame"]["measured"], true);
    EXPECT_FALSE(j["stages"]["frame"].contains("unmeasured_reason"));
    std::ostringstream text;
    printSummary(stats, text);
    EXPECT_NE(text.str().find("pose_to_display  not measured: the runtime does not offer XR_KHR_convert_timespec_time"),
              std::string::npos)
        << text.str();
}

TEST(FrameStats, AStageWithNoSampleAndNoReasonIsNotMeasuredNotPartOfTheRun) {
    FrameStats stats;
    stats.record(Stage::Frame, 8.0);
    const auto j = nlohmann::json::parse(summaryJson(stats, "exp.toml", "sim", ""));
    EXPECT_EQ(j["stages"]["panel"]["samples"], 0);
    EXPECT_EQ(j["stages"]["panel"]["measured"], false);
    EXPECT_EQ(j["stages"]["panel"]["unmeasured_reason"], "not part of this run");
    EXPECT_EQ(j["stages"]["frame"]["measured"], true);
}

TEST(FrameStats, ATickedSessionCountsTicksNotSubmittedFrames) {
    FrameStats stats;
    stats.ticks = 5402;
    stats.exitReason = "interrupted";
    const auto j = nlohmann::json::parse(summaryJson(stats, "exp.toml", "none", ""));
    EXPECT_EQ(j["ticks"], 5402);
    EXPECT_EQ(j["frames_submitted"], 0);
    std::ostringstream text;
    printSummary(stats, text);
    EXPECT_NE(text.str().find("ticks: 5402 (no OpenXR session, no frames submitted), ended by interrupted"),
              std::string::npos)
        << text.str();
    EXPECT_EQ(text.str().find("frames submitted: 0"), std::string::npos) << text.str();
}

TEST(FrameStats, PartlyMeasuredStageKeepsItsNumbersAndCountsTheRest) {
    FrameStats stats;
    stats.record(Stage::PoseToDisplay, 11.0);
    stats.skip(Stage::PoseToDisplay, "display time already passed");
    const auto j = nlohmann::json::parse(summaryJson(stats, "exp.toml", "sim", ""));
    const auto& p2d = j["stages"]["pose_to_display"];
    EXPECT_EQ(p2d["measured"], true);
    EXPECT_EQ(p2d["samples"], 1);
    EXPECT_EQ(p2d["unmeasured_frames"], 1);
    std::ostringstream text;
    printSummary(stats, text);
    EXPECT_NE(text.str().find("(not measured in 1 frame(s): display time already passed)"), std::string::npos) << text.str();
}
