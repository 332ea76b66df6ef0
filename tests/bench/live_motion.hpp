#pragma once
// The live experiment's Poses as `posesynth serve` computes them for two `join --headless`
// clients (config/experiments/network/coembodiment_live.toml): each user's simulated headset
// replays its headless_motion (HMD, grips, waist and feet, as the simulated runtime's six-point
// BVH tracks) with both hands tracked, and every rig reaches the server's graph as the short
// form with compact hands decodes it (what Client::sendRig sends). The hands are a procedural
// hand in the grip's frame written for this bench: rigid (the simulated runtime's constant
// relaxed curl, what the real-process measurement runs) or, with `flexing`, every finger
// flexing and opening at its own pace (a tracked hand that moves its fingers). Header-only;
// the target links posesynth::app and posesynth::net.

#include "posesynth/app/clip_user.hpp"
#include "posesynth/config/experiment.hpp"
#include "posesynth/core/pose.hpp"
#include "posesynth/core/rig.hpp"
#include "posesynth/net/messages.hpp"

#include <glm/gtc/quaternion.hpp>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

namespace posesynth::bench {

struct LiveMotion {
    std::string error;  // empty when loaded
    double rate = 90.0;
    std::vector<std::string> names;              // the graph's Poses
    std::vector<std::vector<core::Pose>> ticks;  // [tick][pose]
};

// One hand in the grip's frame: palm at the grip, wrist behind it, fingers along -Z bending
// about X by `curl` (0 open .. 1 fist, per finger: thumb, index, middle, ring, little).
inline void liveHand(int side, const float (&curl)[5], const core::Transform& grip, core::HandJoints& hand) {
    const float thumbSide = side == 0 ? 1.0f : -1.0f;
    hand.valid = true;
    auto put = [&](size_t j, const core::Vec3& p, const core::Quat& q) {
        hand.joints[j] = grip * core::Transform{p, q};
    };
    put(0, {0.0f, 0.0f, 0.0f}, core::kIdentityQuat);
    put(1, {0.0f, 0.0f, 0.075f}, core::kIdentityQuat);
    const core::Vec3 axis{1.0f, 0.0f, 0.0f};
    // Thumb (joints 2..5): turned out towards the body's midline, bends about its own axis.
    {
        core::Vec3 p{0.028f * thumbSide, -0.012f, 0.045f};
        const core::Quat base = glm::angleAxis(thumbSide * 0.55f, core::Vec3{0.0f, 1.0f, 0.0f});
        float bend = 0.0f;
        const float length[3] = {0.042f, 0.032f, 0.025f};
        for (size_t b = 0; b < 4; ++b) {
            if (b < 3) bend += 0.6f * curl[0];
            const core::Quat q = base * glm::angleAxis(-bend, axis);
            put(2 + b, p, q);
            if (b < 3) p += q * core::Vec3{0.0f, 0.0f, -length[b]};
        }
    }
    // Index .. little (joints 6..25): metacarpal, proximal, intermediate, distal, tip.
    const float across[4] = {0.024f, 0.007f, -0.011f, -0.026f};
    const float length[4][4] = {{0.066f, 0.041f, 0.025f, 0.021f},
                                {0.064f, 0.046f, 0.029f, 0.022f},
                                {0.059f, 0.043f, 0.027f, 0.020f},
                                {0.055f, 0.034f, 0.020f, 0.018f}};
    const float flex[4] = {0.0f, 1.3f, 1.6f, 1.1f};  // radians at a full fist, per bone
    for (size_t f = 0; f < 4; ++f) {
        core::Vec3 p{across[f] * thumbSide, 0.0f, 0.055f};
        float bend = 0.0f;
        for (size_t b = 0; b < 5; ++b) {
            if (b < 4) bend += flex[b] * curl[1 + f];
            const core::Quat q = glm::angleAxis(-bend, axis);
            put(6 + f * 5 + b, p, q);
            if (b < 4) p += q * core::Vec3{0.0f, 0.0f, -length[f][b]};
        }
    }
}

// `seconds` of the live experiment at its rate. Rigs go through the short form's encoder and
// decoder before the graph sees them.
inline LiveMotion liveMotion(const std::string& file, double seconds, bool flexing) {
    LiveMotion out;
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
        if (!rig || u.headlessMotion.empty()) continue;
        app::ClipUserOptions options;
        options.points = 6;  // the simulated runtime's BVH tracks: HMD, grips, waist, feet
        auto clip = app::ClipUser::load(u.headlessMotion, options);
        if (!clip) {
            out.error = clip.message();
            return out;
        }
        users.push_back({*rig, std::move(clip.value())});
    }
    if (users.size() != 2) {
        out.error = file + ": expected two users with a headless_motion";
        return out;
    }
    for (size_t i = 0; i < graph.poseCount(); ++i) out.names.push_back(graph.poseName(i));
    const auto frames = static_cast<size_t>(std::llround(seconds * out.rate));
    std::vector<uint8_t> packet;
    for (size_t f = 0; f < frames; ++f) {
        const core::EvalContext context{double(f) / out.rate, f};
        for (size_t u = 0; u < users.size(); ++u) {
            net::RigMessage msg;
            msg.sequence = static_cast<uint32_t>(f);
            msg.sampleHostNs = int64_t(f) * 11'111'111;
            msg.displayHostNs = msg.sampleHostNs + 20'000'000;
            msg.shortForm = true;
            msg.compactHands = true;
            users[u].clip.sample(context.timeSeconds, msg.rig);
            for (int side = 0; side < 2; ++side) {
                float curl[5];
                for (size_t k = 0; k < 5; ++k) {
                    const double pace = 0.35 + 0.13 * double(k) + 0.07 * double(side + 2 * int(u));
                    curl[k] = flexing
                                  ? float(0.45 + 0.35 * std::sin(6.2831853 * pace * context.timeSeconds + double(k)))
                                  : 0.2f;
                }
                const core::BindPoint grip = side == 0 ? core::BindPoint::LeftHand : core::BindPoint::RightHand;
                liveHand(side, curl, msg.rig[grip].pose, msg.rig.hands[size_t(side)]);
            }
            packet.clear();
            net::RigMessage got;
            if (!net::encode(msg, packet) || !net::decode(packet, got)) {
                out.error = "tick " + std::to_string(f) + ": the rig does not round-trip";
                return out;
            }
            graph.setRig(users[u].rig, got.rig);
        }
        graph.evaluate(context);
        std::vector<core::Pose> poses;
        for (size_t i = 0; i < graph.poseCount(); ++i) poses.push_back(graph.pose(i));
        out.ticks.push_back(std::move(poses));
    }
    return out;
}

}  // namespace posesynth::bench
