// Full-body IK: microseconds per solve (target <= 20 us), for 3-, 6- and 7-point input.
#include "posesynth/ik/full_body.hpp"

#include <benchmark/benchmark.h>

#include <cmath>
#include <vector>

namespace {

using namespace posesynth;

// A moving user: walking forward, swaying, reaching with both hands.
core::Rig movingRig(int frame, int points) {
    const float t = static_cast<float>(frame) / 90.0f;
    core::Rig rig;
    rig.sampleTime = t;
    const core::Vec3 body{0.1f * std::sin(t * 2.0f), 0.0f, 0.6f * t};
    rig.set(core::BindPoint::Head,
            core::Transform{body + core::Vec3{0.0f, 1.62f - 0.05f * std::sin(t * 4.0f), 0.08f},
                            core::quatFromEulerDegrees({10.0f * std::sin(t), 180.0f + 20.0f * std::sin(t * 0.7f), 0.0f})});
    rig.set(core::BindPoint::LeftHand,
            core::Transform{body + core::Vec3{0.3f, 1.1f + 0.2f * std::sin(t * 3.0f), 0.25f}, core::quatFromEulerDegrees({0, 0, 20})});
    rig.set(core::BindPoint::RightHand,
            core::Transform{body + core::Vec3{-0.3f, 1.0f, 0.3f + 0.1f * std::cos(t * 3.0f)}, core::kIdentityQuat});
    if (points >= 7)  // a chest tracker, leaning with the sway
        rig.set(core::BindPoint::Chest, core::Transform{body + core::Vec3{0.0f, 1.3f, 0.05f},
                                                        core::quatFromEulerDegrees({8.0f * std::sin(t), 0.0f, 0.0f})});
    if (points >= 6) {
        rig.set(core::BindPoint::Waist, core::Transform{body + core::Vec3{0.0f, 0.93f, 0.0f}, core::kIdentityQuat});
        rig.set(core::BindPoint::LeftFoot, core::Transform{body + core::Vec3{0.1f, 0.08f, 0.1f * std::sin(t * 5.0f)}, core::kIdentityQuat});
        rig.set(core::BindPoint::RightFoot, core::Transform{body + core::Vec3{-0.1f, 0.08f, -0.1f * std::sin(t * 5.0f)}, core::kIdentityQuat});
    }
    return rig;
}

void BM_FullBodySolve(benchmark::State& state) {
    const int points = static_cast<int>(state.range(0));
    const bool handTracking = state.range(1) != 0;
    ik::FullBodySolver solver;
    if (auto s = solver.setup(core::humanoidLayout(), {}); !s) {
        state.SkipWithError(s.message().c_str());
        return;
    }
    std::vector<core::Rig> rigs;
    for (int f = 0; f < 900; ++f) {
        rigs.push_back(movingRig(f, points));
        if (handTracking)  // a loosely curled hand: joints spaced along each finger
            for (auto& hand : rigs.back().hands) {
                hand.valid = true;
                for (size_t j = 0; j < hand.joints.size(); ++j)
                    hand.joints[j].position = core::Vec3{0.02f * static_cast<float>(j % 5), -0.01f * static_cast<float>(j % 5),
                                                         0.015f * static_cast<float>(j / 5)};
            }
    }
    core::Pose pose = core::Pose::rest(core::humanoidLayout());
    size_t frame = 0;
    double time = 0.0;
    for (auto _ : state) {
        solver.solve(rigs[frame], time, pose);
        benchmark::DoNotOptimize(pose.joints.data());
        benchmark::ClobberMemory();
        if (++frame == rigs.size()) {  // loop the clip; the solver resets when time goes back
            frame = 0;
        }
        time = rigs[frame].sampleTime;
    }
    state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_FullBodySolve)->Args({3, 0})->Args({6, 0})->Args({7, 0})->Args({3, 1})->ArgNames({"points", "hands"});

}  // namespace
