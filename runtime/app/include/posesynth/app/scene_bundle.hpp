#pragma once
// What a joining client receives instead of the experiment file: the shared Poses and their
// layouts, the avatars (with their model files), the scene, the users, the [xr] settings, and for
// the client's simulated headset each remote user's headless_motion file. Binary: a 4-byte magic,
// the JSON description's length (u32, little-endian), the JSON, then the bytes of the files the
// JSON lists as inline, in its order. Every file is listed with its name, size and BLAKE2b-256
// hash (net::contentHash); a file not inline is sent apart (makeSceneParts) and found by its hash
// (SceneFileSource: the join client's cache, join_cache.hpp).
#include "posesynth/config/experiment.hpp"
#include "posesynth/core/result.hpp"
#include "posesynth/net/messages.hpp"

#include <cstdint>
#include <functional>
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

// The bundle with no file inline, and the files it names (each once, by content), for a server
// that sends a client only the files its cache lacks (net::ServerOptions::userSceneFiles).
struct SceneParts {
    std::vector<uint8_t> bundle;
    std::vector<std::shared_ptr<const std::vector<uint8_t>>> files;
};
core::Result<SceneParts> makeSceneParts(const config::Experiment& experiment,
                                        const std::optional<std::string>& motionOf = std::nullopt);

// Where a file that is not inline is: its path, given its hash (64 hex digits), name, size and
// index in the bundle's list; or an error naming it.
using SceneFileSource = std::function<core::Result<std::string>(const std::string& hashHex, const std::string& name,
                                                                uint64_t bytes, size_t index)>;

// The client's side: an Experiment whose graph has the shared Poses and no converters; `user`
// is the client's own user (it becomes source = "headset", with its headless motion), the other
// users have source = "none". Files are written under `cacheDir`. Every field is checked; a bad
// bundle is an error naming what is wrong.
// `userPoses` (optional): each user's bodies (posesOfUser on the server). `source`: where the
// files that are not inline are (none: such a file is an error naming it).
core::Result<std::unique_ptr<config::Experiment>> readSceneBundle(
    std::span<const uint8_t> bundle, const std::string& user, const std::string& cacheDir,
    std::map<std::string, std::vector<std::string>>* userPoses = nullptr, const SceneFileSource* source = nullptr);

// The name the bundle as received (its self-view section may follow) gives the scene file sent
// apart with `hash`; empty when the bundle is unreadable or lists no such file. For errors that
// name a file (net::ClientOptions::fileName).
std::string sceneFileName(std::span<const uint8_t> bundle, const net::ContentHash& hash);

// The Poses written by the converters that read user `user`'s rig (its bodies), in graph order.
std::vector<std::string> posesOfUser(const config::Experiment& experiment, const std::string& user);

}  // namespace posesynth::app
