// Session recordings: written by the frame loop (in-process, clip users, no OpenXR), read back,
// replayed through the same graph bit for bit; torn, corrupt and newer recordings.
#include "posesynth/app/pose_csv.hpp"
#include "posesynth/app/recording.hpp"
#include "posesynth/app/replay.hpp"
#include "study_test_support.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <sstream>

using namespace posesynth;
using namespace study_test;

namespace {

// Records `frames` frames of the test experiment; a weight change at 40, the delay off at 60 and
// on again at 80 go through the parameter path as a panel would send them.
fs::path recordSession(const std::string& name, int frames = 120) {
    const fs::path dir = workDir(name);
    app::RunOptions o;
    o.file = writeExperiment(dir, 600.0).string();
    o.frames = frames;
    o.recordFile = (dir / "rec").string();
    app::SessionParts parts;
    parts.input.needsXr = false;
    parts.onGraph = [](core::Graph&, core::ParameterPath& path) {
        using K = core::ParameterChange::Kind;
        EXPECT_TRUE(path.submit(
            {{K::Parameter, "mix", "weight/userA/Left Arm", 0.1}, {K::Parameter, "mix", "weight/userB/Left Arm", 0.9}},
            40, "test"));
        EXPECT_TRUE(path.submit({{K::Enable, "lag", "", 0.0}}, 60, "test"));
        EXPECT_TRUE(path.submit({{K::Enable, "lag", "", 1.0}, {K::Parameter, "lag", "ms", 120.0}}, 80, "test"));
    };
    std::ostringstream out, err;
    EXPECT_EQ(app::runSession(o, parts, out, err), app::kExitOk) << out.str() << err.str();
    return dir / "rec";
}

int replayCsv(const fs::path& rec, const fs::path& csv, std::string* output = nullptr,
              const std::string& experiment = {}) {
    app::ReplayOptions o;
    o.dir = rec.string();
    o.csv = csv.string();
    o.experiment = experiment;
    std::ostringstream out, err;
    const int rc = app::replayRecording(o, out, err);
    if (output) *output = out.str() + err.str();
    return rc;
}

size_t countLines(const std::string& text) {
    return size_t(std::count(text.begin(), text.end(), '\n'));
}

// The rows of poses.csv whose frame is below `frames`, with the header.
std::string posesBefore(const std::string& csv, uint64_t frames) {
    std::istringstream in(csv);
    std::string line, out;
    std::getline(in, line);
    out = line + "\n";
    while (std::getline(in, line))
        if (std::stoull(line.substr(0, line.find(','))) < frames) out += line + "\n";
    return out;
}

}  // namespace

TEST(Recording, FolderHoldsEveryRigSampleChangeAndPoseOfTheRun) {
    const fs::path rec = recordSession("contents");
    for (const char* f : {"meta.json", "frames.csv", "rigs.csv", "hands.csv", "params.csv", "poses.csv"})
        EXPECT_TRUE(fs::exists(rec / f)) << f;
    auto r = app::readRecording(rec.string());
    ASSERT_TRUE(r) << r.message();
    EXPECT_TRUE(r->damage.empty());
    EXPECT_TRUE(r->complete);
    EXPECT_EQ(r->formatVersion, app::kRecordingFormatVersion);
    EXPECT_EQ(r->users, (std::vector<std::string>{"A", "B"}));
    ASSERT_EQ(r->frames.size(), 120u);
    EXPECT_EQ(r->rigs.size(), 240u);  // both users, every frame
    EXPECT_NE(r->experimentText.find("name = \"study test\""), std::string::npos);
    size_t tests = 0;
    for (const app::RecordedChange& c : r->changes)
        if (c.origin == "test") {
            ++tests;
            EXPECT_TRUE(c.frame == 40 || c.frame == 60 || c.frame == 80) << c.frame;
        }
    EXPECT_EQ(tests, 5u);
    // A snapshot of every parameter at the first frame, so a recording started mid-session replays.
    const auto snap = std::count_if(r->changes.begin(), r->changes.end(), [](const app::RecordedChange& c) {
        return c.origin == "snapshot" && c.converter == "mix" && c.name == "weight/userA/Spine" && c.value > 0.69 &&
               c.value < 0.71;
    });
    EXPECT_EQ(snap, 1);
    EXPECT_EQ(countLines(readFile(rec / "poses.csv")), 1 + 120u * 4u * (65u + 2u));
}

TEST(Recording, ReplayThroughTheSameGraphReproducesThePosesBitForBit) {
    const fs::path rec = recordSession("bitexact");
    const fs::path out = rec.parent_path() / "replayed.csv";
    std::string log;
    ASSERT_EQ(replayCsv(rec, out, &log), app::kExitOk) << log;
    const std::string recorded = readFile(rec / "poses.csv");
    ASSERT_FALSE(recorded.empty());
    EXPECT_TRUE(recorded == readFile(out)) << "replayed Poses differ from the recorded ones";

    // The recorded changes drive the replay: without them the Poses after frame 40 differ.
    const fs::path bare = rec.parent_path() / "bare";
    fs::copy(rec, bare);
    std::istringstream in(readFile(rec / "params.csv"));
    std::string line, kept;
    while (std::getline(in, line))
        if (line.find(",test,") == std::string::npos) kept += line + "\n";
    writeFile(bare / "params.csv", kept);
    ASSERT_EQ(replayCsv(bare, rec.parent_path() / "bare.csv", &log), app::kExitOk) << log;
    const std::string unchanged = readFile(rec.parent_path() / "bare.csv");
    EXPECT_EQ(posesBefore(unchanged, 40), posesBefore(recorded, 40));
    EXPECT_NE(unchanged, recorded);
}

TEST(Recording, ReplayOfAChangedExperimentUsesItsOwnWeights) {
    const fs::path rec = recordSession("changed", 60);
    std::string text = readFile(rec.parent_path() / "study.toml");
    text.replace(text.find("userA = 0.7, userB = 0.3"), 24, "userA = 0.0, userB = 1.0");
    writeFile(rec.parent_path() / "changed.toml", text);
    std::string log;
    ASSERT_EQ(replayCsv(rec, rec.parent_path() / "changed.csv", &log, (rec.parent_path() / "changed.toml").string()),
              app::kExitOk)
        << log;
    EXPECT_NE(readFile(rec.parent_path() / "changed.csv"), readFile(rec / "poses.csv"));
}

TEST(Recording, FloatsRoundTripExactly) {
    const fs::path dir = workDir("floats");
    auto loaded = config::loadExperimentFile(writeExperiment(dir, 90.0).string());
    ASSERT_TRUE(loaded.ok());
    app::RecordingSetup setup;
    setup.experiment = &*loaded.experiment;
    setup.users = {"A", "B"};
    auto w = app::RecordingWriter::open((dir / "rec").string(), setup);
    ASSERT_TRUE(w) << w.message();
    core::RigSample s;
    s.rig.sampleTime = 0.1 + 1e-17 * 3;
    s.hostTimeNs = 1234567890123456789;
    s.rig.set(core::BindPoint::Head, {{0.1f, 1.0f / 3.0f, -1e-38f}, core::Quat(0.70710677f, 0.0f, 0.70710677f, 1e-7f)});
    s.rig[core::BindPoint::Waist].positionValid = true;  // flags kept one by one
    s.rig.controllers[1].trigger = 0.123456789f;
    s.rig.controllers[1].primaryButton = true;
    s.rig.hands[0].valid = true;
    s.rig.hands[0].joints[25].position = {3.4028235e38f, 1.17549435e-38f, 7.0f};
    w.value()->rig(0, 1, s);
    w.value()->endFrame({0.0, 0}, 0);
    ASSERT_TRUE(w.value()->close());
    auto r = app::readRecording((dir / "rec").string());
    ASSERT_TRUE(r) << r.message();
    ASSERT_EQ(r->rigs.size(), 1u);
    const core::RigSample& back = r->rigs[0].sample;
    EXPECT_EQ(r->rigs[0].user, 1u);
    EXPECT_EQ(back.rig.sampleTime, s.rig.sampleTime);
    EXPECT_EQ(back.hostTimeNs, s.hostTimeNs);
    EXPECT_EQ(std::memcmp(&back.rig.points, &s.rig.points, sizeof s.rig.points), 0);
    EXPECT_EQ(std::memcmp(&back.rig.controllers, &s.rig.controllers, sizeof s.rig.controllers), 0);
    EXPECT_TRUE(back.rig.hands[0].valid);
    EXPECT_FALSE(back.rig.hands[1].valid);
    EXPECT_EQ(std::memcmp(&back.rig.hands[0].joints, &s.rig.hands[0].joints, sizeof s.rig.hands[0].joints), 0);
}

TEST(Recording, CsvFieldsAreQuotedPerRfc4180) {
    std::vector<std::string> fields;
    const std::string row =
        "1," + app::csvField("a,b") + "," + app::csvField("say \"hi\"") + ",," + app::csvField("x\ny");
    ASSERT_TRUE(app::splitCsvRow(row, fields));
    EXPECT_EQ(fields, (std::vector<std::string>{"1", "a,b", "say \"hi\"", "", "x\ny"}));
    EXPECT_EQ(app::csvField("plain"), "plain");
    EXPECT_FALSE(app::splitCsvRow("1,\"open", fields));
}

TEST(Recording, ATornLastRowIsReadUpToTheDamageAndTheWholeFramesReplay) {
    const fs::path rec = recordSession("torn");
    // Cut rigs.csv in the middle of a row, as a crash between two writes would.
    const std::string rigs = readFile(rec / "rigs.csv");
    size_t cut = 0;
    for (int i = 0; i < 101; ++i) cut = rigs.find('\n', cut) + 1;  // header + 100 rows = frame 49 whole
    writeFile(rec / "rigs.csv", rigs.substr(0, cut + 40));
    auto r = app::readRecording(rec.string());
    ASSERT_TRUE(r) << r.message();
    ASSERT_EQ(r->damage.size(), 1u);
    EXPECT_NE(r->damage[0].find("rigs.csv:102: incomplete last row"), std::string::npos) << r->damage[0];
    // The frame the damaged file ended in is not trusted: frames 0..48 remain.
    EXPECT_EQ(r->frames.size(), 49u);
    std::string log;
    const fs::path out = rec.parent_path() / "torn.csv";
    ASSERT_EQ(replayCsv(rec, out, &log), app::kExitOk) << log;
    EXPECT_NE(log.find("rigs.csv:102"), std::string::npos) << log;
    EXPECT_EQ(readFile(out), posesBefore(readFile(rec / "poses.csv"), 49));
}

TEST(Recording, ACorruptRowEndsThatFileThereAndSaysWhere) {
    const fs::path rec = recordSession("corrupt", 60);
    std::string rigs = readFile(rec / "rigs.csv");
    size_t at = 0;
    for (int i = 0; i < 40; ++i) at = rigs.find('\n', at) + 1;  // line 41: frame 19, user B
    const size_t field = rigs.find(
        ',', rigs.find(',', rigs.find(',', rigs.find(',', rigs.find(',', rigs.find(',', at) + 1) + 1) + 1) + 1) + 1);
    rigs.replace(field + 1, 3, "abc");  // inside hmd_px
    writeFile(rec / "rigs.csv", rigs);
    auto r = app::readRecording(rec.string());
    ASSERT_TRUE(r) << r.message();
    ASSERT_EQ(r->damage.size(), 1u);
    EXPECT_NE(r->damage[0].find("rigs.csv:41: bad value in the columns of bind 'HMD'"), std::string::npos)
        << r->damage[0];
    EXPECT_EQ(r->frames.size(), 19u);
}

TEST(Recording, ANewerFormatVersionOrMissingFilesAreClearErrors) {
    const fs::path rec = recordSession("version", 10);
    std::string log;
    const std::string meta = readFile(rec / "meta.json");
    std::string newer = meta;
    newer.replace(newer.find("\"format_version\": 1"), 19, "\"format_version\": 7");
    writeFile(rec / "meta.json", newer);
    EXPECT_EQ(replayCsv(rec, rec.parent_path() / "x.csv", &log), app::kExitFailure);
    EXPECT_NE(log.find("recording format version 7 is newer than this PoseSynth reads (1)"), std::string::npos) << log;

    writeFile(rec / "meta.json", meta);
    fs::remove(rec / "rigs.csv");
    EXPECT_EQ(replayCsv(rec, rec.parent_path() / "x.csv", &log), app::kExitFailure);
    EXPECT_NE(log.find("rigs.csv: missing or unreadable"), std::string::npos) << log;

    fs::remove(rec / "meta.json");
    EXPECT_EQ(replayCsv(rec, rec.parent_path() / "x.csv", &log), app::kExitFailure);
    EXPECT_NE(log.find("meta.json: missing; not a PoseSynth recording"), std::string::npos) << log;

    EXPECT_EQ(replayCsv(rec.parent_path() / "nowhere", rec.parent_path() / "x.csv", &log), app::kExitFailure);
    EXPECT_NE(log.find("no such directory"), std::string::npos) << log;
}

TEST(Recording, AFolderHoldingARecordingIsNotOverwritten) {
    const fs::path rec = recordSession("twice", 5);
    app::RunOptions o;
    o.file = (rec.parent_path() / "study.toml").string();
    o.frames = 5;
    o.recordFile = rec.string();
    app::SessionParts parts;
    parts.input.needsXr = false;
    std::ostringstream out, err;
    EXPECT_EQ(app::runSession(o, parts, out, err), app::kExitFailure);
    EXPECT_NE(err.str().find("holds a recording already"), std::string::npos) << err.str();
}
