// Diagnostics, Node, Document and the field checks: the toml++-facing side of reader.hpp.
#include "node_access.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace posesynth::tomlread {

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

std::string Diagnostics::formatAll() const {
    std::string out;
    for (const Diagnostic& d : items_) out += (out.empty() ? "" : "\n") + d.format();
    return out;
}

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

std::optional<core::Quat> checkRotation(const Node& node, std::string& problem) {
    if (!node.isArray() || (node.size() != 3 && node.size() != 4)) {
        problem = "expected 3 or 4 numbers, found " + (node.isArray() ? "an array of " + std::to_string(node.size()) : node.typeName());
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

// ---------------------------------------------------------------------------------------------

namespace {
const toml::node* raw(const void* p) { return static_cast<const toml::node*>(p); }

SourceLocation locate(const toml::source_region& region, const std::shared_ptr<const std::string>& file) {
    return {file ? *file : std::string(), static_cast<int>(region.begin.line), static_cast<int>(region.begin.column)};
}
}  // namespace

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

struct Document::Impl {
    toml::table root;
    std::shared_ptr<const std::string> file;
};

Document::Document(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Document::Document(Document&&) noexcept = default;
Document& Document::operator=(Document&&) noexcept = default;
Document::~Document() = default;

Node Document::root() const { return NodeAccess::make(&impl_->root, impl_->file); }

Document NodeAccess::makeDocument(toml::table root, std::shared_ptr<const std::string> file) {
    return Document(std::make_unique<Document::Impl>(Document::Impl{std::move(root), std::move(file)}));
}

std::optional<Document> parse(std::string_view text, const std::string& sourceName, Diagnostics& diagnostics,
                              const std::string& syntaxHint) {
    try {
        return NodeAccess::makeDocument(toml::parse(text, sourceName), std::make_shared<const std::string>(sourceName));
    } catch (const toml::parse_error& e) {
        diagnostics.error({sourceName, static_cast<int>(e.source().begin.line), static_cast<int>(e.source().begin.column)},
                          "TOML syntax: " + std::string(e.description()), syntaxHint);
        return std::nullopt;
    }
}

// ---------------------------------------------------------------------------------------------

std::string quotedList(const std::vector<std::string>& items) {
    std::string out;
    for (const std::string& s : items) out += (out.empty() ? "\"" : ", \"") + s + "\"";
    return out;
}

void Fields::error(const Node& at, const std::string& message, std::string hint) {
    d_.error(at.location(), who_ + ": " + message, std::move(hint));
}

void Fields::known(const std::vector<std::string>& names, const std::vector<std::pair<std::string, std::string>>& retired) {
    for (const std::string& key : table_.keys()) {
        if (std::find(names.begin(), names.end(), key) != names.end()) continue;
        const auto old = std::find_if(retired.begin(), retired.end(), [&](const auto& r) { return r.first == key; });
        if (old != retired.end()) d_.error(table_.keyLocation(key), who_ + ": '" + key + "' is not read any more", old->second);
        else d_.error(table_.keyLocation(key), who_ + ": unknown field '" + key + "'", "fields: " + quotedList(names));
    }
}

std::string Fields::string(std::string_view key, std::string fallback) {
    const Node n = table_[key];
    if (!n.exists()) return fallback;
    if (auto s = n.asString()) return *s;
    error(n, "'" + std::string(key) + "' must be a string, found " + n.typeName());
    return fallback;
}

bool Fields::boolean(std::string_view key, bool fallback) {
    const Node n = table_[key];
    if (!n.exists()) return fallback;
    if (auto b = n.asBool()) return *b;
    error(n, "'" + std::string(key) + "' must be true or false, found " + n.typeName());
    return fallback;
}

double Fields::number(std::string_view key, double fallback, double lo, double hi) {
    const Node n = table_[key];
    if (!n.exists()) return fallback;
    std::string problem;
    if (auto v = checkNumber(n, lo, hi, problem, "must be a number in")) return *v;
    error(n, "'" + std::string(key) + "' " + problem);
    return fallback;
}

core::Vec3 Fields::vec3(std::string_view key, core::Vec3 fallback) {
    const Node n = table_[key];
    if (!n.exists()) return fallback;
    std::string problem;
    if (auto v = checkVec3(n, problem)) return *v;
    error(n, "'" + std::string(key) + "' must be [x, y, z] within +-1e6: " + problem);
    return fallback;
}

core::Quat Fields::rotation(std::string_view key, core::Quat fallback) {
    const Node n = table_[key];
    if (!n.exists()) return fallback;
    std::string problem;
    if (auto q = checkRotation(n, problem)) return *q;
    error(n, "'" + std::string(key) + "' must be " + kRotationForms + ": " + problem);
    return fallback;
}

}  // namespace posesynth::tomlread
