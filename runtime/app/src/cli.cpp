#include "posesynth/app/cli.hpp"

#include "evaluate.hpp"
#include "posesynth/app/experiment_check.hpp"
#include "posesynth/app/export.hpp"
#include "posesynth/app/net_commands.hpp"
#include "posesynth/app/replay.hpp"
#include "posesynth/app/run.hpp"
#include "posesynth/app/study_command.hpp"
#include "posesynth/avatars/bvh_humanoid.hpp"
#include "posesynth/config/experiment.hpp"
#include "posesynth/config/plugin.hpp"
#include "posesynth/ik/full_body.hpp"
#include "posesynth/xr/runtimes.hpp"
#include "runtime_choice.hpp"

#include <CLI/CLI.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <optional>
#include <sstream>

#ifndef POSESYNTH_VERSION
#define POSESYNTH_VERSION "0.0.0"
#endif

namespace posesynth::app {

namespace {

// CLI::Range lets NaN through (every comparison with it is false).
const CLI::Validator kFinite(
    [](std::string& text) -> std::string {
        double v = 0.0;
        if (!CLI::detail::lexical_cast(text, v) || !std::isfinite(v)) return "must be a finite number, got " + text;
        return {};
    },
    "FINITE");

int validate(const std::vector<std::string>& files, bool printOrder, std::ostream& out, std::ostream& err) {
    int status = kExitOk;
    for (const std::string& file : files) {
        // The files the experiment names, loaded as `run` would (experiment_check.hpp): what run
        // fails on is an error here, what it falls back on a warning.
        auto loaded = loadExperimentFor(ExperimentCommand::Validate, file, err);
        const size_t errors = printDiagnostics(loaded.diagnostics, err);
        const size_t warnings = loaded.diagnostics.size() - errors;
        if (errors > 0) {
            err << file << ": " << errors << " error(s)\n";
            status = kExitFailure;
            continue;
        }
        out << file << ": ok (" << loaded.experiment->graph.poseCount() << " Poses, "
            << loaded.experiment->graph.converterCount() << " converters"
            << (warnings ? ", " + std::to_string(warnings) + " warning(s)" : std::string()) << ")\n";
        describeUserStarts(*loaded.experiment, out);
        if (printOrder) out << loaded.experiment->graph.describeOrder();
    }
    return status;
}

int listConverters(std::ostream& out) {
    for (const auto* e : config::ConverterRegistry::global().entries()) {
        out << e->type;
        for (size_t pad = e->type.size(); pad < 20; ++pad) out << ' ';
        out << e->summary;
        if (!e->origin.empty()) out << " [plugin " << e->origin << ']';
        out << '\n';
    }
    return kExitOk;
}

int listLayouts(bool joints, std::ostream& out) {
    for (std::string_view name : core::builtinLayoutNames()) {
        const core::LayoutPtr layout = core::builtinLayout(name);
        out << name << " (" << layout->jointCount() << " joints)\n";
        for (const core::JointGroup& g : layout->groups()) {
            out << "  " << g.label << ": " << g.count << " joints";
            if (joints) {
                out << '\n';
                for (uint32_t j = g.first; j < g.first + g.count; ++j) {
                    const int32_t parent = layout->parent(j);
                    out << "    " << j << ' ' << layout->jointName(j) << " (parent "
                        << (parent < 0 ? std::string("root") : layout->jointName(static_cast<size_t>(parent))) << ")\n";
                }
            } else {
                out << '\n';
            }
        }
    }
    return kExitOk;
}

}  // namespace

namespace {

// The subcommands, their options and what they were given.
struct Commands {
    CLI::App app{"PoseSynth: avatar-embodiment experiments as configuration", "posesynth"};
    std::vector<std::string> validateFiles;
    bool validateOrder = false;
    EvaluateOptions eval;
    RunOptions run;
    bool noPanel = false;
    ReplayOptions replay;
    bool replayHeadless = false;
    ServeOptions serve;
    JoinOptions join;
    bool noReconnect = false;
    ExportOptions exportOpts;
    StudyCommandOptions studyOpts;
    CLI::App* studyCmd = nullptr;
    std::vector<std::string> pluginPaths;
    bool layoutJoints = false;
    CLI::App *validateCmd = nullptr, *evalCmd = nullptr, *runCmd = nullptr, *replayCmd = nullptr, *serveCmd = nullptr,
             *joinCmd = nullptr, *exportCmd = nullptr, *runtimesCmd = nullptr, *convCmd = nullptr, *layoutCmd = nullptr;
};

void addValidate(Commands& c) {
    c.validateCmd =
        c.app.add_subcommand("validate", "check experiment files; print every problem with file:line:column");
    c.validateCmd->add_option("files", c.validateFiles, "experiment file(s)")->required();
    c.validateCmd->add_flag("--print-order", c.validateOrder, "print the derived converter evaluation order");
}

void addEvaluate(Commands& c) {
    EvaluateOptions& eval = c.eval;
    auto* evalCmd = c.evalCmd = c.app.add_subcommand(
        "evaluate", "run an experiment's graph offline on its scripted motion; write Poses to CSV");
    evalCmd->add_option("file", eval.file, "experiment file")->required();
    auto* framesOpt = evalCmd->add_option("--frames", eval.frames, "number of frames to evaluate")
                          ->check(CLI::Range(int64_t{0}, int64_t{100000000}));
    evalCmd->add_option("--seconds", eval.seconds, "experiment time to evaluate (default 5 s)")
        ->check(kFinite)
        ->check(CLI::Range(0.0, 1e7))
        ->excludes(framesOpt);
    evalCmd->add_option("--rate", eval.rate, "frame rate in Hz (default: the file's rate_hz, else 90)")
        ->check(kFinite)
        ->check(CLI::Range(1.0, 10000.0));
    evalCmd->add_option("--csv", eval.csv, "output CSV (default out/<experiment>.csv)");
    evalCmd->add_option("--poses", eval.poses, "comma-separated Poses to record (default all)");
    evalCmd->add_flag("--print-order", eval.printOrder, "print the converter evaluation order first");
    evalCmd->add_option(
        "--rig", eval.rigs,
        "USER=FILE.bvh: drive a user's rig (read by ik converters) from a motion-capture clip; repeatable");
    evalCmd
        ->add_option("--rig-points", eval.rigPoints,
                     "devices derived from the clip: 3 (HMD, hands), 4 (+ waist), 5 (+ feet), 6 (+ waist and feet) or "
                     "7 (+ chest)")
        ->check(CLI::IsMember({3, 4, 5, 6, 7}));
}

void addRun(Commands& c) {
    RunOptions& runOpts = c.run;
    auto* runCmd = c.runCmd =
        c.app.add_subcommand("run", "run an experiment end to end: OpenXR runtime -> graph -> avatars in the headset");
    runCmd->add_option("file", runOpts.file, "experiment file")->required();
    runCmd->add_option("--runtime", runOpts.runtime,
                       "OpenXR runtime by name or manifest path (see 'posesynth runtimes'); default: the file's [xr] "
                       "runtime, else the active one (with --headless: sim)");
    runCmd->add_flag("--headless", runOpts.headless,
                     "no headset: PoseSynth's simulated runtime (unless --runtime) in fixed-step time, Vulkan on any "
                     "device (lavapipe)");
    runCmd->add_flag("--realtime", runOpts.realtime,
                     "with --headless: pace frames at the display rate instead of fixed steps");
    auto* runFrames = runCmd->add_option("--frames", runOpts.frames, "stop after N submitted frames")
                          ->check(CLI::Range(int64_t{0}, int64_t{100000000}));
    runCmd->add_option("--seconds", runOpts.seconds, "stop after S seconds of experiment time")
        ->check(kFinite)
        ->check(CLI::Range(0.0, 1e7))
        ->excludes(runFrames);
    runCmd->add_flag("--window", runOpts.window, "open a desktop window with the spectator view and the control panel");
    runCmd
        ->add_option("--window-view", runOpts.windowView,
                     "what the window shows: spectator (the [scene] camera) or eye (what the participant sees)")
        ->check(CLI::IsMember({"spectator", "eye"}));
    runCmd->add_flag("--no-panel", c.noPanel, "the window shows the view alone, without the control panel");
    runCmd->add_option("--panel-scale", runOpts.panelScale, "font scale of the control panel, 0.5 to 3 (default 1)")
        ->check(kFinite)
        ->check(CLI::Range(0.5f, 3.0f));
    runCmd->add_option("--capture", runOpts.captureDir, "write PNGs of both eye images and the spectator view to DIR");
    runCmd->add_option("--capture-every", runOpts.captureEvery, "frames between captures (default 30)")
        ->check(CLI::Range(1, 1000000));
    runCmd->add_option("--summary", runOpts.summaryFile, "write the run summary (frames, per-stage timings) as JSON");
    runCmd->add_option("--record", runOpts.recordFile,
                       "DIR: a session recording (rigs, parameter changes, events, Poses; docs/recording.md); "
                       "FILE.csv: every Pose of every frame only (the evaluate format)");
    runCmd
        ->add_option("--control-port", runOpts.controlPort,
                     "serve the control API (JSON-RPC, docs/control-api.md) on 127.0.0.1:N (0: any free port); "
                     "default: the file's [control] port")
        ->check(CLI::Range(0, 65535));
    runCmd->add_option("--control-token", runOpts.controlTokenFile, "file whose first line is the control API's token");
    runCmd->add_flag("--validation", runOpts.validation, "enable the Vulkan validation layer and report its errors");
    runCmd
        ->add_option("--runtime-timeout", runOpts.runtimeTimeoutSeconds,
                     "seconds a lost runtime is retried without a frame before the run gives up (exit 1, summary "
                     "written); 0 = for ever (default 120)")
        ->check(kFinite)
        ->check(CLI::Range(0.0, 1e7));
}

void addReplay(Commands& c) {
    ReplayOptions& replayOpts = c.replay;
    auto* replayCmd = c.replayCmd =
        c.app.add_subcommand("replay", "replay a session recording through the graph (docs/recording.md)");
    replayCmd->add_option("dir", replayOpts.dir, "recording folder (made by run --record DIR)")->required();
    replayCmd->add_option("experiment", replayOpts.experiment, "a changed experiment file (default: the recorded one)");
    auto* replayCsv = replayCmd->add_option(
        "--csv", replayOpts.csv, "evaluate offline at the recorded clock and write every Pose to CSV (no rendering)");
    replayCmd
        ->add_flag("--headless", c.replayHeadless, "run the whole application on the simulated runtime (the default)")
        ->excludes(replayCsv);
    replayCmd->add_flag("--window", replayOpts.window, "with the desktop spectator window")->excludes(replayCsv);
    replayCmd->add_option("--record", replayOpts.record, "record the replay (a folder, or FILE.csv in run mode)");
    replayCmd->add_option("--summary", replayOpts.summary, "run mode: write the run summary as JSON");
    replayCmd->add_option("--capture", replayOpts.captureDir, "run mode: PNG captures every 30 frames")
        ->excludes(replayCsv);
}

// The run options serve and join share with run (the frame loop is the same).
void addRunFlags(CLI::App* cmd, RunOptions& r) {
    cmd->add_option("--runtime", r.runtime, "OpenXR runtime by name or manifest path (see 'posesynth runtimes')");
    cmd->add_flag("--headless", r.headless, "no headset: PoseSynth's simulated runtime, fixed-step time");
    cmd->add_flag("--realtime", r.realtime, "with --headless: pace frames at the display rate");
    auto* frames =
        cmd->add_option("--frames", r.frames, "stop after N frames")->check(CLI::Range(int64_t{0}, int64_t{100000000}));
    cmd->add_option("--seconds", r.seconds, "stop after S seconds of experiment time")
        ->check(kFinite)
        ->check(CLI::Range(0.0, 1e7))
        ->excludes(frames);
    cmd->add_flag("--window", r.window, "open a desktop window with the spectator view (serve: and the control panel)");
    cmd->add_option("--capture", r.captureDir, "write PNGs of the views to DIR");
    cmd->add_option("--capture-every", r.captureEvery, "frames between captures (default 30)")
        ->check(CLI::Range(1, 1000000));
    cmd->add_option("--summary", r.summaryFile, "write the run summary (with a \"network\" section) as JSON");
    cmd->add_option("--record", r.recordFile, "DIR: a session recording (docs/recording.md); FILE.csv: the Poses only");
    cmd->add_option("--control-port", r.controlPort, "serve the control API on 127.0.0.1:N (docs/control-api.md)")
        ->check(CLI::Range(0, 65535));
    cmd->add_option("--control-token", r.controlTokenFile, "file whose first line is the control API's token");
    cmd->add_flag("--validation", r.validation, "enable the Vulkan validation layer");
    cmd->add_option("--runtime-timeout", r.runtimeTimeoutSeconds,
                    "seconds a lost runtime is retried without a frame before giving up; 0 = for ever (default 120)")
        ->check(kFinite)
        ->check(CLI::Range(0.0, 1e7));
}

void addServeAndJoin(Commands& c) {
    ServeOptions& serveOpts = c.serve;
    auto* serveCmd = c.serveCmd =
        c.app.add_subcommand("serve", "serve a multi-user session: run the graph for every remote user's client");
    serveCmd->add_option("file", serveOpts.run.file,
                         "experiment file (users with source = \"remote\" join over the network)");
    serveCmd->add_option("--port", serveOpts.port, "UDP port (default: the file's [session] port, else 7420)")
        ->check(CLI::Range(1, 65535));
    serveCmd->add_option("--key-file", serveOpts.keyFile, "the session key (default: the file's [session] key_file)");
    serveCmd->add_option("--new-key", serveOpts.newKey, "write a new session key to this file (and serve with it)");
    serveCmd
        ->add_option("--remote", serveOpts.remote,
                     "serve these users as remote whatever their source in the file; repeatable")
        ->delimiter(',');
    serveCmd->add_flag("--lockstep", serveOpts.lockstep,
                       "evaluate tick t only once every client's rig for t is there (tests, replay)");
    addRunFlags(serveCmd, serveOpts.run);
    serveCmd
        ->add_option("--panel-scale", serveOpts.run.panelScale,
                     "with --window: font scale of the control panel, 0.5 to 3")
        ->check(kFinite)
        ->check(CLI::Range(0.5f, 3.0f));

    JoinOptions& joinOpts = c.join;
    auto* joinCmd = c.joinCmd =
        c.app.add_subcommand("join", "join a multi-user session as one of its remote users (a headset client)");
    joinCmd->add_option("address", joinOpts.address, "HOST[:PORT] of the server (default port 7420)")->required();
    joinCmd->add_option("--as", joinOpts.as, "the user to take (default: the first free one)");
    joinCmd->add_option("--key-file", joinOpts.keyFile, "the session key (the file the server was given)");
    joinCmd
        ->add_option("--connect-timeout", joinOpts.connectTimeoutSeconds, "seconds to wait for the server (default 5)")
        ->check(CLI::Range(0.1, 600.0));
    joinCmd->add_flag("--no-reconnect", c.noReconnect, "leave when the server is lost instead of reconnecting");
    addRunFlags(joinCmd, joinOpts.run);
}

void addListings(Commands& c) {
    c.runtimesCmd =
        c.app.add_subcommand("runtimes", "list the OpenXR runtimes installed on this machine (active one marked)");
    c.convCmd = c.app.add_subcommand("converters", "list the converter types experiment files can use");
    // Converter plugins, loaded before the experiment file (whose [plugins] load after them).
    for (CLI::App* cmd : {c.validateCmd, c.evalCmd, c.runCmd, c.serveCmd, c.convCmd})
        cmd->add_option("--plugin", c.pluginPaths,
                        "load converter types from a plugin (a shared library, docs/converters.md); repeatable")
            ->take_all()
            ->expected(1);
    c.layoutCmd = c.app.add_subcommand("layouts", "list the built-in Pose layouts");
    c.layoutCmd->add_flag("--joints", c.layoutJoints, "list every joint with its index and parent");
}

// Parses the command line; a help or version request is answered here. Empty: go on.
std::optional<int> parse(Commands& c, int argc, const char* const* argv, std::ostream& out, std::ostream& err) {
    CLI::App& app = c.app;
    try {
        app.parse(argc, argv);
    } catch (const CLI::CallForHelp&) {
        out << app.help();
        return kExitOk;
    } catch (const CLI::CallForAllHelp&) {
        out << app.help("", CLI::AppFormatMode::All);
        return kExitOk;
    } catch (const CLI::CallForVersion&) {
        out << app.version() << '\n';
        return kExitOk;
    } catch (const CLI::ParseError& e) {
        // A subcommand's --help lands here too, as CallForHelp thrown from the subcommand.
        if (e.get_exit_code() == static_cast<int>(CLI::ExitCodes::Success)) {
            for (const CLI::App* sub : app.get_subcommands())
                if (sub->parsed()) {
                    out << sub->help();
                    return kExitOk;
                }
            out << app.help();
            return kExitOk;
        }
        err << "posesynth: " << e.what() << "\nrun 'posesynth --help' for usage\n";
        return kExitUsage;
    }
    return std::nullopt;
}

int dispatch(Commands& c, std::ostream& out, std::ostream& err) {
    if (c.validateCmd->parsed()) return validate(c.validateFiles, c.validateOrder, out, err);
    if (c.evalCmd->parsed()) return evaluate(c.eval, out, err);
    if (c.runCmd->parsed()) {
        c.run.panel = !c.noPanel;
        return runExperiment(c.run, out, err);
    }
    if (c.replayCmd->parsed()) return replayRecording(c.replay, out, err);
    if (c.exportCmd->parsed()) return exportRecording(c.exportOpts, out, err);
    if (c.studyCmd->parsed()) return runStudy(c.studyOpts, out, err);
    if (c.serveCmd->parsed()) return serve(c.serve, out, err);
    if (c.joinCmd->parsed()) {
        c.join.reconnect = !c.noReconnect;
        return join(c.join, out, err);
    }
    if (c.runtimesCmd->parsed()) {
        out << xr::formatRuntimeList(xr::listRuntimes());
        return kExitOk;
    }
    if (c.convCmd->parsed()) return listConverters(out);
    if (c.layoutCmd->parsed()) return listLayouts(c.layoutJoints, out);
    return kExitUsage;
}

// The runtime the parsed command's session will ask the loader for (runtime_choice.hpp).
std::string startupRuntime(const Commands& c) {
    auto of = [](const RunOptions& r) { return startupRuntimeSetting(r.runtime, r.file, r.headless); };
    if (c.runCmd->parsed()) return of(c.run);
    if (c.serveCmd->parsed()) return of(c.serve.run);
    if (c.joinCmd->parsed()) return of(c.join.run);  // the server's scene carries no [xr] runtime
    if (c.studyCmd->parsed()) return of(c.studyOpts.run);
    if (c.replayCmd->parsed() && c.replay.csv.empty()) return startupRuntimeSetting("sim", "", true);
    return {};  // validate, evaluate, export and the listings open no runtime
}

}  // namespace

int runCli(int argc, const char* const* argv, std::ostream& out, std::ostream& err, const StartupFn& startup) {
    Commands c;
    c.app.set_version_flag("--version", std::string("posesynth ") + POSESYNTH_VERSION);
    c.app.require_subcommand(1);
    addValidate(c);
    addEvaluate(c);
    addRun(c);
    addReplay(c);
    c.exportCmd = addExportCommand(c.app, c.exportOpts);
    c.studyCmd = addStudyCommand(c.app, c.studyOpts);
    addServeAndJoin(c);
    addListings(c);
    if (const auto answered = parse(c, argc, argv, out, err)) return *answered;
    if (startup) startup(startupRuntime(c));
    for (const std::string& plugin : c.pluginPaths)
        if (const core::Status loaded = config::loadPlugin(plugin); !loaded) {
            err << "posesynth: --plugin " << plugin << ": " << loaded.message() << '\n';
            return kExitFailure;
        }
    return dispatch(c, out, err);
}

}  // namespace posesynth::app
