#pragma once
// The join client's cache folder (docs/network.md, "The client's cache"): scene bundles by their
// content hash, the model and motion files they name by theirs (files/<hash>, as sent: deflated;
// unpacked into the scene's folder under their names), bounded in size together (oldest used evicted first), and the
// session token of the last join to each server and user, so a restarted `join`
// is recognised as the client coming back. Public so that tests can exercise it.

#include "posesynth/config/experiment.hpp"
#include "posesynth/core/result.hpp"
#include "posesynth/net/messages.hpp"
#include "posesynth/net/session_key.hpp"

#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace posesynth::net {
class Client;
}

namespace posesynth::app {

class JoinCache {
public:
    // $POSESYNTH_CACHE_DIR, else $XDG_CACHE_HOME/posesynth, else $HOME/.cache/posesynth; the size
    // bound from $POSESYNTH_CACHE_MAX_MB (default 1024 MiB).
    static JoinCache fromEnvironment();
    JoinCache(std::filesystem::path root, uint64_t maxBytes) : root_(std::move(root)), maxBytes_(maxBytes) {}

    const std::filesystem::path& root() const { return root_; }
    uint64_t maxBytes() const { return maxBytes_; }

    // What the last join to host:port as `as` (empty: any user) left: the scene it held (empty
    // when none or gone from the cache) and its session token when that process has ended.
    struct Previous {
        std::vector<uint8_t> scene;
        std::optional<net::SessionToken> token;
    };
    Previous previous(const std::string& host, uint16_t port, const std::string& as) const;
    // Records this process's join (its pid, token and scene hash) for the next join.
    void remember(const std::string& host, uint16_t port, const std::string& as, const net::SessionToken& token,
                  const net::ContentHash& scene) const;

    // Keeps the bundle (if not already kept) and returns the folder its files go in,
    // scenes/<hash>/. Empty on an error (the message in *error).
    std::filesystem::path keep(const std::vector<uint8_t>& bundle, const net::ContentHash& hash,
                               std::string* error) const;
    // Keeps a scene file the server sent (already checked against its hash) as files/<hash>.
    bool keepFile(const net::ContentHash& hash, const std::vector<uint8_t>& bytes, std::string* error) const;
    // The files held, most recently used first, at most net::kMaxHeldFiles (for the Resume).
    std::vector<net::ContentHash> heldFiles() const;
    // A file the scene names by hash: checked (size, then hash: a damaged copy is removed and is an
    // error, with *damaged set), marked used, and unpacked into the scene's folder as
    // <index>_<name>; its path there.
    core::Result<std::string> linkFile(const std::string& hashHex, const std::string& name, uint64_t bytes,
                                       size_t index, const std::filesystem::path& sceneFolder,
                                       bool* damaged = nullptr) const;
    // Evicts the least recently used scenes and files beyond the size bound, never `current` nor
    // the files in `currentFiles` (hashes as hex); after its files are in place, so that they count.
    void trim(const net::ContentHash& current, const std::vector<std::string>& currentFiles = {}) const;
    uint64_t sizeBytes() const;  // of every kept scene and file

private:
    std::filesystem::path root_;
    uint64_t maxBytes_ = 0;
};

std::string hexOf(const net::ContentHash& hash);

// The scene a join received (`sceneBytes`: the bundle without its self-view section, in
// client.sceneBundle()), read with its model and motion files: those the server sent kept in the
// cache, the others linked from there; the cache trimmed after. A cached file found damaged (its
// hash does not match) is removed, logged by name, and fetched again from the server within the
// same join (net::Client::refetchFiles), once. `folder`: the scene's (JoinCache::keep).
core::Result<std::unique_ptr<config::Experiment>> readJoinedScene(
    net::Client& client, const JoinCache& cache, std::span<const uint8_t> sceneBytes, const net::ContentHash& sceneHash,
    const std::filesystem::path& folder, const std::string& user,
    std::map<std::string, std::vector<std::string>>& userPoses, const std::function<void(const std::string&)>& log);

}  // namespace posesynth::app
