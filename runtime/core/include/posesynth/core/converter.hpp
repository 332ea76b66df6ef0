#pragma once
// A Converter turns zero or more input Poses into one output Pose (paper §3.3–3.5). The graph
// binds it once (layouts known, state allocated, errors reported), then runs it every frame with
// no allocation. docs/converters.md shows how to write one.

#include "posesynth/core/pose.hpp"
#include "posesynth/core/result.hpp"
#include "posesynth/core/rig.hpp"

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace posesynth::core {

struct EvalContext {
    double timeSeconds = 0.0;  // time the Poses are for (predicted display time in a headset)
    uint64_t frame = 0;
};

// The parts of its output Pose a converter writes. Two converters may write the same Pose only
// where their masks do not overlap.
struct WriteMask {
    std::vector<uint8_t> joints;  // one flag per joint of the output layout
    bool anchor = false;
    bool pelvis = false;

    void writeAll() {
        joints.assign(joints.size(), 1);
        anchor = pelvis = true;
    }
    void writeGroup(const JointGroup& group) {
        for (uint32_t j = group.first; j < group.first + group.count; ++j) joints[j] = 1;
    }
    // First shared joint, or -1; anchor/pelvis overlaps are reported by the flags.
    int firstSharedJoint(const WriteMask& other) const;
    bool overlaps(const WriteMask& other) const;
    bool empty() const;
};

struct BindContext {
    std::span<const LayoutPtr> inputLayouts;  // one per input, in input order
    LayoutPtr outputLayout;
    // The tracked rig named by rigName(), owned by the graph and stable for its lifetime
    // (updated between frames); nullptr for converters that read no rig.
    const Rig* rig = nullptr;
};

struct ParameterInfo {
    std::string name;
    double minValue = 0.0;
    double maxValue = 0.0;
    std::string description;
};

class Converter {
public:
    Converter(std::string name, std::vector<std::string> inputs, std::string output);
    virtual ~Converter() = default;
    Converter(const Converter&) = delete;
    Converter& operator=(const Converter&) = delete;

    const std::string& name() const { return name_; }
    const std::vector<std::string>& inputs() const { return inputs_; }
    const std::string& output() const { return output_; }
    virtual std::string_view typeName() const = 0;
    // The user rig a PoseMapper reads (e.g. "A"); empty for converters that read only Poses.
    virtual std::string_view rigName() const { return {}; }

    // Checks the input count, then the converter's own layout rules; on success the converter is
    // ready to run and writes() says what it writes.
    Status bind(const BindContext& context);
    bool isBound() const { return bound_; }
    const WriteMask& writes() const { return writes_; }

    // Runs one frame. A disabled converter whose single input has the output's shape passes the
    // input through for the parts it writes (a disabled mirror shows the unmirrored body), unless
    // it opts out (passThroughWhenDisabled); any other disabled converter leaves its output as it
    // was. A converter enabled again after being disabled is reset() first, so a delay or filter
    // does not replay history from before the pause.
    void run(const EvalContext& context, std::span<const Pose* const> inputs, Pose& output);

    bool enabled() const { return enabled_; }
    void setEnabled(bool enabled) { enabled_ = enabled; }

    // Run-time parameters by name, for GUIs, scripts and the network. setParameter rejects
    // unknown names, NaN and values outside the parameter's range, and changes nothing then.
    virtual std::vector<ParameterInfo> parameters() const { return {}; }
    Status setParameter(std::string_view name, double value);
    std::optional<double> parameter(std::string_view name) const;

    // Forget per-run state (histories, filters), e.g. when an experiment restarts.
    virtual void reset() {}

    // How many input Poses the converter takes (bind checks it).
    struct InputCount {
        size_t min = 1;
        size_t max = 1;
    };

protected:
    virtual InputCount inputCount() const { return {}; }
    // False for converters whose written parts mean something else in the input (attach writes
    // the output's anchor from a joint of the input, not the input's anchor).
    virtual bool passThroughWhenDisabled() const { return true; }
    virtual Status doBind(const BindContext& context, WriteMask& writes) = 0;
    virtual void doRun(const EvalContext& context, std::span<const Pose* const> inputs, Pose& output) = 0;
    // Called with a name from parameters() and a finite value within its range.
    virtual Status doSetParameter(std::string_view name, double value);
    virtual std::optional<double> doGetParameter(std::string_view name) const;

private:
    void passThrough(const Pose& input, Pose& output) const;

    std::string name_;
    std::vector<std::string> inputs_;
    std::string output_;
    WriteMask writes_;
    bool bound_ = false;
    bool enabled_ = true;
    bool ranDisabled_ = false;
    bool canPassThrough_ = false;
};

// Base of a converter type that declares its type name and input count once, as
//     static constexpr std::string_view kTypeName = "mixer";
//     static constexpr InputCount kInputCount{1, SIZE_MAX};
// typeName() and inputCount() return them, and config::ConverterRegistry::add<T> reads the same
// constants, so the registry cannot disagree with the class.
template <class Self>
class ConverterType : public Converter {
public:
    using Converter::Converter;
    std::string_view typeName() const final { return Self::kTypeName; }

protected:
    InputCount inputCount() const final { return Self::kInputCount; }
};

}  // namespace posesynth::core
