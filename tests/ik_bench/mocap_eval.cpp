#include "mocap_eval.hpp"

#include <glm/geometric.hpp>
#include <glm/gtc/quaternion.hpp>

#include <algorithm>
#include <array>
#include <cassert>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <sstream>

namespace posesynth::ik_eval {
namespace {

using core::Quat;
using core::Transform;
using core::Vec3;

constexpr std::array<std::string_view, 22> kMappable{
    "Hips",          "Spine",         "Chest",        "UpperChest",   "Neck",          "Head",
    "LeftShoulder",  "LeftUpperArm",  "LeftLowerArm", "LeftHand",     "RightShoulder", "RightUpperArm",
    "RightLowerArm", "RightHand",     "LeftUpperLeg", "LeftLowerLeg", "LeftFoot",      "LeftToes",
    "RightUpperLeg", "RightLowerLeg", "RightFoot",    "RightToes",
};

// Without these a clip cannot drive (or be compared with) the solver.
constexpr std::array<std::string_view, 14> kRequired{
    "Hips",      "Head",         "LeftUpperArm", "LeftLowerArm", "LeftHand",      "RightUpperArm", "RightLowerArm",
    "RightHand", "LeftUpperLeg", "LeftLowerLeg", "LeftFoot",     "RightUpperLeg", "RightLowerLeg", "RightFoot",
};

struct Scheme {
    std::string name;
    std::vector<std::string> markers;  // names only this scheme uses (a tie-breaker)
    std::map<std::string, std::vector<std::string>, std::less<>> candidates;  // humanoid -> BVH names
};

// Side-dependent rows: "%" is replaced by Left/Right and "$" by l/r (Poser-style names).
std::vector<std::string> sided(const std::vector<std::string>& patterns, bool left) {
    std::vector<std::string> out;
    for (const std::string& p : patterns) {
        std::string s;
        for (const char c : p) {
            if (c == '%')
                s += left ? "Left" : "Right";
            else if (c == '$')
                s += left ? "l" : "r";
            else
                s += c;
        }
        out.push_back(s);
    }
    return out;
}

void addSided(Scheme& scheme, const std::string& humanoidSuffix, const std::vector<std::string>& patterns) {
    scheme.candidates["Left" + humanoidSuffix] = sided(patterns, true);
    scheme.candidates["Right" + humanoidSuffix] = sided(patterns, false);
}

const std::vector<Scheme>& schemes() {
    static const std::vector<Scheme> all = [] {
        std::vector<Scheme> list;
        {
            // CMU via cgspeed (and the assimp test clips): LHipJoint/LowerBack/Neck/LeftShoulder/
            // LeftFingerBase sit at zero offset from their parents.
            Scheme s{"cmu", {"LHipJoint", "RHipJoint", "LowerBack", "Neck1"}, {}};
            s.candidates["Hips"] = {"Hips"};
            s.candidates["Spine"] = {"LowerBack"};
            s.candidates["Chest"] = {"Spine"};
            s.candidates["UpperChest"] = {"Spine1"};
            s.candidates["Neck"] = {"Neck1", "Neck"};  // see mocap_eval.hpp
            s.candidates["Head"] = {"Head"};
            addSided(s, "Shoulder", {"%Shoulder"});
            addSided(s, "UpperArm", {"%Arm"});
            addSided(s, "LowerArm", {"%ForeArm"});
            addSided(s, "Hand", {"%Hand"});
            addSided(s, "UpperLeg", {"%UpLeg"});
            addSided(s, "LowerLeg", {"%Leg"});
            addSided(s, "Foot", {"%Foot"});
            addSided(s, "Toes", {"%ToeBase", "%Toe"});
            list.push_back(std::move(s));
        }
        {
            // Mixamo-like ("mixamorig:" prefixes are stripped before matching).
            Scheme s{"mixamo", {"Spine2", "LeftToe_End", "RightToe_End"}, {}};
            s.candidates["Hips"] = {"Hips"};
            s.candidates["Spine"] = {"Spine"};
            s.candidates["Chest"] = {"Spine1"};
            s.candidates["UpperChest"] = {"Spine2"};
            s.candidates["Neck"] = {"Neck"};
            s.candidates["Head"] = {"Head"};
            addSided(s, "Shoulder", {"%Shoulder"});
            addSided(s, "UpperArm", {"%Arm"});
            addSided(s, "LowerArm", {"%ForeArm"});
            addSided(s, "Hand", {"%Hand"});
            addSided(s, "UpperLeg", {"%UpLeg"});
            addSided(s, "LowerLeg", {"%Leg"});
            addSided(s, "Foot", {"%Foot"});
            addSided(s, "Toes", {"%ToeBase", "%Toe"});
            list.push_back(std::move(s));
        }
        {
            // Biovision / MotionBuilder "Collar" style (assimp's Boxing_Toes.bvh) and Poser-style
            // short names. Note "LeftShoulder" is the UPPER ARM here, the clavicle is "LeftCollar".
            Scheme s{"biovision", {"LeftCollar", "RightCollar", "Ab", "Abdomen", "lCollar", "LeftWrist"}, {}};
            s.candidates["Hips"] = {"Hips", "Hip", "Pelvis"};
            s.candidates["Spine"] = {"Ab", "Abdomen"};
            s.candidates["Chest"] = {"Chest"};
            s.candidates["UpperChest"] = {"Chest2", "UpperChest"};
            s.candidates["Neck"] = {"Neck"};
            s.candidates["Head"] = {"Head"};
            addSided(s, "Shoulder", {"%Collar", "$Collar"});
            addSided(s, "UpperArm", {"%Shoulder", "%UpArm", "%UpperArm", "$Shldr"});
            addSided(s, "LowerArm", {"%Elbow", "%LowArm", "%ForeArm", "%LowerArm", "$ForeArm"});
            addSided(s, "Hand", {"%Wrist", "%Hand", "$Hand"});
            addSided(s, "UpperLeg", {"%Hip", "%UpLeg", "%Thigh", "%UpperLeg", "$Thigh"});
            addSided(s, "LowerLeg", {"%Knee", "%LowLeg", "%Shin", "%LowerLeg", "$Shin"});
            addSided(s, "Foot", {"%Ankle", "%Foot", "$Foot"});
            addSided(s, "Toes", {"%Toes", "%Toe", "%ToeBase", "$Toe"});
            list.push_back(std::move(s));
        }
        return list;
    }();
    return all;
}

std::string lower(std::string_view s) {
    std::string out(s);
    for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return out;
}

// "mixamorig:LeftArm" -> "leftarm"
std::string normalisedName(std::string_view name) {
    const size_t colon = name.find_last_of(':');
    if (colon != std::string_view::npos) name = name.substr(colon + 1);
    return lower(name);
}

bool isBvhAncestor(const avatars::BvhClip& clip, int ancestor, int joint) {
    for (int j = clip.joints[static_cast<size_t>(joint)].parent; j >= 0; j = clip.joints[static_cast<size_t>(j)].parent)
        if (j == ancestor) return true;
    return false;
}

// Layout joint index of the nearest ancestor of `joint` for which `keep` holds, or -1.
template <class Pred>
int nearestAncestor(const core::PoseLayout& layout, size_t joint, Pred keep) {
    for (int32_t p = layout.parent(joint); p != core::PoseLayout::kRoot; p = layout.parent(static_cast<size_t>(p)))
        if (keep(static_cast<size_t>(p))) return p;
    return -1;
}

std::string formatFloat(double v, int precision) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.*f", precision, v);
    return buf;
}

size_t layoutIndex(const core::PoseLayout& layout, std::string_view name) {
    const std::optional<size_t> j = layout.findJoint(name);
    assert(j && "humanoid joint missing from the layout");
    return *j;
}

Quat yawQuat(int degrees) {
    return glm::angleAxis(glm::radians(static_cast<float>(degrees)), Vec3{0.0f, 1.0f, 0.0f});
}

// The clip's mapped foot and toe joints (BVH indices).
std::vector<int> footPoints(const SkeletonMapping& mapping) {
    std::vector<int> out;
    for (const char* name : {"LeftFoot", "RightFoot", "LeftToes", "RightToes"}) {
        const int b = mapping.bvhJointOf(name);
        if (b >= 0) out.push_back(b);
    }
    return out;
}

}  // namespace

std::span<const std::string_view> mappableJointNames() {
    return kMappable;
}

int SkeletonMapping::bvhJointOf(std::string_view humanoidName) const {
    const std::optional<size_t> j = core::humanoidLayout()->findJoint(humanoidName);
    if (!j || *j >= bvhJoint.size()) return -1;
    return bvhJoint[*j];
}

core::Result<SkeletonMapping> mapSkeleton(const avatars::BvhClip& clip) {
    const core::PoseLayout& humanoid = *core::humanoidLayout();
    std::map<std::string, int, std::less<>> byName;  // normalised name -> first non-End-Site joint
    for (size_t i = 0; i < clip.joints.size(); ++i)
        if (!clip.joints[i].endSite) byName.emplace(normalisedName(clip.joints[i].name), static_cast<int>(i));

    struct Attempt {
        SkeletonMapping mapping;
        std::vector<std::string> problems;
        int score = -1;
    };
    std::vector<Attempt> attempts;
    for (const Scheme& scheme : schemes()) {
        Attempt a;
        a.mapping.scheme = scheme.name;
        a.mapping.bvhJoint.assign(humanoid.jointCount(), -1);
        int mapped = 0;
        for (const std::string_view name : kMappable) {
            const auto it = scheme.candidates.find(name);
            if (it == scheme.candidates.end()) continue;
            for (const std::string& candidate : it->second) {
                const auto found = byName.find(lower(candidate));
                if (found == byName.end()) continue;
                // One BVH joint drives one humanoid joint.
                const bool used = std::find(a.mapping.bvhJoint.begin(), a.mapping.bvhJoint.end(), found->second) !=
                                  a.mapping.bvhJoint.end();
                if (used) continue;
                a.mapping.bvhJoint[layoutIndex(humanoid, name)] = found->second;
                ++mapped;
                break;
            }
        }
        for (const std::string_view name : kRequired)
            if (a.mapping.bvhJoint[layoutIndex(humanoid, name)] < 0) {
                const std::string missing = "no " + std::string(name);
                if (std::find(a.problems.begin(), a.problems.end(), missing) == a.problems.end())
                    a.problems.push_back(missing);
            }
        for (const std::string_view name : kMappable) {
            const size_t j = layoutIndex(humanoid, name);
            const int b = a.mapping.bvhJoint[j];
            if (b < 0) {
                a.mapping.unmapped.emplace_back(name);
                continue;
            }
            const int p = nearestAncestor(humanoid, j, [&](size_t k) { return a.mapping.bvhJoint[k] >= 0; });
            if (p >= 0 && !isBvhAncestor(clip, a.mapping.bvhJoint[static_cast<size_t>(p)], b))
                a.problems.push_back(std::string(name) + " ('" + clip.joints[static_cast<size_t>(b)].name +
                                     "') is not below " + humanoid.jointName(static_cast<size_t>(p)) + " ('" +
                                     clip.joints[static_cast<size_t>(a.mapping.bvhJoint[static_cast<size_t>(p)])].name +
                                     "') in the BVH hierarchy");
        }
        int markers = 0;
        for (const std::string& m : scheme.markers)
            if (byName.count(lower(m))) ++markers;
        a.score = mapped * 10 + std::min(markers, 9);
        attempts.push_back(std::move(a));
    }

    const Attempt* best = nullptr;
    for (const Attempt& a : attempts)
        if (a.problems.empty() && (!best || a.score > best->score)) best = &a;
    if (best) return best->mapping;

    std::string message = "skeleton does not map onto the humanoid:";
    for (const Attempt& a : attempts) {
        message += " [" + a.mapping.scheme + ": ";
        for (size_t i = 0; i < a.problems.size(); ++i) message += (i ? ", " : "") + a.problems[i];
        message += "]";
    }
    return core::Result<SkeletonMapping>::failure(message);
}

std::vector<Transform> restWorldTransforms(const avatars::BvhClip& clip) {
    std::vector<Transform> world(clip.joints.size());
    for (size_t j = 0; j < clip.joints.size(); ++j) {
        const Transform local{clip.joints[j].offset * clip.unitsToMetres, core::kIdentityQuat};
        const int parent = clip.joints[j].parent;
        world[j] = parent >= 0 ? world[static_cast<size_t>(parent)] * local : local;
    }
    return world;
}

UnitsChoice chooseUnits(const avatars::BvhClip& clip, const SkeletonMapping& mapping, float overrideMetresPerUnit) {
    if (overrideMetresPerUnit > 0.0f)
        return {overrideMetresPerUnit, "given: " + formatFloat(overrideMetresPerUnit, 6) + " m/unit"};
    avatars::BvhClip unitClip;
    unitClip.joints = clip.joints;
    unitClip.unitsToMetres = 1.0f;
    const std::vector<Transform> rest = restWorldTransforms(unitClip);
    float lowest = std::numeric_limits<float>::max();
    for (const int b : footPoints(mapping)) lowest = std::min(lowest, rest[static_cast<size_t>(b)].position.y);
    const int hips = mapping.bvhJointOf("Hips");
    const float hipUnits =
        hips >= 0 && !footPoints(mapping).empty() ? rest[static_cast<size_t>(hips)].position.y - lowest : 0.0f;

    constexpr float kPlausibleHipHeight = 0.92f;  // metres, adult
    if (mapping.scheme == "cmu") {
        const float h = hipUnits * kCmuMetresPerUnit;
        if (h > 0.5f && h < 1.4f)
            return {kCmuMetresPerUnit, "CMU standard " + formatFloat(kCmuMetresPerUnit, 6) +
                                           " m/unit (rest hip height " + formatFloat(h + kDefaultSoleHeight, 2) +
                                           " m)"};
    }
    struct Candidate {
        float metresPerUnit;
        const char* name;
    };
    constexpr std::array<Candidate, 5> candidates{
        Candidate{1.0f, "m"}, {0.01f, "cm"}, {0.001f, "mm"}, {0.0254f, "inch"}, {kCmuMetresPerUnit, "CMU 0.45 inch"}};
    if (hipUnits <= 0.0f) return {0.01f, "assumed cm (rest hip height not measurable)"};
    const Candidate* best = &candidates[0];
    float bestScore = std::numeric_limits<float>::max();
    for (const Candidate& c : candidates) {
        const float score = std::fabs(std::log(hipUnits * c.metresPerUnit / kPlausibleHipHeight));
        if (score < bestScore) {
            bestScore = score;
            best = &c;
        }
    }
    return {best->metresPerUnit, std::string("detected: ") + best->name + " (" + formatFloat(best->metresPerUnit, 6) +
                                     " m/unit, rest hip height " +
                                     formatFloat(hipUnits * best->metresPerUnit + kDefaultSoleHeight, 2) + " m)"};
}

Facing detectFacing(const avatars::BvhClip& clip, const SkeletonMapping& mapping) {
    const std::vector<Transform> rest = restWorldTransforms(clip);
    auto pos = [&](const char* name) { return rest[static_cast<size_t>(mapping.bvhJointOf(name))].position; };
    auto horizontal = [](Vec3 v) {
        v.y = 0.0f;
        const float len = glm::length(v);
        return len > 1e-9f ? v / len : Vec3{0.0f};
    };
    const Vec3 up{0.0f, 1.0f, 0.0f};
    Vec3 left =
        horizontal(pos("LeftUpperLeg") - pos("RightUpperLeg")) + horizontal(pos("LeftUpperArm") - pos("RightUpperArm"));
    Vec3 forward = horizontal(glm::cross(left, up));
    if (mapping.bvhJointOf("LeftToes") >= 0 && mapping.bvhJointOf("RightToes") >= 0) {
        const Vec3 toes =
            horizontal(horizontal(pos("LeftToes") - pos("LeftFoot")) + horizontal(pos("RightToes") - pos("RightFoot")));
        // The hips decide the side; the feet only break a tie (a skeleton whose "Left" is on its
        // right would otherwise be turned to face backwards).
        if (glm::length(forward) < 0.5f) forward = toes;
    }
    if (glm::length(forward) < 0.5f) forward = {0.0f, 0.0f, 1.0f};
    const float heading = glm::degrees(std::atan2(forward.x, forward.z));
    const int quarter = static_cast<int>(std::lround(heading / 90.0f));
    Facing f;
    f.yawDegrees = ((-quarter * 90) % 360 + 360) % 360;
    f.yaw = yawQuat(f.yawDegrees);
    f.restForward = forward;
    return f;
}

core::Result<PreparedClip> prepareClip(avatars::BvhClip clip, std::string name, const PrepareOptions& options) {
    auto fail = [&](const std::string& why) { return core::Result<PreparedClip>::failure(name + ": " + why); };
    if (clip.frameCount == 0) return fail("clip has no frames");
    core::Result<SkeletonMapping> mapping = mapSkeleton(clip);
    if (!mapping) return fail(mapping.message());

    PreparedClip p;
    p.name = std::move(name);
    p.mapping = std::move(mapping.value());
    p.units = chooseUnits(clip, p.mapping, options.metresPerUnit);
    clip.unitsToMetres = p.units.metresPerUnit;
    p.facing = detectFacing(clip, p.mapping);
    p.soleHeight = options.soleHeight;
    p.frameTime = clip.frameTime;
    p.frameCount = options.maxFrames > 0 ? std::min(options.maxFrames, clip.frameCount) : clip.frameCount;

    const std::vector<Transform> rest = restWorldTransforms(clip);
    p.restWorldRotation.resize(rest.size());
    for (size_t j = 0; j < rest.size(); ++j) p.restWorldRotation[j] = rest[j].rotation;
    const std::vector<int> feet = footPoints(p.mapping);
    const int hipsBvh = p.mapping.bvhJointOf("Hips");
    const Vec3 restHips = rest[static_cast<size_t>(hipsBvh)].position;
    float restLowest = std::numeric_limits<float>::max();
    for (const int b : feet) restLowest = std::min(restLowest, rest[static_cast<size_t>(b)].position.y);
    const float hipsHeight = restHips.y - restLowest + p.soleHeight;
    // Upright: the head well above the hips and the hips above the feet (a Z-up file fails here).
    const Vec3 restHead = rest[static_cast<size_t>(p.mapping.bvhJointOf("Head"))].position;
    const Vec3 headUp = restHead - restHips;
    if (!(headUp.y > 0.5f * glm::length(headUp)) || !(hipsHeight > 2.0f * p.soleHeight))
        return fail("rest pose is not upright with +Y up (head above hips above feet); cannot orient this clip");

    // Calibrated layout: mapped joints at the clip's rest positions (yawed, hips above the anchor).
    core::RawLayout raw = core::humanoidRawLayout();
    raw.name = "humanoid_" + p.mapping.scheme + "_calibrated";
    const core::PoseLayout& humanoid = *core::humanoidLayout();
    const size_t n = humanoid.jointCount();
    std::vector<Vec3> restPos(n, Vec3{0.0f});
    std::vector<Vec3> defaults(n, Vec3{0.0f});
    std::vector<core::RawJoint*> rawJoint(n, nullptr);
    {
        size_t flat = 0;
        for (core::RawJointGroup& g : raw.groups)
            for (core::RawJoint& j : g.joints) {
                assert(humanoid.jointName(flat) == j.name);
                rawJoint[flat] = &j;
                defaults[flat] = j.restOffset;
                ++flat;
            }
        assert(flat == n);
    }
    auto mappedAt = [&](size_t j) {
        const int b = p.mapping.bvhJoint[j];
        return p.facing.yaw * (rest[static_cast<size_t>(b)].position - restHips) + Vec3{0.0f, hipsHeight, 0.0f};
    };
    for (size_t j = 0; j < n; ++j) {
        if (p.mapping.bvhJoint[j] >= 0) {
            restPos[j] = mappedAt(j);
            continue;
        }
        const int32_t parent = humanoid.parent(j);
        const Vec3 parentPos = parent >= 0 ? restPos[static_cast<size_t>(parent)] : Vec3{0.0f};
        // An unmapped link of a chain (e.g. UpperChest of a Biovision clip) is placed on the line
        // from its nearest mapped ancestor to the first mapped joint down its first-child chain,
        // at the fraction of the default lengths; other unmapped joints keep default offsets.
        int descendant = -1;
        for (size_t c = j;;) {
            int next = -1;
            for (size_t k = c + 1; k < n; ++k)
                if (humanoid.parent(k) == static_cast<int32_t>(c)) {
                    next = static_cast<int>(k);
                    break;
                }
            if (next < 0) break;
            c = static_cast<size_t>(next);
            if (p.mapping.bvhJoint[c] >= 0) {
                descendant = next;
                break;
            }
        }
        const int ancestor = nearestAncestor(humanoid, j, [&](size_t k) { return p.mapping.bvhJoint[k] >= 0; });
        if (descendant >= 0 && ancestor >= 0) {
            float toJoint = 0.0f;
            for (size_t k = j;; k = static_cast<size_t>(humanoid.parent(k))) {
                if (static_cast<int>(k) == ancestor) break;
                toJoint += glm::length(defaults[k]);
            }
            float total = toJoint;
            for (size_t k = static_cast<size_t>(descendant); k != j; k = static_cast<size_t>(humanoid.parent(k)))
                total += glm::length(defaults[k]);
            const float t = total > 0.0f ? toJoint / total : 0.5f;
            const Vec3 a = restPos[static_cast<size_t>(ancestor)];
            restPos[j] = a + (mappedAt(static_cast<size_t>(descendant)) - a) * t;
        } else {
            restPos[j] = parentPos + defaults[j];
        }
    }
    for (size_t j = 0; j < n; ++j) {
        const int32_t parent = humanoid.parent(j);
        rawJoint[j]->restOffset = parent >= 0 ? restPos[j] - restPos[static_cast<size_t>(parent)] : restPos[j];
    }
    core::Result<core::LayoutPtr> layout = core::PoseLayoutBuilder::buildOrError(raw);
    if (!layout) return fail("calibrated layout is invalid: " + layout.message());
    p.layout = layout.value();

    for (size_t j = 0; j < n; ++j)
        if (p.mapping.bvhJoint[j] >= 0) p.evaluatedJoints.push_back(static_cast<uint32_t>(j));
    for (const uint32_t j : p.evaluatedJoints) {
        const int a = nearestAncestor(humanoid, j, [&](size_t k) { return p.mapping.bvhJoint[k] >= 0; });
        if (a < 0) continue;
        if (glm::length(restPos[j] - restPos[static_cast<size_t>(a)]) < 0.01f) continue;  // no direction
        p.bones.emplace_back(static_cast<uint32_t>(a), j);
    }

    // Ground: the lowest foot/toe joint over the whole clip at the sole height.
    std::vector<Transform> world(clip.joints.size());
    float lowest = std::numeric_limits<float>::max();
    for (size_t f = 0; f < clip.frameCount; ++f) {
        clip.worldTransforms(f, world);
        for (const int b : feet) lowest = std::min(lowest, world[static_cast<size_t>(b)].position.y);
    }
    if (!std::isfinite(lowest)) return fail("non-finite foot positions");
    p.groundShift = p.soleHeight - lowest;
    p.clip = std::move(clip);
    return p;
}

core::Result<PreparedClip> loadAndPrepare(const std::string& path, const PrepareOptions& options) {
    core::Result<avatars::BvhClip> clip = avatars::loadBvhFile(path);
    if (!clip) return core::Result<PreparedClip>::failure(clip.message());
    return prepareClip(std::move(clip.value()), path, options);
}

void groundTruthBones(const PreparedClip& prepared, size_t frame, FrameScratch& scratch, std::span<Transform> out) {
    scratch.bvhWorld.resize(prepared.clip.joints.size());
    prepared.clip.worldTransforms(frame, scratch.bvhWorld);
    const Quat yaw = prepared.facing.yaw;
    const Quat yawInv = glm::conjugate(yaw);
    const Vec3 shift{0.0f, prepared.groundShift, 0.0f};
    for (size_t j = 0; j < out.size(); ++j) {
        const int b = j < prepared.mapping.bvhJoint.size() ? prepared.mapping.bvhJoint[j] : -1;
        if (b < 0) {
            out[j] = Transform{};
            continue;
        }
        const Transform& w = scratch.bvhWorld[static_cast<size_t>(b)];
        const Quat aligned =
            yaw * w.rotation * glm::conjugate(prepared.restWorldRotation[static_cast<size_t>(b)]) * yawInv;
        out[j] = Transform{yaw * w.position + shift, glm::normalize(aligned)};
    }
}

std::string_view modeName(TrackingMode mode) {
    return mode == TrackingMode::SixPoint ? "6-point" : "3-point";
}

double mpjpeTargetCm(TrackingMode mode) {
    return mode == TrackingMode::SixPoint ? 3.0 : 10.0;
}

void fillRig(const core::PoseLayout& layout, std::span<const Transform> bones, const ik::DeviceOffsets& offsets,
             TrackingMode mode, double sampleTime, core::Rig& rig) {
    rig = core::Rig{};
    rig.sampleTime = sampleTime;
    auto bone = [&](std::string_view name) -> const Transform& { return bones[layoutIndex(layout, name)]; };
    rig.set(core::BindPoint::Head, bone("Head") * offsets.head);
    rig.set(core::BindPoint::LeftHand, bone("LeftHand") * offsets.leftHand);
    rig.set(core::BindPoint::RightHand, bone("RightHand") * offsets.rightHand);
    if (mode == TrackingMode::SixPoint) {
        rig.set(core::BindPoint::Waist, bone("Hips") * offsets.waist);
        rig.set(core::BindPoint::LeftFoot, bone("LeftFoot") * offsets.leftFoot);
        rig.set(core::BindPoint::RightFoot, bone("RightFoot") * offsets.rightFoot);
    }
}

Metrics computeMetrics(std::span<const Vec3> predicted, std::span<const Vec3> truth, size_t jointStride, size_t frames,
                       std::span<const uint32_t> joints, std::span<const std::pair<uint32_t, uint32_t>> bones,
                       double frameTime) {
    assert(predicted.size() >= frames * jointStride && truth.size() >= frames * jointStride);
    Metrics m;
    m.frames = frames;
    m.joints.assign(joints.begin(), joints.end());
    m.perJointMeanCm.assign(joints.size(), 0.0);
    m.perFrameCm.assign(frames * joints.size(), std::numeric_limits<float>::quiet_NaN());
    std::vector<char> good(frames, 1);
    for (size_t f = 0; f < frames; ++f)
        for (const uint32_t j : joints)
            if (!core::isFinite(predicted[f * jointStride + j])) good[f] = 0;

    double positionSum = 0.0, angleSum = 0.0;
    size_t goodFrames = 0, angleCount = 0;
    for (size_t f = 0; f < frames; ++f) {
        if (!good[f]) {
            ++m.nonFiniteFrames;
            continue;
        }
        ++goodFrames;
        const Vec3* p = &predicted[f * jointStride];
        const Vec3* t = &truth[f * jointStride];
        for (size_t i = 0; i < joints.size(); ++i) {
            const double e = glm::length(glm::dvec3(p[joints[i]]) - glm::dvec3(t[joints[i]])) * 100.0;
            m.perFrameCm[f * joints.size() + i] = static_cast<float>(e);
            m.perJointMeanCm[i] += e;
            positionSum += e;
        }
        for (const auto& [a, b] : bones) {
            const glm::dvec3 dp = glm::dvec3(p[b]) - glm::dvec3(p[a]);
            const glm::dvec3 dt = glm::dvec3(t[b]) - glm::dvec3(t[a]);
            angleSum += std::atan2(glm::length(glm::cross(dp, dt)), glm::dot(dp, dt));
            ++angleCount;
        }
    }
    if (goodFrames > 0 && !joints.empty()) {
        for (double& v : m.perJointMeanCm) v /= static_cast<double>(goodFrames);
        m.mpjpeCm = positionSum / static_cast<double>(goodFrames * joints.size());
    }
    if (angleCount > 0) m.mpjreDeg = glm::degrees(angleSum / static_cast<double>(angleCount));

    // Jitter: |p[t+3] - 3 p[t+2] + 3 p[t+1] - p[t]| / dt^3 over every evaluated joint.
    if (frames >= 4 && frameTime > 0.0) {
        const double dt3 = frameTime * frameTime * frameTime;
        double sumP = 0.0, sumT = 0.0;
        size_t count = 0;
        for (size_t f = 0; f + 3 < frames; ++f) {
            if (!good[f] || !good[f + 1] || !good[f + 2] || !good[f + 3]) continue;
            for (const uint32_t j : joints) {
                auto third = [&](std::span<const Vec3> s) {
                    const auto at = [&](size_t k) { return glm::dvec3(s[(f + k) * jointStride + j]); };
                    return glm::length(at(3) - 3.0 * at(2) + 3.0 * at(1) - at(0)) / dt3;
                };
                sumP += third(predicted);
                sumT += third(truth);
                ++count;
            }
        }
        if (count > 0) {
            m.jitterPredicted = sumP / static_cast<double>(count);
            m.jitterGroundTruth = sumT / static_cast<double>(count);
        }
    }
    return m;
}

Evaluation evaluateWith(const PreparedClip& prepared, TrackingMode mode, const ik::DeviceOffsets& offsets,
                        const Predictor& predictor) {
    const size_t n = prepared.layout->jointCount();
    const size_t frames = prepared.frameCount;
    std::vector<Vec3> predicted(frames * n, Vec3{0.0f});
    std::vector<Vec3> truth(frames * n, Vec3{0.0f});
    std::vector<Transform> bones(n);
    FrameScratch scratch;
    core::Rig rig;
    Evaluation ev;
    ev.mode = mode;
    double seconds = 0.0;
    for (size_t f = 0; f < frames; ++f) {
        groundTruthBones(prepared, f, scratch, bones);
        for (size_t j = 0; j < n; ++j) truth[f * n + j] = bones[j].position;
        fillRig(*prepared.layout, bones, offsets, mode, static_cast<double>(f) * prepared.frameTime, rig);
        const auto start = std::chrono::steady_clock::now();
        predictor(rig, f, std::span<Vec3>(&predicted[f * n], n));
        seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    }
    ev.solveSecondsTotal = seconds;
    ev.metrics =
        computeMetrics(predicted, truth, n, frames, prepared.evaluatedJoints, prepared.bones, prepared.frameTime);
    return ev;
}

core::Result<Evaluation> evaluateSolver(const PreparedClip& prepared, TrackingMode mode,
                                        const ik::SolverSettings& settings) {
    ik::SolverSettings s = settings;
    s.calibration = ik::Calibration{};  // the layout already has the performer's proportions
    ik::FullBodySolver solver;
    const core::Status status = solver.setup(prepared.layout, s);
    if (!status) return core::Result<Evaluation>::failure(prepared.name + ": solver setup failed: " + status.message());
    core::Pose pose = core::Pose::rest(prepared.layout);
    std::vector<Transform> world(prepared.layout->jointCount());
    return evaluateWith(prepared, mode, s.offsets, [&](const core::Rig& rig, size_t, std::span<Vec3> out) {
        solver.solve(rig, rig.sampleTime, pose);
        core::computeWorldTransforms(pose, world);
        for (size_t j = 0; j < out.size(); ++j) out[j] = world[j].position;
    });
}

std::string errorPlotSvg(const PreparedClip& prepared, const Evaluation& evaluation) {
    const Metrics& m = evaluation.metrics;
    const core::PoseLayout& layout = *prepared.layout;
    struct Series {
        std::string label;
        std::vector<size_t> columns;  // indices into m.joints
    };
    std::vector<Series> series;
    for (const core::JointGroup& g : layout.groups()) {
        Series s{g.label, {}};
        for (size_t i = 0; i < m.joints.size(); ++i)
            if (layout.groupOf(m.joints[i]) == static_cast<uint32_t>(&g - layout.groups().data()))
                s.columns.push_back(i);
        if (!s.columns.empty()) series.push_back(std::move(s));
    }
    const size_t frames = m.frames;
    const size_t cols = m.joints.size();
    auto groupValue = [&](const Series& s, size_t f) {
        double sum = 0.0;
        for (const size_t c : s.columns) sum += m.perFrameCm[f * cols + c];
        return sum / static_cast<double>(s.columns.size());
    };
    double yMax = mpjpeTargetCm(evaluation.mode);
    for (const Series& s : series)
        for (size_t f = 0; f < frames; ++f) {
            const double v = groupValue(s, f);
            if (std::isfinite(v)) yMax = std::max(yMax, v);
        }
    // A "nice" axis range and tick step (1, 2 or 5 times a power of ten, about 6 ticks).
    auto niceStep = [](double range) {
        const double raw = range / 6.0;
        const double mag = std::pow(10.0, std::floor(std::log10(raw)));
        const double r = raw / mag;
        return (r < 1.5 ? 1.0 : r < 3.5 ? 2.0 : r < 7.5 ? 5.0 : 10.0) * mag;
    };
    const double yStep = niceStep(yMax);
    yMax = std::ceil(yMax / yStep) * yStep;
    const double duration = std::max(1e-9, static_cast<double>(frames > 1 ? frames - 1 : 1) * prepared.frameTime);
    const double xStep = niceStep(duration);

    constexpr double W = 1000, H = 520, L = 70, R = 190, T = 50, B = 60;
    const double plotW = W - L - R, plotH = H - T - B;
    auto X = [&](double t) { return L + t / duration * plotW; };
    auto Y = [&](double v) { return T + plotH - std::min(v, yMax) / yMax * plotH; };
    static constexpr std::array<const char*, 8> palette{"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e",
                                                        "#9467bd", "#8c564b", "#e377c2", "#17becf"};
    auto esc = [](std::string_view s) {
        std::string out;
        for (const char c : s) {
            if (c == '&')
                out += "&amp;";
            else if (c == '<')
                out += "&lt;";
            else if (c == '>')
                out += "&gt;";
            else if (c == '"')
                out += "&quot;";
            else
                out += c;
        }
        return out;
    };
    std::ostringstream svg;
    svg << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << W << "\" height=\"" << H << "\" viewBox=\"0 0 " << W
        << ' ' << H << "\" font-family=\"sans-serif\" font-size=\"12\">\n";
    svg << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
    const size_t slash = prepared.name.find_last_of('/');
    const std::string title = slash == std::string::npos ? prepared.name : prepared.name.substr(slash + 1);
    svg << "<text x=\"" << L << "\" y=\"28\" font-size=\"15\">" << esc(title) << " \u2014 " << modeName(evaluation.mode)
        << ": per-joint-group position error (MPJPE " << formatFloat(m.mpjpeCm, 2) << " cm)</text>\n";
    // Grid, ticks and labels.
    for (double v = 0.0; v <= yMax + 1e-9; v += yStep) {
        svg << "<line x1=\"" << L << "\" y1=\"" << Y(v) << "\" x2=\"" << L + plotW << "\" y2=\"" << Y(v)
            << "\" stroke=\"#e0e0e0\"/>\n";
        svg << "<text x=\"" << L - 6 << "\" y=\"" << Y(v) + 4 << "\" text-anchor=\"end\">"
            << formatFloat(v, yStep < 1 ? 1 : 0) << "</text>\n";
    }
    for (double t = 0.0; t <= duration + 1e-9; t += xStep) {
        svg << "<line x1=\"" << X(t) << "\" y1=\"" << T + plotH << "\" x2=\"" << X(t) << "\" y2=\"" << T + plotH + 5
            << "\" stroke=\"black\"/>\n";
        svg << "<text x=\"" << X(t) << "\" y=\"" << T + plotH + 18 << "\" text-anchor=\"middle\">"
            << formatFloat(t, xStep < 1 ? 1 : 0) << "</text>\n";
    }
    svg << "<line x1=\"" << L << "\" y1=\"" << T << "\" x2=\"" << L << "\" y2=\"" << T + plotH
        << "\" stroke=\"black\"/>\n";
    svg << "<line x1=\"" << L << "\" y1=\"" << T + plotH << "\" x2=\"" << L + plotW << "\" y2=\"" << T + plotH
        << "\" stroke=\"black\"/>\n";
    svg << "<text x=\"" << L + plotW / 2 << "\" y=\"" << H - 15 << "\" text-anchor=\"middle\">time (s)</text>\n";
    svg << "<text x=\"18\" y=\"" << T + plotH / 2 << "\" text-anchor=\"middle\" transform=\"rotate(-90 18 "
        << T + plotH / 2 << ")\">position error (cm)</text>\n";
    // Target line.
    const double target = mpjpeTargetCm(evaluation.mode);
    svg << "<line x1=\"" << L << "\" y1=\"" << Y(target) << "\" x2=\"" << L + plotW << "\" y2=\"" << Y(target)
        << "\" stroke=\"black\" stroke-dasharray=\"6 4\"/>\n";
    // Polylines, at most ~2 points per horizontal pixel; a NaN frame breaks the line.
    const size_t stride = std::max<size_t>(1, frames / static_cast<size_t>(plotW * 2));
    for (size_t s = 0; s < series.size(); ++s) {
        std::string points;
        auto flush = [&] {
            if (!points.empty())
                svg << "<polyline fill=\"none\" stroke-width=\"1.2\" stroke=\"" << palette[s % palette.size()]
                    << "\" points=\"" << points << "\"/>\n";
            points.clear();
        };
        for (size_t f = 0; f < frames; f += stride) {
            const double v = groupValue(series[s], f);
            if (!std::isfinite(v)) {
                flush();
                continue;
            }
            points += formatFloat(X(static_cast<double>(f) * prepared.frameTime), 1) + "," + formatFloat(Y(v), 1) + " ";
        }
        flush();
    }
    // Legend.
    const double lx = L + plotW + 20;
    double ly = T + 10;
    for (size_t s = 0; s < series.size(); ++s, ly += 20) {
        svg << "<line x1=\"" << lx << "\" y1=\"" << ly << "\" x2=\"" << lx + 24 << "\" y2=\"" << ly << "\" stroke=\""
            << palette[s % palette.size()] << "\" stroke-width=\"2\"/>\n";
        svg << "<text x=\"" << lx + 30 << "\" y=\"" << ly + 4 << "\">" << esc(series[s].label) << "</text>\n";
    }
    svg << "<line x1=\"" << lx << "\" y1=\"" << ly << "\" x2=\"" << lx + 24 << "\" y2=\"" << ly
        << "\" stroke=\"black\" stroke-dasharray=\"6 4\"/>\n";
    svg << "<text x=\"" << lx + 30 << "\" y=\"" << ly + 4 << "\">target " << formatFloat(target, 0) << " cm</text>\n";
    svg << "</svg>\n";
    return svg.str();
}

}  // namespace posesynth::ik_eval
