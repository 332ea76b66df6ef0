#pragma once
// The converter graph: named Poses are nodes, converters are edges from their input Poses to their
// output Pose. The evaluation order is derived at build time (topological; ties keep declaration
// order, so it is deterministic). Cycles, missing Poses, layout mismatches and two converters
// writing the same part of a Pose are build errors that name what is involved.

#include "posesynth/core/converter.hpp"

#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace posesynth::core {

struct PoseDecl {
    std::string name;
    LayoutPtr layout;
};

struct GraphError {
    std::string message;
    std::vector<std::string> converters;  // the converters involved, first the most relevant
    std::vector<std::string> poses;       // the Poses involved
};

struct GraphStats {
    uint64_t frames = 0;
    uint64_t sanitizedValues = 0;  // NaN/degenerate values replaced, non-unit rotations normalised
};

class Graph {
public:
    // Binds every converter and derives the order. Returns every error found. The user rigs are
    // the distinct rigName()s of the converters, in declaration order.
    static std::variant<Graph, std::vector<GraphError>> build(std::vector<PoseDecl> poses,
                                                              std::vector<std::unique_ptr<Converter>> converters);

    Graph(Graph&&) noexcept = default;
    Graph& operator=(Graph&&) noexcept = default;

    // Runs every enabled converter once, in order. A converter's output is sanitised after it
    // runs (sanitizePose against the Pose's previous frame), so NaN never spreads. No allocation.
    void evaluate(const EvalContext& context);
    // Restores every Pose to rest and resets every converter's state.
    void reset();

    size_t poseCount() const { return poses_.size(); }
    const std::string& poseName(size_t i) const { return poseNames_[i]; }
    const Pose& pose(size_t i) const { return poses_[i]; }
    std::optional<size_t> findPose(std::string_view name) const;
    // Writes a Pose from outside the graph (tracking, network, scripts). Values are sanitised;
    // the layout must be the Pose's own (checked). A converter that writes this Pose overwrites it.
    Status setPose(size_t i, const Pose& value);

    // User rigs (tracked points), fed from outside every frame: xr, network, recordings.
    size_t rigCount() const { return rigs_.size(); }
    const std::string& rigName(size_t i) const { return rigNames_[i]; }
    std::optional<size_t> findRig(std::string_view name) const;
    const Rig& rig(size_t i) const { return rigs_[i]; }
    // Copies a rig in; a point with a non-finite or zero-length value is marked invalid, so
    // mappers treat it as tracking loss. No allocation.
    void setRig(size_t i, const Rig& value);

    size_t converterCount() const { return converters_.size(); }
    Converter& converter(size_t i) { return *converters_[i]; }
    const Converter& converter(size_t i) const { return *converters_[i]; }
    Converter* findConverter(std::string_view name);
    // Converter indices in evaluation order.
    const std::vector<size_t>& order() const { return order_; }
    // Human-readable evaluation order, one line per converter: "1. mix (mixer): userA, userB -> fused".
    std::string describeOrder() const;
    // Poses no converter writes: fed from outside (or left at rest).
    std::vector<std::string> sourcePoses() const;

    const GraphStats& stats() const { return stats_; }

private:
    struct Builder;  // build()'s steps (graph.cpp)
    Graph() = default;

    std::vector<std::string> poseNames_;
    std::vector<Pose> poses_;
    std::vector<Pose> previous_;  // last sanitised value of each Pose, the fallback for bad values
    std::vector<std::string> rigNames_;
    std::vector<Rig> rigs_;  // sized at build, never resized: converters hold pointers into it
    std::vector<std::unique_ptr<Converter>> converters_;
    std::vector<std::vector<const Pose*>> inputPtrs_;  // per converter
    std::vector<size_t> outputIndex_;                  // per converter
    std::vector<size_t> order_;
    std::vector<uint8_t> written_;                     // per pose: written by some converter
    GraphStats stats_;
};

}  // namespace posesynth::core
