#pragma once
// `posesynth serve` and `posesynth join`: the frame loop of `run` with the network's parts added
// (runtime/net; docs/network.md). The server runs the experiment's graph for everyone; remote
// users' rigs come from their clients; every tick's Poses go to every client.
#include "posesynth/app/run.hpp"

#include <iosfwd>
#include <string>
#include <vector>

namespace posesynth::app {

struct ServeOptions {
    RunOptions run;                   // run.file: the experiment
    int port = -1;                    // -1: the experiment's [session] port
    std::string keyFile;              // the session key; default the experiment's [session] key_file
    std::string newKey;               // write a new key to this file first (and serve with it)
    std::vector<std::string> remote;  // users to serve as remote whatever their source in the file
    bool lockstep = false;            // also [session] lockstep
};

struct JoinOptions {
    RunOptions run;        // headless, runtime, window, frames/seconds, record, summary, capture
    std::string address;   // HOST[:PORT]
    std::string as;        // the user to take; empty = the first free one
    std::string keyFile;
    double connectTimeoutSeconds = 5.0;
    bool reconnect = true;
};

int serve(const ServeOptions& options, std::ostream& out, std::ostream& err);
int join(const JoinOptions& options, std::ostream& out, std::ostream& err);

}  // namespace posesynth::app
