// Every example experiment loads and evaluates, and does what its description says.
#include "posesynth/app/clip_user.hpp"
#include "posesynth/config/experiment.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <vector>

using namespace posesynth;
using core::Pose;
using core::Quat;
using core::Transform;
using core::Vec3;

namespace {

const std::string kExamples = std::string(POSESYNTH_SOURCE_DIR) + "/config/experiments/";

config::Experiment load(const std::string& file) {
    auto r = config::loadExperimentFile(kExamples + file);
    std::string messages;
    for (const auto& d : r.diagnostics) messages += d.format() + "\n";
    EXPECT_TRUE(r.ok()) << messages;
    if (!r.ok()) throw std::runtime_error("cannot load " + file);
    return std::move(*r.experiment);
}

const Pose& pose(const config::Experiment& e, const std::string& name) {
    const auto i = e.graph.findPose(name);
    if (!i) throw std::runtime_error("no Pose " + name);
    return e.graph.pose(*i);
}

size_t joint(const Pose& p, const std::string& name) { return *p.layout->findJoint(name); }

std::vector<Transform> world(const Pose& p) {
    std::vector<Transform> out(p.jointCount());
    core::computeWorldTransforms(p, out);
    return out;
}

void step(config::Experiment& e, uint64_t frame) {
    e.graph.evaluate({static_cast<double>(frame) / e.rateHz, frame});
}


bool finitePose(const Pose& p) {
    if (!core::isFinite(p.anchorPosition) || !core::isFinite(p.anchorRotation) || !core::isFinite(p.pelvisOffset))
        return false;
    for (const Quat& q : p.joints)
        if (!core::isFinite(q) || std::abs(glm::length(q) - 1.0f) > 1e-4f) return false;
    return true;
}

void expectSameRotation(const Quat& a, const Quat& b, float tol = 1e-4f) {
    EXPECT_LT(core::angleBetween(a, b), tol) << "a=(" << a.w << "," << a.x << "," << a.y << "," << a.z << ") b=(" << b.w
                                             << "," << b.x << "," << b.y << "," << b.z << ")";
}

void expectNear(const Vec3& a, const Vec3& b, float tol = 1e-4f) {
    EXPECT_LT(glm::length(a - b), tol) << "(" << a.x << "," << a.y << "," << a.z << ") vs (" << b.x << "," << b.y << ","
                                       << b.z << ")";
}

}  // namespace

TEST(Examples, EveryExampleLoadsAndEvaluatesToFinitePoses) {
    size_t count = 0;
    for (const auto& entry : std::filesystem::directory_iterator(kExamples)) {
        if (entry.path().extension() != ".toml") continue;
        ++count;
        SCOPED_TRACE(entry.path().filename().string());
        auto e = load(entry.path().filename().string());
        ASSERT_GT(e.graph.converterCount(), 0u);
        for (uint64_t f = 0; f < 400; ++f) step(e, f);
        for (size_t i = 0; i < e.graph.poseCount(); ++i) EXPECT_TRUE(finitePose(e.graph.pose(i))) << e.graph.poseName(i);
        EXPECT_EQ(e.graph.stats().sanitizedValues, 0u);
    }
    EXPECT_GE(count, 8u);  // one per example of the paper §4 and related work, plus the custom layout
}

TEST(Examples, CoEmbodiment7030ElbowLiesAtTheRatio) {
    auto e = load("coembodiment_weighted.toml");
    // The users as the file says: A from the clip the simulated headset replays, B from its clip.
    std::vector<std::pair<size_t, app::ClipUser>> users;
    for (const config::UserSpec& u : e.users) {
        auto clip = app::ClipUser::forUser(u);
        ASSERT_TRUE(clip.has_value()) << u.name << " replays nothing";
        ASSERT_TRUE(*clip) << clip->message();
        users.emplace_back(*e.graph.findRig(u.name), std::move(clip->value()));
    }
    ASSERT_EQ(users.size(), 2u);
    int disagreeing = 0;
    for (uint64_t f = 0; f < 900; f += 9) {
        const double t = double(f) / e.rateHz;
        for (auto& [rig, clip] : users) {
            core::Rig r;
            clip.sample(t, r);
            e.graph.setRig(rig, r);
        }
        e.graph.evaluate({t, f});
        const Pose& a = pose(e, "userA");
        const Pose& b = pose(e, "userB");
        const Pose& fused = pose(e, "fused");
        for (const char* name : {"RightLowerArm", "LeftLowerArm", "RightUpperArm", "Head"}) {
            const size_t j = joint(fused, name);
            // Slerp at 0.3 from A towards B: on the arc between them, 30 % of the way from A.
            const float ab = core::angleBetween(a.joints[j], b.joints[j]);
            EXPECT_NEAR(core::angleBetween(a.joints[j], fused.joints[j]), 0.3f * ab, 1e-3f) << name << " frame " << f;
            EXPECT_NEAR(core::angleBetween(fused.joints[j], b.joints[j]), 0.7f * ab, 1e-3f) << name << " frame " << f;
        }
        // The elbow rotation of the two users differs by a visible amount on most frames; the
        // geodesic check above is then a strong one. (The bend angle between upper arm and
        // forearm is not itself linear in slerp when the twists differ, so it is not checked.)
        const size_t elbow = joint(fused, "RightLowerArm");
        if (core::angleBetween(a.joints[elbow], b.joints[elbow]) > 0.2f) ++disagreeing;
    }
    EXPECT_GT(disagreeing, 5);  // the users really disagreed on enough frames
}

TEST(Examples, CoEmbodimentByPartsGivesTheLeftArmToUserB) {
    auto e = load("coembodiment_parts.toml");
    for (uint64_t f = 0; f < 300; f += 11) {
        step(e, f);
        const Pose& a = pose(e, "userA");
        const Pose& b = pose(e, "userB");
        const Pose& shared = pose(e, "shared");
        for (const core::JointGroup& g : shared.layout->groups()) {
            const bool fromB = g.label == "Left Arm" || g.label == "Left Finger";
            for (uint32_t j = g.first; j < g.first + g.count; ++j)
                expectSameRotation(shared.joints[j], (fromB ? b : a).joints[j]);
        }
    }
    // The two users' left arms differ, so the test above could tell them apart.
    const size_t upper = joint(pose(e, "userA"), "LeftUpperArm");
    EXPECT_GT(core::angleBetween(pose(e, "userA").joints[upper], pose(e, "userB").joints[upper]), 0.2f);
}

TEST(Examples, FourDoppelgangersStandOnARingFacingTheCentre) {
    auto e = load("doppelgangers_ring.toml");
    step(e, 30);
    const Pose& user = pose(e, "user");
    std::vector<Vec3> positions;
    for (int i = 0; i < 4; ++i) {
        const Pose& body = pose(e, "body" + std::to_string(i));
        positions.push_back(body.anchorPosition);
        EXPECT_NEAR(glm::length(body.anchorPosition), 1.5f, 1e-4f);
        // Facing (+Z of the anchor) points at the centre.
        const Vec3 facing = body.anchorRotation * Vec3{0, 0, 1};
        expectNear(facing, -glm::normalize(body.anchorPosition));
        for (size_t j = 0; j < body.jointCount(); ++j) expectSameRotation(body.joints[j], user.joints[j]);
    }
    for (int i = 0; i < 4; ++i) {
        const Vec3 a = positions[static_cast<size_t>(i)];
        const Vec3 b = positions[static_cast<size_t>((i + 1) % 4)];
        EXPECT_NEAR(std::acos(glm::dot(a, b) / (1.5f * 1.5f)), glm::radians(90.0f), 1e-3f);
    }
}

TEST(Examples, MirroredSelfIsTheReflectionAcrossTheMirrorPlane) {
    auto e = load("mirrored_self.toml");
    for (uint64_t f = 0; f < 270; f += 13) {
        step(e, f);
        const Pose& user = pose(e, "user");
        const Pose& image = pose(e, "reflection");
        const auto wu = world(user);
        const auto wi = world(image);
        // The image's left hand is where the user's right hand appears in the mirror z = 1.5.
        for (const char* side : {"Hand", "LowerArm", "IndexTip"}) {
            const std::string left = std::string("Left") + side;
            const std::string right = std::string("Right") + side;
            const Vec3 p = wu[joint(user, right)].position;
            expectNear(wi[joint(image, left)].position, Vec3{p.x, p.y, 3.0f - p.z});
            const Vec3 q = wu[joint(user, left)].position;
            expectNear(wi[joint(image, right)].position, Vec3{q.x, q.y, 3.0f - q.z});
        }
        // Left arm rotations are the right arm's with y and z negated.
        const Quat r = user.joints[joint(user, "RightUpperArm")];
        expectSameRotation(image.joints[joint(image, "LeftUpperArm")], Quat{r.w, r.x, -r.y, -r.z});
    }
}

TEST(Examples, DelayedSelfLagsByTheConfiguredTime) {
    auto e = load("delayed_self.toml");
    const double delaySeconds = 0.5;
    const auto lagFrames = static_cast<uint64_t>(std::llround(delaySeconds * e.rateHz));  // 45 at 90 Hz
    std::vector<Pose> history;
    for (uint64_t f = 0; f < 200; ++f) {
        step(e, f);
        history.push_back(pose(e, "user"));
        const Pose& delayed = pose(e, "delayed");
        const Pose& expected = history[f >= lagFrames ? f - lagFrames : 0];
        for (size_t j = 0; j < delayed.jointCount(); ++j) expectSameRotation(delayed.joints[j], expected.joints[j], 2e-3f);
        // The body beside the user is the delayed body moved 1.2 m to the user's left.
        expectNear(pose(e, "beside").anchorPosition, delayed.anchorPosition + Vec3{1.2f, 0, 0});
    }
    // The motion really changed over the lag, so the comparison above is meaningful.
    const size_t elbow = joint(history[0], "RightLowerArm");
    EXPECT_GT(core::angleBetween(history[100].joints[elbow], history[100 - lagFrames].joints[elbow]), 0.2f);
}

TEST(Examples, ExtraArmsFollowUserBAndRideOnUserAsChest) {
    auto e = load("extra_arms.toml");
    for (uint64_t f = 0; f < 360; f += 17) {
        step(e, f);
        const Pose& b = pose(e, "userB");
        const Pose& body = pose(e, "body");
        const Pose& a = pose(e, "userA");
        for (size_t j = 0; j < body.jointCount(); ++j) expectSameRotation(body.joints[j], a.joints[j]);
        const auto wb = world(body);
        const Transform chest = wb[joint(body, "UpperChest")];
        for (const std::string side : {"Left", "Right"}) {
            const Pose& extra = pose(e, "extra" + side);
            for (const std::string part : {"UpperArm", "LowerArm", "Hand", "IndexProximal"})
                expectSameRotation(extra.joints[joint(extra, side + part)], b.joints[joint(b, side + part)]);
            const float sx = side == "Left" ? 1.0f : -1.0f;
            expectNear(extra.anchorPosition, core::transformPoint(chest, Vec3{sx * 0.06f, -0.04f, 0.05f}));
            expectSameRotation(extra.anchorRotation, chest.rotation);
        }
    }
}

TEST(Examples, ArmOnlyAvatarCopiesTheUsersLeftArm) {
    auto e = load("arm_only.toml");
    for (uint64_t f = 0; f < 200; f += 9) {
        step(e, f);
        const Pose& user = pose(e, "user");
        const Pose& arm = pose(e, "arm");
        ASSERT_EQ(arm.jointCount(), 24u);
        for (size_t j = 0; j < arm.jointCount(); ++j)
            expectSameRotation(arm.joints[j], user.joints[joint(user, arm.layout->jointName(j))]);
        // Same bone lengths: the hand sits at the same place relative to the shoulder root.
        const auto wu = world(user);
        const auto wa = world(arm);
        const Transform userShoulder = wu[joint(user, "LeftShoulder")];
        const Transform armShoulder = wa[joint(arm, "LeftShoulder")];
        const Vec3 inUser = core::transformPoint(core::inverse(userShoulder), wu[joint(user, "LeftIndexTip")].position);
        const Vec3 inArm = core::transformPoint(core::inverse(armShoulder), wa[joint(arm, "LeftIndexTip")].position);
        expectNear(inArm, inUser);
    }
}

TEST(Examples, TailCreatureTakesBodyFromUserAndTailFromSway) {
    auto e = load("tail_creature.toml");
    step(e, 40);
    const Pose& user = pose(e, "user");
    const Pose& sway = pose(e, "tailMotion");
    const Pose& creature = pose(e, "creature");
    ASSERT_EQ(creature.jointCount(), 69u);
    for (size_t j = 0; j < user.jointCount(); ++j) expectSameRotation(creature.joints[j], user.joints[j]);
    for (size_t j = user.jointCount(); j < creature.jointCount(); ++j) expectSameRotation(creature.joints[j], sway.joints[j]);
    EXPECT_GT(core::angleBetween(creature.joints[joint(creature, "Tail1")], core::kIdentityQuat), 0.1f);
}

TEST(Examples, GhostsAreForTheExperimenterAndTheSpectatorFollowsTheTrackedUser) {
    // coembodiment_weighted: the users' translucent ghosts are drawn for the spectator only, so the
    // participant does not look out through the inside of a ghost's head; the fused body is everywhere.
    auto e = load("coembodiment_weighted.toml");
    int ghosts = 0;
    for (const config::AvatarSpec& a : e.avatars) {
        if (a.tint[3] < 1.0f) {
            ++ghosts;
            EXPECT_FALSE(a.views.eyes) << a.pose;
            EXPECT_FALSE(a.views.mirror) << a.pose;
            EXPECT_TRUE(a.views.spectator) << a.pose;
        } else {
            EXPECT_TRUE(a.views.eyes && a.views.spectator) << a.pose;
        }
    }
    EXPECT_EQ(ghosts, 2);
    // Every example with a headset user whose body is tracked keeps the spectator on that user.
    for (const char* file : {"coembodiment_weighted.toml", "tracked_mirror.toml"}) {
        auto x = load(file);
        EXPECT_EQ(x.scene.spectatorFollow, "A") << file;
    }
}
