// Factories of the built-in converter types: the experiment-file side of runtime/core's converters.
// docs/experiment-format.md documents each field.
#include "builtin_converters.hpp"
#include "numbers.hpp"

#include "posesynth/core/mixer.hpp"
#include "posesynth/core/remappers.hpp"

#include <cmath>

namespace posesynth::config {

namespace {

using namespace posesynth::core;

std::string labelList(const PoseLayout& layout) {
    std::string out;
    for (const JointGroup& g : layout.groups()) out += (out.empty() ? "\"" : ", \"") + g.label + "\"";
    return out;
}

// A weight in [0, 1] at `node`; reports and returns nullopt otherwise.
std::optional<double> readWeight(ConverterSpec& s, const Node& node, const std::string& what) {
    std::string problem;
    const auto w = checkNumber(node, 0.0, 1.0, problem);
    if (const auto v = node.asNumber(); !w && v && std::isfinite(*v)) problem = "is " + formatNumber(*v) + ", outside [0, 1]";
    if (!w)
        s.diagnostics().error(node.location(), "mixer '" + s.name() + "': " + what + " " + problem,
                              "weights are relative: input i contributes w_i / sum(w); use values in [0, 1]");
    return w;
}

bool isInput(const ConverterSpec& s, const std::string& name) {
    for (const std::string& in : s.inputs())
        if (in == name) return true;
    return false;
}

std::string inputList(const ConverterSpec& s) {
    std::string out;
    for (const std::string& in : s.inputs()) out += (out.empty() ? "\"" : ", \"") + in + "\"";
    return out;
}

std::unique_ptr<Converter> makeMixer(ConverterSpec& s) {
    PoseMixer::Options options;
    options.anchorInput = s.string("anchor_from", "");
    options.writeAnchor = s.boolean("write_anchor", true);
    if (!options.writeAnchor && !options.anchorInput.empty())
        s.error("anchor_from", "has no effect with write_anchor = false", "remove one of the two");
    if (!options.anchorInput.empty() && !isInput(s, options.anchorInput))
        s.error("anchor_from", "\"" + options.anchorInput + "\" is not one of the mixer's inputs", "inputs: " + inputList(s));
    auto mixer = std::make_unique<PoseMixer>(s.name(), s.inputs(), s.output(), options);

    // The mixer skips a group whose label matches but whose joint count does not; say so, since
    // that input then contributes nothing to the group.
    if (const LayoutPtr out = s.layoutOf(s.output())) {
        for (const std::string& input : s.inputs()) {
            const LayoutPtr in = s.layoutOf(input);
            if (!in || in == out) continue;
            for (const JointGroup& g : out->groups()) {
                const auto match = in->findGroup(g.label);
                if (!match || in->groups()[*match].count == g.count) continue;
                s.diagnostics().warning(s.table()["inputs"].exists() ? s.table()["inputs"].location() : s.table().location(),
                                        "mixer '" + s.name() + "': group \"" + g.label + "\" of input '" + input + "' has " +
                                            std::to_string(in->groups()[*match].count) + " joints, the output's has " +
                                            std::to_string(g.count) + "; the mixer skips it for this input",
                                        "give both layouts the same joints in this group, or rename one of the groups");
            }
        }
    }

    const Node weights = s.field("weights");
    if (weights.exists() && !weights.isTable())
        s.error("weights", "expected a table of input = weight, found " + weights.typeName(),
                "weights = { userA = 0.7, userB = 0.3 }");
    for (const std::string& input : weights.keys()) {
        if (!isInput(s, input)) {
            s.diagnostics().error(weights.keyLocation(input),
                                  "mixer '" + s.name() + "': weights name \"" + input + "\", which is not an input",
                                  "inputs: " + inputList(s));
            continue;
        }
        if (auto w = readWeight(s, weights[input], "the weight of \"" + input + "\"")) mixer->setInputWeight(input, *w);
    }

    const LayoutPtr outLayout = s.layoutOf(s.output());
    const Node groupWeights = s.field("group_weights");
    if (groupWeights.exists() && !groupWeights.isTable())
        s.error("group_weights", "expected a table of \"group label\" = { input = weight }",
                "group_weights = { \"Left Arm\" = { userA = 0.0, userB = 1.0 } }");
    for (const std::string& label : groupWeights.keys()) {
        if (outLayout && !outLayout->findGroup(label)) {
            s.diagnostics().error(groupWeights.keyLocation(label),
                                  "mixer '" + s.name() + "': output '" + s.output() + "' (layout '" + outLayout->name() +
                                      "') has no joint group \"" + label + "\"",
                                  "groups: " + labelList(*outLayout));
            continue;
        }
        const Node perInput = groupWeights[label];
        if (!perInput.isTable()) {
            s.diagnostics().error(perInput.location(), "mixer '" + s.name() + "': group_weights.\"" + label +
                                                           "\" must be a table of input = weight");
            continue;
        }
        for (const std::string& input : perInput.keys()) {
            if (!isInput(s, input)) {
                s.diagnostics().error(perInput.keyLocation(input),
                                      "mixer '" + s.name() + "': group_weights.\"" + label + "\" names \"" + input +
                                          "\", which is not an input",
                                      "inputs: " + inputList(s));
                continue;
            }
            if (auto w = readWeight(s, perInput[input], "the weight of \"" + input + "\" for \"" + label + "\""))
                mixer->setWeight(input, label, *w);
        }
    }

    const std::string solo = s.string("solo", "");
    if (!solo.empty()) {
        if (isInput(s, solo)) mixer->solo(solo);
        else s.error("solo", "\"" + solo + "\" is not one of the mixer's inputs", "inputs: " + inputList(s));
    }
    return mixer;
}

std::unique_ptr<Converter> makeMirror(ConverterSpec& s) {
    PoseMirror::Options o;
    const auto keywords = s.strings("keywords");
    if (s.has("keywords")) {
        if (keywords.size() == 2) {
            o.leftKeyword = keywords[0];
            o.rightKeyword = keywords[1];
        } else {
            s.error("keywords", "expected two strings, the left and the right keyword", "keywords = [\"Left\", \"Right\"]");
        }
    }
    const std::string axes = s.string("axes", "yz");
    o.negate = {false, false, false};
    bool axesOk = !axes.empty();
    for (char c : axes) {
        if (c < 'x' || c > 'z' || o.negate[static_cast<size_t>(c - 'x')]) axesOk = false;
        else o.negate[static_cast<size_t>(c - 'x')] = true;
    }
    if (!axesOk) s.error("axes", "\"" + axes + "\" is not a set of distinct axes among x, y, z", "humanoid: axes = \"yz\"");
    o.mirrorAnchor = s.boolean("mirror_anchor", false);
    o.planePoint = s.vec3("plane_point", o.planePoint);
    o.planeNormal = s.vec3("plane_normal", o.planeNormal);
    return std::make_unique<PoseMirror>(s.name(), s.inputs().empty() ? "" : s.inputs()[0], s.output(), o);
}

std::unique_ptr<Converter> makeDelay(ConverterSpec& s) {
    PoseDelayer::Options o;
    const bool frames = s.field("frames").exists();
    const bool ms = s.field("ms").exists();
    if (frames == ms) {
        s.error(frames ? "ms" : "frames", frames ? "give either frames or ms, not both" : "missing the delay",
                "frames = 30 (a frame count) or ms = 500 (a time, independent of the refresh rate)");
    }
    if (ms) {
        o.mode = PoseDelayer::Mode::Milliseconds;
        o.milliseconds = s.number("ms", 0.0, 0.0, 600000.0);
    } else {
        o.mode = PoseDelayer::Mode::Frames;
        o.frames = static_cast<uint32_t>(s.integer("frames", 0, 0, 1000000));
    }
    o.maxFrames = static_cast<uint32_t>(s.integer("max_frames", 0, 0, 1000000));
    o.maxMilliseconds = s.number("max_ms", 0.0, 0.0, 600000.0);
    o.maxRateHz = s.number("max_rate_hz", 240.0, 1.0, 10000.0);
    return std::make_unique<PoseDelayer>(s.name(), s.inputs().empty() ? "" : s.inputs()[0], s.output(), o);
}

std::unique_ptr<Converter> makeOffset(ConverterSpec& s) {
    PoseOffset::Options o;
    o.position = s.vec3("position", o.position);
    o.rotationDegrees = s.vec3("rotation", o.rotationDegrees);
    o.pivot = s.vec3("pivot", o.pivot);
    o.frame = s.choice("frame", "world", {"world", "anchor"}) == "anchor" ? PoseOffset::Frame::Anchor
                                                                          : PoseOffset::Frame::World;
    return std::make_unique<PoseOffset>(s.name(), s.inputs().empty() ? "" : s.inputs()[0], s.output(), o);
}

std::unique_ptr<Converter> makeCopy(ConverterSpec& s) {
    PoseCopy::Options o;
    o.groups = s.strings("groups");
    o.joints = s.strings("joints");
    o.anchor = s.boolean("anchor", false);
    o.pelvis = s.boolean("pelvis", false);
    return std::make_unique<PoseCopy>(s.name(), s.inputs().empty() ? "" : s.inputs()[0], s.output(), o);
}

std::vector<std::string> stringsAt(ConverterSpec& s, const Node& node, const std::string& what) {
    std::vector<std::string> out;
    if (!node.exists()) return out;
    if (auto one = node.asString()) return {*one};
    if (!node.isArray()) {
        s.diagnostics().error(node.location(), s.type() + " '" + s.name() + "': " + what + " must be a string array");
        return out;
    }
    for (size_t i = 0; i < node.size(); ++i) {
        if (auto str = node.at(i).asString()) out.push_back(*str);
        else s.diagnostics().error(node.at(i).location(), s.type() + " '" + s.name() + "': " + what + " must hold strings");
    }
    return out;
}

std::unique_ptr<Converter> makeRotationTransform(ConverterSpec& s) {
    std::vector<RotationTransform::Rule> rules;
    const Node list = s.field("rules");
    if (!list.isArray() || list.size() == 0)
        s.error("rules", "expected an array of rules", "rules = [ { groups = [\"Left Arm\"], a = [0, 90, 0], b = [0, 0, 0] } ]");
    for (size_t i = 0; i < list.size(); ++i) {
        const Node rule = list.at(i);
        const std::string where = "rule " + std::to_string(i + 1);
        if (!rule.isTable()) {
            s.diagnostics().error(rule.location(), "rotation_transform '" + s.name() + "': " + where + " must be a table");
            continue;
        }
        RotationTransform::Rule r;
        for (const std::string& key : rule.keys()) {
            const Node v = rule[key];
            if (key == "groups") r.groups = stringsAt(s, v, where + ".groups");
            else if (key == "joints") r.joints = stringsAt(s, v, where + ".joints");
            else if (key == "a" || key == "b") {
                const auto q = ConverterSpec::toRotation(v);
                if (!q) s.diagnostics().error(v.location(), "rotation_transform '" + s.name() + "': " + where + "." + key +
                                                                 " must be Euler degrees [x, y, z] or a quaternion [w, x, y, z]");
                else (key == "a" ? r.a : r.b) = *q;
            } else {
                s.diagnostics().error(rule.keyLocation(key), "rotation_transform '" + s.name() + "': " + where +
                                                                 " has unknown field '" + key + "'",
                                      "fields of a rule: groups, joints, a, b");
            }
        }
        rules.push_back(std::move(r));
    }
    return std::make_unique<RotationTransform>(s.name(), s.inputs().empty() ? "" : s.inputs()[0], s.output(), rules);
}

std::unique_ptr<Converter> makeSmooth(ConverterSpec& s) {
    PoseSmoother::Options o;
    o.minCutoffHz = s.number("min_cutoff", o.minCutoffHz, 1e-3, 1000.0);
    o.beta = s.number("beta", o.beta, 0.0, 1000.0);
    o.derivativeCutoffHz = s.number("d_cutoff", o.derivativeCutoffHz, 1e-3, 1000.0);
    return std::make_unique<PoseSmoother>(s.name(), s.inputs().empty() ? "" : s.inputs()[0], s.output(), o);
}

std::unique_ptr<Converter> makeAttach(ConverterSpec& s) {
    PoseAttach::Options o;
    o.joint = s.string("joint", "");
    if (o.joint.empty()) s.error("joint", "missing: the joint of the input Pose to attach to", "joint = \"UpperChest\"");
    o.position = s.vec3("position", o.position);
    o.rotationDegrees = s.vec3("rotation", o.rotationDegrees);
    return std::make_unique<PoseAttach>(s.name(), s.inputs().empty() ? "" : s.inputs()[0], s.output(), o);
}

std::unique_ptr<Converter> makeKeyframes(ConverterSpec& s) {
    KeyframeSource::Options o;
    o.loop = s.boolean("loop", true);
    o.timeOffset = s.number("time_offset", 0.0);
    const LayoutPtr layout = s.layoutOf(s.output());
    const Node keys = s.field("keys");
    if (!keys.isArray() || keys.size() == 0)
        s.error("keys", "expected an array of keys", "keys = [ { t = 0.0, joints = { LeftLowerArm = [0, 0, 30] } } ]");
    auto fail = [&](const Node& at, const std::string& message, std::string hint = {}) {
        s.diagnostics().error(at.location(), "keyframes '" + s.name() + "': " + message, std::move(hint));
    };
    double lastTime = -1e300;
    for (size_t i = 0; i < keys.size(); ++i) {
        const Node key = keys.at(i);
        const std::string where = "key " + std::to_string(i + 1);
        if (!key.isTable()) {
            fail(key, where + " must be a table");
            continue;
        }
        KeyframeSource::Key k;
        std::string problem;
        const auto t = key["t"].exists() ? checkNumber(key["t"], -1e9, 1e9, problem) : std::nullopt;
        if (!t) fail(key["t"].exists() ? key["t"] : key, where + " needs a time t (seconds)" + (problem.empty() ? "" : ": t " + problem));
        else if (*t <= lastTime) fail(key["t"], where + ": t = " + std::to_string(*t) + " does not follow the previous key's time",
                                      "key times must increase strictly");
        else k.time = lastTime = *t;
        for (const std::string& field : key.keys()) {
            const Node v = key[field];
            if (field == "t") continue;
            if (field == "anchor" || field == "pelvis") {
                std::string why;
                const auto p = checkVec3(v, why);
                if (!p) fail(v, where + "." + field + " must be [x, y, z] in metres: " + why);
                else (field == "anchor" ? k.anchorPosition : k.pelvisOffset) = *p;
            } else if (field == "anchor_rotation") {
                std::string why;
                const auto q = ConverterSpec::toRotation(v, why);
                if (!q) fail(v, where + ".anchor_rotation must be Euler degrees [x, y, z] or a quaternion [w, x, y, z]: " + why);
                else k.anchorRotation = *q;
            } else if (field == "joints") {
                if (!v.isTable()) {
                    fail(v, where + ".joints must be a table of joint name = rotation");
                    continue;
                }
                for (const std::string& joint : v.keys()) {
                    if (layout && !layout->findJoint(joint)) {
                        s.diagnostics().error(v.keyLocation(joint),
                                              "keyframes '" + s.name() + "': layout '" + layout->name() +
                                                  "' has no joint '" + joint + "'",
                                              "joint names are listed in docs/pose.md");
                        continue;
                    }
                    std::string why;
                    const auto q = ConverterSpec::toRotation(v[joint], why);
                    if (!q) fail(v[joint], where + ": the rotation of '" + joint +
                                               "' must be Euler degrees [x, y, z] or a quaternion [w, x, y, z]: " + why);
                    else k.joints.push_back({joint, *q});
                }
            } else {
                s.diagnostics().error(key.keyLocation(field), "keyframes '" + s.name() + "': " + where +
                                                                  " has unknown field '" + field + "'",
                                      "fields of a key: t, anchor, anchor_rotation, pelvis, joints");
            }
        }
        o.keys.push_back(std::move(k));
    }
    return std::make_unique<KeyframeSource>(s.name(), s.output(), o);
}

}  // namespace

void registerBuiltinConverters(ConverterRegistry& r) {
    r.add<PoseMixer>("N Poses -> one, weighted per (input, joint group) by sequential slerp", makeMixer);
    r.add<PoseMirror>("left/right mirror of a Pose, optionally reflected across a plane", makeMirror);
    r.add<PoseDelayer>("the input from N frames or T milliseconds ago", makeDelay);
    r.add<PoseOffset>("moves/rotates the anchor (doppelgangers)", makeOffset);
    r.add<PoseCopy>("copies chosen groups/joints (and anchor/pelvis) into another Pose", makeCopy);
    r.add<RotationTransform>("q' = A^-1 q A B on chosen joints", makeRotationTransform);
    r.add<PoseSmoother>("one-euro filter on anchor, pelvis and rotations", makeSmooth);
    r.add<PoseAttach>("places the output's anchor at a joint of the input Pose", makeAttach);
    r.add<KeyframeSource>("scripted motion source: keyframes interpolated by time", makeKeyframes);
}

}  // namespace posesynth::config
