// `posesynth export`: a recorded Pose as BVH (round trip through the project's BVH loader), the
// recording as BIDS-Motion (its files, and the BIDS validator when scripts/setup.sh installed it).
#include "posesynth/app/cli.hpp"
#include "posesynth/app/export.hpp"
#include "posesynth/app/pose_csv.hpp"
#include "posesynth/app/recording.hpp"
#include "posesynth/avatars/bvh.hpp"
#include "posesynth/recording/data_file.hpp"
#include "study_test_support.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <map>
#include <sstream>

using namespace posesynth;
using namespace study_test;

namespace {

fs::path record(const fs::path& dir, int frames, bool gzip = false) {
    const fs::path experiment = writeExperiment(dir, 90.0);
    if (gzip) writeFile(experiment, readFile(experiment) + "[recording]\ncompression = \"gzip\"\n");
    app::RunOptions o;
    o.file = experiment.string();
    o.frames = frames;
    o.recordFile = (dir / "rec").string();
    app::SessionParts parts;
    parts.input.needsXr = false;
    parts.onGraph = [](core::Graph&, core::ParameterPath& path) {
        EXPECT_TRUE(
            path.submit({{core::ParameterChange::Kind::Parameter, "mix", "weight/userA/Left Arm", 0.2}}, 20, "test"));
    };
    std::ostringstream out, err;
    EXPECT_EQ(app::runSession(o, parts, out, err), app::kExitOk) << out.str() << err.str();
    return dir / "rec";
}

struct Exported {
    int code = 0;
    std::string out, err;
};

Exported exportRec(const std::vector<std::string>& args) {
    std::vector<const char*> argv{"posesynth", "export"};
    for (const std::string& a : args) argv.push_back(a.c_str());
    std::ostringstream out, err;
    Exported e;
    e.code = app::runCli(int(argv.size()), argv.data(), out, err);
    e.out = out.str();
    e.err = err.str();
    return e;
}

// In double: a float dot product alone is off by 1e-7, which acos turns into 0.05 degrees.
double angleDegrees(const core::Quat& a, const core::Quat& b) {
    const glm::dquat x = glm::normalize(glm::dquat(a.w, a.x, a.y, a.z));
    const glm::dquat y = glm::normalize(glm::dquat(b.w, b.x, b.y, b.z));
    const double d = std::min(1.0, std::abs(glm::dot(x, y)));
    return 2.0 * std::acos(d) * 57.29577951308232;
}

// poses.csv rows of one Pose: (frame, joint) -> {qw qx qy qz px py pz}.
std::map<std::pair<uint64_t, std::string>, std::array<double, 7>> recordedRows(const fs::path& rec,
                                                                               const std::string& pose) {
    auto table = app::readCsv(recording::findDataFile(rec.string(), "poses.csv"));
    EXPECT_TRUE(table) << table.message();
    std::map<std::pair<uint64_t, std::string>, std::array<double, 7>> out;
    if (!table) return out;
    for (const auto& r : table->rows) {
        if (r[2] != pose) continue;
        std::array<double, 7> v{};
        for (size_t k = 0; k < 7; ++k) v[k] = std::stod(r[4 + k]);
        out[{std::stoull(r[0]), r[3]}] = v;
    }
    return out;
}

core::Quat quatOf(const std::array<double, 7>& v) {
    return core::Quat(float(v[0]), float(v[1]), float(v[2]), float(v[3]));
}

}  // namespace

TEST(BvhExport, ARecordedPoseRoundTripsThroughTheBvhLoader) {
    const fs::path dir = workDir("export_bvh");
    const fs::path rec = record(dir, 45);
    const Exported e = exportRec({rec.string(), "--bvh", "late", (dir / "late.bvh").string()});
    ASSERT_EQ(e.code, app::kExitOk) << e.out << e.err;
    EXPECT_NE(e.out.find("45 frames"), std::string::npos) << e.out;

    auto clip = avatars::loadBvhFile((dir / "late.bvh").string());
    ASSERT_TRUE(clip) << clip.message();
    clip->unitsToMetres = 0.01f;  // the export writes centimetres
    ASSERT_EQ(clip->frameCount, 45u);
    EXPECT_NEAR(clip->frameTime, 1.0 / 90.0, 1e-9);
    const core::LayoutPtr layout = core::humanoidLayout();
    const auto rows = recordedRows(rec, "late");
    std::vector<core::Transform> local(clip->joints.size()), world(clip->joints.size());
    double worstAngle = 0.0, worstPosition = 0.0;
    std::string worstJoint;
    for (size_t f = 0; f < clip->frameCount; ++f) {
        clip->localTransforms(f, local);
        clip->worldTransforms(f, world);
        const core::Quat anchor = quatOf(rows.at({f, "@anchor"}));
        for (size_t j = 0; j < layout->jointCount(); ++j) {
            const auto b = clip->findJoint(layout->jointName(j));
            ASSERT_TRUE(b) << layout->jointName(j) << " missing from the BVH";
            const auto& v = rows.at({f, layout->jointName(j)});
            // The root carries the anchor: its BVH rotation is anchor * local.
            const core::Quat want = layout->parent(j) == core::PoseLayout::kRoot ? anchor * quatOf(v) : quatOf(v);
            if (const double a = angleDegrees(local[*b].rotation, want); a > worstAngle) {
                worstAngle = a;
                worstJoint = layout->jointName(j) + " at frame " + std::to_string(f);
            }
            for (int k = 0; k < 3; ++k)
                worstPosition = std::max(worstPosition, std::abs(double(world[*b].position[k]) - v[4 + k]));
        }
    }
    EXPECT_LT(worstAngle, 0.01) << "rotations differ by up to " << worstAngle << " degrees (" << worstJoint << ")";
    EXPECT_LT(worstPosition, 1e-4) << "world positions differ by up to " << worstPosition << " m";
    // The Pose moves: a clip of rest poses would pass the comparison above only if the recording did.
    EXPECT_GT(angleDegrees(quatOf(rows.at({0, "LeftUpperArm"})), quatOf(rows.at({44, "LeftUpperArm"}))), 1.0);
}

TEST(BvhExport, ACompressedRecordingExportsTheSameClip) {
    const fs::path plain = record(workDir("export_bvh_plain"), 20);
    const fs::path gz = record(workDir("export_bvh_gz"), 20, true);
    ASSERT_TRUE(fs::exists(gz / "poses.csv.gz"));
    ASSERT_EQ(exportRec({plain.string(), "--bvh", "fused", (plain.parent_path() / "a.bvh").string()}).code, 0);
    ASSERT_EQ(exportRec({gz.string(), "--bvh", "fused", (gz.parent_path() / "b.bvh").string()}).code, 0);
    const std::string a = readFile(plain.parent_path() / "a.bvh");
    EXPECT_GT(a.size(), 1000u);
    EXPECT_TRUE(a == readFile(gz.parent_path() / "b.bvh"));
}

TEST(BvhExport, BadInputIsAClearError) {
    const fs::path dir = workDir("export_bvh_bad");
    const fs::path rec = record(dir, 5);
    Exported e = exportRec({rec.string(), "--bvh", "nobody", (dir / "x.bvh").string()});
    EXPECT_EQ(e.code, app::kExitFailure);
    EXPECT_NE(e.err.find("no Pose 'nobody' in this recording (Poses: userA, userB, fused, late)"), std::string::npos)
        << e.err;
    e = exportRec({(dir / "missing").string(), "--bvh", "late", (dir / "x.bvh").string()});
    EXPECT_EQ(e.code, app::kExitFailure);
    EXPECT_NE(e.err.find("missing: not a recording folder (no such directory)"), std::string::npos) << e.err;
    e = exportRec({rec.string(), "--bvh", "late", (dir / "no" / "such" / "folder" / "x.bvh").string()});
    EXPECT_EQ(e.code, app::kExitFailure);
    EXPECT_NE(e.err.find("x.bvh: cannot write"), std::string::npos) << e.err;
    e = exportRec({rec.string(), "--bvh", "late"});
    EXPECT_NE(e.code, app::kExitOk);
    e = exportRec({rec.string()});
    EXPECT_EQ(e.code, app::kExitFailure);
    EXPECT_NE(e.err.find("nothing to export"), std::string::npos) << e.err;
}

TEST(BidsExport, EveryUserIsAParticipantWithOneTrackingSystem) {
    const fs::path dir = workDir("export_bids");
    const fs::path rec = record(dir, 30);
    const fs::path out = dir / "bids";
    const Exported e = exportRec({rec.string(), "--bids", out.string(), "--task", "coembodiment", "--session", "1"});
    ASSERT_EQ(e.code, app::kExitOk) << e.out << e.err;
    for (const char* f : {"dataset_description.json", "participants.tsv", "README"})
        EXPECT_TRUE(fs::exists(out / f)) << f;
    EXPECT_EQ(readFile(out / "participants.tsv"), "participant_id\nsub-A\nsub-B\n");
    const fs::path motion = out / "sub-A" / "ses-1" / "motion";
    const std::string stem = "sub-A_ses-1_task-coembodiment";
    const std::string channels = readFile(motion / (stem + "_tracksys-rig_channels.tsv"));
    const std::string samples = readFile(motion / (stem + "_tracksys-rig_motion.tsv"));
    ASSERT_FALSE(channels.empty());
    ASSERT_FALSE(samples.empty());
    // A clip user has HMD and both hands: 3 POS + 4 ORNT each, then the latency.
    EXPECT_EQ(channels.substr(0, channels.find('\n')), "name\tcomponent\ttype\ttracked_point\tunits\treference_frame");
    EXPECT_NE(channels.find("hmd_x\tx\tPOS\thmd\tm\tglobal\n"), std::string::npos) << channels;
    EXPECT_NE(channels.find("left_hand_quat_w\tquat_w\tORNT\tleft_hand\tn/a\tglobal\n"), std::string::npos);
    EXPECT_NE(channels.find("latency\tn/a\tLATENCY\tn/a\ts\tn/a\n"), std::string::npos);
    const size_t channelCount = size_t(std::count(channels.begin(), channels.end(), '\n')) - 1;
    EXPECT_EQ(channelCount, 3u * 7u + 1u);
    std::istringstream lines(samples);
    std::string line;
    size_t rows = 0;
    auto r = app::readRecording(rec.string());
    ASSERT_TRUE(r);
    while (std::getline(lines, line)) {
        EXPECT_EQ(size_t(std::count(line.begin(), line.end(), '\t')) + 1, channelCount) << line;
        if (rows == 10) {  // the HMD position of frame 10, exactly as recorded
            std::ostringstream hmd;
            const core::Vec3 p = r->rigs[20].sample.rig.points[size_t(core::BindPoint::Head)].pose.position;
            ASSERT_EQ(r->rigs[20].frame, 10u);
            ASSERT_EQ(r->rigs[20].user, 0u);
            EXPECT_EQ(std::stof(line.substr(0, line.find('\t'))), p.x);
        }
        ++rows;
    }
    EXPECT_EQ(rows, 30u);  // no header row: one row per frame
    const auto meta = nlohmann::json::parse(readFile(motion / (stem + "_tracksys-rig_motion.json")));
    EXPECT_EQ(meta["TaskName"], "coembodiment");
    EXPECT_DOUBLE_EQ(meta["SamplingFrequency"].get<double>(), 90.0);
    EXPECT_EQ(meta["LATENCYChannelCount"], 1);
    // The weight change at frame 20 is an event at the time of frame 20.
    const std::string events = readFile(motion / (stem + "_events.tsv"));
    EXPECT_NE(events.find("\t0\tparameter\tmix\tweight/userA/Left Arm\t0.2\ttest\tn/a\n"), std::string::npos) << events;
    std::ostringstream onset;
    onset << r->frames[20].timeSeconds - r->frames[0].timeSeconds;
    EXPECT_EQ(events.substr(events.find('\n') + 1, onset.str().size()), onset.str()) << events;

    // Nothing is overwritten: a second export into the same folder refuses.
    const Exported again =
        exportRec({rec.string(), "--bids", out.string(), "--task", "coembodiment", "--session", "1"});
    EXPECT_EQ(again.code, app::kExitFailure);
    EXPECT_NE(again.err.find("exists already; not overwritten"), std::string::npos) << again.err;
    const Exported badTask = exportRec({rec.string(), "--bids", (dir / "b2").string(), "--task", "co-embodiment"});
    EXPECT_EQ(badTask.code, app::kExitFailure);
    EXPECT_NE(badTask.err.find("--task 'co-embodiment': a BIDS label has letters and digits only"), std::string::npos);
}

TEST(BidsExport, PassesTheBidsValidator) {
    const fs::path validator =
        fs::path(POSESYNTH_SOURCE_DIR) / "build-tools" / "bids-validator" / "node_modules" / ".bin" / "bids-validator";
    if (!fs::exists(validator))
        GTEST_SKIP() << "SKIPPED: the BIDS validator is not installed (" << validator.string()
                     << "); scripts/setup.sh installs it";
    const fs::path dir = workDir("export_bids_validator");
    const fs::path rec = record(dir, 30, true);
    const fs::path out = dir / "bids";
    const Exported e = exportRec({rec.string(), "--bids", out.string()});
    ASSERT_EQ(e.code, app::kExitOk) << e.out << e.err;
    const fs::path log = dir / "validator.txt";
    const std::string command =
        "'" + validator.string() + "' --verbose '" + out.string() + "' > '" + log.string() + "' 2>&1";
    const int rc = std::system(command.c_str());
    const std::string report = readFile(log);
    std::cout << report;
    EXPECT_EQ(rc, 0) << report;
    EXPECT_EQ(report.find("[ERR]"), std::string::npos) << report;
}
