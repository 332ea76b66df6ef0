// The per-frame path allocates nothing in steady state (docs/design.md §4): Graph::evaluate of a graph
// with every built-in converter type, counted by replacing the global allocation functions.
//
// The counting allocation functions live in tests/support/allocation_counter.cpp.

#include "test_helpers.hpp"
#include "../../support/allocation_counter.hpp"
#include "../../support/every_converter_graph.hpp"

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
    // Every built-in type of runtime/core is in this graph: the config tests check it against the
    // converter registry (BuiltinConverters.EveryCoreTypeIsInTheAllocationTestGraph).
    Graph graph = posesynth::test::everyConverterGraph();
    ASSERT_EQ(graph.converterCount(), 12u);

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
