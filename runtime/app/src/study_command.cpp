// `posesynth study` (study_command.hpp): loads and checks the experiment, plans the participant's
// order, opens the session folder and runs the frame loop with the protocol as one of its parts.
#include "posesynth/app/study_command.hpp"

#include "posesynth/app/cli.hpp"
#include "posesynth/app/experiment_check.hpp"
#include "posesynth/app/session_parts.hpp"
#include "study_session.hpp"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <iostream>

namespace posesynth::app {

namespace fs = std::filesystem;

CLI::App* addStudyCommand(CLI::App& app, StudyCommandOptions& o) {
    CLI::App* cmd =
        app.add_subcommand("study", "run the experiment's [study] protocol for one participant (docs/study.md)");
    cmd->add_option("experiment", o.run.file, "experiment file with a [study] section")->required();
    cmd->add_option("--participant", o.participant, "participant id: letters and digits (latin ordering: 1, 2, ...)")
        ->required();
    cmd->add_option("--session", o.session, "session number (default 1)")->check(CLI::Range(1, 999));
    cmd->add_flag("--resume", o.resume, "continue the session's folder at its first unfinished trial");
    cmd->add_option("--out", o.out, "where participant folders go (default study-data): OUT/sub-ID/ses-N/");
    cmd->add_flag(
        "--no-record", [&o](int64_t) { o.record = false; }, "no session recording beside the study's CSV files");
    RunOptions& r = o.run;
    cmd->add_option("--runtime", r.runtime, "OpenXR runtime by name or manifest path (see 'posesynth runtimes')");
    cmd->add_flag("--headless", r.headless,
                  "no headset: the simulated runtime plays the headset user's headless_motion");
    cmd->add_flag("--realtime", r.realtime, "with --headless: pace frames at the display rate");
    cmd->add_option("--seconds", r.seconds, "stop after S seconds of experiment time (--resume goes on)")
        ->check(CLI::Validator(
            [](std::string& text) -> std::string {
                double v = 0.0;  // CLI::Range alone lets NaN through
                if (!CLI::detail::lexical_cast(text, v) || !std::isfinite(v) || v < 0.0 || v > 1e7)
                    return "must be a number of seconds in [0, 1e7], got " + text;
                return {};
            },
            "SECONDS"));
    cmd->add_flag("--window", r.window, "a desktop window with the spectator view and the control panel");
    cmd->add_option("--capture", r.captureDir, "write PNGs of the views to DIR");
    cmd->add_option("--capture-every", r.captureEvery, "frames between captures (default 30)")
        ->check(CLI::Range(1, 1000000));
    cmd->add_option("--summary", r.summaryFile, "write the run summary as JSON");
    cmd->add_option("--control-port", r.controlPort, "serve the control API on 127.0.0.1:N (docs/control-api.md)")
        ->check(CLI::Range(0, 65535));
    cmd->add_option("--control-token", r.controlTokenFile, "file whose first line is the control API's token");
    cmd->add_flag("--validation", r.validation, "enable the Vulkan validation layer");
    return cmd;
}

namespace {

bool validLabel(const std::string& id) {
    if (id.empty() || id.size() > 64) return false;
    for (char c : id)
        if (!std::isalnum(static_cast<unsigned char>(c))) return false;
    return true;
}

nlohmann::json ruleJson(const config::StudyRule& r) {
    return r.text();
}

// The protocol as run: what the hash covers (a resume must find the same).
nlohmann::json protocolJson(const config::StudySpec& s, const config::StudyPlan& plan) {
    nlohmann::json conditions = nlohmann::json::object();
    for (const config::StudyCondition& c : s.conditions) {
        nlohmann::json changes = nlohmann::json::array();
        for (const core::ParameterChange& p : c.changes)
            changes.push_back({{"converter", p.converter},
                               {"parameter", p.kind == core::ParameterChange::Kind::Enable ? "enabled" : p.name},
                               {"value", p.value}});
        conditions[c.name] = changes;
    }
    nlohmann::json questionnaires = nlohmann::json::object();
    for (const config::StudyQuestionnaire& q : s.questionnaires) {
        nlohmann::json items = nlohmann::json::array();
        for (const config::StudyItem& i : q.items)
            items.push_back({{"id", i.id},
                             {"kind", config::studyItemKindName(i.kind)},
                             {"text", i.text},
                             {"points", i.points},
                             {"labels", i.labels},
                             {"min", i.min},
                             {"max", i.max},
                             {"start", i.start},
                             {"step", i.step}});
        questionnaires[q.name] = {{"title", q.title}, {"items", items}};
    }
    nlohmann::json trials = nlohmann::json::array();
    for (size_t i = 0; i < plan.trials.size(); ++i) {
        const config::PlannedTrial& t = plan.trials[i];
        trials.push_back({{"plan_index", i},
                          {"block", s.blocks[t.block].name},
                          {"trial", t.position + 1},
                          {"kind", config::studyTrialKindName(t.trial->kind)},
                          {"condition", t.trial->condition},
                          {"instruction", t.trial->instruction},
                          {"start", ruleJson(t.trial->start)},
                          {"end", ruleJson(t.trial->end)},
                          {"questionnaires", t.questionnaires}});
    }
    return {{"ordering", config::studyOrderingName(s.ordering)},
            {"conditions", conditions},
            {"questionnaires", questionnaires},
            {"trials", trials}};
}

}  // namespace

int runStudy(const StudyCommandOptions& o, std::ostream& out, std::ostream& err) {
    if (!validLabel(o.participant)) {
        err << "posesynth study: --participant '" << o.participant
            << "' must be 1 to 64 letters or digits (it names the folder sub-ID and the BIDS subject)\n";
        return kExitUsage;
    }
    auto loaded = loadExperimentFor(ExperimentCommand::Run, o.run.file, err);
    const size_t errors = printDiagnostics(loaded.diagnostics, err);
    if (!loaded.ok()) {
        err << o.run.file << ": " << errors << " error(s); nothing run\n";
        return kExitFailure;
    }
    auto experiment = std::make_unique<config::Experiment>(std::move(*loaded.experiment));
    if (!experiment->study.present) {
        err << o.run.file << ": the experiment has no [study] section (docs/experiment-format.md#study)\n";
        return kExitFailure;
    }
    StudySession session;
    session.participant = o.participant;
    session.session = o.session;
    session.spec = &experiment->study;
    auto plan = config::planStudy(experiment->study, o.participant);
    if (!plan) {
        err << o.run.file << ": " << plan.message() << '\n';
        return kExitUsage;
    }
    session.plan = std::move(plan.value());
    for (const config::UserSpec& u : experiment->users)
        if (u.source == config::UserSpec::Source::Headset) {
            session.headsetUser = u.name;
            break;
        }
    if (session.headsetUser.empty())
        err << "warning: no headset user: buttons and questionnaires cannot be answered (only the control API moves "
               "on)\n";
    const std::string dir =
        (fs::path(o.out) / ("sub-" + o.participant) / ("ses-" + std::to_string(o.session))).string();
    nlohmann::json protocol = {{"format", 1},
                               {"participant", o.participant},
                               {"session", o.session},
                               {"experiment", o.run.file},
                               {"latin_row", experiment->study.ordering == config::StudySpec::Ordering::Latin
                                                 ? nlohmann::json(session.plan.latinRow + 1)
                                                 : nlohmann::json(nullptr)},
                               {"protocol", protocolJson(experiment->study, session.plan)}};
    auto files = StudySessionFiles::open(dir, o.resume, std::move(protocol), session.plan.trials.size());
    if (!files) {
        err << "posesynth study: " << files.message() << '\n';
        return kExitRefused;
    }
    session.files = std::move(files.value());
    out << "study: participant " << o.participant << ", session " << o.session << ", " << session.plan.trials.size()
        << " trials (" << config::studyOrderingName(experiment->study.ordering)
        << (session.files->resumed() ? ", resuming after " + std::to_string(session.files->doneCount()) + " done" : "")
        << ") -> " << dir << '\n';
    RunOptions run = o.run;
    if (o.record) run.recordFile = session.files->recordingDir();
    SessionParts parts;
    parts.input.experiment = std::move(experiment);
    parts.input.command = "study";
    parts.study = &session;
    const int status = runSession(run, parts, out, err);
    if (session.finished)
        out << "study: finished; data in " << dir << '\n';
    else
        out << "study: stopped with " << session.files->doneCount() << " of " << session.plan.trials.size()
            << " trials done; continue with --resume\n";
    return status;
}

}  // namespace posesynth::app
