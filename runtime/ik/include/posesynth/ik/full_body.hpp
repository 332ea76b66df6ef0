#pragma once
// Full-body IK: a user's rig (HMD, hands, optional trackers) -> a humanoid Pose.
//
// The solver works on any layout with the humanoid's joint names (the built-in humanoid, or one
// calibrated to a person's or an avatar's proportions). Steps, all in the world (floor) frame:
//  1. bone targets = device pose * inverse(bone-to-device offset) (DeviceOffsets);
//  2. pelvis from the waist tracker, else below the chest tracker (facing its way, the line from
//     the hips to the chest leaning 0.75 as far as the chest), else estimated below the head (the rest spine length, leaning the way
//     the head tilts and forward while crouching, lowered when the head drops below standing
//     height), facing square to the line between the hands (bounded);
//  3. the spine bend spread evenly over Spine, Chest, UpperChest (with a chest tracker: over Spine
//     and Chest to put UpperChest on the tracker), then Neck and Head to the HMD;
//  4. arms: shoulder lift when reaching beyond 90 % of the arm, analytic two-bone IK with the
//     elbow on the side of a natural pole (down, back and out; or the elbow tracker), hand
//     orientation from the controller;
//  5. legs: two-bone IK to the foot trackers with the knee toward the foot's forward direction, or
//     procedural feet that stay planted and step when the pelvis moves or turns away from them
//     (onto a raised floor when the pelvis is above standing height; forward when it is too low
//     to squat: sitting);
//  6. fingers from tracked hand joints (XR_EXT_hand_tracking: each finger joint aimed along the
//     tracked bone), else from trigger (index) and grip (middle, ring, little) curl.
// Elbows and knees bend only the anatomical way (the target distance is clamped to the reachable
// range and the middle joint is placed on the pole side). Missing binds hold the last solution,
// then blend to a rest arm, the estimated pelvis, the head-driven spine or procedural feet (which
// start planted where the tracked feet were). Deterministic; allocates nothing per solve.

#include "posesynth/core/pose.hpp"
#include "posesynth/core/result.hpp"
#include "posesynth/core/rig.hpp"

#include <array>
#include <cstdint>
#include <initializer_list>
#include <optional>
#include <string>
#include <span>
#include <vector>

namespace posesynth::ik {

// Where each device sits on its bone: the device's pose in the bone's world frame (the bone frame
// is the joint's rest-aligned frame, +Z forward, +Y up, +X the body's left).
struct DeviceOffsets {
    core::Transform head{{0.0f, 0.09f, 0.10f}, core::Quat{0.0f, 0.0f, 1.0f, 0.0f}};  // eyes; view looks -Z
    core::Transform leftHand{{0.06f, -0.02f, 0.0f}, core::kIdentityQuat};   // grip in the palm
    core::Transform rightHand{{-0.06f, -0.02f, 0.0f}, core::kIdentityQuat};
    core::Transform waist{};  // on the Hips
    core::Transform chest{};  // on the UpperChest
    core::Transform leftFoot{};
    core::Transform rightFoot{};
};

struct Calibration {
    // A standing user's HMD height and the distance between the grips in a T-pose, in metres.
    // 0: use the avatar's own (no scaling). Targets are scaled to the avatar's proportions.
    float userEyeHeight = 0.0f;
    float userGripSpan = 0.0f;
};

struct SolverSettings {
    DeviceOffsets offsets;
    Calibration calibration;
    float holdSeconds = 0.5f;       // keep the last solution of a lost bind this long
    float blendSeconds = 0.5f;      // then blend to the fallback pose over this long
    float stepDistance = 0.25f;     // procedural feet step when the pelvis leaves them by this much
    float stepAngleDegrees = 35.0f; // ... or turns this far from them
    float stepSeconds = 0.25f;      // duration of one step
};

// Which devices a user wears besides the HMD and both controllers (3 points): a waist tracker (on
// the Hips), a chest tracker (on the UpperChest) and foot trackers.
struct TrackerSet {
    bool waist = false;
    bool chest = false;
    bool feet = false;
    int points() const { return 3 + int(waist) + int(chest) + 2 * int(feet); }
    bool operator==(const TrackerSet&) const = default;
    static const TrackerSet ThreePoint, FourPoint, FourPointChest, FivePoint, SixPoint, SevenPoint;
};
inline constexpr TrackerSet TrackerSet::ThreePoint{};
inline constexpr TrackerSet TrackerSet::FourPoint{true, false, false};       // + waist
inline constexpr TrackerSet TrackerSet::FourPointChest{false, true, false};  // + chest
inline constexpr TrackerSet TrackerSet::FivePoint{false, false, true};       // + feet
inline constexpr TrackerSet TrackerSet::SixPoint{true, false, true};         // + waist and feet
inline constexpr TrackerSet TrackerSet::SevenPoint{true, true, true};        // + waist, chest and feet
// The usual set for a point count: 3, 4 (waist), 5 (feet), 6 (waist, feet), 7 (waist, chest, feet);
// anything else -> nullopt.
std::optional<TrackerSet> trackerSetFromPoints(int points);
// "3-point", "4-point (waist)", "4-point (chest)", "5-point (feet)", "6-point", "7-point", and for
// the other combinations the count with the trackers, e.g. "5-point (waist, chest)".
std::string trackerSetName(TrackerSet set);

// What a tracked user's devices would report for a body whose bone world transforms are known
// (a motion-capture clip, a recorded Pose): the HMD and both grips, plus the waist and feet
// trackers that `set` includes. `bones` is indexed by the joints of `layout`, which must have the
// humanoid names. Resets `rig` first; every other bind point is left unusable.
void devicesFromBones(const core::PoseLayout& layout, std::span<const core::Transform> bones,
                      const DeviceOffsets& offsets, TrackerSet set, double sampleTime, core::Rig& rig);

// Solves one user's body. setup() once (checks the layout, allocates), then solve() per frame.
class FullBodySolver {
public:
    core::Status setup(core::LayoutPtr layout, const SolverSettings& settings);
    // Writes anchor, pelvis offset and every joint of `out` (whose layout is the setup layout).
    void solve(const core::Rig& rig, double timeSeconds, core::Pose& out);
    // Derives the calibration from a rig whose user stands in a T-pose.
    static Calibration calibrateFromTPose(const core::Rig& rig);
    void reset();
    const SolverSettings& settings() const { return settings_; }
    // Takes effect at the next solve (e.g. after calibrateFromTPose).
    void setCalibration(const Calibration& calibration) { settings_.calibration = calibration; }

    // The stages of solve(), in the order it runs them, each with its inputs and outputs spelled
    // out so that it can be run and tested alone after setup(). Only sampleBinds and placeFeet
    // keep state across frames (bind memory; foot plants and pelvis velocity); the others read
    // the solver's setup (layout, rest lengths, settings) and their arguments only.
    //
    // 1. What is tracked now, or held from a short while ago: per bind point, its last usable
    //    pose and the weight of the fallback (0: the bind itself, rising to 1 after holdSeconds
    //    over blendSeconds). `available` is false for a point never seen, or not sampled.
    struct Sample {
        bool available = false;
        core::Transform pose;
        float fallback = 1.0f;
    };
    struct BindSamples {
        std::array<Sample, core::kBindPointCount> points{};
        const Sample& operator[](core::BindPoint p) const { return points[static_cast<size_t>(p)]; }
    };
    BindSamples sampleBinds(const core::Rig& rig, double timeSeconds);

    // 2. The targets in the avatar's world: the user's world scaled to the avatar's size about the
    //    floor point below the head; the head, and the chest and waist trackers with their weights.
    struct Targets {
        float scale = 1.0f;
        core::Vec3 ground{0.0f};
        core::Transform headTarget;
        bool haveChest = false;
        float chestWeight = 0.0f;
        core::Transform chestTarget;
        float waistWeight = 0.0f;
        core::Transform waistTarget;
        core::Transform scaled(core::Transform t) const {
            t.position = ground + scale * (t.position - ground);
            return t;
        }
    };
    Targets targetsFrom(const BindSamples& binds) const;

    // 3. The pelvis (the Hips joint's world pose): the waist tracker, else below the chest
    //    tracker, else estimated below the head; fading trackers blend between them.
    core::Transform estimatePelvis(const Targets& targets, const BindSamples& binds) const;

    // 4. Foot targets: the foot trackers, else procedural feet planted below the pelvis (and
    //    stepping), blending while trackers fade. Updates the foot plants and pelvis velocity.
    struct FeetTargets {
        bool tracked = false;  // both foot trackers available and not fully faded
        core::Vec3 position[2]{};
        core::Quat rotation[2]{core::kIdentityQuat, core::kIdentityQuat};
    };
    FeetTargets placeFeet(const Targets& targets, const BindSamples& binds, const core::Transform& pelvis,
                          double timeSeconds, double dt);

    // 5. Without a waist tracker the estimated pelvis is lowered (bounded) until both legs reach
    //    their feet; returns the pelvis to use.
    core::Transform fitPelvisToFeet(const Targets& targets, core::Transform pelvis, const FeetTargets& feet) const;

    // 6. The body at rest on that pelvis: anchor below it facing its yaw, pelvis offset, the Hips
    //    rotation, every other joint at rest.
    void placeBody(const core::Transform& pelvis, core::Pose& out);

    // 7. Spine, neck and head: UpperChest to the chest tracker (its residual moves an estimated
    //    body), else the neck base below the head; the head takes the HMD's orientation. Returns
    //    the pelvis, moved with the body.
    core::Transform solveSpineAndHead(const Targets& targets, core::Transform pelvis, core::Pose& out);

    // 8. Arms to the grips (hanging at the side when lost), elbows toward elbow trackers if any.
    void solveArms(const Targets& targets, const BindSamples& binds, const core::Quat& heading, core::Pose& out);

    // 9. Legs to the foot targets, knees toward knee trackers if any.
    void solveLegs(const Targets& targets, const BindSamples& binds, const FeetTargets& feet,
                   const core::Transform& pelvis, const core::Quat& heading, core::Pose& out);

    // 10. Fingers: from tracked hand joints when a hand is tracked, else from controller curl.
    void solveFingers(const core::Rig& rig, core::Pose& out);

private:
    struct TwoBone {
        uint32_t root = 0, mid = 0, end = 0;
    };
    void computeWorld(const core::Pose& pose);
    void solveTwoBone(const TwoBone& chain, const core::Vec3& target, const core::Vec3& pole, core::Pose& pose);
    void setWorldRotation(uint32_t joint, const core::Quat& world, core::Pose& pose);
    void bendSpine(std::initializer_list<uint32_t> joints, uint32_t end, const core::Vec3& target, core::Pose& pose);
    void retargetHand(int side, const core::HandJoints& hand, core::Pose& out);
    void stepFeet(const core::Transform& hips, float yaw, double time, core::Vec3 out[2], core::Quat outRot[2]);

    core::LayoutPtr layout_;
    SolverSettings settings_;
    std::vector<core::Transform> world_;
    // joint indices
    uint32_t hips_ = 0, spine_ = 0, chest_ = 0, upperChest_ = 0, neck_ = 0, head_ = 0;
    std::array<uint32_t, 2> shoulder_{}, upperArm_{}, lowerArm_{}, hand_{}, upperLeg_{}, lowerLeg_{}, foot_{}, toes_{};
    std::array<std::array<uint32_t, 4>, 10> fingers_{};  // left thumb..little, right thumb..little
    float eyeHeight_ = 1.6f;   // avatar's standing HMD height
    float gripSpan_ = 1.6f;    // avatar's T-pose grip distance
    float hipsHeight_ = 0.95f;
    float standingHipsHeight_ = 0.95f;  // Hips and Head heights standing upright, legs straight
    float standingHeadHeight_ = 1.54f;
    core::Vec3 headToHipsRest_{0.0f};  // world rest vector from the Head joint to the Hips
    core::Vec3 hipsToUpperChestRest_{0.0f};  // ... from the Hips to the UpperChest joint
    float armLength_[2]{};
    float legLength_[2]{};
    float ankleHeight_ = 0.08f;
    core::Vec3 footSide_[2]{};  // rest horizontal offset of each ankle from the hips
    bool hasFingers_ = false;
    double lastTime_ = -1e30;
    // State across frames.
    struct BindMemory {
        core::Transform last;
        double lastSeen = -1e30;
        bool seen = false;
    };
    std::array<BindMemory, core::kBindPointCount> memory_{};
    struct FootState {
        core::Vec3 planted{0.0f};
        core::Quat plantedRotation{core::kIdentityQuat};
        core::Vec3 from{0.0f}, to{0.0f};
        core::Quat fromRotation{core::kIdentityQuat}, toRotation{core::kIdentityQuat};
        double stepStart = -1.0;
        bool initialised = false;
    };
    std::array<FootState, 2> feet_{};
    core::Vec3 previousHips_{0.0f};
    core::Vec3 hipsVelocity_{0.0f};  // horizontal, smoothed
    bool havePreviousHips_ = false;
    core::Pose rest_;
};

}  // namespace posesynth::ik
