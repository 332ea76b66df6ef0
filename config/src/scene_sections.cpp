#include "scene_sections.hpp"

#include "numbers.hpp"

#include "posesynth/config/rig_source_kinds.hpp"
#include "posesynth/core/rig.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>

namespace posesynth::config {

std::string resolvePath(const std::string& file, const std::string& path) {
    if (path.empty()) return path;
    std::filesystem::path p(path);
    if (p.is_absolute()) return p.string();
    return (std::filesystem::path(file).parent_path() / p).lexically_normal().string();
}

const char* sourceName(UserSpec::Source source) {
    switch (source) {
    case UserSpec::Source::Headset: return "headset";
    case UserSpec::Source::Clip: return "clip";
    case UserSpec::Source::None: return "none";
    case UserSpec::Source::Remote: return "remote";
    case UserSpec::Source::Registered: return "registered";
    }
    return "?";
}

std::string_view UserSpec::kindName() const {
    return source == Source::Registered ? std::string_view(kind) : std::string_view(sourceName(source));
}

const char* onLeaveName(UserSpec::OnLeave mode) {
    switch (mode) {
    case UserSpec::OnLeave::Freeze: return "freeze";
    case UserSpec::OnLeave::Hide: return "hide";
    case UserSpec::OnLeave::Rest: return "rest";
    }
    return "?";
}

namespace {

using tomlread::Fields;

// [[avatars]] scale, facing, rotation, position: how a model file is fitted (AvatarSpec).
void readModelTransform(Fields& f, const std::string& who, bool mannequin, Diagnostics& d, AvatarSpec& a) {
    if (const Node scale = f["scale"]; scale.exists()) {
        const auto v = scale.asNumber();
        if (!v || !std::isfinite(*v) || !(*v > 0.0) || *v > 1e4)
            d.error(scale.location(), who + ": 'scale' must be a number > 0 and <= 10000 (a uniform scale)",
                    "scale = 0.01 for a model authored in centimetres");
        else
            a.scale = static_cast<float>(*v);
    }
    static const std::vector<std::string> facings{"auto", "+z", "-z"};
    const std::string facing = f.string("facing", "auto");
    if (facing == "+z")
        a.facing = AvatarSpec::Facing::PlusZ;
    else if (facing == "-z")
        a.facing = AvatarSpec::Facing::MinusZ;
    else if (facing != "auto")
        d.error(f["facing"].location(), who + ": unknown facing '" + facing + "'",
                "the way the model faces as authored: " + quotedList(facings) + " (\"-z\" turns it 180 degrees)");
    a.rotation = f.rotation("rotation", a.rotation);
    a.position = f.vec3("position", a.position);
    if (!mannequin) return;
    for (const char* key : {"scale", "facing", "rotation", "position"})
        if (f[key].exists())
            d.error(f[key].location(), who + ": '" + key + "' is only read with a model file",
                    "the mannequin is generated to the Pose's layout in metres; move the body with the Pose "
                    "(an offset converter) instead");
}

void readAvatars(const Node& root, const std::string& file, const std::vector<std::string>& poses,
                 const std::vector<std::string>& terminal, Diagnostics& d, std::vector<AvatarSpec>& out) {
    const Node list = root["avatars"];
    if (!list.exists()) {
        for (const std::string& pose : terminal) {
            AvatarSpec a;
            a.pose = pose;
            a.where = {file, 0, 0};
            out.push_back(std::move(a));
        }
        return;
    }
    if (!list.isArray()) {
        d.error(list.location(), "'avatars' must be an array of tables", "use [[avatars]] blocks: pose = \"fused\"");
        return;
    }
    for (size_t i = 0; i < list.size(); ++i) {
        const Node table = list.at(i);
        const std::string who = "avatar " + std::to_string(i + 1);
        if (!table.isTable()) {
            d.error(table.location(), who + " must be a table");
            continue;
        }
        Fields f(table, who, d);
        f.known({"pose", "model", "tint", "visible", "first_person", "views", "bone_map", "scale", "facing", "position",
                 "rotation"});
        AvatarSpec a;
        a.where = table.location();
        a.pose = f.string("pose", "");
        if (a.pose.empty()) {
            d.error(table.location(), who + " names no Pose", "pose = \"fused\"");
        } else if (std::find(poses.begin(), poses.end(), a.pose) == poses.end()) {
            d.error(f["pose"].location(), who + ": Pose '" + a.pose + "' is not declared", "declared Poses: " + quotedList(poses));
        }
        a.model = f.string("model", "mannequin");
        a.modelWhere = f["model"].exists() ? f["model"].location() : table.location();
        if (a.model != "mannequin") {
            a.modelPath = resolvePath(file, a.model);
            const std::string ext = std::filesystem::path(a.model).extension().string();
            if (ext != ".gltf" && ext != ".glb" && ext != ".vrm")
                d.error(f["model"].location(), who + ": model '" + a.model + "' is not a .gltf, .glb or .vrm file",
                        "model = \"mannequin\" or a path relative to the experiment file");
        }
        readModelTransform(f, who, a.model == "mannequin", d, a);
        a.tint = f.floats<4>("tint", a.tint, 0.0f, 1.0f);
        a.visible = f.boolean("visible", true);
        a.firstPerson = f.boolean("first_person", false);
        if (const Node views = f["views"]; views.exists()) {
            static const std::vector<std::string> kinds{"eyes", "mirror", "spectator"};
            if (!views.isArray()) {
                d.error(views.location(), who + ": 'views' must be a list of view names", "views = [\"spectator\"]; names: " + quotedList(kinds));
            } else {
                a.views = {false, false, false};
                for (size_t v = 0; v < views.size(); ++v) {
                    const auto name = views.at(v).asString();
                    if (name == "eyes") a.views.eyes = true;
                    else if (name == "mirror") a.views.mirror = true;
                    else if (name == "spectator") a.views.spectator = true;
                    else
                        d.error(views.at(v).location(),
                                who + ": unknown view " + (name ? "'" + *name + "'" : std::string("(not a string)")),
                                "views: " + quotedList(kinds));
                }
                if (views.size() == 0)
                    d.error(views.location(), who + ": 'views' is empty, so the avatar is never drawn",
                            "visible = false says that; or name views: " + quotedList(kinds));
            }
        }
        const Node map = f["bone_map"];
        if (map.exists()) {
            if (!map.isTable()) {
                d.error(map.location(), who + ": 'bone_map' must be a table: { LayoutJoint = \"node name\" }");
            } else {
                for (const std::string& joint : map.keys()) {
                    a.boneMapWhere[joint] = map.keyLocation(joint);
                    if (auto node = map[joint].asString()) a.boneMap[joint] = *node;
                    else d.error(map[joint].location(), who + ": bone_map." + joint + " must be a node name (string)");
                }
            }
        }
        out.push_back(std::move(a));
    }
}

// [users.NAME] position, heading, align_to, skip_frames: where a clip user's start is put.
void readPlacement(Fields& f, const std::string& who, const std::vector<std::string>& rigs, Diagnostics& d,
                   UserSpec& u) {
    if (f["position"].exists()) u.position = f.vec3("position", core::Vec3{0.0f});
    if (f["heading"].exists()) u.headingDegrees = static_cast<float>(f.number("heading", 0.0, -360.0, 360.0));
    u.alignTo = f.string("align_to", "");
    if (f["align_to"].exists()) u.alignToWhere = f["align_to"].location();
    if (const Node skip = f["skip_frames"]; skip.exists()) {
        const auto v = skip.asNumber();
        if (!v || *v != std::floor(*v) || *v < 0 || *v > 1e6)
            d.error(skip.location(), who + ": 'skip_frames' must be a whole number of frames in [0, 1000000]",
                    "skip_frames = 1 drops a rest-pose first frame; leave it out to detect one");
        else
            u.skipFrames = static_cast<int>(*v);
    }
    const bool placed = f["position"].exists() || f["heading"].exists() || !u.alignTo.empty();
    // A headset or remote user's floor space is placed (its rig and eye views moved together; a
    // remote user's by its join client).
    if (placed && u.source == UserSpec::Source::None) {
        for (const char* key : {"position", "heading", "align_to"})
            if (f[key].exists())
                d.error(f[key].location(),
                                who + ": '" + key +
                            "' places a user and is only read with source = \"clip\", \"headset\" or \"remote\"",
                        "an untracked user has no devices to place");
        return;
    }
    if (f["skip_frames"].exists() && u.source != UserSpec::Source::Clip)
        d.error(f["skip_frames"].location(), who + ": 'skip_frames' is only read with source = \"clip\"");
    if (!placed) return;
    for (const char* key : {"offset", "yaw"})
        if (f[key].exists())
            d.error(f[key].location(),
                    who + ": '" + key +
                        "' moves the clip from where it was captured, and position/heading/align_to place its start: "
                        "use one or the other",
                    "position = [x, 0, z] and heading = degrees put the start there");
    if (!u.alignTo.empty()) {
        for (const char* key : {"position", "heading"})
            if (f[key].exists())
                d.error(f[key].location(), who + ": '" + key + "' and 'align_to' both place the start: use one",
                        "align_to puts this user's start onto the other user's start");
        if (u.alignTo == u.name)
            d.error(u.alignToWhere, who + ": align_to names the user itself", "name another clip user");
        else if (std::find(rigs.begin(), rigs.end(), u.alignTo) == rigs.end())
            d.error(u.alignToWhere, who + ": align_to names user '" + u.alignTo + "', which no converter reads",
                    "users: " + quotedList(rigs));
    }
}

// align_to must end at a clip user that is placed some other way: no cycle, no headset or remote target.
void checkAlignments(std::vector<UserSpec>& users, Diagnostics& d) {
    auto find = [&](const std::string& name) -> UserSpec* {
        for (UserSpec& u : users)
            if (u.name == name) return &u;
        return nullptr;
    };
    for (UserSpec& u : users) {
        if (u.alignTo.empty() || u.alignTo == u.name) continue;
        const UserSpec* target = find(u.alignTo);
        if (!target) continue;  // reported where align_to is read
        if (target->source != UserSpec::Source::Clip) {
            d.error(u.alignToWhere,
                    "user '" + u.name + "': align_to names user '" + u.alignTo + "', a " + sourceName(target->source) +
                        " user, whose start is not known before the run",
                    "align_to names a clip user; for the room's origin write position = [0, 0, 0] and heading = 0");
            u.alignTo.clear();
            continue;
        }
        size_t steps = 0;
        for (const UserSpec* t = target; t && !t->alignTo.empty() && steps <= users.size(); t = find(t->alignTo))
            ++steps;
        if (steps > users.size()) {
            d.error(
                u.alignToWhere,
                "user '" + u.name + "': align_to goes round in a circle (" + u.name + " -> " + u.alignTo + " -> ...)",
                "one of the users must be placed by position/heading or stay where it was captured");
            u.alignTo.clear();
        }
    }
}

// A user's `source`: a built-in kind, or one the app registered (RigSourceKinds), whose own
// keys are kept as text. Unknown fields of the table are reported here too.
void readSource(Fields& f, UserSpec& u) {
    std::vector<std::string> known{"source", "clip",     "points",  "loop",     "start_s",    "offset",     "yaw",
                                   "headless_motion", "on_leave", "position", "heading", "align_to", "skip_frames"};
    const RigSourceKinds& kinds = RigSourceKinds::global();
    const std::optional<std::string> written = f["source"].asString();
    const RigSourceKind* kind = kinds.find(written.value_or("headset"));
    if (kind) known.insert(known.end(), kind->keys.begin(), kind->keys.end());
    f.known(known);
    const std::string source = f.string("source", "headset");
    if (source == "headset") u.source = UserSpec::Source::Headset;
    else if (source == "clip") u.source = UserSpec::Source::Clip;
    else if (source == "none") u.source = UserSpec::Source::None;
    else if (source == "remote") u.source = UserSpec::Source::Remote;
    else if (kind && written) {
        u.source = UserSpec::Source::Registered;
        u.kind = source;
        for (const std::string& key : kind->keys) {
            const Node v = f[key];
            if (!v.exists()) continue;
            u.sourceOptionsWhere[key] = v.location();
            if (auto str = v.asString()) u.sourceOptions[key] = *str;
            else if (auto b = v.asBool()) u.sourceOptions[key] = *b ? "true" : "false";
            else if (auto n = v.asNumber(); n && std::isfinite(*n)) u.sourceOptions[key] = tomlread::formatNumber(*n);
            else f.error(v, "'" + key + "' must be a string, a number or true/false");
        }
    } else {
        f.error(f["source"], "unknown source '" + source + "'", "sources: " + kinds.quotedNames());
    }
}

void readUsers(const Node& root, const std::string& file, const std::vector<std::string>& rigs, Diagnostics& d,
               std::vector<UserSpec>& out) {
    const Node users = root["users"];
    if (users.exists() && !users.isTable()) {
        d.error(users.location(), "'users' must be a table of users", "[users.A] then source = \"headset\"");
        return;
    }
    if (users.exists())
        for (const std::string& name : users.keys())
            if (std::find(rigs.begin(), rigs.end(), name) == rigs.end())
                d.error(users.keyLocation(name), "user '" + name + "' is not read by any converter",
                        rigs.empty() ? "add an ik converter with user = \"" + name + "\"" : "users of the converters: " + quotedList(rigs));
    bool headsetTaken = false;
    for (size_t i = 0; i < rigs.size(); ++i) {
        UserSpec u;
        u.name = rigs[i];
        u.where = {file, 0, 0};
        const Node table = users.exists() ? users[rigs[i]] : Node{};
        if (!table.exists()) {
            // The first undeclared user wears the headset; the rest are left to outside sources.
            u.source = headsetTaken ? UserSpec::Source::None : UserSpec::Source::Headset;
            headsetTaken = headsetTaken || u.source == UserSpec::Source::Headset;
            if (u.source == UserSpec::Source::None)
                d.warning({file, 0, 0}, "user '" + u.name + "' has no source and stays untracked",
                          "[users." + u.name + "] source = \"clip\", clip = \"motion.bvh\"");
            out.push_back(std::move(u));
            continue;
        }
        const std::string who = "user '" + u.name + "'";
        if (!table.isTable()) {
            d.error(table.location(), who + " must be a table", "[users." + u.name + "] source = \"headset\"");
            continue;
        }
        u.where = table.location();
        Fields f(table, who, d);
        readSource(f, u);
        const std::string onLeave = f.string("on_leave", "freeze");
        if (onLeave == "freeze") u.onLeave = UserSpec::OnLeave::Freeze;
        else if (onLeave == "hide") u.onLeave = UserSpec::OnLeave::Hide;
        else if (onLeave == "rest") u.onLeave = UserSpec::OnLeave::Rest;
        else d.error(f["on_leave"].location(), who + ": unknown on_leave '" + onLeave + "'", "on_leave: \"freeze\", \"hide\", \"rest\"");
        if (f["on_leave"].exists() && u.source != UserSpec::Source::Remote)
            d.error(f["on_leave"].location(), who + ": 'on_leave' is only read with source = \"remote\"");
        if (u.source == UserSpec::Source::Headset) {
            if (headsetTaken)
                d.error(f["source"].exists() ? f["source"].location() : table.location(),
                        who + ": only one user can wear the headset of this machine",
                        "give the other users source = \"clip\" (a recording) or \"none\"");
            headsetTaken = true;
        }
        u.clip = resolvePath(file, f.string("clip", ""));
        u.clipWhere = f["clip"].exists() ? f["clip"].location() : table.location();
        if (u.source == UserSpec::Source::Clip && u.clip.empty())
            d.error(table.location(), who + ": source = \"clip\" needs clip = \"FILE.bvh\"");
        if (u.source != UserSpec::Source::Clip && !u.clip.empty())
            d.error(f["clip"].location(), who + ": 'clip' is only read with source = \"clip\"");
        const double points = f.number("points", 3, 3, 7);
        if (points != 3 && points != 4 && points != 5 && points != 6 && points != 7)
            d.error(f["points"].location(),
                    who + ": 'points' must be 3, 4 (+ waist), 5 (+ feet), 6 (+ waist and feet) or 7 (+ waist, chest and feet)");
        else
            u.points = static_cast<int>(points);
        u.loop = f.boolean("loop", true);
        u.startSeconds = f.number("start_s", 0.0, 0.0, 1e6);
        u.offset = f.vec3("offset", u.offset);
        u.yawDegrees = static_cast<float>(f.number("yaw", 0.0, -360.0, 360.0));
        readPlacement(f, who, rigs, d, u);
        u.headlessMotion = resolvePath(file, f.string("headless_motion", ""));
        u.headlessMotionWhere = f["headless_motion"].exists() ? f["headless_motion"].location() : table.location();
        if (!u.headlessMotion.empty() && u.source != UserSpec::Source::Headset && u.source != UserSpec::Source::Remote)
            d.error(f["headless_motion"].location(),
                    who + ": 'headless_motion' is only read for the headset user (or a remote user's headless client)");
        out.push_back(std::move(u));
    }
    checkAlignments(out, d);
}

void readSession(const Node& root, const std::string& file, Diagnostics& d, SessionSpec& out) {
    const Node table = root["session"];
    if (!table.exists()) return;
    if (!table.isTable()) {
        d.error(table.location(), "'session' must be a table", "[session] then port = 7420");
        return;
    }
    out.where = table.location();
    Fields f(table, "[session]", d);
    f.known({"port", "max_clients", "lockstep", "key_file", "timeout_s", "self_view"});
    out.port = static_cast<uint16_t>(f.number("port", out.port, 1, 65535));
    out.maxClients = static_cast<int>(f.number("max_clients", out.maxClients, 1, 64));
    out.lockstep = f.boolean("lockstep", out.lockstep);
    out.keyFile = resolvePath(file, f.string("key_file", ""));
    out.timeoutSeconds = f.number("timeout_s", out.timeoutSeconds, 0.2, 2.0);
    static const std::vector<std::string> views{"local", "server"};
    const std::string view = f.string("self_view", "local");
    if (view == "server")
        out.selfView = SessionSpec::SelfView::Server;
    else if (view != "local")
        d.error(f["self_view"].location(), "[session]: unknown self_view '" + view + "'",
                "choices: " + quotedList(views) +
                    " (local: a client evaluates its own share of the bodies at once; server: it shows the server's Poses)");
}

void readScene(const Node& root, const std::vector<std::string>& users, Diagnostics& d, SceneSpec& out) {
    const Node table = root["scene"];
    if (!table.exists()) return;
    if (!table.isTable()) {
        d.error(table.location(), "'scene' must be a table", "[scene] then floor_grid = true");
        return;
    }
    Fields f(table, "[scene]", d);
    f.known({"floor_grid", "mirror", "spectator_position", "spectator_target", "spectator_fov", "spectator_follow", "background"});
    out.floorGrid = f.boolean("floor_grid", out.floorGrid);
    out.spectatorPosition = f.vec3("spectator_position", out.spectatorPosition);
    out.spectatorTarget = f.vec3("spectator_target", out.spectatorTarget);
    out.spectatorFovDegrees = static_cast<float>(f.number("spectator_fov", out.spectatorFovDegrees, 10.0, 150.0));
    out.background = f.floats<3>("background", out.background, 0.0f, 1.0f);
    out.spectatorFollow = f.string("spectator_follow", "");
    if (f["spectator_follow"].asString()) {
        out.spectatorFollowWhere = f["spectator_follow"].location();
        if (std::find(users.begin(), users.end(), out.spectatorFollow) == users.end()) {
            d.error(out.spectatorFollowWhere, "[scene]: spectator_follow names user '" + out.spectatorFollow + "', which no converter reads",
                    users.empty() ? std::string("spectator_follow needs a tracked user: an ik converter with user = \"A\"")
                                  : "users: " + quotedList(users));
            out.spectatorFollow.clear();
        }
    }
    if (glm::length(out.spectatorTarget - out.spectatorPosition) < 1e-3f)
        d.error(f["spectator_target"].exists() ? f["spectator_target"].location() : table.location(),
                "[scene]: spectator_target must differ from spectator_position");
    const Node mirror = f["mirror"];
    if (!mirror.exists()) return;
    if (!mirror.isTable()) {
        d.error(mirror.location(), "[scene]: 'mirror' must be a table", "mirror = { center = [0, 1.2, 1.5], normal = [0, 0, -1] }");
        return;
    }
    Fields m(mirror, "[scene] mirror", d);
    m.known({"enabled", "center", "normal", "width", "height", "follow"});
    out.mirror.enabled = m.boolean("enabled", true);
    out.mirror.center = m.vec3("center", out.mirror.center);
    const core::Vec3 normal = m.vec3("normal", out.mirror.normal);
    if (glm::length(normal) < 1e-6f) d.error(m["normal"].location(), "[scene] mirror: 'normal' must not be zero");
    else out.mirror.normal = glm::normalize(normal);
    out.mirror.width = static_cast<float>(m.number("width", out.mirror.width, 0.1, 100.0));
    out.mirror.height = static_cast<float>(m.number("height", out.mirror.height, 0.1, 100.0));
    out.mirror.follow = m.string("follow", "");
    if (m["follow"].asString()) {
        out.mirror.followWhere = m["follow"].location();
        if (std::find(users.begin(), users.end(), out.mirror.follow) == users.end()) {
            d.error(out.mirror.followWhere, "[scene] mirror: follow names user '" + out.mirror.follow + "', which no converter reads",
                    users.empty() ? std::string("follow needs a tracked user: an ik converter with user = \"A\"")
                                  : "users: " + quotedList(users));
            out.mirror.follow.clear();
        }
    }
}

void readXr(const Node& root, Diagnostics& d, XrSpec& out) {
    const Node table = root["xr"];
    if (!table.exists()) return;
    if (!table.isTable()) {
        d.error(table.location(), "'xr' must be a table", "[xr] then runtime = \"sim\"");
        return;
    }
    Fields f(table, "[xr]", d);
    f.known({"runtime", "calibrate_button", "hand_tracking", "trackers", "floor_space", "tracker_binds"});
    out.runtime = f.string("runtime", "");
    static const std::vector<std::string> buttons{"both_primary", "menu", "both_triggers", "none"};
    out.calibrateButton = f.string("calibrate_button", out.calibrateButton);
    if (std::find(buttons.begin(), buttons.end(), out.calibrateButton) == buttons.end())
        d.error(f["calibrate_button"].location(), "[xr]: unknown calibrate_button '" + out.calibrateButton + "'",
                "choices: " + quotedList(buttons));
    static const std::vector<std::string> spaces{"auto", "local_floor", "stage", "local"};
    out.floorSpace = f.string("floor_space", out.floorSpace);
    if (std::find(spaces.begin(), spaces.end(), out.floorSpace) == spaces.end())
        d.error(f["floor_space"].location(), "[xr]: unknown floor_space '" + out.floorSpace + "'", "choices: " + quotedList(spaces));
    const Node binds = f["tracker_binds"];
    if (binds.exists()) {
        out.trackerBindsWhere = binds.location();
        if (!binds.isTable()) {
            d.error(binds.location(), "[xr]: 'tracker_binds' must be a table", "tracker_binds = { waist = \"Waist\", chest = \"none\" }");
        } else {
            for (const std::string& role : binds.keys()) {
                const auto bind = binds[role].asString();
                if (!bind || (*bind != "none" && !core::bindFromName(*bind))) {
                    d.error(binds[role].location(), "[xr] tracker_binds." + role + ": not a bind point name",
                            "e.g. \"Waist\", \"Chest\", \"Left Foot\", \"Right Knee\", or \"none\"");
                    continue;
                }
                out.trackerBinds[role] = *bind;
                out.trackerBindWhere[role] = binds.keyLocation(role);
            }
        }
    }
    out.handTracking = f.boolean("hand_tracking", out.handTracking);
    out.trackers = f.boolean("trackers", out.trackers);
}

void readControl(const Node& root, const std::string& file, Diagnostics& d, ControlSpec& out) {
    const Node table = root["control"];
    if (!table.exists()) return;
    if (!table.isTable()) {
        d.error(table.location(), "'control' must be a table", "[control] then port = 7300 and token_file = \"token.txt\"");
        return;
    }
    out.where = table.location();
    Fields f(table, "[control]", d);
    f.known({"port", "token_file"});
    const Node port = f["port"];
    if (port.exists()) {
        const auto v = port.asNumber();
        if (!v || *v != std::floor(*v) || *v < 1 || *v > 65535)
            d.error(port.location(), "[control]: 'port' must be an integer in [1, 65535]", "port = 7300");
        else out.port = int(*v);
    }
    const std::string token = f.string("token_file", "");
    if (!token.empty()) out.tokenFile = resolvePath(file, token);
    if (out.port != 0 && out.tokenFile.empty())
        d.error(table.location(), "[control]: a port needs a token_file (the API answers only callers that know the token)",
                "token_file = \"control_token.txt\" (a file holding one line of secret text)");
}

void readRecording(const Node& root, Diagnostics& d, RecordingSpec& out) {
    const Node table = root["recording"];
    if (!table.exists()) return;
    if (!table.isTable()) {
        d.error(table.location(), "'recording' must be a table", "[recording] then compression = \"gzip\"");
        return;
    }
    out.where = table.location();
    Fields f(table, "[recording]", d);
    f.known({"compression"});
    static const std::vector<std::string> choices{"none", "gzip"};
    const std::string compression = f.string("compression", "none");
    if (compression == "gzip")
        out.compression = RecordingSpec::Compression::Gzip;
    else if (compression != "none")
        d.error(f["compression"].location(), "[recording]: unknown compression '" + compression + "'",
                "choices: " + quotedList(choices) + " (gzip writes every CSV file as .csv.gz)");
}

// A headset user is located in the floor space [xr] floor_space picks: LOCAL_FLOOR (auto,
// local_floor) and LOCAL (local) put the origin where the participant stood when the session
// started, STAGE (stage) is the room's frame. Clip users are always in the room's (capture's)
// frame, so their offsets and placements line up with the headset user only under "stage": say
// so when a file mixes them under any other space.
void warnMixedFloorSpaces(const Node& root, const std::vector<UserSpec>& users, const XrSpec& xr, Diagnostics& d) {
    if (xr.floorSpace == "stage") return;
    const UserSpec* headset = nullptr;
    std::vector<std::string> clips;
    for (const UserSpec& u : users) {
        if (u.source == UserSpec::Source::Headset) headset = &u;
        if (u.source == UserSpec::Source::Clip) clips.push_back(u.name);
    }
    if (!headset || clips.empty()) return;
    const Node table = root["xr"];
    const SourceLocation at = table.isTable() && table["floor_space"].exists() ? table["floor_space"].location()
                                                                                : headset->where;
    const std::string space = xr.floorSpace == "local" ? "LOCAL" : "LOCAL_FLOOR";
    d.warning(at,
              "[xr] floor_space = \"" + xr.floorSpace + "\" (" + space + "): headset user '" + headset->name +
                  "' is re-centred where the participant stands when the session starts, while clip user(s) " +
                  quotedList(clips) +
                  " stay in the room's frame, so offsets and positions found with 'evaluate' do not line up in 'run'",
              "floor_space = \"stage\" keeps the headset user in the room's frame too");
}

}  // namespace

SceneSections readSceneSections(const Node& root, const std::string& file, const std::vector<std::string>& poses,
                                const std::vector<std::string>& terminalPoses, const std::vector<std::string>& rigNames,
                                Diagnostics& diagnostics) {
    SceneSections out;
    readAvatars(root, file, poses, terminalPoses, diagnostics, out.avatars);
    readUsers(root, file, rigNames, diagnostics, out.users);
    readScene(root, rigNames, diagnostics, out.scene);
    readXr(root, diagnostics, out.xr);
    warnMixedFloorSpaces(root, out.users, out.xr, diagnostics);
    readSession(root, file, diagnostics, out.session);
    bool anyRemote = false;
    for (const UserSpec& u : out.users) anyRemote = anyRemote || u.source == UserSpec::Source::Remote;
    if (out.session.where.line > 0 && !anyRemote)
        diagnostics.warning(out.session.where, "[session] is only read by 'posesynth serve', and no user has source = \"remote\"");
    readControl(root, file, diagnostics, out.control);
    readRecording(root, diagnostics, out.recording);
    return out;
}

}  // namespace posesynth::config
