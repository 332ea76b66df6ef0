#pragma once
// An experiment's Poses over time as `posesynth evaluate` computes them: its recorded users and the
// headset user's headless clip replayed through the graph at the experiment's rate. Used by the
// net size test and posesynth_net_bench. Header-only; the target links posesynth::app.

#include "posesynth/app/clip_user.hpp"
#include "posesynth/config/experiment.hpp"
#include "posesynth/core/pose.hpp"
#include "posesynth/core/rig.hpp"

#include <cmath>
#include <string>
#include <vector>

namespace posesynth::test {

struct ExperimentMotion {
    std::string error;  // empty when loaded
    double rate = 90.0;
    std::vector<std::string> names;              // the graph's Poses
    std::vector<std::vector<core::Pose>> ticks;  // [tick][pose]
    std::vector<core::Rig> firstUserRigs;        // the first replayed user's devices per tick
};

inline ExperimentMotion experimentMotion(const std::string& file, double seconds) {
    ExperimentMotion out;
    auto loaded = config::loadExperimentFile(file);
    if (!loaded.ok()) {
        out.error = file + ": does not load";
        return out;
    }
    config::Experiment& experiment = *loaded.experiment;
    core::Graph& graph = experiment.graph;
    out.rate = experiment.rateHz;
    struct User {
        size_t rig;
        app::ClipUser clip;
    };
    std::vector<User> users;
    for (const config::UserSpec& u : experiment.users) {
        const auto rig = graph.findRig(u.name);
        auto clip = app::ClipUser::forUser(u);
        if (!rig || !clip) continue;
        if (!*clip) {
            out.error = clip->message();
            return out;
        }
        users.push_back({*rig, std::move(clip->value())});
    }
    for (size_t i = 0; i < graph.poseCount(); ++i) out.names.push_back(graph.poseName(i));
    const auto frames = static_cast<size_t>(std::llround(seconds * out.rate));
    for (size_t f = 0; f < frames; ++f) {
        const core::EvalContext context{double(f) / out.rate, f};
        for (size_t u = 0; u < users.size(); ++u) {
            core::Rig rig;
            users[u].clip.sample(context.timeSeconds, rig);
            graph.setRig(users[u].rig, rig);
            if (u == 0) out.firstUserRigs.push_back(rig);
        }
        graph.evaluate(context);
        std::vector<core::Pose> poses;
        for (size_t i = 0; i < graph.poseCount(); ++i) poses.push_back(graph.pose(i));
        out.ticks.push_back(std::move(poses));
    }
    return out;
}

}  // namespace posesynth::test
