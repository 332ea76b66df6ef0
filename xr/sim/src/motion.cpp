#include "motion.hpp"

#include "posesynth/core/file_read.hpp"

#include "posesynth/avatars/bvh_humanoid.hpp"
#include "posesynth/ik/full_body.hpp"

#include <glm/gtc/quaternion.hpp>
#include <glm/mat3x3.hpp>
#include <toml++/toml.h>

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

std::string where(const std::string& file, const toml::source_region& region) {
    return file + ":" + std::to_string(region.begin.line) + ": ";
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

struct Parser {
    std::string file;
    std::string error;

    bool fail(const toml::source_region& region, const std::string& message) {
        if (error.empty()) error = where(file, region) + message;
        return false;
    }

    bool number(const toml::node& node, const std::string& field, double& out) {
        if (auto v = node.value<double>()) {
            out = *v;
            if (!std::isfinite(out)) return fail(node.source(), field + ": must be a finite number");
            return true;
        }
        return fail(node.source(), field + ": expected a number");
    }

    bool vector(const toml::node& node, const std::string& field, size_t n, float* out) {
        const toml::array* arr = node.as_array();
        if (!arr || arr->size() != n)
            return fail(node.source(), field + ": expected an array of " + std::to_string(n) + " numbers");
        for (size_t i = 0; i < n; ++i) {
            double v = 0.0;
            if (!number(*arr->get(i), field + "[" + std::to_string(i) + "]", v)) return false;
            out[i] = static_cast<float>(v);
        }
        return true;
    }

    bool keyTime(const toml::table& key, const std::string& field, double previous, bool first, double& t) {
        const toml::node* node = key.get("t");
        if (!node) return fail(key.source(), field + ".t: missing");
        if (!number(*node, field + ".t", t)) return false;
        if (t < 0.0) return fail(node->source(), field + ".t: must be >= 0");
        if (!first && t <= previous)
            return fail(node->source(), field + ".t: must be greater than the previous key's t");
        return true;
    }

    bool checkKeys(const toml::table& key, const std::string& field, std::initializer_list<std::string_view> allowed) {
        for (auto&& [name, value] : key) {
            if (std::find(allowed.begin(), allowed.end(), name.str()) == allowed.end())
                return fail(value.source(), field + "." + std::string(name.str()) + ": unknown field");
        }
        return true;
    }

    // Returns the entry's keys array (and the device/hand name), or null after failing.
    const toml::array* entry(const toml::node& node, const std::string& field, std::string& name) {
        const toml::table* table = node.as_table();
        if (!table) {
            fail(node.source(), field + ": expected a table");
            return nullptr;
        }
        for (auto&& [k, v] : *table) {
            if (k.str() != "name" && k.str() != "keys") {
                fail(v.source(), field + "." + std::string(k.str()) + ": unknown field");
                return nullptr;
            }
        }
        const toml::node* n = table->get("name");
        if (!n || !n->is_string()) {
            fail(n ? n->source() : table->source(), field + ".name: expected a string");
            return nullptr;
        }
        name = n->value<std::string>().value();
        const toml::node* k = table->get("keys");
        if (!k || !k->is_array() || k->as_array()->empty()) {
            fail(k ? k->source() : table->source(), field + " \"" + name + "\": keys: expected a non-empty array of tables");
            return nullptr;
        }
        return k->as_array();
    }
};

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

core::Result<MotionSource> MotionSource::parseToml(std::string_view text, const std::string& sourceName) {
    toml::table root;
    try {
        root = toml::parse(text, sourceName);
    } catch (const toml::parse_error& e) {
        return core::Result<MotionSource>::failure(sourceName + ":" + std::to_string(e.source().begin.line) + ": " +
                                                   std::string(e.description()));
    }
    Parser p{sourceName, {}};
    MotionSource m;
    m.description_ = sourceName;
    auto failed = [&]() { return core::Result<MotionSource>::failure(p.error); };

    for (auto&& [k, v] : root) {
        const std::string_view key = k.str();
        if (key != "version" && key != "loop" && key != "bvh" && key != "device" && key != "input" && key != "hand") {
            p.fail(v.source(), std::string(key) + ": unknown top-level field (expected version, loop, bvh, device, input, hand)");
            return failed();
        }
    }
    const toml::node* version = root.get("version");
    if (!version) return core::Result<MotionSource>::failure(sourceName + ":1: version: missing (expected version = 1)");
    if (version->value<int64_t>() != 1) {
        p.fail(version->source(), "version: must be 1");
        return failed();
    }
    if (const toml::node* loop = root.get("loop")) {
        if (!loop->is_boolean()) {
            p.fail(loop->source(), "loop: expected true or false");
            return failed();
        }
        m.loop_ = loop->value<bool>().value();
    }

    if (const toml::node* bvh = root.get("bvh")) {
        // A BVH clip for the body; [[device]] tables below replace single devices of it.
        if (!bvh->is_string()) {
            p.fail(bvh->source(), "bvh: expected a path to a .bvh clip");
            return failed();
        }
        std::filesystem::path clip = bvh->value<std::string>().value();
        if (clip.is_relative()) clip = std::filesystem::path(sourceName).parent_path() / clip;
        auto body = loadBvh(clip.string());
        if (!body) {
            p.fail(bvh->source(), "bvh: " + body.message());
            return failed();
        }
        const bool loop = m.loop_;
        m = std::move(body.value());
        m.loop_ = loop;
        m.description_ = sourceName;
    }

    if (const toml::node* devices = root.get("device")) {
        const toml::array* arr = devices->as_array();
        if (!arr) {
            p.fail(devices->source(), "device: expected [[device]] tables");
            return failed();
        }
        std::array<bool, core::kBindPointCount> seen{};
        for (size_t di = 0; di < arr->size(); ++di) {
            const std::string field = "device[" + std::to_string(di) + "]";
            std::string name;
            const toml::array* keys = p.entry(*arr->get(di), field, name);
            if (!keys) return failed();
            const auto device = deviceFromName(name);
            if (!device) {
                p.fail(arr->get(di)->as_table()->get("name")->source(),
                       "device \"" + name + "\": unknown device name (" + deviceNameList() + ")");
                return failed();
            }
            if (seen[static_cast<size_t>(*device)]) {
                p.fail(arr->get(di)->source(), "device \"" + name + "\": listed twice");
                return failed();
            }
            seen[static_cast<size_t>(*device)] = true;
            std::vector<PoseKey> track;
            for (size_t ki = 0; ki < keys->size(); ++ki) {
                const std::string kf = "device \"" + name + "\": keys[" + std::to_string(ki) + "]";
                const toml::table* key = keys->get(ki)->as_table();
                if (!key) {
                    p.fail(keys->get(ki)->source(), kf + ": expected an inline table { t = ..., position = [...] }");
                    return failed();
                }
                if (!p.checkKeys(*key, kf, {"t", "position", "rotation", "euler", "tracked"})) return failed();
                PoseKey out;
                if (!p.keyTime(*key, kf, track.empty() ? 0.0 : track.back().t, track.empty(), out.t)) return failed();
                const toml::node* pos = key->get("position");
                if (!pos) {
                    p.fail(key->source(), kf + ".position: missing");
                    return failed();
                }
                float v[4];
                if (!p.vector(*pos, kf + ".position", 3, v)) return failed();
                out.pose.position = {v[0], v[1], v[2]};
                const toml::node* rot = key->get("rotation");
                const toml::node* euler = key->get("euler");
                if (rot && euler) {
                    p.fail(euler->source(), kf + ".euler: give either rotation or euler, not both");
                    return failed();
                }
                if (rot) {
                    if (!p.vector(*rot, kf + ".rotation", 4, v)) return failed();
                    const float len = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2] + v[3] * v[3]);
                    if (len < 1e-6f) {
                        p.fail(rot->source(), kf + ".rotation: zero quaternion (expected w, x, y, z)");
                        return failed();
                    }
                    out.pose.rotation = core::Quat{v[0] / len, v[1] / len, v[2] / len, v[3] / len};
                } else if (euler) {
                    if (!p.vector(*euler, kf + ".euler", 3, v)) return failed();
                    out.pose.rotation = core::quatFromEulerDegrees({v[0], v[1], v[2]});
                }
                if (const toml::node* tracked = key->get("tracked")) {
                    if (!tracked->is_boolean()) {
                        p.fail(tracked->source(), kf + ".tracked: expected true or false");
                        return failed();
                    }
                    out.tracked = tracked->value<bool>().value();
                }
                track.push_back(out);
            }
            m.tracks_[static_cast<size_t>(*device)] = std::move(track);
            m.present_[static_cast<size_t>(*device)] = true;
        }
    }

    auto handIndex = [&](const toml::node& entryNode, const std::string& kind, const std::string& name) -> int {
        if (name == "left_hand") return 0;
        if (name == "right_hand") return 1;
        p.fail(entryNode.as_table()->get("name")->source(),
               kind + " \"" + name + "\": name must be left_hand or right_hand");
        return -1;
    };

    if (const toml::node* inputs = root.get("input")) {
        const toml::array* arr = inputs->as_array();
        if (!arr) {
            p.fail(inputs->source(), "input: expected [[input]] tables");
            return failed();
        }
        for (size_t ii = 0; ii < arr->size(); ++ii) {
            std::string name;
            const toml::array* keys = p.entry(*arr->get(ii), "input[" + std::to_string(ii) + "]", name);
            if (!keys) return failed();
            const int hand = handIndex(*arr->get(ii), "input", name);
            if (hand < 0) return failed();
            auto& track = m.inputs_[static_cast<size_t>(hand)];
            if (!track.empty()) {
                p.fail(arr->get(ii)->source(), "input \"" + name + "\": listed twice");
                return failed();
            }
            InputSample last;
            for (size_t ki = 0; ki < keys->size(); ++ki) {
                const std::string kf = "input \"" + name + "\": keys[" + std::to_string(ki) + "]";
                const toml::table* key = keys->get(ki)->as_table();
                if (!key) {
                    p.fail(keys->get(ki)->source(), kf + ": expected an inline table { t = ..., trigger = ... }");
                    return failed();
                }
                if (!p.checkKeys(*key, kf,
                                 {"t", "trigger", "squeeze", "thumbstick", "a", "b", "x", "y", "menu", "thumbstick_click"}))
                    return failed();
                InputKey out;
                if (!p.keyTime(*key, kf, track.empty() ? 0.0 : track.back().t, track.empty(), out.t)) return failed();
                out.value = last;
                auto unit = [&](const char* fieldName, float& dst, float lo) {
                    const toml::node* n = key->get(fieldName);
                    if (!n) return true;
                    double v = 0.0;
                    if (!p.number(*n, kf + "." + fieldName, v)) return false;
                    if (v < lo || v > 1.0)
                        return p.fail(n->source(), kf + "." + fieldName + ": must be in [" + (lo < 0 ? "-1" : "0") + ", 1]");
                    dst = static_cast<float>(v);
                    return true;
                };
                if (!unit("trigger", out.value.trigger, 0.0f) || !unit("squeeze", out.value.squeeze, 0.0f)) return failed();
                if (const toml::node* stick = key->get("thumbstick")) {
                    float v[2];
                    if (!p.vector(*stick, kf + ".thumbstick", 2, v)) return failed();
                    if (std::abs(v[0]) > 1.0f || std::abs(v[1]) > 1.0f) {
                        p.fail(stick->source(), kf + ".thumbstick: components must be in [-1, 1]");
                        return failed();
                    }
                    out.value.thumbstickX = v[0];
                    out.value.thumbstickY = v[1];
                }
                auto flag = [&](const char* fieldName, bool& dst) {
                    const toml::node* n = key->get(fieldName);
                    if (!n) return true;
                    if (!n->is_boolean()) return p.fail(n->source(), kf + "." + fieldName + ": expected true or false");
                    dst = n->value<bool>().value();
                    return true;
                };
                if (!flag("a", out.value.a) || !flag("b", out.value.b) || !flag("x", out.value.x) ||
                    !flag("y", out.value.y) || !flag("menu", out.value.menu) ||
                    !flag("thumbstick_click", out.value.thumbstickClick))
                    return failed();
                last = out.value;
                track.push_back(out);
            }
        }
    }

    if (const toml::node* hands = root.get("hand")) {
        const toml::array* arr = hands->as_array();
        if (!arr) {
            p.fail(hands->source(), "hand: expected [[hand]] tables");
            return failed();
        }
        for (size_t hi = 0; hi < arr->size(); ++hi) {
            std::string name;
            const toml::array* keys = p.entry(*arr->get(hi), "hand[" + std::to_string(hi) + "]", name);
            if (!keys) return failed();
            const int hand = handIndex(*arr->get(hi), "hand", name);
            if (hand < 0) return failed();
            auto& track = m.curls_[static_cast<size_t>(hand)];
            if (!track.empty()) {
                p.fail(arr->get(hi)->source(), "hand \"" + name + "\": listed twice");
                return failed();
            }
            for (size_t ki = 0; ki < keys->size(); ++ki) {
                const std::string kf = "hand \"" + name + "\": keys[" + std::to_string(ki) + "]";
                const toml::table* key = keys->get(ki)->as_table();
                if (!key) {
                    p.fail(keys->get(ki)->source(), kf + ": expected an inline table { t = ..., curl = ... }");
                    return failed();
                }
                if (!p.checkKeys(*key, kf, {"t", "curl", "joints"})) return failed();
                CurlKey out;
                if (!p.keyTime(*key, kf, track.empty() ? 0.0 : track.back().t, track.empty(), out.t)) return failed();
                const toml::node* c = key->get("curl");
                const toml::node* j = key->get("joints");
                if (!c && !j) {
                    p.fail(key->source(), kf + ": give curl or joints");
                    return failed();
                }
                if (c && j) {
                    p.fail(j->source(), kf + ".joints: give either curl or joints, not both");
                    return failed();
                }
                if (c) {
                    double v = 0.0;
                    if (!p.number(*c, kf + ".curl", v)) return failed();
                    if (v < 0.0 || v > 1.0) {
                        p.fail(c->source(), kf + ".curl: must be in [0, 1]");
                        return failed();
                    }
                    out.curl = static_cast<float>(v);
                    std::array<core::Transform, kHandJointCount> procedural;
                    std::array<float, kHandJointCount> radii;
                    proceduralHand(hand, out.curl, core::Transform{}, procedural, radii);
                    for (size_t i = 0; i < kHandJointCount; ++i) out.joints[i] = procedural[i].position;
                } else {
                    const toml::array* arr2 = j->as_array();
                    if (!arr2 || arr2->size() != kHandJointCount) {
                        p.fail(j->source(), kf + ".joints: expected 26 positions [x, y, z] (XR_EXT_hand_tracking order, grip frame)");
                        return failed();
                    }
                    for (size_t i = 0; i < kHandJointCount; ++i) {
                        float v[3];
                        if (!p.vector(*arr2->get(i), kf + ".joints[" + std::to_string(i) + "]", 3, v)) return failed();
                        out.joints[i] = {v[0], v[1], v[2]};
                    }
                    out.curl = -1.0f;
                    m.explicitJoints_[static_cast<size_t>(hand)] = true;
                }
                track.push_back(out);
            }
        }
    }
    m.updateDuration();
    return m;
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
