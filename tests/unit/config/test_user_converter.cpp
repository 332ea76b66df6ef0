// A user-defined converter type, registered by name and used from an experiment file: the
// documented extension path (docs/converters.md, "Writing a converter").
#include "posesynth/config/experiment.hpp"

#include <gtest/gtest.h>

using namespace posesynth;

namespace {

// Scales every joint's rotation angle by `gain` (an exaggerated or damped body).
class GainConverter final : public core::Converter {
public:
    GainConverter(std::string name, std::string input, std::string output, float gain)
        : Converter(std::move(name), {std::move(input)}, std::move(output)), gain_(gain) {}
    std::string_view typeName() const override { return "test_gain"; }
    std::vector<core::ParameterInfo> parameters() const override { return {{"gain", 0.0, 4.0, "angle scale"}}; }

protected:
    core::Status doBind(const core::BindContext& context, core::WriteMask& writes) override {
        if (!context.inputLayouts[0]->sameShape(*context.outputLayout))
            return core::Status::error("test_gain '" + name() + "': input and output layouts differ");
        writes.writeAll();
        return core::Status::ok();
    }
    void doRun(const core::EvalContext&, std::span<const core::Pose* const> inputs, core::Pose& output) override {
        const core::Pose& in = *inputs[0];
        output.anchorPosition = in.anchorPosition;
        output.anchorRotation = in.anchorRotation;
        output.pelvisOffset = in.pelvisOffset;
        for (size_t j = 0; j < in.joints.size(); ++j) {
            const core::Quat q = in.joints[j].w < 0.0f ? -in.joints[j] : in.joints[j];
            const float angle = 2.0f * std::acos(std::min(1.0f, q.w));
            const core::Vec3 axis{q.x, q.y, q.z};
            output.joints[j] = core::quatFromAxisAngle(axis, angle * gain_);
        }
    }
    core::Status doSetParameter(std::string_view, double value) override {
        gain_ = static_cast<float>(value);
        return core::Status::ok();
    }
    std::optional<double> doGetParameter(std::string_view name) const override {
        if (name == "gain") return gain_;
        return std::nullopt;
    }

private:
    float gain_;
};

void registerGain() {
    static bool done = [] {
        return config::ConverterRegistry::global().add(
            {"test_gain", "scales joint rotation angles", 1, 1, [](config::ConverterSpec& s) {
                 const double gain = s.number("gain", 1.0, 0.0, 4.0);
                 return std::make_unique<GainConverter>(s.name(), s.inputs().empty() ? "" : s.inputs()[0], s.output(),
                                                        static_cast<float>(gain));
             }});
    }();
    ASSERT_TRUE(done);
}

const char* kFile = R"(version = 1
[poses]
user = "humanoid"
big = "humanoid"
[[converters]]
name = "motion"
type = "keyframes"
output = "user"
keys = [ { t = 0.0, joints = { LeftLowerArm = [0, -30, 0] } } ]
[[converters]]
name = "exaggerate"
type = "test_gain"
input = "user"
output = "big"
gain = 2.0
)";

}  // namespace

TEST(UserConverter, RegisteredTypeIsUsableFromAnExperimentFile) {
    registerGain();
    auto r = config::loadExperimentString(kFile, "gain.toml");
    ASSERT_TRUE(r.ok()) << (r.diagnostics.empty() ? "" : r.diagnostics.front().format());
    auto& graph = r.experiment->graph;
    graph.evaluate({0.0, 0});
    const auto& big = graph.pose(*graph.findPose("big"));
    const size_t elbow = *big.layout->findJoint("LeftLowerArm");
    EXPECT_NEAR(core::angleBetween(big.joints[elbow], core::quatFromEulerDegrees({0, -60, 0})), 0.0f, 1e-4f);
    // Its run-time parameter goes through the generic interface.
    ASSERT_TRUE(graph.findConverter("exaggerate")->setParameter("gain", 0.5).isOk());
    graph.evaluate({0.1, 1});
    EXPECT_NEAR(core::angleBetween(big.joints[elbow], core::quatFromEulerDegrees({0, -15, 0})), 0.0f, 1e-4f);
    EXPECT_FALSE(graph.findConverter("exaggerate")->setParameter("gain", 9.0).isOk());
}

TEST(UserConverter, ItsFieldsGetTheSameErrorsAsBuiltIns) {
    registerGain();
    std::string text = kFile;
    text.replace(text.find("gain = 2.0"), 10, "gain = 7.0\ngian = 1.0");
    auto r = config::loadExperimentString(text, "gain.toml");
    ASSERT_FALSE(r.ok());
    ASSERT_EQ(r.diagnostics.size(), 2u);
    EXPECT_EQ(r.diagnostics[0].where.line, 15);
    EXPECT_NE(r.diagnostics[0].message.find("must lie in [0, 4]"), std::string::npos) << r.diagnostics[0].format();
    EXPECT_EQ(r.diagnostics[1].where.line, 16);
    EXPECT_NE(r.diagnostics[1].message.find("unknown field 'gian'"), std::string::npos);
}

TEST(UserConverter, TypeNamesAreUnique) {
    registerGain();
    EXPECT_FALSE(config::ConverterRegistry::global().add(
        {"mixer", "impostor", 1, 1, [](config::ConverterSpec&) { return std::unique_ptr<core::Converter>(); }}));
    EXPECT_NE(config::ConverterRegistry::global().find("test_gain"), nullptr);
}
