#pragma once
// The one path by which run-time parameters change: the control panel, the control API, the
// network and replays all submit batches here; the frame loop applies whatever is due at a frame
// boundary (before that frame's evaluation) and hands every applied change, with its frame number,
// to the listeners (recorder, network broadcast). Applying recorded changes at their recorded
// frames therefore reproduces a session exactly.
//
// Bounded: the path keeps only the last few applied changes (a ring; the listeners see every one),
// and future-dated batches are capped in number of changes and kept sorted by frame, so a frame
// with nothing due costs one comparison and allocates nothing.

#include "posesynth/core/graph.hpp"
#include "posesynth/core/result.hpp"

#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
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

// The last `capacity()` applied changes, oldest first. A ring of fixed capacity: once full, each
// new change takes the oldest one's slot (its strings' storage is reused, nothing is allocated).
class AppliedLog {
public:
    explicit AppliedLog(size_t capacity);
    size_t size() const { return size_; }
    bool empty() const { return size_ == 0; }
    size_t capacity() const { return slots_.size(); }
    // Changes applied since the path was made, including those the ring no longer holds.
    uint64_t total() const { return total_; }
    // i = 0 is the oldest kept change, size() - 1 the newest.
    const AppliedChange& operator[](size_t i) const { return slots_[(head_ + i) % slots_.size()]; }
    const AppliedChange& back() const { return (*this)[size_ - 1]; }
    // The slot for a new change (the oldest one's once full), now counted as the newest.
    AppliedChange& push();

private:
    std::vector<AppliedChange> slots_;
    size_t head_ = 0;  // index of the oldest kept change
    size_t size_ = 0;
    uint64_t total_ = 0;
};

struct ParameterPathLimits {
    size_t appliedLog = 1024;            // applied changes kept for applied()
    size_t scheduledChanges = 1u << 16;  // changes waiting for a future frame (`atFrame`), all batches together
};

class ParameterPath {
public:
    explicit ParameterPath(Graph& graph, ParameterPathLimits limits = {});
    ParameterPath(const ParameterPath&) = delete;
    ParameterPath& operator=(const ParameterPath&) = delete;

    // Checks every change of the batch against the graph (converter exists, parameter exists,
    // value finite and within range), takes each value as its parameter's type holds it
    // (valueAsSet: a float parameter set to 0.89f records 0.89) and queues the batch whole, or nothing with an error
    // naming the first bad change. `atFrame`: the frame to apply it at (a frame already past applies at the next
    // boundary); none = the next boundary. A dated batch that would take the changes waiting for their frame over the
    // limit is refused with an error that says so. Thread-safe.
    Status submit(std::vector<ParameterChange> batch, std::optional<uint64_t> atFrame = {}, std::string origin = {});
    // The check submit() makes, on one change.
    Status check(const ParameterChange& change) const;
    // Raises the limit on changes waiting for their frame by `changes` (a replay schedules every
    // change of a recording up front). Thread-safe.
    void raiseScheduledLimit(size_t changes);

    // Called by the frame loop before evaluating `frame`: applies every batch due, in submission
    // order, and tells the listeners. Not thread-safe with itself (one frame thread).
    void applyDue(uint64_t frame);

    // Called on the frame thread for every change applied.
    void addListener(std::function<void(const AppliedChange&)> listener) { listeners_.push_back(std::move(listener)); }
    // The most recent changes applied (ParameterPathLimits::appliedLog of them), oldest first.
    // Frame thread only.
    const AppliedLog& applied() const { return applied_; }
    // Batches waiting (for the next boundary or for their frame).
    size_t pending() const;
    // Changes waiting for a future frame, and the limit on them.
    size_t scheduled() const;
    size_t scheduledLimit() const;

private:
    struct Batch {
        std::vector<ParameterChange> changes;
        std::string origin;
        uint64_t sequence = 0;  // submission order
    };
    // check(); on success `type` (if given) is the parameter's value type.
    Status check(const ParameterChange& change, ValueType* type) const;
    void apply(uint64_t frame, Batch& batch);

    Graph& graph_;
    mutable std::mutex mutex_;
    uint64_t nextSequence_ = 0;
    std::vector<Batch> next_;                   // for the next boundary, in submission order
    std::multimap<uint64_t, Batch> scheduled_;  // by frame; equal frames in submission order
    size_t scheduledChanges_ = 0;
    size_t scheduledLimit_ = 0;
    std::vector<Batch> due_;  // scratch, reused: the batches one applyDue applies
    AppliedLog applied_;
    std::vector<std::function<void(const AppliedChange&)>> listeners_;
};

}  // namespace posesynth::core
