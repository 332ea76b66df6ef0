// The control API's answer to a line nlohmann::json refuses: the field and the value where the
// text has a number JSON cannot carry (NaN, Infinity, what Python's json.dumps writes for them)
// or one beyond a double (1e309), else where the text stops being JSON.
#include "control_detail.hpp"

#include <algorithm>
#include <cctype>
#include <vector>

namespace posesynth::app::control_detail {

using nlohmann::json;

std::string errorLine(int code, const std::string& message) {
    return json{{"jsonrpc", "2.0"}, {"id", nullptr}, {"error", {{"code", code}, {"message", message}}}}.dump();
}

namespace {

// Follows the parse to know the path of the value being read when it fails.
class PathTracker final : public nlohmann::json_sax<json> {
public:
    struct Failure {
        size_t position = 0;
        std::string lastToken;
        int id = 0;  // nlohmann's exception id: 101.. parse errors, 406 number overflow
        std::string what;
        std::string path;
    };
    Failure failure;

    bool null() override { return value(); }
    bool boolean(bool) override { return value(); }
    bool number_integer(number_integer_t) override { return value(); }
    bool number_unsigned(number_unsigned_t) override { return value(); }
    bool number_float(number_float_t, const string_t&) override { return value(); }
    bool string(string_t&) override { return value(); }
    bool binary(binary_t&) override { return value(); }
    bool start_object(std::size_t) override { return open(false); }
    bool start_array(std::size_t) override { return open(true); }
    bool end_object() override { return close(); }
    bool end_array() override { return close(); }
    bool key(string_t& k) override {
        stack_.back().key = k;
        stack_.back().awaitingValue = true;
        return true;
    }
    bool parse_error(std::size_t position, const std::string& lastToken,
                     const nlohmann::detail::exception& e) override {
        failure = {position, lastToken, e.id, e.what(), path()};
        return false;
    }

private:
    struct Level {
        bool array = false;
        size_t index = 0;
        std::string key;
        bool awaitingValue = false;
    };
    bool value() {
        if (stack_.empty()) return true;
        Level& l = stack_.back();
        if (l.array) ++l.index;
        l.awaitingValue = false;
        return true;
    }
    bool open(bool array) {
        stack_.push_back({array, 0, {}, false});
        return true;
    }
    bool close() {
        stack_.pop_back();
        return value();
    }
    // The value being read: every level's key or index; an object's key only once it was read.
    std::string path() const {
        std::string p;
        for (const Level& l : stack_) {
            if (l.array) {
                p += "[" + std::to_string(l.index) + "]";
            } else if (l.awaitingValue) {
                p += (p.empty() ? "" : ".") + l.key;
            }
        }
        return p;
    }
    std::vector<Level> stack_;
};

bool isNonFiniteWord(std::string w) {
    std::transform(w.begin(), w.end(), w.begin(), [](unsigned char ch) { return char(std::tolower(ch)); });
    if (!w.empty() && (w[0] == '-' || w[0] == '+')) w.erase(0, 1);
    return w == "nan" || w == "inf" || w == "infinity";
}

bool wordChar(char ch) {
    return std::isalnum(static_cast<unsigned char>(ch)) || ch == '.' || ch == '+' || ch == '-';
}

// The literal or number that ends at (or just before) `end`: "NaN", "-Infinity", "1e309".
std::string wordBefore(const std::string& text, size_t end) {
    end = std::min(end, text.size());
    for (int k = 0; k < 2 && end > 0 && !wordChar(text[end - 1]); ++k) --end;  // look-ahead characters
    size_t start = end;
    while (start > 0 && end - start < 40 && wordChar(text[start - 1])) --start;
    while (end < text.size() && end - start < 40 && wordChar(text[end])) ++end;
    return text.substr(start, end - start);
}

}  // namespace

std::string describeBadJson(const std::string& text) {
    PathTracker tracker;
    json::sax_parse(text, &tracker, json::input_format_t::json, true, false);
    const PathTracker::Failure& f = tracker.failure;
    const std::string where = f.path.empty() ? std::string() : f.path + ": ";
    const std::string word = wordBefore(text, f.position);
    if (f.id == 406)
        return "parse error: " + where + word +
               " is beyond the range of a double (at most about 1.8e308 either way): send a smaller number";
    if (isNonFiniteWord(word))
        return "parse error: " + where + word +
               " is not a number the API accepts (JSON has no NaN or Infinity): send a finite number";
    std::string reason = f.what;
    if (const size_t colon = reason.find(": "); colon != std::string::npos) reason = reason.substr(colon + 2);
    return "parse error: not valid JSON (" + (f.path.empty() ? std::string() : "in " + f.path + ", ") + "byte " +
           std::to_string(f.position) + ": " + reason + ")";
}

}  // namespace posesynth::app::control_detail
