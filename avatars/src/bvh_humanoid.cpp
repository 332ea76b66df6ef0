#include "posesynth/avatars/bvh_humanoid.hpp"

#include <glm/geometric.hpp>
#include <glm/gtc/quaternion.hpp>

#include <algorithm>
#include <array>
#include <cassert>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <map>
#include <sstream>

namespace posesynth::avatars {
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

using Scheme = HumanoidNamingScheme;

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

// CMU and Mixamo name their limbs alike: LeftShoulder, LeftArm, LeftForeArm, LeftUpLeg, ...
void addCmuStyleLimbs(Scheme& s) {
    addSided(s, "Shoulder", {"%Shoulder"});
    addSided(s, "UpperArm", {"%Arm"});
    addSided(s, "LowerArm", {"%ForeArm"});
    addSided(s, "Hand", {"%Hand"});
    addSided(s, "UpperLeg", {"%UpLeg"});
    addSided(s, "LowerLeg", {"%Leg"});
    addSided(s, "Foot", {"%Foot"});
    addSided(s, "Toes", {"%ToeBase", "%Toe"});
}

}  // namespace

const std::vector<HumanoidNamingScheme>& humanoidNamingSchemes() {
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
            s.candidates["Neck"] = {"Neck1", "Neck"};  // see bvh_humanoid.hpp
            s.candidates["Head"] = {"Head"};
            addCmuStyleLimbs(s);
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
            addCmuStyleLimbs(s);
            // Rows only the glTF mapping uses (the BVH mapping compares the 22 mappable joints).
            addSided(s, "ToesEnd", {"%Toe_End"});
            const char* parts[] = {"Proximal", "Intermediate", "Distal", "Tip"};
            const char* thumb[] = {"Metacarpal", "Proximal", "Distal", "Tip"};
            for (int k = 0; k < 4; ++k) {
                const std::string n = std::to_string(k + 1);
                addSided(s, std::string("Thumb") + thumb[k], {"%HandThumb" + n});
                addSided(s, std::string("Index") + parts[k], {"%HandIndex" + n});
                addSided(s, std::string("Middle") + parts[k], {"%HandMiddle" + n});
                addSided(s, std::string("Ring") + parts[k], {"%HandRing" + n});
                addSided(s, std::string("Little") + parts[k], {"%HandPinky" + n});
            }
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

namespace {

const std::vector<Scheme>& schemes() { return humanoidNamingSchemes(); }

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

bool isBvhAncestor(const BvhClip& clip, int ancestor, int joint) {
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

core::Result<SkeletonMapping> mapSkeleton(const BvhClip& clip) {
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

std::vector<Transform> restWorldTransforms(const BvhClip& clip) {
    std::vector<Transform> world(clip.joints.size());
    for (size_t j = 0; j < clip.joints.size(); ++j) {
        const Transform local{clip.joints[j].offset * clip.unitsToMetres, core::kIdentityQuat};
        const int parent = clip.joints[j].parent;
        world[j] = parent >= 0 ? world[static_cast<size_t>(parent)] * local : local;
    }
    return world;
}

UnitsChoice chooseUnits(const BvhClip& clip, const SkeletonMapping& mapping, float overrideMetresPerUnit) {
    if (overrideMetresPerUnit > 0.0f)
        return {overrideMetresPerUnit, "given: " + formatFloat(overrideMetresPerUnit, 6) + " m/unit"};
    BvhClip unitClip;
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

Facing detectFacing(const BvhClip& clip, const SkeletonMapping& mapping) {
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

bool startsWithRestFrame(const BvhClip& clip) {
    if (clip.frameCount < 3) return false;
    const auto f0 = clip.frameValues(0), f1 = clip.frameValues(1), f2 = clip.frameValues(2);
    bool whole0 = true, whole1 = true;
    float jump01 = 0.0f, jump12 = 0.0f;
    size_t c = 0;
    for (const BvhJoint& joint : clip.joints)
        for (const Channel ch : joint.channels) {
            if (isRotation(ch)) {
                whole0 = whole0 && std::fabs(f0[c] - std::round(f0[c])) < 1e-4f;
                whole1 = whole1 && std::fabs(f1[c] - std::round(f1[c])) < 1e-4f;
                jump01 = std::max(jump01, std::fabs(f0[c] - f1[c]));
                jump12 = std::max(jump12, std::fabs(f1[c] - f2[c]));
            }
            ++c;
        }
    return whole0 && !whole1 && jump01 > kRestFrameJumpDegrees && jump01 > 10.0f * jump12;
}

namespace {

// Drops the first frames of the clip per PrepareOptions::skipFrames; false when none would be left.
bool skipFirstFrames(BvhClip& clip, int skipFrames, PreparedClip& p) {
    if (skipFrames < 0) {
        if (!startsWithRestFrame(clip)) return true;
        p.skippedFrames = 1;
        p.skippedWhy = "a rest-pose frame (whole-number angles, then a jump; detected)";
    } else if (skipFrames > 0) {
        p.skippedFrames = static_cast<size_t>(skipFrames);
        p.skippedWhy = "skip_frames = " + std::to_string(skipFrames);
    }
    if (p.skippedFrames == 0) return true;
    if (p.skippedFrames >= clip.frameCount) return false;
    clip.values.erase(clip.values.begin(),
                      clip.values.begin() + static_cast<std::ptrdiff_t>(p.skippedFrames * clip.channelCount));
    clip.frameCount -= p.skippedFrames;
    return true;
}

// The lowest foot/toe joint over every frame (file units times unitsToMetres).
float lowestFoot(const BvhClip& clip, const std::vector<int>& feet) {
    std::vector<Transform> world(clip.joints.size());
    float lowest = std::numeric_limits<float>::max();
    for (size_t f = 0; f < clip.frameCount; ++f) {
        clip.worldTransforms(f, world);
        for (const int b : feet) lowest = std::min(lowest, world[static_cast<size_t>(b)].position.y);
    }
    return lowest;
}

// The rest position of a layout joint the clip lacks: an unmapped link of a chain (e.g. UpperChest
// of a Biovision clip) lies on the line from its nearest mapped ancestor to the first mapped joint
// down its first-child chain, at the fraction of the default lengths; other unmapped joints keep
// their default offsets.
Vec3 unmappedRestPosition(const core::PoseLayout& humanoid, const SkeletonMapping& mapping, size_t j,
                          const std::vector<Vec3>& restPos, const std::vector<Vec3>& defaults,
                          const std::function<Vec3(size_t)>& mappedAt) {
    const size_t n = humanoid.jointCount();
    const int32_t parent = humanoid.parent(j);
    const Vec3 parentPos = parent >= 0 ? restPos[static_cast<size_t>(parent)] : Vec3{0.0f};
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
        if (mapping.bvhJoint[c] >= 0) {
            descendant = next;
            break;
        }
    }
    const int ancestor = nearestAncestor(humanoid, j, [&](size_t k) { return mapping.bvhJoint[k] >= 0; });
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
        return a + (mappedAt(static_cast<size_t>(descendant)) - a) * t;
    }
    return parentPos + defaults[j];
}

}  // namespace

core::Result<PreparedClip> prepareClip(BvhClip clip, std::string name, const PrepareOptions& options) {
    auto fail = [&](const std::string& why) { return core::Result<PreparedClip>::failure(name + ": " + why); };
    if (clip.frameCount == 0) return fail("clip has no frames");
    PreparedClip p;
    if (!skipFirstFrames(clip, options.skipFrames, p))
        return fail("skip_frames = " + std::to_string(options.skipFrames) + " leaves none of its " +
                    std::to_string(clip.frameCount) + " frames");
    core::Result<SkeletonMapping> mapping = mapSkeleton(clip);
    if (!mapping) return fail(mapping.message());

    p.name = name;  // copied: every later failure still names the clip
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
        restPos[j] = unmappedRestPosition(humanoid, p.mapping, j, restPos, defaults, mappedAt);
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

    // Ground: the lowest foot/toe joint over the whole clip (skipped frames excluded) at the sole height.
    const float lowest = lowestFoot(clip, feet);
    if (!std::isfinite(lowest)) return fail("non-finite foot positions");
    p.groundShift = p.soleHeight - lowest;
    p.clip = std::move(clip);
    return p;
}

core::Result<PreparedClip> loadAndPrepare(const std::string& path, const PrepareOptions& options) {
    core::Result<BvhClip> clip = loadBvhFile(path);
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
            // A joint the clip lacks (e.g. an UpperChest) rides rigidly on its parent, as it
            // would on an avatar posed by the clip.
            const int32_t parent = prepared.layout->parent(j);
            const Transform p = parent == core::PoseLayout::kRoot ? Transform{} : out[static_cast<size_t>(parent)];
            out[j] = Transform{p.position + p.rotation * prepared.layout->restOffset(j), p.rotation};
            continue;
        }
        const Transform& w = scratch.bvhWorld[static_cast<size_t>(b)];
        const Quat aligned =
            yaw * w.rotation * glm::conjugate(prepared.restWorldRotation[static_cast<size_t>(b)]) * yawInv;
        out[j] = Transform{yaw * w.position + shift, glm::normalize(aligned)};
    }
}

}  // namespace posesynth::avatars
