// The data folder of one participant's session (study_session.hpp): made once, appended to by
// resumed runs, never overwritten.
#include "posesynth/app/pose_csv.hpp"
#include "posesynth/recording/recording.hpp"
#include "study_session.hpp"

#include <charconv>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace posesynth::app {

namespace fs = std::filesystem;

namespace {

const char* kTrialsHeader =
    "participant,session,block,block_name,trial,plan_index,kind,condition,parameters,recording,start_frame,"
    "start_time_s,end_frame,end_time_s,ended\n";
const char* kAnswersHeader =
    "participant,session,block,block_name,trial,plan_index,kind,condition,questionnaire,item,item_kind,value,label,"
    "shown_frame,answered_frame,response_time_s\n";
const char* kEventsHeader = "participant,session,recording,frame,time_s,event,plan_index,detail\n";

std::string number(double v) {
    char buf[32];
    const auto r = std::to_chars(buf, buf + sizeof buf, v);
    return std::string(buf, r.ptr);
}

std::string readAll(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
}

// The plan indices trials.csv holds rows for; an error for a file that is not ours.
core::Result<std::set<size_t>> finishedTrials(const fs::path& file) {
    std::set<size_t> done;
    std::error_code ec;
    if (!fs::exists(file, ec)) return done;
    std::istringstream in(readAll(file));
    std::string line;
    std::vector<std::string> fields;
    size_t column = 0;
    for (size_t n = 1; std::getline(in, line); ++n) {
        if (!recording::splitCsvRow(line, fields))
            return core::Result<std::set<size_t>>::failure(file.string() + ":" + std::to_string(n) +
                                                           ": unterminated quote");
        if (n == 1) {
            for (column = 0; column < fields.size() && fields[column] != "plan_index"; ++column) {
            }
            if (column == fields.size())
                return core::Result<std::set<size_t>>::failure(file.string() +
                                                               ": no plan_index column; not a study's trials.csv");
            continue;
        }
        if (fields.size() <= column) continue;  // a row cut off by a kill: that trial is not done
        size_t index = 0;
        const std::string& f = fields[column];
        const auto r = std::from_chars(f.data(), f.data() + f.size(), index);
        if (r.ec == std::errc() && r.ptr == f.data() + f.size() && fields.size() >= 15 && !fields[14].empty())
            done.insert(index);
    }
    return done;
}

std::FILE* openAppend(const fs::path& p, const char* header, std::string& error) {
    std::error_code ec;
    const bool fresh = !fs::exists(p, ec) || fs::file_size(p, ec) == 0;
    std::FILE* f = std::fopen(p.c_str(), "ab");
    if (!f) {
        error = "cannot open " + p.string() + " for appending";
        return nullptr;
    }
    if (fresh) std::fputs(header, f);
    std::fflush(f);
    return f;
}

}  // namespace

StudySessionFiles::~StudySessionFiles() {
    for (std::FILE* f : {trials_, answers_, events_})
        if (f) std::fclose(f);
}

std::string StudySessionFiles::hashProtocol(const nlohmann::json& protocol) {
    const std::string text = protocol.dump();
    uint64_t h = 0xCBF29CE484222325ull;
    for (unsigned char c : text) h = (h ^ c) * 0x100000001B3ull;
    char buf[17];
    std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
    return buf;
}

std::string StudySessionFiles::recordingName() const {
    return fs::path(recordingDir_).filename().string();
}

core::Result<std::unique_ptr<StudySessionFiles>> StudySessionFiles::open(const std::string& dir, bool resume,
                                                                         nlohmann::json protocol,
                                                                         size_t plannedTrials) {
    using R = core::Result<std::unique_ptr<StudySessionFiles>>;
    auto files = std::unique_ptr<StudySessionFiles>(new StudySessionFiles());
    files->dir_ = dir;
    const fs::path root(dir);
    const fs::path protocolFile = root / "protocol.json";
    const std::string hash = hashProtocol(protocol["protocol"]);
    std::error_code ec;
    const bool started = fs::exists(protocolFile, ec);
    if (started) {
        auto done = finishedTrials(root / "trials.csv");
        if (!done) return R::failure(done.message());
        files->done_ = std::move(done.value());
        const bool finished = files->done_.size() >= plannedTrials;
        if (!resume)
            return R::failure(dir + " already holds a " + (finished ? "finished" : "started") + " session (" +
                              std::to_string(files->done_.size()) + " of " + std::to_string(plannedTrials) +
                              " trials done); nothing was changed" +
                              (finished ? "; use another --session or participant" : "; --resume continues it"));
        nlohmann::json recorded;
        try {
            recorded = nlohmann::json::parse(readAll(protocolFile));
        } catch (const std::exception& e) {
            return R::failure(protocolFile.string() + ": not JSON: " + e.what());
        }
        if (!recorded.contains("protocol_hash") || recorded["protocol_hash"] != hash)
            return R::failure("--resume: the protocol recorded in " + protocolFile.string() +
                              " differs from the experiment file's (hash " +
                              (recorded.contains("protocol_hash") ? recorded["protocol_hash"].dump() : "missing") +
                              ", the file gives \"" + hash + "\"); nothing was changed");
        if (finished) return R::failure(dir + ": every trial of this session is done; nothing to resume");
        files->resumed_ = true;
    } else {
        if (resume) return R::failure("--resume: " + dir + " holds no session to resume (no protocol.json)");
        fs::create_directories(root, ec);
        if (ec) return R::failure("cannot make " + dir + ": " + ec.message());
        protocol["protocol_hash"] = hash;
        std::ofstream out(protocolFile, std::ios::binary);
        out << protocol.dump(2) << '\n';
        if (!out.flush()) return R::failure("cannot write " + protocolFile.string());
    }
    // This run's recording: recording/, then recording-2/, ... (never one that exists).
    for (int n = 1;; ++n) {
        const fs::path candidate = root / (n == 1 ? std::string("recording") : "recording-" + std::to_string(n));
        if (!fs::exists(candidate, ec)) {
            files->recordingDir_ = candidate.string();
            break;
        }
    }
    if (const core::Status s = files->openWriters(); !s) return R(s);
    return files;
}

core::Status StudySessionFiles::openWriters() {
    std::string error;
    const fs::path root(dir_);
    trials_ = openAppend(root / "trials.csv", kTrialsHeader, error);
    if (trials_) answers_ = openAppend(root / "answers.csv", kAnswersHeader, error);
    if (answers_) events_ = openAppend(root / "events.csv", kEventsHeader, error);
    return events_ ? core::Status::ok() : core::Status::error(error);
}

void StudySessionFiles::writeTrial(const std::string& fixed, const std::string& trialFields, const StudyTrialRecord& r,
                                   const std::vector<StudyAnswer>& answers, const std::string& answerFields) {
    for (const StudyAnswer& a : answers) {
        const std::string row = fixed + "," + answerFields + "," + csvField(a.questionnaire) + "," + csvField(a.item) +
                                "," + a.kind + "," + number(a.value) + "," + csvField(a.label) + "," +
                                std::to_string(a.shownFrame) + "," + std::to_string(a.answeredFrame) + "," +
                                number(a.responseSeconds) + "\n";
        failed_ = failed_ || std::fputs(row.c_str(), answers_) < 0;
    }
    failed_ = failed_ || std::fflush(answers_) != 0;
    const std::string row = fixed + "," + trialFields + "," + csvField(recordingName()) + "," +
                            std::to_string(r.startFrame) + "," + number(r.startTime) + "," +
                            std::to_string(r.endFrame) + "," + number(r.endTime) + "," + r.ended + "\n";
    failed_ = failed_ || std::fputs(row.c_str(), trials_) < 0 || std::fflush(trials_) != 0;
    done_.insert(r.planIndex);
}

void StudySessionFiles::writeEvent(const std::string& fixed, uint64_t frame, double time, const std::string& event,
                                   long planIndex, const std::string& detail) {
    const std::string row = fixed + "," + csvField(recordingName()) + "," + std::to_string(frame) + "," + number(time) +
                            "," + event + "," + (planIndex < 0 ? std::string() : std::to_string(planIndex)) + "," +
                            csvField(detail) + "\n";
    failed_ = failed_ || std::fputs(row.c_str(), events_) < 0 || std::fflush(events_) != 0;
}

}  // namespace posesynth::app
