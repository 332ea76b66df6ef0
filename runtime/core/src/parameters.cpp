#include "posesynth/core/parameters.hpp"

#include <cmath>

namespace posesynth::core {

Status ParameterPath::check(const ParameterChange& change) const {
    const Converter* conv = nullptr;
    for (size_t i = 0; i < graph_.converterCount(); ++i)
        if (graph_.converter(i).name() == change.converter) conv = &graph_.converter(i);
    if (!conv) return Status::error("no converter named '" + change.converter + "'");
    if (!std::isfinite(change.value))
        return Status::error(change.converter + (change.name.empty() ? "" : "." + change.name) + ": value is not a finite number");
    switch (change.kind) {
    case ParameterChange::Kind::Enable: return Status::ok();
    case ParameterChange::Kind::Parameter: {
        for (const ParameterInfo& p : conv->parameters()) {
            if (p.name != change.name) continue;
            if (change.value < p.minValue || change.value > p.maxValue)
                return Status::error(change.converter + "." + change.name + ": " + std::to_string(change.value) +
                                     " is outside [" + std::to_string(p.minValue) + ", " + std::to_string(p.maxValue) + "]");
            return Status::ok();
        }
        std::string names;
        for (const ParameterInfo& p : conv->parameters()) names += (names.empty() ? "" : ", ") + p.name;
        return Status::error("converter '" + change.converter + "' has no parameter '" + change.name + "'" +
                             (names.empty() ? std::string(" (it has none)") : " (it has: " + names + ")"));
    }
    case ParameterChange::Kind::Invalid: break;
    }
    return Status::error("change of converter '" + change.converter + "' has no kind");
}

Status ParameterPath::submit(std::vector<ParameterChange> batch, std::optional<uint64_t> atFrame, std::string origin) {
    if (batch.empty()) return Status::error("empty batch of parameter changes");
    for (const ParameterChange& c : batch)
        if (Status s = check(c); !s) return s;
    std::lock_guard lock(mutex_);
    queue_.push_back({std::move(batch), atFrame, std::move(origin)});
    return Status::ok();
}

size_t ParameterPath::pending() const {
    std::lock_guard lock(mutex_);
    return queue_.size();
}

void ParameterPath::applyDue(uint64_t frame) {
    {
        std::lock_guard lock(mutex_);
        if (queue_.empty()) return;
        due_.clear();
        size_t kept = 0;
        for (size_t i = 0; i < queue_.size(); ++i) {
            Batch& b = queue_[i];
            if (!b.atFrame || *b.atFrame <= frame) due_.push_back(std::move(b));
            else if (kept++ != i) queue_[kept - 1] = std::move(b);
        }
        queue_.resize(kept);
    }
    for (Batch& b : due_) {
        for (ParameterChange& c : b.changes) {
            Converter* conv = graph_.findConverter(c.converter);
            if (!conv) continue;  // checked at submit; converters never go away
            if (c.kind == ParameterChange::Kind::Enable) conv->setEnabled(c.value != 0.0);
            else if (!conv->setParameter(c.name, c.value)) continue;
            applied_.push_back({frame, std::move(c), b.origin});
            for (const auto& l : listeners_) l(applied_.back());
        }
    }
    due_.clear();
}

}  // namespace posesynth::core
