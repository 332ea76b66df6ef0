// A complete converter plugin built outside the PoseSynth tree with find_package(posesynth)
// (docs/converters.md, "A minimal plugin"): `lab_raise` copies its input Pose and lifts the anchor
// by `height` metres, a run-time parameter.
#include "posesynth/config/plugin.hpp"
#include "posesynth/core/converter.hpp"

#include <memory>
#include <string>

namespace lab {

using namespace posesynth;

class Raise final : public core::ConverterType<Raise> {
public:
    static constexpr std::string_view kTypeName = "lab_raise";
    static constexpr InputCount kInputCount{1, 1};  // a PoseRemapper: one input Pose

    Raise(std::string name, std::string input, std::string output, double height)
        : ConverterType(std::move(name), {std::move(input)}, std::move(output)), height_(static_cast<float>(height)) {}

    std::vector<core::ParameterInfo> parameters() const override {
        return {{"height", -2.0, 2.0, "metres added to the anchor's height"}};
    }

protected:
    core::Status doBind(const core::BindContext& context, core::WriteMask& writes) override {
        if (!context.inputLayouts[0]->sameShape(*context.outputLayout))
            return core::Status::error("lab_raise '" + name() + "': input and output need the same joint groups");
        writes.writeAll();
        return core::Status::ok();
    }

    void doRun(const core::EvalContext&, std::span<const core::Pose* const> inputs, core::Pose& out) override {
        const core::Pose& in = *inputs[0];
        out.anchorPosition = in.anchorPosition + core::Vec3{0.0f, height_, 0.0f};
        out.anchorRotation = in.anchorRotation;
        out.pelvisOffset = in.pelvisOffset;
        for (size_t j = 0; j < in.joints.size() && j < out.joints.size(); ++j) out.joints[j] = in.joints[j];
    }

    core::Status doSetParameter(std::string_view, double value) override {
        height_ = static_cast<float>(value);
        return core::Status::ok();
    }
    std::optional<double> doGetParameter(std::string_view param) const override {
        if (param == "height") return height_;
        return std::nullopt;
    }

private:
    float height_;
};

// The factory: reads the converter's fields (errors are reported at their line) and builds it.
std::unique_ptr<core::Converter> makeRaise(config::ConverterSpec& spec) {
    const double height = spec.number("height", 0.1, -2.0, 2.0);
    return std::make_unique<Raise>(spec.name(), spec.inputs().empty() ? "" : spec.inputs()[0], spec.output(), height);
}

void registerTypes(config::PluginRegistrar& registrar) {
    registrar.add<Raise>("lab plugin: the input Pose, lifted by `height` metres", makeRaise);
}

}  // namespace lab

POSESYNTH_PLUGIN(lab::registerTypes)
