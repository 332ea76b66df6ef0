#include "posesynth/app/cli.hpp"

#include <cstdlib>
#include <iostream>

// The process environment is changed here and nowhere else (tests/cli/no_setenv.sh): once, at
// start-up, before any thread exists. The Khronos loader reads XR_RUNTIME_JSON at
// xrCreateInstance, and on desktop Linux there is no other way to tell it which runtime to load.
int main(int argc, char** argv) {
    return posesynth::app::runCli(argc, argv, std::cout, std::cerr, [](const std::string& runtimeManifest) {
        if (!runtimeManifest.empty()) ::setenv("XR_RUNTIME_JSON", runtimeManifest.c_str(), 1);
    });
}
