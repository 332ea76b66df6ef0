// Node, Diagnostics and ConverterSpec: the TOML-facing half of config/, kept out of the headers.
#include "node_access.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace posesynth::config {

std::string Diagnostic::format() const {
    std::ostringstream out;
    out << (where.file.empty() ? "<input>" : where.file);
    if (where.line > 0) out << ':' << where.line;
    if (where.column > 0) out << ':' << where.column;
    out << ": " << (severity == Severity::Error ? "error" : "warning") << ": " << message;
    if (!hint.empty()) out << "\n  hint: " << hint;
    return out.str();
}

void Diagnostics::error(SourceLocation where, std::string message, std::string hint) {
    items_.push_back({Diagnostic::Severity::Error, std::move(where), std::move(message), std::move(hint)});
}

void Diagnostics::warning(SourceLocation where, std::string message, std::string hint) {
    items_.push_back({Diagnostic::Severity::Warning, std::move(where), std::move(message), std::move(hint)});
}

bool Diagnostics::hasErrors() const { return errorCount() > 0; }

size_t Diagnostics::errorCount() const {
    size_t n = 0;
    for (const Diagnostic& d : items_) n += d.severity == Diagnostic::Severity::Error ? 1 : 0;
    return n;
}

// ---------------------------------------------------------------------------------------------

namespace {
const toml::node* raw(const void* p) { return static_cast<const toml::node*>(p); }

SourceLocation locate(const toml::source_region& region, const std::shared_ptr<const std::string>& file) {
    return {file ? *file : std::string(), static_cast<int>(region.begin.line), static_cast<int>(region.begin.column)};
}
}  // namespace

Node NodeAccess::make(const toml::node* node, std::shared_ptr<const std::string> file) {
    return Node(node, std::move(file));
}

const toml::node* NodeAccess::get(const Node& node) { return raw(node.node_); }

bool Node::isTable() const { return node_ && raw(node_)->is_table(); }
bool Node::isArray() const { return node_ && raw(node_)->is_array(); }
bool Node::isString() const { return node_ && raw(node_)->is_string(); }
bool Node::isNumber() const { return node_ && raw(node_)->is_number(); }
bool Node::isBool() const { return node_ && raw(node_)->is_boolean(); }

std::string Node::typeName() const {
    if (!node_) return "missing";
    switch (raw(node_)->type()) {
        case toml::node_type::table: return "table";
        case toml::node_type::array: return "array";
        case toml::node_type::string: return "string";
        case toml::node_type::integer: return "integer";
        case toml::node_type::floating_point: return "float";
        case toml::node_type::boolean: return "boolean";
        default: return "date/time";
    }
}

Node Node::operator[](std::string_view key) const {
    if (!isTable()) return Node(nullptr, file_);
    return Node(raw(node_)->as_table()->get(key), file_);
}

Node Node::at(size_t index) const {
    if (!isArray()) return Node(nullptr, file_);
    return Node(raw(node_)->as_array()->get(index), file_);
}

size_t Node::size() const {
    if (isTable()) return raw(node_)->as_table()->size();
    if (isArray()) return raw(node_)->as_array()->size();
    return 0;
}

std::vector<std::string> Node::keys() const {
    std::vector<std::string> out;
    if (!isTable()) return out;
    for (auto&& [key, value] : *raw(node_)->as_table()) out.emplace_back(key.str());
    // toml++ keeps keys sorted; order them as written so reports follow the file.
    std::vector<std::pair<std::pair<int, int>, std::string>> ordered;
    for (const std::string& k : out) {
        const SourceLocation l = keyLocation(k);
        ordered.push_back({{l.line, l.column}, k});
    }
    std::sort(ordered.begin(), ordered.end());
    out.clear();
    for (auto& [pos, k] : ordered) out.push_back(std::move(k));
    return out;
}

SourceLocation Node::keyLocation(std::string_view key) const {
    if (!isTable()) return location();
    const toml::table& table = *raw(node_)->as_table();
    for (auto&& [k, value] : table)
        if (k.str() == key) {
            if (k.source().begin.line > 0) return locate(k.source(), file_);
            return locate(value.source(), file_);
        }
    return location();
}

std::optional<double> Node::asNumber() const {
    if (!isNumber()) return std::nullopt;
    return raw(node_)->value<double>();
}

std::optional<std::string> Node::asString() const {
    if (!isString()) return std::nullopt;
    return raw(node_)->value<std::string>();
}

std::optional<bool> Node::asBool() const {
    if (!isBool()) return std::nullopt;
    return raw(node_)->value<bool>();
}

SourceLocation Node::location() const {
    if (!node_) return {file_ ? *file_ : std::string(), 0, 0};
    return locate(raw(node_)->source(), file_);
}

// ---------------------------------------------------------------------------------------------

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
    const auto v = n.asNumber();
    if (!v || !std::isfinite(*v)) {
        error(key, "expected a number, found " + n.typeName());
        return fallback;
    }
    if (*v < min || *v > max) {
        std::ostringstream range;
        range << "must lie in [" << min << ", " << max << "], got " << *v;
        error(key, range.str());
        return fallback;
    }
    return *v;
}

int64_t ConverterSpec::integer(std::string_view key, int64_t fallback, int64_t min, int64_t max) {
    const Node n = field(key);
    if (!n.exists()) return fallback;
    const auto v = n.asNumber();
    if (!v || std::floor(*v) != *v) {
        error(key, "expected a whole number, found " + n.typeName());
        return fallback;
    }
    if (*v < double(min) || *v > double(max)) {
        error(key, "must lie in [" + std::to_string(min) + ", " + std::to_string(max) + "], got " +
                       std::to_string(static_cast<int64_t>(*v)));
        return fallback;
    }
    return static_cast<int64_t>(*v);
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
    if (!node.isArray() || node.size() != 3) return std::nullopt;
    core::Vec3 v;
    for (int i = 0; i < 3; ++i) {
        const auto x = node.at(static_cast<size_t>(i)).asNumber();
        if (!x || !std::isfinite(*x)) return std::nullopt;
        v[i] = static_cast<float>(*x);
    }
    return v;
}

std::optional<core::Quat> ConverterSpec::toRotation(const Node& node) {
    if (!node.isArray()) return std::nullopt;
    if (node.size() == 3) {
        const auto euler = toVec3(node);
        if (!euler) return std::nullopt;
        return core::quatFromEulerDegrees(*euler);
    }
    if (node.size() != 4) return std::nullopt;
    float c[4];
    for (size_t i = 0; i < 4; ++i) {
        const auto x = node.at(i).asNumber();
        if (!x || !std::isfinite(*x)) return std::nullopt;
        c[i] = static_cast<float>(*x);
    }
    const core::Quat q{c[0], c[1], c[2], c[3]};
    const float len = glm::length(q);
    if (!(len > 1e-6f)) return std::nullopt;
    return q / len;
}

core::Vec3 ConverterSpec::vec3(std::string_view key, core::Vec3 fallback) {
    const Node n = field(key);
    if (!n.exists()) return fallback;
    if (auto v = toVec3(n)) return *v;
    error(key, "expected an array of three numbers [x, y, z], found " + n.typeName());
    return fallback;
}

core::Quat ConverterSpec::rotation(std::string_view key, core::Quat fallback) {
    const Node n = field(key);
    if (!n.exists()) return fallback;
    if (auto q = toRotation(n)) return *q;
    error(key, "expected Euler degrees [x, y, z] or a non-zero quaternion [w, x, y, z]");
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
