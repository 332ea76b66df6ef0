// Experiment files: loading, and every kind of bad input reported at the right line.
#include "posesynth/config/experiment.hpp"
#include "posesynth/core/mixer.hpp"

#include <gtest/gtest.h>

#include <string>

using namespace posesynth;
using config::Diagnostic;
using config::loadExperimentString;

namespace {

// The first error, or a failure if there is none.
const Diagnostic* firstError(const config::LoadResult& r) {
    for (const Diagnostic& d : r.diagnostics)
        if (d.severity == Diagnostic::Severity::Error) return &d;
    return nullptr;
}

std::string allMessages(const config::LoadResult& r) {
    std::string out;
    for (const Diagnostic& d : r.diagnostics) out += d.format() + "\n";
    return out;
}

// Expects exactly one error, at `line`, whose message contains `needle`.
void expectSingleError(const std::string& text, int line, const std::string& needle) {
    const auto r = loadExperimentString(text, "exp.toml");
    ASSERT_FALSE(r.ok()) << "expected an error containing '" << needle << "'";
    size_t errors = 0;
    for (const Diagnostic& d : r.diagnostics) errors += d.severity == Diagnostic::Severity::Error;
    EXPECT_EQ(errors, 1u) << allMessages(r);
    const Diagnostic* e = firstError(r);
    ASSERT_NE(e, nullptr);
    EXPECT_EQ(e->where.file, "exp.toml");
    EXPECT_EQ(e->where.line, line) << allMessages(r);
    EXPECT_NE(e->message.find(needle), std::string::npos) << allMessages(r);
}

const char* kValid = R"(version = 1
name = "two users"
[poses]
a = "humanoid"
b = "humanoid"
fused = { layout = "humanoid" }

[[converters]]
name = "mix"
type = "mixer"
inputs = ["a", "b"]
output = "fused"
weights = { a = 0.7, b = 0.3 }
group_weights = { "Left Arm" = { a = 0.0, b = 1.0 } }
)";

}  // namespace

TEST(ExperimentFile, ValidFileBuildsGraphWithConfiguredWeights) {
    auto r = loadExperimentString(kValid, "exp.toml");
    ASSERT_TRUE(r.ok()) << allMessages(r);
    config::Experiment& e = *r.experiment;
    EXPECT_EQ(e.version, 1);
    EXPECT_EQ(e.name, "two users");
    ASSERT_EQ(e.graph.poseCount(), 3u);
    auto* mixer = dynamic_cast<core::PoseMixer*>(e.graph.findConverter("mix"));
    ASSERT_NE(mixer, nullptr);
    EXPECT_FLOAT_EQ(*mixer->weight("a", "Spine"), 0.7f);
    EXPECT_FLOAT_EQ(*mixer->weight("b", "Spine"), 0.3f);
    EXPECT_FLOAT_EQ(*mixer->weight("a", "Left Arm"), 0.0f);
    EXPECT_FLOAT_EQ(*mixer->weight("b", "Left Arm"), 1.0f);
    // "a" and "b" are read but never written: a warning, not an error.
    size_t warnings = 0;
    for (const Diagnostic& d : r.diagnostics) warnings += d.severity == Diagnostic::Severity::Warning;
    EXPECT_EQ(warnings, 2u);
}

TEST(ExperimentFile, TomlSyntaxErrorHasLineAndColumn) {
    const auto r = loadExperimentString("version = 1\n[poses]\na = \"humanoid\n", "exp.toml");
    ASSERT_FALSE(r.ok());
    const Diagnostic* e = firstError(r);
    ASSERT_NE(e, nullptr);
    EXPECT_EQ(e->where.line, 3);
    EXPECT_GT(e->where.column, 0);
    EXPECT_NE(e->format().find("exp.toml:3:"), std::string::npos);
}

TEST(ExperimentFile, MissingAndWrongVersion) {
    expectSingleError("[poses]\na = \"humanoid\"\n", 0, "missing 'version'");
    expectSingleError("version = 2\n[poses]\na = \"humanoid\"\n", 1, "unsupported version 2");
}

TEST(ExperimentFile, UnknownConverterTypeNamesTypeLineAndListsTypes) {
    const std::string text = "version = 1\n[poses]\na = \"humanoid\"\nb = \"humanoid\"\n[[converters]]\nname = \"m\"\n"
                             "type = \"mixxer\"\ninput = \"a\"\noutput = \"b\"\n";
    expectSingleError(text, 7, "unknown converter type 'mixxer'");
    const auto r = loadExperimentString(text, "exp.toml");
    EXPECT_NE(firstError(r)->hint.find("\"mixer\""), std::string::npos);
}

TEST(ExperimentFile, WeightOutsideUnitIntervalIsAnErrorAtItsLine) {
    std::string text = kValid;
    text.replace(text.find("b = 0.3"), 7, "b = 1.5");
    expectSingleError(text, 13, "outside [0, 1]");
}

TEST(ExperimentFile, NanWeightIsRejected) {
    std::string text = kValid;
    text.replace(text.find("b = 0.3"), 7, "b = nan");
    expectSingleError(text, 13, "weight");
}

TEST(ExperimentFile, MisspeltFieldIsReportedWithKnownFields) {
    std::string text = kValid;
    text.replace(text.find("weights = {"), 7, "wieghts");
    expectSingleError(text, 13, "unknown field 'wieghts'");
}

TEST(ExperimentFile, UnknownLayoutAndUndeclaredPose) {
    expectSingleError("version = 1\n[poses]\na = \"humanoyd\"\n", 3, "unknown layout 'humanoyd'");
    expectSingleError("version = 1\n[poses]\na = \"humanoid\"\n[[converters]]\nname = \"m\"\ntype = \"mirror\"\n"
                      "input = \"ghost\"\noutput = \"a\"\n",
                      7, "reads Pose 'ghost'");
}

TEST(ExperimentFile, CycleNamesEveryConverterOnIt) {
    const std::string text = R"(version = 1
[poses]
a = "humanoid"
b = "humanoid"
[[converters]]
name = "first"
type = "mirror"
input = "a"
output = "b"
[[converters]]
name = "second"
type = "delay"
frames = 2
input = "b"
output = "a"
)";
    const auto r = loadExperimentString(text, "exp.toml");
    ASSERT_FALSE(r.ok());
    const Diagnostic* e = firstError(r);
    ASSERT_NE(e, nullptr);
    EXPECT_NE(e->message.find("cycle"), std::string::npos);
    EXPECT_NE(e->message.find("'first'"), std::string::npos);
    EXPECT_NE(e->message.find("'second'"), std::string::npos);
    EXPECT_TRUE(e->where.line == 6 || e->where.line == 11) << e->format();
}

TEST(ExperimentFile, TwoWritersOfOneGroupAreAnError) {
    const std::string text = R"(version = 1
[poses]
a = "humanoid"
b = "humanoid"
out = "humanoid"
[[converters]]
name = "fromA"
type = "copy"
input = "a"
output = "out"
groups = ["Left Arm", "Spine"]
[[converters]]
name = "fromB"
type = "copy"
input = "b"
output = "out"
groups = ["Left Arm"]
)";
    expectSingleError(text, 13, "both write group 'Left Arm'");
}

TEST(ExperimentFile, LayoutMismatchForMirror) {
    const std::string text = R"(version = 1
[poses]
body = "humanoid"
arm = "left_arm"
[[converters]]
name = "flip"
type = "mirror"
input = "body"
output = "arm"
)";
    expectSingleError(text, 6, "must have the same joint groups");
}

TEST(ExperimentFile, CustomLayoutErrorsPointAtTheJoint) {
    const std::string text = R"(version = 1
[layouts.creature]
[[layouts.creature.groups]]
label = "Body"
joints = [
  { name = "root", offset = [0, 1, 0] },
  { name = "tip", parent = "nowhere", offset = [0, 1, 0] },
]
[poses]
c = "creature"
)";
    expectSingleError(text, 7, "parent 'nowhere'");
}

TEST(ExperimentFile, CustomLayoutCountMismatch) {
    const std::string text = R"(version = 1
[layouts.creature]
[[layouts.creature.groups]]
label = "Body"
count = 3
joints = [ { name = "root" }, { name = "tip", parent = "root" } ]
[poses]
c = "creature"
)";
    expectSingleError(text, 3, "declares 3 joints but lists 2");
}

TEST(ExperimentFile, CustomLayoutExtendingTheHumanoid) {
    const std::string text = R"(version = 1
[layouts.tailed]
base = "humanoid"
[[layouts.tailed.groups]]
label = "Tail"
joints = [ { name = "Tail1", parent = "Hips", offset = [0, 0, -0.1] } ]
[poses]
c = "tailed"
)";
    auto r = loadExperimentString(text, "exp.toml");
    ASSERT_TRUE(r.ok()) << allMessages(r);
    const auto& layout = *r.experiment->customLayouts.at("tailed");
    EXPECT_EQ(layout.jointCount(), 66u);
    ASSERT_TRUE(layout.findGroup("Tail").has_value());
    EXPECT_EQ(layout.parent(*layout.findJoint("Tail1")), 0);  // Hips
}

TEST(ExperimentFile, EveryProblemIsReportedNotJustTheFirst) {
    const std::string text = R"(version = 1
colour = "blue"
[poses]
a = "humanoid"
b = "nosuchlayout"
[[converters]]
name = "m"
type = "mixer"
inputs = ["a"]
output = "a2"
weights = { a = 3 }
)";
    const auto r = loadExperimentString(text, "exp.toml");
    ASSERT_FALSE(r.ok());
    std::vector<int> lines;
    for (const Diagnostic& d : r.diagnostics)
        if (d.severity == Diagnostic::Severity::Error) lines.push_back(d.where.line);
    // unknown top-level field (2), unknown layout (5), undeclared output (10), bad weight (11)
    EXPECT_EQ(lines, (std::vector<int>{2, 5, 10, 11})) << allMessages(r);
}

TEST(ExperimentFile, DelayNeedsExactlyOneOfFramesAndMs) {
    const std::string base = "version = 1\n[poses]\na = \"humanoid\"\nb = \"humanoid\"\n[[converters]]\nname = \"d\"\n"
                             "type = \"delay\"\ninput = \"a\"\noutput = \"b\"\n";
    expectSingleError(base, 5, "missing the delay");
    expectSingleError(base + "frames = 3\nms = 10\n", 11, "not both");
    expectSingleError(base + "frames = -3\n", 10, "must lie in");
    expectSingleError(base + "frames = 2.5\n", 10, "whole number");
}

TEST(ExperimentFile, WrongValueTypesNameTheField) {
    const std::string base = "version = 1\n[poses]\na = \"humanoid\"\nb = \"humanoid\"\n[[converters]]\nname = \"o\"\n"
                             "type = \"offset\"\ninput = \"a\"\noutput = \"b\"\n";
    expectSingleError(base + "position = [1, 2]\n", 10, "field 'position'");
    expectSingleError(base + "frame = \"galaxy\"\n", 10, "unknown value \"galaxy\"");
    expectSingleError(base + "enabled = \"yes\"\n", 10, "'enabled' must be true or false");
}

TEST(ExperimentFile, KeyframeErrorsPointAtTheKey) {
    const std::string text = R"(version = 1
[poses]
a = "humanoid"
[[converters]]
name = "k"
type = "keyframes"
output = "a"
keys = [
  { t = 0.0, joints = { Hips = [0, 0, 0] } },
  { t = 0.0, joints = { Hips = [0, 10, 0] } },
  { t = 1.0, joints = { Hipz = [0, 10, 0] } },
]
)";
    const auto r = loadExperimentString(text, "exp.toml");
    ASSERT_FALSE(r.ok());
    std::vector<int> lines;
    for (const Diagnostic& d : r.diagnostics) lines.push_back(d.where.line);
    EXPECT_EQ(lines, (std::vector<int>{10, 11})) << allMessages(r);
}

TEST(ExperimentFile, DisabledConverterFromFile) {
    const std::string text = R"(version = 1
[poses]
a = "humanoid"
b = "humanoid"
[[converters]]
name = "flip"
type = "mirror"
enabled = false
input = "a"
output = "b"
)";
    auto r = loadExperimentString(text, "exp.toml");
    ASSERT_TRUE(r.ok()) << allMessages(r);
    EXPECT_FALSE(r.experiment->graph.findConverter("flip")->enabled());
}

TEST(ExperimentFile, MissingFileIsAClearError) {
    const auto r = config::loadExperimentFile("/nonexistent/dir/experiment.toml");
    ASSERT_FALSE(r.ok());
    const Diagnostic* e = firstError(r);
    ASSERT_NE(e, nullptr);
    EXPECT_EQ(e->where.file, "/nonexistent/dir/experiment.toml");
    EXPECT_NE(e->message.find("cannot open"), std::string::npos);
}

TEST(ExperimentFile, GarbageBytesNeverCrash) {
    // A bounded random-mutation pass over a valid file: every result is either a graph or
    // diagnostics with a location, never a crash.
    const std::string valid = kValid;
    uint32_t state = 12345u;
    auto next = [&] {
        state = state * 1664525u + 1013904223u;
        return state >> 8;
    };
    for (int round = 0; round < 300; ++round) {
        std::string text = valid;
        const int edits = 1 + static_cast<int>(next() % 4);
        for (int e = 0; e < edits; ++e) {
            const size_t pos = next() % text.size();
            switch (next() % 3) {
                case 0: text[pos] = static_cast<char>(next() % 256); break;
                case 1: text.erase(pos, 1 + next() % 8); break;
                default: text.insert(pos, 1, "[]{}=\",.0a\n"[next() % 11]); break;
            }
            if (text.empty()) text = "x";
        }
        const auto r = loadExperimentString(text, "fuzz.toml");
        if (!r.ok()) {
            ASSERT_NE(firstError(r), nullptr) << "a failed load must say why:\n" << text;
        }
    }
}

TEST(ExperimentFile, NonStringInputIsAnError) {
    const std::string text = "version = 1\n[poses]\na = \"humanoid\"\nb = \"humanoid\"\n[[converters]]\nname = \"m\"\n"
                             "type = \"mixer\"\ninputs = [\"a\",\n  3]\noutput = \"b\"\n";
    expectSingleError(text, 9, "inputs[2] must be a Pose name");
}

TEST(ExperimentFile, IkMapperReadsTheNamedUsersRig) {
    const std::string text = R"(version = 1
[poses]
bodyA = "humanoid"
[[converters]]
name = "trackA"
type = "ik"
user = "A"
output = "bodyA"
eye_height = 1.55
)";
    auto r = loadExperimentString(text, "exp.toml");
    ASSERT_TRUE(r.ok()) << allMessages(r);
    core::Graph& graph = r.experiment->graph;
    ASSERT_EQ(graph.rigCount(), 1u);
    const auto rig = graph.findRig("A");
    ASSERT_TRUE(rig.has_value());
    // The user steps 1 m to the side: the body follows.
    core::Rig a;
    a.set(core::BindPoint::Head, core::Transform{{1.0f, 1.55f, 0.0f}, core::Quat{0, 0, 1, 0}});
    graph.setRig(*rig, a);
    graph.evaluate({0.0, 0});
    const core::Pose& body = graph.pose(*graph.findPose("bodyA"));
    EXPECT_NEAR(body.anchorPosition.x, 1.0f, 0.05f);
    // A NaN from the tracking side marks the point invalid instead of reaching the solver.
    a.set(core::BindPoint::LeftHand, core::Transform{{NAN, 1.0f, 0.0f}, core::kIdentityQuat});
    graph.setRig(*rig, a);
    EXPECT_FALSE(graph.rig(*rig)[core::BindPoint::LeftHand].positionValid);
    graph.evaluate({0.1, 1});
    EXPECT_EQ(graph.stats().sanitizedValues, 0u);

    expectSingleError("version = 1\n[poses]\nb = \"humanoid\"\n[[converters]]\nname = \"t\"\ntype = \"ik\"\noutput = \"b\"\n",
                      4, "missing: the user");
    expectSingleError("version = 1\n[poses]\nb = \"left_arm\"\n[[converters]]\nname = \"t\"\ntype = \"ik\"\nuser = \"A\"\n"
                      "output = \"b\"\n",
                      5, "lacks the humanoid joints");
}

TEST(ExperimentFile, IkCalibrateActionMeasuresTheUserFromATPose) {
    const std::string text = "version = 1\n[poses]\nbody = \"humanoid\"\n[[converters]]\nname = \"trackA\"\n"
                             "type = \"ik\"\nuser = \"A\"\noutput = \"body\"\n";
    auto r = loadExperimentString(text, "exp.toml");
    ASSERT_TRUE(r.ok()) << allMessages(r);
    core::Graph& graph = r.experiment->graph;
    core::Converter& ik = *graph.findConverter("trackA");
    EXPECT_EQ(*ik.parameter("eye_height"), 0.0);
    core::Rig tpose;  // a 1.40 m-eye-height user with a 1.30 m grip span
    tpose.set(core::BindPoint::Head, core::Transform{{0, 1.40f, 0}, core::Quat{0, 0, 1, 0}});
    tpose.set(core::BindPoint::LeftHand, core::Transform{{0.65f, 1.25f, 0}, core::kIdentityQuat});
    tpose.set(core::BindPoint::RightHand, core::Transform{{-0.65f, 1.25f, 0}, core::kIdentityQuat});
    graph.setRig(*graph.findRig("A"), tpose);
    ASSERT_TRUE(ik.setParameter("calibrate", 1.0).isOk());
    graph.evaluate({0.0, 0});
    EXPECT_FLOAT_EQ(static_cast<float>(*ik.parameter("eye_height")), 1.40f);
    EXPECT_FLOAT_EQ(static_cast<float>(*ik.parameter("grip_span")), 1.30f);
    EXPECT_EQ(*ik.parameter("calibrate"), 0.0);
    // Scaled to the avatar: its head stands at the avatar's height, not 20 cm lower.
    std::vector<core::Transform> world(65);
    core::computeWorldTransforms(graph.pose(*graph.findPose("body")), world);
    EXPECT_GT(world[*core::humanoidLayout()->findJoint("Head")].position.y, 1.5f);
}
