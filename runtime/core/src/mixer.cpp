#include "posesynth/core/mixer.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>

namespace posesynth::core {

namespace {
// The one place a weight's parameter name is made and read: "weight/<input>/<group label>".
constexpr std::string_view kWeightPrefix = "weight/";

Status checkWeight(double w, std::string_view what) {
    if (!std::isfinite(w) || w < 0.0 || w > 1.0)
        return Status::error(std::string(what) + ": weight must lie in [0, 1], got " + std::to_string(w));
    return Status::ok();
}
}  // namespace

PoseMixer::PoseMixer(std::string name, std::vector<std::string> inputs, std::string output, Options options)
    : ConverterType(std::move(name), std::move(inputs), std::move(output)), options_(std::move(options)) {}

std::optional<size_t> PoseMixer::inputIndex(std::string_view input) const {
    for (size_t i = 0; i < inputs().size(); ++i)
        if (inputs()[i] == input) return i;
    return std::nullopt;
}

Status PoseMixer::applyPending(const PendingWeight& p) {
    std::optional<size_t> group;
    if (!p.group.empty()) {
        group = outputLayout_->findGroup(p.group);
        if (!group)
            return Status::error("mixer '" + name() + "': output layout '" + outputLayout_->name() +
                                 "' has no joint group '" + p.group + "'");
    }
    for (size_t i = 0; i < inputs().size(); ++i) {
        const bool selected = p.input < 0 || static_cast<size_t>(p.input) == i;
        if (!selected && !p.soloOthersZero) continue;
        const float w = selected ? p.weight : 0.0f;
        for (size_t g = 0; g < groupCount_; ++g)
            if (!group || *group == g) setWeightAt(i, g, w);
    }
    return Status::ok();
}

Status PoseMixer::setWeight(std::string_view input, std::string_view groupLabel, double weight) {
    const auto index = inputIndex(input);
    if (!index) return Status::error("mixer '" + name() + "' has no input '" + std::string(input) + "'");
    if (auto s = checkWeight(weight, "mixer '" + name() + "'"); !s) return s;
    if (groupLabel.empty()) return Status::error("mixer '" + name() + "': empty group label");
    PendingWeight p{static_cast<int>(*index), std::string(groupLabel), static_cast<float>(weight), false};
    if (isBound()) return applyPending(p);
    pending_.push_back(std::move(p));
    return Status::ok();
}

Status PoseMixer::setInputWeight(std::string_view input, double weight) {
    const auto index = inputIndex(input);
    if (!index) return Status::error("mixer '" + name() + "' has no input '" + std::string(input) + "'");
    if (auto s = checkWeight(weight, "mixer '" + name() + "'"); !s) return s;
    PendingWeight p{static_cast<int>(*index), {}, static_cast<float>(weight), false};
    if (isBound()) return applyPending(p);
    pending_.push_back(std::move(p));
    return Status::ok();
}

Status PoseMixer::solo(std::string_view input) {
    const auto index = inputIndex(input);
    if (!index) return Status::error("mixer '" + name() + "' has no input '" + std::string(input) + "'");
    PendingWeight p{static_cast<int>(*index), {}, 1.0f, true};
    if (isBound()) return applyPending(p);
    pending_.push_back(std::move(p));
    return Status::ok();
}

std::optional<float> PoseMixer::weight(std::string_view input, std::string_view groupLabel) const {
    if (!isBound()) return std::nullopt;
    const auto index = inputIndex(input);
    const auto group = outputLayout_->findGroup(groupLabel);
    if (!index || !group) return std::nullopt;
    return weightAt(*index, *group);
}

Status PoseMixer::doBind(const BindContext& context, WriteMask& writes) {
    outputLayout_ = context.outputLayout;
    groupCount_ = outputLayout_->groupCount();
    rootGroup_ = outputLayout_->groupOf(0);
    const size_t n = context.inputLayouts.size();
    weights_.assign(n * groupCount_, 1.0f);
    planStale_ = true;
    actions_.assign(n * groupCount_, Action{});
    next_.assign(n * groupCount_, Action{});
    laneOf_.assign(n * groupCount_, -1);
    accumulated_.assign(groupCount_, 0.0f);
    firstOf_.assign(groupCount_, -1);
    allZero_.assign(groupCount_, 0);
    anchorT_.assign(n, kSkip);
    runs_.assign(n * groupCount_, Run{});
    runCount_.assign(n, 0);
    // A run of c joints takes ceil(c / 4) blocks: at most joints / 4 + one per group in all.
    lanesPerInput_ = (outputLayout_->jointCount() + 3) / 4 + groupCount_;
    lanes_.assign(n * lanesPerInput_, SlerpLanes{});
    sourceFirst_.assign(n * groupCount_, -1);

    anchorInput_ = -1;
    if (!options_.anchorInput.empty()) {
        const auto index = inputIndex(options_.anchorInput);
        if (!index)
            return Status::error("mixer '" + name() + "': anchor input '" + options_.anchorInput +
                                 "' is not one of its inputs");
        anchorInput_ = static_cast<int>(*index);
    }

    const auto outGroups = outputLayout_->groups();
    for (size_t i = 0; i < n; ++i) {
        const PoseLayout& in = *context.inputLayouts[i];
        bool any = false;
        for (size_t g = 0; g < groupCount_; ++g) {
            const auto match = in.findGroup(outGroups[g].label);
            if (!match || in.groups()[*match].count != outGroups[g].count) continue;
            sourceFirst_[i * groupCount_ + g] = static_cast<int32_t>(in.groups()[*match].first);
            writes.writeGroup(outGroups[g]);
            any = true;
        }
        if (!any)
            return Status::error("mixer '" + name() + "': input '" + inputs()[i] + "' (layout '" + in.name() +
                                 "') shares no joint group (same label and joint count) with output '" + output() +
                                 "' (layout '" + outputLayout_->name() + "')");
    }
    writes.anchor = writes.pelvis = options_.writeAnchor;

    // Weights given before bind, replayed in the order they were set. Marked bound-equivalent by
    // applying directly to the arrays.
    for (const PendingWeight& p : pending_)
        if (auto s = applyPending(p); !s) return s;
    pending_.clear();
    return Status::ok();
}

void PoseMixer::buildPlan(size_t input) {
    const auto outGroups = outputLayout_->groups();
    Run* runs = runs_.data() + input * groupCount_;
    SlerpLanes* lanes = lanes_.data() + input * lanesPerInput_;
    uint32_t count = 0;
    int32_t nextLanes = 0;
    for (size_t g = 0; g < groupCount_; ++g) {
        const size_t k = input * groupCount_ + g;
        const Action action = actions_[k];
        laneOf_[k] = -1;
        if (action.t == kSkip || action.t == kFused) continue;
        const bool copy = action.t == kCopy;
        const uint32_t dst = outGroups[g].first, src = static_cast<uint32_t>(sourceFirst_[k]);
        const uint32_t fromSrc =
            action.from < 0 ? 0
                            : static_cast<uint32_t>(sourceFirst_[static_cast<size_t>(action.from) * groupCount_ + g]);
        Run* last = count > 0 ? &runs[count - 1] : nullptr;
        const bool extends = last && (last->lanes < 0) == copy && last->from == action.from &&
                             last->dst + last->count == dst && last->src + last->count == src &&
                             (action.from < 0 || last->fromSrc + last->count == fromSrc);
        if (!extends) {
            if (last && last->lanes >= 0) nextLanes += static_cast<int32_t>((last->count + 3) / 4);
            runs[count++] = Run{dst, src, 0, copy ? -1 : nextLanes, action.from, fromSrc};
            last = &runs[count - 1];
        }
        if (!copy) {
            assert(static_cast<size_t>(last->lanes) + (last->count + outGroups[g].count + 3) / 4 <= lanesPerInput_);
            laneOf_[k] = last->lanes * 4 + static_cast<int32_t>(last->count);
            setSlerpLanes(lanes + last->lanes, last->count, outGroups[g].count, SlerpTable::make(action.t));
        }
        last->count += outGroups[g].count;
    }
    runCount_[input] = count;
}

// Input i's planned actions brought to this frame's (next_): the runs are rebuilt when a kind
// (skip, copy, fused, slerp, or a slerp's first operand) changed; otherwise only the lanes of the
// groups whose t moved are rewritten.
void PoseMixer::updatePlan(size_t i) {
    const Action* next = next_.data() + i * groupCount_;
    Action* planned = actions_.data() + i * groupCount_;
    bool rebuild = false;
    for (size_t g = 0; g < groupCount_ && !rebuild; ++g) {
        const bool sameKind = next[g].t < 0.0f || planned[g].t < 0.0f ? next[g].t == planned[g].t : true;
        rebuild = !sameKind || next[g].from != planned[g].from;
    }
    if (rebuild) {
        std::copy(next, next + groupCount_, planned);
        buildPlan(i);
        return;
    }
    const auto outGroups = outputLayout_->groups();
    SlerpLanes* lanes = lanes_.data() + i * lanesPerInput_;
    for (size_t g = 0; g < groupCount_; ++g) {
        if (next[g].t == planned[g].t) continue;
        const size_t k = i * groupCount_ + g;
        planned[g].t = next[g].t;  // a slerp's t: a copy, skip or fused keeps its code
        setSlerpLanes(lanes, static_cast<size_t>(laneOf_[k]), outGroups[g].count, SlerpTable::make(next[g].t));
    }
}

// Every input's action for every group and for the anchor, from the weights: per group the first
// contributor is copied, unless a second one follows, which then slerps from the first's joints
// into the output at w / (weight so far + w); each later one slerps in place.
void PoseMixer::refreshPlan(size_t inputCount) {
    // A group whose contributors all weigh 0 counts them as 1 each; an input lacking it weighs 0.
    std::fill(allZero_.begin(), allZero_.end(), uint8_t{1});
    std::fill(accumulated_.begin(), accumulated_.end(), 0.0f);
    std::fill(firstOf_.begin(), firstOf_.end(), -1);
    for (size_t i = 0; i < inputCount; ++i)
        for (size_t g = 0; g < groupCount_; ++g) {
            const size_t k = i * groupCount_ + g;
            if (sourceFirst_[k] >= 0 && weights_[k] > 0.0f) allZero_[g] = 0;
        }
    for (size_t i = 0; i < inputCount; ++i)
        for (size_t g = 0; g < groupCount_; ++g) {
            const size_t k = i * groupCount_ + g;
            const float w = sourceFirst_[k] < 0 ? 0.0f : allZero_[g] != 0 ? 1.0f : weights_[k];
            Action action;
            if (w > 0.0f) {
                if (accumulated_[g] == 0.0f) {
                    action.t = kCopy;
                    firstOf_[g] = static_cast<int32_t>(i);
                } else {
                    action.t = w / (accumulated_[g] + w);
                    if (firstOf_[g] >= 0) {
                        action.from = firstOf_[g];
                        next_[static_cast<size_t>(firstOf_[g]) * groupCount_ + g].t = kFused;
                        firstOf_[g] = -1;
                    }
                }
                accumulated_[g] += w;
            }
            next_[k] = action;
        }
    for (size_t i = 0; i < inputCount; ++i) updatePlan(i);

    // The anchor belongs to every input, even one that lacks the root group (when all are 0).
    const bool allZero = allZero_[rootGroup_] != 0;
    float accumulated = 0.0f;
    for (size_t i = 0; i < inputCount; ++i) {
        float w = allZero ? 1.0f : weights_[i * groupCount_ + rootGroup_];
        if (!allZero && sourceFirst_[i * groupCount_ + rootGroup_] < 0) w = 0.0f;
        anchorT_[i] = kSkip;
        if (!(w > 0.0f)) continue;
        anchorT_[i] = accumulated == 0.0f ? kCopy : w / (accumulated + w);
        accumulated += w;
    }
}

void PoseMixer::doRun(const EvalContext&, std::span<const Pose* const> inputs, Pose& output) {
    // Each group takes its inputs in order (refreshPlan); groups write apart, so the inputs can go
    // one by one, each over its runs.
    if (planStale_) {
        planStale_ = false;
        refreshPlan(inputs.size());
    }
    for (size_t i = 0; i < inputs.size(); ++i) {
        const Run* runs = runs_.data() + i * groupCount_;
        const SlerpLanes* lanes = lanes_.data() + i * lanesPerInput_;
        for (uint32_t r = 0; r < runCount_[i]; ++r) {
            const Run& run = runs[r];
            const Quat* src = inputs[i]->joints.data() + run.src;
            Quat* dst = output.joints.data() + run.dst;
            if (run.lanes < 0) {
                std::copy(src, src + run.count, dst);
                continue;
            }
            const Quat* a = run.from < 0 ? dst : inputs[static_cast<size_t>(run.from)]->joints.data() + run.fromSrc;
            slerpShortestLanes(dst, a, src, run.count, lanes + run.lanes);
        }
    }

    if (!options_.writeAnchor) return;
    if (anchorInput_ >= 0) {
        const Pose& from = *inputs[static_cast<size_t>(anchorInput_)];
        output.anchorPosition = from.anchorPosition;
        output.anchorRotation = from.anchorRotation;
        output.pelvisOffset = from.pelvisOffset;
        return;
    }
    for (size_t i = 0; i < inputs.size(); ++i) {
        const float t = anchorT_[i];
        if (t == kSkip) continue;
        const Pose& in = *inputs[i];
        if (t == kCopy) {
            output.anchorPosition = in.anchorPosition;
            output.anchorRotation = in.anchorRotation;
            output.pelvisOffset = in.pelvisOffset;
        } else {
            output.anchorPosition += t * (in.anchorPosition - output.anchorPosition);
            output.pelvisOffset += t * (in.pelvisOffset - output.pelvisOffset);
            output.anchorRotation = slerpShortest(output.anchorRotation, in.anchorRotation, t);
        }
    }
}

std::vector<ParameterInfo> PoseMixer::parameters() const {
    std::vector<ParameterInfo> out;
    if (!isBound()) return out;
    const auto groups = outputLayout_->groups();
    for (size_t i = 0; i < inputs().size(); ++i) {
        const std::string& in = inputs()[i];
        for (size_t g = 0; g < groups.size(); ++g)
            out.push_back({std::string(kWeightPrefix) + in + "/" + groups[g].label, 0.0, 1.0,
                           "weight of input '" + in + "' for group '" + groups[g].label + "'", ValueType::Float,
                           WeightCell{in, groups[g].label, inputHasGroup(i, g)}});
    }
    return out;
}

// The weight parameters() lists as "weight/<input>/<group label>", found without the list.
std::optional<ParameterBounds> PoseMixer::parameterBounds(std::string_view name) const {
    if (!isBound() || name.substr(0, kWeightPrefix.size()) != kWeightPrefix) return std::nullopt;
    const std::string_view rest = name.substr(kWeightPrefix.size());
    for (const std::string& in : inputs()) {
        if (rest.size() <= in.size() || rest.substr(0, in.size()) != in || rest[in.size()] != '/') continue;
        if (outputLayout_->findGroup(rest.substr(in.size() + 1))) return ParameterBounds{0.0, 1.0, ValueType::Float};
    }
    return std::nullopt;
}

Status PoseMixer::doSetParameter(std::string_view name, double value) {
    const auto rest = name.substr(kWeightPrefix.size());
    const auto slash = rest.find('/');
    return setWeight(rest.substr(0, slash), rest.substr(slash + 1), value);
}

std::optional<double> PoseMixer::doGetParameter(std::string_view name) const {
    if (name.substr(0, kWeightPrefix.size()) != kWeightPrefix) return std::nullopt;
    const auto rest = name.substr(kWeightPrefix.size());
    const auto slash = rest.find('/');
    if (slash == std::string_view::npos) return std::nullopt;
    const auto w = weight(rest.substr(0, slash), rest.substr(slash + 1));
    if (!w) return std::nullopt;
    return *w;
}

}  // namespace posesynth::core
