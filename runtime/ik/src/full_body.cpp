#include "posesynth/ik/full_body.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <numbers>

namespace posesynth::ik {

using core::BindPoint;
using core::Quat;
using core::Transform;
using core::Vec3;

namespace {

constexpr float kPi = std::numbers::pi_v<float>;
// How far below its estimate the pelvis may drop so that the legs reach tracked feet, and
// procedural (planted) ones: those step instead.
constexpr float kMaxPelvisDrop = 0.03f;
constexpr float kMaxPelvisDropProcedural = 0.005f;
// A pelvis more than this above its standing height stands on something raised.
constexpr float kRaisedFloorMargin = 0.05f;
// Below this fraction of the standing hips-to-ankle height the user sits rather than squats; the
// feet move forward by kSitForward times the shortfall.
constexpr float kSquatFraction = 0.4f;
constexpr float kSitForward = 2.0f;
// Spine lean from the head's tilt (up-vector components, sideways and forward) and from the
// crouch depth (per metre of head drop, growing up to kCrouchLeanFull of drop, gone by kCrouchLeanGone;
// reclining beyond).
constexpr float kTiltSideways = 1.0f;
constexpr float kTiltForward = 0.6f;
constexpr float kCrouchLean = 1.5f;
constexpr float kCrouchLeanFull = 0.4f;
constexpr float kCrouchLeanGone = 0.7f;
// Lower still the user sits on the floor, legs in front, and the spine reclines (at most this much,
// in the same units as kCrouchLean * drop).
constexpr float kSitLeanBack = 0.4f;
// Pelvis yaw from the line between the hands: weight, hand separation for full confidence (m), bound.
constexpr float kHandYawWeight = 0.85f;
constexpr float kHandYawSeparation = 0.3f;
constexpr float kHandYawMaxDegrees = 75.0f;
// Lowest estimated pelvis, as a fraction of the standing hips height (sitting on the floor).
constexpr float kMinPelvisFraction = 0.12f;

// The shortest rotation taking unit vector u to unit vector v.
Quat rotationBetween(const Vec3& u, const Vec3& v) {
    const float d = glm::dot(u, v);
    if (d < -0.99999f) {
        Vec3 axis = glm::cross(Vec3{1, 0, 0}, u);
        if (glm::dot(axis, axis) < 1e-6f) axis = glm::cross(Vec3{0, 1, 0}, u);
        return core::quatFromAxisAngle(axis, kPi);
    }
    const Vec3 c = glm::cross(u, v);
    return glm::normalize(Quat{1.0f + d, c.x, c.y, c.z});
}

Vec3 safeNormalize(const Vec3& v, const Vec3& fallback) {
    const float len = glm::length(v);
    return len > 1e-6f ? v / len : fallback;
}

Quat yawRotation(float yaw) { return core::quatFromAxisAngle({0, 1, 0}, yaw); }

// Heading (rotation about +Y) of a frame whose forward is +Z.
float yawOf(const Quat& q) {
    const Vec3 f = q * Vec3{0, 0, 1};
    if (f.x * f.x + f.z * f.z < 1e-8f) {  // looking straight up or down: use the up vector
        const Vec3 u = q * Vec3{0, 1, 0};
        return std::atan2(-u.x * (f.y > 0 ? 1.0f : -1.0f), -u.z * (f.y > 0 ? 1.0f : -1.0f));
    }
    return std::atan2(f.x, f.z);
}

float wrapAngle(float a) {
    while (a > kPi) a -= 2.0f * kPi;
    while (a < -kPi) a += 2.0f * kPi;
    return a;
}

}  // namespace

std::optional<TrackerSet> trackerSetFromPoints(int points) {
    switch (points) {
        case 3: return TrackerSet::ThreePoint;
        case 4: return TrackerSet::FourPoint;
        case 5: return TrackerSet::FivePoint;
        case 6: return TrackerSet::SixPoint;
        case 7: return TrackerSet::SevenPoint;
        default: return std::nullopt;
    }
}

std::string trackerSetName(TrackerSet set) {
    std::string name = std::to_string(set.points()) + "-point";
    if (set == TrackerSet::ThreePoint || set == TrackerSet::SixPoint || set == TrackerSet::SevenPoint) return name;
    std::string worn;
    for (const auto& [on, what] : {std::pair{set.waist, "waist"}, std::pair{set.chest, "chest"}, std::pair{set.feet, "feet"}})
        if (on) worn += (worn.empty() ? "" : ", ") + std::string(what);
    return name + " (" + worn + ")";
}

void devicesFromBones(const core::PoseLayout& layout, std::span<const Transform> bones, const DeviceOffsets& offsets,
                      TrackerSet set, double sampleTime, core::Rig& rig) {
    rig = core::Rig{};
    rig.sampleTime = sampleTime;
    auto bone = [&](std::string_view name) -> const Transform& { return bones[*layout.findJoint(name)]; };
    rig.set(BindPoint::Head, bone("Head") * offsets.head);
    rig.set(BindPoint::LeftHand, bone("LeftHand") * offsets.leftHand);
    rig.set(BindPoint::RightHand, bone("RightHand") * offsets.rightHand);
    if (set.waist) rig.set(BindPoint::Waist, bone("Hips") * offsets.waist);
    if (set.chest) rig.set(BindPoint::Chest, bone("UpperChest") * offsets.chest);
    if (set.feet) {
        rig.set(BindPoint::LeftFoot, bone("LeftFoot") * offsets.leftFoot);
        rig.set(BindPoint::RightFoot, bone("RightFoot") * offsets.rightFoot);
    }
}

core::Status FullBodySolver::setup(core::LayoutPtr layout, const SolverSettings& settings) {
    if (!layout) return core::Status::error("ik: no layout");
    settings_ = settings;
    const core::PoseLayout& l = *layout;
    std::string missing;
    auto find = [&](const std::string& name, uint32_t& out) {
        if (auto j = l.findJoint(name)) out = static_cast<uint32_t>(*j);
        else missing += (missing.empty() ? "" : ", ") + name;
    };
    find("Hips", hips_);
    find("Spine", spine_);
    find("Chest", chest_);
    find("UpperChest", upperChest_);
    find("Neck", neck_);
    find("Head", head_);
    const char* sides[2] = {"Left", "Right"};
    for (int s = 0; s < 2; ++s) {
        const std::string side = sides[s];
        find(side + "Shoulder", shoulder_[s]);
        find(side + "UpperArm", upperArm_[s]);
        find(side + "LowerArm", lowerArm_[s]);
        find(side + "Hand", hand_[s]);
        find(side + "UpperLeg", upperLeg_[s]);
        find(side + "LowerLeg", lowerLeg_[s]);
        find(side + "Foot", foot_[s]);
        find(side + "Toes", toes_[s]);
    }
    if (!missing.empty())
        return core::Status::error("ik: layout '" + l.name() + "' lacks the humanoid joints " + missing);
    // Fingers are optional (a layout without them simply has no curl).
    static const char* fingerNames[5][4] = {{"ThumbMetacarpal", "ThumbProximal", "ThumbDistal", "ThumbTip"},
                                            {"IndexProximal", "IndexIntermediate", "IndexDistal", "IndexTip"},
                                            {"MiddleProximal", "MiddleIntermediate", "MiddleDistal", "MiddleTip"},
                                            {"RingProximal", "RingIntermediate", "RingDistal", "RingTip"},
                                            {"LittleProximal", "LittleIntermediate", "LittleDistal", "LittleTip"}};
    hasFingers_ = true;
    for (int s = 0; s < 2; ++s)
        for (int f = 0; f < 5; ++f)
            for (int k = 0; k < 4; ++k) {
                const auto j = l.findJoint(std::string(sides[s]) + fingerNames[f][k]);
                if (!j) hasFingers_ = false;
                else fingers_[static_cast<size_t>(s * 5 + f)][static_cast<size_t>(k)] = static_cast<uint32_t>(*j);
            }

    layout_ = std::move(layout);
    world_.assign(layout_->jointCount(), Transform{});
    rest_ = core::Pose::rest(layout_);
    computeWorld(rest_);
    const Transform eye = world_[head_] * settings_.offsets.head;
    eyeHeight_ = eye.position.y;
    gripSpan_ = glm::length((world_[hand_[0]] * settings_.offsets.leftHand).position -
                            (world_[hand_[1]] * settings_.offsets.rightHand).position);
    hipsHeight_ = world_[hips_].position.y;
    headToHipsRest_ = world_[hips_].position - world_[head_].position;
    hipsToUpperChestRest_ = world_[upperChest_].position - world_[hips_].position;
    for (int s = 0; s < 2; ++s) {
        armLength_[s] = glm::length(world_[lowerArm_[s]].position - world_[upperArm_[s]].position) +
                        glm::length(world_[hand_[s]].position - world_[lowerArm_[s]].position);
        legLength_[s] = glm::length(world_[lowerLeg_[s]].position - world_[upperLeg_[s]].position) +
                        glm::length(world_[foot_[s]].position - world_[lowerLeg_[s]].position);
        // Procedural stance: each foot below its hip joint (a rest pose may splay the legs).
        footSide_[s] = world_[upperLeg_[s]].position - world_[hips_].position;
        footSide_[s].y = 0.0f;
    }
    ankleHeight_ = world_[foot_[0]].position.y;
    // Standing upright: the rest pose with the legs straight down (a rest pose that splays the
    // legs stands lower than its user does).
    float lift = 0.0f;
    for (int s = 0; s < 2; ++s)
        lift = std::max(lift, legLength_[s] - (world_[upperLeg_[s]].position.y - world_[foot_[s]].position.y));
    lift = std::min(lift, 0.1f * legLength_[0]);  // a rest pose that bends the legs much: trust it more
    standingHipsHeight_ = hipsHeight_ + lift;
    standingHeadHeight_ = world_[head_].position.y + lift;
    if (!(eyeHeight_ > 0.1f) || !(armLength_[0] > 1e-3f) || !(legLength_[0] > 1e-3f))
        return core::Status::error("ik: layout '" + l.name() + "' has degenerate proportions (zero-length limbs or no height)");
    reset();
    return core::Status::ok();
}

void FullBodySolver::reset() {
    memory_ = {};
    feet_ = {};
    hipsVelocity_ = Vec3{0.0f};
    havePreviousHips_ = false;
    lastTime_ = -1e30;
}

Calibration FullBodySolver::calibrateFromTPose(const core::Rig& rig) {
    Calibration c;
    const auto& head = rig[BindPoint::Head];
    const auto& l = rig[BindPoint::LeftHand];
    const auto& r = rig[BindPoint::RightHand];
    if (head.positionValid && head.pose.position.y > 0.3f) c.userEyeHeight = head.pose.position.y;
    if (l.positionValid && r.positionValid) {
        const float span = glm::length(l.pose.position - r.pose.position);
        if (span > 0.3f) c.userGripSpan = span;
    }
    return c;
}

void FullBodySolver::computeWorld(const core::Pose& pose) { core::computeWorldTransforms(pose, world_); }

void FullBodySolver::setWorldRotation(uint32_t joint, const Quat& world, core::Pose& pose) {
    const int32_t parent = layout_->parent(joint);
    const Quat parentWorld = parent == core::PoseLayout::kRoot ? pose.anchorRotation : world_[static_cast<size_t>(parent)].rotation;
    pose.joints[joint] = glm::normalize(glm::conjugate(parentWorld) * world);
    computeWorld(pose);
}

void FullBodySolver::solveTwoBone(const TwoBone& chain, const Vec3& target, const Vec3& pole, core::Pose& pose) {
    const Vec3 a = world_[chain.root].position;
    const Vec3 b = world_[chain.mid].position;
    const Vec3 c = world_[chain.end].position;
    const float l1 = glm::length(b - a);
    const float l2 = glm::length(c - b);
    if (l1 < 1e-5f || l2 < 1e-5f) return;
    const Vec3 toTarget = target - a;
    const Vec3 dir = safeNormalize(toTarget, safeNormalize(c - a, Vec3{0, -1, 0}));
    // Reachable range; a hair short of straight so the bend plane stays defined.
    const float d = std::clamp(glm::length(toTarget), std::abs(l1 - l2) + 1e-4f, (l1 + l2) * 0.9999f);
    const float cosAlpha = std::clamp((l1 * l1 + d * d - l2 * l2) / (2.0f * l1 * d), -1.0f, 1.0f);
    const float alpha = std::acos(cosAlpha);
    Vec3 bend = pole - dir * glm::dot(dir, pole);
    if (glm::dot(bend, bend) < 1e-8f) {  // pole along the reach: any perpendicular
        bend = glm::cross(dir, Vec3{1, 0, 0});
        if (glm::dot(bend, bend) < 1e-8f) bend = glm::cross(dir, Vec3{0, 0, 1});
    }
    bend = glm::normalize(bend);
    const Vec3 elbow = a + dir * (l1 * cosAlpha) + bend * (l1 * std::sin(alpha));

    const Vec3 u0 = (b - a) / l1;
    const Vec3 u1 = safeNormalize(elbow - a, u0);
    setWorldRotation(chain.root, rotationBetween(u0, u1) * world_[chain.root].rotation, pose);

    const Vec3 mid = world_[chain.mid].position;
    const Vec3 w0 = safeNormalize(world_[chain.end].position - mid, u1);
    const Vec3 w1 = safeNormalize(a + dir * d - mid, w0);
    setWorldRotation(chain.mid, rotationBetween(w0, w1) * world_[chain.mid].rotation, pose);
}

// Bends `joints` (a chain from Spine up) evenly, three passes, so that joint `end` above them
// points from Spine toward `target`.
void FullBodySolver::bendSpine(std::initializer_list<uint32_t> joints, uint32_t end, const Vec3& target, core::Pose& pose) {
    const float share = 1.0f / static_cast<float>(joints.size());
    for (int pass = 0; pass < 3; ++pass) {
        const Vec3 base = world_[spine_].position;
        const Vec3 now = world_[end].position - base;
        const Vec3 want = target - base;
        if (glm::length(now) < 1e-4f || glm::length(want) < 1e-4f) break;
        const Quat delta = rotationBetween(glm::normalize(now), glm::normalize(want));
        // Express the world correction in the hips frame, then take an equal share per joint.
        const Quat hipsWorld = world_[hips_].rotation;
        const Quat local = glm::conjugate(hipsWorld) * delta * hipsWorld;
        const Quat part = core::slerpShortest(core::kIdentityQuat, local, share);
        for (uint32_t j : joints) pose.joints[j] = glm::normalize(part * pose.joints[j]);
        computeWorld(pose);
    }
}

void FullBodySolver::stepFeet(const Transform& hips, float yaw, double time, Vec3 out[2], Quat outRotation[2]) {
    const Quat heading = yawRotation(yaw);
    Vec3 desired[2];
    float need[2] = {0.0f, 0.0f};  // how far past its step threshold each foot is (> 1: must step)
    for (int s = 0; s < 2; ++s) {
        FootState& foot = feet_[static_cast<size_t>(s)];
        // Step to where the pelvis will be half a step from now, so a walking body does not leave
        // its feet behind.
        desired[s] = hips.position + heading * footSide_[s] + hipsVelocity_ * (0.5f * settings_.stepSeconds);
        // The floor under the user: the real floor, unless the pelvis is higher than a standing
        // body's (standing on a step or a box), then below the pelvis at standing leg extension.
        const float standingDrop = standingHipsHeight_ - ankleHeight_;
        desired[s].y = ankleHeight_ + std::max(0.0f, hips.position.y - standingHipsHeight_ - kRaisedFloorMargin);
        // A pelvis too low for a squat is sitting: the feet go forward, the knees up.
        const float low = kSquatFraction * standingDrop - (hips.position.y - desired[s].y);
        if (low > 0.0f) desired[s] += heading * Vec3{0.0f, 0.0f, kSitForward * low};
        if (!foot.initialised) {
            foot.planted = desired[s];
            foot.plantedRotation = heading;
            foot.initialised = true;
        }
        if (foot.stepStart >= 0.0 && time - foot.stepStart >= settings_.stepSeconds) {  // step done
            foot.planted = foot.to;
            foot.plantedRotation = foot.toRotation;
            foot.stepStart = -1.0;
        }
        if (foot.stepStart >= 0.0) continue;
        Vec3 offset = desired[s] - foot.planted;
        // A floor change (a step up or down) counts like a horizontal offset.
        const float turned = std::abs(wrapAngle(yawOf(foot.plantedRotation) - yaw));
        // A foot the leg cannot reach even with the pelvis lowered as far as solve() allows
        // (kMaxPelvisDropProcedural) must step whatever the thresholds say.
        const Vec3 hip = hips.position + hips.rotation * layout_->restOffset(upperLeg_[s]) - Vec3{0, kMaxPelvisDropProcedural, 0};
        const float stretch = glm::length(hip - foot.planted) / (0.999f * legLength_[s]);
        need[s] = std::max({glm::length(offset) / settings_.stepDistance,
                            turned / glm::radians(settings_.stepAngleDegrees), stretch});
    }
    // One foot steps at a time: the one that needs it most.
    const bool stepping = feet_[0].stepStart >= 0.0 || feet_[1].stepStart >= 0.0;
    const int candidate = need[0] >= need[1] ? 0 : 1;
    if (!stepping && need[candidate] > 1.0f) {
        FootState& foot = feet_[static_cast<size_t>(candidate)];
        foot.from = foot.planted;
        foot.fromRotation = foot.plantedRotation;
        foot.to = desired[candidate];
        foot.toRotation = heading;
        foot.stepStart = time;
    }
    for (int s = 0; s < 2; ++s) {
        const FootState& foot = feet_[static_cast<size_t>(s)];
        if (foot.stepStart >= 0.0) {
            const float u = std::clamp(static_cast<float>((time - foot.stepStart) / settings_.stepSeconds), 0.0f, 1.0f);
            Vec3 p = foot.from + u * (foot.to - foot.from);
            p.y += 0.06f * std::sin(kPi * u);
            out[s] = p;
            outRotation[s] = core::slerpShortest(foot.fromRotation, foot.toRotation, u);
        } else {
            out[s] = foot.planted;
            outRotation[s] = foot.plantedRotation;
        }
    }
}

void FullBodySolver::retargetHand(int side, const core::HandJoints& hand, core::Pose& out) {
    // XR_EXT_hand_tracking indices of each finger's chain; our four joints per finger are the
    // first four of these, each aimed along the tracked bone toward the next.
    static constexpr uint32_t kChains[5][5] = {{2, 3, 4, 5, 5},       // thumb: metacarpal..tip
                                               {7, 8, 9, 10, 10},     // index: proximal..tip
                                               {12, 13, 14, 15, 15},  // middle
                                               {17, 18, 19, 20, 20},  // ring
                                               {22, 23, 24, 25, 25}}; // little
    for (int f = 0; f < 5; ++f) {
        const auto& ours = fingers_[static_cast<size_t>(side * 5 + f)];
        for (int k = 0; k < 3; ++k) {  // the tip joint has no bone to aim
            const uint32_t joint = ours[static_cast<size_t>(k)];
            const uint32_t child = ours[static_cast<size_t>(k + 1)];
            const Vec3 from = hand.joints[kChains[f][k]].position;
            const Vec3 to = hand.joints[kChains[f][k + 1]].position;
            const Vec3 want = safeNormalize(to - from, Vec3{0.0f});
            if (glm::dot(want, want) == 0.0f) continue;
            const Vec3 now = safeNormalize(world_[joint].rotation * layout_->restOffset(child), want);
            const Quat world = rotationBetween(now, want) * world_[joint].rotation;
            const Transform& parent = world_[static_cast<size_t>(layout_->parent(joint))];
            out.joints[joint] = glm::normalize(glm::conjugate(parent.rotation) * world);
            // Forward kinematics of just this finger's remaining joints (a full pass per joint
            // would cost 30 passes per frame).
            for (int m = k; m < 4; ++m) {
                const uint32_t j = ours[static_cast<size_t>(m)];
                const Transform& p = world_[static_cast<size_t>(layout_->parent(j))];
                world_[j].position = p.position + p.rotation * layout_->restOffset(j);
                world_[j].rotation = p.rotation * out.joints[j];
            }
        }
        out.joints[ours[3]] = core::kIdentityQuat;
    }
}

void FullBodySolver::solve(const core::Rig& rig, double time, core::Pose& out) {
    assert(out.layout && out.joints.size() == layout_->jointCount());
    if (time < lastTime_) reset();
    const double dt = time - lastTime_;
    lastTime_ = time;

    const BindSamples binds = sampleBinds(rig, time);
    const Targets targets = targetsFrom(binds);
    Transform pelvis = estimatePelvis(targets, binds);
    const Quat heading = yawRotation(yawOf(pelvis.rotation));
    const FeetTargets feet = placeFeet(targets, binds, pelvis, time, dt);
    pelvis = fitPelvisToFeet(targets, pelvis, feet);
    placeBody(pelvis, out);
    pelvis = solveSpineAndHead(targets, pelvis, out);
    solveArms(targets, binds, heading, out);
    solveLegs(targets, binds, feet, pelvis, heading, out);
    solveFingers(rig, out);
}

FullBodySolver::BindSamples FullBodySolver::sampleBinds(const core::Rig& rig, double time) {
    BindSamples out;
    auto sample = [&](BindPoint p) {
        BindMemory& m = memory_[static_cast<size_t>(p)];
        const core::TrackedPose& tp = rig[p];
        if (tp.usable()) {
            m.last = tp.pose;
            m.lastSeen = time;
            m.seen = true;
        }
        Sample& s = out.points[static_cast<size_t>(p)];
        s.fallback = 1.0f;
        if (!m.seen) return;
        s.available = true;
        s.pose = m.last;
        const double since = time - m.lastSeen;
        s.fallback = std::clamp(static_cast<float>((since - settings_.holdSeconds) / std::max(1e-3f, settings_.blendSeconds)),
                                0.0f, 1.0f);
    };
    for (BindPoint p : {BindPoint::Head, BindPoint::Chest, BindPoint::Waist, BindPoint::LeftHand, BindPoint::RightHand,
                        BindPoint::LeftFoot, BindPoint::LeftElbow, BindPoint::RightElbow, BindPoint::LeftKnee,
                        BindPoint::RightKnee})
        sample(p);
    // Feet drive the legs as a pair: the right foot's memory is updated only while the left one
    // has been seen, as it always has been (its hold time counts from then).
    if (out[BindPoint::LeftFoot].available) sample(BindPoint::RightFoot);
    return out;
}

FullBodySolver::Targets FullBodySolver::targetsFrom(const BindSamples& binds) const {
    Targets t;
    // The head holds its last pose indefinitely; never seen, it stands at eye height.
    Transform hmd{{0.0f, eyeHeight_, 0.0f}, settings_.offsets.head.rotation};
    if (binds[BindPoint::Head].available) hmd = binds[BindPoint::Head].pose;

    // Scale the user's world to the avatar's size about the point on the floor below the head.
    t.scale = settings_.calibration.userEyeHeight > 0.1f ? eyeHeight_ / settings_.calibration.userEyeHeight : 1.0f;
    t.ground = Vec3{hmd.position.x, 0.0f, hmd.position.z};
    hmd = t.scaled(hmd);
    t.headTarget = hmd * core::inverse(settings_.offsets.head);

    // A chest tracker gives the UpperChest joint's world pose. A tracker that is lost is held,
    // then its weight fades to 0 over blendSeconds (waist, chest and feet alike), blending into
    // what the solver does without it.
    const Sample& chest = binds[BindPoint::Chest];
    t.haveChest = chest.available && chest.fallback < 1.0f;
    t.chestWeight = t.haveChest ? 1.0f - chest.fallback : 0.0f;
    t.chestTarget = t.haveChest ? t.scaled(chest.pose) * core::inverse(settings_.offsets.chest) : Transform{};
    const Sample& waist = binds[BindPoint::Waist];
    const bool haveWaist = waist.available && waist.fallback < 1.0f;
    t.waistWeight = haveWaist ? 1.0f - waist.fallback : 0.0f;
    if (haveWaist) t.waistTarget = t.scaled(waist.pose) * core::inverse(settings_.offsets.waist);
    return t;
}

Transform FullBodySolver::estimatePelvis(const Targets& targets, const BindSamples& binds) const {
    const Transform& headTarget = targets.headTarget;
    auto estimateBelowHead = [&] {
        const float headYaw = yawOf(headTarget.rotation);
        const Quat heading = yawRotation(headYaw);
        // The torso (and with it the pelvis) faces square to the line between the hands more often
        // than where the head looks: turned to the side while looking ahead, a boxer's guard, a
        // body bent over with the head turned. The hand line's yaw relative to the head, weighted
        // by how far apart the hands are sideways and bounded, turns the pelvis.
        float yaw = headYaw;
        const Sample& left = binds[BindPoint::LeftHand];
        const Sample& right = binds[BindPoint::RightHand];
        if (left.available && right.available && left.fallback < 1.0f && right.fallback < 1.0f) {
            const Vec3 l = (targets.scaled(left.pose) * core::inverse(settings_.offsets.leftHand)).position;
            const Vec3 r = (targets.scaled(right.pose) * core::inverse(settings_.offsets.rightHand)).position;
            const Vec3 across = glm::conjugate(heading) * (l - r);  // head frame: +X when square
            const float separation = std::sqrt(across.x * across.x + across.z * across.z);
            if (separation > 1e-3f) {
                const float turn = std::atan2(-across.z, across.x);
                // Crossed hands (the left one right of the right one) say nothing about the torso:
                // the confidence fades from a 90 to a 135 degree turn.
                const float crossed = std::clamp((std::abs(turn) - 0.5f * kPi) / (0.25f * kPi), 0.0f, 1.0f);
                const float confidence = std::min(1.0f, separation / kHandYawSeparation) * (1.0f - crossed) *
                                         (1.0f - left.fallback) * (1.0f - right.fallback);
                yaw = headYaw + std::clamp(kHandYawWeight * confidence * turn, -glm::radians(kHandYawMaxDegrees), glm::radians(kHandYawMaxDegrees));
            }
        }
        // The spine leans the way the head tilts: looking down or tilting the head sideways usually
        // means bending over (with the head turned, the bend shows as a roll). The spine direction
        // (head to pelvis, reversed) is vertical plus the head's up-vector tilt, weighted, plus a
        // forward lean while crouching (the hips go back as the knees bend), which fades out
        // again when the head is so low that the user kneels or sits.
        const Vec3 up = glm::conjugate(heading) * (headTarget.rotation * Vec3{0, 1, 0});
        const float drop = std::max(0.0f, standingHeadHeight_ - headTarget.position.y);
        const float crouch = drop < kCrouchLeanFull
                                 ? drop
                                 : std::max(-kSitLeanBack, kCrouchLeanFull * (1.0f - (drop - kCrouchLeanFull) /
                                                                                   (kCrouchLeanGone - kCrouchLeanFull)));
        // The crouch lean is forward for the torso, which may face away from the head.
        const Vec3 crouchLean = yawRotation(yaw - headYaw) * Vec3{0.0f, 0.0f, kCrouchLean * crouch};
        const Vec3 spineUp = glm::normalize(Vec3{kTiltSideways * up.x, 1.0f, kTiltForward * up.z} + crouchLean);
        Transform hipsTarget{headTarget.position + heading * (rotationBetween(Vec3{0, 1, 0}, spineUp) * headToHipsRest_),
                             yawRotation(yaw)};
        hipsTarget.position.y = std::max(hipsTarget.position.y, kMinPelvisFraction * hipsHeight_);
        return hipsTarget;
    };
    auto belowChest = [&] {
        // The pelvis faces where the chest faces. Bending over is roughly 60 % hip flexion (the
        // pelvis tilts with the trunk) and 40 % lumbar curve, so the line from the hips to the
        // chest leans about 0.6 + 0.4 / 2 = 0.8 as far as the chest does (0.75).
        const Quat facing = yawRotation(yawOf(targets.chestTarget.rotation));
        const Quat lowerBack = core::slerpShortest(facing, targets.chestTarget.rotation, 0.75f);
        Transform hipsTarget{targets.chestTarget.position - lowerBack * hipsToUpperChestRest_, facing};
        hipsTarget.position.y = std::max(hipsTarget.position.y, kMinPelvisFraction * hipsHeight_);
        return hipsTarget;
    };
    // Moves `a` the fraction u of the way to `b` (u = 1: b).
    auto blendPelvis = [](Transform& a, const Transform& b, float u) {
        a.position += u * (b.position - a.position);
        a.rotation = core::slerpShortest(a.rotation, b.rotation, u);
    };
    const float waistWeight = targets.waistWeight;
    const float chestWeight = targets.chestWeight;
    Transform hipsTarget = waistWeight < 1.0f && chestWeight < 1.0f ? estimateBelowHead() : Transform{};
    if (waistWeight < 1.0f && chestWeight > 0.0f) blendPelvis(hipsTarget, belowChest(), chestWeight);
    if (waistWeight > 0.0f) blendPelvis(hipsTarget, targets.waistTarget, waistWeight);
    return hipsTarget;
}

FullBodySolver::FeetTargets FullBodySolver::placeFeet(const Targets& targets, const BindSamples& binds,
                                                      const Transform& pelvis, double time, double dt) {
    FeetTargets feet;
    const float yaw = yawOf(pelvis.rotation);
    const Sample& left = binds[BindPoint::LeftFoot];
    const Sample& right = binds[BindPoint::RightFoot];
    const bool haveFeet = left.available && right.available && left.fallback < 1.0f && right.fallback < 1.0f;
    feet.tracked = haveFeet;
    const float feetFallback = haveFeet ? std::max(left.fallback, right.fallback) : 1.0f;
    if (havePreviousHips_ && dt > 1e-4 && dt < 0.5) {
        Vec3 v = (pelvis.position - previousHips_) / static_cast<float>(dt);
        v.y = 0.0f;
        const float a = std::min(1.0f, static_cast<float>(dt) / 0.1f);  // ~0.1 s smoothing
        hipsVelocity_ += a * (v - hipsVelocity_);
    }
    previousHips_ = pelvis.position;
    havePreviousHips_ = true;
    Vec3 trackedPos[2];
    Quat trackedRot[2];
    for (int s = 0; s < 2 && haveFeet; ++s) {
        const Transform t = targets.scaled((s == 0 ? left : right).pose) *
                            core::inverse(s == 0 ? settings_.offsets.leftFoot : settings_.offsets.rightFoot);
        trackedPos[s] = t.position;
        trackedRot[s] = t.rotation;
    }
    if (haveFeet && feetFallback == 0.0f) {
        // Tracked: the procedural feet stand where the tracked ones are, so that when the
        // trackers go they carry on (and step) from there.
        for (int s = 0; s < 2; ++s) {
            feet.position[s] = trackedPos[s];
            feet.rotation[s] = trackedRot[s];
            FootState& foot = feet_[static_cast<size_t>(s)];
            foot = FootState{};
            foot.planted = trackedPos[s];
            foot.plantedRotation = yawRotation(yawOf(trackedRot[s]));
            foot.initialised = true;
        }
    } else {
        stepFeet(pelvis, yaw, time, feet.position, feet.rotation);
        for (int s = 0; s < 2 && haveFeet; ++s) {  // fading trackers
            feet.position[s] = trackedPos[s] + feetFallback * (feet.position[s] - trackedPos[s]);
            feet.rotation[s] = core::slerpShortest(trackedRot[s], feet.rotation[s], feetFallback);
        }
    }
    return feet;
}

Transform FullBodySolver::fitPelvisToFeet(const Targets& targets, Transform pelvis, const FeetTargets& feet) const {
    // Without a waist tracker the pelvis is only an estimate: lower it until both legs reach their
    // feet (swaying over planted feet, or feet trackers wider than the stance).
    if (targets.waistWeight < 1.0f) {
        const float estimatedHipsY = pelvis.position.y;
        for (int s = 0; s < 2; ++s) {
            const Vec3 hip = pelvis.position + pelvis.rotation * (rest_.layout->restOffset(upperLeg_[s]));
            const Vec3 d = hip - feet.position[s];
            const float reach = legLength_[s] * 0.999f;
            const float horizontal2 = d.x * d.x + d.z * d.z;
            if (d.x * d.x + d.y * d.y + d.z * d.z > reach * reach && horizontal2 < reach * reach)
                pelvis.position.y -= d.y - std::sqrt(reach * reach - horizontal2);
        }
        // Bounded: an unreachable procedural foot steps (stepFeet) rather than dragging the body
        // down (the estimate is more often too low than too high); a tracked one may pull more.
        pelvis.position.y = std::max(pelvis.position.y, estimatedHipsY - (feet.tracked ? kMaxPelvisDrop : kMaxPelvisDropProcedural));
    }
    return pelvis;
}

void FullBodySolver::placeBody(const Transform& pelvis, core::Pose& out) {
    const Quat heading = yawRotation(yawOf(pelvis.rotation));
    out.anchorPosition = Vec3{pelvis.position.x, 0.0f, pelvis.position.z};
    out.anchorRotation = heading;
    out.pelvisOffset = glm::conjugate(heading) * (pelvis.position - out.anchorPosition) - layout_->restOffset(hips_);
    std::copy(rest_.joints.begin(), rest_.joints.end(), out.joints.begin());
    out.joints[hips_] = glm::normalize(glm::conjugate(heading) * pelvis.rotation);
    computeWorld(out);
}

Transform FullBodySolver::solveSpineAndHead(const Targets& targets, Transform pelvis, core::Pose& out) {
    // With a chest tracker, bend Spine and Chest evenly so UpperChest reaches it and takes its
    // orientation; without, bend Spine, Chest and UpperChest evenly so the neck base reaches below
    // the head.
    const Transform& headTarget = targets.headTarget;
    const bool haveChest = targets.haveChest;
    const float chestWeight = targets.chestWeight;
    const Vec3 neckTarget = headTarget.position - headTarget.rotation * layout_->restOffset(head_);
    // A fading chest tracker: its target slides to where the head-driven spine puts UpperChest.
    Transform upperChestTarget = targets.chestTarget;
    if (chestWeight > 0.0f && chestWeight < 1.0f) {
        bendSpine({spine_, chest_, upperChest_}, neck_, neckTarget, out);  // where UpperChest goes without the tracker
        const Transform& fromHead = world_[upperChest_];
        upperChestTarget.position = fromHead.position + chestWeight * (targets.chestTarget.position - fromHead.position);
        upperChestTarget.rotation = core::slerpShortest(fromHead.rotation, targets.chestTarget.rotation, chestWeight);
    }
    if (haveChest) bendSpine({spine_, chest_}, upperChest_, upperChestTarget.position, out);
    if (haveChest && targets.waistWeight < 1.0f) {
        // The estimated pelvis gives way to the tracked chest: whatever the spine could not reach
        // moves the body (as far as the pelvis is an estimate).
        const Vec3 residual = (1.0f - targets.waistWeight) * (upperChestTarget.position - world_[upperChest_].position);
        out.anchorPosition += Vec3{residual.x, 0.0f, residual.z};
        out.pelvisOffset.y += residual.y;
        pelvis.position += residual;
        computeWorld(out);
    }
    if (haveChest) setWorldRotation(upperChest_, upperChestTarget.rotation, out);
    if (!haveChest) bendSpine({spine_, chest_, upperChest_}, neck_, neckTarget, out);
    // Neck aims the head joint at its target; the head takes the HMD's orientation.
    const Vec3 from = safeNormalize(world_[head_].position - world_[neck_].position, Vec3{0, 1, 0});
    const Vec3 to = safeNormalize(headTarget.position - world_[neck_].position, from);
    setWorldRotation(neck_, rotationBetween(from, to) * world_[neck_].rotation, out);
    setWorldRotation(head_, headTarget.rotation, out);
    return pelvis;
}

void FullBodySolver::solveArms(const Targets& targets, const BindSamples& binds, const Quat& heading, core::Pose& out) {
    const float armScale = settings_.calibration.userGripSpan > 0.3f
                               ? gripSpan_ / (settings_.calibration.userGripSpan * targets.scale)
                               : 1.0f;
    for (int s = 0; s < 2; ++s) {
        const Sample& grip = binds[s == 0 ? BindPoint::LeftHand : BindPoint::RightHand];
        const Transform& offset = s == 0 ? settings_.offsets.leftHand : settings_.offsets.rightHand;
        const float side = s == 0 ? 1.0f : -1.0f;
        // Fallback: the arm hanging at the side, relative to the current shoulder.
        const Vec3 shoulderPos = world_[upperArm_[s]].position;
        const Vec3 restHand = shoulderPos + heading * Vec3{side * 0.08f, -armLength_[s] * 0.97f, 0.02f};
        Transform handTarget{restHand, heading};
        if (grip.available) {
            Transform tracked = targets.scaled(grip.pose) * core::inverse(offset);
            tracked.position = shoulderPos + armScale * (tracked.position - shoulderPos);
            handTarget.position = tracked.position + grip.fallback * (restHand - tracked.position);
            handTarget.rotation = core::slerpShortest(tracked.rotation, heading, grip.fallback);
        }
        // Shoulder lift when reaching beyond 90 % of the arm.
        const float reach = glm::length(handTarget.position - shoulderPos) / armLength_[s];
        if (reach > 0.9f) {
            const Vec3 clavicle = world_[shoulder_[s]].position;
            const Vec3 now = safeNormalize(shoulderPos - clavicle, Vec3{side, 0, 0});
            const Vec3 want = safeNormalize(handTarget.position - clavicle, now);
            const float amount = std::min(1.0f, (reach - 0.9f) / 0.3f) * 0.25f;
            const Quat lift = core::slerpShortest(core::kIdentityQuat, rotationBetween(now, want), amount);
            setWorldRotation(shoulder_[s], lift * world_[shoulder_[s]].rotation, out);
        }
        // Elbow pole: where the elbow would be with a straight wrist (the forearm continues the
        // hand's axis), blended with a natural down-back-out direction for when that is ambiguous.
        const Vec3 straightWrist = handTarget.position - handTarget.rotation * layout_->restOffset(hand_[s]);
        const Vec3 natural = heading * glm::normalize(Vec3{side * 0.45f, -1.0f, -0.35f});
        const Vec3 guess = safeNormalize(straightWrist - shoulderPos, natural);
        // Joint limit: an elbow never points up, forward and inward at once; such a guess (a
        // twisted wrist) is ignored.
        Vec3 pole = glm::dot(guess, natural) < -0.2f ? natural : guess + 0.3f * natural;
        const Sample& elbow = binds[s == 0 ? BindPoint::LeftElbow : BindPoint::RightElbow];
        if (elbow.available && elbow.fallback < 1.0f) pole = targets.scaled(elbow.pose).position - shoulderPos;
        solveTwoBone({upperArm_[s], lowerArm_[s], hand_[s]}, handTarget.position, pole, out);
        setWorldRotation(hand_[s], handTarget.rotation, out);
    }
}

void FullBodySolver::solveLegs(const Targets& targets, const BindSamples& binds, const FeetTargets& feet,
                               const Transform& pelvis, const Quat& heading, core::Pose& out) {
    for (int s = 0; s < 2; ++s) {
        // Knees point between where the foot and the pelvis face.
        Vec3 pole = feet.rotation[s] * Vec3{0.0f, 0.0f, 1.0f} + pelvis.rotation * Vec3{0.0f, 0.0f, 1.0f};
        pole.y = 0.0f;
        pole = safeNormalize(pole, heading * Vec3{0, 0, 1});
        const Sample& knee = binds[s == 0 ? BindPoint::LeftKnee : BindPoint::RightKnee];
        if (knee.available && knee.fallback < 1.0f) pole = targets.scaled(knee.pose).position - world_[upperLeg_[s]].position;
        solveTwoBone({upperLeg_[s], lowerLeg_[s], foot_[s]}, feet.position[s], pole, out);
        setWorldRotation(foot_[s], feet.rotation[s], out);
    }
}

void FullBodySolver::solveFingers(const core::Rig& rig, core::Pose& out) {
    if (!hasFingers_) return;
    for (int s = 0; s < 2; ++s) {
        const core::HandJoints& hand = rig.hands[static_cast<size_t>(s)];
        if (hand.valid) retargetHand(s, hand, out);
    }
    static constexpr float kCurlDegrees[4] = {55.0f, 80.0f, 60.0f, 0.0f};
    for (int s = 0; s < 2; ++s) {
        if (rig.hands[static_cast<size_t>(s)].valid) continue;
        const core::ControllerInput& c = rig.controllers[static_cast<size_t>(s)];
        const float side = s == 0 ? -1.0f : 1.0f;
        for (int f = 0; f < 5; ++f) {
            const float amount = std::clamp(f == 0 ? 0.5f * c.grip : (f == 1 ? c.trigger : c.grip), 0.0f, 1.0f);
            for (int k = 0; k < 4; ++k) {
                const float angle = glm::radians(kCurlDegrees[k]) * amount * side;
                const Vec3 axis = f == 0 ? Vec3{0, 1, 0} : Vec3{0, 0, 1};
                out.joints[fingers_[static_cast<size_t>(s * 5 + f)][static_cast<size_t>(k)]] = core::quatFromAxisAngle(axis, angle);
            }
        }
    }
}

}  // namespace posesynth::ik
