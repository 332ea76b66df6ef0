#include "posesynth/recording/recording.hpp"

#include "posesynth/recording/data_file.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <filesystem>
#include <fstream>
#include <optional>

namespace posesynth::recording {

namespace fs = std::filesystem;

const char* const kHandJointNames[core::kHandJointCount] = {"palm",
                                                            "wrist",
                                                            "thumb_metacarpal",
                                                            "thumb_proximal",
                                                            "thumb_distal",
                                                            "thumb_tip",
                                                            "index_metacarpal",
                                                            "index_proximal",
                                                            "index_intermediate",
                                                            "index_distal",
                                                            "index_tip",
                                                            "middle_metacarpal",
                                                            "middle_proximal",
                                                            "middle_intermediate",
                                                            "middle_distal",
                                                            "middle_tip",
                                                            "ring_metacarpal",
                                                            "ring_proximal",
                                                            "ring_intermediate",
                                                            "ring_distal",
                                                            "ring_tip",
                                                            "little_metacarpal",
                                                            "little_proximal",
                                                            "little_intermediate",
                                                            "little_distal",
                                                            "little_tip"};

std::string columnName(std::string_view bind) {
    std::string out;
    for (char c : bind) out += c == ' ' ? '_' : char(std::tolower(static_cast<unsigned char>(c)));
    return out;
}

std::string rigHeader() {
    std::string h = "frame,user,sample_time_s,host_time_ns,display_time_ns,calibrate";
    for (size_t b = 1; b < core::kBindPointCount; ++b) {
        const std::string n = columnName(core::bindName(static_cast<core::BindPoint>(b)));
        for (const char* f :
             {"px", "py", "pz", "qw", "qx", "qy", "qz", "position_valid", "orientation_valid", "tracked"})
            h += "," + n + "_" + f;
    }
    for (const char* side : {"left", "right"})
        for (const char* f : kControllerFields) h += std::string(",") + side + "_" + f;
    return h + "\n";
}

std::string handHeader() {
    std::string h = "frame,user,hand,valid";
    for (const char* j : kHandJointNames)
        for (const char* f : {"px", "py", "pz", "qw", "qx", "qy", "qz"}) h += std::string(",") + j + "_" + f;
    return h + "\n";
}

bool splitCsvRow(std::string_view line, std::vector<std::string>& fields) {
    size_t n = 0;
    auto next = [&]() -> std::string& {
        if (n == fields.size()) fields.emplace_back();
        fields[n].clear();
        return fields[n++];
    };
    size_t i = 0;
    while (true) {
        std::string& f = next();
        if (i < line.size() && line[i] == '"') {
            ++i;
            while (true) {
                if (i >= line.size()) return false;  // unterminated quote
                if (line[i] == '"') {
                    if (i + 1 < line.size() && line[i + 1] == '"') {
                        f += '"';
                        i += 2;
                        continue;
                    }
                    ++i;
                    break;
                }
                f += line[i++];
            }
            if (i < line.size() && line[i] != ',') return false;
        } else {
            const size_t end = line.find(',', i);
            f.assign(line.substr(i, end == std::string_view::npos ? std::string_view::npos : end - i));
            i = end == std::string_view::npos ? line.size() : end;
        }
        if (i >= line.size()) break;
        ++i;  // the comma
    }
    fields.resize(n);
    return true;
}

namespace {

template <class T>
bool parseNumber(const std::string& s, T& out) {
    if (s.empty()) return false;
    const char* end = s.data() + s.size();
    auto r = std::from_chars(s.data(), end, out);
    return r.ec == std::errc() && r.ptr == end;
}

bool parseFlag(const std::string& s, bool& out) {
    if (s == "1")
        out = true;
    else if (s == "0")
        out = false;
    else
        return false;
    return true;
}

// Reads a whole CSV file (plain or .csv.gz) line by line; stops at the first row `row` refuses (or a
// torn last row) and notes where. Returns false when the file cannot be read or its header is not
// `header`.
template <class RowFn>
bool readCsv(const fs::path& path, std::string_view header, std::vector<std::string>& damage, std::string& error,
             RowFn row) {
    auto read = readDataFile(path.string());
    if (!read) {
        error = read.message();
        return false;
    }
    const std::string& text = read->text;
    const size_t damageBefore = damage.size();
    // A compressed stream that broke off inside: whatever it held before is read like a cut CSV.
    auto noteCorruption = [&] {
        if (!read->note.empty() && damage.size() == damageBefore) damage.push_back(read->note);
    };
    std::vector<std::string> fields;
    size_t pos = 0;
    size_t line = 0;
    while (pos < text.size()) {
        ++line;
        const size_t nl = text.find('\n', pos);
        if (nl == std::string::npos) {  // no line end: the writer was cut off inside this row
            damage.push_back(path.string() + ":" + std::to_string(line) +
                             ": incomplete last row (the recording was cut off); read up to line " +
                             std::to_string(line - 1));
            if (line == 1) error = path.string() + ":1: incomplete header";
            return line > 1;
        }
        std::string_view l(text.data() + pos, nl - pos);
        if (!l.empty() && l.back() == '\r') l.remove_suffix(1);
        pos = nl + 1;
        if (line == 1) {
            std::string_view want = header;
            if (!want.empty() && want.back() == '\n') want.remove_suffix(1);
            if (l != want) {
                error = path.string() + ":1: unexpected columns (not a PoseSynth recording file of format version " +
                        std::to_string(kRecordingFormatVersion) + ")";
                return false;
            }
            continue;
        }
        std::string why;
        if (!splitCsvRow(l, fields))
            why = "unterminated quoted field";
        else
            why = row(fields);
        if (!why.empty()) {
            damage.push_back(path.string() + ":" + std::to_string(line) + ": " + why + "; read up to line " +
                             std::to_string(line - 1));
            return true;
        }
    }
    noteCorruption();
    return true;
}

// The state of one readRecording call, passed from step to step.
struct Reader {
    Recording& r;
    fs::path base;
    std::string error;
    std::vector<RecordedFrame> frames;
    std::optional<uint64_t> limit;  // first frame not to trust (a damaged file's last frame)

    void limitTo(uint64_t frame) { limit = std::min(limit.value_or(UINT64_MAX), frame); }
    fs::path file(std::string_view csvName) const { return findDataFile(base.string(), csvName); }
    std::optional<size_t> userIndex(const std::string& name) const {
        for (size_t i = 0; i < r.users.size(); ++i)
            if (r.users[i] == name) return i;
        return std::nullopt;
    }
};

bool readTransform(const std::vector<std::string>& f, size_t at, core::Transform& t) {
    float x[7];
    for (size_t k = 0; k < 7; ++k)
        if (!parseNumber(f[at + k], x[k])) return false;
    t.position = {x[0], x[1], x[2]};
    t.rotation = core::Quat(x[3], x[4], x[5], x[6]);
    return true;
}

core::Status readMeta(Recording& r, const fs::path& base) {
    const std::string metaPath = (base / "meta.json").string();
    {
        std::ifstream in(base / "meta.json");
        if (!in) return core::Status::error(metaPath + ": missing; not a PoseSynth recording");
        r.meta = nlohmann::json::parse(in, nullptr, false);
        if (r.meta.is_discarded() || !r.meta.is_object()) return core::Status::error(metaPath + ": not valid JSON");
    }
    if (r.meta.value("format", std::string()) != "posesynth-recording")
        return core::Status::error(metaPath + ": \"format\" is not \"posesynth-recording\"");
    const auto& v = r.meta["format_version"];
    if (!v.is_number_integer()) return core::Status::error(metaPath + ": \"format_version\" missing or not an integer");
    r.formatVersion = v.get<int>();
    if (r.formatVersion > kRecordingFormatVersion)
        return core::Status::error(metaPath + ": recording format version " + std::to_string(r.formatVersion) +
                                   " is newer than this PoseSynth reads (" + std::to_string(kRecordingFormatVersion) +
                                   "); replay it with a newer PoseSynth (it was written by " +
                                   r.meta.value("posesynth_version", std::string("?")) + ")");
    if (r.formatVersion < 1)
        return core::Status::error(metaPath + ": format_version " + std::to_string(r.formatVersion) + " is not valid");
    try {
        const auto& e = r.meta.at("experiment");
        r.experimentFile = e.value("path", e.value("file", std::string()));
        r.experimentText = e.at("text").get<std::string>();
        for (const auto& u : r.meta.at("users")) r.users.push_back(u.at("name").get<std::string>());
        r.complete = r.meta.value("complete", false);
    } catch (const nlohmann::json::exception& ex) {
        return core::Status::error(metaPath + ": " + ex.what());
    }
    return core::Status::ok();
}

bool readFrames(Reader& rd) {
    auto& frames = rd.frames;
    return readCsv(
        rd.file("frames.csv"), kFramesHeader, rd.r.damage, rd.error,
        [&](const std::vector<std::string>& f) -> std::string {
            if (f.size() != 3) return "expected 3 columns, found " + std::to_string(f.size());
            RecordedFrame rf;
            long long display = 0;
            if (!parseNumber(f[0], rf.frame) || !parseNumber(f[1], rf.timeSeconds) || !parseNumber(f[2], display))
                return "not a number";
            if (!frames.empty() && rf.frame <= frames.back().frame) return "frame numbers go backwards";
            rf.displayTimeNs = display;
            frames.push_back(rf);
            return {};
        });
}

// One rigs.csv row into `rr`; an empty string, or what is wrong with it.
std::string parseRigRow(const Reader& rd, const std::vector<std::string>& f, RecordedRig& rr) {
    constexpr size_t kColumns =
        kRigLeadColumns + (core::kBindPointCount - 1) * kRigColumnsPerBind + 2 * kControllerColumns;
    if (f.size() != kColumns)
        return "expected " + std::to_string(kColumns) + " columns, found " + std::to_string(f.size());
    const auto user = rd.userIndex(f[1]);
    if (!user) return "unknown user '" + f[1] + "'";
    rr.user = *user;
    long long host = 0, display = 0;
    if (!parseNumber(f[0], rr.frame) || !parseNumber(f[2], rr.sample.rig.sampleTime) || !parseNumber(f[3], host) ||
        !parseNumber(f[4], display) || !parseFlag(f[5], rr.sample.calibrate))
        return "not a number";
    rr.sample.hostTimeNs = host;
    rr.sample.displayTimeNs = display;
    size_t at = kRigLeadColumns;
    for (size_t b = 1; b < core::kBindPointCount; ++b, at += kRigColumnsPerBind) {
        core::TrackedPose& p = rr.sample.rig.points[b];
        if (!readTransform(f, at, p.pose) || !parseFlag(f[at + 7], p.positionValid) ||
            !parseFlag(f[at + 8], p.orientationValid) || !parseFlag(f[at + 9], p.tracked))
            return "bad value in the columns of bind '" + std::string(core::bindName(static_cast<core::BindPoint>(b))) +
                   "'";
    }
    for (core::ControllerInput& c : rr.sample.rig.controllers) {
        if (!parseNumber(f[at], c.trigger) || !parseNumber(f[at + 1], c.grip) ||
            !parseNumber(f[at + 2], c.thumbstickX) || !parseNumber(f[at + 3], c.thumbstickY) ||
            !parseFlag(f[at + 4], c.primaryButton) || !parseFlag(f[at + 5], c.secondaryButton))
            return "bad controller input value";
        at += kControllerColumns;
    }
    return {};
}

bool readRigs(Reader& rd) {
    Recording& r = rd.r;
    uint64_t lastRigFrame = 0;
    const size_t damageBefore = r.damage.size();
    const bool ok =
        readCsv(rd.file("rigs.csv"), rigHeader(), r.damage, rd.error, [&](const std::vector<std::string>& f) {
            RecordedRig rr;
            std::string why = parseRigRow(rd, f, rr);
            if (why.empty() && !r.rigs.empty() && rr.frame < r.rigs.back().frame) why = "frame numbers go backwards";
            if (!why.empty()) return why;
            lastRigFrame = rr.frame;
            r.rigs.push_back(rr);
            return std::string();
        });
    if (ok && r.damage.size() > damageBefore && !r.rigs.empty()) rd.limitTo(lastRigFrame);  // that frame may lack rows
    return ok;
}

// hands.csv is optional: older writers or runs without hand tracking may lack it.
bool readHands(Reader& rd) {
    Recording& r = rd.r;
    const fs::path path = rd.file("hands.csv");
    std::error_code ec;
    if (!fs::exists(path, ec)) return true;
    const size_t handColumns = kHandLeadColumns + core::kHandJointCount * 7;
    size_t search = 0;
    uint64_t lastHandFrame = 0;
    const size_t damageBefore = r.damage.size();
    const bool ok =
        readCsv(path, handHeader(), r.damage, rd.error, [&](const std::vector<std::string>& f) -> std::string {
            if (f.size() != handColumns)
                return "expected " + std::to_string(handColumns) + " columns, found " + std::to_string(f.size());
            uint64_t frame = 0;
            if (!parseNumber(f[0], frame)) return "not a number";
            const auto user = rd.userIndex(f[1]);
            if (!user) return "unknown user '" + f[1] + "'";
            if (f[2] != "left" && f[2] != "right") return "hand must be left or right";
            while (search < r.rigs.size() &&
                   (r.rigs[search].frame < frame || (r.rigs[search].frame == frame && r.rigs[search].user != *user)))
                ++search;
            if (search >= r.rigs.size() || r.rigs[search].frame != frame)
                return "no rig sample of user '" + f[1] + "' at frame " + f[0];
            core::HandJoints& hand = r.rigs[search].sample.rig.hands[f[2] == "left" ? 0 : 1];
            if (!parseFlag(f[3], hand.valid)) return "bad valid flag";
            for (size_t j = 0; j < core::kHandJointCount; ++j)
                if (!readTransform(f, kHandLeadColumns + 7 * j, hand.joints[j]))
                    return "bad value in hand joint columns";
            lastHandFrame = frame;
            return {};
        });
    if (ok && r.damage.size() > damageBefore) rd.limitTo(lastHandFrame);
    return ok;
}

// One params.csv row into `c`; an empty string, or what is wrong with it.
std::string parseChangeRow(const std::vector<std::string>& f, RecordedChange& c) {
    if (f.size() != 7) return "expected 7 columns, found " + std::to_string(f.size());
    if (!parseNumber(f[0], c.frame)) return "frame is not a number";
    c.origin = f[1];
    if (f[2] == "parameter")
        c.kind = RecordedChange::Kind::Parameter;
    else if (f[2] == "enable")
        c.kind = RecordedChange::Kind::Enable;
    else if (f[2] == "event")
        c.kind = RecordedChange::Kind::Event;
    else
        return "unknown kind '" + f[2] + "' (parameter, enable or event)";
    c.converter = f[3];
    c.name = f[4];
    if (c.kind != RecordedChange::Kind::Event && !parseNumber(f[5], c.value)) return "value is not a number";
    c.payload = f[6];
    return {};
}

bool readParams(Reader& rd) {
    Recording& r = rd.r;
    const size_t damageBefore = r.damage.size();
    uint64_t lastChangeFrame = 0;
    const bool ok =
        readCsv(rd.file("params.csv"), kParamsHeader, r.damage, rd.error, [&](const std::vector<std::string>& f) {
            RecordedChange c;
            std::string why = parseChangeRow(f, c);
            if (why.empty() && !r.changes.empty() && c.frame < r.changes.back().frame)
                why = "frame numbers go backwards";
            if (!why.empty()) return why;
            lastChangeFrame = c.frame;
            r.changes.push_back(std::move(c));
            return std::string();
        });
    if (ok && r.damage.size() > damageBefore) rd.limitTo(lastChangeFrame);
    return ok;
}

// Only frames every file holds whole; a damaged file's last frame may be missing rows.
void keepWholeFrames(Reader& rd) {
    Recording& r = rd.r;
    auto& frames = rd.frames;
    if (rd.limit) {
        while (!frames.empty() && frames.back().frame >= *rd.limit) frames.pop_back();
        while (!r.rigs.empty() && r.rigs.back().frame >= *rd.limit) r.rigs.pop_back();
        while (!r.changes.empty() && r.changes.back().frame >= *rd.limit) r.changes.pop_back();
    }
    if (!frames.empty()) {
        const uint64_t last = frames.back().frame;
        while (!r.rigs.empty() && r.rigs.back().frame > last) r.rigs.pop_back();
        while (!r.changes.empty() && r.changes.back().frame > last) r.changes.pop_back();
    }
    r.frames = std::move(frames);
}

}  // namespace

core::Result<Recording> readRecording(const std::string& dir) {
    Recording r;
    r.dir = dir;
    const fs::path base(dir);
    std::error_code ec;
    if (!fs::is_directory(base, ec)) return core::Status::error(dir + ": not a recording folder (no such directory)");
    if (core::Status s = readMeta(r, base); !s) return s;
    Reader rd{r, base, {}, {}, {}};
    if (!readFrames(rd) || !readRigs(rd) || !readHands(rd) || !readParams(rd)) return core::Status::error(rd.error);
    keepWholeFrames(rd);
    return r;
}

namespace {
bool isMotionFile(std::string_view text) {
    auto endsWith = [&](std::string_view ext) {
        if (text.size() < ext.size()) return false;
        for (size_t i = 0; i < ext.size(); ++i)
            if (std::tolower(static_cast<unsigned char>(text[text.size() - ext.size() + i])) != ext[i]) return false;
        return true;
    };
    return endsWith(".toml") || endsWith(".bvh");
}
}  // namespace

bool namesRecording(const std::string& text) {
    std::error_code ec;
    if (text.empty() || isMotionFile(text)) return false;
    if (fs::is_directory(text, ec)) return true;
    const size_t hash = text.rfind('#');
    return hash != std::string::npos && hash > 0 && text.find('/', hash) == std::string::npos;
}

RecordingRef parseRecordingRef(const std::string& text) {
    std::error_code ec;
    const size_t hash = text.rfind('#');
    if (fs::is_directory(text, ec) || hash == std::string::npos || hash == 0 ||
        text.find('/', hash) != std::string::npos)
        return {text, {}};
    return {text.substr(0, hash), text.substr(hash + 1)};
}

core::Result<size_t> chooseUser(const Recording& rec, const std::string& wanted) {
    const std::string metaPath = (fs::path(rec.dir) / "meta.json").string();
    std::string names;
    for (const std::string& u : rec.users) names += (names.empty() ? "" : ", ") + u;
    if (!wanted.empty()) {
        for (size_t i = 0; i < rec.users.size(); ++i)
            if (rec.users[i] == wanted) return i;
        return core::Status::error(metaPath + ": no user '" + wanted +
                                   "' in this recording (users: " + (names.empty() ? "none" : names) + ")");
    }
    if (rec.users.empty()) return core::Status::error(metaPath + ": the recording has no users");
    if (rec.users.size() == 1) return size_t(0);
    const auto& users = rec.meta.value("users", nlohmann::json::array());
    for (size_t i = 0; i < rec.users.size() && i < users.size(); ++i)
        if (users[i].is_object() && users[i].value("source", std::string()) == "headset") return i;
    return core::Status::error(metaPath + ": the recording has users " + names +
                               " and none from a headset; name one as " + rec.dir + "#USER");
}

}  // namespace posesynth::recording
