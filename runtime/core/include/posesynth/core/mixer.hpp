#pragma once
// PoseMixer: N Poses -> one, with a weight per (input, joint group) (paper §3.4, eq. 1).
//
// For each group of the output, every input having a group with the same label and joint count
// contributes. Rotations are combined by sequential slerp with accumulated weights, in input
// order: q12 = slerp(q1, q2, w2/(w1+w2)), w12 = w1+w2, q123 = slerp(q12, q3, w3/(w12+w3)), ...,
// so input i contributes w_i / sum(w). Rules this implementation fixes (docs/converters.md):
//  - Weights lie in [0, 1]. Inputs of weight 0 are skipped, so they never move the result.
//  - If every input's weight for a group is 0, the inputs that have the group count equally
//    (so one input is always the identity, and two zeros give the midpoint, independent of order).
//  - Each slerp takes the shorter arc (the input is flipped into the accumulator's hemisphere).
//  - An output group that no input has is left untouched.
//  - The anchor and the pelvis offset are mixed with the weights of the output's root group (the
//    group of joint 0; Spine on the humanoid), positions linearly, the anchor rotation by the same
//    sequential slerp, unless an anchor input is chosen, whose anchor and pelvis are then copied,
//    or writeAnchor is off and another converter places the body.

#include "posesynth/core/converter.hpp"

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace posesynth::core {

class PoseMixer final : public ConverterType<PoseMixer> {
public:
    struct Options {
        std::string anchorInput;  // empty: weighted anchor and pelvis; else this input's are copied
        bool writeAnchor = true;  // false: leave anchor and pelvis to another converter (e.g. attach)
    };

    PoseMixer(std::string name, std::vector<std::string> inputs, std::string output, Options options);
    PoseMixer(std::string name, std::vector<std::string> inputs, std::string output)
        : PoseMixer(std::move(name), std::move(inputs), std::move(output), Options{}) {}
    static constexpr std::string_view kTypeName = "mixer";
    static constexpr InputCount kInputCount{1, SIZE_MAX};

    // Weights by input name and output group label. Before bind they are recorded and checked at
    // bind (a label the output lacks is an error then); after bind they apply at the next run.
    Status setWeight(std::string_view input, std::string_view groupLabel, double weight);
    // The same weight for every group of one input.
    Status setInputWeight(std::string_view input, double weight);
    // The original GUI's Override button: this input 1 for every group, all others 0.
    Status solo(std::string_view input);
    // nullopt for an unknown input or group, or before bind.
    std::optional<float> weight(std::string_view input, std::string_view groupLabel) const;
    // Bound index-based access for hot paths.
    void setWeightAt(size_t input, size_t group, float weight) {
        weights_[input * groupCount_ + group] = weight;
        planStale_ = true;
    }
    float weightAt(size_t input, size_t group) const { return weights_[input * groupCount_ + group]; }
    // Whether input i contributes to output group g (same label and joint count).
    bool inputHasGroup(size_t input, size_t group) const { return sourceFirst_[input * groupCount_ + group] >= 0; }

    // One parameter per (input, output group), range [0, 1], a float, declared as that cell of
    // the weight grid (ParameterInfo::weight); named "weight/<input>/<group label>" (mixer.cpp
    // makes and reads the name; other code takes it from here).
    std::vector<ParameterInfo> parameters() const override;
    std::optional<ParameterBounds> parameterBounds(std::string_view name) const override;

protected:
    Status doBind(const BindContext& context, WriteMask& writes) override;
    void doRun(const EvalContext& context, std::span<const Pose* const> inputs, Pose& output) override;
    Status doSetParameter(std::string_view name, double value) override;
    std::optional<double> doGetParameter(std::string_view name) const override;

private:
    struct PendingWeight {
        int input = -1;     // -1: all inputs
        std::string group;  // empty: all groups
        float weight = 1.0f;
        bool soloOthersZero = false;
    };
    std::optional<size_t> inputIndex(std::string_view input) const;
    Status applyPending(const PendingWeight& p);

    Options options_;
    std::vector<PendingWeight> pending_;
    LayoutPtr outputLayout_;
    size_t groupCount_ = 0;
    size_t rootGroup_ = 0;
    int anchorInput_ = -1;
    std::vector<float> weights_;        // [input * groupCount + group]
    std::vector<int32_t> sourceFirst_;  // first joint of the matching input group, or -1

    // What one input does this frame, as runs of joints (consecutive groups whose joints follow
    // each other in the input and in the output, merged), rebuilt only when an action's kind
    // changes (a t that moved only rewrites its group's lanes): a copy (a group's only
    // contributor), or a slerp over per-joint lanes of the output's joints (in place) or, for a
    // group's second contributor, of the first contributor's joints, so the first is never copied.
    struct Run {
        uint32_t dst = 0, src = 0, count = 0;
        int32_t lanes = -1;    // first SlerpLanes block of a slerp run; -1: a copy
        int32_t from = -1;     // a slerp's first operand: this input's joints; -1: the output's
        uint32_t fromSrc = 0;  // the first joint of those
    };
    static constexpr float kSkip = -2.0f;   // the input does not contribute to the group
    static constexpr float kCopy = -1.0f;   // the input's joints are copied (t otherwise)
    static constexpr float kFused = -3.0f;  // the first of several: read by the second's slerp
    // An input's action for a group: kSkip, kCopy, kFused or t, with a slerp's first operand.
    struct Action {
        float t = kSkip;
        int32_t from = -1;
    };
    void refreshPlan(size_t inputCount);
    void updatePlan(size_t input);
    void buildPlan(size_t input);
    bool planStale_ = true;           // a weight was set since the plan was last brought up to date
    std::vector<Action> actions_;     // [input * groupCount + group], as planned
    std::vector<Action> next_;        // [input * groupCount + group], this frame's
    std::vector<int32_t> laneOf_;     // [input * groupCount + group]: a slerp's first lane, or -1
    std::vector<float> accumulated_;  // [group]: the weight so far this frame
    std::vector<int32_t> firstOf_;    // [group]: its first contributor this frame, or -1
    std::vector<uint8_t> allZero_;    // [group]: every weight 0 this frame (all count as 1)
    std::vector<float> anchorT_;      // [input]: the anchor's action (kSkip, kCopy or t)
    std::vector<Run> runs_;           // [input * groupCount + k], runCount_[input] of them
    std::vector<uint32_t> runCount_;
    std::vector<SlerpLanes> lanes_;  // [input * lanesPerInput_ + k]
    size_t lanesPerInput_ = 0;
};

}  // namespace posesynth::core
