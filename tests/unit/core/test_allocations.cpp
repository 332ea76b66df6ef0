// The per-frame path allocates nothing in steady state (docs/design.md §4): Graph::evaluate of a graph
// with every built-in converter type, counted by replacing the global allocation functions.
//
// The counting allocation functions live in tests/support/allocation_counter.cpp.

#include "test_helpers.hpp"
#include "../../support/allocation_counter.hpp"

#include "posesynth/core/graph.hpp"
#include "posesynth/core/mixer.hpp"
#include "posesynth/core/remappers.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <limits>
#include <memory>
#include <new>
#include <stdexcept>
#include <string>
#include <vector>

using namespace posesynth::core;
using namespace posesynth::test;

namespace {

// Keeps a pointer observable so the compiler cannot drop an allocation that is freed right away.
void* volatile gSink = nullptr;

KeyframeSource::Options motion(float phase) {
    KeyframeSource::Options o;
    o.loop = true;
    o.timeOffset = phase;
    o.keys = {{0.0,
               {0, 0, 0},
               kIdentityQuat,
               {0, 0, 0},
               {{"LeftUpperArm", axisAngle({0, 0, 1}, 0.3f)}, {"RightLowerArm", axisAngle({0, 1, 0}, 0.2f)}}},
              {1.0,
               {0.2f, 0, 0.1f},
               axisAngle({0, 1, 0}, 0.4f),
               {0, -0.1f, 0},
               {{"LeftUpperArm", axisAngle({0, 0, 1}, -0.5f)}, {"Head", axisAngle({1, 0, 0}, 0.3f)}}},
              {2.0, {0, 0, 0}, kIdentityQuat, {0, 0, 0}, {{"LeftUpperArm", axisAngle({0, 0, 1}, 0.3f)}}}};
    return o;
}

Graph everyConverterGraph() {
    std::vector<PoseDecl> poses;
    for (const char* name : {"userA", "userB", "userC", "fused", "mirrored", "delayedFrames", "delayedMs", "shifted",
                             "rotated", "smoothed"})
        poses.push_back({name, humanoidLayout()});
    poses.push_back({"arm", leftArmLayout()});

    std::vector<std::unique_ptr<Converter>> c;
    c.push_back(std::make_unique<KeyframeSource>("motionA", "userA", motion(0.0f)));
    c.push_back(std::make_unique<KeyframeSource>("motionB", "userB", motion(0.4f)));
    c.push_back(std::make_unique<KeyframeSource>("motionC", "userC", motion(1.1f)));
    auto mix = std::make_unique<PoseMixer>("mix", std::vector<std::string>{"userA", "userB", "userC"}, "fused");
    EXPECT_TRUE(mix->setInputWeight("userA", 0.6));
    EXPECT_TRUE(mix->setWeight("userB", "Left Arm", 0.3));
    c.push_back(std::move(mix));
    PoseMirror::Options mirror;
    mirror.mirrorAnchor = true;
    mirror.planePoint = {0, 0, 1};
    mirror.planeNormal = {0, 0, 1};
    c.push_back(std::make_unique<PoseMirror>("mirror", "fused", "mirrored", mirror));
    PoseDelayer::Options frames;
    frames.frames = 4;
    c.push_back(std::make_unique<PoseDelayer>("delayFrames", "mirrored", "delayedFrames", frames));
    PoseDelayer::Options ms;
    ms.mode = PoseDelayer::Mode::Milliseconds;
    ms.milliseconds = 45.0;
    c.push_back(std::make_unique<PoseDelayer>("delayMs", "fused", "delayedMs", ms));
    PoseOffset::Options offset;
    offset.position = {1, 0, 0};
    offset.rotationDegrees = {0, 90, 0};
    offset.pivot = {0, 0, 1};
    c.push_back(std::make_unique<PoseOffset>("offset", "delayedFrames", "shifted", offset));
    RotationTransform::Rule rule;
    rule.groups = {"Left Arm"};
    rule.a = axisAngle({0, 0, 1}, 0.5f);
    rule.b = axisAngle({1, 0, 0}, 0.1f);
    c.push_back(std::make_unique<RotationTransform>("rotate", "delayedMs", "rotated", std::vector{rule}));
    c.push_back(std::make_unique<PoseSmoother>("smooth", "rotated", "smoothed", PoseSmoother::Options{}));
    PoseCopy::Options copy;
    copy.groups = {"Left Arm", "Left Finger"};
    c.push_back(std::make_unique<PoseCopy>("copy", "smoothed", "arm", copy));
    PoseAttach::Options attach;
    attach.joint = "UpperChest";
    attach.position = {0, 0.1f, 0.1f};
    c.push_back(std::make_unique<PoseAttach>("attach", "shifted", "arm", attach));

    auto built = Graph::build(std::move(poses), std::move(c));
    if (auto* errors = std::get_if<std::vector<GraphError>>(&built)) {
        std::string all;
        for (const auto& e : *errors) all += e.message + "\n";
        throw std::runtime_error(all);
    }
    return std::move(std::get<Graph>(built));
}

}  // namespace

TEST(Allocations, CounterCountsAllocationsInsideTheRegion) {
    uint64_t counted = 0;
    {
        AllocationCounter counter;
        std::vector<int> v(100, 1);
        gSink = v.data();
        auto p = std::make_unique<double[]>(8);
        gSink = p.get();
        struct alignas(64) Wide {
            float x[16];
        };
        auto w = std::make_unique<Wide>();
        gSink = w.get();
        counted = counter.stop();
    }
    EXPECT_GE(counted, 3u);
    // Outside the region nothing is counted.
    const uint64_t before = allocationCount();
    std::vector<int> outside(10);
    gSink = outside.data();
    EXPECT_EQ(allocationCount(), before);
}

TEST(Allocations, GraphEvaluateAllocatesNothingInSteadyState) {
    Graph graph = everyConverterGraph();
    ASSERT_EQ(graph.converterCount(), 12u);
    // Every built-in type is in the graph.
    std::vector<std::string> types;
    for (size_t i = 0; i < graph.converterCount(); ++i) types.emplace_back(graph.converter(i).typeName());
    for (const char* t :
         {"keyframes", "mixer", "mirror", "delay", "offset", "copy", "rotation_transform", "smooth", "attach"})
        EXPECT_NE(std::find(types.begin(), types.end(), t), types.end()) << t;

    const double rate = 90.0;
    uint64_t frame = 0;
    for (; frame < 10; ++frame) graph.evaluate({static_cast<double>(frame) / rate, frame});  // warm up

    const size_t smoothed = graph.findPose("smoothed").value();
    const Quat before = graph.pose(smoothed).joints[humanoidLayout()->findJoint("LeftUpperArm").value()];
    uint64_t allocations = 0;
    {
        AllocationCounter counter;
        for (int i = 0; i < 300; ++i, ++frame) graph.evaluate({static_cast<double>(frame) / rate, frame});
        allocations = counter.stop();
    }
    EXPECT_EQ(allocations, 0u);
    EXPECT_EQ(graph.stats().frames, frame);
    // The graph did real work in the region (the motion moved the smoothed arm).
    const Quat after = graph.pose(smoothed).joints[humanoidLayout()->findJoint("LeftUpperArm").value()];
    EXPECT_GT(rotationDistance(before, after), 1e-3f);
    const Pose& arm = graph.pose(graph.findPose("arm").value());
    EXPECT_GT(glm::length(arm.anchorPosition), 0.5f);  // attached to the shifted body's chest

    // Disabled converters and run-time parameter values set outside the region: still nothing.
    graph.findConverter("mirror")->setEnabled(false);
    graph.findConverter("mix")->setEnabled(false);
    ASSERT_TRUE(graph.findConverter("delayMs")->setParameter("ms", 80.0));
    ASSERT_TRUE(graph.findConverter("delayFrames")->setParameter("frames", 9));
    {
        AllocationCounter counter;
        for (int i = 0; i < 50; ++i, ++frame) graph.evaluate({static_cast<double>(frame) / rate, frame});
        // Enabling again resets the converter's state (delay history, filter) on its next run.
        graph.findConverter("mirror")->setEnabled(true);
        graph.findConverter("mix")->setEnabled(true);
        graph.findConverter("delayMs")->setEnabled(false);
        graph.findConverter("smooth")->setEnabled(false);
        for (int i = 0; i < 5; ++i, ++frame) graph.evaluate({static_cast<double>(frame) / rate, frame});
        graph.findConverter("delayMs")->setEnabled(true);
        graph.findConverter("smooth")->setEnabled(true);
        for (int i = 0; i < 50; ++i, ++frame) graph.evaluate({static_cast<double>(frame) / rate, frame});
        allocations = counter.stop();
    }
    EXPECT_EQ(allocations, 0u);
    EXPECT_EQ(graph.stats().frames, frame);
}

TEST(Allocations, SetPoseAndSanitisingAllocateNothing) {
    std::vector<PoseDecl> poses{{"in", humanoidLayout()}, {"out", humanoidLayout()}};
    std::vector<std::unique_ptr<Converter>> c;
    c.push_back(std::make_unique<PoseMirror>("m", "in", "out", PoseMirror::Options{}));
    auto built = Graph::build(std::move(poses), std::move(c));
    ASSERT_TRUE(std::holds_alternative<Graph>(built));
    Graph& graph = std::get<Graph>(built);
    std::mt19937 rng(300);
    Pose value = randomPose(humanoidLayout(), rng);
    value.joints[3] = Quat{std::numeric_limits<float>::quiet_NaN(), 0, 0, 0};
    graph.evaluate({0.0, 0});
    uint64_t allocations = 0;
    {
        AllocationCounter counter;
        for (int i = 0; i < 20; ++i) {
            (void)graph.setPose(0, value);
            graph.evaluate({i / 90.0, static_cast<uint64_t>(i + 1)});
        }
        allocations = counter.stop();
    }
    EXPECT_EQ(allocations, 0u);
    EXPECT_EQ(graph.stats().sanitizedValues, 20u);
}
