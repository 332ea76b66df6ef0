// PoseMixer: weighted combination of N Poses (docs/design.md §2, docs/converters.md#mixer, mixer.hpp).

#include "test_helpers.hpp"

#include "posesynth/core/mixer.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <limits>
#include <memory>
#include <random>
#include <vector>

using namespace posesynth::core;
using namespace posesynth::test;

namespace {

std::vector<std::string> inputNames(size_t n) {
    std::vector<std::string> names;
    for (size_t i = 0; i < n; ++i) names.push_back("in" + std::to_string(i));
    return names;
}

std::unique_ptr<PoseMixer> makeMixer(size_t n, PoseMixer::Options options = {}) {
    return std::make_unique<PoseMixer>("mix", inputNames(n), "out", std::move(options));
}

Status bindMixer(PoseMixer& mixer, const std::vector<LayoutPtr>& inputs, const LayoutPtr& output) {
    return mixer.bind(BindContext{inputs, output});
}

void runMixer(PoseMixer& mixer, const std::vector<Pose>& inputs, Pose& output) {
    std::vector<const Pose*> ptrs;
    for (const Pose& p : inputs) ptrs.push_back(&p);
    mixer.run(EvalContext{}, ptrs, output);
}

std::vector<LayoutPtr> humanoids(size_t n) {
    return std::vector<LayoutPtr>(n, humanoidLayout());
}

// Independent sequential formula of the design: q12 = slerp(q1, q2, w2 / (w1 + w2)), ... with
// zero weights skipped.
Quat referenceMix(const std::vector<Quat>& qs, const std::vector<float>& ws) {
    Quat acc = kIdentityQuat;
    float total = 0.0f;
    for (size_t i = 0; i < qs.size(); ++i) {
        if (!(ws[i] > 0.0f)) continue;
        acc = total == 0.0f ? qs[i] : referenceSlerp(acc, qs[i], ws[i] / (total + ws[i]));
        total += ws[i];
    }
    return acc;
}

LayoutPtr buildLayout(const RawLayout& raw) {
    auto r = PoseLayoutBuilder::buildOrError(raw);
    EXPECT_TRUE(r.isOk()) << r.message();
    return r.value();
}

// Humanoid plus an extra "Tail" group that no humanoid input has.
LayoutPtr humanoidWithTail() {
    RawLayout raw = humanoidRawLayout();
    raw.name = "humanoid_tail";
    raw.groups.push_back({"Tail", {{"Tail1", "Hips", {0, 0, -0.1f}}, {"Tail2", "Tail1", {0, 0, -0.2f}}}, 2});
    return buildLayout(raw);
}

// "Spine" with the humanoid's count, but a "Left Arm" of only 3 joints.
LayoutPtr oddLayout() {
    RawLayout raw{"odd",
                  {{"Spine", {{"A", "", {}}, {"B", "A", {}}, {"C", "B", {}}, {"D", "C", {}}}, 4},
                   {"Left Arm", {{"E", "D", {}}, {"F", "E", {}}, {"G", "F", {}}}, 3}}};
    return buildLayout(raw);
}

size_t group(const char* label) {
    return humanoidLayout()->findGroup(label).value();
}

}  // namespace

class MixerInputs : public ::testing::TestWithParam<size_t> {};

// All rotations of a joint about one common axis: the result's angle is exactly the weighted mean.
TEST_P(MixerInputs, CommonAxisGivesTheWeightedMeanAngle) {
    const size_t n = GetParam();
    std::mt19937 rng(10 + static_cast<unsigned>(n));
    std::uniform_real_distribution<float> angle(deg(-80.0f), deg(80.0f));
    std::uniform_real_distribution<float> weight(0.05f, 1.0f);
    const LayoutPtr& h = humanoidLayout();

    auto mixer = makeMixer(n);
    ASSERT_TRUE(bindMixer(*mixer, humanoids(n), h));
    // A different weight for every (input, group).
    std::vector<std::vector<float>> w(n, std::vector<float>(h->groupCount()));
    for (size_t i = 0; i < n; ++i)
        for (size_t g = 0; g < h->groupCount(); ++g) {
            w[i][g] = weight(rng);
            ASSERT_TRUE(mixer->setWeight("in" + std::to_string(i), h->groups()[g].label, w[i][g]));
        }
    std::vector<Vec3> axes(h->jointCount());
    for (Vec3& a : axes) a = randomUnitVector(rng);
    std::vector<Pose> inputs(n, Pose::rest(h));
    std::vector<std::vector<float>> theta(n, std::vector<float>(h->jointCount()));
    for (size_t i = 0; i < n; ++i)
        for (size_t j = 0; j < h->jointCount(); ++j) {
            theta[i][j] = angle(rng);
            inputs[i].joints[j] = axisAngle(axes[j], theta[i][j]);
        }
    Pose out = Pose::rest(h);
    runMixer(*mixer, inputs, out);
    for (size_t j = 0; j < h->jointCount(); ++j) {
        const size_t g = h->groupOf(j);
        float num = 0.0f, den = 0.0f;
        for (size_t i = 0; i < n; ++i) {
            num += w[i][g] * theta[i][j];
            den += w[i][g];
        }
        EXPECT_TRUE(sameRotation(out.joints[j], axisAngle(axes[j], num / den), 5e-4f)) << "joint " << j;
    }
}

TEST_P(MixerInputs, GeneralRotationsMatchTheSequentialFormula) {
    const size_t n = GetParam();
    std::mt19937 rng(20 + static_cast<unsigned>(n));
    std::uniform_real_distribution<float> weight(0.05f, 1.0f);
    const LayoutPtr& h = humanoidLayout();
    auto mixer = makeMixer(n);
    ASSERT_TRUE(bindMixer(*mixer, humanoids(n), h));
    std::vector<std::vector<float>> w(n, std::vector<float>(h->groupCount()));
    for (size_t i = 0; i < n; ++i)
        for (size_t g = 0; g < h->groupCount(); ++g) {
            w[i][g] = weight(rng);
            mixer->setWeightAt(i, g, w[i][g]);
        }
    std::vector<Pose> inputs;
    for (size_t i = 0; i < n; ++i) inputs.push_back(randomPose(h, rng));
    Pose out = Pose::rest(h);
    runMixer(*mixer, inputs, out);
    for (size_t j = 0; j < h->jointCount(); ++j) {
        const size_t g = h->groupOf(j);
        std::vector<Quat> qs;
        std::vector<float> ws;
        for (size_t i = 0; i < n; ++i) {
            qs.push_back(inputs[i].joints[j]);
            ws.push_back(w[i][g]);
        }
        EXPECT_TRUE(sameRotation(out.joints[j], referenceMix(qs, ws), 2e-3f)) << "joint " << j;
    }
}

INSTANTIATE_TEST_SUITE_P(ThreeAndFour, MixerInputs, ::testing::Values(size_t{3}, size_t{4}));

// The mixer runs each input over runs of joints that cross group boundaries, with one slerp table
// per joint, and rebuilds that plan only when a weight changes. Whatever the plan, every joint
// gets the bits of the group-by-group rule (copy the first contributing input, then
// slerpShortest at w / (sum so far + w) with that group's table), frame after frame while
// weights change, are zeroed, and come back; an input lacking groups (a left arm) splits the runs.
TEST(Mixer, RunsOfJointsGiveTheBitsOfTheGroupByGroupRule) {
    const LayoutPtr& h = humanoidLayout();
    const std::vector<LayoutPtr> layouts{h, leftArmLayout(), h};
    auto mixer = makeMixer(layouts.size());
    ASSERT_TRUE(bindMixer(*mixer, layouts, h));
    std::mt19937 rng(77);
    std::uniform_real_distribution<float> weight(0.05f, 1.0f);
    std::vector<Pose> inputs;
    for (const LayoutPtr& l : layouts) inputs.push_back(randomPose(l, rng));
    std::vector<std::vector<float>> w(layouts.size(), std::vector<float>(h->groupCount(), 1.0f));
    for (int frame = 0; frame < 12; ++frame) {
        // Every third frame new Poses and no weight set at all: the plan is kept as it is.
        if (frame % 3 == 2)
            for (size_t i = 0; i < layouts.size(); ++i) inputs[i] = randomPose(layouts[i], rng);
        for (size_t i = 0; i < layouts.size() && frame % 3 != 2; ++i)
            for (size_t g = 0; g < h->groupCount(); ++g) {
                if (frame > 0 && rng() % 3 != 0) continue;  // some weights stay, so some plans do
                w[i][g] = rng() % 5 == 0 ? 0.0f : weight(rng);
                mixer->setWeightAt(i, g, w[i][g]);
            }
        Pose out = Pose::rest(h);
        runMixer(*mixer, inputs, out);
        for (size_t g = 0; g < h->groupCount(); ++g) {
            const JointGroup& group = h->groups()[g];
            bool allZero = true;
            for (size_t i = 0; i < layouts.size(); ++i)
                if (mixer->inputHasGroup(i, g) && w[i][g] > 0.0f) allZero = false;
            std::vector<Quat> expected(group.count, kIdentityQuat);
            float sum = 0.0f;
            for (size_t i = 0; i < layouts.size(); ++i) {
                if (!mixer->inputHasGroup(i, g)) continue;
                const float wi = allZero ? 1.0f : w[i][g];
                if (!(wi > 0.0f)) continue;
                const auto inGroup = layouts[i]->findGroup(group.label);
                const uint32_t src = layouts[i]->groups()[*inGroup].first;
                const SlerpTable table = SlerpTable::make(sum == 0.0f ? 0.0f : wi / (sum + wi));
                for (uint32_t k = 0; k < group.count; ++k)
                    expected[k] = sum == 0.0f ? inputs[i].joints[src + k]
                                              : slerpShortest(expected[k], inputs[i].joints[src + k], table);
                sum += wi;
            }
            for (uint32_t k = 0; k < group.count; ++k)
                EXPECT_EQ(std::memcmp(&out.joints[group.first + k], &expected[k], sizeof(Quat)), 0)
                    << "frame " << frame << ", group " << group.label << ", joint " << k;
        }
    }
}

TEST(Mixer, TwoInputsLieOnTheGeodesicAtTheWeightFraction) {
    std::mt19937 rng(30);
    const LayoutPtr& h = humanoidLayout();
    auto mixer = makeMixer(2);
    ASSERT_TRUE(bindMixer(*mixer, humanoids(2), h));
    ASSERT_TRUE(mixer->setInputWeight("in0", 0.2));
    ASSERT_TRUE(mixer->setInputWeight("in1", 0.6));
    const std::vector<Pose> inputs{randomPose(h, rng), randomPose(h, rng)};
    Pose out = Pose::rest(h);
    runMixer(*mixer, inputs, out);
    for (size_t j = 0; j < h->jointCount(); ++j) {
        const float total = rotationDistance(inputs[0].joints[j], inputs[1].joints[j]);
        EXPECT_NEAR(rotationDistance(inputs[0].joints[j], out.joints[j]), 0.75f * total, 2e-3f);
        EXPECT_NEAR(rotationDistance(out.joints[j], inputs[1].joints[j]), 0.25f * total, 2e-3f);
    }
}

TEST(Mixer, OneInputIsTheIdentityWhateverTheWeight) {
    std::mt19937 rng(31);
    const LayoutPtr& h = humanoidLayout();
    for (double w : {0.0, 0.3, 1.0}) {
        auto mixer = makeMixer(1);
        ASSERT_TRUE(mixer->setInputWeight("in0", w));
        ASSERT_TRUE(bindMixer(*mixer, humanoids(1), h));
        const std::vector<Pose> inputs{randomPose(h, rng)};
        Pose out = Pose::rest(h);
        runMixer(*mixer, inputs, out);
        for (size_t j = 0; j < h->jointCount(); ++j)
            EXPECT_TRUE(sameRotation(out.joints[j], inputs[0].joints[j], 1e-6f)) << "w=" << w << " joint " << j;
        EXPECT_TRUE(near(out.anchorPosition, inputs[0].anchorPosition, 1e-6f));
        EXPECT_TRUE(sameRotation(out.anchorRotation, inputs[0].anchorRotation, 1e-6f));
        EXPECT_TRUE(near(out.pelvisOffset, inputs[0].pelvisOffset, 1e-6f));
    }
}

TEST(Mixer, GroupNoInputHasIsLeftUntouched) {
    std::mt19937 rng(32);
    const LayoutPtr tailed = humanoidWithTail();
    const size_t tail = tailed->findGroup("Tail").value();
    auto mixer = makeMixer(2);
    ASSERT_TRUE(bindMixer(*mixer, humanoids(2), tailed));
    EXPECT_FALSE(mixer->inputHasGroup(0, tail));
    EXPECT_FALSE(mixer->writes().joints[tailed->groups()[tail].first]);
    const std::vector<Pose> inputs{randomPose(humanoidLayout(), rng), randomPose(humanoidLayout(), rng)};
    Pose out = Pose::rest(tailed);
    const Quat sentinel = axisAngle({1, 2, 3}, 1.234f);
    for (Quat& q : out.joints) q = sentinel;
    runMixer(*mixer, inputs, out);
    for (size_t j = 0; j < tailed->jointCount(); ++j) {
        if (tailed->groupOf(j) == tail) {
            EXPECT_EQ(out.joints[j], sentinel) << "joint " << j;
        } else {
            EXPECT_TRUE(
                sameRotation(out.joints[j], referenceMix({inputs[0].joints[j], inputs[1].joints[j]}, {1, 1}), 2e-3f));
        }
    }

    // Arm-only inputs: only the left arm and fingers of a humanoid output are written.
    auto armMixer = makeMixer(2);
    ASSERT_TRUE(bindMixer(*armMixer, {leftArmLayout(), leftArmLayout()}, humanoidLayout()));
    const std::vector<Pose> arms{randomPose(leftArmLayout(), rng), randomPose(leftArmLayout(), rng)};
    Pose body = Pose::rest(humanoidLayout());
    for (Quat& q : body.joints) q = sentinel;
    runMixer(*armMixer, arms, body);
    const PoseLayout& h = *humanoidLayout();
    for (size_t j = 0; j < h.jointCount(); ++j) {
        const std::string& label = h.groups()[h.groupOf(j)].label;
        if (label == "Left Arm" || label == "Left Finger") {
            const size_t src = leftArmLayout()->findJoint(h.jointName(j)).value();
            EXPECT_TRUE(
                sameRotation(body.joints[j], referenceMix({arms[0].joints[src], arms[1].joints[src]}, {1, 1}), 2e-3f));
        } else {
            EXPECT_EQ(body.joints[j], sentinel) << h.jointName(j);
        }
    }
}

TEST(Mixer, GroupsMatchByLabelAndCount) {
    std::mt19937 rng(33);
    const LayoutPtr& h = humanoidLayout();
    const LayoutPtr odd = oddLayout();
    auto mixer = makeMixer(3);
    ASSERT_TRUE(bindMixer(*mixer, {h, h, odd}, h));
    EXPECT_TRUE(mixer->inputHasGroup(2, group("Spine")));
    EXPECT_FALSE(mixer->inputHasGroup(2, group("Left Arm")));  // same label, 3 joints instead of 4
    EXPECT_FALSE(mixer->inputHasGroup(2, group("Head")));
    EXPECT_TRUE(mixer->inputHasGroup(0, group("Left Arm")));

    const std::vector<Pose> inputs{randomPose(h, rng), randomPose(h, rng), randomPose(odd, rng)};
    Pose out = Pose::rest(h);
    runMixer(*mixer, inputs, out);
    const JointGroup& spine = h->groups()[group("Spine")];
    for (uint32_t k = 0; k < spine.count; ++k) {
        const Quat expected = referenceMix(
            {inputs[0].joints[spine.first + k], inputs[1].joints[spine.first + k], inputs[2].joints[k]}, {1, 1, 1});
        EXPECT_TRUE(sameRotation(out.joints[spine.first + k], expected, 2e-3f));
    }
    const JointGroup& arm = h->groups()[group("Left Arm")];
    for (uint32_t k = 0; k < arm.count; ++k) {
        const uint32_t j = arm.first + k;
        EXPECT_TRUE(
            sameRotation(out.joints[j], referenceMix({inputs[0].joints[j], inputs[1].joints[j]}, {1, 1}), 2e-3f));
    }
}

TEST(Mixer, InputSharingNoGroupIsABindError) {
    RawLayout raw{"alien", {{"Tentacle", {{"T1", "", {}}}, 1}}};
    const LayoutPtr alien = buildLayout(raw);
    auto mixer = makeMixer(2);
    const Status s = bindMixer(*mixer, {humanoidLayout(), alien}, humanoidLayout());
    ASSERT_FALSE(s);
    EXPECT_TRUE(contains(s.message(), "in1"));
}

TEST(Mixer, AllZeroWeightsCountInputsEqually) {
    std::mt19937 rng(34);
    const LayoutPtr& h = humanoidLayout();
    auto mixer = makeMixer(3);
    ASSERT_TRUE(bindMixer(*mixer, humanoids(3), h));
    for (const char* in : {"in0", "in1", "in2"}) ASSERT_TRUE(mixer->setWeight(in, "Head", 0.0));
    ASSERT_TRUE(mixer->setWeight("in0", "Spine", 0.0));  // Spine: only in0 is zero, the others count
    std::vector<Pose> inputs{randomPose(h, rng), randomPose(h, rng), randomPose(h, rng)};
    // Common axis on the head: the all-zero rule must give the plain mean angle.
    const Vec3 axis = glm::normalize(Vec3{0.3f, 1.0f, -0.2f});
    const JointGroup& head = h->groups()[group("Head")];
    const float thetas[3] = {deg(-40.0f), deg(10.0f), deg(60.0f)};
    for (size_t i = 0; i < 3; ++i) inputs[i].joints[head.first] = axisAngle(axis, thetas[i]);
    Pose out = Pose::rest(h);
    runMixer(*mixer, inputs, out);
    EXPECT_TRUE(
        sameRotation(out.joints[head.first], axisAngle(axis, (thetas[0] + thetas[1] + thetas[2]) / 3.0f), 5e-4f));
    for (uint32_t j = head.first; j < head.first + head.count; ++j)
        EXPECT_TRUE(sameRotation(
            out.joints[j], referenceMix({inputs[0].joints[j], inputs[1].joints[j], inputs[2].joints[j]}, {1, 1, 1}),
            2e-3f));
    const JointGroup& spine = h->groups()[group("Spine")];
    for (uint32_t j = spine.first; j < spine.first + spine.count; ++j)
        EXPECT_TRUE(
            sameRotation(out.joints[j], referenceMix({inputs[1].joints[j], inputs[2].joints[j]}, {1, 1}), 2e-3f));

    // Two zeros give the midpoint whatever the input order.
    auto ab = makeMixer(2);
    auto ba = makeMixer(2);
    ASSERT_TRUE(ab->setInputWeight("in0", 0.0) && ab->setInputWeight("in1", 0.0));
    ASSERT_TRUE(ba->setInputWeight("in0", 0.0) && ba->setInputWeight("in1", 0.0));
    ASSERT_TRUE(bindMixer(*ab, humanoids(2), h));
    ASSERT_TRUE(bindMixer(*ba, humanoids(2), h));
    Pose outAB = Pose::rest(h), outBA = Pose::rest(h);
    runMixer(*ab, {inputs[0], inputs[1]}, outAB);
    runMixer(*ba, {inputs[1], inputs[0]}, outBA);
    for (size_t j = 0; j < h->jointCount(); ++j) {
        EXPECT_TRUE(sameRotation(outAB.joints[j], outBA.joints[j], 2e-3f));
        EXPECT_TRUE(
            sameRotation(outAB.joints[j], referenceSlerp(inputs[0].joints[j], inputs[1].joints[j], 0.5f), 2e-3f));
    }
}

TEST(Mixer, ZeroWeightInputNeverAffectsTheResult) {
    std::mt19937 rng(35);
    const LayoutPtr& h = humanoidLayout();
    for (size_t zero = 0; zero < 3; ++zero) {  // the silent input first, in the middle and last
        auto mixer = makeMixer(3);
        ASSERT_TRUE(bindMixer(*mixer, humanoids(3), h));
        const float weights[3] = {0.7f, 0.4f, 0.9f};
        for (size_t i = 0; i < 3; ++i)
            ASSERT_TRUE(mixer->setInputWeight("in" + std::to_string(i), i == zero ? 0.0 : weights[i]));
        std::vector<Pose> inputs{randomPose(h, rng), randomPose(h, rng), randomPose(h, rng)};
        Pose out1 = Pose::rest(h);
        runMixer(*mixer, inputs, out1);
        inputs[zero] = randomPose(h, rng);  // whatever the silent input does
        Pose out2 = Pose::rest(h);
        runMixer(*mixer, inputs, out2);
        for (size_t j = 0; j < h->jointCount(); ++j) {
            EXPECT_EQ(out1.joints[j], out2.joints[j]);
            std::vector<Quat> qs;
            std::vector<float> ws;
            for (size_t i = 0; i < 3; ++i)
                if (i != zero) {
                    qs.push_back(inputs[i].joints[j]);
                    ws.push_back(weights[i]);
                }
            EXPECT_TRUE(sameRotation(out2.joints[j], referenceMix(qs, ws), 2e-3f));
        }
        EXPECT_EQ(out1.anchorPosition, out2.anchorPosition);
        EXPECT_EQ(out1.pelvisOffset, out2.pelvisOffset);
    }
}

TEST(Mixer, NegatedQuaternionInputGivesTheSameResult) {
    std::mt19937 rng(36);
    const LayoutPtr& h = humanoidLayout();
    auto mixer = makeMixer(3);
    ASSERT_TRUE(bindMixer(*mixer, humanoids(3), h));
    ASSERT_TRUE(mixer->setInputWeight("in0", 0.5));
    ASSERT_TRUE(mixer->setInputWeight("in1", 0.8));
    ASSERT_TRUE(mixer->setInputWeight("in2", 0.3));
    std::vector<Pose> inputs{randomPose(h, rng), randomPose(h, rng), randomPose(h, rng)};
    Pose out = Pose::rest(h);
    runMixer(*mixer, inputs, out);
    for (size_t flip = 0; flip < 3; ++flip) {
        std::vector<Pose> flipped = inputs;
        for (Quat& q : flipped[flip].joints) q = -q;
        flipped[flip].anchorRotation = -flipped[flip].anchorRotation;
        Pose outFlipped = Pose::rest(h);
        runMixer(*mixer, flipped, outFlipped);
        for (size_t j = 0; j < h->jointCount(); ++j)
            EXPECT_TRUE(sameRotation(out.joints[j], outFlipped.joints[j], 2e-3f)) << "flip " << flip << " joint " << j;
        EXPECT_TRUE(sameRotation(out.anchorRotation, outFlipped.anchorRotation, 2e-3f));
    }
}

TEST(Mixer, AnchorAndPelvisAreWeightedByTheRootGroup) {
    std::mt19937 rng(37);
    const LayoutPtr& h = humanoidLayout();
    auto mixer = makeMixer(2);
    ASSERT_TRUE(bindMixer(*mixer, humanoids(2), h));
    ASSERT_TRUE(mixer->setWeight("in0", "Spine", 0.75));
    ASSERT_TRUE(mixer->setWeight("in1", "Spine", 0.25));
    // Other groups weighted the other way round must not matter for the anchor.
    for (const JointGroup& g : h->groups()) {
        if (g.label == "Spine") continue;
        ASSERT_TRUE(mixer->setWeight("in0", g.label, 0.0));
        ASSERT_TRUE(mixer->setWeight("in1", g.label, 1.0));
    }
    const std::vector<Pose> inputs{randomPose(h, rng), randomPose(h, rng)};
    Pose out = Pose::rest(h);
    runMixer(*mixer, inputs, out);
    EXPECT_TRUE(near(out.anchorPosition, 0.75f * inputs[0].anchorPosition + 0.25f * inputs[1].anchorPosition));
    EXPECT_TRUE(near(out.pelvisOffset, 0.75f * inputs[0].pelvisOffset + 0.25f * inputs[1].pelvisOffset));
    EXPECT_TRUE(sameRotation(out.anchorRotation,
                             referenceSlerp(inputs[0].anchorRotation, inputs[1].anchorRotation, 0.25f), 2e-3f));
    // And the non-root groups follow their own weights (in1 only).
    const JointGroup& head = h->groups()[group("Head")];
    EXPECT_TRUE(sameRotation(out.joints[head.first], inputs[1].joints[head.first], 1e-6f));
}

TEST(Mixer, InputsLackingTheRootGroupDoNotMoveTheAnchor) {
    std::mt19937 rng(40);
    const LayoutPtr& h = humanoidLayout();
    auto mixer = makeMixer(3);
    ASSERT_TRUE(bindMixer(*mixer, {h, leftArmLayout(), h}, h));
    ASSERT_TRUE(mixer->setWeight("in0", "Spine", 0.4));
    ASSERT_TRUE(mixer->setWeight("in2", "Spine", 0.6));
    const std::vector<Pose> inputs{randomPose(h, rng), randomPose(leftArmLayout(), rng), randomPose(h, rng)};
    Pose out = Pose::rest(h);
    runMixer(*mixer, inputs, out);
    EXPECT_TRUE(near(out.anchorPosition, 0.4f * inputs[0].anchorPosition + 0.6f * inputs[2].anchorPosition));
    EXPECT_TRUE(near(out.pelvisOffset, 0.4f * inputs[0].pelvisOffset + 0.6f * inputs[2].pelvisOffset));
    EXPECT_TRUE(sameRotation(out.anchorRotation,
                             referenceSlerp(inputs[0].anchorRotation, inputs[2].anchorRotation, 0.6f), 2e-3f));
}

TEST(Mixer, WithoutWriteAnchorTheAnchorIsLeftAlone) {
    std::mt19937 rng(41);
    const LayoutPtr& h = humanoidLayout();
    PoseMixer::Options o;
    o.writeAnchor = false;
    auto mixer = makeMixer(2, o);
    ASSERT_TRUE(bindMixer(*mixer, humanoids(2), h));
    EXPECT_FALSE(mixer->writes().anchor);
    EXPECT_FALSE(mixer->writes().pelvis);
    const std::vector<Pose> inputs{randomPose(h, rng), randomPose(h, rng)};
    Pose out = Pose::rest(h);
    const Vec3 sentinel{4, 5, 6};
    out.anchorPosition = sentinel;
    out.pelvisOffset = sentinel;
    runMixer(*mixer, inputs, out);
    EXPECT_EQ(out.anchorPosition, sentinel);
    EXPECT_EQ(out.pelvisOffset, sentinel);
    EXPECT_EQ(out.anchorRotation, kIdentityQuat);
    EXPECT_TRUE(sameRotation(out.joints[0], referenceSlerp(inputs[0].joints[0], inputs[1].joints[0], 0.5f), 2e-3f));
}

TEST(Mixer, AnchorAndPelvisCopiedFromTheAnchorInput) {
    std::mt19937 rng(38);
    const LayoutPtr& h = humanoidLayout();
    PoseMixer::Options fromIn1;
    fromIn1.anchorInput = "in1";
    auto mixer = makeMixer(3, fromIn1);
    ASSERT_TRUE(bindMixer(*mixer, humanoids(3), h));
    ASSERT_TRUE(mixer->setInputWeight("in1", 0.0));  // copied even though it has no weight
    const std::vector<Pose> inputs{randomPose(h, rng), randomPose(h, rng), randomPose(h, rng)};
    Pose out = Pose::rest(h);
    runMixer(*mixer, inputs, out);
    EXPECT_EQ(out.anchorPosition, inputs[1].anchorPosition);
    EXPECT_EQ(out.anchorRotation, inputs[1].anchorRotation);
    EXPECT_EQ(out.pelvisOffset, inputs[1].pelvisOffset);

    PoseMixer::Options fromNobody;
    fromNobody.anchorInput = "nobody";
    auto bad = makeMixer(2, fromNobody);
    const Status s = bindMixer(*bad, humanoids(2), h);
    ASSERT_FALSE(s);
    EXPECT_TRUE(contains(s.message(), "nobody"));
}

TEST(Mixer, WeightsAtRunTime) {
    std::mt19937 rng(39);
    const LayoutPtr& h = humanoidLayout();
    auto mixer = makeMixer(3);
    EXPECT_FALSE(mixer->weight("in0", "Spine").has_value());  // not bound yet
    ASSERT_TRUE(mixer->setWeight("in2", "Head", 0.4));        // recorded, applied at bind
    ASSERT_TRUE(bindMixer(*mixer, humanoids(3), h));
    EXPECT_EQ(mixer->weight("in0", "Spine"), std::optional<float>(1.0f));  // default weight
    EXPECT_EQ(mixer->weight("in2", "Head"), std::optional<float>(0.4f));
    EXPECT_FALSE(mixer->weight("in9", "Spine").has_value());
    EXPECT_FALSE(mixer->weight("in0", "Tail").has_value());

    ASSERT_TRUE(mixer->setWeight("in1", "Left Arm", 0.25));
    EXPECT_EQ(mixer->weight("in1", "Left Arm"), std::optional<float>(0.25f));
    EXPECT_EQ(mixer->weightAt(1, group("Left Arm")), 0.25f);
    EXPECT_FALSE(mixer->setWeight("in1", "Tail", 0.5));
    EXPECT_FALSE(mixer->setWeight("nobody", "Head", 0.5));
    EXPECT_FALSE(mixer->setWeight("in1", "Head", 1.5));

    // Solo: that input 1 everywhere, the others 0, and the output is exactly that input.
    ASSERT_TRUE(mixer->solo("in1"));
    for (const JointGroup& g : h->groups()) {
        EXPECT_EQ(mixer->weight("in1", g.label), std::optional<float>(1.0f));
        EXPECT_EQ(mixer->weight("in0", g.label), std::optional<float>(0.0f));
        EXPECT_EQ(mixer->weight("in2", g.label), std::optional<float>(0.0f));
    }
    const std::vector<Pose> inputs{randomPose(h, rng), randomPose(h, rng), randomPose(h, rng)};
    Pose out = Pose::rest(h);
    runMixer(*mixer, inputs, out);
    for (size_t j = 0; j < h->jointCount(); ++j) EXPECT_TRUE(sameRotation(out.joints[j], inputs[1].joints[j], 1e-6f));
    EXPECT_TRUE(near(out.anchorPosition, inputs[1].anchorPosition, 1e-6f));

    // A new weight applies at the next run: in0 at 1 and in1 at 1 for the head gives the midpoint.
    ASSERT_TRUE(mixer->setWeight("in0", "Head", 1.0));
    runMixer(*mixer, inputs, out);
    const JointGroup& head = h->groups()[group("Head")];
    for (uint32_t j = head.first; j < head.first + head.count; ++j)
        EXPECT_TRUE(sameRotation(out.joints[j], referenceSlerp(inputs[0].joints[j], inputs[1].joints[j], 0.5f), 2e-3f));
}

TEST(Mixer, UnknownGroupGivenBeforeBindIsABindError) {
    auto mixer = makeMixer(2);
    ASSERT_TRUE(mixer->setWeight("in0", "Tail", 0.5));
    const Status s = bindMixer(*mixer, humanoids(2), humanoidLayout());
    ASSERT_FALSE(s);
    EXPECT_TRUE(contains(s.message(), "Tail"));
}

TEST(Mixer, WeightParameters) {
    const LayoutPtr& h = humanoidLayout();
    auto mixer = makeMixer(2);
    ASSERT_TRUE(bindMixer(*mixer, humanoids(2), h));
    const auto params = mixer->parameters();
    EXPECT_EQ(params.size(), 2 * h->groupCount());
    bool found = false;
    for (const ParameterInfo& p : params)
        if (p.name == "weight/in1/Left Finger") {
            found = true;
            EXPECT_EQ(p.minValue, 0.0);
            EXPECT_EQ(p.maxValue, 1.0);
        }
    EXPECT_TRUE(found);

    ASSERT_TRUE(mixer->setParameter("weight/in1/Left Finger", 0.3));
    EXPECT_EQ(mixer->weight("in1", "Left Finger"), std::optional<float>(0.3f));
    ASSERT_TRUE(mixer->parameter("weight/in1/Left Finger").has_value());
    EXPECT_NEAR(*mixer->parameter("weight/in1/Left Finger"), 0.3, 1e-6);
    EXPECT_EQ(mixer->weight("in0", "Left Finger"), std::optional<float>(1.0f));  // others unchanged

    for (double bad : {std::numeric_limits<double>::quiet_NaN(), -0.1, 1.1, std::numeric_limits<double>::infinity()}) {
        EXPECT_FALSE(mixer->setParameter("weight/in1/Left Finger", bad)) << bad;
        EXPECT_EQ(mixer->weight("in1", "Left Finger"), std::optional<float>(0.3f)) << bad;
    }
    EXPECT_FALSE(mixer->setParameter("weight/in1/Tail", 0.5));
    EXPECT_FALSE(mixer->setParameter("weight/in7/Head", 0.5));
    EXPECT_FALSE(mixer->parameter("weight/in1/Tail").has_value());
    // The range ends are accepted.
    EXPECT_TRUE(mixer->setParameter("weight/in0/Head", 0.0));
    EXPECT_TRUE(mixer->setParameter("weight/in0/Head", 1.0));
    EXPECT_EQ(mixer->weight("in0", "Head"), std::optional<float>(1.0f));
}

namespace {

// The mixer's rule written out group by group and joint by joint, with the scalar table slerp:
// the first contributor copied, each next one slerpShortest(q, q_i, table of w_i / (W + w_i));
// the anchor and pelvis by the same sequence over the root group's weights (slerpShortest(a, b,
// t), positions linearly). Starts from `out` (groups no input has keep their values).
Pose referenceMix(const std::vector<LayoutPtr>& layouts, const PoseMixer& mixer, const std::vector<Pose>& inputs,
                  const std::vector<std::vector<float>>& w, Pose out) {
    const LayoutPtr& h = out.layout;
    for (size_t g = 0; g < h->groupCount(); ++g) {
        const JointGroup& group = h->groups()[g];
        bool allZero = true;
        for (size_t i = 0; i < layouts.size(); ++i)
            if (mixer.inputHasGroup(i, g) && w[i][g] > 0.0f) allZero = false;
        float sum = 0.0f;
        for (size_t i = 0; i < layouts.size(); ++i) {
            if (!mixer.inputHasGroup(i, g)) continue;
            const float wi = allZero ? 1.0f : w[i][g];
            if (!(wi > 0.0f)) continue;
            const uint32_t src = layouts[i]->groups()[*layouts[i]->findGroup(group.label)].first;
            const SlerpTable table = SlerpTable::make(sum == 0.0f ? 0.0f : wi / (sum + wi));
            for (uint32_t k = 0; k < group.count; ++k) {
                Quat& q = out.joints[group.first + k];
                q = sum == 0.0f ? inputs[i].joints[src + k] : slerpShortest(q, inputs[i].joints[src + k], table);
            }
            sum += wi;
        }
    }
    const size_t root = h->groupOf(0);
    bool allZero = true;
    for (size_t i = 0; i < layouts.size(); ++i)
        if (mixer.inputHasGroup(i, root) && w[i][root] > 0.0f) allZero = false;
    float sum = 0.0f;
    for (size_t i = 0; i < layouts.size(); ++i) {
        const float wi = allZero ? 1.0f : mixer.inputHasGroup(i, root) ? w[i][root] : 0.0f;
        if (!(wi > 0.0f)) continue;
        if (sum == 0.0f) {
            out.anchorPosition = inputs[i].anchorPosition;
            out.anchorRotation = inputs[i].anchorRotation;
            out.pelvisOffset = inputs[i].pelvisOffset;
        } else {
            const float t = wi / (sum + wi);
            out.anchorPosition += t * (inputs[i].anchorPosition - out.anchorPosition);
            out.pelvisOffset += t * (inputs[i].pelvisOffset - out.pelvisOffset);
            out.anchorRotation = slerpShortest(out.anchorRotation, inputs[i].anchorRotation, t);
        }
        sum += wi;
    }
    return out;
}

template <typename T>
bool sameBits(const T& a, const T& b) {
    return std::memcmp(&a, &b, sizeof(T)) == 0;
}

}  // namespace

// The mixer keeps its plan between frames and, when only some weights move (no input starting
// or stopping to contribute), rewrites only those groups' per-joint tables; a group's first
// contributor is read by the second's slerp instead of being copied. Frame after frame of random
// partial changes (a few cells re-weighted, now and then one zeroed or brought back, a whole
// group zeroed), with 2 to 4 inputs of which some lack groups, every joint, the anchor and the
// pelvis must have the bits of the rule written out (referenceMix) and of a mixer bound afresh
// with the same weights.
TEST(Mixer, PartialWeightChangesGiveTheBitsOfTheRuleAndOfAFreshPlan) {
    const LayoutPtr& h = humanoidLayout();
    const std::vector<std::vector<LayoutPtr>> cases{
        {h, h}, {leftArmLayout(), h}, {h, leftArmLayout(), h}, {leftArmLayout(), rightArmLayout(), h, h}, {h, h, h, h}};
    std::mt19937 rng(2024);
    std::uniform_real_distribution<float> weight(0.05f, 1.0f);
    for (size_t c = 0; c < cases.size(); ++c) {
        const std::vector<LayoutPtr>& layouts = cases[c];
        const size_t n = layouts.size(), groups = h->groupCount();
        auto mixer = makeMixer(n);
        ASSERT_TRUE(bindMixer(*mixer, layouts, h));
        std::vector<Pose> inputs;
        for (const LayoutPtr& l : layouts) inputs.push_back(randomPose(l, rng));
        std::vector<std::vector<float>> w(n, std::vector<float>(groups));
        for (size_t i = 0; i < n; ++i)
            for (size_t g = 0; g < groups; ++g) mixer->setWeightAt(i, g, w[i][g] = weight(rng));
        Pose out = Pose::rest(h);
        for (int frame = 0; frame < 60; ++frame) {
            if (frame % 4 == 3)
                for (size_t i = 0; i < n; ++i) inputs[i] = randomPose(layouts[i], rng);
            const int changes = frame == 0 ? 0 : static_cast<int>(rng() % 4);  // 0: the plan as it was
            for (int change = 0; change < changes; ++change) {
                const size_t i = rng() % n, g = rng() % groups;
                const unsigned kind = rng() % 10;
                if (kind == 0) {  // a whole group zeroed: its contributors count equally
                    for (size_t j = 0; j < n; ++j) mixer->setWeightAt(j, g, w[j][g] = 0.0f);
                } else {  // mostly a new t for a cell that contributes; sometimes it stops or starts
                    w[i][g] = kind == 1 ? 0.0f : weight(rng);
                    mixer->setWeightAt(i, g, w[i][g]);
                }
            }
            const Pose expected = referenceMix(layouts, *mixer, inputs, w, out);
            runMixer(*mixer, inputs, out);
            auto fresh = makeMixer(n);
            ASSERT_TRUE(bindMixer(*fresh, layouts, h));
            for (size_t i = 0; i < n; ++i)
                for (size_t g = 0; g < groups; ++g) fresh->setWeightAt(i, g, w[i][g]);
            Pose freshOut = expected;  // every group is written, so the start does not matter here
            runMixer(*fresh, inputs, freshOut);
            const std::string where = "case " + std::to_string(c) + ", frame " + std::to_string(frame);
            for (size_t j = 0; j < h->jointCount(); ++j) {
                EXPECT_TRUE(sameBits(out.joints[j], expected.joints[j])) << where << ", joint " << j;
                EXPECT_TRUE(sameBits(freshOut.joints[j], out.joints[j])) << where << ", joint " << j << " (fresh)";
            }
            EXPECT_TRUE(sameBits(out.anchorRotation, expected.anchorRotation)) << where;
            EXPECT_TRUE(sameBits(out.anchorPosition, expected.anchorPosition)) << where;
            EXPECT_TRUE(sameBits(out.pelvisOffset, expected.pelvisOffset)) << where;
            EXPECT_TRUE(sameBits(freshOut.anchorRotation, out.anchorRotation)) << where << " (fresh)";
        }
    }
}

// The benchmark's cross-fade: every group of the last input re-weighted every frame (each t
// moves, no kind changes), on two inputs: the bits of the rule every frame.
TEST(Mixer, CrossFadeEveryFrameGivesTheBitsOfTheRule) {
    const LayoutPtr& h = humanoidLayout();
    const std::vector<LayoutPtr> layouts = humanoids(2);
    auto mixer = makeMixer(2);
    ASSERT_TRUE(bindMixer(*mixer, layouts, h));
    std::mt19937 rng(99);
    const std::vector<Pose> inputs{randomPose(h, rng), randomPose(h, rng)};
    std::vector<std::vector<float>> w(2, std::vector<float>(h->groupCount(), 0.6f));
    for (size_t g = 0; g < h->groupCount(); ++g) mixer->setWeightAt(0, g, 0.6f);
    Pose out = Pose::rest(h);
    for (int frame = 0; frame < 50; ++frame) {
        for (size_t g = 0; g < h->groupCount(); ++g) {
            w[1][g] = 0.5f + 0.4f * std::sin(0.05f * static_cast<float>(frame) + static_cast<float>(g));
            mixer->setWeightAt(1, g, w[1][g]);
        }
        const Pose expected = referenceMix(layouts, *mixer, inputs, w, out);
        runMixer(*mixer, inputs, out);
        for (size_t j = 0; j < h->jointCount(); ++j)
            EXPECT_TRUE(sameBits(out.joints[j], expected.joints[j])) << "frame " << frame << ", joint " << j;
        EXPECT_TRUE(sameBits(out.anchorRotation, expected.anchorRotation)) << "frame " << frame;
    }
}
