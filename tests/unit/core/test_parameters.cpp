// The parameter path: batches checked whole at submit, applied at frame boundaries (optionally at
// a given frame), and every applied change reported with its frame.

#include "posesynth/core/graph.hpp"
#include "posesynth/core/mixer.hpp"
#include "posesynth/core/parameters.hpp"

#include <gtest/gtest.h>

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
    EXPECT_FALSE(path.submit({{ParameterChange::Kind::Parameter, "mix", "weight/a/Spine",
                               std::numeric_limits<double>::quiet_NaN()}}));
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

}  // namespace
