#include "posesynth/app/scene_bundle.hpp"

#include "bundle_deflate.hpp"
#include "posesynth/app/net_client_view.hpp"
#include "posesynth/app/sim_motion_file.hpp"

#include "posesynth/core/file_read.hpp"
#include "posesynth/net/session_key.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <unistd.h>

namespace posesynth::app {

namespace {

using nlohmann::json;
constexpr uint8_t kMagic[4] = {'P', 'S', 'B', '1'};
constexpr size_t kMaxJsonBytes = 16u << 20;

json vec3(const core::Vec3& v) {
    return json::array({v.x, v.y, v.z});
}

json layoutJson(const core::PoseLayout& l) {
    json groups = json::array();
    for (const core::JointGroup& g : l.groups()) {
        json joints = json::array();
        for (uint32_t j = g.first; j < g.first + g.count; ++j) {
            const int32_t p = l.parent(j);
            joints.push_back({{"name", l.jointName(j)},
                              {"parent", p < 0 ? std::string() : l.jointName(size_t(p))},
                              {"offset", vec3(l.restOffset(j))}});
        }
        groups.push_back({{"label", g.label}, {"joints", joints}});
    }
    return {{"name", l.name()}, {"groups", groups}};
}

core::Result<std::vector<uint8_t>> readFile(const std::string& path) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) return core::Status::error(path + ": not a readable file");
    const auto size = std::filesystem::file_size(path, ec);
    if (ec || size > (512u << 20))
        return core::Status::error(path + ": cannot be sent to clients (missing or over 512 MiB)");
    std::ifstream in(path, std::ios::binary);
    std::vector<uint8_t> bytes(size);
    if (!in.read(reinterpret_cast<char*>(bytes.data()), std::streamsize(size)))
        return core::Status::error(path + ": read failed");
    return bytes;
}

bool lowerExtensionIs(const std::string& path, const std::string& ext) {
    std::string e = std::filesystem::path(path).extension().string();
    for (char& c : e) c = char(std::tolower(static_cast<unsigned char>(c)));
    return e == ext;
}

// Typed access to the bundle's JSON that throws nothing: the first problem is kept.
struct Reader {
    std::string error;
    bool ok() const { return error.empty(); }
    void fail(const std::string& what) {
        if (error.empty()) error = "scene from the server: " + what;
    }
    const json* member(const json& j, const char* key, json::value_t type, const std::string& where) {
        if (!j.is_object() || !j.contains(key)) {
            fail(where + ": missing '" + key + "'");
            return nullptr;
        }
        const json& m = j.at(key);
        const bool numberOk = type == json::value_t::number_float && m.is_number();
        if (m.type() != type && !numberOk) {
            fail(where + ": '" + key + "' has the wrong type");
            return nullptr;
        }
        return &m;
    }
    std::string str(const json& j, const char* key, const std::string& where) {
        const json* m = member(j, key, json::value_t::string, where);
        return m ? m->get<std::string>() : std::string();
    }
    double num(const json& j, const char* key, const std::string& where, double lo, double hi) {
        const json* m = member(j, key, json::value_t::number_float, where);
        if (!m) return lo;
        const double v = m->get<double>();
        if (!std::isfinite(v) || v < lo || v > hi) {
            fail(where + ": '" + key + "' out of range");
            return lo;
        }
        return v;
    }
    bool boolean(const json& j, const char* key, const std::string& where) {
        const json* m = member(j, key, json::value_t::boolean, where);
        return m && m->get<bool>();
    }
    core::Vec3 v3(const json& j, const char* key, const std::string& where) {
        const json* m = member(j, key, json::value_t::array, where);
        if (!m || m->size() != 3) {
            fail(where + ": '" + key + "' must be 3 numbers");
            return core::Vec3(0.0f);
        }
        core::Vec3 out(0.0f);
        for (int i = 0; i < 3; ++i) {
            const json& e = (*m)[size_t(i)];
            if (!e.is_number() || !std::isfinite(e.get<double>()) || std::abs(e.get<double>()) > 1e6) {
                fail(where + ": '" + key + "' must be 3 finite numbers");
                return core::Vec3(0.0f);
            }
            out[i] = e.get<float>();
        }
        return out;
    }
};

// The bundle's files, written under cacheDir in list order; their paths by index.
bool isHashHex(const std::string& s) {
    return s.size() == 64 &&
           std::all_of(s.begin(), s.end(), [](char c) { return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'); });
}

std::string hashHex(std::span<const uint8_t> bytes) {
    static constexpr char kDigits[] = "0123456789abcdef";
    std::string out;
    for (uint8_t b : net::contentHash(bytes)) {
        out += kDigits[b >> 4];
        out += kDigits[b & 15];
    }
    return out;
}

core::Result<std::vector<std::string>> readFiles(Reader& r, const json& j, std::span<const uint8_t> bundle,
                                                 size_t offset, const std::string& cacheDir,
                                                 const SceneFileSource* source) {
    std::vector<std::string> paths;
    std::error_code ec;
    std::filesystem::create_directories(cacheDir, ec);
    if (ec) return core::Status::error(cacheDir + ": cannot create the scene cache: " + ec.message());
    if (const json* files = r.member(j, "files", json::value_t::array, "files")) {
        for (size_t i = 0; i < files->size() && r.ok(); ++i) {
            const json& f = (*files)[i];
            const std::string where = "files[" + std::to_string(i) + "]";
            std::string name = std::filesystem::path(r.str(f, "name", where)).filename().string();
            const bool isInline = !f.contains("inline") || r.boolean(f, "inline", where);
            const double bytes = r.num(f, "bytes", where, 0, isInline ? double(bundle.size()) : double(1u << 30));
            if (!r.ok()) break;
            if (name.empty() || name == "." || name == "..") name = "file";
            if (!isInline) {  // sent apart: found by its hash
                const std::string hash = r.str(f, "hash", where);
                if (r.ok() && !isHashHex(hash)) r.fail(where + ": 'hash' must be 64 hex digits");
                if (!r.ok()) break;
                if (!source)
                    return core::Status::error("scene from the server: " + where + " (" + name + ", " + hash +
                                               ") was neither sent nor is it in the cache");
                auto path = (*source)(hash, name, uint64_t(bytes), i);
                if (!path) return path.status();
                paths.push_back(path.value());
                continue;
            }
            if (offset + size_t(bytes) > bundle.size()) {
                r.fail(where + ": truncated");
                break;
            }
            const std::string path = (std::filesystem::path(cacheDir) / (std::to_string(i) + "_" + name)).string();
            // A folder named by the bundle's hash holds the same bytes under the same name: a file
            // already there whole is kept; else it is written under a temporary name and renamed into
            // place, so another join reading the folder sees all of it or none.
            const bool held = std::filesystem::is_regular_file(path, ec) &&
                              std::filesystem::file_size(path, ec) == uint64_t(bytes) && !ec;
            if (!held) {
                const std::string part = path + ".part-" + std::to_string(::getpid());
                {
                    std::ofstream out(part, std::ios::binary | std::ios::trunc);
                    out.write(reinterpret_cast<const char*>(bundle.data() + offset), std::streamsize(bytes));
                    if (!out) return core::Status::error(path + ": cannot write the scene cache");
                }
                std::filesystem::rename(part, path, ec);
                if (ec) return core::Status::error(path + ": cannot write the scene cache: " + ec.message());
            }
            offset += size_t(bytes);
            paths.push_back(path);
        }
    }
    return paths;
}

// A file index of the description (-1: none) as the path readFiles wrote it to.
std::string filePath(Reader& r, const std::vector<std::string>& paths, const json& obj, const char* key,
                     const std::string& where) {
    if (!obj.is_object() || !obj.contains(key) || !obj.at(key).is_number_integer()) {
        r.fail(where + ": '" + std::string(key) + "' must be a file index");
        return {};
    }
    const int64_t index = obj.at(key).get<int64_t>();
    if (index < 0) return {};
    if (size_t(index) >= paths.size()) {
        r.fail(where + ": '" + std::string(key) + "' names no file");
        return {};
    }
    return paths[size_t(index)];
}

std::vector<core::PoseDecl> readPoses(Reader& r, const json& j) {
    std::vector<core::PoseDecl> decls;
    if (const json* poses = r.member(j, "poses", json::value_t::array, "poses")) {
        for (size_t i = 0; i < poses->size() && r.ok(); ++i) {
            const json& p = (*poses)[i];
            const std::string where = "poses[" + std::to_string(i) + "]";
            core::RawLayout raw;
            const json* lj = r.member(p, "layout", json::value_t::object, where);
            if (!lj) break;
            raw.name = r.str(*lj, "name", where + ".layout");
            if (const json* groups = r.member(*lj, "groups", json::value_t::array, where + ".layout"))
                for (size_t g = 0; g < groups->size() && r.ok(); ++g) {
                    core::RawJointGroup rg;
                    const std::string gw = where + ".layout.groups[" + std::to_string(g) + "]";
                    rg.label = r.str((*groups)[g], "label", gw);
                    if (const json* joints = r.member((*groups)[g], "joints", json::value_t::array, gw))
                        for (size_t k = 0; k < joints->size() && r.ok(); ++k) {
                            const std::string jw = gw + ".joints[" + std::to_string(k) + "]";
                            rg.joints.push_back({r.str((*joints)[k], "name", jw), r.str((*joints)[k], "parent", jw),
                                                 r.v3((*joints)[k], "offset", jw)});
                        }
                    raw.groups.push_back(std::move(rg));
                }
            if (!r.ok()) break;
            auto layout = core::PoseLayoutBuilder::buildOrError(raw);
            if (!layout) {
                r.fail(where + ": " + layout.message());
                break;
            }
            decls.push_back({r.str(p, "name", where), layout.value()});
        }
    }
    return decls;
}

void readAvatars(Reader& r, const json& j, const std::vector<std::string>& paths, config::Experiment& out) {
    config::Experiment* e = &out;
    if (const json* avatars = r.member(j, "avatars", json::value_t::array, "avatars"))
        for (size_t i = 0; i < avatars->size() && r.ok(); ++i) {
            const json& a = (*avatars)[i];
            const std::string where = "avatars[" + std::to_string(i) + "]";
            config::AvatarSpec spec;
            spec.pose = r.str(a, "pose", where);
            if (r.ok() && !e->graph.findPose(spec.pose)) r.fail(where + ": unknown Pose '" + spec.pose + "'");
            spec.modelPath = filePath(r, paths, a, "model", where);
            spec.model = spec.modelPath.empty() ? "mannequin" : spec.modelPath;
            if (const json* t = r.member(a, "tint", json::value_t::array, where); t && t->size() == 4)
                for (size_t k = 0; k < 4; ++k)
                    spec.tint[k] = (*t)[k].is_number() ? std::clamp((*t)[k].get<float>(), 0.0f, 1.0f) : 1.0f;
            spec.visible = r.boolean(a, "visible", where);
            spec.firstPerson = r.boolean(a, "first_person", where);
            if (const json* v = r.member(a, "views", json::value_t::object, where)) {
                spec.views.eyes = r.boolean(*v, "eyes", where + ".views");
                spec.views.mirror = r.boolean(*v, "mirror", where + ".views");
                spec.views.spectator = r.boolean(*v, "spectator", where + ".views");
            }
            if (const json* bm = r.member(a, "bone_map", json::value_t::object, where))
                for (const auto& [k, v] : bm->items())
                    if (v.is_string()) spec.boneMap[k] = v.get<std::string>();
            spec.where = {e->file, 0, 0};
            e->avatars.push_back(std::move(spec));
        }
}

void readUsers(Reader& r, const json& j, const std::vector<std::string>& paths, const std::string& user,
               config::Experiment& out, std::map<std::string, std::vector<std::string>>* userPoses) {
    config::Experiment* e = &out;
    bool found = false;
    if (const json* users = r.member(j, "users", json::value_t::array, "users"))
        for (size_t i = 0; i < users->size() && r.ok(); ++i) {
            const json& ju = (*users)[i];
            const std::string where = "users[" + std::to_string(i) + "]";
            config::UserSpec u;
            u.name = r.str(ju, "name", where);
            const std::string onLeave = r.str(ju, "on_leave", where);
            u.onLeave = onLeave == "hide"   ? config::UserSpec::OnLeave::Hide
                        : onLeave == "rest" ? config::UserSpec::OnLeave::Rest
                                            : config::UserSpec::OnLeave::Freeze;
            if (u.name == user) {
                found = true;
                u.source = config::UserSpec::Source::Headset;
                u.headlessMotion = filePath(r, paths, ju, "motion", where);
                if (ju.contains("position")) u.position = r.v3(ju, "position", where);
                if (ju.contains("heading")) u.headingDegrees = float(r.num(ju, "heading", where, -360.0, 360.0));
            } else {
                u.source = config::UserSpec::Source::None;
            }
            if (userPoses)
                if (const json* ps = r.member(ju, "poses", json::value_t::array, where))
                    for (const json& pn : *ps)
                        if (pn.is_string()) (*userPoses)[u.name].push_back(pn.get<std::string>());
            u.where = {e->file, 0, 0};
            e->users.push_back(std::move(u));
        }
    if (r.ok() && !found) r.fail("the server gave this client user '" + user + "', which the scene does not list");
}

void readSceneAndXr(Reader& r, const json& j, config::Experiment& out) {
    config::Experiment* e = &out;
    if (const json* s = r.member(j, "scene", json::value_t::object, "scene")) {
        config::SceneSpec& sc = e->scene;
        sc.floorGrid = r.boolean(*s, "floor_grid", "scene");
        if (const json* m = r.member(*s, "mirror", json::value_t::object, "scene")) {
            sc.mirror.enabled = r.boolean(*m, "enabled", "scene.mirror");
            sc.mirror.center = r.v3(*m, "center", "scene.mirror");
            sc.mirror.normal = r.v3(*m, "normal", "scene.mirror");
            sc.mirror.width = float(r.num(*m, "width", "scene.mirror", 0.1, 100.0));
            sc.mirror.height = float(r.num(*m, "height", "scene.mirror", 0.1, 100.0));
            if (r.ok() && glm::length(sc.mirror.normal) < 1e-6f) r.fail("scene.mirror: zero normal");
        }
        sc.spectatorPosition = r.v3(*s, "spectator_position", "scene");
        sc.spectatorTarget = r.v3(*s, "spectator_target", "scene");
        sc.spectatorFovDegrees = float(r.num(*s, "spectator_fov", "scene", 10.0, 150.0));
        if (const json* bg = r.member(*s, "background", json::value_t::array, "scene"); bg && bg->size() == 3)
            for (size_t k = 0; k < 3; ++k)
                sc.background[k] = (*bg)[k].is_number() ? std::clamp((*bg)[k].get<float>(), 0.0f, 1.0f) : 0.5f;
        if (r.ok() && glm::length(sc.spectatorTarget - sc.spectatorPosition) < 1e-3f)
            r.fail("scene: spectator target at its position");
    }
    if (const json* x = r.member(j, "xr", json::value_t::object, "xr")) {
        e->xr.calibrateButton = r.str(*x, "calibrate_button", "xr");
        e->xr.handTracking = r.boolean(*x, "hand_tracking", "xr");
        e->xr.trackers = r.boolean(*x, "trackers", "xr");
        e->xr.floorSpace = r.str(*x, "floor_space", "xr");
        if (const json* tb = r.member(*x, "tracker_binds", json::value_t::object, "xr"))
            for (const auto& [k, v] : tb->items())
                if (v.is_string()) e->xr.trackerBinds[k] = v.get<std::string>();
    }
}

}  // namespace

std::string sceneFileName(std::span<const uint8_t> bundle, const net::ContentHash& hash) {
    std::optional<SelfViewSection> selfView;
    bundle = splitSelfViewSection(bundle, selfView);
    std::vector<uint8_t> inflated;
    if (isDeflatedBundle(bundle)) {
        auto raw = inflateBundle(bundle, size_t(1) << 30);
        if (!raw) return {};
        inflated = std::move(raw.value());
        bundle = inflated;
    }
    if (bundle.size() < 8 || !std::equal(kMagic, kMagic + 4, bundle.begin())) return {};
    uint32_t n = 0;
    for (int i = 0; i < 4; ++i) n |= uint32_t(bundle[size_t(4 + i)]) << (8 * i);
    if (n > kMaxJsonBytes || size_t(n) > bundle.size() - 8) return {};
    const json j = json::parse(bundle.begin() + 8, bundle.begin() + 8 + n, nullptr, false);
    if (j.is_discarded() || !j.is_object() || !j.contains("files") || !j["files"].is_array()) return {};
    static constexpr char kDigits[] = "0123456789abcdef";
    std::string hex;
    for (uint8_t b : hash) {
        hex += kDigits[b >> 4];
        hex += kDigits[b & 15];
    }
    for (const json& f : j["files"])
        if (f.is_object() && f.contains("hash") && f["hash"].is_string() && f["hash"].get<std::string>() == hex &&
            f.contains("name") && f["name"].is_string())
            return std::filesystem::path(f["name"].get<std::string>()).filename().string();
    return {};
}

std::vector<std::string> posesOfUser(const config::Experiment& e, const std::string& user) {
    std::vector<std::string> out;
    for (size_t c = 0; c < e.graph.converterCount(); ++c)
        if (e.graph.converter(c).rigName() == user) out.push_back(e.graph.converter(c).output());
    return out;
}

namespace {

// The bundle; its files inline (makeSceneBundle) or apart in `parts.files` (makeSceneParts).
core::Result<SceneParts> buildBundle(const config::Experiment& e, const std::optional<std::string>& motionOf,
                                     bool inlineFiles) {
    json j;
    j["name"] = e.name;
    j["rate_hz"] = e.rateHz;
    json poses = json::array();
    for (size_t i = 0; i < e.graph.poseCount(); ++i)
        poses.push_back({{"name", e.graph.poseName(i)}, {"layout", layoutJson(*e.graph.pose(i).layout)}});
    j["poses"] = poses;

    std::vector<std::vector<uint8_t>> files;
    json fileList = json::array();
    // A file sent apart goes deflated (bundle_deflate.hpp) and is named by the hash of what is
    // sent; the client inflates it (JoinCache::linkFile).
    auto listFile = [&](const std::string& name, std::vector<uint8_t> bytes) -> size_t {
        if (!inlineFiles) bytes = deflateBundle(bytes);
        fileList.push_back(
            {{"name", name}, {"bytes", bytes.size()}, {"hash", hashHex(bytes)}, {"inline", inlineFiles}});
        files.push_back(std::move(bytes));
        return files.size() - 1;
    };
    auto addFile = [&](const std::string& path) -> core::Result<size_t> {
        auto bytes = readFile(path);
        if (!bytes) return bytes.status();
        return listFile(std::filesystem::path(path).filename().string(), std::move(bytes.value()));
    };
    // A BVH clip goes as its simulated devices' motion (sim_motion_file.hpp), a motion file of
    // the simulated runtime's: what the client's simulated headset replays, a fraction of the clip.
    auto addMotion = [&](const std::string& path) -> core::Result<size_t> {
        if (!lowerExtensionIs(path, ".bvh")) return addFile(path);
        auto text = deviceMotionOfClip(path);
        if (!text) return text.status();
        if (text->size() > core::kMaxExperimentBytes) return addFile(path);  // beyond what the runtime reads
        return listFile(std::filesystem::path(path).stem().string() + ".devices.toml",
                        std::vector<uint8_t>(text->begin(), text->end()));
    };

    json avatars = json::array();
    for (const config::AvatarSpec& a : e.avatars) {
        json av{{"pose", a.pose},
                {"tint", json::array({a.tint[0], a.tint[1], a.tint[2], a.tint[3]})},
                {"visible", a.visible},
                {"first_person", a.firstPerson},
                {"views", {{"eyes", a.views.eyes}, {"mirror", a.views.mirror}, {"spectator", a.views.spectator}}},
                {"bone_map", a.boneMap}};
        if (a.model == "mannequin") {
            av["model"] = -1;
        } else {
            auto index = addFile(a.modelPath);
            if (!index) return index.status();
            av["model"] = index.value();
        }
        avatars.push_back(av);
    }
    j["avatars"] = avatars;

    json users = json::array();
    for (const config::UserSpec& u : e.users) {
        json ju{{"name", u.name},
                {"source", config::sourceName(u.source)},
                {"on_leave", config::onLeaveName(u.onLeave)},
                {"poses", posesOfUser(e, u.name)},
                {"motion", -1}};
        if (u.source == config::UserSpec::Source::Remote && !u.headlessMotion.empty() &&
            (!motionOf || *motionOf == u.name)) {
            auto index = addMotion(u.headlessMotion);
            if (!index) return index.status();
            ju["motion"] = index.value();
        }
        // A placed remote user: its join client places its own floor space (user_placement.hpp).
        if (u.source == config::UserSpec::Source::Remote && u.position) ju["position"] = vec3(*u.position);
        if (u.source == config::UserSpec::Source::Remote && u.headingDegrees) ju["heading"] = *u.headingDegrees;
        users.push_back(ju);
    }
    j["users"] = users;

    const config::SceneSpec& s = e.scene;
    j["scene"] = {{"floor_grid", s.floorGrid},
                  {"mirror",
                   {{"enabled", s.mirror.enabled},
                    {"center", vec3(s.mirror.center)},
                    {"normal", vec3(s.mirror.normal)},
                    {"width", s.mirror.width},
                    {"height", s.mirror.height}}},
                  {"spectator_position", vec3(s.spectatorPosition)},
                  {"spectator_target", vec3(s.spectatorTarget)},
                  {"spectator_fov", s.spectatorFovDegrees},
                  {"background", json::array({s.background[0], s.background[1], s.background[2]})}};
    j["xr"] = {{"calibrate_button", e.xr.calibrateButton},
               {"hand_tracking", e.xr.handTracking},
               {"trackers", e.xr.trackers},
               {"floor_space", e.xr.floorSpace},
               {"tracker_binds", e.xr.trackerBinds}};
    j["files"] = fileList;

    const std::string text = j.dump();
    std::vector<uint8_t> out(kMagic, kMagic + 4);
    const uint32_t n = uint32_t(text.size());
    for (int i = 0; i < 4; ++i) out.push_back(uint8_t(n >> (8 * i)));
    out.insert(out.end(), text.begin(), text.end());
    SceneParts parts;
    if (inlineFiles)
        for (const auto& f : files) out.insert(out.end(), f.begin(), f.end());
    else
        for (auto& f : files) {  // each content once
            const bool again =
                std::any_of(parts.files.begin(), parts.files.end(), [&](const auto& p) { return *p == f; });
            if (!again) parts.files.push_back(std::make_shared<const std::vector<uint8_t>>(std::move(f)));
        }
    parts.bundle = deflateBundle(out);  // deflated on the wire (bundle_deflate.hpp)
    return parts;
}

}  // namespace

core::Result<std::vector<uint8_t>> makeSceneBundle(const config::Experiment& e,
                                                   const std::optional<std::string>& motionOf) {
    auto parts = buildBundle(e, motionOf, true);
    if (!parts) return parts.status();
    return std::move(parts->bundle);
}

core::Result<SceneParts> makeSceneParts(const config::Experiment& e, const std::optional<std::string>& motionOf) {
    return buildBundle(e, motionOf, false);
}

core::Result<std::unique_ptr<config::Experiment>> readSceneBundle(
    std::span<const uint8_t> bundle, const std::string& user, const std::string& cacheDir,
    std::map<std::string, std::vector<std::string>>* userPoses, const SceneFileSource* source) {
    std::vector<uint8_t> inflated;
    if (isDeflatedBundle(bundle)) {
        auto raw = inflateBundle(bundle, size_t(1) << 30);
        if (!raw) return raw.status();
        inflated = std::move(raw.value());
        bundle = inflated;
    }
    if (bundle.size() < 8 || !std::equal(kMagic, kMagic + 4, bundle.begin()))
        return core::Status::error("scene from the server: not a PoseSynth scene bundle");
    uint32_t n = 0;
    for (int i = 0; i < 4; ++i) n |= uint32_t(bundle[size_t(4 + i)]) << (8 * i);
    if (n > kMaxJsonBytes || size_t(n) > bundle.size() - 8)
        return core::Status::error("scene from the server: truncated description");
    const json j = json::parse(bundle.begin() + 8, bundle.begin() + 8 + n, nullptr, false);
    if (j.is_discarded() || !j.is_object())
        return core::Status::error("scene from the server: the description is not JSON");
    Reader r;
    // Files first: their bytes follow the description in list order.
    auto paths = readFiles(r, j, bundle, 8 + size_t(n), cacheDir, source);
    if (!paths) return paths.status();
    const std::string name = j.contains("name") && j["name"].is_string() ? j["name"].get<std::string>() : "";
    const double rateHz = r.num(j, "rate_hz", "rate_hz", 1.0, 10000.0);
    std::vector<core::PoseDecl> decls = readPoses(r, j);
    if (!r.ok()) return core::Status::error(r.error);
    auto graph = core::Graph::build(std::move(decls), {});
    if (auto* errors = std::get_if<std::vector<core::GraphError>>(&graph))
        return core::Status::error("scene from the server: " +
                                   (errors->empty() ? std::string("bad Poses") : errors->front().message));
    auto e = std::make_unique<config::Experiment>(config::Experiment{"scene from the server",
                                                                     1,
                                                                     name,
                                                                     "",
                                                                     rateHz,
                                                                     {},
                                                                     std::move(std::get<core::Graph>(graph)),
                                                                     {},
                                                                     {},
                                                                     {},
                                                                     {},
                                                                     {},
                                                                     {}});
    readAvatars(r, j, paths.value(), *e);
    readUsers(r, j, paths.value(), user, *e, userPoses);
    readSceneAndXr(r, j, *e);
    if (!r.ok()) return core::Status::error(r.error);
    return e;
}

}  // namespace posesynth::app
