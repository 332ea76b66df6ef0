#include "motion.hpp"

#include "posesynth/core/file_read.hpp"

#include "posesynth/avatars/bvh_humanoid.hpp"
#include "posesynth/ik/full_body.hpp"

#include <glm/gtc/quaternion.hpp>
#include <glm/mat3x3.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace posesynth::xrsim {
namespace {

// "head, left_hand, ...": the device names motion files may use, for messages.
std::string deviceNameList() {
    std::string out;
    for (const core::BodySite& site : core::kBodySites)
        if (site.hasOwnDevice()) out += (out.empty() ? "" : ", ") + std::string(site.snakeName);
    return out;
}

// Index of the last key with key.t <= t (0 if t precedes every key).
template <class Key>
size_t keyBefore(const std::vector<Key>& keys, double t) {
    auto it = std::upper_bound(keys.begin(), keys.end(), t, [](double v, const Key& k) { return v < k.t; });
    return it == keys.begin() ? 0 : static_cast<size_t>(it - keys.begin()) - 1;
}

template <class Key>
float fraction(const std::vector<Key>& keys, size_t i, double t) {
    if (i + 1 >= keys.size() || t <= keys[i].t) return 0.0f;
    const double span = keys[i + 1].t - keys[i].t;
    return static_cast<float>(std::clamp((t - keys[i].t) / span, 0.0, 1.0));
}

}  // namespace

std::optional<core::BindPoint> deviceFromName(std::string_view name) {
    const auto point = core::bindFromSnakeName(name);
    if (!point || !core::bodySite(*point).hasOwnDevice()) return std::nullopt;
    return point;
}

MotionSource::MotionSource() {
    setTrack(core::BindPoint::Head, {PoseKey{0.0, {{0.0f, 1.6f, 0.0f}, core::kIdentityQuat}, true}});
    setTrack(core::BindPoint::LeftHand, {PoseKey{0.0, {{-0.2f, 0.85f, 0.0f}, core::kIdentityQuat}, true}});
    setTrack(core::BindPoint::RightHand, {PoseKey{0.0, {{0.2f, 0.85f, 0.0f}, core::kIdentityQuat}, true}});
    description_ = "neutral standing pose";
}

void MotionSource::setTrack(core::BindPoint d, std::vector<PoseKey> keys) {
    tracks_[static_cast<size_t>(d)] = std::move(keys);
    present_[static_cast<size_t>(d)] = !tracks_[static_cast<size_t>(d)].empty();
    updateDuration();
}

void MotionSource::updateDuration() {
    duration_ = 0.0;
    for (const auto& t : tracks_)
        if (!t.empty()) duration_ = std::max(duration_, t.back().t);
    for (const auto& t : inputs_)
        if (!t.empty()) duration_ = std::max(duration_, t.back().t);
    for (const auto& t : curls_)
        if (!t.empty()) duration_ = std::max(duration_, t.back().t);
}

double MotionSource::wrap(double t) const {
    if (!loop_ || duration_ <= 0.0) return t;
    double w = std::fmod(t, duration_);
    if (w < 0.0) w += duration_;
    return w;
}

DeviceSample MotionSource::sample(core::BindPoint d, double t) const {
    const auto& keys = tracks_[static_cast<size_t>(d)];
    if (keys.empty()) return {};
    t = wrap(t);
    const size_t i = keyBefore(keys, t);
    const float f = fraction(keys, i, t);
    DeviceSample s;
    s.tracked = keys[i].tracked;
    if (f <= 0.0f) {
        s.pose = keys[i].pose;
    } else {
        const PoseKey& a = keys[i];
        const PoseKey& b = keys[i + 1];
        s.pose.position = a.pose.position + (b.pose.position - a.pose.position) * f;
        s.pose.rotation = core::slerpShortest(a.pose.rotation, b.pose.rotation, f);
    }
    return s;
}

InputSample MotionSource::input(int hand, double t) const {
    const auto& keys = inputs_[static_cast<size_t>(hand)];
    if (keys.empty()) return {};
    t = wrap(t);
    const size_t i = keyBefore(keys, t);
    const float f = fraction(keys, i, t);
    InputSample s = keys[i].value;
    if (f > 0.0f) {
        const InputSample& b = keys[i + 1].value;
        s.trigger += (b.trigger - s.trigger) * f;
        s.squeeze += (b.squeeze - s.squeeze) * f;
        s.thumbstickX += (b.thumbstickX - s.thumbstickX) * f;
        s.thumbstickY += (b.thumbstickY - s.thumbstickY) * f;
    }
    return s;
}

float MotionSource::curl(int hand, double t) const {
    const auto& keys = curls_[static_cast<size_t>(hand)];
    if (keys.empty()) return kRelaxedCurl;
    t = wrap(t);
    const size_t i = keyBefore(keys, t);
    const float f = fraction(keys, i, t);
    if (f <= 0.0f) return keys[i].curl;
    return keys[i].curl + (keys[i + 1].curl - keys[i].curl) * f;
}

namespace {
core::Result<MotionSource> loadBvh(const std::string& path);
}  // namespace

void MotionSource::handJoints(int hand, double t, const core::Transform& grip,
                              std::array<core::Transform, kHandJointCount>& joints,
                              std::array<float, kHandJointCount>& radii) const {
    const size_t h = static_cast<size_t>(hand);
    if (!explicitJoints_[h]) {
        proceduralHand(hand, curl(hand, t), grip, joints, radii);
        return;
    }
    // Keys of joint positions: interpolate positions, then aim each joint's -Z at its child
    // (tips and the palm/wrist keep their bone's / the grip's orientation), +Y toward the back of the hand.
    proceduralHand(hand, kRelaxedCurl, grip, joints, radii);  // radii
    const auto& keys = curls_[h];
    t = wrap(t);
    const size_t i = keyBefore(keys, t);
    const float f = fraction(keys, i, t);
    std::array<core::Vec3, kHandJointCount> p;
    for (size_t j = 0; j < kHandJointCount; ++j)
        p[j] = f <= 0.0f ? keys[i].joints[j] : keys[i].joints[j] + (keys[i + 1].joints[j] - keys[i].joints[j]) * f;
    auto aim = [](const core::Vec3& from, const core::Vec3& to, core::Quat fallback) {
        const core::Vec3 d = to - from;
        const float len = glm::length(d);
        if (len < 1e-6f) return fallback;
        const core::Vec3 z = -d / len;
        core::Vec3 x = glm::cross(core::Vec3{0.0f, 1.0f, 0.0f}, z);
        if (glm::length(x) < 1e-6f) x = {1.0f, 0.0f, 0.0f};
        x = glm::normalize(x);
        const core::Vec3 y = glm::cross(z, x);
        return glm::normalize(glm::quat_cast(glm::mat3(x, y, z)));
    };
    std::array<core::Quat, kHandJointCount> q;
    q[0] = q[1] = core::kIdentityQuat;
    for (size_t chain = 0; chain < 5; ++chain) {
        const size_t first = chain == 0 ? 2 : 6 + (chain - 1) * 5;
        const size_t last = chain == 0 ? 5 : first + 4;  // the tip
        for (size_t j = first; j < last; ++j) q[j] = aim(p[j], p[j + 1], j == first ? core::kIdentityQuat : q[j - 1]);
        q[last] = q[last - 1];
    }
    for (size_t j = 0; j < kHandJointCount; ++j) joints[j] = grip * core::Transform{p[j], q[j]};
}

namespace {

using tomlread::Diagnostics;
using tomlread::Fields;
using tomlread::Node;

constexpr double kMaxTime = 1e9;  // seconds: far beyond any session, exact in a double

// The `t` of one key: seconds >= 0, greater than the previous valid key's. False after reporting.
bool readTime(const Node& key, Fields& f, std::optional<double>& previous, double& t) {
    const Node n = key["t"];
    if (!n.exists()) {
        f.error(key, "'t' is missing", "every key needs its time in seconds, t = 0.5");
        return false;
    }
    std::string problem;
    const auto v = tomlread::checkNumber(n, 0.0, kMaxTime, problem, "must be a number in");
    if (!v) {
        f.error(n, "'t' " + problem);
        return false;
    }
    if (previous && *v <= *previous) {
        f.error(n, "'t' must be greater than the previous key's t (" + tomlread::formatNumber(*previous) + ")",
                "key times increase strictly");
        return false;
    }
    previous = t = *v;
    return true;
}

// One [[device]] / [[input]] / [[hand]] table: its name (empty after an error) and keys (each a table).
struct Entry {
    std::string name;
    Node nameNode;
    std::vector<Node> keys;
};

std::vector<Entry> readEntries(const Node& root, const std::string& kind, Diagnostics& d) {
    std::vector<Entry> out;
    const Node list = root[kind];
    if (!list.exists()) return out;
    if (!list.isArray()) {
        d.error(list.location(), "'" + kind + "' must be [[" + kind + "]] tables, found " + list.typeName());
        return out;
    }
    for (size_t i = 0; i < list.size(); ++i) {
        const Node table = list.at(i);
        const std::string who = "[[" + kind + "]] " + std::to_string(i + 1);
        if (!table.isTable()) {
            d.error(table.location(), who + ": expected a table, found " + table.typeName());
            continue;
        }
        Fields f(table, who, d);
        f.known({"name", "keys"});
        Entry e;
        e.nameNode = table["name"];
        e.name = f.string("name", "");
        if (!e.nameNode.exists()) f.error(table, "'name' is missing");
        const Node keys = table["keys"];
        const std::string named = e.name.empty() ? who : kind + " \"" + e.name + "\"";
        if (!keys.isArray() || keys.size() == 0) {
            d.error(keys.exists() ? keys.location() : table.location(),
                    named + ": 'keys' must be a non-empty array of inline tables, found " +
                        (keys.isArray() ? std::string("an empty array") : keys.typeName()));
        } else {
            for (size_t k = 0; k < keys.size(); ++k) {
                const Node key = keys.at(k);
                if (key.isTable()) e.keys.push_back(key);
                else d.error(key.location(), named + " key " + std::to_string(k + 1) + ": expected an inline table { t = ... }, found " + key.typeName());
            }
        }
        out.push_back(std::move(e));
    }
    return out;
}

// "device \"head\" key 2": who a key's messages name.
std::string keyWho(const std::string& kind, const std::string& name, size_t k) {
    return kind + " \"" + name + "\" key " + std::to_string(k + 1);
}

// 0 left, 1 right for an [[input]] or [[hand]] name seen for the first time; -1 after reporting.
int handOf(const Entry& e, const std::string& kind, std::array<bool, 2>& seen, Diagnostics& d) {
    if (e.name.empty()) return -1;  // already reported
    const auto point = core::bindFromSnakeName(e.name);
    if (!point || core::bodySite(*point).kind != core::SiteKind::Grip) {
        d.error(e.nameNode.location(), kind + " \"" + e.name + "\": name must be left_hand or right_hand");
        return -1;
    }
    const int hand = core::bodySite(*point).hand;
    if (seen[static_cast<size_t>(hand)]) {
        d.error(e.nameNode.location(), kind + " \"" + e.name + "\": listed twice");
        return -1;
    }
    seen[static_cast<size_t>(hand)] = true;
    return hand;
}

}  // namespace

core::Result<MotionSource> MotionSource::parseToml(std::string_view text, const std::string& sourceName) {
    Diagnostics d;
    auto m = parseToml(text, sourceName, d);
    if (!m) return core::Result<MotionSource>::failure(d.formatAll());
    return std::move(*m);
}

std::optional<MotionSource> MotionSource::parseToml(std::string_view text, const std::string& sourceName,
                                                    tomlread::Diagnostics& d) {
    const size_t errorsBefore = d.errorCount();
    const auto document = tomlread::parse(text, sourceName, d, "see xr/sim/README.md for the motion file format");
    if (!document) return std::nullopt;
    const Node root = document->root();
    MotionSource m;
    m.description_ = sourceName;

    Fields top(root, "motion file", d);
    top.known({"version", "loop", "bvh", "device", "input", "hand"});
    const Node version = root["version"];
    if (!version.exists()) d.error({sourceName, 1, 1}, "motion file: 'version' is missing", "the first line: version = 1");
    else if (version.asNumber() != 1.0)
        top.error(version, "'version' must be 1, found " +
                               (version.isNumber() ? tomlread::formatNumber(*version.asNumber()) : version.typeName()));
    m.loop_ = top.boolean("loop", false);

    if (const Node bvh = root["bvh"]; bvh.exists()) {
        // A BVH clip for the body; [[device]] tables below replace single devices of it.
        const std::string path = top.string("bvh", "");
        if (!path.empty()) {
            std::filesystem::path clip = path;
            if (clip.is_relative()) clip = std::filesystem::path(sourceName).parent_path() / clip;
            auto body = loadBvh(clip.string());
            if (!body) {
                top.error(bvh, "'bvh': " + body.message());
            } else {
                const bool loop = m.loop_;
                m = std::move(body.value());
                m.loop_ = loop;
                m.description_ = sourceName;
            }
        }
    }

    m.readDevices(root, d);
    m.readInputs(root, d);
    m.readHands(root, d);
    if (d.errorCount() > errorsBefore) return std::nullopt;
    m.updateDuration();
    return m;
}

// [[device]]: one pose track per device name.
void MotionSource::readDevices(const tomlread::Node& root, tomlread::Diagnostics& d) {
    std::array<bool, core::kBindPointCount> seenDevice{};
    for (const Entry& e : readEntries(root, "device", d)) {
        if (e.name.empty()) continue;
        const auto device = deviceFromName(e.name);
        if (!device) {
            d.error(e.nameNode.location(), "device \"" + e.name + "\": unknown device name", "devices: " + deviceNameList());
            continue;
        }
        if (seenDevice[static_cast<size_t>(*device)]) {
            d.error(e.nameNode.location(), "device \"" + e.name + "\": listed twice");
            continue;
        }
        seenDevice[static_cast<size_t>(*device)] = true;
        std::vector<PoseKey> track;
        std::optional<double> previous;
        for (size_t k = 0; k < e.keys.size(); ++k) {
            const Node key = e.keys[k];
            Fields f(key, keyWho("device", e.name, k), d);
            f.known({"t", "position", "rotation", "tracked"}, {{"euler", "use rotation = [x, y, z] (Euler degrees)"}});
            PoseKey out;
            readTime(key, f, previous, out.t);
            if (!key["position"].exists()) f.error(key, "'position' is missing", "position = [x, y, z] in metres");
            out.pose.position = f.vec3("position", out.pose.position);
            out.pose.rotation = f.rotation("rotation", core::kIdentityQuat);
            out.tracked = f.boolean("tracked", true);
            track.push_back(out);
        }
        tracks_[static_cast<size_t>(*device)] = std::move(track);
        present_[static_cast<size_t>(*device)] = true;
    }
}

// [[input]]: controller inputs per hand; a field a key does not give keeps the previous key's value.
void MotionSource::readInputs(const tomlread::Node& root, tomlread::Diagnostics& d) {
    std::array<bool, 2> seenInput{};
    for (const Entry& e : readEntries(root, "input", d)) {
        const int hand = handOf(e, "input", seenInput, d);
        if (hand < 0) continue;
        auto& track = inputs_[static_cast<size_t>(hand)];
        InputSample last;  // a field a key does not give keeps the previous key's value
        std::optional<double> previous;
        for (size_t k = 0; k < e.keys.size(); ++k) {
            const Node key = e.keys[k];
            Fields f(key, keyWho("input", e.name, k), d);
            f.known({"t", "trigger", "squeeze", "thumbstick", "a", "b", "x", "y", "menu", "thumbstick_click"});
            InputKey out;
            readTime(key, f, previous, out.t);
            InputSample& v = out.value;
            v.trigger = static_cast<float>(f.number("trigger", last.trigger, 0.0, 1.0));
            v.squeeze = static_cast<float>(f.number("squeeze", last.squeeze, 0.0, 1.0));
            const auto stick = f.floats<2>("thumbstick", {last.thumbstickX, last.thumbstickY}, -1.0f, 1.0f);
            v.thumbstickX = stick[0];
            v.thumbstickY = stick[1];
            v.a = f.boolean("a", last.a);
            v.b = f.boolean("b", last.b);
            v.x = f.boolean("x", last.x);
            v.y = f.boolean("y", last.y);
            v.menu = f.boolean("menu", last.menu);
            v.thumbstickClick = f.boolean("thumbstick_click", last.thumbstickClick);
            last = v;
            track.push_back(out);
        }
    }
}

// [[hand]]: finger curls or explicit joint positions per hand.
void MotionSource::readHands(const tomlread::Node& root, tomlread::Diagnostics& d) {
    std::array<bool, 2> seenHand{};
    for (const Entry& e : readEntries(root, "hand", d)) {
        const int hand = handOf(e, "hand", seenHand, d);
        if (hand < 0) continue;
        auto& track = curls_[static_cast<size_t>(hand)];
        std::optional<double> previous;
        for (size_t k = 0; k < e.keys.size(); ++k) {
            const Node key = e.keys[k];
            Fields f(key, keyWho("hand", e.name, k), d);
            f.known({"t", "curl", "joints"});
            CurlKey out;
            readTime(key, f, previous, out.t);
            const Node joints = key["joints"];
            if (!key["curl"].exists() && !joints.exists()) f.error(key, "give curl or joints", "curl = 0.5 (0 open .. 1 fist)");
            if (key["curl"].exists() && joints.exists()) f.error(joints, "give either curl or joints, not both");
            if (!joints.exists()) {
                out.curl = static_cast<float>(f.number("curl", 0.0, 0.0, 1.0));
                std::array<core::Transform, kHandJointCount> procedural;
                std::array<float, kHandJointCount> radii;
                proceduralHand(hand, out.curl, core::Transform{}, procedural, radii);
                for (size_t i = 0; i < kHandJointCount; ++i) out.joints[i] = procedural[i].position;
            } else if (!joints.isArray() || joints.size() != kHandJointCount) {
                f.error(joints, "'joints' must be 26 positions [x, y, z] (XR_EXT_hand_tracking order, grip frame), found " +
                                    (joints.isArray() ? "an array of " + std::to_string(joints.size()) : joints.typeName()));
            } else {
                for (size_t i = 0; i < kHandJointCount; ++i) {
                    std::string problem;
                    if (const auto p = tomlread::checkVec3(joints.at(i), problem)) out.joints[i] = *p;
                    else f.error(joints.at(i), "'joints' element " + std::to_string(i + 1) + ": " + problem);
                }
                out.curl = -1.0f;
                explicitJoints_[static_cast<size_t>(hand)] = true;
            }
            track.push_back(out);
        }
    }
}

namespace {

core::Result<MotionSource> loadBvh(const std::string& path) {
    auto prepared = avatars::loadAndPrepare(path);
    if (!prepared) return core::Result<MotionSource>::failure(prepared.message());
    const avatars::PreparedClip& clip = prepared.value();
    if (clip.frameCount == 0) return core::Result<MotionSource>::failure(path + ": the clip has no frames");
    // The six-point set ik::devicesFromBones fills for TrackerSet::SixPoint.
    const core::BindPoint binds[] = {core::BindPoint::Head,  core::BindPoint::LeftHand, core::BindPoint::RightHand,
                                     core::BindPoint::Waist, core::BindPoint::LeftFoot, core::BindPoint::RightFoot};
    std::array<std::vector<PoseKey>, 6> tracks;
    avatars::FrameScratch scratch;
    std::vector<core::Transform> bones(clip.layout->jointCount());
    core::Rig rig;
    const ik::DeviceOffsets offsets{};
    for (size_t f = 0; f < clip.frameCount; ++f) {
        const double t = static_cast<double>(f) * clip.frameTime;
        avatars::groundTruthBones(clip, f, scratch, bones);
        ik::devicesFromBones(*clip.layout, bones, offsets, ik::TrackerSet::SixPoint, t, rig);
        for (size_t d = 0; d < 6; ++d) tracks[d].push_back(PoseKey{t, rig[binds[d]].pose, rig[binds[d]].usable()});
    }
    MotionSource m;
    for (size_t d = 0; d < 6; ++d) m.setTrack(binds[d], std::move(tracks[d]));
    return m;
}

}  // namespace

core::Result<MotionSource> MotionSource::load(const std::string& path) {
    auto endsWith = [&](std::string_view ext) {
        if (path.size() < ext.size()) return false;
        std::string tail = path.substr(path.size() - ext.size());
        std::transform(tail.begin(), tail.end(), tail.begin(), [](unsigned char c) { return std::tolower(c); });
        return tail == ext;
    };
    if (endsWith(".bvh")) return loadBvh(path);
    if (!endsWith(".toml"))
        return core::Result<MotionSource>::failure(path + ": unknown motion file type (expected .toml or .bvh)");
    auto text = core::readFileBounded(path, core::kMaxExperimentBytes, "motion file");
    if (!text) {
        std::string reason = text.message();
        if (reason.starts_with(path + ": ")) reason.erase(0, path.size() + 2);
        // The exact wording for a missing file is relied on; other reasons follow it.
        return core::Result<MotionSource>::failure(path + ": cannot open the motion file" +
                                                   (reason == "no such file" ? std::string() : " (" + reason + ")"));
    }
    return parseToml(text.value(), path);
}

void proceduralHand(int hand, float curl, const core::Transform& grip, std::array<core::Transform, kHandJointCount>& joints,
                    std::array<float, kHandJointCount>& radii) {
    // Grip frame: fingers along -Z, back of the hand +Y, the thumb toward the body's midline
    // (-X for the right hand, +X for the left). Joint -Z points along the bone toward the tip.
    const float side = hand == 0 ? 1.0f : -1.0f;  // thumb side
    curl = std::clamp(curl, 0.0f, 1.0f);
    const core::Vec3 xAxis{1.0f, 0.0f, 0.0f};
    auto local = [&](size_t index, const core::Vec3& p, const core::Quat& q, float r) {
        joints[index] = grip * core::Transform{p, q};
        radii[index] = r;
    };
    local(0, {0.0f, 0.0f, 0.0f}, core::kIdentityQuat, 0.02f);       // palm
    local(1, {0.0f, 0.0f, 0.07f}, core::kIdentityQuat, 0.025f);     // wrist
    // Fingers: base across the hand, bone lengths metacarpal..distal, flexion per joint.
    const float baseX[4] = {0.025f, 0.008f, -0.01f, -0.027f};
    const float lengths[4][4] = {{0.065f, 0.040f, 0.024f, 0.020f},
                                 {0.063f, 0.045f, 0.028f, 0.022f},
                                 {0.058f, 0.042f, 0.026f, 0.021f},
                                 {0.054f, 0.033f, 0.019f, 0.019f}};
    const float flexDeg[4] = {0.0f, 75.0f, 95.0f, 65.0f};
    for (size_t f = 0; f < 4; ++f) {
        core::Vec3 p{baseX[f] * side, 0.0f, 0.06f};
        float angle = 0.0f;
        const size_t first = 6 + f * 5;
        for (size_t b = 0; b < 5; ++b) {
            if (b < 4) angle += flexDeg[b] * curl;
            const core::Quat q = core::quatFromAxisAngle(xAxis, -angle * 3.14159265f / 180.0f);
            local(first + b, p, q, b == 4 ? 0.008f : 0.01f);
            if (b < 4) p += q * core::Vec3{0.0f, 0.0f, -lengths[f][b]};
        }
    }
    // Thumb: metacarpal, proximal, distal, tip; it swings across the palm as the hand closes.
    {
        core::Vec3 p{0.03f * side, -0.01f, 0.05f};
        const core::Quat splay = core::quatFromAxisAngle({0.0f, 1.0f, 0.0f}, side * (0.6f - 0.5f * curl));
        const float len[3] = {0.045f, 0.032f, 0.028f};
        float angle = 0.0f;
        for (size_t b = 0; b < 4; ++b) {
            if (b > 0 && b < 3) angle += 40.0f * curl;
            const core::Quat q = splay * core::quatFromAxisAngle(xAxis, -angle * 3.14159265f / 180.0f);
            local(2 + b, p, q, b == 3 ? 0.009f : 0.012f);
            if (b < 3) p += q * core::Vec3{0.0f, 0.0f, -len[b]};
        }
    }
}

}  // namespace posesynth::xrsim
