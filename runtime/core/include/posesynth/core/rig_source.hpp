#pragma once
// Where a user's rig comes from: the local headset, a motion-capture clip, a remote client, a
// recording. The frame loop samples every user's source once per frame through this one
// interface; the sources are registered by kind name (runtime/app/rig_sources.hpp), so a new kind
// (runtime/net's "remote") is a library plus one registration.

#include "posesynth/core/rig.hpp"

#include <cstdint>
#include <string>
#include <string_view>

namespace posesynth::core {

// One rig sample with the times it carries (docs/network.md, "Time").
struct RigSample {
    Rig rig;
    int64_t hostTimeNs = 0;     // this host's monotonic clock when the sample was taken; 0 = unknown
    int64_t displayTimeNs = 0;  // the time the poses describe, on this host's monotonic clock; 0 = unknown
    bool calibrate = false;     // the user made the calibrate gesture in this sample
};

// What the frame loop asks for: the frame about to be evaluated.
struct SampleRequest {
    double experimentTime = 0.0;  // seconds since the run's first frame
    uint64_t frame = 0;
    int64_t displayTimeNs = 0;  // when the frame will be shown, host monotonic ns; 0 = unknown
};

class RigSource {
public:
    virtual ~RigSource() = default;
    // The kind name experiment files use ("headset", "clip", "remote", ...).
    virtual std::string_view kind() const = 0;
    // One line for logs.
    virtual std::string describe() const = 0;
    // Fills `out` for the frame. Returns false when the source has nothing (yet): the user's rig
    // then keeps its previous value. Called on the frame thread; allocates nothing.
    virtual bool sample(const SampleRequest& request, RigSample& out) = 0;
};

}  // namespace posesynth::core
