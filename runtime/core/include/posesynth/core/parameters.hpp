#pragma once
// The one path by which run-time parameters change: the control panel, the control API, the
// network and replays all submit batches here; the frame loop applies whatever is due at a frame
// boundary (before that frame's evaluation) and hands every applied change, with its frame number,
// to the listeners (recorder, network broadcast). Applying recorded changes at their recorded
// frames therefore reproduces a session exactly.

#include "posesynth/core/graph.hpp"
#include "posesynth/core/result.hpp"

#include <cstdint>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

namespace posesynth::core {

struct ParameterChange {
    enum class Kind : uint8_t { Invalid = 0, Parameter = 1, Enable = 2 };
    Kind kind = Kind::Invalid;
    std::string converter;
    std::string name;    // the parameter (Kind::Parameter); empty for Kind::Enable
    double value = 0.0;  // Kind::Enable: 0 disables, anything else enables
};

struct AppliedChange {
    uint64_t frame = 0;  // applied before this frame was evaluated
    ParameterChange change;
    std::string origin;  // who asked: "panel", "api", "gesture", "replay", ...
};

class ParameterPath {
public:
    explicit ParameterPath(Graph& graph) : graph_(graph) {}
    ParameterPath(const ParameterPath&) = delete;
    ParameterPath& operator=(const ParameterPath&) = delete;

    // Checks every change of the batch against the graph (converter exists, parameter exists,
    // value finite and within range) and queues the batch whole, or nothing with an error naming
    // the first bad change. `atFrame`: the frame to apply it at (a frame already past applies at
    // the next boundary); none = the next boundary. Thread-safe.
    Status submit(std::vector<ParameterChange> batch, std::optional<uint64_t> atFrame = {}, std::string origin = {});
    // The check submit() makes, on one change.
    Status check(const ParameterChange& change) const;

    // Called by the frame loop before evaluating `frame`: applies every batch due, in submission
    // order, and tells the listeners. Not thread-safe with itself (one frame thread).
    void applyDue(uint64_t frame);

    // Called on the frame thread for every change applied.
    void addListener(std::function<void(const AppliedChange&)> listener) { listeners_.push_back(std::move(listener)); }
    // Every change applied so far, in order.
    const std::vector<AppliedChange>& applied() const { return applied_; }
    size_t pending() const;

private:
    struct Batch {
        std::vector<ParameterChange> changes;
        std::optional<uint64_t> atFrame;
        std::string origin;
    };
    Graph& graph_;
    mutable std::mutex mutex_;
    std::vector<Batch> queue_;
    std::vector<Batch> due_;  // scratch, reused
    std::vector<AppliedChange> applied_;
    std::vector<std::function<void(const AppliedChange&)>> listeners_;
};

}  // namespace posesynth::core
