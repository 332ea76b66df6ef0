// Node, Diagnostics and ConverterSpec: the TOML-facing half of config/, kept out of the headers.
#include "node_access.hpp"
#include "numbers.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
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

std::string formatNumber(double v) {
    if (std::isnan(v)) return "nan";
    if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
    std::ostringstream out;
    out.precision(10);
    out << v;
    return out.str();
}

std::optional<double> checkNumber(const Node& n, double lo, double hi, std::string& problem, const char* rangeWording) {
    const auto v = n.asNumber();
    if (!v) {
        problem = "expected a number, found " + n.typeName();
        return std::nullopt;
    }
    if (!std::isfinite(*v)) {
        problem = "must be a finite number, found " + formatNumber(*v);
        return std::nullopt;
    }
    if (*v < lo || *v > hi) {
        problem = std::string(rangeWording) + " [" + formatNumber(lo) + ", " + formatNumber(hi) + "], found " + formatNumber(*v);
        return std::nullopt;
    }
    return *v;
}

std::optional<int64_t> checkWhole(const Node& n, int64_t lo, int64_t hi, std::string& problem, const char* rangeWording) {
    // The range is checked in double before any conversion: casting 1e308 to an integer is undefined.
    const auto v = checkNumber(n, static_cast<double>(lo), static_cast<double>(hi), problem, rangeWording);
    if (!v) return std::nullopt;
    if (std::floor(*v) != *v) {
        problem = "must be a whole number, found " + formatNumber(*v);
        return std::nullopt;
    }
    return static_cast<int64_t>(*v);
}

std::optional<core::Vec3> checkVec3(const Node& n, std::string& problem) {
    if (!n.isArray() || n.size() != 3) {
        problem = "expected [x, y, z], found " + (n.isArray() ? "an array of " + std::to_string(n.size()) : n.typeName());
        return std::nullopt;
    }
    core::Vec3 out;
    for (int i = 0; i < 3; ++i) {
        std::string why;
        const auto x = checkNumber(n.at(static_cast<size_t>(i)), -kMaxCoordinate, kMaxCoordinate, why);
        if (!x) {
            problem = "element " + std::to_string(i + 1) + " " + why;
            return std::nullopt;
        }
        out[i] = static_cast<float>(*x);
    }
    return out;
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
    if (!node.isArray() || (node.size() != 3 && node.size() != 4)) {
        problem = "expected Euler degrees [x, y, z] or a quaternion [w, x, y, z]";
        return std::nullopt;
    }
    if (node.size() == 3) {
        const auto euler = checkVec3(node, problem);
        if (!euler) return std::nullopt;
        return core::quatFromEulerDegrees(*euler);
    }
    // The same range as every other number that becomes a float (1e39 would be an infinity, and
    // the length NaN); normalised in double so that large components cannot overflow the squares.
    double c[4];
    double length2 = 0.0;
    for (size_t i = 0; i < 4; ++i) {
        std::string why;
        const auto x = checkNumber(node.at(i), -kMaxCoordinate, kMaxCoordinate, why);
        if (!x) {
            problem = "element " + std::to_string(i + 1) + " " + why;
            return std::nullopt;
        }
        c[i] = *x;
    }
    const double scale = std::max({std::abs(c[0]), std::abs(c[1]), std::abs(c[2]), std::abs(c[3])});
    if (!(scale > 0.0)) {
        problem = "the quaternion [w, x, y, z] must not be zero";
        return std::nullopt;
    }
    for (double& x : c) x /= scale;  // now within [-1, 1]: the squares cannot overflow
    for (double x : c) length2 += x * x;
    const double length = std::sqrt(length2);
    return core::Quat{static_cast<float>(c[0] / length), static_cast<float>(c[1] / length), static_cast<float>(c[2] / length),
                      static_cast<float>(c[3] / length)};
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
