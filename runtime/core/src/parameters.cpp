#include "posesynth/core/parameters.hpp"

#include <algorithm>
#include <cmath>

namespace posesynth::core {

AppliedLog::AppliedLog(size_t capacity) : slots_(std::max<size_t>(capacity, 1)) {}

AppliedChange& AppliedLog::push() {
    ++total_;
    if (size_ < slots_.size()) return slots_[(head_ + size_++) % slots_.size()];
    AppliedChange& oldest = slots_[head_];
    head_ = (head_ + 1) % slots_.size();
    return oldest;
}

ParameterPath::ParameterPath(Graph& graph, ParameterPathLimits limits)
    : graph_(graph), scheduledLimit_(limits.scheduledChanges), applied_(limits.appliedLog) {
    // Room for the usual traffic of one frame, so applying it allocates nothing.
    next_.reserve(64);
    due_.reserve(64);
}

Status ParameterPath::check(const ParameterChange& change) const {
    return check(change, nullptr);
}

Status ParameterPath::check(const ParameterChange& change, ValueType* type) const {
    const Converter* conv = nullptr;
    for (size_t i = 0; i < graph_.converterCount(); ++i)
        if (graph_.converter(i).name() == change.converter) conv = &graph_.converter(i);
    if (!conv) return Status::error("no converter named '" + change.converter + "'");
    if (!std::isfinite(change.value))
        return Status::error(change.converter + (change.name.empty() ? "" : "." + change.name) +
                             ": value is not a finite number");
    switch (change.kind) {
        case ParameterChange::Kind::Enable:
            return Status::ok();
        case ParameterChange::Kind::Parameter: {
            if (const std::optional<ParameterBounds> p = conv->parameterBounds(change.name)) {
                if (change.value < p->minValue || change.value > p->maxValue)
                    return Status::error(change.converter + "." + change.name + ": " + std::to_string(change.value) +
                                         " is outside [" + std::to_string(p->minValue) + ", " +
                                         std::to_string(p->maxValue) + "]");
                if (type) *type = p->type;
                return Status::ok();
            }
            std::string names;
            for (const ParameterInfo& p : conv->parameters()) names += (names.empty() ? "" : ", ") + p.name;
            return Status::error("converter '" + change.converter + "' has no parameter '" + change.name + "'" +
                                 (names.empty() ? std::string(" (it has none)") : " (it has: " + names + ")"));
        }
        case ParameterChange::Kind::Invalid:
            break;
    }
    return Status::error("change of converter '" + change.converter + "' has no kind");
}

Status ParameterPath::submit(std::vector<ParameterChange> batch, std::optional<uint64_t> atFrame, std::string origin) {
    if (batch.empty()) return Status::error("empty batch of parameter changes");
    for (ParameterChange& c : batch) {
        ValueType type = ValueType::Double;
        if (Status s = check(c, &type); !s) return s;
        // The value the converter will hold, as the shortest text of its type reads it (the
        // panel's float 0.89f is 0.89 here, and so in the recording and on the network).
        if (c.kind != ParameterChange::Kind::Parameter) continue;
        const double asSet = valueAsSet(c.value, type);
        if (check({c.kind, c.converter, c.name, asSet})) c.value = asSet;
    }
    std::lock_guard lock(mutex_);
    if (!atFrame) {
        next_.push_back({std::move(batch), std::move(origin), nextSequence_++});
        return Status::ok();
    }
    if (batch.size() > scheduledLimit_ - std::min(scheduledLimit_, scheduledChanges_))
        return Status::error("too many changes waiting for their frame: " + std::to_string(scheduledChanges_) +
                             " are scheduled and the limit is " + std::to_string(scheduledLimit_) + "; a batch of " +
                             std::to_string(batch.size()) + " for frame " + std::to_string(*atFrame) +
                             " does not fit (wait until some have applied)");
    scheduledChanges_ += batch.size();
    // Past a key equal to atFrame: batches for the same frame keep their submission order.
    scheduled_.emplace_hint(scheduled_.end(), *atFrame, Batch{std::move(batch), std::move(origin), nextSequence_++});
    return Status::ok();
}

void ParameterPath::raiseScheduledLimit(size_t changes) {
    std::lock_guard lock(mutex_);
    scheduledLimit_ += changes;
}

size_t ParameterPath::pending() const {
    std::lock_guard lock(mutex_);
    return next_.size() + scheduled_.size();
}

size_t ParameterPath::scheduled() const {
    std::lock_guard lock(mutex_);
    return scheduledChanges_;
}

size_t ParameterPath::scheduledLimit() const {
    std::lock_guard lock(mutex_);
    return scheduledLimit_;
}

void ParameterPath::applyDue(uint64_t frame) {
    {
        std::lock_guard lock(mutex_);
        const bool scheduledDue = !scheduled_.empty() && scheduled_.begin()->first <= frame;
        if (next_.empty() && !scheduledDue) return;  // the common frame: one comparison
        due_.clear();
        std::swap(due_, next_);  // both keep their capacity
        while (!scheduled_.empty() && scheduled_.begin()->first <= frame) {
            auto first = scheduled_.begin();
            scheduledChanges_ -= first->second.changes.size();
            due_.push_back(std::move(first->second));
            scheduled_.erase(first);
        }
        // Everything due applies in submission order, whichever frame it was dated for.
        if (due_.size() > 1)
            std::sort(due_.begin(), due_.end(), [](const Batch& a, const Batch& b) { return a.sequence < b.sequence; });
    }
    for (Batch& b : due_) apply(frame, b);
    due_.clear();
}

void ParameterPath::apply(uint64_t frame, Batch& batch) {
    for (ParameterChange& c : batch.changes) {
        Converter* conv = graph_.findConverter(c.converter);
        if (!conv) continue;  // checked at submit; converters never go away
        if (c.kind == ParameterChange::Kind::Enable)
            conv->setEnabled(c.value != 0.0);
        else if (!conv->setParameter(c.name, c.value))
            continue;
        AppliedChange& logged = applied_.push();
        logged.frame = frame;
        logged.change = std::move(c);
        logged.origin = batch.origin;
        for (const auto& l : listeners_) l(logged);
    }
}

}  // namespace posesynth::core
