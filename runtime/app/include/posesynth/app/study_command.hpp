#pragma once
// `posesynth study EXPERIMENT --participant ID [--session N] [--resume]`: runs the experiment's
// [study] protocol end to end through the frame loop (docs/study.md) and writes one folder per
// participant and session, OUT/sub-ID/ses-N/, with the session recording, trials.csv,
// answers.csv, events.csv and protocol.json.
#include "posesynth/app/run.hpp"

#include <ostream>
#include <string>

namespace CLI {
class App;
}

namespace posesynth::app {

struct StudyCommandOptions {
    RunOptions run;           // run.file: the experiment
    std::string participant;  // letters and digits (a BIDS label); latin ordering: a number
    int session = 1;
    bool resume = false;
    std::string out = "study-data";
    bool record = true;  // --no-record: no session recording beside the CSV files
};

// Adds the `study` subcommand (cli.cpp), filling `options`.
CLI::App* addStudyCommand(CLI::App& app, StudyCommandOptions& options);

// Exit codes as `run`; a folder that refuses (finished session, protocol changed) is kExitRefused.
int runStudy(const StudyCommandOptions& options, std::ostream& out, std::ostream& err);

}  // namespace posesynth::app
