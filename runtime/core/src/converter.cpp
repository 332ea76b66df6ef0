#include "posesynth/core/converter.hpp"

#include <algorithm>
#include <cassert>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <limits>

namespace posesynth::core {

int WriteMask::firstSharedJoint(const WriteMask& other) const {
    const size_t n = std::min(joints.size(), other.joints.size());
    for (size_t i = 0; i < n; ++i)
        if (joints[i] && other.joints[i]) return static_cast<int>(i);
    return -1;
}

bool WriteMask::overlaps(const WriteMask& other) const {
    return (anchor && other.anchor) || (pelvis && other.pelvis) || firstSharedJoint(other) >= 0;
}

bool WriteMask::empty() const {
    if (anchor || pelvis) return false;
    for (uint8_t j : joints)
        if (j) return false;
    return true;
}

double valueAsSet(double value, ValueType type) {
    if (type != ValueType::Float || !(std::fabs(value) <= double(std::numeric_limits<float>::max()))) return value;
    const float f = static_cast<float>(value);
    char text[32];
    const auto written = std::to_chars(text, text + sizeof text, f);
    double shortest = 0.0;
    const auto read = std::from_chars(text, written.ptr, shortest);
    // The decimal read as a double rounds back to the same float (kept exact if it ever did not).
    if (read.ec != std::errc() || static_cast<float>(shortest) != f) return static_cast<double>(f);
    return shortest;
}

Converter::Converter(std::string name, std::vector<std::string> inputs, std::string output)
    : name_(std::move(name)), inputs_(std::move(inputs)), output_(std::move(output)) {}

Status Converter::bind(const BindContext& context) {
    bound_ = false;
    const InputCount count = inputCount();
    const size_t n = context.inputLayouts.size();
    if (n < count.min || n > count.max) {
        std::string expected = count.min == count.max ? std::to_string(count.min)
                                                      : std::to_string(count.min) + " to " + std::to_string(count.max);
        if (count.max == SIZE_MAX) expected = "at least " + std::to_string(count.min);
        return Status::error("converter '" + name_ + "' (" + std::string(typeName()) + ") takes " + expected +
                             " input(s) but has " + std::to_string(n));
    }
    if (!context.outputLayout) return Status::error("converter '" + name_ + "' has no output layout");
    for (const LayoutPtr& layout : context.inputLayouts)
        if (!layout) return Status::error("converter '" + name_ + "' has an input without a layout");
    WriteMask writes;
    writes.joints.assign(context.outputLayout->jointCount(), 0);
    Status status = doBind(context, writes);
    if (!status) return status;
    writes_ = std::move(writes);
    canPassThrough_ = n == 1 && passThroughWhenDisabled() && context.inputLayouts[0]->sameShape(*context.outputLayout);
    bound_ = true;
    return Status::ok();
}

void Converter::passThrough(const Pose& input, Pose& output) const {
    if (writes_.anchor) {
        output.anchorPosition = input.anchorPosition;
        output.anchorRotation = input.anchorRotation;
    }
    if (writes_.pelvis) output.pelvisOffset = input.pelvisOffset;
    for (size_t j = 0; j < writes_.joints.size(); ++j)
        if (writes_.joints[j]) output.joints[j] = input.joints[j];
}

void Converter::run(const EvalContext& context, std::span<const Pose* const> inputs, Pose& output) {
    assert(bound_);
    if (enabled_) {
        if (ranDisabled_) {
            reset();
            ranDisabled_ = false;
        }
        doRun(context, inputs, output);
        return;
    }
    ranDisabled_ = true;
    if (canPassThrough_) passThrough(*inputs[0], output);
}

std::optional<ParameterBounds> Converter::parameterBounds(std::string_view name) const {
    for (const ParameterInfo& info : parameters())
        if (info.name == name) return ParameterBounds{info.minValue, info.maxValue, info.type};
    return std::nullopt;
}

Status Converter::setParameter(std::string_view name, double value) {
    const std::optional<ParameterBounds> bounds = parameterBounds(name);
    if (!bounds)
        return Status::error("converter '" + name_ + "' (" + std::string(typeName()) + ") has no parameter '" +
                             std::string(name) + "'");
    if (!std::isfinite(value))
        return Status::error("parameter '" + std::string(name) + "' of '" + name_ + "' must be a finite number");
    if (value < bounds->minValue || value > bounds->maxValue)
        return Status::error("parameter '" + std::string(name) + "' of '" + name_ + "' must lie in [" +
                             std::to_string(bounds->minValue) + ", " + std::to_string(bounds->maxValue) + "], got " +
                             std::to_string(value));
    return doSetParameter(name, value);
}

std::optional<double> Converter::parameter(std::string_view name) const { return doGetParameter(name); }

std::optional<double> Converter::parameterAsSet(const ParameterInfo& info) const {
    const auto v = doGetParameter(info.name);
    if (!v) return v;
    return valueAsSet(*v, info.type);
}

Status Converter::doSetParameter(std::string_view name, double) {
    return Status::error("parameter '" + std::string(name) + "' of '" + name_ + "' is read-only");
}

std::optional<double> Converter::doGetParameter(std::string_view) const { return std::nullopt; }

}  // namespace posesynth::core
