#pragma once
// `posesynth run`: one experiment end to end. xrWaitFrame -> xrBeginFrame -> binds located at the
// predicted display time -> graph -> skinning -> every eye rendered into the runtime's swapchain
// images -> xrEndFrame, following the session's state changes and recovering from runtime loss.
// Nothing here is specific to a runtime: headless runs simply select PoseSynth's simulated one.
#include <cstdint>
#include <iosfwd>
#include <string>

namespace posesynth::app {

struct RunOptions {
    std::string file;
    std::string runtime;      // name or manifest path; "" = the file's [xr] runtime, else the active one
    bool headless = false;    // no headset: the simulated runtime (unless --runtime) in fixed-step time
    bool realtime = false;    // headless, but paced at the display rate instead of fixed steps
    int64_t frames = -1;      // stop after this many submitted frames
    double seconds = -1.0;    // ... or after this much experiment time
    bool window = false;      // a desktop window with the spectator view
    std::string windowView = "spectator";  // or "eye": what the participant sees (left eye)
    bool panel = true;        // the window shows the control panel beside the view
    float panelScale = 1.0f;  // --panel-scale: the panel's font scale, 0.5 to 3
    std::string captureDir;   // PNGs of the eye images and the spectator view
    int captureEvery = 30;    // frames between captures
    std::string summaryFile;  // JSON summary
    std::string recordFile;   // FILE.csv: every Pose of every frame (the format of `posesynth evaluate`);
                              // else a session recording folder (docs/recording.md)
    int controlPort = -1;     // control API port; -1: the file's [control] port (if any); 0: any free port
    std::string controlTokenFile;  // overrides [control] token_file
    bool validation = false;  // Vulkan validation layer; any error fails the run
    // A lost runtime is retried (someone may restart it); after this many seconds without a
    // frame the run gives up with exit 1 and the summary written. 0 = retry for ever.
    double runtimeTimeoutSeconds = 120.0;
    uint32_t spectatorWidth = 960;
    uint32_t spectatorHeight = 540;
};

int runExperiment(const RunOptions& options, std::ostream& out, std::ostream& err);
// The same frame loop with a command's own parts (serve, join, replay): rig sources, sinks, network hooks.
struct SessionParts;
int runSession(const RunOptions& options, SessionParts& parts, std::ostream& out, std::ostream& err);

// Installs SIGINT/SIGTERM handlers that ask the running experiment to stop cleanly (exit session,
// write captures and the summary). Idempotent.
void installInterruptHandlers();
// For tests: behave as if Ctrl-C had been pressed.
void requestInterrupt();

}  // namespace posesynth::app
