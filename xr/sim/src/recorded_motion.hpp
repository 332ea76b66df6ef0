#pragma once
// A PoseSynth session recording (docs/recording.md) as the simulated devices' motion: one recorded
// user's head, controllers, trackers, inputs and hand joints, keyed at the recorded frame times.
// The recording's first frame is played at the session's first predicted display time (see
// Instance::motionShift), so a headless run sees frame i of the recording at its own frame i.

#include <string>

namespace posesynth::xrsim {

// True when a motion setting names a recording folder ("DIR" or "DIR#USER") rather than a file.
bool isRecordedMotion(const std::string& motion);

}  // namespace posesynth::xrsim
