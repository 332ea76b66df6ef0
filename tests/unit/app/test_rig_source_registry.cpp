// Open rig sources: a kind registered by code (one class and one registration, as
// docs/architecture.md "How to add a rig source" says) is accepted by the experiment loader with
// its own keys, drives its user through the frame loop, appears in the loader's list of sources,
// and is refused with a clear message by a command that has no factory for it.
#include "posesynth/app/cli.hpp"
#include "posesynth/app/run.hpp"
#include "posesynth/app/session_parts.hpp"
#include "posesynth/config/experiment.hpp"
#include "posesynth/config/rig_source_kinds.hpp"

#include <gtest/gtest.h>

#include <sstream>
#include <string>
#include <vector>

using namespace posesynth;

namespace {

// The test's kind: a user standing still, head at `height` metres.
class StillSource final : public core::RigSource {
public:
    explicit StillSource(float height) : height_(height) {}
    std::string_view kind() const override { return "test_still"; }
    std::string describe() const override { return "stands still"; }
    bool sample(const core::SampleRequest&, core::RigSample& out) override {
        out.rig = core::Rig{};
        out.rig.set(core::BindPoint::Head, core::Transform{{0.0f, height_, 0.0f}, core::kIdentityQuat});
        out.calibrate = false;
        return true;
    }

private:
    float height_;
};

const config::RigSourceKind kStill{"test_still", "a user standing still (tests)", {"height"}};

void addStillSource(app::RigSourceRegistry& registry) {
    registry.add(
        kStill,
        [](const config::UserSpec& user, app::RigSourceContext&) -> core::Result<std::unique_ptr<core::RigSource>> {
            const auto it = user.sourceOptions.find("height");
            if (it == user.sourceOptions.end()) return core::Status::error("user '" + user.name + "' has no height");
            return std::unique_ptr<core::RigSource>(std::make_unique<StillSource>(std::stof(it->second)));
        });
}

const char* kExperiment = R"(version = 1
rate_hz = 60
[poses]
body = "humanoid"
[[converters]]
name = "track"
type = "ik"
user = "A"
output = "body"
[users.A]
source = "test_still"
height = 1.5
)";

// Every head sample the loop took.
struct Heads final : app::RigObserver {
    std::vector<float> y;
    void observeRig(const core::SampleRequest&, size_t, std::string_view, const core::RigSample& s) override {
        y.push_back(s.rig[core::BindPoint::Head].pose.position.y);
    }
};

}  // namespace

TEST(RigSourceRegistry, ARegisteredKindIsReadWithItsKeysAndDrivesItsUser) {
    app::RigSourceRegistry registry;
    addStillSource(registry);  // registers the kind, as the app's list would
    auto loaded = config::loadExperimentString(kExperiment, "still.toml");
    ASSERT_TRUE(loaded.ok()) << (loaded.diagnostics.empty() ? "" : loaded.diagnostics[0].format());
    const config::UserSpec& a = loaded.experiment->users.at(0);
    EXPECT_EQ(a.source, config::UserSpec::Source::Registered);
    EXPECT_EQ(a.kindName(), "test_still");
    EXPECT_EQ(a.sourceOptions.at("height"), "1.5");

    app::SessionParts parts;
    addStillSource(parts.sources);
    parts.input.experiment = std::make_unique<config::Experiment>(std::move(*loaded.experiment));
    parts.input.needsXr = false;
    parts.input.offline = true;
    Heads heads;
    parts.rigObservers.push_back(&heads);
    app::RunOptions o;
    o.file = "still.toml";
    o.frames = 12;
    std::ostringstream out, err;
    ASSERT_EQ(app::runSession(o, parts, out, err), app::kExitOk) << err.str();
    ASSERT_EQ(heads.y.size(), 12u);
    for (float y : heads.y) EXPECT_FLOAT_EQ(y, 1.5f);
}

TEST(RigSourceRegistry, TheLoaderListsEveryRegisteredKindAndRejectsItsUnknownKeys) {
    app::RigSourceRegistry registry;
    addStillSource(registry);
    std::string text = kExperiment;
    text.replace(text.find("\"test_still\""), 12, "\"teleport\"");
    auto unknown = config::loadExperimentString(text, "bad.toml");
    ASSERT_FALSE(unknown.ok());
    bool listed = false;
    for (const config::Diagnostic& d : unknown.diagnostics)
        listed = listed || (d.message.find("unknown source 'teleport'") != std::string::npos &&
                            d.hint.find("\"headset\", \"clip\", \"remote\", \"none\"") != std::string::npos &&
                            d.hint.find("\"test_still\"") != std::string::npos);
    EXPECT_TRUE(listed) << unknown.diagnostics.at(0).format();

    // The kind's own keys only with the kind: `height` is unknown to a clip user.
    std::string clipText = kExperiment;
    clipText.replace(clipText.find("source = \"test_still\""), 21,
                     "source = \"clip\"\nclip = \"/usr/share/assimp/models/BVH/01_01.bvh\"");
    auto clip = config::loadExperimentString(clipText, "clip.toml");
    ASSERT_FALSE(clip.ok());
    bool unknownKey = false;
    for (const config::Diagnostic& d : clip.diagnostics)
        unknownKey = unknownKey || d.message.find("height") != std::string::npos;
    EXPECT_TRUE(unknownKey);
}

TEST(RigSourceRegistry, ACommandWithoutTheKindsFactorySaysSo) {
    app::RigSourceRegistry registry;
    addStillSource(registry);
    auto loaded = config::loadExperimentString(kExperiment, "still.toml");
    ASSERT_TRUE(loaded.ok());
    app::SessionParts parts;  // the built-in sources only: no "test_still"
    parts.input.experiment = std::make_unique<config::Experiment>(std::move(*loaded.experiment));
    parts.input.needsXr = false;
    parts.input.offline = true;
    app::RunOptions o;
    o.file = "still.toml";
    o.frames = 3;
    std::ostringstream out, err;
    EXPECT_NE(app::runSession(o, parts, out, err), app::kExitOk);
    EXPECT_NE(err.str().find("user 'A': source = \"test_still\" is not available in this command"), std::string::npos)
        << err.str();
}
