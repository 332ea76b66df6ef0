#pragma once
// What a joining client receives instead of the experiment file: the shared Poses and their
// layouts, the avatars (with their model files), the scene, the users, the [xr] settings, and for
// the client's simulated headset each remote user's headless_motion file. Binary: a 4-byte magic,
// the JSON description's length (u32, little-endian), the JSON, then the files' bytes in the
// order the JSON lists them.
#include "posesynth/config/experiment.hpp"
#include "posesynth/core/result.hpp"

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace posesynth::app {

// The server's side. Fails (naming the file) when a model or motion file cannot be read.
// `motionOf`: whose headless_motion goes along: std::nullopt every remote user's, "" nobody's, a
// name only that user's (what a client needs: it replays its own user's clip, and only when its
// headset is simulated).
core::Result<std::vector<uint8_t>> makeSceneBundle(const config::Experiment& experiment,
                                                   const std::optional<std::string>& motionOf = std::nullopt);

// The client's side: an Experiment whose graph has the shared Poses and no converters; `user`
// is the client's own user (it becomes source = "headset", with its headless motion), the other
// users have source = "none". Files are written under `cacheDir`. Every field is checked; a bad
// bundle is an error naming what is wrong.
// `userPoses` (optional): each user's bodies (posesOfUser on the server).
core::Result<std::unique_ptr<config::Experiment>> readSceneBundle(
    std::span<const uint8_t> bundle, const std::string& user, const std::string& cacheDir,
    std::map<std::string, std::vector<std::string>>* userPoses = nullptr);

// The Poses written by the converters that read user `user`'s rig (its bodies), in graph order.
std::vector<std::string> posesOfUser(const config::Experiment& experiment, const std::string& user);

}  // namespace posesynth::app
