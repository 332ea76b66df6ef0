// A recording as a BIDS-Motion dataset (BEP029, BIDS 1.9; docs/recording.md, "Export"): every
// recorded user is a participant with one tracking system, its devices (the bind points it had)
// as POS and ORNT channels, the frame times as a LATENCY channel, and the recorded parameter
// changes and trial events as events.
#include "export_data.hpp"
#include "posesynth/app/output_file.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <charconv>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#ifndef POSESYNTH_VERSION
#define POSESYNTH_VERSION "0.0.0"
#endif

namespace posesynth::app {

namespace fs = std::filesystem;
using recording::RecordedChange;
using recording::RecordedRig;

namespace {

// A BIDS label: letters and digits only.
std::string bidsLabel(const std::string& text, const std::string& fallback) {
    std::string out;
    for (char c : text)
        if (std::isalnum(static_cast<unsigned char>(c))) out += c;
    return out.empty() ? fallback : out;
}

bool isLabel(const std::string& text) {
    return !text.empty() && bidsLabel(text, "") == text;
}

// Shortest text that reads back to the same value (float data as float, times as double).
void putFloat(std::string& out, double v) {
    char buf[40];
    out.append(buf, std::to_chars(buf, buf + sizeof buf, v).ptr);
}
void putFloat32(std::string& out, float v) {
    char buf[40];
    out.append(buf, std::to_chars(buf, buf + sizeof buf, v).ptr);
}

// TSV text fields: no tabs or line breaks inside a cell.
std::string cell(const std::string& text) {
    std::string out = text;
    for (char& c : out)
        if (c == '\t' || c == '\n' || c == '\r') c = ' ';
    return out.empty() ? std::string("n/a") : out;
}

struct UserOutput {
    size_t user = 0;
    std::string subject;         // the participant label
    std::string tracksys;        // the tracking system label ("rig": the user's devices, whatever their source)
    std::string source;          // "headset", "clip", ...
    std::vector<size_t> points;  // bind points the user had (BindPoint values)
    std::vector<int64_t> row;    // per recorded frame, the user's row in rec.rigs or -1
};

std::vector<UserOutput> usersOf(const recording::Recording& rec) {
    std::vector<UserOutput> out;
    std::set<std::string> taken;
    const auto& meta = rec.meta.value("users", nlohmann::json::array());
    for (size_t u = 0; u < rec.users.size(); ++u) {
        UserOutput o;
        o.user = u;
        std::string label = bidsLabel(rec.users[u], "user" + std::to_string(u + 1));
        while (taken.count(label)) label += std::to_string(u + 1);
        taken.insert(label);
        o.subject = label;
        o.source = u < meta.size() && meta[u].is_object() ? meta[u].value("source", std::string("unknown")) : "unknown";
        o.tracksys = "rig";  // the user's tracked devices; the same label for every participant
        out.push_back(std::move(o));
    }
    std::vector<bool> used(core::kBindPointCount * out.size(), false);
    size_t frame = 0;
    for (UserOutput& o : out) o.row.assign(rec.frames.size(), -1);
    for (size_t k = 0; k < rec.rigs.size(); ++k) {
        const RecordedRig& r = rec.rigs[k];
        while (frame < rec.frames.size() && rec.frames[frame].frame < r.frame) ++frame;
        if (frame >= rec.frames.size() || r.user >= out.size()) break;
        if (rec.frames[frame].frame == r.frame) out[r.user].row[frame] = int64_t(k);
        for (size_t b = 1; b < core::kBindPointCount; ++b) {
            const core::TrackedPose& p = r.sample.rig.points[b];
            if (p.positionValid || p.orientationValid) used[r.user * core::kBindPointCount + b] = true;
        }
    }
    for (UserOutput& o : out)
        for (size_t b = 1; b < core::kBindPointCount; ++b)
            if (used[o.user * core::kBindPointCount + b]) o.points.push_back(b);
    return out;
}

std::string pointName(size_t b) {
    return recording::columnName(core::bindName(static_cast<core::BindPoint>(b)));
}

std::string channelsTsv(const UserOutput& u) {
    std::string t = "name\tcomponent\ttype\ttracked_point\tunits\treference_frame\n";
    for (size_t b : u.points) {
        const std::string p = pointName(b);
        for (const char* c : {"x", "y", "z"}) t += p + "_" + c + "\t" + c + "\tPOS\t" + p + "\tm\tglobal\n";
        for (const char* c : {"quat_x", "quat_y", "quat_z", "quat_w"})
            t += p + "_" + c + "\t" + c + "\tORNT\t" + p + "\tn/a\tglobal\n";
    }
    t += "latency\tn/a\tLATENCY\tn/a\ts\tn/a\n";
    return t;
}

std::string motionTsv(const recording::Recording& rec, const UserOutput& u) {
    std::string t;
    const double t0 = rec.frames.front().timeSeconds;
    for (size_t f = 0; f < rec.frames.size(); ++f) {
        const core::RigSample* s = u.row[f] >= 0 ? &rec.rigs[size_t(u.row[f])].sample : nullptr;
        for (size_t b : u.points) {
            const core::TrackedPose* p = s ? &s->rig.points[b] : nullptr;
            const bool pos = p && p->positionValid, ornt = p && p->orientationValid;
            for (int k = 0; k < 3; ++k) {
                if (pos)
                    putFloat32(t, p->pose.position[k]);
                else
                    t += "n/a";
                t += '\t';
            }
            const core::Quat q = p ? p->pose.rotation : core::kIdentityQuat;
            for (float c : {q.x, q.y, q.z, q.w}) {
                if (ornt)
                    putFloat32(t, c);
                else
                    t += "n/a";
                t += '\t';
            }
        }
        putFloat(t, rec.frames[f].timeSeconds - t0);
        t += '\n';
    }
    return t;
}

nlohmann::json motionJson(const LoadedRecording& l, const UserOutput& u, const std::string& task) {
    const recording::Recording& rec = l.rec;
    const double interval = meanFrameInterval(l);
    const size_t points = u.points.size();
    nlohmann::json j = {
        {"TaskName", task},
        {"SamplingFrequency", l.experiment.rateHz},
        {"SamplingFrequencyEffective", 1.0 / interval},
        {"TrackingSystemName", "OpenXR devices of PoseSynth user " + rec.users[u.user] + " (source " + u.source + ")"},
        {"SoftwareVersions", std::string("PoseSynth ") + POSESYNTH_VERSION},
        {"RecordingDuration", rec.frames.back().timeSeconds - rec.frames.front().timeSeconds + interval},
        {"TrackedPointsCount", points},
        {"MotionChannelCount", 7 * points + 1},
        {"POSChannelCount", 3 * points},
        {"ORNTChannelCount", 4 * points},
        {"LATENCYChannelCount", 1},
        {"MissingValues", "n/a"},
    };
    if (!l.experiment.description.empty()) j["TaskDescription"] = l.experiment.description;
    return j;
}

nlohmann::json channelsJson() {
    return {{"reference_frame",
             {{"Levels",
               {{"global",
                 {{"SpatialAxes", "RSP"},
                  {"RotationRule", "right-hand"},
                  {"Description",
                   "the session's floor-level world frame (OpenXR): +X right, +Y up, +Z back; metres, "
                   "unit quaternions"}}}}}}}};
}

// The time of `frame` since the first recorded frame (the time of the next frame listed).
double onsetOf(const recording::Recording& rec, uint64_t frame) {
    auto it = std::lower_bound(rec.frames.begin(), rec.frames.end(), frame,
                               [](const recording::RecordedFrame& f, uint64_t n) { return f.frame < n; });
    if (it == rec.frames.end()) --it;
    return it->timeSeconds - rec.frames.front().timeSeconds;
}

std::string eventsTsv(const recording::Recording& rec) {
    std::vector<std::pair<double, std::string>> rows = studyTrialEvents(rec);  // a study's trials, if any
    for (const RecordedChange& c : rec.changes) {
        if (c.origin == "snapshot") continue;  // the state at the start, not an event
        std::string t;
        putFloat(t, onsetOf(rec, c.frame));
        const char* kind = c.kind == RecordedChange::Kind::Event    ? "event"
                           : c.kind == RecordedChange::Kind::Enable ? "enable"
                                                                    : "parameter";
        t += std::string("\t0\t") + kind + "\t" + cell(c.converter) + "\t" + cell(c.name) + "\t";
        if (c.kind == RecordedChange::Kind::Event)
            t += "n/a";
        else
            putFloat(t, c.value);
        t += "\t" + cell(c.origin) + "\t" + cell(c.payload) + "\n";
        rows.emplace_back(onsetOf(rec, c.frame), std::move(t));
    }
    std::stable_sort(rows.begin(), rows.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    std::string t = "onset\tduration\ttrial_type\tconverter\tname\tvalue\torigin\tpayload\n";
    for (const auto& row : rows) t += row.second;
    return t;
}

nlohmann::json eventsJson() {
    return {{"trial_type",
             {{"Description", "what happened"},
              {"Levels",
               {{"parameter", "a converter parameter was set"},
                {"enable", "a converter was enabled (value 1) or disabled (0)"},
                {"event", "a trial event marked by the experimenter or a trial script"},
                {"trial", "a trial of posesynth study (trials.csv): name is its condition, duration its length"}}}}},
            {"converter", {{"Description", "the converter the change applies to"}}},
            {"name", {{"Description", "the parameter's name, or the event's label"}}},
            {"value", {{"Description", "the parameter's new value, or the enable flag"}}},
            {"origin", {{"Description", "who asked: api, panel, gesture, replay"}}},
            {"payload", {{"Description", "an event's JSON payload"}}}};
}

// dataset_description.json when the folder has none, participants.tsv with these participants added.
core::Status writeDatasetFiles(const fs::path& root, const LoadedRecording& l, const std::vector<UserOutput>& users) {
    std::error_code ec;
    if (!fs::exists(root / "dataset_description.json", ec)) {
        const nlohmann::json d = {
            {"Name", l.experiment.name.empty() ? std::string("PoseSynth recording") : l.experiment.name},
            {"BIDSVersion", "1.9.0"},
            {"DatasetType", "raw"},
            {"GeneratedBy",
             {{{"Name", "PoseSynth"}, {"Version", POSESYNTH_VERSION}, {"Description", "posesynth export --bids"}}}}};
        if (core::Status s = writeWholeFile((root / "dataset_description.json").string(), d.dump(2) + "\n"); !s)
            return s;
        const std::string readme =
            "PoseSynth session recordings exported as BIDS-Motion (posesynth export --bids).\n"
            "Each participant is one user of a session; its tracking system is that user's\n"
            "OpenXR devices (head, controllers, trackers) in the session's world frame.\n";
        if (core::Status s = writeWholeFile((root / "README").string(), readme); !s) return s;
    }
    std::string participants = "participant_id\n";
    std::set<std::string> listed;
    if (std::ifstream in(root / "participants.tsv"); in) {
        std::stringstream s;
        s << in.rdbuf();
        participants = s.str();
        std::istringstream lines(participants);
        std::string line;
        while (std::getline(lines, line)) listed.insert(line.substr(0, line.find('\t')));
        if (!participants.empty() && participants.back() != '\n') participants += '\n';
    }
    const std::string header = participants.substr(0, participants.find('\n'));
    const size_t columns = size_t(std::count(header.begin(), header.end(), '\t')) + 1;
    for (const UserOutput& u : users)
        if (!listed.count("sub-" + u.subject)) {
            participants += "sub-" + u.subject;
            for (size_t c = 1; c < columns; ++c) participants += "\tn/a";
            participants += '\n';
        }
    return writeWholeFile((root / "participants.tsv").string(), participants);
}

}  // namespace

core::Status writeBids(const LoadedRecording& l, const ExportOptions& o, std::ostream& out) {
    const std::string task = o.task.empty() ? bidsLabel(l.experiment.name, "posesynth") : o.task;
    if (!isLabel(task)) return core::Status::error("--task '" + o.task + "': a BIDS label has letters and digits only");
    if (!o.session.empty() && !isLabel(o.session))
        return core::Status::error("--session '" + o.session + "': a BIDS label has letters and digits only");
    const fs::path root(o.bidsOut);
    const std::vector<UserOutput> users = usersOf(l.rec);
    if (users.empty()) return core::Status::error(l.rec.dir + ": the recording has no users to export");
    std::error_code ec;
    fs::create_directories(root, ec);
    if (ec || !fs::is_directory(root, ec))
        return core::Status::error("--bids: cannot create " + root.string() +
                                   (ec ? ": " + ec.message() : std::string()));
    // Every file first, so that an existing one stops the export before anything is written.
    std::vector<std::pair<fs::path, std::string>> files;
    for (const UserOutput& u : users) {
        fs::path folder = root / ("sub-" + u.subject);
        std::string stem = "sub-" + u.subject;
        if (!o.session.empty()) {
            folder /= "ses-" + o.session;
            stem += "_ses-" + o.session;
        }
        folder /= "motion";
        stem += "_task-" + task;
        const std::string motion = stem + "_tracksys-" + u.tracksys;
        files.emplace_back(folder / (motion + "_motion.tsv"), motionTsv(l.rec, u));
        files.emplace_back(folder / (motion + "_channels.tsv"), channelsTsv(u));
        files.emplace_back(folder / (motion + "_channels.json"), channelsJson().dump(2) + "\n");
        files.emplace_back(folder / (motion + "_motion.json"), motionJson(l, u, task).dump(2) + "\n");
        files.emplace_back(folder / (stem + "_events.tsv"), eventsTsv(l.rec));
        files.emplace_back(folder / (stem + "_events.json"), eventsJson().dump(2) + "\n");
        out << "BIDS: " << (folder / (motion + "_motion.tsv")).lexically_normal().string() << " (user "
            << l.rec.users[u.user] << ", " << u.points.size() << " tracked points, " << l.rec.frames.size()
            << " samples)\n";
    }
    for (const auto& [path, text] : files)
        if (fs::exists(path, ec)) return core::Status::error(path.string() + ": exists already; not overwritten");
    for (const auto& [path, text] : files) {
        fs::create_directories(path.parent_path(), ec);
        if (ec)
            return core::Status::error("--bids: cannot create " + path.parent_path().string() + ": " + ec.message());
        if (core::Status s = writeWholeFile(path.string(), text); !s) return s;
    }
    return writeDatasetFiles(root, l, users);
}

}  // namespace posesynth::app
