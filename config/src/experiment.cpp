// The experiment-file loader: TOML -> layouts, Poses, converters -> core::Graph.
#include "builtin_converters.hpp"
#include "posesynth/config/plugin.hpp"
#include "numbers.hpp"
#include "scene_sections.hpp"

#include "posesynth/core/file_read.hpp"

#include <algorithm>
#include <filesystem>
#include <sstream>

namespace posesynth::config {

using core::LayoutPtr;

namespace {

// Built-in types registered by other modules (ConverterRegistry::addBuiltin), and the registries
// made so far (a registration that comes later is applied to them at once).
std::vector<void (*)(ConverterRegistry&)>& moduleBuiltins() {
    static std::vector<void (*)(ConverterRegistry&)> list;
    return list;
}
ConverterRegistry* gGlobal = nullptr;
ConverterRegistry* gBuiltin = nullptr;

ConverterRegistry* makeBuiltins() {
    auto* r = new ConverterRegistry();
    registerBuiltinConverters(*r);
    for (auto* registration : moduleBuiltins()) registration(*r);
    return r;
}

}  // namespace

ConverterRegistry& ConverterRegistry::global() {
    static ConverterRegistry* registry = gGlobal = makeBuiltins();
    return *registry;
}

const ConverterRegistry& ConverterRegistry::builtin() {
    static const ConverterRegistry* registry = gBuiltin = makeBuiltins();
    return *registry;
}

bool ConverterRegistry::addBuiltin(void (*registration)(ConverterRegistry&)) {
    if (!registration) return false;
    moduleBuiltins().push_back(registration);
    if (gGlobal) registration(*gGlobal);
    if (gBuiltin) registration(*gBuiltin);
    return true;
}

bool ConverterRegistry::add(Entry entry) {
    if (entry.type.empty() || find(entry.type) || !entry.factory) return false;
    entries_.push_back(std::move(entry));
    return true;
}

const ConverterRegistry::Entry* ConverterRegistry::find(std::string_view type) const {
    for (const Entry& e : entries_)
        if (e.type == type) return &e;
    return nullptr;
}

std::vector<const ConverterRegistry::Entry*> ConverterRegistry::entries() const {
    std::vector<const Entry*> out;
    for (const Entry& e : entries_) out.push_back(&e);
    return out;
}

namespace {

constexpr int kCurrentVersion = 1;

class Loader {
public:
    Loader(std::shared_ptr<const std::string> file, Node root) : file_(std::move(file)), root_(std::move(root)) {}

    LoadResult run() {
        checkTopLevel();
        readHeader();
        readLayouts();
        readPoses();
        readPlugins();
        readConverters();
        readScene();
        LoadResult result;
        if (!diagnostics_.hasErrors()) buildGraph(result);
        result.diagnostics = diagnostics_.all();
        std::stable_sort(result.diagnostics.begin(), result.diagnostics.end(), [](const Diagnostic& a, const Diagnostic& b) {
            return std::pair(a.where.line, a.where.column) < std::pair(b.where.line, b.where.column);
        });
        if (diagnostics_.hasErrors()) result.experiment.reset();
        return result;
    }

private:
    SourceLocation fileLocation() const { return {*file_, 0, 0}; }

    void checkTopLevel() {
        static const std::vector<std::string> known{"version", "name", "description", "rate_hz", "layouts", "poses",
                                                    "converters", "avatars", "users", "scene", "xr", "session", "plugins",
                                                    "control", "recording", "study"};
        checkFields(root_, known, "top level", "the top level");
    }

    void readHeader() {
        const Node version = root_["version"];
        if (!version.exists()) {
            diagnostics_.error(fileLocation(), "missing 'version'", "start the file with: version = 1");
        } else if (auto v = version.asNumber(); !v || *v != kCurrentVersion) {
            // Shown as written (1.5, 1e+308, nan), never through an integer cast.
            diagnostics_.error(version.location(), "unsupported version " + (v ? formatNumber(*v) : version.typeName()),
                               "this PoseSynth reads version = 1");
        } else {
            version_ = kCurrentVersion;
        }
        name_ = readString(root_, "name", "");
        description_ = readString(root_, "description", "");
        const Node rate = root_["rate_hz"];
        if (rate.exists()) {
            std::string problem;
            if (const auto r = checkNumber(rate, 1.0, 10000.0, problem)) rateHz_ = *r;
            else diagnostics_.error(rate.location(), "rate_hz " + problem, "e.g. rate_hz = 90");
        }
    }

    // Reports every key of `table` not in `known` (a misspelt field is an error, not ignored).
    void checkFields(const Node& table, const std::vector<std::string>& known, const std::string& who,
                     const std::string& what) {
        for (const std::string& key : table.keys())
            if (std::find(known.begin(), known.end(), key) == known.end())
                diagnostics_.error(table.keyLocation(key), who + ": unknown field '" + key + "'",
                                   "fields of " + what + ": " + quotedList(known));
    }

    std::string readString(const Node& table, std::string_view key, const std::string& fallback) {
        const Node n = table[key];
        if (!n.exists()) return fallback;
        if (auto s = n.asString()) return *s;
        diagnostics_.error(n.location(), "'" + std::string(key) + "' must be a string, found " + n.typeName());
        return fallback;
    }

    // [layouts.NAME]: base = "humanoid" (optional), groups = [ { label, count, joints = [...] } ]
    void readLayouts() {
        const Node layouts = root_["layouts"];
        if (!layouts.exists()) return;
        if (!layouts.isTable()) {
            diagnostics_.error(layouts.location(), "'layouts' must be a table of layout definitions",
                               "[layouts.my_creature] then groups = [...]");
            return;
        }
        for (const std::string& name : layouts.keys()) {
            const Node def = layouts[name];
            if (core::builtinLayout(name)) {
                diagnostics_.error(layouts.keyLocation(name), "layout name '" + name + "' is a built-in layout",
                                   "choose another name; built-ins: humanoid, left_arm, right_arm");
                continue;
            }
            if (!def.isTable()) {
                diagnostics_.error(def.location(), "layout '" + name + "' must be a table");
                continue;
            }
            if (!readLayout(name, def)) failedLayouts_.insert(name);
        }
    }

    // False when the layout has errors (reported).
    bool readLayout(const std::string& name, const Node& def) {
        core::RawLayout raw;
        size_t baseGroups = 0;
        checkFields(def, {"base", "groups"}, "layout '" + name + "'", "a layout");
        const std::string base = readString(def, "base", "");
        if (!base.empty()) {
            if (base == "humanoid") raw = core::humanoidRawLayout();
            else {
                diagnostics_.error(def["base"].location(), "layout '" + name + "': unknown base '" + base + "'",
                                   "base = \"humanoid\" extends the built-in humanoid");
                return false;
            }
            baseGroups = raw.groups.size();
        }
        raw.name = name;
        const Node groups = def["groups"];
        if (!groups.isArray()) {
            diagnostics_.error(groups.exists() ? groups.location() : def.location(),
                               "layout '" + name + "' needs groups = [ { label = ..., joints = [...] }, ... ]");
            return false;
        }
        std::vector<Node> groupNodes;
        std::vector<std::vector<Node>> jointNodes;
        for (size_t g = 0; g < groups.size(); ++g) {
            const Node group = groups.at(g);
            groupNodes.push_back(group);
            jointNodes.emplace_back();
            core::RawJointGroup rg;
            if (!group.isTable()) {
                diagnostics_.error(group.location(), "layout '" + name + "': group " + std::to_string(g + 1) + " must be a table");
                continue;
            }
            checkFields(group, {"label", "count", "joints"}, "layout '" + name + "', group", "a group");
            rg.label = readString(group, "label", "");
            if (const Node c = group["count"]; c.exists()) {
                std::string problem;
                if (const auto v = checkWhole(c, 0, 1000000, problem, "must be a whole number in")) rg.declaredCount = static_cast<int>(*v);
                else diagnostics_.error(c.location(), "layout '" + name + "': count " + problem);
            }
            const Node joints = group["joints"];
            if (!joints.isArray()) {
                diagnostics_.error(joints.exists() ? joints.location() : group.location(),
                                   "layout '" + name + "': group '" + rg.label + "' needs joints = [ { name, parent, offset }, ... ]");
            }
            for (size_t j = 0; j < joints.size(); ++j) {
                const Node joint = joints.at(j);
                jointNodes.back().push_back(joint);
                core::RawJoint rj;
                if (!joint.isTable()) {
                    diagnostics_.error(joint.location(), "layout '" + name + "': joint " + std::to_string(j + 1) +
                                                             " of group '" + rg.label + "' must be a table");
                    rg.joints.push_back(rj);
                    continue;
                }
                checkFields(joint, {"name", "parent", "offset"}, "layout '" + name + "', joint", "a joint");
                rj.name = readString(joint, "name", "");
                rj.parent = readString(joint, "parent", "");
                if (const Node o = joint["offset"]; o.exists()) {
                    std::string problem;
                    if (auto v = checkVec3(o, problem)) rj.restOffset = *v;
                    else diagnostics_.error(o.location(), "layout '" + name + "': offset of joint '" + rj.name +
                                                              "' must be [x, y, z] in metres: " + problem);
                }
                rg.joints.push_back(std::move(rj));
            }
            raw.groups.push_back(std::move(rg));
        }
        auto built = core::PoseLayoutBuilder::build(raw);
        if (auto* errors = std::get_if<std::vector<core::LayoutError>>(&built)) {
            for (const core::LayoutError& e : *errors) {
                SourceLocation where = def.location();
                const int g = e.group - static_cast<int>(baseGroups);
                if (g >= 0 && static_cast<size_t>(g) < groupNodes.size()) {
                    where = groupNodes[static_cast<size_t>(g)].location();
                    if (e.joint >= 0 && static_cast<size_t>(e.joint) < jointNodes[static_cast<size_t>(g)].size())
                        where = jointNodes[static_cast<size_t>(g)][static_cast<size_t>(e.joint)].location();
                }
                diagnostics_.error(where, "layout '" + name + "': " + e.message);
            }
            return false;
        }
        layouts_[name] = std::get<LayoutPtr>(built);
        return true;
    }

    LayoutPtr findLayout(const std::string& name) const {
        if (auto b = core::builtinLayout(name)) return b;
        auto it = layouts_.find(name);
        return it == layouts_.end() ? nullptr : it->second;
    }

    std::vector<std::string> layoutNames() const {
        std::vector<std::string> out;
        for (auto n : core::builtinLayoutNames()) out.emplace_back(n);
        for (const auto& [n, l] : layouts_) out.push_back(n);
        return out;
    }

    // [poses]: NAME = "layout" or NAME = { layout = "layout" }
    void readPoses() {
        const Node poses = root_["poses"];
        if (!poses.isTable() || poses.size() == 0) {
            diagnostics_.error(poses.exists() ? poses.location() : fileLocation(), "the experiment declares no Poses",
                               "[poses] then e.g. userA = \"humanoid\"");
            return;
        }
        for (const std::string& name : poses.keys()) {
            const Node def = poses[name];
            std::string layoutName;
            SourceLocation at = def.location();
            if (auto s = def.asString()) {
                layoutName = *s;
            } else if (def.isTable()) {
                checkFields(def, {"layout"}, "Pose '" + name + "'", "a Pose");
                layoutName = readString(def, "layout", "");
                at = def["layout"].exists() ? def["layout"].location() : def.location();
            } else {
                diagnostics_.error(def.location(), "Pose '" + name + "' must name a layout",
                                   name + " = \"humanoid\"  or  " + name + " = { layout = \"humanoid\" }");
                continue;
            }
            if (name.find('/') != std::string::npos) {
                diagnostics_.error(poses.keyLocation(name), "Pose name '" + name + "' must not contain '/'");
                continue;
            }
            const LayoutPtr layout = findLayout(layoutName);
            if (!layout && failedLayouts_.count(layoutName)) continue;  // its errors are reported already
            if (!layout) {
                diagnostics_.error(at, "Pose '" + name + "': unknown layout '" + layoutName + "'",
                                   "layouts: " + quotedList(layoutNames()));
                continue;
            }
            poseLayouts_[name] = layout;
            poseOrder_.push_back(name);
            poseLocation_[name] = poses.keyLocation(name);
        }
    }

    // [plugins] paths = ["libmylab.so", ...]: loaded before the converters, so their types can be
    // used; each path is resolved against the experiment file's folder.
    void readPlugins() {
        const Node plugins = root_["plugins"];
        if (!plugins.exists()) return;
        if (!plugins.isTable()) {
            diagnostics_.error(plugins.location(), "'plugins' must be a table", "[plugins] then paths = [\"libmylab.so\"]");
            return;
        }
        checkFields(plugins, {"paths"}, "[plugins]", "[plugins]");
        const Node paths = plugins["paths"];
        if (!paths.exists()) return;
        if (!paths.isArray()) {
            diagnostics_.error(paths.location(), "[plugins] paths must be an array of shared-library paths",
                               "paths = [\"libmylab.so\"]");
            return;
        }
        for (size_t i = 0; i < paths.size(); ++i) {
            const Node item = paths.at(i);
            const auto path = item.asString();
            if (!path || path->empty()) {
                diagnostics_.error(item.location(), "[plugins] paths: entry " + std::to_string(i + 1) +
                                                        " must be a non-empty string, found " + item.typeName());
                continue;
            }
            const std::string resolved = findPlugin(*file_, *path);
            if (const core::Status loaded = loadPlugin(resolved); !loaded) {
                std::string searched;
                if (!std::filesystem::path(*path).has_parent_path())
                    for (const std::string& dir : pluginSearchDirs()) searched += ", then " + dir + "/";
                diagnostics_.error(item.location(), "[plugins] \"" + *path + "\": " + loaded.message(),
                                   "looked for it relative to the experiment file's folder" + searched +
                                       "; build it first (the example: cmake --build build --target "
                                       "posesynth_example_plugin) or give its path (docs/converters.md, \"Plugins\")");
                failedPlugins_.push_back(*path);
                continue;
            }
            plugins_.push_back(resolved);
        }
    }

    void readConverters() {
        const Node list = root_["converters"];
        if (!list.exists()) return;
        if (!list.isArray()) {
            diagnostics_.error(list.location(), "'converters' must be an array of tables", "use [[converters]] blocks");
            return;
        }
        const ConverterRegistry& registry = ConverterRegistry::global();
        for (size_t i = 0; i < list.size(); ++i) {
            const Node table = list.at(i);
            const std::string ordinal = "converter " + std::to_string(i + 1);
            if (!table.isTable()) {
                diagnostics_.error(table.location(), ordinal + " must be a table");
                continue;
            }
            const size_t errorsBefore = diagnostics_.errorCount();
            const std::string name = readString(table, "name", "");
            if (name.empty()) diagnostics_.error(table.location(), ordinal + " has no name", "name = \"mix\"");
            const std::string label = name.empty() ? ordinal : "converter '" + name + "'";
            const std::string type = readString(table, "type", "");
            const ConverterRegistry::Entry* entry = nullptr;
            if (type.empty()) {
                diagnostics_.error(table.location(), label + " has no type", "type = \"mixer\" (see `posesynth converters`)");
            } else if (!(entry = registry.find(type))) {
                std::vector<std::string> types;
                for (const auto* e : registry.entries()) types.push_back(e->type);
                diagnostics_.error(table["type"].location(), label + ": unknown converter type '" + type + "'",
                                   failedPlugins_.empty()
                                       ? "types: " + quotedList(types)
                                       : "a type of plugin " + quotedList(failedPlugins_) +
                                             ", which did not load (above)? types: " + quotedList(types));
            }
            if (table["input"].exists() && table["inputs"].exists())
                diagnostics_.error(table["inputs"].location(), label + ": give 'input' or 'inputs', not both");
            for (const char* key : {"input", "output"})
                if (table[key].exists() && !table[key].isString())
                    diagnostics_.error(table[key].location(), label + ": '" + key + "' must be a Pose name (string)");
            if (table["inputs"].exists() && !table["inputs"].isArray())
                diagnostics_.error(table["inputs"].location(), label + ": 'inputs' must be an array of Pose names");
            const Node enabled = table["enabled"];
            if (enabled.exists() && !enabled.isBool())
                diagnostics_.error(enabled.location(), label + ": 'enabled' must be true or false");
            if (!entry || name.empty()) continue;

            ConverterSpec spec(table, name, type, diagnostics_, poseLayouts_);
            if (spec.output().empty())
                diagnostics_.error(table.location(), label + " has no output", "output = \"fused\"");
            const size_t inputCount = spec.inputs().size();
            if (inputCount < entry->minInputs || inputCount > entry->maxInputs) {
                std::string expected = entry->minInputs == entry->maxInputs ? std::to_string(entry->minInputs)
                                                                            : "at least " + std::to_string(entry->minInputs);
                diagnostics_.error(table.location(), label + " (" + type + ") takes " + expected + " input(s), has " +
                                                         std::to_string(inputCount),
                                   entry->maxInputs == 0 ? "a source has no input" : "input = \"userA\" or inputs = [\"userA\", \"userB\"]");
            }
            for (size_t a = 0; a < inputCount; ++a)
                for (size_t b = 0; b < a; ++b)
                    if (spec.inputs()[a] == spec.inputs()[b]) {
                        diagnostics_.error(table["inputs"].at(a).location(),
                                           label + " lists input '" + spec.inputs()[a] + "' twice",
                                           "each Pose can be an input once; weights say how much it counts");
                        break;
                    }
            for (const std::string& in : spec.inputs())
                if (!poseLayouts_.count(in))
                    diagnostics_.error(table[table["input"].exists() ? "input" : "inputs"].location(),
                                       label + " reads Pose '" + in + "', which is not declared",
                                       "declared Poses: " + quotedList(poseOrder_));
            if (!spec.output().empty() && !poseLayouts_.count(spec.output()))
                diagnostics_.error(table["output"].location(), label + " writes Pose '" + spec.output() + "', which is not declared",
                                   "declared Poses: " + quotedList(poseOrder_));
            // The factory runs even after a reference error so that its own field errors are
            // reported too; the converter is dropped if anything about it was wrong.
            auto converter = entry->factory(spec);
            spec.reportUnknownFields();
            if (!converter || diagnostics_.errorCount() > errorsBefore) continue;
            converterLocation_[name] = table["name"].location();
            if (auto e = enabled.asBool()) converter->setEnabled(*e);
            converters_.push_back(std::move(converter));
        }
    }

    void readScene() {
        std::set<std::string> read;
        std::vector<std::string> rigs;
        for (const auto& c : converters_) {
            for (const std::string& in : c->inputs()) read.insert(in);
            const std::string rig(c->rigName());
            if (!rig.empty() && std::find(rigs.begin(), rigs.end(), rig) == rigs.end()) rigs.push_back(rig);
        }
        std::vector<std::string> terminal;
        for (const std::string& pose : poseOrder_)
            if (!read.count(pose)) terminal.push_back(pose);
        scene_ = readSceneSections(root_, *file_, poseOrder_, terminal, rigs, diagnostics_);
    }

    void buildGraph(LoadResult& result) {
        std::vector<core::PoseDecl> decls;
        for (const std::string& name : poseOrder_) decls.push_back({name, poseLayouts_[name]});
        auto built = core::Graph::build(std::move(decls), std::move(converters_));
        if (auto* errors = std::get_if<std::vector<core::GraphError>>(&built)) {
            for (const core::GraphError& e : *errors) {
                SourceLocation where = fileLocation();
                if (!e.converters.empty() && converterLocation_.count(e.converters.front()))
                    where = converterLocation_[e.converters.front()];
                else if (!e.poses.empty() && poseLocation_.count(e.poses.front()))
                    where = poseLocation_[e.poses.front()];
                diagnostics_.error(where, e.message, hintFor(e.message));
            }
            return;
        }
        core::Graph& graph = std::get<core::Graph>(built);
        warnAboutGraph(graph);
        result.experiment.emplace(Experiment{*file_, version_, name_, description_, rateHz_, layouts_, std::move(graph),
                                             std::move(scene_.avatars), std::move(scene_.users), scene_.scene,
                                             scene_.xr, scene_.session, plugins_, scene_.control,
                                             scene_.recording});
        result.experiment->study = readStudySection(root_, result.experiment->graph, diagnostics_);
    }

    static std::string hintFor(const std::string& message) {
        if (message.starts_with("cycle")) return "a Pose cannot depend on itself; write to a new Pose instead";
        if (message.find("both write") != std::string::npos)
            return "give each converter its own groups (copy groups = [...]) or its own output Pose";
        if (message.find("same joint groups") != std::string::npos || message.find("shares no joint group") != std::string::npos)
            return "check the layouts of the Poses in [poses]";
        return {};
    }

    void warnAboutGraph(const core::Graph& graph) {
        std::set<std::string> read;
        for (size_t c = 0; c < graph.converterCount(); ++c)
            for (const std::string& in : graph.converter(c).inputs()) read.insert(in);
        for (const std::string& pose : graph.sourcePoses())
            if (read.count(pose))
                diagnostics_.warning(poseLocation_[pose], "Pose '" + pose + "' is read but no converter writes it",
                                     "it stays at rest unless set from outside (tracking, network)");
    }

    std::shared_ptr<const std::string> file_;
    Node root_;
    Diagnostics diagnostics_;
    int version_ = 0;
    std::string name_;
    std::string description_;
    double rateHz_ = 90.0;
    std::map<std::string, LayoutPtr> layouts_;
    std::set<std::string> failedLayouts_;
    std::map<std::string, LayoutPtr> poseLayouts_;
    std::vector<std::string> poseOrder_;
    std::map<std::string, SourceLocation> poseLocation_;
    std::map<std::string, SourceLocation> converterLocation_;
    std::vector<std::unique_ptr<core::Converter>> converters_;
    SceneSections scene_;
    std::vector<std::string> plugins_;
    std::vector<std::string> failedPlugins_;  // [plugins] entries that did not load
};

}  // namespace

LoadResult loadExperimentString(std::string_view text, const std::string& sourceName) {
    Diagnostics syntax;
    const auto document = tomlread::parse(text, sourceName, syntax, "see docs/experiment-format.md for the file format");
    if (!document) {
        LoadResult result;
        result.diagnostics = syntax.all();
        return result;
    }
    return Loader(std::make_shared<const std::string>(sourceName), document->root()).run();
}

LoadResult loadExperimentFile(const std::string& path) {
    auto text = core::readFileBounded(path, core::kMaxExperimentBytes, "experiment file");
    if (!text) {
        // The diagnostic names the file itself; keep only the reason.
        std::string reason = text.message();
        if (reason.starts_with(path + ": ")) reason.erase(0, path.size() + 2);
        LoadResult result;
        result.diagnostics.push_back({Diagnostic::Severity::Error, {path, 0, 0}, "cannot open the experiment file: " + reason,
                                      "check the path; examples live in config/experiments/"});
        return result;
    }
    return loadExperimentString(text.value(), path);
}

}  // namespace posesynth::config
