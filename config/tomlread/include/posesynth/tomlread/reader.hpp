#pragma once
// Reading PoseSynth's TOML files (experiment files, the simulated runtime's motion files): every
// problem collected as a Diagnostic with file:line:column instead of stopping at the first, and
// the one range check and rotation convention behind every numeric field, so that each file kind
// accepts the same values with the same messages. toml++ stays out of this header (Node is opaque).
// Core types only: config and xr/sim both link it.

#include "posesynth/core/math.hpp"

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace posesynth::tomlread {

struct SourceLocation {
    std::string file;
    int line = 0;    // 1-based; 0 = unknown
    int column = 0;  // 1-based; 0 = unknown
};

struct Diagnostic {
    enum class Severity { Error = 1, Warning = 2 };
    Severity severity = Severity::Error;
    SourceLocation where;
    std::string message;
    std::string hint;
    // "file:line:column: error: message" plus "  hint: ..." on its own line when there is one.
    std::string format() const;
};

class Diagnostics {
public:
    void error(SourceLocation where, std::string message, std::string hint = {});
    void warning(SourceLocation where, std::string message, std::string hint = {});
    const std::vector<Diagnostic>& all() const { return items_; }
    bool hasErrors() const;
    size_t errorCount() const;
    // Every diagnostic formatted, one after the other, separated by newlines.
    std::string formatAll() const;

private:
    std::vector<Diagnostic> items_;
};

// A read-only view of one value in a TOML file. Opaque so that converter factories (and user
// code) never see the TOML library. A missing value is a Node for which exists() is false. A Node
// is valid while the Document it came from lives.
class Node {
public:
    Node() = default;
    bool exists() const { return node_ != nullptr; }
    bool isTable() const;
    bool isArray() const;
    bool isString() const;
    bool isNumber() const;
    bool isBool() const;
    // "table", "array", "string", "integer", "float", "boolean", "date/time", or "missing".
    std::string typeName() const;
    Node operator[](std::string_view key) const;  // table member (missing if absent)
    Node at(size_t index) const;                  // array element (missing if out of range)
    size_t size() const;                          // table members or array elements
    std::vector<std::string> keys() const;        // table keys in file order
    SourceLocation keyLocation(std::string_view key) const;  // where a table key is written
    std::optional<double> asNumber() const;
    std::optional<std::string> asString() const;
    std::optional<bool> asBool() const;
    SourceLocation location() const;

private:
    friend class NodeAccess;
    Node(const void* node, std::shared_ptr<const std::string> file) : node_(node), file_(std::move(file)) {}
    const void* node_ = nullptr;
    std::shared_ptr<const std::string> file_;
};

// A parsed file: owns the values its Nodes point into.
class Document {
public:
    Document(Document&&) noexcept;
    Document& operator=(Document&&) noexcept;
    ~Document();
    Node root() const;

private:
    friend class NodeAccess;
    struct Impl;
    explicit Document(std::unique_ptr<Impl> impl);
    std::unique_ptr<Impl> impl_;
};

// Parses `text`; `sourceName` is what diagnostics call the file. A syntax error becomes one
// diagnostic ("TOML syntax: ...", with `syntaxHint`) and nullopt.
std::optional<Document> parse(std::string_view text, const std::string& sourceName, Diagnostics& diagnostics,
                              const std::string& syntaxHint = {});

// --- Numbers -------------------------------------------------------------------------------------
// NaN, infinity, values beyond a float and fractions where a whole number is due get the same
// clear message naming what was written, and nothing reaches a cast that would be undefined.

// Coordinates and angles (metres, degrees) read into floats lie within +-kMaxCoordinate: far
// beyond any room, far from where float arithmetic of a view or FK chain breaks down.
inline constexpr double kMaxCoordinate = 1e6;

// A number as a message shows it: 1.5, 1e+308, nan, inf.
std::string formatNumber(double v);

// A finite number in [lo, hi] at `n`, or nullopt with `problem` set to e.g. "expected a number,
// found string", "must be a finite number, found nan", "must lie in [0, 1], found 1e+39"
// (`rangeWording` replaces "must lie in").
std::optional<double> checkNumber(const Node& n, double lo, double hi, std::string& problem,
                                  const char* rangeWording = "must lie in");
// The same for a whole number: "must be a whole number, found 1.5".
std::optional<int64_t> checkWhole(const Node& n, int64_t lo, int64_t hi, std::string& problem,
                                  const char* rangeWording = "must lie in");
// [x, y, z] with each element within +-kMaxCoordinate.
std::optional<core::Vec3> checkVec3(const Node& n, std::string& problem);
// A rotation as every PoseSynth file writes it: Euler degrees [x, y, z] (about fixed X, then Y,
// then Z; within +-kMaxCoordinate) or a quaternion [w, x, y, z] (any finite non-zero value,
// normalised).
std::optional<core::Quat> checkRotation(const Node& n, std::string& problem);
inline constexpr const char* kRotationForms = "Euler degrees [x, y, z] or a quaternion [w, x, y, z]";

// "a", "b", "c": a list of valid names in hints.
std::string quotedList(const std::vector<std::string>& items);

// Typed field access on one table: a wrong type or range is an error at the field, naming `who`
// ("who: 'key' must be ..."); an absent field gives the fallback.
class Fields {
public:
    Fields(Node table, std::string who, Diagnostics& d) : table_(std::move(table)), who_(std::move(who)), d_(d) {}

    // Reports every key of the table not in `names` ("who: unknown field 'x'", hint: the fields).
    // A key in `retired` (name, what to write instead) is reported as "who: 'name' is not read
    // any more" with that hint: a field an older format had.
    void known(const std::vector<std::string>& names,
               const std::vector<std::pair<std::string, std::string>>& retired = {});
    std::string string(std::string_view key, std::string fallback);
    bool boolean(std::string_view key, bool fallback);
    double number(std::string_view key, double fallback, double lo, double hi);
    core::Vec3 vec3(std::string_view key, core::Vec3 fallback);
    core::Quat rotation(std::string_view key, core::Quat fallback);
    template <size_t N>
    std::array<float, N> floats(std::string_view key, std::array<float, N> fallback, float lo, float hi) {
        const Node n = table_[key];
        if (!n.exists()) return fallback;
        std::array<float, N> out{};
        std::string problem;
        if (!n.isArray() || n.size() != N) problem = "expected " + std::to_string(N) + " numbers, found " + n.typeName();
        for (size_t i = 0; problem.empty() && i < N; ++i) {
            std::string why;
            if (const auto v = checkNumber(n.at(i), lo, hi, why)) out[i] = static_cast<float>(*v);
            else problem = "element " + std::to_string(i + 1) + " " + why;
        }
        if (!problem.empty()) {
            error(n, "'" + std::string(key) + "' must be " + std::to_string(N) + " numbers in [" + formatNumber(lo) + ", " +
                         formatNumber(hi) + "]: " + problem);
            return fallback;
        }
        return out;
    }
    Node operator[](std::string_view key) const { return table_[key]; }
    const std::string& who() const { return who_; }
    // "who: message" at `at`.
    void error(const Node& at, const std::string& message, std::string hint = {});

private:
    Node table_;
    std::string who_;
    Diagnostics& d_;
};

}  // namespace posesynth::tomlread
