// The parameter path: batches checked whole at submit, applied at frame boundaries (optionally at
// a given frame), and every applied change reported with its frame; the applied log is a ring and
// the changes waiting for their frame are capped and sorted.

#include "../../support/allocation_counter.hpp"

#include "posesynth/core/graph.hpp"
#include "posesynth/core/mixer.hpp"
#include "posesynth/core/parameters.hpp"
#include "posesynth/core/remappers.hpp"

#include <gtest/gtest.h>

#include <charconv>
#include <cmath>
#include <limits>
#include <memory>

using namespace posesynth::core;

namespace {

Graph mixGraph() {
    std::vector<PoseDecl> poses{{"a", humanoidLayout()}, {"b", humanoidLayout()}, {"fused", humanoidLayout()}};
    std::vector<std::unique_ptr<Converter>> converters;
    converters.push_back(std::make_unique<PoseMixer>("mix", std::vector<std::string>{"a", "b"}, "fused"));
    auto built = Graph::build(std::move(poses), std::move(converters));
    return std::move(std::get<Graph>(built));
}

TEST(ParameterPath, BadChangeRejectsTheWholeBatch) {
    Graph g = mixGraph();
    ParameterPath path(g);
    const auto before = g.converter(0).parameter("weight/a/Spine");
    auto s = path.submit({{ParameterChange::Kind::Parameter, "mix", "weight/a/Spine", 0.25},
                          {ParameterChange::Kind::Parameter, "mix", "weight/a/Spine", 2.0}});
    EXPECT_FALSE(s);
    EXPECT_NE(s.message().find("outside"), std::string::npos) << s.message();
    EXPECT_EQ(path.pending(), 0u);
    path.applyDue(0);
    EXPECT_EQ(g.converter(0).parameter("weight/a/Spine"), before);

    EXPECT_FALSE(path.submit({{ParameterChange::Kind::Parameter, "nope", "x", 0.0}}));
    auto unknown = path.submit({{ParameterChange::Kind::Parameter, "mix", "weight/c/Spine", 0.5}});
    EXPECT_NE(unknown.message().find("has no parameter 'weight/c/Spine'"), std::string::npos) << unknown.message();
    EXPECT_FALSE(path.submit(
        {{ParameterChange::Kind::Parameter, "mix", "weight/a/Spine", std::numeric_limits<double>::quiet_NaN()}}));
    EXPECT_FALSE(path.submit({}));
}

TEST(ParameterPath, AppliesAtTheRequestedFrameBoundaryAndReportsIt) {
    Graph g = mixGraph();
    ParameterPath path(g);
    std::vector<AppliedChange> seen;
    path.addListener([&](const AppliedChange& c) { seen.push_back(c); });
    ASSERT_TRUE(path.submit({{ParameterChange::Kind::Parameter, "mix", "weight/a/Spine", 0.25},
                             {ParameterChange::Kind::Enable, "mix", "", 0.0}},
                            5, "api"));
    path.applyDue(4);
    EXPECT_TRUE(g.converter(0).enabled());
    EXPECT_TRUE(seen.empty());
    path.applyDue(5);
    EXPECT_FALSE(g.converter(0).enabled());
    EXPECT_DOUBLE_EQ(*g.converter(0).parameter("weight/a/Spine"), 0.25);
    ASSERT_EQ(seen.size(), 2u);
    EXPECT_EQ(seen[0].frame, 5u);
    EXPECT_EQ(seen[0].origin, "api");
    EXPECT_EQ(seen[1].change.kind, ParameterChange::Kind::Enable);
    EXPECT_EQ(path.applied().size(), 2u);

    // A batch for a frame already past applies at the next boundary.
    ASSERT_TRUE(path.submit({{ParameterChange::Kind::Enable, "mix", "", 1.0}}, 2));
    path.applyDue(6);
    EXPECT_TRUE(g.converter(0).enabled());
    EXPECT_EQ(path.applied().back().frame, 6u);
}

ParameterChange spine(double value) {
    return {ParameterChange::Kind::Parameter, "mix", "weight/a/Spine", value};
}

TEST(ParameterPath, ScheduledChangesAreCappedWithAClearError) {
    Graph g = mixGraph();
    ParameterPath path(g, {.appliedLog = 8, .scheduledChanges = 3});
    ASSERT_TRUE(path.submit({spine(0.1), spine(0.2)}, 10));
    EXPECT_EQ(path.scheduled(), 2u);
    const Status full = path.submit({spine(0.3), spine(0.4)}, 11);
    ASSERT_FALSE(full);
    EXPECT_NE(full.message().find("too many changes waiting for their frame"), std::string::npos) << full.message();
    EXPECT_NE(full.message().find("limit is 3"), std::string::npos) << full.message();
    EXPECT_EQ(path.pending(), 1u) << "a refused batch queues nothing";
    EXPECT_TRUE(path.submit({spine(0.5)}, 11));
    EXPECT_FALSE(path.submit({spine(0.6)}, 12));
    // Changes for the next boundary are not scheduled ones: they always fit.
    EXPECT_TRUE(path.submit({spine(0.7), spine(0.8), spine(0.9), spine(1.0)}));
    path.applyDue(10);
    EXPECT_EQ(path.scheduled(), 1u);
    EXPECT_TRUE(path.submit({spine(0.3), spine(0.4)}, 12)) << "room again once changes applied";
    path.raiseScheduledLimit(10);
    EXPECT_EQ(path.scheduledLimit(), 13u);
    EXPECT_TRUE(path.submit(std::vector<ParameterChange>(10, spine(0.5)), 20));
}

TEST(ParameterPath, ScheduledBatchesApplyAtTheirFrameInSubmissionOrder) {
    Graph g = mixGraph();
    ParameterPath path(g);
    std::vector<std::pair<uint64_t, double>> seen;
    path.addListener([&](const AppliedChange& c) { seen.emplace_back(c.frame, c.change.value); });
    ASSERT_TRUE(path.submit({spine(0.1)}, 7));
    ASSERT_TRUE(path.submit({spine(0.2)}, 5));
    ASSERT_TRUE(path.submit({spine(0.3), spine(0.35)}, 7));
    ASSERT_TRUE(path.submit({spine(0.4)}, 5));
    ASSERT_TRUE(path.submit({spine(0.5)}, 9));
    path.applyDue(4);
    EXPECT_TRUE(seen.empty());
    path.applyDue(5);
    ASSERT_EQ(seen.size(), 2u);
    EXPECT_EQ(seen[0], std::make_pair(uint64_t(5), 0.2));
    EXPECT_EQ(seen[1], std::make_pair(uint64_t(5), 0.4));
    path.applyDue(6);
    EXPECT_EQ(seen.size(), 2u);
    path.applyDue(7);
    ASSERT_EQ(seen.size(), 5u);
    EXPECT_EQ(seen[2].second, 0.1);
    EXPECT_EQ(seen[3].second, 0.3);
    EXPECT_EQ(seen[4].second, 0.35);
    EXPECT_FLOAT_EQ(float(*g.converter(0).parameter("weight/a/Spine")), 0.35f);
    EXPECT_EQ(path.pending(), 1u);

    // Batches that come due in one call (frames skipped, an undated one beside them) apply in the
    // order they were submitted.
    ASSERT_TRUE(path.submit({spine(0.6)}));
    path.applyDue(12);
    ASSERT_EQ(seen.size(), 7u);
    EXPECT_EQ(seen[5], std::make_pair(uint64_t(12), 0.5));
    EXPECT_EQ(seen[6], std::make_pair(uint64_t(12), 0.6));
    EXPECT_EQ(path.pending(), 0u);
    EXPECT_EQ(path.scheduled(), 0u);
}

TEST(ParameterPath, AppliedLogKeepsTheNewestChanges) {
    Graph g = mixGraph();
    ParameterPath path(g, {.appliedLog = 4});
    size_t heard = 0;
    path.addListener([&](const AppliedChange&) { ++heard; });
    for (uint64_t f = 0; f < 10; ++f) {
        ASSERT_TRUE(path.submit({spine(double(f) / 10.0)}, std::nullopt, "api"));
        path.applyDue(f);
    }
    EXPECT_EQ(heard, 10u) << "the listeners hear every change";
    const AppliedLog& log = path.applied();
    EXPECT_EQ(log.capacity(), 4u);
    ASSERT_EQ(log.size(), 4u);
    EXPECT_EQ(log.total(), 10u);
    for (size_t i = 0; i < log.size(); ++i) {
        EXPECT_EQ(log[i].frame, 6u + i);
        EXPECT_DOUBLE_EQ(log[i].change.value, double(6 + i) / 10.0);
        EXPECT_EQ(log[i].origin, "api");
    }
    EXPECT_EQ(log.back().frame, 9u);
}

TEST(ParameterPath, ApplyDueLeavesFutureBatchesAloneAndAllocatesNothing) {
    Graph g = mixGraph();
    ParameterPath path(g);
    size_t heard = 0;
    path.addListener([&](const AppliedChange&) { ++heard; });
    constexpr uint64_t kBatches = 5000;
    for (uint64_t i = 0; i < kBatches; ++i) ASSERT_TRUE(path.submit({spine(0.5)}, 1'000'000 + (i * 7919) % 1000));
    // Frames with nothing due: not one allocation, nothing applied, every batch still waiting.
    posesynth::test::AllocationCounter counter;
    for (uint64_t f = 0; f < 2000; ++f) path.applyDue(f);
    EXPECT_EQ(counter.stop(), 0u);
    EXPECT_EQ(heard, 0u);
    EXPECT_EQ(path.pending(), kBatches);
    EXPECT_EQ(path.scheduled(), kBatches);
    path.applyDue(1'000'000 + 999);
    EXPECT_EQ(heard, kBatches);
    EXPECT_EQ(path.pending(), 0u);
}

std::string shortest(double v) {
    char text[32];
    return std::string(text, std::to_chars(text, text + sizeof text, v).ptr);
}

TEST(ValueAsSet, AFloatIsItsShortestTextReadAsADouble) {
    EXPECT_EQ(valueAsSet(double(0.89f), ValueType::Float), 0.89);
    EXPECT_EQ(valueAsSet(0.7, ValueType::Float), 0.7);
    EXPECT_EQ(valueAsSet(double(0.7f), ValueType::Float), 0.7);
    EXPECT_EQ(valueAsSet(0.123456789012, ValueType::Float), 0.12345679) << "what the float really holds";
    EXPECT_EQ(valueAsSet(double(0.7f), ValueType::Double), double(0.7f)) << "a double keeps every digit";
    EXPECT_EQ(valueAsSet(1e300, ValueType::Float), 1e300) << "beyond a float: left as it is";
    // Setting the result sets the same float as setting the value did.
    uint32_t state = 12345;
    for (int i = 0; i < 100000; ++i) {
        state = state * 1664525u + 1013904223u;
        const double v = double(state) / 4294967296.0 * std::pow(10.0, double(int(state % 13) - 6));
        EXPECT_EQ(float(valueAsSet(v, ValueType::Float)), float(v)) << shortest(v);
    }
}

TEST(ParameterPath, ValuesAreTakenAsTheParametersTypeHoldsThem) {
    Graph g = mixGraph();
    ParameterPath path(g);
    std::vector<double> seen;
    path.addListener([&](const AppliedChange& c) { seen.push_back(c.change.value); });
    // The panel's slider holds 0.89f; the API sends 0.7.
    ASSERT_TRUE(path.submit({spine(double(0.89f)), spine(0.7)}));
    path.applyDue(0);
    ASSERT_EQ(seen.size(), 2u);
    EXPECT_EQ(shortest(seen[0]), "0.89");
    EXPECT_EQ(shortest(seen[1]), "0.7");
    const Converter& mix = g.converter(0);
    EXPECT_EQ(shortest(*mix.parameter("weight/a/Spine")), "0.699999988079071") << "the float the mixer holds";
    for (const ParameterInfo& p : mix.parameters())
        if (p.name == "weight/a/Spine") {
            EXPECT_EQ(shortest(*mix.parameterAsSet(p)), "0.7");
        }
}

TEST(TypedParameters, MixerDeclaresEachWeightAsACellOfItsGrid) {
    Graph g = mixGraph();
    const auto params = g.converter(0).parameters();
    ASSERT_EQ(params.size(), 2 * humanoidLayout()->groupCount());
    size_t i = 0;
    for (const char* input : {"a", "b"})
        for (const JointGroup& group : humanoidLayout()->groups()) {
            const ParameterInfo& p = params[i++];
            ASSERT_TRUE(p.weight) << p.name;
            EXPECT_EQ(p.weight->input, input);
            EXPECT_EQ(p.weight->group, group.label);
            EXPECT_TRUE(p.weight->contributes);
            EXPECT_EQ(p.type, ValueType::Float);
            // The name the grid's cell is set and read by.
            EXPECT_TRUE(g.converter(0).parameter(p.name)) << p.name;
        }
}

TEST(TypedParameters, ConvertersAreAddressedByTheirDeclaredIds) {
    PoseSmoother smooth("s", "in", "out", {});
    ASSERT_TRUE(smooth.setParameter(PoseSmoother::kBeta, 0.25));
    EXPECT_EQ(smooth.parameter(PoseSmoother::kBeta), std::optional<double>(0.25));
    EXPECT_EQ(smooth.parameter("beta"), std::optional<double>(0.25)) << "the id's name is the parameter's text";
    PoseOffset offset("o", "in", "out", {});
    ASSERT_TRUE(offset.setParameter(kPlacementRotation[1], 90.0));
    EXPECT_EQ(offset.parameter(kPlacementRotation[1]), std::optional<double>(90.0));
    EXPECT_EQ(offset.parameter(kPlacementPosition[1]), std::optional<double>(0.0));
    std::vector<std::string> declared;
    for (const ParameterInfo& p : offset.parameters()) {
        declared.push_back(p.name);
        EXPECT_EQ(p.type, ValueType::Float) << p.name;
    }
    EXPECT_EQ(declared, (std::vector<std::string>{"position.x", "position.y", "position.z", "rotation.x", "rotation.y",
                                                  "rotation.z"}));
}

}  // namespace
