// ConverterSpec: typed field access for converter factories.
#include "numbers.hpp"

#include "posesynth/config/experiment.hpp"

namespace posesynth::config {

ConverterSpec::ConverterSpec(Node table, std::string name, std::string type, Diagnostics& diagnostics,
                             const std::map<std::string, core::LayoutPtr>& poseLayouts)
    : table_(std::move(table)),
      name_(std::move(name)),
      type_(std::move(type)),
      diagnostics_(diagnostics),
      poseLayouts_(poseLayouts) {
    known_ = {"name", "type", "enabled", "input", "inputs", "output"};
    if (auto s = table_["input"].asString()) inputs_.push_back(*s);
    const Node list = table_["inputs"];
    for (size_t i = 0; i < list.size() && list.isArray(); ++i) {
        if (auto s = list.at(i).asString()) inputs_.push_back(*s);
        else diagnostics_.error(list.at(i).location(), type_ + " '" + name_ + "': inputs[" + std::to_string(i + 1) +
                                                           "] must be a Pose name (string), found " + list.at(i).typeName());
    }
    if (auto s = table_["output"].asString()) output_ = *s;
}

core::LayoutPtr ConverterSpec::layoutOf(const std::string& pose) const {
    auto it = poseLayouts_.find(pose);
    return it == poseLayouts_.end() ? nullptr : it->second;
}

SourceLocation ConverterSpec::where(std::string_view key) const {
    const Node n = table_[key];
    return n.exists() ? n.location() : table_.location();
}

bool ConverterSpec::has(std::string_view key) const { return table_[key].exists(); }

void ConverterSpec::error(std::string_view key, std::string message, std::string hint) {
    diagnostics_.error(where(key), type_ + " '" + name_ + "', field '" + std::string(key) + "': " + message,
                       std::move(hint));
}

Node ConverterSpec::field(std::string_view key) {
    known_.emplace(key);
    return table_[key];
}

double ConverterSpec::number(std::string_view key, double fallback, double min, double max) {
    const Node n = field(key);
    if (!n.exists()) return fallback;
    std::string problem;
    if (auto v = checkNumber(n, min, max, problem)) return *v;
    error(key, problem);
    return fallback;
}

int64_t ConverterSpec::integer(std::string_view key, int64_t fallback, int64_t min, int64_t max) {
    const Node n = field(key);
    if (!n.exists()) return fallback;
    std::string problem;
    if (auto v = checkWhole(n, min, max, problem)) return *v;
    error(key, problem);
    return fallback;
}

bool ConverterSpec::boolean(std::string_view key, bool fallback) {
    const Node n = field(key);
    if (!n.exists()) return fallback;
    if (auto v = n.asBool()) return *v;
    error(key, "expected true or false, found " + n.typeName());
    return fallback;
}

std::string ConverterSpec::string(std::string_view key, const std::string& fallback) {
    const Node n = field(key);
    if (!n.exists()) return fallback;
    if (auto v = n.asString()) return *v;
    error(key, "expected a string, found " + n.typeName());
    return fallback;
}

std::string ConverterSpec::choice(std::string_view key, const std::string& fallback,
                                  const std::vector<std::string>& choices) {
    const std::string v = string(key, fallback);
    for (const std::string& c : choices)
        if (c == v) return v;
    std::string list;
    for (const std::string& c : choices) list += (list.empty() ? "\"" : ", \"") + c + "\"";
    error(key, "unknown value \"" + v + "\"", "one of " + list);
    return fallback;
}

std::vector<std::string> ConverterSpec::strings(std::string_view key) {
    std::vector<std::string> out;
    const Node n = field(key);
    if (!n.exists()) return out;
    if (auto single = n.asString()) return {*single};
    if (!n.isArray()) {
        error(key, "expected a string or an array of strings, found " + n.typeName());
        return out;
    }
    for (size_t i = 0; i < n.size(); ++i) {
        if (auto s = n.at(i).asString()) out.push_back(*s);
        else diagnostics_.error(n.at(i).location(), type_ + " '" + name_ + "', field '" + std::string(key) +
                                                        "': element " + std::to_string(i + 1) + " is not a string");
    }
    return out;
}

std::optional<core::Vec3> ConverterSpec::toVec3(const Node& node) {
    std::string problem;
    return checkVec3(node, problem);
}

std::optional<core::Quat> ConverterSpec::toRotation(const Node& node) {
    std::string problem;
    return toRotation(node, problem);
}

std::optional<core::Quat> ConverterSpec::toRotation(const Node& node, std::string& problem) {
    return tomlread::checkRotation(node, problem);
}

core::Vec3 ConverterSpec::vec3(std::string_view key, core::Vec3 fallback) {
    const Node n = field(key);
    if (!n.exists()) return fallback;
    std::string problem;
    if (auto v = checkVec3(n, problem)) return *v;
    error(key, problem);
    return fallback;
}

core::Quat ConverterSpec::rotation(std::string_view key, core::Quat fallback) {
    const Node n = field(key);
    if (!n.exists()) return fallback;
    std::string problem;
    if (auto q = toRotation(n, problem)) return *q;
    error(key, problem, "Euler degrees [x, y, z] or a non-zero quaternion [w, x, y, z]");
    return fallback;
}

void ConverterSpec::reportUnknownFields() {
    for (const std::string& key : table_.keys()) {
        if (known_.count(key)) continue;
        std::string list;
        for (const std::string& k : known_) list += (list.empty() ? "" : ", ") + k;
        diagnostics_.error(table_.keyLocation(key), type_ + " '" + name_ + "': unknown field '" + key + "'",
                           "fields of " + type_ + ": " + list);
    }
}

}  // namespace posesynth::config
