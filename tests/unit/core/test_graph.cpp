// The converter graph: build-time checks, evaluation order, run-time control, sanitising.

#include "test_helpers.hpp"

#include "posesynth/core/graph.hpp"
#include "posesynth/core/mixer.hpp"
#include "posesynth/core/remappers.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <limits>
#include <memory>
#include <stdexcept>
#include <vector>

using namespace posesynth::core;
using namespace posesynth::test;

namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// A source that writes a settable value, and can be told to produce NaN (a buggy converter).
class ValueSource final : public Converter {
public:
    ValueSource(std::string name, std::string output) : Converter(std::move(name), {}, std::move(output)) {}
    std::string_view typeName() const override { return "test_value"; }
    Pose value;
    int nanJoint = -1;       // >= 0: this joint becomes NaN
    bool nanAnchor = false;  // the anchor position becomes NaN
    int runs = 0;

protected:
    InputCount inputCount() const override { return {0, 0}; }
    Status doBind(const BindContext& context, WriteMask& writes) override {
        value = Pose::rest(context.outputLayout);
        writes.writeAll();
        return Status::ok();
    }
    void doRun(const EvalContext&, std::span<const Pose* const>, Pose& output) override {
        ++runs;
        output.anchorPosition = value.anchorPosition;
        output.anchorRotation = value.anchorRotation;
        output.pelvisOffset = value.pelvisOffset;
        std::copy(value.joints.begin(), value.joints.end(), output.joints.begin());
        if (nanJoint >= 0) output.joints[static_cast<size_t>(nanJoint)] = Quat{kNaN, 0, 0, 0};
        if (nanAnchor) output.anchorPosition.x = kNaN;
    }
};

using Converters = std::vector<std::unique_ptr<Converter>>;

template <class... C>
Converters converters(std::unique_ptr<C>... c) {
    Converters out;
    (out.push_back(std::move(c)), ...);
    return out;
}

std::unique_ptr<PoseMirror> mirror(const char* name, const char* in, const char* out) {
    return std::make_unique<PoseMirror>(name, in, out, PoseMirror::Options{});
}

std::unique_ptr<PoseOffset> offset(const char* name, const char* in, const char* out) {
    return std::make_unique<PoseOffset>(name, in, out, PoseOffset::Options{});
}

std::unique_ptr<PoseCopy> copyGroups(const char* name, const char* in, const char* out,
                                     std::vector<std::string> groups) {
    PoseCopy::Options o;
    o.groups = std::move(groups);
    return std::make_unique<PoseCopy>(name, in, out, o);
}

std::vector<PoseDecl> humanoidPoses(std::initializer_list<const char*> names) {
    std::vector<PoseDecl> out;
    for (const char* n : names) out.push_back({n, humanoidLayout()});
    return out;
}

std::vector<GraphError> buildErrors(std::vector<PoseDecl> poses, Converters convs) {
    auto built = Graph::build(std::move(poses), std::move(convs));
    if (std::holds_alternative<Graph>(built)) return {};
    return std::get<std::vector<GraphError>>(built);
}

Graph buildOk(std::vector<PoseDecl> poses, Converters convs) {
    auto built = Graph::build(std::move(poses), std::move(convs));
    if (auto* errors = std::get_if<std::vector<GraphError>>(&built)) {
        std::string all;
        for (const auto& e : *errors) all += e.message + "\n";
        throw std::runtime_error("graph build failed:\n" + all);  // gtest reports it as a failure
    }
    return std::move(std::get<Graph>(built));
}

std::string describe(const std::vector<GraphError>& errors) {
    std::string s;
    for (const auto& e : errors) s += e.message + "\n";
    return s;
}

bool mentions(const GraphError& e, const std::string& converter) {
    return std::find(e.converters.begin(), e.converters.end(), converter) != e.converters.end();
}

size_t poseIndex(const Graph& g, const char* name) {
    return g.findPose(name).value();
}

bool allFinite(const Pose& p) {
    for (const Quat& q : p.joints)
        if (!isFinite(q)) return false;
    return isFinite(p.anchorPosition) && isFinite(p.anchorRotation) && isFinite(p.pelvisOffset);
}

std::vector<std::string> orderNames(const Graph& g) {
    std::vector<std::string> names;
    for (size_t c : g.order()) names.push_back(g.converter(c).name());
    return names;
}

size_t positionOf(const std::vector<std::string>& names, const std::string& name) {
    return static_cast<size_t>(std::find(names.begin(), names.end(), name) - names.begin());
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Build errors

TEST(GraphBuild, CycleIsAnErrorNamingTheConverters) {
    const auto errors =
        buildErrors(humanoidPoses({"A", "B"}), converters(offset("there", "A", "B"), offset("back", "B", "A")));
    ASSERT_EQ(errors.size(), 1u) << describe(errors);
    EXPECT_TRUE(contains(errors[0].message, "cycle")) << errors[0].message;
    EXPECT_TRUE(contains(errors[0].message, "there") && contains(errors[0].message, "back")) << errors[0].message;
    EXPECT_TRUE(mentions(errors[0], "there") && mentions(errors[0], "back"));
}

TEST(GraphBuild, LongerCycleBehindAValidPrefix) {
    // src -> A; mix(A, C) -> B; mirror B -> C closes the loop B -> C -> B. "src" is not in it.
    auto src = std::make_unique<ValueSource>("src", "A");
    auto mix = std::make_unique<PoseMixer>("mix", std::vector<std::string>{"A", "C"}, "B");
    const auto errors = buildErrors(humanoidPoses({"A", "B", "C"}),
                                    converters(std::move(src), std::move(mix), mirror("flip", "B", "C")));
    ASSERT_EQ(errors.size(), 1u) << describe(errors);
    EXPECT_TRUE(mentions(errors[0], "mix") && mentions(errors[0], "flip"));
    EXPECT_FALSE(mentions(errors[0], "src"));
    EXPECT_FALSE(contains(errors[0].message, "src")) << errors[0].message;
}

TEST(GraphBuild, SelfLoopIsACycle) {
    const auto errors = buildErrors(humanoidPoses({"A"}), converters(offset("loop", "A", "A")));
    ASSERT_EQ(errors.size(), 1u) << describe(errors);
    EXPECT_TRUE(contains(errors[0].message, "loop"));
    EXPECT_TRUE(mentions(errors[0], "loop"));
}

TEST(GraphBuild, MissingPosesAreErrors) {
    auto errors = buildErrors(humanoidPoses({"B"}), converters(mirror("m", "ghost", "B")));
    ASSERT_EQ(errors.size(), 1u) << describe(errors);
    EXPECT_TRUE(contains(errors[0].message, "ghost") && contains(errors[0].message, "m"));
    EXPECT_NE(std::find(errors[0].poses.begin(), errors[0].poses.end(), "ghost"), errors[0].poses.end());

    errors = buildErrors(humanoidPoses({"A"}), converters(mirror("m", "A", "nowhere")));
    ASSERT_EQ(errors.size(), 1u) << describe(errors);
    EXPECT_TRUE(contains(errors[0].message, "nowhere"));
}

TEST(GraphBuild, TwoWritersOfTheSameGroupAreRejected) {
    const auto errors = buildErrors(
        humanoidPoses({"X", "Y", "P"}),
        converters(copyGroups("fromX", "X", "P", {"Left Arm"}), copyGroups("fromY", "Y", "P", {"Spine", "Left Arm"})));
    ASSERT_EQ(errors.size(), 1u) << describe(errors);
    EXPECT_TRUE(contains(errors[0].message, "fromX") && contains(errors[0].message, "fromY"));
    EXPECT_TRUE(contains(errors[0].message, "Left Arm")) << errors[0].message;
    EXPECT_TRUE(contains(errors[0].message, "P"));
    EXPECT_TRUE(mentions(errors[0], "fromX") && mentions(errors[0], "fromY"));

    // Two converters that write everything.
    const auto both =
        buildErrors(humanoidPoses({"X", "P"}), converters(mirror("m1", "X", "P"), mirror("m2", "X", "P")));
    EXPECT_EQ(both.size(), 1u) << describe(both);
}

TEST(GraphBuild, DisjointGroupsOfOnePoseAreAllowed) {
    Graph g = buildOk(humanoidPoses({"X", "Y", "P"}),
                      converters(copyGroups("left", "X", "P", {"Left Arm", "Left Finger"}),
                                 copyGroups("right", "Y", "P", {"Right Arm", "Right Finger"})));
    std::mt19937 rng(200);
    const Pose x = randomPose(humanoidLayout(), rng), y = randomPose(humanoidLayout(), rng);
    ASSERT_TRUE(g.setPose(poseIndex(g, "X"), x));
    ASSERT_TRUE(g.setPose(poseIndex(g, "Y"), y));
    g.evaluate({0.0, 0});
    const Pose& p = g.pose(poseIndex(g, "P"));
    const PoseLayout& h = *humanoidLayout();
    for (size_t j = 0; j < h.jointCount(); ++j) {
        const std::string& label = h.groups()[h.groupOf(j)].label;
        if (label.rfind("Left", 0) == 0 && label != "Left Leg") {
            EXPECT_TRUE(sameRotation(p.joints[j], x.joints[j], 1e-6f));
        } else if (label.rfind("Right", 0) == 0 && label != "Right Leg") {
            EXPECT_TRUE(sameRotation(p.joints[j], y.joints[j], 1e-6f));
        } else {
            EXPECT_TRUE(sameRotation(p.joints[j], kIdentityQuat, 1e-6f));
        }
    }
}

TEST(GraphBuild, LayoutMismatchForMirror) {
    std::vector<PoseDecl> poses{{"body", humanoidLayout()}, {"arm", leftArmLayout()}};
    const auto errors = buildErrors(std::move(poses), converters(mirror("flip", "body", "arm")));
    ASSERT_EQ(errors.size(), 1u) << describe(errors);
    EXPECT_TRUE(contains(errors[0].message, "flip"));
    EXPECT_TRUE(contains(errors[0].message, "humanoid") && contains(errors[0].message, "left_arm"));
    EXPECT_TRUE(mentions(errors[0], "flip"));
}

TEST(GraphBuild, OtherDeclarationErrorsAreAllReported) {
    std::vector<PoseDecl> poses{
        {"A", humanoidLayout()}, {"A", humanoidLayout()}, {"bad/name", humanoidLayout()}, {"nolayout", nullptr}};
    const auto errors = buildErrors(std::move(poses), converters(offset("same", "A", "A2"), offset("same", "A", "A3")));
    const std::string all = describe(errors);
    EXPECT_TRUE(contains(all, "declared twice")) << all;
    EXPECT_TRUE(contains(all, "bad/name")) << all;
    EXPECT_TRUE(contains(all, "nolayout")) << all;
    EXPECT_TRUE(contains(all, "used twice")) << all;
    EXPECT_TRUE(contains(all, "A2") && contains(all, "A3")) << all;
}

// ---------------------------------------------------------------------------------------------
// Order

TEST(GraphOrder, DownstreamDeclaredFirstStillRunsLast) {
    auto mix = std::make_unique<PoseMixer>("mix", std::vector<std::string>{"A", "B"}, "fused");
    Graph g =
        buildOk(humanoidPoses({"A", "B", "fused", "mirrored"}),
                converters(mirror("flip", "fused", "mirrored"), std::move(mix),
                           std::make_unique<ValueSource>("srcA", "A"), std::make_unique<ValueSource>("srcB", "B")));
    // Ties keep declaration order.
    EXPECT_EQ(orderNames(g), (std::vector<std::string>{"srcA", "srcB", "mix", "flip"}));
    // The first evaluation already sees this frame's values all the way down.
    auto* srcA = dynamic_cast<ValueSource*>(g.findConverter("srcA"));
    auto* srcB = dynamic_cast<ValueSource*>(g.findConverter("srcB"));
    ASSERT_TRUE(srcA && srcB);
    const Quat q = axisAngle({0, 0, 1}, 0.6f);
    const size_t leftUpper = humanoidLayout()->findJoint("LeftUpperArm").value();
    srcA->value.joints[leftUpper] = q;
    srcB->value.joints[leftUpper] = q;
    g.evaluate({0.0, 0});
    const size_t rightUpper = humanoidLayout()->findJoint("RightUpperArm").value();
    EXPECT_TRUE(sameRotation(g.pose(poseIndex(g, "mirrored")).joints[rightUpper], Quat{q.w, q.x, -q.y, -q.z}));
}

TEST(GraphOrder, ResultIsIndependentOfDeclarationOrder) {
    // src -> A -> (delay) -> D; mix(A, D) -> M; mirror M -> out; offset out -> shifted.
    std::vector<int> perm{0, 1, 2, 3, 4};
    std::vector<Pose> reference;
    std::vector<std::string> referenceOrder;
    int permutations = 0;
    do {
        Converters all(5);
        auto make = [](int which) -> std::unique_ptr<Converter> {
            switch (which) {
                case 0: {
                    KeyframeSource::Options k;
                    k.keys = {
                        {0.0, {0, 0, 0}, kIdentityQuat, {0, 0, 0}, {{"LeftUpperArm", kIdentityQuat}}},
                        {1.0, {1, 0, 0}, kIdentityQuat, {0, 0, 0}, {{"LeftUpperArm", axisAngle({0, 0, 1}, 1.0f)}}}};
                    return std::make_unique<KeyframeSource>("src", "A", k);
                }
                case 1: {
                    PoseDelayer::Options d;
                    d.frames = 2;
                    return std::make_unique<PoseDelayer>("delay", "A", "D", d);
                }
                case 2:
                    return std::make_unique<PoseMixer>("mix", std::vector<std::string>{"A", "D"}, "M");
                case 3:
                    return mirror("flip", "M", "out");
                default: {
                    PoseOffset::Options o;
                    o.position = {1, 0, 0};
                    return std::make_unique<PoseOffset>("shift", "out", "shifted", o);
                }
            }
        };
        for (size_t i = 0; i < perm.size(); ++i) all[i] = make(perm[i]);
        Graph g = buildOk(humanoidPoses({"shifted", "out", "M", "D", "A"}), std::move(all));
        const auto names = orderNames(g);
        EXPECT_LT(positionOf(names, "src"), positionOf(names, "delay"));
        EXPECT_LT(positionOf(names, "delay"), positionOf(names, "mix"));
        EXPECT_LT(positionOf(names, "mix"), positionOf(names, "flip"));
        EXPECT_LT(positionOf(names, "flip"), positionOf(names, "shift"));
        for (int f = 0; f < 10; ++f) g.evaluate({f / 10.0, static_cast<uint64_t>(f)});
        std::vector<Pose> result;
        for (size_t i = 0; i < g.poseCount(); ++i) result.push_back(g.pose(i));
        if (reference.empty()) {
            reference = result;
            referenceOrder = names;
        } else {
            for (size_t i = 0; i < result.size(); ++i) {
                EXPECT_EQ(result[i].joints, reference[i].joints) << g.poseName(i);
                EXPECT_EQ(result[i].anchorPosition, reference[i].anchorPosition) << g.poseName(i);
            }
        }
        // Deterministic: building the same declaration again gives the same order.
        Converters again(5);
        for (size_t i = 0; i < perm.size(); ++i) again[i] = make(perm[i]);
        Graph g2 = buildOk(humanoidPoses({"shifted", "out", "M", "D", "A"}), std::move(again));
        EXPECT_EQ(orderNames(g2), names);
        ++permutations;
    } while (std::next_permutation(perm.begin(), perm.end()));
    EXPECT_EQ(permutations, 120);
    // The chain is linear here, so every declaration order gives the one valid order.
    EXPECT_EQ(referenceOrder, (std::vector<std::string>{"src", "delay", "mix", "flip", "shift"}));
}

TEST(GraphOrder, DescribeOrder) {
    KeyframeSource::Options k;
    k.keys = {{0.0, {}, kIdentityQuat, {}, {}}};
    auto mix = std::make_unique<PoseMixer>("mix", std::vector<std::string>{"userA", "userB"}, "fused");
    Graph g = buildOk(humanoidPoses({"userA", "userB", "fused", "mirrored"}),
                      converters(mirror("flip", "fused", "mirrored"), std::move(mix),
                                 std::make_unique<KeyframeSource>("motion", "userA", k)));
    EXPECT_EQ(g.describeOrder(),
              "1. motion (keyframes): (source) -> userA\n"
              "2. mix (mixer): userA, userB -> fused\n"
              "3. flip (mirror): fused -> mirrored\n");
    g.findConverter("flip")->setEnabled(false);
    EXPECT_TRUE(contains(g.describeOrder(), "3. flip (mirror): fused -> mirrored [disabled]\n"));
    EXPECT_EQ(g.sourcePoses(), (std::vector<std::string>{"userB"}));
    EXPECT_EQ(g.findConverter("nope"), nullptr);
    EXPECT_EQ(g.converterCount(), 3u);
}

// ---------------------------------------------------------------------------------------------
// Run-time control

TEST(GraphRuntime, DisabledMirrorPassesThroughAndDisabledMixerHolds) {
    auto mix = std::make_unique<PoseMixer>("mix", std::vector<std::string>{"A", "B"}, "fused");
    Graph g = buildOk(humanoidPoses({"A", "B", "fused", "mirrored"}),
                      converters(std::move(mix), mirror("flip", "fused", "mirrored")));
    std::mt19937 rng(201);
    const Pose a1 = randomPose(humanoidLayout(), rng), b1 = randomPose(humanoidLayout(), rng);
    ASSERT_TRUE(g.setPose(poseIndex(g, "A"), a1));
    ASSERT_TRUE(g.setPose(poseIndex(g, "B"), b1));
    g.evaluate({0.0, 0});
    const Pose fused1 = g.pose(poseIndex(g, "fused"));
    const size_t leftUpper = humanoidLayout()->findJoint("LeftUpperArm").value();
    const size_t rightUpper = humanoidLayout()->findJoint("RightUpperArm").value();
    const Quat& r = fused1.joints[rightUpper];
    EXPECT_TRUE(sameRotation(g.pose(poseIndex(g, "mirrored")).joints[leftUpper], Quat{r.w, r.x, -r.y, -r.z}));

    // Disabled mirror: the unmirrored body.
    g.findConverter("flip")->setEnabled(false);
    g.evaluate({0.1, 1});
    const Pose& mirrored = g.pose(poseIndex(g, "mirrored"));
    for (size_t j = 0; j < mirrored.joints.size(); ++j)
        EXPECT_TRUE(sameRotation(mirrored.joints[j], fused1.joints[j], 1e-6f));
    EXPECT_TRUE(near(mirrored.pelvisOffset, fused1.pelvisOffset, 1e-6f));

    // Disabled mixer: holds its output although the inputs change.
    g.findConverter("mix")->setEnabled(false);
    ASSERT_TRUE(g.setPose(poseIndex(g, "A"), randomPose(humanoidLayout(), rng)));
    ASSERT_TRUE(g.setPose(poseIndex(g, "B"), randomPose(humanoidLayout(), rng)));
    g.evaluate({0.2, 2});
    EXPECT_EQ(g.pose(poseIndex(g, "fused")).joints, fused1.joints);
    EXPECT_EQ(g.pose(poseIndex(g, "fused")).anchorPosition, fused1.anchorPosition);

    // Enabled again: it follows the new inputs.
    g.findConverter("mix")->setEnabled(true);
    g.findConverter("flip")->setEnabled(true);
    g.evaluate({0.3, 3});
    EXPECT_FALSE(sameRotation(g.pose(poseIndex(g, "fused")).joints[leftUpper], fused1.joints[leftUpper], 1e-3f));
    const Quat& r2 = g.pose(poseIndex(g, "fused")).joints[rightUpper];
    EXPECT_TRUE(sameRotation(g.pose(poseIndex(g, "mirrored")).joints[leftUpper], Quat{r2.w, r2.x, -r2.y, -r2.z}));
}

TEST(GraphRuntime, ParameterChangeBetweenFramesTakesEffect) {
    auto mix = std::make_unique<PoseMixer>("mix", std::vector<std::string>{"A", "B"}, "fused");
    Graph g = buildOk(humanoidPoses({"A", "B", "fused"}), converters(std::move(mix)));
    std::mt19937 rng(202);
    const Pose a = randomPose(humanoidLayout(), rng), b = randomPose(humanoidLayout(), rng);
    ASSERT_TRUE(g.setPose(poseIndex(g, "A"), a));
    ASSERT_TRUE(g.setPose(poseIndex(g, "B"), b));
    const size_t head = humanoidLayout()->findJoint("Head").value();
    g.evaluate({0.0, 0});
    EXPECT_TRUE(sameRotation(g.pose(poseIndex(g, "fused")).joints[head],
                             referenceSlerp(a.joints[head], b.joints[head], 0.5f), 2e-3f));
    Converter* c = g.findConverter("mix");
    ASSERT_NE(c, nullptr);
    ASSERT_TRUE(c->setParameter("weight/A/Head", 0.0));
    g.evaluate({0.1, 1});
    EXPECT_TRUE(sameRotation(g.pose(poseIndex(g, "fused")).joints[head], b.joints[head], 1e-6f));
    ASSERT_TRUE(c->setParameter("weight/B/Head", 0.25));
    ASSERT_TRUE(c->setParameter("weight/A/Head", 0.75));
    g.evaluate({0.2, 2});
    EXPECT_TRUE(sameRotation(g.pose(poseIndex(g, "fused")).joints[head],
                             referenceSlerp(a.joints[head], b.joints[head], 0.25f), 2e-3f));
    EXPECT_FALSE(c->setParameter("weight/A/Head", std::numeric_limits<double>::quiet_NaN()));
    EXPECT_EQ(c->parameter("weight/A/Head"), std::optional<double>(0.75));
}

TEST(GraphRuntime, SetPoseChecksTheLayoutAndWrittenPosesAreOverwritten) {
    Graph g = buildOk(humanoidPoses({"A", "B"}), converters(mirror("flip", "A", "B")));
    EXPECT_FALSE(g.setPose(poseIndex(g, "A"), Pose::rest(leftArmLayout())));
    EXPECT_FALSE(g.setPose(99, Pose::rest(humanoidLayout())));
    std::mt19937 rng(203);
    const Pose junk = randomPose(humanoidLayout(), rng);
    ASSERT_TRUE(g.setPose(poseIndex(g, "B"), junk));
    EXPECT_EQ(g.pose(poseIndex(g, "B")).joints, junk.joints);
    g.evaluate({0.0, 0});  // A is at rest, so the mirror writes rest into B
    for (const Quat& q : g.pose(poseIndex(g, "B")).joints) EXPECT_TRUE(sameRotation(q, kIdentityQuat, 1e-6f));
    EXPECT_EQ(g.stats().frames, 1u);
}

// ---------------------------------------------------------------------------------------------
// Sanitising

TEST(GraphSanitize, NaNFromSetPoseNeverReachesAPose) {
    Graph g = buildOk(humanoidPoses({"in", "out"}), converters(mirror("flip", "in", "out")));
    std::mt19937 rng(204);
    const Pose good = randomPose(humanoidLayout(), rng);
    ASSERT_TRUE(g.setPose(poseIndex(g, "in"), good));
    g.evaluate({0.0, 0});
    const uint64_t before = g.stats().sanitizedValues;

    Pose bad = randomPose(humanoidLayout(), rng);
    bad.joints[7] = Quat{kNaN, 0, 0, 0};
    bad.joints[12] = Quat{0, 0, 0, 0};  // degenerate
    bad.anchorPosition.y = std::numeric_limits<float>::infinity();
    ASSERT_TRUE(g.setPose(poseIndex(g, "in"), bad));
    EXPECT_EQ(g.stats().sanitizedValues, before + 3);
    const Pose& in = g.pose(poseIndex(g, "in"));
    EXPECT_TRUE(allFinite(in));
    // The bad values hold the previous frame's values; the good ones are the new ones.
    EXPECT_TRUE(sameRotation(in.joints[7], good.joints[7], 1e-6f));
    EXPECT_TRUE(sameRotation(in.joints[12], good.joints[12], 1e-6f));
    EXPECT_EQ(in.anchorPosition, good.anchorPosition);
    EXPECT_EQ(in.joints[8], bad.joints[8]);
    g.evaluate({0.1, 1});
    EXPECT_TRUE(allFinite(g.pose(poseIndex(g, "out"))));
    EXPECT_EQ(g.stats().sanitizedValues, before + 3);  // the mirror's output was clean

    // A non-unit rotation is normalised and counted.
    Pose scaled = good;
    scaled.joints[3] = 2.0f * good.joints[3];
    ASSERT_TRUE(g.setPose(poseIndex(g, "in"), scaled));
    EXPECT_EQ(g.stats().sanitizedValues, before + 4);
    EXPECT_NEAR(glm::length(g.pose(poseIndex(g, "in")).joints[3]), 1.0f, 1e-6f);
    EXPECT_TRUE(sameRotation(g.pose(poseIndex(g, "in")).joints[3], good.joints[3], 1e-6f));
}

TEST(GraphSanitize, NaNProducedByAConverterIsReplacedByThePreviousValue) {
    auto src = std::make_unique<ValueSource>("src", "A");
    ValueSource* source = src.get();
    Graph g = buildOk(humanoidPoses({"A", "B"}), converters(std::move(src), mirror("flip", "A", "B")));
    std::mt19937 rng(205);
    source->value = randomPose(humanoidLayout(), rng);
    const Pose first = source->value;
    g.evaluate({0.0, 0});
    EXPECT_EQ(g.stats().sanitizedValues, 0u);
    EXPECT_EQ(source->runs, 1);

    source->value = randomPose(humanoidLayout(), rng);
    source->nanJoint = 20;
    source->nanAnchor = true;
    g.evaluate({0.1, 1});
    const Pose& a = g.pose(poseIndex(g, "A"));
    EXPECT_TRUE(allFinite(a));
    EXPECT_TRUE(sameRotation(a.joints[20], first.joints[20], 1e-6f));  // held
    EXPECT_EQ(a.anchorPosition, first.anchorPosition);                 // held
    EXPECT_EQ(a.joints[21], source->value.joints[21]);                 // the rest is new
    EXPECT_TRUE(allFinite(g.pose(poseIndex(g, "B"))));                 // nothing spread downstream
    EXPECT_EQ(g.stats().sanitizedValues, 2u);

    // Keeps holding the last good value while the converter stays broken.
    g.evaluate({0.2, 2});
    EXPECT_TRUE(sameRotation(g.pose(poseIndex(g, "A")).joints[20], first.joints[20], 1e-6f));
    EXPECT_EQ(g.stats().sanitizedValues, 4u);
    EXPECT_EQ(g.stats().frames, 3u);

    // Reset: Poses back to rest, stats cleared.
    g.reset();
    EXPECT_EQ(g.stats().sanitizedValues, 0u);
    EXPECT_EQ(g.stats().frames, 0u);
    for (const Quat& q : g.pose(poseIndex(g, "A")).joints) EXPECT_EQ(q, kIdentityQuat);
}

TEST(GraphSanitize, NaNFromAFirstFrameFallsBackToRest) {
    auto src = std::make_unique<ValueSource>("src", "A");
    ValueSource* source = src.get();
    Graph g = buildOk(humanoidPoses({"A"}), converters(std::move(src)));
    source->nanJoint = 0;
    g.evaluate({0.0, 0});
    EXPECT_EQ(g.pose(0).joints[0], kIdentityQuat);
    EXPECT_EQ(g.stats().sanitizedValues, 1u);
}

// ---------------------------------------------------------------------------------------------
// Disabled converters, per type (docs/converters.md, "Disabled")

namespace {

// A Pose whose every value encodes k, so the frame it came from can be recognised.
Pose tagged(uint64_t k) {
    Pose p = Pose::rest(humanoidLayout());
    for (Quat& q : p.joints) q = axisAngle({0, 1, 0}, 0.01f * static_cast<float>(k));
    p.anchorPosition = {static_cast<float>(k), 0.0f, 0.0f};
    return p;
}

}  // namespace

TEST(GraphDisabled, DelayPassesTheUndelayedInputAndRestartsItsHistoryWhenEnabled) {
    PoseDelayer::Options o;
    o.frames = 3;
    Graph g = buildOk(humanoidPoses({"in", "out"}), converters(std::make_unique<PoseDelayer>("delay", "in", "out", o)));
    const size_t in = poseIndex(g, "in"), out = poseIndex(g, "out");
    uint64_t k = 0;
    auto step = [&] {
        ASSERT_TRUE(g.setPose(in, tagged(k)));
        g.evaluate({static_cast<double>(k) / 90.0, k});
        ++k;
    };
    for (int i = 0; i < 10; ++i) step();
    EXPECT_EQ(g.pose(out).anchorPosition.x, 6.0f);  // 9 - 3
    g.findConverter("delay")->setEnabled(false);
    step();
    EXPECT_EQ(g.pose(out).anchorPosition.x, 10.0f);  // undelayed
    step();
    EXPECT_EQ(g.pose(out).anchorPosition.x, 11.0f);
    g.findConverter("delay")->setEnabled(true);
    // A fresh history: the first frame after the pause is held until it reaches back 3 frames.
    for (uint64_t expected : {12u, 12u, 12u, 12u, 13u, 14u}) {
        step();
        EXPECT_EQ(g.pose(out).anchorPosition.x, static_cast<float>(expected)) << "frame " << k - 1;
    }
}

TEST(GraphDisabled, SmootherPassesRawInputAndRestartsFromTheCurrentInput) {
    Graph g = buildOk(humanoidPoses({"in", "out"}),
                      converters(std::make_unique<PoseSmoother>("smooth", "in", "out", PoseSmoother::Options{})));
    const size_t in = poseIndex(g, "in"), out = poseIndex(g, "out");
    ASSERT_TRUE(g.setPose(in, tagged(0)));
    g.evaluate({0.0, 0});
    ASSERT_TRUE(g.setPose(in, tagged(5)));
    g.evaluate({1.0 / 90.0, 1});
    EXPECT_GT(g.pose(out).anchorPosition.x, 0.0f);
    EXPECT_LT(g.pose(out).anchorPosition.x, 5.0f);  // smoothed
    g.findConverter("smooth")->setEnabled(false);
    g.evaluate({2.0 / 90.0, 2});
    EXPECT_EQ(g.pose(out).anchorPosition.x, 5.0f);  // raw
    ASSERT_TRUE(g.setPose(in, tagged(9)));
    g.findConverter("smooth")->setEnabled(true);
    g.evaluate({3.0 / 90.0, 3});
    EXPECT_EQ(g.pose(out).anchorPosition.x, 9.0f);  // restarted at the current input, no lag
}

TEST(GraphDisabled, AttachKeepsTheAnchorWhereItWas) {
    PoseAttach::Options o;
    o.joint = "UpperChest";
    std::vector<PoseDecl> poses{{"body", humanoidLayout()}, {"arm", leftArmLayout()}};
    Graph g = buildOk(std::move(poses), converters(std::make_unique<PoseAttach>("attach", "body", "arm", o)));
    const size_t body = poseIndex(g, "body"), arm = poseIndex(g, "arm");
    Pose b = Pose::rest(humanoidLayout());
    b.anchorPosition = {2, 0, 0};
    ASSERT_TRUE(g.setPose(body, b));
    g.evaluate({0.0, 0});
    const Vec3 attached = g.pose(arm).anchorPosition;
    EXPECT_GT(attached.y, 1.0f);  // at chest height
    g.findConverter("attach")->setEnabled(false);
    b.anchorPosition = {5, 0, 5};
    ASSERT_TRUE(g.setPose(body, b));
    g.evaluate({0.1, 1});
    EXPECT_EQ(g.pose(arm).anchorPosition, attached);  // neither follows nor jumps to the body's anchor
    g.findConverter("attach")->setEnabled(true);
    g.evaluate({0.2, 2});
    EXPECT_TRUE(near(g.pose(arm).anchorPosition, attached + Vec3{3, 0, 5}));
}

TEST(GraphDisabled, SourceHoldsAndCopyBetweenLayoutsFreezes) {
    KeyframeSource::Options k;
    k.keys = {{0.0, {0, 0, 0}, kIdentityQuat, {}, {}}, {1.0, {1, 0, 0}, kIdentityQuat, {}, {}}};
    k.loop = false;
    PoseCopy::Options c;
    c.anchor = true;
    std::vector<PoseDecl> poses{{"body", humanoidLayout()}, {"arm", leftArmLayout()}};
    Graph g = buildOk(std::move(poses), converters(std::make_unique<KeyframeSource>("src", "body", k),
                                                   std::make_unique<PoseCopy>("copy", "body", "arm", c)));
    g.evaluate({0.5, 0});
    EXPECT_NEAR(g.pose(poseIndex(g, "body")).anchorPosition.x, 0.5f, 1e-6f);
    g.findConverter("src")->setEnabled(false);
    g.evaluate({0.75, 1});
    EXPECT_NEAR(g.pose(poseIndex(g, "body")).anchorPosition.x, 0.5f, 1e-6f);  // held
    g.findConverter("src")->setEnabled(true);
    g.evaluate({0.75, 2});
    EXPECT_NEAR(g.pose(poseIndex(g, "arm")).anchorPosition.x, 0.75f, 1e-6f);
    g.findConverter("copy")->setEnabled(false);  // humanoid -> left_arm: not the same shape, frozen
    g.evaluate({1.0, 3});
    EXPECT_NEAR(g.pose(poseIndex(g, "body")).anchorPosition.x, 1.0f, 1e-6f);
    EXPECT_NEAR(g.pose(poseIndex(g, "arm")).anchorPosition.x, 0.75f, 1e-6f);
}

TEST(GraphBuild, MixerWithoutAnchorShareAPoseWithAttach) {
    // The mixer drives the arm's joints, attach places it: only possible when the mixer leaves
    // the anchor alone.
    auto build = [](bool writeAnchor) {
        PoseMixer::Options m;
        m.writeAnchor = writeAnchor;
        PoseAttach::Options a;
        a.joint = "RightHand";
        std::vector<PoseDecl> poses{
            {"A", leftArmLayout()}, {"B", leftArmLayout()}, {"body", humanoidLayout()}, {"arm", leftArmLayout()}};
        return Graph::build(std::move(poses),
                            converters(std::make_unique<PoseMixer>("mix", std::vector<std::string>{"A", "B"}, "arm", m),
                                       std::make_unique<PoseAttach>("attach", "body", "arm", a)));
    };
    auto rejected = build(true);
    ASSERT_TRUE(std::holds_alternative<std::vector<GraphError>>(rejected));
    EXPECT_TRUE(contains(std::get<std::vector<GraphError>>(rejected).front().message, "anchor"));

    auto built = build(false);
    ASSERT_TRUE(std::holds_alternative<Graph>(built));
    Graph& g = std::get<Graph>(built);
    EXPECT_FALSE(g.findConverter("mix")->writes().anchor);
    EXPECT_FALSE(g.findConverter("mix")->writes().pelvis);
    std::mt19937 rng(206);
    Pose a = randomPose(leftArmLayout(), rng);
    ASSERT_TRUE(g.setPose(poseIndex(g, "A"), a));
    ASSERT_TRUE(g.setPose(poseIndex(g, "B"), a));
    Pose body = randomPose(humanoidLayout(), rng);
    ASSERT_TRUE(g.setPose(poseIndex(g, "body"), body));
    g.evaluate({0.0, 0});
    const Pose& arm = g.pose(poseIndex(g, "arm"));
    std::vector<Transform> world(humanoidLayout()->jointCount());
    computeWorldTransforms(body, world);
    const Transform& hand = world[humanoidLayout()->findJoint("RightHand").value()];
    EXPECT_TRUE(near(arm.anchorPosition, hand.position, 1e-5f));
    EXPECT_TRUE(sameRotation(arm.anchorRotation, hand.rotation, 1e-4f));
    EXPECT_EQ(arm.pelvisOffset, Vec3{0.0f});  // nobody writes it
    for (size_t j = 0; j < arm.joints.size(); ++j) EXPECT_TRUE(sameRotation(arm.joints[j], a.joints[j], 1e-5f));
}
