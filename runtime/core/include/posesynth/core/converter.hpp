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

// A run-time parameter's id. A converter declares the ids of its parameters once, in its class,
//     static constexpr core::ParameterId kBeta{"beta"};
// and uses them in parameters() and its getters and setters; code outside the converter names a
// parameter by such an id, or takes the name from what parameters() declares, never by text it
// builds itself. The name is also the parameter's text in recordings, the network and the API.
struct ParameterId {
    std::string_view name;
    friend constexpr bool operator==(const ParameterId&, const ParameterId&) = default;
};

// The user's T-pose calibration, an action: a converter that can measure its user from the rig
// declares a parameter with this id (range [0, 1]; 1 = measure on the next frame, then it reads 0
// again). The panel's calibrate button, the API's `calibrate` and the calibrate gesture set it on
// every such converter that reads the user's rig.
inline constexpr ParameterId kCalibrateParameter{"calibrate"};

// The type a converter holds a parameter's value in. A value is submitted, recorded and answered
// as the shortest text that reads back as that type's value (0.7, not 0.699999988079071 for a
// float that was set to 0.7): see valueAsSet.
enum class ValueType : uint8_t { Double, Float };

// The double that is written as the shortest text reading back as `value` held as `type`: for
// Float, the float's shortest decimal (std::to_chars) read as a double; for Double, `value`.
// Setting the result on a Float parameter sets the same float as setting `value`.
double valueAsSet(double value, ValueType type);

// A parameter that is one cell of a weight grid: the weight of one input for one joint group of
// the output (a mixer's). The panel draws such parameters as a grid (rows: groups, columns:
// inputs) and the control API's weights.* methods address them by input and group.
struct WeightCell {
    std::string input;
    std::string group;
    bool contributes = true;  // the input has the group; false: its weight takes no share
};

struct ParameterInfo {
    ParameterInfo() = default;
    // {name, min, max, description} declares a double; the type and the grid cell are optional.
    ParameterInfo(std::string name_, double min, double max, std::string description_,
                  ValueType type_ = ValueType::Double, std::optional<WeightCell> weight_ = std::nullopt)
        : name(std::move(name_)),
          minValue(min),
          maxValue(max),
          description(std::move(description_)),
          type(type_),
          weight(std::move(weight_)) {}

    std::string name;
    double minValue = 0.0;
    double maxValue = 0.0;
    std::string description;
    ValueType type = ValueType::Double;
    std::optional<WeightCell> weight;  // set for a cell of a weight grid
};

// What a change of one parameter is checked against: its range and how its value is held.
struct ParameterBounds {
    double minValue = 0.0;
    double maxValue = 0.0;
    ValueType type = ValueType::Double;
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
    // The range and type of the parameter `name` as parameters() declares it; nullopt when it has
    // none. The default searches parameters(); a converter with many (the mixer's weight grid)
    // answers without building the list, so that a change costs no list (setParameter and the
    // parameter path's checks use this).
    virtual std::optional<ParameterBounds> parameterBounds(std::string_view name) const;
    Status setParameter(std::string_view name, double value);
    Status setParameter(ParameterId id, double value) { return setParameter(id.name, value); }
    std::optional<double> parameter(std::string_view name) const;
    std::optional<double> parameter(ParameterId id) const { return parameter(id.name); }
    // A declared parameter's value as it was set (valueAsSet with the parameter's type): what the
    // control API answers and a recording's snapshot writes.
    std::optional<double> parameterAsSet(const ParameterInfo& info) const;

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
