#pragma once
// `posesynth study`'s data folder for one participant and session (docs/study.md):
//   OUT/sub-ID/ses-N/protocol.json   the order used and the protocol's hash (written once)
//                    trials.csv      one row per finished trial (appended, flushed)
//                    answers.csv     one row per item answer (appended, flushed)
//                    events.csv      every state change, pause, repeat, skip (appended, flushed)
//                    recording/      the session recording of the first run (docs/recording.md);
//                    recording-2/... one more per --resume
// A trial's answers and then its row are written when it is over, so a kill loses at most the
// trial under way; --resume runs every planned trial that has no row yet.
#include "posesynth/config/study_order.hpp"
#include "posesynth/core/result.hpp"

#include <nlohmann/json.hpp>

#include <cstdio>
#include <set>
#include <string>
#include <vector>

namespace posesynth::app {

// One answer to one questionnaire item.
struct StudyAnswer {
    std::string questionnaire;
    std::string item;
    std::string kind;
    double value = 0.0;  // likert: 1..points; choice: 1..options; vas: 0..100; number: the number
    std::string label;   // likert/choice: the option's label
    uint64_t shownFrame = 0, answeredFrame = 0;
    double responseSeconds = 0.0;
};

// One trial as it ended.
struct StudyTrialRecord {
    size_t planIndex = 0;
    uint64_t startFrame = 0, endFrame = 0;
    double startTime = 0.0, endTime = 0.0;
    std::string ended;  // "duration", "button", "api", "skipped"
};

// An open session folder: the appending writers and what is already done.
class StudySessionFiles {
public:
    ~StudySessionFiles();
    // Makes (or, resuming, checks and reopens) the folder. `protocol` is protocol.json's content
    // without the hash; the hash is computed here.
    static core::Result<std::unique_ptr<StudySessionFiles>> open(const std::string& dir, bool resume,
                                                                 nlohmann::json protocol, size_t plannedTrials);

    const std::string& dir() const { return dir_; }
    const std::string& recordingDir() const { return recordingDir_; }  // this run's recording folder
    std::string recordingName() const;                                 // its name inside dir()
    bool done(size_t planIndex) const { return done_.count(planIndex) != 0; }
    size_t doneCount() const { return done_.size(); }
    bool resumed() const { return resumed_; }

    // `fixed` is the start of each row ("participant,session"); `trialFields` the plan's columns.
    void writeTrial(const std::string& fixed, const std::string& trialFields, const StudyTrialRecord& record,
                    const std::vector<StudyAnswer>& answers, const std::string& answerFields);
    void writeEvent(const std::string& fixed, uint64_t frame, double time, const std::string& event, long planIndex,
                    const std::string& detail);
    bool writeFailed() const { return failed_; }

    static std::string hashProtocol(const nlohmann::json& protocol);

private:
    core::Status openWriters();
    std::string dir_;
    std::string recordingDir_;
    std::set<size_t> done_;
    bool resumed_ = false;
    bool failed_ = false;
    std::FILE* trials_ = nullptr;
    std::FILE* answers_ = nullptr;
    std::FILE* events_ = nullptr;
};

// What the study command hands the frame loop (SessionParts::study): the plan, the folder, who.
struct StudySession {
    std::string participant;
    int session = 1;
    config::StudyPlan plan;
    const config::StudySpec* spec = nullptr;  // in the experiment the session runs
    std::unique_ptr<StudySessionFiles> files;
    std::string headsetUser;  // whose controllers answer (the first headset user)
    // Set by the runner when the last trial is over.
    bool finished = false;
};

}  // namespace posesynth::app
