#pragma once
// The users of the graph and where their rigs come from: one rig source per user, made by the
// factory registered for its source kind (SessionParts::sources), sampled once a frame into the
// graph; the observers that see every sample (recording, control API); calibrate gestures turned
// into parameter changes; and the pose-to-display figure of the local headset's samples.
#include "loop/run_env.hpp"

#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace posesynth::app {

class Users {
public:
    explicit Users(RunEnv& env) : env_(env) {}

    // A rig source for every user that has a rig in the graph (or is the local headset of a client).
    int setUp();
    void addObserver(RigObserver* observer) { observers_.push_back(observer); }
    std::vector<std::string> names() const;

    // Every user's rig from its source at `now`; with a runtime, its frame `timing`.
    void sample(const FrameTime& now, xr::Context* xr, const xr::FrameTiming& timing);
    // How far ahead of the local headset's sampling the frame is shown (missing: why it cannot be measured).
    void recordPoseToDisplay(int64_t displayTimeNs, const char* missing);
    // After an evaluation in which a calibrate gesture was seen: what the mappers measured.
    void reportCalibration();
    int64_t oldestRigNs() const { return oldestRigNs_; }

private:
    // One user of the graph and where its rig comes from.
    struct Feed {
        std::optional<size_t> rig;  // none: a client's own user, whose rig goes to the server
        std::string name;
        std::unique_ptr<core::RigSource> source;
        core::RigSample sample;
        bool local = false;  // the headset of this machine
    };
    int addUser(const config::UserSpec& user);
    void calibrate(size_t feed, uint64_t frame);

    RunEnv& env_;
    RigSourceContext context_;
    std::vector<Feed> feeds_;
    std::vector<std::pair<size_t, core::Converter*>> calibrating_;  // (feed, converter with a calibrate action)
    std::vector<RigObserver*> observers_;
    int64_t oldestRigNs_ = 0;
    bool calibrationToReport_ = false;
};

}  // namespace posesynth::app
