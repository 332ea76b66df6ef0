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
    tables_.assign(n * groupCount_, SlerpTable::make(0.0f));
    planStale_ = true;
    actions_.assign(n * groupCount_, kSkip);
    accumulated_.assign(groupCount_, 0.0f);
    allZero_.assign(groupCount_, 0);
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

bool PoseMixer::groupAllZero(size_t group) const {
    for (size_t i = 0; i * groupCount_ < weights_.size(); ++i)
        if (sourceFirst_[i * groupCount_ + group] >= 0 && weights_[i * groupCount_ + group] > 0.0f) return false;
    return true;
}

float PoseMixer::effectiveWeight(size_t input, size_t group, bool allZero) const {
    const size_t k = input * groupCount_ + group;
    if (sourceFirst_[k] < 0) return 0.0f;
    return allZero ? 1.0f : weights_[k];
}

void PoseMixer::buildPlan(size_t input) {
    const auto outGroups = outputLayout_->groups();
    Run* runs = runs_.data() + input * groupCount_;
    SlerpLanes* lanes = lanes_.data() + input * lanesPerInput_;
    uint32_t count = 0;
    int32_t nextLanes = 0;
    for (size_t g = 0; g < groupCount_; ++g) {
        const size_t k = input * groupCount_ + g;
        const float action = actions_[k];
        if (action == kSkip) continue;
        const bool copy = action == kCopy;
        const uint32_t dst = outGroups[g].first, src = static_cast<uint32_t>(sourceFirst_[k]);
        Run* last = count > 0 ? &runs[count - 1] : nullptr;
        const bool extends =
            last && (last->lanes < 0) == copy && last->dst + last->count == dst && last->src + last->count == src;
        if (!extends) {
            if (last && last->lanes >= 0) nextLanes += static_cast<int32_t>((last->count + 3) / 4);
            runs[count++] = Run{dst, src, 0, copy ? -1 : nextLanes};
            last = &runs[count - 1];
        }
        if (!copy) {
            SlerpTable& table = tables_[k];
            if (table.t != action) table = SlerpTable::make(action);
            assert(static_cast<size_t>(last->lanes) + (last->count + outGroups[g].count + 3) / 4 <= lanesPerInput_);
            setSlerpLanes(lanes + last->lanes, last->count, outGroups[g].count, table);
        }
        last->count += outGroups[g].count;
    }
    runCount_[input] = count;
}

// Input i's action for every group this frame (after the inputs before it); the plan is rebuilt
// when one changed.
void PoseMixer::updatePlan(size_t i) {
    bool changed = false;
    for (size_t g = 0; g < groupCount_; ++g) {
        const float w = effectiveWeight(i, g, allZero_[g] != 0);
        float action = kSkip;
        if (w > 0.0f) {
            action = accumulated_[g] == 0.0f ? kCopy : w / (accumulated_[g] + w);
            accumulated_[g] += w;
        }
        float& planned = actions_[i * groupCount_ + g];
        if (planned != action) {
            planned = action;
            changed = true;
        }
    }
    if (changed) buildPlan(i);
}

void PoseMixer::doRun(const EvalContext&, std::span<const Pose* const> inputs, Pose& output) {
    // Each group takes its inputs in order: the first that contributes is copied, each next one
    // slerped in at w / (weight so far + w). Groups write apart, so the inputs can go one by one.
    if (planStale_) {
        planStale_ = false;
        for (size_t g = 0; g < groupCount_; ++g) {
            allZero_[g] = groupAllZero(g) ? 1 : 0;
            accumulated_[g] = 0.0f;
        }
        for (size_t i = 0; i < inputs.size(); ++i) updatePlan(i);
    }
    for (size_t i = 0; i < inputs.size(); ++i) {
        const Run* runs = runs_.data() + i * groupCount_;
        const SlerpLanes* lanes = lanes_.data() + i * lanesPerInput_;
        for (uint32_t r = 0; r < runCount_[i]; ++r) {
            const Run& run = runs[r];
            const Quat* src = inputs[i]->joints.data() + run.src;
            Quat* dst = output.joints.data() + run.dst;
            if (run.lanes < 0)
                std::copy(src, src + run.count, dst);
            else
                slerpShortestLanes(dst, src, run.count, lanes + run.lanes);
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
    const bool allZero = groupAllZero(rootGroup_);
    float accumulated = 0.0f;
    for (size_t i = 0; i < inputs.size(); ++i) {
        float w = allZero ? 1.0f : weights_[i * groupCount_ + rootGroup_];
        // The anchor belongs to every input, even one that lacks the root group.
        if (!allZero && sourceFirst_[i * groupCount_ + rootGroup_] < 0) w = 0.0f;
        if (!(w > 0.0f)) continue;
        const Pose& in = *inputs[i];
        if (accumulated == 0.0f) {
            output.anchorPosition = in.anchorPosition;
            output.anchorRotation = in.anchorRotation;
            output.pelvisOffset = in.pelvisOffset;
        } else {
            const float t = w / (accumulated + w);
            output.anchorPosition += t * (in.anchorPosition - output.anchorPosition);
            output.pelvisOffset += t * (in.pelvisOffset - output.pelvisOffset);
            output.anchorRotation = slerpShortest(output.anchorRotation, in.anchorRotation, t);
        }
        accumulated += w;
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
