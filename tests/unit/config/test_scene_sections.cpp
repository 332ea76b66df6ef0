// The scene sections of experiment files: [[avatars]], [users.NAME], [scene], [xr].
#include "posesynth/config/experiment.hpp"

#include <gtest/gtest.h>

#include <string>

using namespace posesynth;
using config::Diagnostic;
using config::UserSpec;

namespace {

const char* kHeader = R"(version = 1
[poses]
a = "humanoid"
b = "humanoid"
fused = "humanoid"
[[converters]]
name = "ikA"
type = "ik"
user = "A"
output = "a"
[[converters]]
name = "ikB"
type = "ik"
user = "B"
output = "b"
[[converters]]
name = "mix"
type = "mixer"
inputs = ["a", "b"]
output = "fused"
)";  // 20 lines: the extra text starts on line 21

config::LoadResult load(const std::string& extra) { return config::loadExperimentString(std::string(kHeader) + extra, "/lab/exp/e.toml"); }

std::string messages(const config::LoadResult& r) {
    std::string out;
    for (const Diagnostic& d : r.diagnostics) out += d.format() + "\n";
    return out;
}

// The single error's line and message.
void expectError(const std::string& extra, int line, const std::string& needle) {
    const auto r = load(extra);
    ASSERT_FALSE(r.ok()) << "expected an error with '" << needle << "'";
    int errors = 0;
    for (const Diagnostic& d : r.diagnostics) {
        if (d.severity != Diagnostic::Severity::Error) continue;
        ++errors;
        EXPECT_EQ(d.where.line, line) << messages(r);
        EXPECT_NE(d.message.find(needle), std::string::npos) << messages(r);
    }
    EXPECT_EQ(errors, 1) << messages(r);
}

}  // namespace

TEST(SceneSections, DefaultsGiveOneMannequinPerTerminalPoseAndTheFirstUserTheHeadset) {
    const auto r = load("");
    ASSERT_TRUE(r.ok()) << messages(r);
    const auto& e = *r.experiment;
    ASSERT_EQ(e.avatars.size(), 1u);
    EXPECT_EQ(e.avatars[0].pose, "fused");
    EXPECT_EQ(e.avatars[0].model, "mannequin");
    ASSERT_EQ(e.users.size(), 2u);
    EXPECT_EQ(e.users[0].name, "A");
    EXPECT_EQ(e.users[0].source, UserSpec::Source::Headset);
    EXPECT_EQ(e.users[1].name, "B");
    EXPECT_EQ(e.users[1].source, UserSpec::Source::None);
    bool warned = false;
    for (const Diagnostic& d : r.diagnostics) warned |= d.message.find("user 'B' has no source") != std::string::npos;
    EXPECT_TRUE(warned) << messages(r);
    EXPECT_FALSE(e.scene.mirror.enabled);
    EXPECT_TRUE(e.scene.floorGrid);
    EXPECT_EQ(e.xr.runtime, "");
}

TEST(SceneSections, ReadsAvatarsUsersSceneAndXr) {
    const auto r = load(R"(
[[avatars]]
pose = "fused"
model = "models/alice.vrm"
tint = [1, 0.5, 0.5, 1]
first_person = true
bone_map = { Hips = "pelvis" }
[[avatars]]
pose = "a"
visible = false
[users.A]
source = "headset"
headless_motion = "../motion/walk.bvh"
[users.B]
source = "clip"
clip = "/data/01_01.bvh"
points = 5
offset = [0.5, 0, 0]
yaw = 90
[scene]
floor_grid = false
mirror = { center = [0, 1.2, 2], normal = [0, 0, -2], width = 3 }
spectator_position = [0, 2, 4]
[xr]
runtime = "sim"
calibrate_button = "menu"
floor_space = "stage"
tracker_binds = { waist = "Chest", left_foot = "none" }
)");
    ASSERT_TRUE(r.ok()) << messages(r);
    const auto& e = *r.experiment;
    ASSERT_EQ(e.avatars.size(), 2u);
    EXPECT_EQ(e.avatars[0].modelPath, "/lab/exp/models/alice.vrm");
    EXPECT_FLOAT_EQ(e.avatars[0].tint[1], 0.5f);
    EXPECT_EQ(e.avatars[0].boneMap.at("Hips"), "pelvis");
    EXPECT_TRUE(e.avatars[0].firstPerson);
    EXPECT_FALSE(e.avatars[1].firstPerson);
    EXPECT_FALSE(e.avatars[1].visible);
    EXPECT_EQ(e.users[0].source, UserSpec::Source::Headset);
    EXPECT_EQ(e.users[0].headlessMotion, "/lab/motion/walk.bvh");
    EXPECT_EQ(e.users[1].source, UserSpec::Source::Clip);
    EXPECT_EQ(e.users[1].clip, "/data/01_01.bvh");
    EXPECT_EQ(e.users[1].points, 5);
    EXPECT_FLOAT_EQ(e.users[1].offset.x, 0.5f);
    EXPECT_FLOAT_EQ(e.users[1].yawDegrees, 90.0f);
    EXPECT_FALSE(e.scene.floorGrid);
    EXPECT_TRUE(e.scene.mirror.enabled);
    EXPECT_FLOAT_EQ(e.scene.mirror.normal.z, -1.0f);  // normalised
    EXPECT_FLOAT_EQ(e.scene.mirror.width, 3.0f);
    EXPECT_FLOAT_EQ(e.scene.spectatorPosition.y, 2.0f);
    EXPECT_EQ(e.xr.runtime, "sim");
    EXPECT_EQ(e.xr.calibrateButton, "menu");
    EXPECT_EQ(e.xr.floorSpace, "stage");
    EXPECT_EQ(e.xr.trackerBinds.at("waist"), "Chest");
    EXPECT_EQ(e.xr.trackerBinds.at("left_foot"), "none");
}

TEST(SceneSections, BadFieldsAreReportedAtTheirLine) {
    expectError("[[avatars]]\npose = \"nobody\"\n", 22, "Pose 'nobody' is not declared");
    expectError("[[avatars]]\npose = \"fused\"\nmodel = \"x.fbx\"\n", 23, "not a .gltf, .glb or .vrm");
    expectError("[[avatars]]\npose = \"fused\"\ntint = [1, 2, 0, 1]\n", 23, "'tint' must be 4 numbers");
    expectError("[[avatars]]\npose = \"fused\"\ncolour = 1\n", 23, "unknown field 'colour'");
    expectError("[[avatars]]\npose = \"fused\"\nfirst_person = \"yes\"\n", 23, "'first_person' must be true or false");
    expectError("[users.C]\nsource = \"headset\"\n", 21, "user 'C' is not read by any converter");
    expectError("[users.A]\nsource = \"clip\"\n", 21, "needs clip");
    expectError("[users.A]\nsource = \"robot\"\n", 22, "unknown source 'robot'");
    expectError("[users.A]\nsource = \"headset\"\n[users.B]\nsource = \"headset\"\n", 24, "only one user can wear the headset");
    expectError("[users.B]\nsource = \"clip\"\nclip = \"a.bvh\"\npoints = 8\n", 24, "'points' must be a number in [3, 7]");
    expectError("[users.B]\nsource = \"clip\"\nclip = \"a.bvh\"\npoints = 4.5\n", 24, "'points' must be 3, 4 (+ waist), 5 (+ feet), 6 (+ waist and feet) or 7");
    expectError("[scene]\nmirror = { normal = [0, 0, 0] }\n", 22, "'normal' must not be zero");
    expectError("[xr]\ncalibrate_button = \"trigger\"\n", 22, "unknown calibrate_button");
    expectError("[xr]\nruntime = 3\n", 22, "'runtime' must be a string");
    expectError("[xr]\nfloor_space = \"ceiling\"\n", 22, "unknown floor_space 'ceiling'");
    expectError("[xr]\ntracker_binds = { waist = \"Belly\" }\n", 22, "tracker_binds.waist: not a bind point name");
}

TEST(SceneSections, AvatarViewsDefaultToAllAndTakeAnySubset) {
    const auto r = load(R"(
[[avatars]]
pose = "fused"
[[avatars]]
pose = "a"
views = ["spectator"]
[[avatars]]
pose = "b"
views = ["eyes", "mirror"]
)");
    ASSERT_TRUE(r.ok()) << messages(r);
    const auto& av = r.experiment->avatars;
    ASSERT_EQ(av.size(), 3u);
    EXPECT_TRUE(av[0].views.eyes && av[0].views.mirror && av[0].views.spectator);
    EXPECT_FALSE(av[1].views.eyes);
    EXPECT_FALSE(av[1].views.mirror);
    EXPECT_TRUE(av[1].views.spectator);
    EXPECT_TRUE(av[2].views.eyes);
    EXPECT_TRUE(av[2].views.mirror);
    EXPECT_FALSE(av[2].views.spectator);
}

TEST(SceneSections, BadAvatarViewsAreReportedAtTheirLine) {
    expectError("[[avatars]]\npose = \"fused\"\nviews = [\"spectator\", \"window\"]\n", 23, "unknown view 'window'");
    expectError("[[avatars]]\npose = \"fused\"\nviews = \"eyes\"\n", 23, "'views' must be a list");
    expectError("[[avatars]]\npose = \"fused\"\nviews = []\n", 23, "'views' is empty");
}

TEST(SceneSections, SpectatorFollowNamesAUserReadByAConverter) {
    const auto r = load("[scene]\nspectator_follow = \"B\"\nspectator_position = [0, 1.5, 3]\n");
    ASSERT_TRUE(r.ok()) << messages(r);
    EXPECT_EQ(r.experiment->scene.spectatorFollow, "B");
    EXPECT_EQ(r.experiment->scene.spectatorFollowWhere.line, 22);
    EXPECT_TRUE(load("").experiment->scene.spectatorFollow.empty());
    expectError("[scene]\nspectator_follow = \"C\"\n", 22, "spectator_follow names user 'C', which no converter reads");
    expectError("[scene]\nspectator_follow = 1\n", 22, "'spectator_follow' must be a string");
}

TEST(SceneSections, SessionSelfViewDefaultsToLocalAndTakesServer) {
    const auto none = load("");
    ASSERT_TRUE(none.ok()) << messages(none);
    EXPECT_EQ(none.experiment->session.selfView, config::SessionSpec::SelfView::Local);
    const auto local = load("[session]\nself_view = \"local\"\n");
    ASSERT_TRUE(local.ok()) << messages(local);
    EXPECT_EQ(local.experiment->session.selfView, config::SessionSpec::SelfView::Local);
    const auto server = load("[session]\nself_view = \"server\"\n");
    ASSERT_TRUE(server.ok()) << messages(server);
    EXPECT_EQ(server.experiment->session.selfView, config::SessionSpec::SelfView::Server);
    expectError("[session]\nself_view = \"remote\"\n", 22, "unknown self_view 'remote'");
}

TEST(SceneSections, MirrorFollowNamesAUserReadByAConverter) {
    const auto r = load("[scene.mirror]\ncenter = [0, 1.2, 1.5]\nfollow = \"A\"\n");
    ASSERT_TRUE(r.ok()) << messages(r);
    EXPECT_EQ(r.experiment->scene.mirror.follow, "A");
    EXPECT_EQ(r.experiment->scene.mirror.followWhere.line, 23);
    EXPECT_TRUE(r.experiment->scene.mirror.enabled);
    EXPECT_TRUE(load("[scene.mirror]\ncenter = [0, 1.2, 1.5]\n").experiment->scene.mirror.follow.empty());
    expectError("[scene.mirror]\nfollow = \"C\"\n", 22, "mirror: follow names user 'C', which no converter reads");
    expectError("[scene.mirror]\nfollow = 2\n", 22, "'follow' must be a string");
}
