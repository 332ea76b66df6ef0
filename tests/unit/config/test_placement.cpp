// Issue 20: fitting avatars ([[avatars]] scale, facing, rotation, position), placing clip users
// ([users.NAME] position, heading, align_to) with their starts printed by validate, CMU rest
// frames, and the one experiment check that evaluate and validate share.
#include "posesynth/app/avatar_options.hpp"
#include "posesynth/app/cli.hpp"
#include "posesynth/app/clip_user.hpp"
#include "posesynth/app/experiment_check.hpp"
#include "posesynth/app/scene_bundle.hpp"
#include "posesynth/app/user_placement.hpp"
#include "posesynth/avatars/gltf.hpp"
#include "posesynth/avatars/poser.hpp"
#include "posesynth/avatars/procedural.hpp"

#include "../app/study_test_support.hpp"
#include "../../../runtime/app/src/bundle_deflate.hpp"

#include <gtest/gtest.h>

#include <unistd.h>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

namespace fs = std::filesystem;
using namespace posesynth;

namespace {

const std::string kBvh = "/usr/share/assimp/models/BVH/";

fs::path dir() {
    static const fs::path d = [] {
        const fs::path p = fs::temp_directory_path() / ("posesynth_placement_" + std::to_string(::getpid()));
        fs::create_directories(p);
        return p;
    }();
    return d;
}

std::string write(const std::string& name, const std::string& text) {
    const fs::path p = dir() / name;
    std::ofstream(p, std::ios::binary) << text;
    return p.string();
}

struct CliRun {
    int code;
    std::string out;
    std::string err;
};

CliRun cli(std::vector<std::string> args) {
    args.insert(args.begin(), "posesynth");
    std::vector<const char*> argv;
    for (const auto& a : args) argv.push_back(a.c_str());
    std::ostringstream out, err;
    const int code = app::runCli(static_cast<int>(argv.size()), argv.data(), out, err);
    return {code, out.str(), err.str()};
}

std::string messages(const config::LoadResult& r) {
    std::string out;
    for (const config::Diagnostic& d : r.diagnostics) out += d.format() + "\n";
    return out;
}

// One error, at `line`, containing `needle`.
void expectError(const std::string& text, int line, const std::string& needle) {
    const auto r = config::loadExperimentString(text, "/lab/e.toml");
    ASSERT_FALSE(r.ok()) << "expected an error with '" << needle << "'";
    int errors = 0;
    for (const config::Diagnostic& d : r.diagnostics) {
        if (d.severity != config::Diagnostic::Severity::Error) continue;
        ++errors;
        EXPECT_EQ(d.where.line, line) << messages(r);
        EXPECT_GT(d.where.column, 0) << messages(r);
        EXPECT_NE(d.message.find(needle), std::string::npos) << messages(r);
    }
    EXPECT_EQ(errors, 1) << messages(r);
}

// A Pose "a" moved by keyframes and drawn by the [[avatars]] table that follows (line 10 on).
std::string avatarExperiment(const std::string& avatar) {
    return "version = 1\n[poses]\na = \"humanoid\"\n[[converters]]\nname = \"k\"\ntype = \"keyframes\"\noutput = "
           "\"a\"\n"
           "keys = [ { t = 0.0, joints = { Head = [0, 10, 0] } } ]\n[[avatars]]\n" +
           avatar;
}

// The skinned rest-pose extent of a model driven by the rest Pose standing at the origin.
struct Extent {
    glm::vec3 min{1e9f}, max{-1e9f};
};
Extent skinnedExtent(const avatars::AvatarModel& model) {
    avatars::AvatarPoser poser(model);
    std::vector<glm::mat4> palette(poser.paletteSize());
    poser.computePalette(core::Pose::rest(model.layout), palette);
    Extent e;
    for (const avatars::Primitive& p : model.primitives)
        for (const avatars::Vertex& v : p.vertices) {
            glm::vec4 s{0.0f};
            for (int k = 0; k < 4; ++k)
                if (v.weights[k] > 0.0f) s += v.weights[k] * (palette[v.joints[k]] * glm::vec4(v.position, 1.0f));
            e.min = glm::min(e.min, glm::vec3(s));
            e.max = glm::max(e.max, glm::vec3(s));
        }
    return e;
}

// A mannequin written in centimetres (what the Khronos samples and Mixamo exports are).
std::string centimetreModel() {
    avatars::AvatarModel m = avatars::makeMannequin(core::humanoidLayout());
    avatars::bakeRootTransform(m, core::kIdentityQuat, 100.0f);
    avatars::WriteOptions wo;
    wo.binary = true;
    const fs::path path = dir() / "centimetres.glb";
    EXPECT_TRUE(avatars::writeGltf(m, path, wo));
    return path.string();
}

avatars::AvatarModel loadAsRunWould(const config::Experiment& e, size_t avatar) {
    const config::AvatarSpec& spec = e.avatars.at(avatar);
    const core::LayoutPtr layout = e.graph.pose(*e.graph.findPose(spec.pose)).layout;
    auto model = avatars::loadAvatar(spec.modelPath, app::avatarLoadOptions(spec, layout));
    EXPECT_TRUE(model.isOk()) << model.message();
    return model.isOk() ? std::move(model.value()) : avatars::AvatarModel{};
}

}  // namespace

TEST(AvatarTransform, ACentimetreModelLoadedWithScaleHasTheMannequinsHeight) {
    centimetreModel();
    const std::string file =
        write("cm.toml", avatarExperiment("pose = \"a\"\nmodel = \"centimetres.glb\"\nscale = 0.01\n"));
    std::ostringstream notes;
    auto loaded = app::loadExperimentFor(app::ExperimentCommand::Validate, file, notes);
    ASSERT_TRUE(loaded.ok()) << messages(loaded);
    EXPECT_FLOAT_EQ(loaded.experiment->avatars[0].scale, 0.01f);
    const Extent mannequin = skinnedExtent(avatars::makeMannequin(core::humanoidLayout()));
    const Extent scaled = skinnedExtent(loadAsRunWould(*loaded.experiment, 0));
    EXPECT_NEAR(scaled.max.y - scaled.min.y, mannequin.max.y - mannequin.min.y, 0.005f);
    EXPECT_GT(scaled.max.y - scaled.min.y, 1.4f);  // a person, not 154 m nor 1.5 cm
    EXPECT_LT(scaled.max.y - scaled.min.y, 2.2f);
    // Without the scale it is refused, and the message says what to write.
    const CliRun r =
        cli({"validate", write("cm_unscaled.toml", avatarExperiment("pose = \"a\"\nmodel = \"centimetres.glb\"\n"))});
    EXPECT_NE(r.err.find("scale = 0.01"), std::string::npos) << r.err;
}

TEST(AvatarTransform, RotationPositionAndFacingFitAModelAuthoredAnotherWay) {
    // A model authored Z-up (lying on its back in PoseSynth's frame) and one authored facing -Z.
    avatars::WriteOptions wo;
    wo.binary = true;
    avatars::AvatarModel zUp = avatars::makeMannequin(core::humanoidLayout());
    avatars::bakeRootTransform(zUp, glm::angleAxis(glm::radians(90.0f), glm::vec3(1, 0, 0)), 1.0f);
    ASSERT_TRUE(avatars::writeGltf(zUp, dir() / "z_up.glb", wo));
    avatars::AvatarModel back = avatars::makeMannequin(core::humanoidLayout());
    avatars::bakeRootTransform(back, glm::angleAxis(glm::radians(180.0f), glm::vec3(0, 1, 0)), 1.0f);
    ASSERT_TRUE(avatars::writeGltf(back, dir() / "minus_z.glb", wo));
    const std::string file =
        write("fitted.toml", avatarExperiment("pose = \"a\"\nmodel = \"z_up.glb\"\n"
                                              "rotation = [-90, 0, 0]\nposition = [1.5, 0, -2]\n"
                                              "[[avatars]]\npose = \"a\"\nmodel = \"minus_z.glb\"\n"
                                              "facing = \"-z\"\n"));
    std::ostringstream notes;
    auto loaded = app::loadExperimentFor(app::ExperimentCommand::Validate, file, notes);
    ASSERT_TRUE(loaded.ok()) << messages(loaded);
    const Extent plain = skinnedExtent(avatars::makeMannequin(core::humanoidLayout()));
    const glm::vec3 shift{1.5f, 0.0f, -2.0f};
    // Stood up by the rotation, then moved by the position: the mannequin, 1.5 m along x, 2 m along -z.
    const Extent upright = skinnedExtent(loadAsRunWould(*loaded.experiment, 0));
    EXPECT_LT(glm::length(upright.min - (plain.min + shift)), 0.005f);
    EXPECT_LT(glm::length(upright.max - (plain.max + shift)), 0.005f);
    // Turned to face +Z, like every avatar.
    const Extent turned = skinnedExtent(loadAsRunWould(*loaded.experiment, 1));
    EXPECT_LT(glm::length(turned.min - plain.min), 0.005f);
    EXPECT_LT(glm::length(turned.max - plain.max), 0.005f);
    // As authored, the Z-up model lies flat: less than half a metre tall.
    auto asAuthored = avatars::loadAvatar(dir() / "z_up.glb");
    ASSERT_TRUE(asAuthored.isOk()) << asAuthored.message();
    const Extent flat = skinnedExtent(asAuthored.value());
    EXPECT_LT(flat.max.y - flat.min.y, 0.5f);
}

TEST(AvatarTransform, BadValuesAreErrorsAtTheField) {
    const std::string model = "pose = \"a\"\nmodel = \"m.glb\"\n";
    expectError(avatarExperiment(model + "scale = 0\n"), 12, "'scale' must be a number > 0");
    expectError(avatarExperiment(model + "scale = -0.01\n"), 12, "'scale' must be a number > 0");
    expectError(avatarExperiment(model + "scale = nan\n"), 12, "'scale' must be a number > 0");
    expectError(avatarExperiment(model + "scale = inf\n"), 12, "'scale' must be a number > 0");
    expectError(avatarExperiment(model + "scale = \"cm\"\n"), 12, "'scale' must be a number > 0");
    expectError(avatarExperiment(model + "facing = \"up\"\n"), 12, "unknown facing 'up'");
    expectError(avatarExperiment(model + "position = [0, 1]\n"), 12, "'position' must be [x, y, z]");
    expectError(avatarExperiment(model + "rotation = [0, nan, 0]\n"), 12, "rotation");
    expectError(avatarExperiment("pose = \"a\"\nscale = 0.01\n"), 11, "only read with a model file");
}

// ---- placing clip users ---------------------------------------------------------------------

namespace {

// Users A and B, each driving its own Pose by ik (line 15 on: the [users] tables).
std::string twoUsers(const std::string& users) {
    return "version = 1\n[poses]\na = \"humanoid\"\nb = \"humanoid\"\n[[converters]]\nname = \"ikA\"\ntype = \"ik\"\n"
           "user = \"A\"\noutput = \"a\"\n[[converters]]\nname = \"ikB\"\ntype = \"ik\"\nuser = \"B\"\noutput = "
           "\"b\"\n" +
           users;
}

app::ClipUser clipOf(const config::Experiment& e, const std::string& name) {
    for (const config::UserSpec& u : e.users)
        if (u.name == name) {
            auto c = app::ClipUser::forUser(u);
            EXPECT_TRUE(c && *c) << name;
            return std::move(c->value());
        }
    ADD_FAILURE() << "no user " << name;
    std::abort();
}

float angleBetween(float a, float b) {
    return std::fabs(std::remainder(a - b, 360.0f));
}

}  // namespace

TEST(UserPlacement, TwoClipUsersPlacedOntoOnePointAndHeadingStartTogether) {
    if (!fs::exists(kBvh + "01_03.bvh")) GTEST_SKIP() << "assimp-testmodels not installed";
    // Two different clips at different clip times: captured metres apart, facing different ways.
    const std::string users = "[users.A]\nsource = \"clip\"\nclip = \"" + kBvh +
                              "01_01.bvh\"\nstart_s = 3\n"
                              "position = [1.25, 0, -0.5]\nheading = 98\n"
                              "[users.B]\nsource = \"clip\"\nclip = \"" +
                              kBvh + "Boxing_Toes.bvh\"\nstart_s = 7\n";
    std::ostringstream notes;
    auto asCaptured =
        app::loadExperimentFor(app::ExperimentCommand::Validate, write("p0.toml", twoUsers(users)), notes);
    ASSERT_TRUE(asCaptured.ok()) << messages(asCaptured);
    const app::StartAnchor bCaptured = clipOf(*asCaptured.experiment, "B").start();
    const app::StartAnchor aPlaced = clipOf(*asCaptured.experiment, "A").start();
    EXPECT_NEAR(aPlaced.position.x, 1.25f, 1e-3f);
    EXPECT_NEAR(aPlaced.position.z, -0.5f, 1e-3f);
    EXPECT_LT(angleBetween(aPlaced.headingDegrees, 98.0f), 0.1f);
    ASSERT_GT(glm::length(bCaptured.position - aPlaced.position), 0.3f) << "the test needs users that start apart";

    for (const std::string& placeB :
         {std::string("position = [1.25, 0, -0.5]\nheading = 98\n"), std::string("align_to = \"A\"\n")}) {
        auto loaded =
            app::loadExperimentFor(app::ExperimentCommand::Validate, write("p1.toml", twoUsers(users + placeB)), notes);
        ASSERT_TRUE(loaded.ok()) << messages(loaded);
        app::ClipUser a = clipOf(*loaded.experiment, "A"), b = clipOf(*loaded.experiment, "B");
        const app::StartAnchor sa = a.start(), sb = b.start();
        EXPECT_LT(glm::length(sa.position - sb.position), 1e-3f) << placeB;
        EXPECT_LT(angleBetween(sa.headingDegrees, sb.headingDegrees), 0.1f) << placeB;
        // The devices moved with the start: B's headset is above its new start, not where it was captured.
        core::Rig rig;
        b.sample(0.0, rig);
        const glm::vec3 hmd = rig[core::BindPoint::Head].pose.position;
        EXPECT_LT(glm::length(glm::vec2(hmd.x - sb.position.x, hmd.z - sb.position.z)), 0.5f) << placeB;
    }
}

TEST(UserPlacement, ValidatePrintsEveryUsersStart) {
    if (!fs::exists(kBvh + "01_01.bvh")) GTEST_SKIP() << "assimp-testmodels not installed";
    const std::string file =
        write("starts.toml", twoUsers("[users.A]\nsource = \"headset\"\n[users.B]\nsource = \"clip\"\nclip = \"" +
                                      kBvh + "01_01.bvh\"\nposition = [2, 0, 1]\nheading = -90\n"));
    const CliRun r = cli({"validate", file});
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_NE(r.out.find("user A: headset, starts where the participant stands"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find(
                  "user B: clip 01_01.bvh starts at x 2.000, z 1.000 m, heading -90.0 deg (placed by position/heading"),
              std::string::npos)
        << r.out;
    EXPECT_NE(r.out.find("first 1 frame(s) skipped: a rest-pose frame"), std::string::npos) << r.out;
}

TEST(UserPlacement, ConflictsAndUnknownTargetsAreErrorsAtTheField) {
    const std::string clip = "[users.A]\nsource = \"clip\"\nclip = \"x.bvh\"\n";  // lines 15-17
    const std::string b = "[users.B]\nsource = \"clip\"\nclip = \"y.bvh\"\n";     // lines 18-20
    expectError(twoUsers(clip + "offset = [1, 0, 0]\nheading = 30\n" + b), 18, "use one or the other");
    expectError(twoUsers(clip + "align_to = \"A\"\n" + b), 18, "names the user itself");
    expectError(twoUsers(clip + "align_to = \"C\"\n" + b), 18, "which no converter reads");
    expectError(twoUsers(clip + "align_to = \"B\"\nheading = 3\n" + b), 19, "both place the start");
    expectError(twoUsers("[users.A]\nsource = \"none\"\nposition = [1, 0, 0]\n" + b), 17,
                "only read with source = \"clip\"");
    expectError(twoUsers(clip + "align_to = \"B\"\n[users.B]\nsource = \"headset\"\n"), 18, "a headset user");
    expectError(twoUsers(clip + "heading = 400\n" + b), 18, "'heading'");
    expectError(twoUsers(clip + "skip_frames = -1\n" + b), 18, "'skip_frames' must be a whole number");
    // A -> B -> A: both ends are reported.
    const auto r =
        config::loadExperimentString(twoUsers(clip + "align_to = \"B\"\n" + b + "align_to = \"A\"\n"), "/lab/e.toml");
    ASSERT_FALSE(r.ok());
    EXPECT_NE(messages(r).find("goes round in a circle"), std::string::npos) << messages(r);
}

// ---- placing a headset user ----------------------------------------------------------------

TEST(UserPlacement, AHeadsetUsersFloorSpaceIsPlacedDevicesAndAll) {
    config::UserSpec u;
    u.name = "A";
    u.source = config::UserSpec::Source::Headset;
    EXPECT_EQ(app::floorPlacement(u).position, core::Vec3(0.0f));  // not placed: identity
    u.position = core::Vec3(2.0f, 0.0f, -1.0f);
    u.headingDegrees = 90.0f;  // the space's forward (-Z) turned to +X
    const core::Transform t = app::floorPlacement(u);
    core::Rig rig;
    rig.set(core::BindPoint::Head, {{0.0f, 1.6f, 0.0f}, core::kIdentityQuat});
    rig.set(core::BindPoint::LeftHand, {{0.0f, 1.0f, -0.5f}, core::kIdentityQuat});  // half a metre ahead
    rig.hands[0].joints[0] = {{0.0f, 1.0f, -0.5f}, core::kIdentityQuat};
    app::placeRig(t, rig);
    const auto near = [](const core::Vec3& a, const core::Vec3& b) { return glm::length(a - b) < 1e-5f; };
    EXPECT_TRUE(near(rig[core::BindPoint::Head].pose.position, {2.0f, 1.6f, -1.0f}));
    EXPECT_TRUE(near(rig[core::BindPoint::LeftHand].pose.position, {2.5f, 1.0f, -1.0f}));  // ahead is +X now
    EXPECT_TRUE(near(rig.hands[0].joints[0].position, {2.5f, 1.0f, -1.0f}));
    EXPECT_TRUE(near(rig[core::BindPoint::Head].pose.rotation * core::Vec3(0, 0, -1), {1.0f, 0.0f, 0.0f}));
    // A clip user is placed by its own start, a remote one not at all.
    u.source = config::UserSpec::Source::Clip;
    EXPECT_EQ(app::floorPlacement(u).position, core::Vec3(0.0f));
}

TEST(UserPlacement, AHeadsetUserAlignedToAClipStartsThereAndValidateSaysSo) {
    if (!fs::exists(kBvh + "01_01.bvh")) GTEST_SKIP() << "assimp-testmodels not installed";
    const std::string file =
        write("headset_aligned.toml",
              twoUsers("[users.A]\nsource = \"headset\"\nalign_to = \"B\"\n[users.B]\nsource = \"clip\"\nclip = \"" +
                       kBvh + "01_01.bvh\"\nposition = [2, 0, 1]\nheading = -90\n[xr]\nfloor_space = \"stage\"\n"));
    std::ostringstream notes;
    auto loaded = app::loadExperimentFor(app::ExperimentCommand::Validate, file, notes);
    ASSERT_TRUE(loaded.ok()) << messages(loaded);
    const core::Transform t = app::headsetPlacement(*loaded.experiment);
    EXPECT_NEAR(t.position.x, 2.0f, 1e-3f);
    EXPECT_NEAR(t.position.z, 1.0f, 1e-3f);
    EXPECT_LT(glm::length(t.rotation * core::Vec3(0, 0, -1) - core::Vec3(-1, 0, 0)), 1e-3f) << "forward faces -X";
    const CliRun r = cli({"validate", file});
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_NE(r.out.find("user A: headset, its floor space placed at x 2.000, z 1.000 m, forward heading -90.0 deg "
                         "(aligned to user B; the participant's eyes move with it)"),
              std::string::npos)
        << r.out;
    // Position and heading written out: the same.
    const CliRun p = cli({"validate", write("headset_placed.toml",
                                            twoUsers("[users.A]\nsource = \"headset\"\nposition = [0.5, 0, 0]\n"))});
    EXPECT_NE(p.out.find("user A: headset, its floor space placed at x 0.500, z 0.000 m, forward heading 180.0 deg "
                         "(placed by position/heading"),
              std::string::npos)
        << p.out << p.err;
    expectError(twoUsers("[users.A]\nsource = \"none\"\nheading = 10\n"), 17,
                "only read with source = \"clip\", \"headset\" or \"remote\"");
}

// A remote user is placed by its join client: the scene the server sends carries the placement (an
// align_to resolved on the server), and the client's experiment has it on its own headset user.
TEST(UserPlacement, ARemoteUsersPlacementTravelsToItsJoinClient) {
    if (!fs::exists(kBvh + "01_01.bvh")) GTEST_SKIP() << "assimp-testmodels not installed";
    const std::string file =
        write("remote_aligned.toml",
              twoUsers("[users.A]\nsource = \"remote\"\nalign_to = \"B\"\n[users.B]\nsource = \"clip\"\nclip = \"" +
                       kBvh + "01_01.bvh\"\nposition = [-1, 0, 2]\nheading = 45\n"));
    std::ostringstream notes;
    auto loaded = app::loadExperimentFor(app::ExperimentCommand::Serve, file, notes);
    ASSERT_TRUE(loaded.ok()) << messages(loaded);
    EXPECT_EQ(app::headsetPlacement(*loaded.experiment).position, core::Vec3(0.0f)) << "the server moves nothing";
    auto bundle = app::makeSceneBundle(*loaded.experiment, std::string());
    ASSERT_TRUE(bundle) << bundle.message();
    auto client = app::readSceneBundle(bundle.value(), "A", (dir() / "bundle_cache").string());
    ASSERT_TRUE(client) << client.message();
    const core::Transform t = app::headsetPlacement(*client.value());
    EXPECT_NEAR(t.position.x, -1.0f, 1e-3f);
    EXPECT_NEAR(t.position.z, 2.0f, 1e-3f);
    const core::Vec3 forward = t.rotation * core::Vec3(0, 0, -1);
    EXPECT_LT(glm::length(forward - glm::normalize(core::Vec3(1, 0, 1))), 1e-3f) << "forward along heading 45";
    const CliRun r = cli({"validate", file});
    EXPECT_NE(r.out.find("user A: remote, its floor space placed at x -1.000, z 2.000 m, forward heading 45.0 deg "
                         "(aligned to user B; by its join client"),
              std::string::npos)
        << r.out << r.err;
    // It travels as fields of the user in the scene's JSON (the bundle is deflated on the wire).
    auto raw = app::inflateBundle(bundle.value(), size_t(64) << 20);
    ASSERT_TRUE(raw) << raw.message();
    const std::string text(raw.value().begin(), raw.value().end());
    ASSERT_NE(text.find("\"heading\""), std::string::npos);
}

// ---- a headset user beside clip users: the floor space ----------------------------------------

// Under LOCAL_FLOOR (auto, local_floor) or LOCAL the headset user is re-centred, the clip users
// are not: validate and run say so; under stage nothing is said.
TEST(FloorSpaceRule, AHeadsetUserWithClipUsersOutsideStageIsWarned) {
    if (!fs::exists(kBvh + "01_01.bvh")) GTEST_SKIP() << "assimp-testmodels not installed";
    const std::string users =
        "[users.A]\nsource = \"headset\"\n[users.B]\nsource = \"clip\"\nclip = \"" + kBvh + "01_01.bvh\"\n";
    for (const std::string space : {"", "auto", "local_floor", "local", "stage"}) {
        const std::string xr = space.empty() ? "" : "[xr]\nfloor_space = \"" + space + "\"\n";  // lines 20-21
        const std::string file = write("floor_" + space + ".toml", twoUsers(users + xr));
        const CliRun r = cli({"validate", file});
        ASSERT_EQ(r.code, 0) << r.err;
        const std::string all = r.out + r.err;
        const bool warned = all.find("headset user 'A' is re-centred") != std::string::npos;
        EXPECT_EQ(warned, space != "stage") << space << ": " << all;
        if (!warned) continue;
        EXPECT_NE(all.find("clip user(s) \"B\""), std::string::npos) << all;
        EXPECT_NE(all.find("floor_space = \"stage\""), std::string::npos) << all;
        const std::string at = fs::path(file).filename().string() + (space.empty() ? ":15" : ":21");
        EXPECT_NE(all.find(at), std::string::npos) << at << ": " << all;
    }
    // run says it too, before anything else (here the file also has an error, so nothing runs).
    const std::string bad =
        write("floor_run.toml", twoUsers("[users.A]\nsource = \"headset\"\nheadless_motion = "
                                         "\"missing.bvh\"\n[users.B]\nsource = \"clip\"\nclip = \"" +
                                         kBvh + "01_01.bvh\"\n"));
    const CliRun run = cli({"run", bad, "--headless", "--frames", "1"});
    EXPECT_NE(run.code, 0);
    EXPECT_NE((run.out + run.err).find("headset user 'A' is re-centred"), std::string::npos) << run.out << run.err;
    // Only a headset user, or only clips: nothing to line up.
    const CliRun alone = cli({"validate", write("floor_alone.toml", twoUsers("[users.A]\nsource = \"headset\"\n"))});
    EXPECT_EQ((alone.out + alone.err).find("re-centred"), std::string::npos) << alone.out << alone.err;
}

// ---- CMU rest frames ------------------------------------------------------------------------

TEST(ClipRestFrame, ACmuRestFrameIsSkippedAndSkipFramesOverrides) {
    if (!fs::exists(kBvh + "01_01.bvh")) GTEST_SKIP() << "assimp-testmodels not installed";
    auto raw = avatars::loadBvhFile(kBvh + "01_01.bvh");
    ASSERT_TRUE(raw.isOk()) << raw.message();
    EXPECT_TRUE(avatars::startsWithRestFrame(raw.value()));
    auto boxing = avatars::loadBvhFile(kBvh + "Boxing_Toes.bvh");
    ASSERT_TRUE(boxing.isOk());
    EXPECT_FALSE(avatars::startsWithRestFrame(boxing.value()));  // motion from its first frame

    const size_t frames = raw->frameCount;
    auto detected = avatars::prepareClip(raw.value(), "01_01");
    ASSERT_TRUE(detected.isOk()) << detected.message();
    EXPECT_EQ(detected->skippedFrames, 1u);
    EXPECT_EQ(detected->frameCount, frames - 1);
    // Playback starts at the file's second frame.
    const auto second = raw->frameValues(1);
    const auto first = detected->clip.frameValues(0);
    EXPECT_TRUE(std::equal(second.begin(), second.end(), first.begin()));
    avatars::PrepareOptions none;
    none.skipFrames = 0;
    auto kept = avatars::prepareClip(raw.value(), "01_01", none);
    ASSERT_TRUE(kept.isOk());
    EXPECT_EQ(kept->frameCount, frames);
    avatars::PrepareOptions all;
    all.skipFrames = static_cast<int>(frames);
    auto nothing = avatars::prepareClip(raw.value(), "01_01", all);
    ASSERT_FALSE(nothing.isOk());
    EXPECT_NE(nothing.message().find("leaves none"), std::string::npos) << nothing.message();
}

TEST(ClipRestFrame, TheFloorIgnoresARestFrameLowerThanTheMotion) {
    // A crouched performer: the rest frame stands (feet 0.9 m below the hips), the motion crouches
    // (the hips 0.5 m lower, the legs folded). The floor must come from the motion only.
    std::string bvh =
        "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation "
        "Yrotation\n";
    auto leg = [](const char* side, float x) {
        return std::string(" JOINT ") + side + "UpLeg\n {\n  OFFSET " + std::to_string(x) +
               " 0 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n  JOINT " + side +
               "Leg\n  {\n   OFFSET 0 -45 0\n   CHANNELS 3 Zrotation Xrotation Yrotation\n   JOINT " + side +
               "Foot\n   {\n    OFFSET 0 -45 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n    End Site\n    {\n    "
               " OFFSET 0 0 10\n    }\n   }\n  }\n }\n";
    };
    auto arm = [](const char* side, float x) {
        return std::string("   JOINT ") + side + "Arm\n   {\n    OFFSET " + std::to_string(x) +
               " 10 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n    JOINT " + side +
               "ForeArm\n    {\n     OFFSET " + std::to_string(x * 2) +
               " 0 0\n     CHANNELS 3 Zrotation Xrotation Yrotation\n     JOINT " + side +
               "Hand\n     {\n      OFFSET " + std::to_string(x * 2) +
               " 0 0\n      CHANNELS 3 Zrotation Xrotation Yrotation\n      End Site\n      {\n       OFFSET 5 0 0\n   "
               "   }\n     }\n    }\n   }\n";
    };
    bvh += leg("Left", 10) + leg("Right", -10);
    bvh +=
        " JOINT Spine\n {\n  OFFSET 0 10 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n  JOINT Neck\n  {\n   OFFSET 0 "
        "40 0\n"
        "   CHANNELS 3 Zrotation Xrotation Yrotation\n" +
        arm("Left", 12) + arm("Right", -12) +
        "   JOINT Head\n   {\n    OFFSET 0 10 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n    End Site\n    {\n   "
        "  OFFSET 0 15 0\n    }\n   }\n  }\n }\n}\n";
    // Channels: hips 6, each leg 9, spine 3, neck 3, each arm 9, head 3 = 51.
    auto frame = [](float hipsY, float knee, float jitter) {
        std::string f = "0 " + std::to_string(hipsY) + " 0 0 0 0";
        for (int l = 0; l < 2; ++l)
            f += " 0 " + std::to_string(-knee) + " 0 0 " + std::to_string(2 * knee) + " 0 0 " + std::to_string(-knee) +
                 " 0";
        f += " 0 " + std::to_string(jitter) + " 0 0 0 0";
        for (int a = 0; a < 2; ++a) f += " 0 0 0 0 0 0 0 0 0";
        return f + " 0 0 0\n";
    };
    std::string motion = "MOTION\nFrames: 4\nFrame Time: 0.01\n" + frame(90, 0, 0);  // rest: whole numbers, standing
    for (int i = 0; i < 3; ++i) motion += frame(70.0f + 0.01f * float(i), 60.5f + 0.1f * float(i), 0.25f);
    const std::string path = write("crouch.bvh", bvh + motion);
    auto clip = avatars::loadBvhFile(path);
    ASSERT_TRUE(clip.isOk()) << clip.message();
    ASSERT_TRUE(avatars::startsWithRestFrame(clip.value()));
    avatars::PrepareOptions o;
    o.metresPerUnit = 0.01f;
    o.skipFrames = 0;
    auto withRest = avatars::prepareClip(clip.value(), "crouch", o);
    o.skipFrames = -1;
    auto skipped = avatars::prepareClip(clip.value(), "crouch", o);
    ASSERT_TRUE(withRest.isOk()) << withRest.message();
    ASSERT_TRUE(skipped.isOk()) << skipped.message();
    // The lowest foot of the crouch is well above the rest frame's feet: counting the rest frame
    // would leave the crouching performer floating.
    avatars::FrameScratch scratch;
    std::vector<core::Transform> bones(skipped->layout->jointCount());
    avatars::groundTruthBones(skipped.value(), 0, scratch, bones);
    float lowest = 1e9f;
    for (const char* foot : {"LeftFoot", "RightFoot"})
        lowest = std::min(lowest, bones[*skipped->layout->findJoint(foot)].position.y);
    EXPECT_NEAR(lowest, skipped->soleHeight, 1e-3f);
    EXPECT_GT(withRest->groundShift - skipped->groundShift, 0.1f);
}

// ---- one experiment check ---------------------------------------------------------------------

namespace {

std::set<std::string> errorLines(const std::string& err) {
    std::set<std::string> out;
    std::istringstream in(err);
    for (std::string line; std::getline(in, line);)
        if (line.find(": error: ") != std::string::npos) out.insert(line);
    return out;
}

void expectAgreement(const std::string& file) {
    const CliRun v = cli({"validate", file});
    const CliRun e = cli({"evaluate", file, "--frames", "2", "--csv", (dir() / "agree.csv").string()});
    EXPECT_EQ(v.code == 0, e.code == 0) << file << "\nvalidate:\n" << v.err << "\nevaluate:\n" << e.err;
    EXPECT_EQ(errorLines(v.err), errorLines(e.err)) << file;
}

}  // namespace

TEST(OneExperimentCheck, EvaluateRefusesWhatValidateRefuses) {
    const std::string headset =
        "version = 1\n[poses]\na = \"humanoid\"\n[[converters]]\nname = \"ik\"\ntype = \"ik\"\n"
        "user = \"A\"\noutput = \"a\"\n[users.A]\nsource = \"headset\"\n";
    const std::string zero = write("zero_motion.toml", headset + "headless_motion = \"/dev/zero\"\n");
    const std::string role =
        write("role.toml", headset + "[xr]\ntracker_binds = { waist = \"Waist\", tail = \"Chest\" }\n");
    for (const std::string& file : {zero, role}) {
        const CliRun e = cli({"evaluate", file, "--frames", "2", "--csv", (dir() / "refused.csv").string()});
        EXPECT_EQ(e.code, 1) << file << '\n' << e.out << e.err;
        expectAgreement(file);
    }
    EXPECT_NE(cli({"evaluate", zero, "--frames", "2"}).err.find(zero + ":11:"), std::string::npos);
    EXPECT_NE(cli({"evaluate", role, "--frames", "2"}).err.find("unknown tracker role 'tail'"), std::string::npos);
    // What evaluate does not check it says: an avatar model is only drawn by run.
    centimetreModel();
    const CliRun e =
        cli({"evaluate", write("model.toml", avatarExperiment("pose = \"a\"\nmodel = \"centimetres.glb\"\n")),
             "--frames", "2", "--csv", (dir() / "model.csv").string()});
    EXPECT_EQ(e.code, 0) << e.err;
    EXPECT_NE(e.err.find("evaluate: not checked: avatar models"), std::string::npos) << e.err;
}

TEST(OneExperimentCheck, EvaluateAndValidateAgreeOnEveryExampleAndBadFile) {
    std::vector<std::string> files;
    for (const char* folder : {"/config/experiments", "/config/experiments/network", "/tests/fuzz/corpus/experiment"})
        for (const auto& f : fs::directory_iterator(std::string(POSESYNTH_SOURCE_DIR) + folder))
            if (f.path().extension() == ".toml") files.push_back(f.path().string());
    ASSERT_GT(files.size(), 12u);
    // The bad references of test_cli_bad_input.cpp and this file.
    const std::string clipB =
        "version = 1\n[poses]\na = \"humanoid\"\n[[converters]]\nname = \"ik\"\ntype = \"ik\"\nuser = \"B\"\n"
        "output = \"a\"\n[users.B]\nsource = \"clip\"\nclip = \"";
    files.push_back(write("agree_missing.toml", clipB + "missing.bvh\"\n"));
    files.push_back(write("agree_zero.toml", clipB + "/dev/zero\"\n"));
    files.push_back(write("agree_empty.toml", clipB + write("agree_empty.bvh", "") + "\"\n"));
    files.push_back(write("agree_scale.toml", avatarExperiment("pose = \"a\"\nmodel = \"m.glb\"\nscale = 0\n")));
    files.push_back(
        write("agree_align.toml", twoUsers("[users.A]\nsource = \"clip\"\nclip = \"x.bvh\"\nalign_to = \"A\"\n")));
    for (const std::string& f : files) expectAgreement(f);
}

// `run` goes through the same check before it chooses a runtime: an unknown user of a recording
// as headless_motion is the one error, with no "runtime ... not available" or "wears the
// headset" after it (issue 20).
TEST(OneExperimentCheck, RunStopsAtTheCheckBeforeChoosingARuntime) {
    if (!fs::exists(kBvh + "01_01.bvh")) GTEST_SKIP() << "assimp-testmodels not installed";
    const fs::path work = study_test::workDir("placement_run_check");
    app::RunOptions o;
    o.file = study_test::writeExperiment(work, 90.0).string();
    o.frames = 3;
    o.recordFile = (work / "rec").string();
    app::SessionParts parts;
    parts.input.needsXr = false;
    std::ostringstream recOut, recErr;
    ASSERT_EQ(app::runSession(o, parts, recOut, recErr), app::kExitOk) << recErr.str();
    const std::string file = write("rec_z.toml",
                                   "version = 1\n[poses]\na = \"humanoid\"\n[[converters]]\nname = \"ik\"\n"
                                   "type = \"ik\"\nuser = \"A\"\noutput = \"a\"\n[users.A]\nsource = \"headset\"\n"
                                   "headless_motion = \"" +
                                       (work / "rec").string() + "#Z\"\n");
    const CliRun r = cli({"run", file, "--headless", "--frames", "2"});
    EXPECT_EQ(r.code, 1) << r.out << r.err;
    EXPECT_NE(r.err.find(file + ":11:19: error: user 'A': headless_motion: "), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("no user 'Z' in this recording"), std::string::npos) << r.err;
    EXPECT_EQ(r.err.find("runtime"), std::string::npos) << r.err;
    EXPECT_EQ((r.out + r.err).find("wears the headset"), std::string::npos) << r.out << r.err;
    const CliRun v = cli({"validate", file});
    EXPECT_EQ(errorLines(v.err), errorLines(r.err));
}
