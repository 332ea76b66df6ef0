// The simulated runtime's motion sources and settings, without OpenXR.
#include "motion.hpp"
#include "settings.hpp"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <utility>

using namespace posesynth;
using xrsim::MotionSource;

namespace {

std::string errorOf(const std::string& text) {
    auto r = MotionSource::parseToml(text, "walk.toml");
    return r ? std::string("(no error)") : r.message();
}

}  // namespace

TEST(XrSimMotion, InterpolatesHoldsAndLoops) {
    auto m = MotionSource::parseToml(R"(version = 1
loop = true
[[device]]
name = "right_foot"
keys = [ { t = 0.0, position = [0, 0, 0] }, { t = 2.0, position = [2, 0, 0], rotation = [0, 0, 90] } ]
[[hand]]
name = "right_hand"
keys = [ { t = 0.0, curl = 0.0 }, { t = 2.0, curl = 1.0 } ]
)",
                                     "m.toml");
    ASSERT_TRUE(m) << m.message();
    EXPECT_TRUE(m->present(core::BindPoint::RightFoot));
    EXPECT_FALSE(m->present(core::BindPoint::Waist));
    EXPECT_TRUE(m->present(core::BindPoint::Head));  // neutral
    EXPECT_NEAR(m->sample(core::BindPoint::Head, 3.0).pose.position.y, 1.6f, 1e-6);
    const auto half = m->sample(core::BindPoint::RightFoot, 1.0);
    EXPECT_NEAR(half.pose.position.x, 1.0f, 1e-6);
    EXPECT_NEAR(core::angleBetween(half.pose.rotation, core::quatFromEulerDegrees({0, 0, 45})), 0.0f, 1e-3);
    // loop = true wraps at the longest track's last key.
    EXPECT_NEAR(m->sample(core::BindPoint::RightFoot, 2.5).pose.position.x, 0.5f, 1e-5);
    EXPECT_NEAR(m->curl(1, 1.0), 0.5f, 1e-6);
    EXPECT_NEAR(m->curl(0, 1.0), xrsim::kRelaxedCurl, 1e-6);
}

TEST(XrSimMotion, InputsInterpolateAndStep) {
    auto m = MotionSource::parseToml(R"(version = 1
[[input]]
name = "left_hand"
keys = [ { t = 0.0, trigger = 0.0, thumbstick = [0, -1] }, { t = 1.0, trigger = 0.5, x = true }, { t = 2.0, squeeze = 1.0 } ]
)",
                                     "m.toml");
    ASSERT_TRUE(m) << m.message();
    const auto a = m->input(0, 0.5);
    EXPECT_NEAR(a.trigger, 0.25f, 1e-6);
    EXPECT_NEAR(a.thumbstickY, -1.0f, 1e-6);  // kept from the previous key
    EXPECT_FALSE(a.x);
    const auto b = m->input(0, 1.5);
    EXPECT_TRUE(b.x);
    EXPECT_NEAR(b.trigger, 0.5f, 1e-6);  // kept
    EXPECT_NEAR(b.squeeze, 0.5f, 1e-6);
    EXPECT_NEAR(m->input(1, 1.0).trigger, 0.0f, 1e-6);  // right: no track
}

TEST(XrSimMotion, ErrorsNameFileLineAndField) {
    EXPECT_EQ(errorOf("version = 2\n"), "walk.toml:1:11: error: motion file: 'version' must be 1, found 2");
    EXPECT_EQ(errorOf("loop = true\n"), "walk.toml:1:1: error: motion file: 'version' is missing\n"
                                        "  hint: the first line: version = 1");
    EXPECT_EQ(errorOf("version = 1\n[[device]]\nname = \"hed\"\nkeys = [ { t = 0.0, position = [0, 1, 0] } ]\n"),
              "walk.toml:3:8: error: device \"hed\": unknown device name\n"
              "  hint: devices: head, left_hand, right_hand, waist, chest, left_foot, right_foot, left_knee, right_knee, "
              "left_elbow, right_elbow, left_shoulder, right_shoulder");
    EXPECT_EQ(errorOf("version = 1\n[[device]]\nname = \"head\"\nkeys = [ { t = 0.0, position = [0, 1, 0] },\n"
                      "  { t = 0.0, position = [0, 1, 0] } ]\n"),
              "walk.toml:5:9: error: device \"head\" key 2: 't' must be greater than the previous key's t (0)\n"
              "  hint: key times increase strictly");
    EXPECT_EQ(errorOf("version = 1\n[[device]]\nname = \"head\"\nkeys = [ { t = 0.0, position = [0, 1] } ]\n"),
              "walk.toml:4:32: error: device \"head\" key 1: 'position' must be [x, y, z] within +-1e6: expected [x, y, z], "
              "found an array of 2");
    EXPECT_EQ(errorOf("version = 1\n[[device]]\nname = \"head\"\nkeys = [ { t = 0.0 } ]\n"),
              "walk.toml:4:10: error: device \"head\" key 1: 'position' is missing\n  hint: position = [x, y, z] in metres");
    EXPECT_EQ(errorOf("version = 1\n[[device]]\nname = \"head\"\n\nkeys = [ { t = 0.0, position = [0, 1, 0], rotation = [0, 0, 0, 0] } ]\n"),
              "walk.toml:5:54: error: device \"head\" key 1: 'rotation' must be Euler degrees [x, y, z] or a quaternion "
              "[w, x, y, z]: the quaternion [w, x, y, z] must not be zero");
    EXPECT_EQ(errorOf("version = 1\n[[device]]\nname = \"head\"\nkeys = [ { t = 0.0, position = [0, 1, 0], colour = 3 } ]\n"),
              "walk.toml:4:43: error: device \"head\" key 1: unknown field 'colour'\n"
              "  hint: fields: \"t\", \"position\", \"rotation\", \"tracked\"");
    EXPECT_EQ(errorOf("version = 1\n[[input]]\nname = \"right_hand\"\nkeys = [ { t = 0.0, trigger = 1.5 } ]\n"),
              "walk.toml:4:31: error: input \"right_hand\" key 1: 'trigger' must be a number in [0, 1], found 1.5");
    EXPECT_EQ(errorOf("version = 1\n[[input]]\nname = \"head\"\nkeys = [ { t = 0.0, trigger = 1 } ]\n"),
              "walk.toml:3:8: error: input \"head\": name must be left_hand or right_hand");
    EXPECT_EQ(errorOf("version = 1\nspeed = 3\n"),
              "walk.toml:2:1: error: motion file: unknown field 'speed'\n"
              "  hint: fields: \"version\", \"loop\", \"bvh\", \"device\", \"input\", \"hand\"");
    // TOML syntax errors keep the parser's line and column.
    EXPECT_EQ(errorOf("version = 1\n[[device]\n").rfind("walk.toml:2:10: error: TOML syntax: ", 0), 0u) << errorOf("version = 1\n[[device]\n");
    auto missing = MotionSource::load("/nonexistent/motion.toml");
    ASSERT_FALSE(missing);
    EXPECT_EQ(missing.message(), "/nonexistent/motion.toml: cannot open the motion file");
    auto unknown = MotionSource::load("motion.fbx");
    ASSERT_FALSE(unknown);
    EXPECT_NE(unknown.message().find("motion.fbx: unknown motion file type"), std::string::npos);
}

TEST(XrSimMotion, BvhClipGivesSixDevicesOnTheFloor) {
    const std::string clip = "/usr/share/assimp/models/BVH/01_01.bvh";
    if (!std::filesystem::exists(clip)) GTEST_SKIP() << clip << " not installed (assimp-testmodels)";
    auto m = MotionSource::load(clip);
    ASSERT_TRUE(m) << m.message();
    for (core::BindPoint d : {core::BindPoint::Head, core::BindPoint::LeftHand, core::BindPoint::RightHand, core::BindPoint::Waist, core::BindPoint::LeftFoot, core::BindPoint::RightFoot})
        EXPECT_TRUE(m->present(d)) << core::snakeName(d);
    EXPECT_FALSE(m->present(core::BindPoint::Chest));
    EXPECT_GT(m->duration(), 1.0);
    for (double t : {0.0, 0.5, 1.0, 5.0}) {
        const auto head = m->sample(core::BindPoint::Head, t);
        const auto foot = m->sample(core::BindPoint::LeftFoot, t);
        EXPECT_TRUE(head.tracked);
        EXPECT_GT(head.pose.position.y, 1.2f) << t;
        EXPECT_LT(head.pose.position.y, 2.0f) << t;
        EXPECT_LT(foot.pose.position.y, 0.4f) << t;
    }
    // Between frames the pose is interpolated: the midpoint of two frames lies between them.
    const double dt = 1.0 / 120.0;
    const auto a = m->sample(core::BindPoint::RightHand, 1.0).pose.position;
    const auto b = m->sample(core::BindPoint::RightHand, 1.0 + dt).pose.position;
    const auto mid = m->sample(core::BindPoint::RightHand, 1.0 + dt / 2).pose.position;
    EXPECT_LT(glm::length(mid - (a + b) * 0.5f), glm::length(b - a) * 0.5f + 1e-5f);
}

TEST(XrSimSettings, EnvironmentAndConfigFile) {
    for (const char* v : {"POSESYNTH_SIM_CONFIG", "POSESYNTH_SIM_MOTION", "POSESYNTH_SIM_FIXED_STEP", "POSESYNTH_SIM_REFRESH_HZ",
                          "POSESYNTH_SIM_RESOLUTION", "POSESYNTH_SIM_INJECT", "POSESYNTH_SIM_FOV", "POSESYNTH_SIM_CAPTURE_EVERY"})
        unsetenv(v);
    const auto dir = std::filesystem::temp_directory_path() / ("xr_sim_settings_" + std::to_string(getpid()));
    std::filesystem::create_directories(dir);
    const auto file = dir / "sim.toml";
    {
        std::ofstream(file) << "motion = \"walk.toml\"\nrefresh_hz = 72\nresolution = \"100x50\"\ninject = [\"exit@10\"]\n";
    }
    setenv("POSESYNTH_SIM_CONFIG", file.c_str(), 1);
    setenv("POSESYNTH_SIM_REFRESH_HZ", "120", 1);  // env wins
    auto s = xrsim::loadSettings();
    ASSERT_TRUE(s) << s.message();
    EXPECT_EQ(s->motion, (dir / "walk.toml").string());
    EXPECT_DOUBLE_EQ(s->refreshHz, 120.0);
    EXPECT_EQ(s->width, 100u);
    EXPECT_EQ(s->height, 50u);
    ASSERT_EQ(s->inject.size(), 1u);
    EXPECT_EQ(s->inject[0].frame, 10u);
    setenv("POSESYNTH_SIM_INJECT", "exit@3, boom@4", 1);
    auto bad = xrsim::loadSettings();
    ASSERT_FALSE(bad);
    EXPECT_EQ(bad.message(), "POSESYNTH_SIM_INJECT: \"boom@4\": unknown kind \"boom\" (exit, loss_pending, instance_loss)");
    unsetenv("POSESYNTH_SIM_INJECT");
    {
        // Read like experiment files: every problem, each at its line and column.
        std::ofstream(file) << "refresh_hz = 72\n\nwidth = 3\nrecover_ms = nan\nfov = [-40, 40, 1e39, -40]\n"
                               "clock = \"sundial\"\nclock_offset_ms = 5000000000\n";
    }
    auto badFile = xrsim::loadSettings();
    ASSERT_FALSE(badFile);
    const std::string& m = badFile.message();
    EXPECT_EQ(m.rfind(file.string() + ":3:1: error: width: unknown key", 0), 0u) << m;
    EXPECT_NE(m.find(file.string() + ":4:1: error: recover_ms: must be a finite number, found nan"), std::string::npos) << m;
    EXPECT_NE(m.find(file.string() + ":5:1: error: fov: expected 4 angles in degrees: element 3"), std::string::npos) << m;
    EXPECT_NE(m.find(file.string() + ":6:1: error: clock: expected \"monotonic\" or \"offset\", got \"sundial\""),
              std::string::npos)
        << m;
    EXPECT_EQ(m.find(file.string() + ":7:"), std::string::npos) << "a whole number of ms is taken as written\n" << m;
    unsetenv("POSESYNTH_SIM_CONFIG");
    unsetenv("POSESYNTH_SIM_REFRESH_HZ");
    std::filesystem::remove_all(dir);
}

// Issue 12: POSESYNTH_SIM_CONFIG naming a device or a directory was read as an empty configuration.
TEST(XrSimSettings, ConfigThatIsNotARegularFileIsAnError) {
    unsetenv("POSESYNTH_SIM_INJECT");
    const auto dir = std::filesystem::temp_directory_path() / ("xr_sim_settings_dir_" + std::to_string(getpid()));
    std::filesystem::create_directories(dir);
    for (const auto& [path, reason] : {std::pair<std::string, std::string>{"/dev/zero", "is not a regular file"},
                                       {dir.string(), "is a directory"}}) {
        setenv("POSESYNTH_SIM_CONFIG", path.c_str(), 1);
        auto s = xrsim::loadSettings();
        ASSERT_FALSE(s) << path;
        EXPECT_NE(s.message().find(path + ": " + reason), std::string::npos) << s.message();
    }
    unsetenv("POSESYNTH_SIM_CONFIG");
    std::filesystem::remove_all(dir);
}

TEST(XrSimMotion, MutatedFilesFailCleanly) {
    const std::string valid = R"(version = 1
loop = false
[[device]]
name = "head"
keys = [ { t = 0.0, position = [0, 1.6, 0], rotation = [1, 0, 0, 0] },
         { t = 1.0, position = [0.1, 1.6, 0], rotation = [0, 30, 0] } ]
[[input]]
name = "right_hand"
keys = [ { t = 0.0, trigger = 0.0, squeeze = 0.0 }, { t = 1.0, trigger = 1.0, thumbstick = [0.5, -0.5] } ]
[[hand]]
name = "left_hand"
keys = [ { t = 0.0, curl = 0.0 }, { t = 1.0, curl = 1.0 } ]
)";
    ASSERT_TRUE(MotionSource::parseToml(valid, "m.toml"));
    const char replacements[] = "0123456789.-+=[]{},\"#\n aetx";
    uint32_t seed = 12345;
    auto next = [&]() { return seed = seed * 1664525u + 1013904223u; };
    int failures = 0;
    for (int i = 0; i < 3000; ++i) {
        std::string text = valid;
        const int edits = 1 + static_cast<int>(next() % 3);
        for (int e = 0; e < edits; ++e) {
            const size_t pos = next() % text.size();
            switch (next() % 3) {
                case 0: text[pos] = replacements[next() % (sizeof(replacements) - 1)]; break;
                case 1: text.erase(pos, 1 + next() % 4); break;
                default: text.insert(pos, 1, replacements[next() % (sizeof(replacements) - 1)]); break;
            }
        }
        auto r = MotionSource::parseToml(text, "m.toml");
        if (r) {
            // Whatever parsed must sample to finite poses.
            for (double t : {0.0, 0.5, 2.0}) {
                const auto s = r->sample(core::BindPoint::Head, t);
                ASSERT_TRUE(core::isFinite(s.pose.position) && core::isFinite(s.pose.rotation)) << text;
            }
            continue;
        }
        ++failures;
        ASSERT_EQ(r.message().rfind("m.toml:", 0), 0u) << r.message();
        const size_t colon = r.message().find(':', 7);
        ASSERT_NE(colon, std::string::npos) << r.message();
        ASSERT_GT(std::stoi(r.message().substr(7, colon - 7)), 0) << r.message();  // a line number
    }
    EXPECT_GT(failures, 1000);  // most mutations are errors, and each named a line
}

TEST(XrSimMotion, ExplicitHandJointsInterpolateAndAimAlongBones) {
    // Key 0: every joint on a line along -Z (1 cm apart); key 1: the same line shifted 10 cm in +X.
    std::string line0, line1;
    for (int j = 0; j < 26; ++j) {
        line0 += (j ? ", " : "") + std::string("[0, 0, ") + std::to_string(-0.01 * j) + "]";
        line1 += (j ? ", " : "") + std::string("[0.1, 0, ") + std::to_string(-0.01 * j) + "]";
    }
    auto m = MotionSource::parseToml("version = 1\n[[hand]]\nname = \"right_hand\"\nkeys = [ { t = 0.0, joints = [" + line0 +
                                         "] }, { t = 1.0, joints = [" + line1 + "] } ]\n",
                                     "h.toml");
    ASSERT_TRUE(m) << m.message();
    std::array<core::Transform, 26> joints;
    std::array<float, 26> radii;
    const core::Transform grip{{1.0f, 2.0f, 3.0f}, core::quatFromEulerDegrees({0, 90, 0})};
    m->handJoints(1, 0.5, grip, joints, radii);
    // Joint 7 (index proximal) in the grip frame is at (0.05, 0, -0.07).
    const core::Vec3 expected = transformPoint(grip, {0.05f, 0.0f, -0.07f});
    EXPECT_LT(glm::length(joints[7].position - expected), 1e-5f);
    // Its -Z points along the bone (grip -Z), so in the world along grip.rotation * -Z.
    const core::Vec3 along = joints[7].rotation * core::Vec3{0, 0, -1};
    EXPECT_LT(glm::length(along - grip.rotation * core::Vec3{0, 0, -1}), 1e-4f);
    EXPECT_GT(radii[7], 0.0f);
    // The left hand has no track: the relaxed procedural hand.
    m->handJoints(0, 0.5, grip, joints, radii);
    std::array<core::Transform, 26> procedural;
    xrsim::proceduralHand(0, xrsim::kRelaxedCurl, grip, procedural, radii);
    EXPECT_LT(glm::length(joints[10].position - procedural[10].position), 1e-6f);

    EXPECT_EQ(errorOf("version = 1\n[[hand]]\nname = \"left_hand\"\nkeys = [ { t = 0.0, joints = [[0, 0, 0]] } ]\n"),
              "walk.toml:4:30: error: hand \"left_hand\" key 1: 'joints' must be 26 positions [x, y, z] (XR_EXT_hand_tracking "
              "order, grip frame), found an array of 1");
    EXPECT_EQ(errorOf("version = 1\n[[hand]]\nname = \"left_hand\"\nkeys = [ { t = 0.0 } ]\n"),
              "walk.toml:4:10: error: hand \"left_hand\" key 1: give curl or joints\n  hint: curl = 0.5 (0 open .. 1 fist)");
}

TEST(XrSimMotion, BvhBodyWithScriptedInputsAndDevices) {
    const std::string clip = "/usr/share/assimp/models/BVH/01_01.bvh";
    if (!std::filesystem::exists(clip)) GTEST_SKIP() << clip << " not installed (assimp-testmodels)";
    auto plain = MotionSource::load(clip);
    ASSERT_TRUE(plain) << plain.message();
    auto m = MotionSource::parseToml("version = 1\nbvh = \"" + clip +
                                         "\"\n[[device]]\nname = \"chest\"\nkeys = [ { t = 0.0, position = [0, 1.3, 0] } ]\n"
                                         "[[input]]\nname = \"right_hand\"\nkeys = [ { t = 0.0, trigger = 1.0 } ]\n",
                                     "combo.toml");
    ASSERT_TRUE(m) << m.message();
    EXPECT_TRUE(m->present(core::BindPoint::Chest));
    EXPECT_TRUE(m->present(core::BindPoint::Waist));
    const auto a = m->sample(core::BindPoint::Head, 2.0).pose.position;
    const auto b = plain->sample(core::BindPoint::Head, 2.0).pose.position;
    EXPECT_EQ(a, b);
    EXPECT_FLOAT_EQ(m->input(1, 2.0).trigger, 1.0f);
    EXPECT_EQ(errorOf("version = 1\nbvh = \"missing.bvh\"\n").rfind("walk.toml:2:7: error: motion file: 'bvh': ", 0), 0u);
}

// Every problem of a file is reported, each at its own line and column, as experiment files do.
TEST(XrSimMotion, EveryErrorIsReportedWithItsLine) {
    const std::string text = R"(version = 1
speed = 3
[[device]]
name = "head"
keys = [ { t = 0.0, position = [0, 1.6] },
         { t = 0.0, position = [0, 1.6, 0], rotation = [1, 2] } ]
[[device]]
name = "hed"
keys = [ { t = 0.0, position = [0, 1, 0] } ]
[[input]]
name = "left_hand"
keys = [ { t = 0.0, trigger = 2.0, a = "yes" } ]
[[hand]]
name = "right_hand"
keys = [ { t = 1.0, curl = 0.5 }, { t = -1.0, curl = 0.5 } ]
)";
    tomlread::Diagnostics d;
    EXPECT_FALSE(MotionSource::parseToml(text, "many.toml", d));
    std::vector<std::string> where;
    for (const tomlread::Diagnostic& e : d.all()) {
        EXPECT_EQ(e.severity, tomlread::Diagnostic::Severity::Error);
        EXPECT_EQ(e.where.file, "many.toml");
        EXPECT_GT(e.where.column, 0) << e.message;
        where.push_back(std::to_string(e.where.line) + ": " + e.message);
    }
    const std::vector<std::string> expected = {
        "2: motion file: unknown field 'speed'",
        "5: device \"head\" key 1: 'position' must be [x, y, z] within +-1e6: expected [x, y, z], found an array of 2",
        "6: device \"head\" key 2: 't' must be greater than the previous key's t (0)",
        "6: device \"head\" key 2: 'rotation' must be Euler degrees [x, y, z] or a quaternion [w, x, y, z]: expected 3 "
        "or 4 numbers, found an array of 2",
        "8: device \"hed\": unknown device name",
        "12: input \"left_hand\" key 1: 'trigger' must be a number in [0, 1], found 2",
        "12: input \"left_hand\" key 1: 'a' must be true or false, found string",
        "15: hand \"right_hand\" key 2: 't' must be a number in [0, 1000000000], found -1",
    };
    EXPECT_EQ(where, expected);
    // The Result form carries all of them, one formatted diagnostic (and its hint) after another.
    const std::string message = errorOf(text);
    for (const char* line : {"walk.toml:2:1: error:", "walk.toml:5:", "walk.toml:6:", "walk.toml:8:", "walk.toml:12:", "walk.toml:15:"})
        EXPECT_NE(message.find(line), std::string::npos) << line << "\n" << message;
}

// `rotation` takes Euler degrees [x, y, z] or a quaternion [w, x, y, z], exactly as experiment files do.
TEST(XrSimMotion, RotationAsEulerAndAsQuaternionGiveTheSameKey) {
    const core::Quat q = core::quatFromEulerDegrees({20.0f, -35.0f, 50.0f});
    const std::string quat = "[" + std::to_string(q.w) + ", " + std::to_string(q.x) + ", " + std::to_string(q.y) + ", " +
                             std::to_string(q.z) + "]";
    auto euler = MotionSource::parseToml("version = 1\n[[device]]\nname = \"waist\"\n"
                                         "keys = [ { t = 0.0, position = [0, 1, 0], rotation = [20, -35, 50] } ]\n",
                                         "e.toml");
    auto quaternion = MotionSource::parseToml("version = 1\n[[device]]\nname = \"waist\"\n"
                                              "keys = [ { t = 0.0, position = [0, 1, 0], rotation = " + quat + " } ]\n",
                                              "q.toml");
    ASSERT_TRUE(euler) << euler.message();
    ASSERT_TRUE(quaternion) << quaternion.message();
    const core::Quat a = euler->sample(core::BindPoint::Waist, 0.0).pose.rotation;
    const core::Quat b = quaternion->sample(core::BindPoint::Waist, 0.0).pose.rotation;
    EXPECT_LT(core::angleBetween(a, q), 1e-3f);
    EXPECT_LT(core::angleBetween(a, b), 1e-3f);
    // A non-unit quaternion is normalised; the identity is the default.
    auto scaled = MotionSource::parseToml("version = 1\n[[device]]\nname = \"waist\"\n"
                                          "keys = [ { t = 0.0, position = [0, 1, 0], rotation = [0, 0, 2, 0] },"
                                          " { t = 1.0, position = [0, 1, 0] } ]\n",
                                          "s.toml");
    ASSERT_TRUE(scaled) << scaled.message();
    EXPECT_LT(core::angleBetween(scaled->sample(core::BindPoint::Waist, 0.0).pose.rotation, core::Quat{0, 0, 1, 0}), 1e-4f);
    EXPECT_LT(core::angleBetween(scaled->sample(core::BindPoint::Waist, 1.0).pose.rotation, core::kIdentityQuat), 1e-6f);
}

// The old `euler` field is refused with what to write instead.
TEST(XrSimMotion, EulerFieldSaysToUseRotation) {
    EXPECT_EQ(errorOf("version = 1\n[[device]]\nname = \"head\"\nkeys = [ { t = 0.0, position = [0, 1, 0], euler = [0, 30, 0] } ]\n"),
              "walk.toml:4:43: error: device \"head\" key 1: 'euler' is not read any more\n"
              "  hint: use rotation = [x, y, z] (Euler degrees)");
}
