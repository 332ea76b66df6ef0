// Compressed session recordings ([recording] compression = "gzip"): every CSV file as .csv.gz,
// read by the one reader, replayed bit for bit, readable up to the last flush after a SIGKILL.
#include "posesynth/app/pose_csv.hpp"
#include "posesynth/app/recording.hpp"
#include "posesynth/app/replay.hpp"
#include "posesynth/config/experiment.hpp"
#include "posesynth/recording/data_file.hpp"
#include "study_test_support.hpp"

#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>

#include <chrono>
#include <cstring>
#include <sstream>
#include <thread>

using namespace posesynth;
using namespace study_test;

namespace {

fs::path gzipExperiment(const fs::path& dir) {
    const fs::path file = writeExperiment(dir, 600.0);
    writeFile(file, readFile(file) + "[recording]\ncompression = \"gzip\"\n");
    return file;
}

app::RunOptions runOptions(const fs::path& experiment, const fs::path& rec, int frames) {
    app::RunOptions o;
    o.file = experiment.string();
    o.frames = frames;
    o.recordFile = rec.string();
    return o;
}

// Records `frames` frames; the weight change at 20 goes through the parameter path.
fs::path record(const fs::path& experiment, const fs::path& rec, int frames) {
    app::RunOptions o = runOptions(experiment, rec, frames);
    app::SessionParts parts;
    parts.input.needsXr = false;
    parts.onGraph = [](core::Graph&, core::ParameterPath& path) {
        EXPECT_TRUE(
            path.submit({{core::ParameterChange::Kind::Parameter, "mix", "weight/userA/Left Arm", 0.2}}, 20, "test"));
    };
    std::ostringstream out, err;
    EXPECT_EQ(app::runSession(o, parts, out, err), app::kExitOk) << out.str() << err.str();
    return rec;
}

std::string text(const fs::path& file) {
    auto r = recording::readDataFile(file.string());
    EXPECT_TRUE(r) << r.message();
    return r ? r->text : std::string();
}

int replayCsv(const fs::path& rec, const fs::path& csv, std::string& log) {
    app::ReplayOptions o;
    o.dir = rec.string();
    o.csv = csv.string();
    std::ostringstream out, err;
    const int rc = app::replayRecording(o, out, err);
    log = out.str() + err.str();
    return rc;
}

std::string posesBefore(const std::string& csv, uint64_t frames) {
    std::istringstream in(csv);
    std::string line, out;
    std::getline(in, line);
    out = line + "\n";
    while (std::getline(in, line))
        if (!line.empty() && line.find(',') != std::string::npos &&
            std::stoull(line.substr(0, line.find(','))) < frames)
            out += line + "\n";
    return out;
}

}  // namespace

TEST(CompressedRecording, TheExperimentChoosesGzipAndEveryCsvFileIsCompressed) {
    const fs::path dir = workDir("gz_files");
    const fs::path rec = record(gzipExperiment(dir), dir / "rec", 60);
    for (const char* f : {"frames.csv", "rigs.csv", "hands.csv", "params.csv", "poses.csv"}) {
        EXPECT_FALSE(fs::exists(rec / f)) << f;
        ASSERT_TRUE(fs::exists(rec / (std::string(f) + ".gz"))) << f;
        const std::string raw = readFile(rec / (std::string(f) + ".gz"));
        ASSERT_GE(raw.size(), 2u);
        EXPECT_EQ(uint8_t(raw[0]), 0x1f);  // the gzip magic: gzip -dc, pandas and R read it as is
        EXPECT_EQ(uint8_t(raw[1]), 0x8b);
    }
    const std::string meta = readFile(rec / "meta.json");
    EXPECT_NE(meta.find("\"compression\": \"gzip\""), std::string::npos) << meta;
    EXPECT_NE(meta.find("\"poses.csv.gz\""), std::string::npos) << meta;

    auto r = app::readRecording(rec.string());
    ASSERT_TRUE(r) << r.message();
    EXPECT_TRUE(r->damage.empty());
    EXPECT_TRUE(r->complete);
    EXPECT_EQ(r->frames.size(), 60u);
    EXPECT_EQ(r->rigs.size(), 120u);
    EXPECT_EQ(std::count_if(r->changes.begin(), r->changes.end(),
                            [](const app::RecordedChange& c) { return c.origin == "test" && c.frame == 20; }),
              1);
    // Much smaller than the text it holds.
    const std::string poses = text(rec / "poses.csv.gz");
    EXPECT_LT(fs::file_size(rec / "poses.csv.gz") * 3, poses.size());
    // The project's CSV reader reads it too.
    auto table = app::readCsv((rec / "poses.csv.gz").string());
    ASSERT_TRUE(table) << table.message();
    EXPECT_EQ(table->tornRows, 0u);
    EXPECT_EQ(table->rows.size(), 60u * 4u * (65u + 2u));
}

TEST(CompressedRecording, HoldsTheSameRowsAsAPlainRecordingAndReplaysBitForBit) {
    const fs::path dir = workDir("gz_replay");
    const fs::path gz = record(gzipExperiment(dir), dir / "gz", 80);
    const fs::path plainDir = dir / "plain";
    fs::create_directories(plainDir);
    const fs::path plain = record(writeExperiment(plainDir, 600.0), plainDir / "rec", 80);
    // The same text (rigs.csv and frames.csv hold this host's clock, so they are compared as read).
    for (const char* f : {"hands.csv", "params.csv", "poses.csv"})
        EXPECT_TRUE(text(gz / (std::string(f) + ".gz")) == readFile(plain / f)) << f << " differs";
    auto a = app::readRecording(gz.string());
    auto b = app::readRecording(plain.string());
    ASSERT_TRUE(a && b);
    ASSERT_EQ(a->frames.size(), b->frames.size());
    for (size_t i = 0; i < a->frames.size(); ++i) EXPECT_EQ(a->frames[i].timeSeconds, b->frames[i].timeSeconds);
    ASSERT_EQ(a->rigs.size(), b->rigs.size());
    for (size_t i = 0; i < a->rigs.size(); ++i)
        EXPECT_EQ(std::memcmp(&a->rigs[i].sample.rig.points, &b->rigs[i].sample.rig.points,
                              sizeof a->rigs[i].sample.rig.points),
                  0);

    std::string log;
    ASSERT_EQ(replayCsv(gz, dir / "replayed.csv", log), app::kExitOk) << log;
    const std::string recorded = text(gz / "poses.csv.gz");
    ASSERT_GT(recorded.size(), 1000u);
    EXPECT_TRUE(readFile(dir / "replayed.csv") == recorded) << "replayed Poses differ from the recorded ones";
}

TEST(CompressedRecording, ACutStreamDecompressesToExactlyWhatWasFlushed) {
    const fs::path dir = workDir("gz_cut");
    const fs::path file = dir / "rows.csv.gz";
    recording::DataFileWriter w;
    ASSERT_TRUE(w.open(file.string(), recording::Compression::Gzip)) << w.error();
    std::string written = "frame,value\n";
    ASSERT_TRUE(w.write(written));
    std::vector<std::pair<uintmax_t, std::string>> flushed;  // file size after a flush, the text up to it
    for (int chunk = 0; chunk < 8; ++chunk) {
        std::string rows;
        for (int i = 0; i < 3000; ++i) rows += std::to_string(chunk * 3000 + i) + "," + std::to_string(i * 0.37) + "\n";
        ASSERT_TRUE(w.write(rows));
        written += rows;
        ASSERT_TRUE(w.flush());
        flushed.emplace_back(fs::file_size(file), written);
    }
    ASSERT_TRUE(w.close());
    const std::string whole = readFile(file);
    EXPECT_EQ(text(file), written);

    for (const auto& [size, expected] : flushed) {  // cut right after a flush: all of it, nothing more
        writeFile(dir / "cut.csv.gz", whole.substr(0, size_t(size)));
        auto r = recording::readDataFile((dir / "cut.csv.gz").string());
        ASSERT_TRUE(r) << r.message();
        EXPECT_TRUE(r->truncated);
        EXPECT_TRUE(r->note.empty()) << r->note;
        EXPECT_TRUE(r->text == expected) << "cut at " << size;
    }
    for (size_t cut = 30; cut < whole.size(); cut += whole.size() / 37) {  // anywhere: a prefix of the text
        writeFile(dir / "cut.csv.gz", whole.substr(0, cut));
        auto r = recording::readDataFile((dir / "cut.csv.gz").string());
        ASSERT_TRUE(r) << r.message();
        EXPECT_EQ(written.compare(0, r->text.size(), r->text), 0) << "cut at " << cut;
        if (r->text.find('\n') == std::string::npos) continue;  // not even the header yet
        auto table = app::parseCsv(r->text, "cut.csv.gz");
        ASSERT_TRUE(table) << table.message();
        for (const auto& row : table->rows) ASSERT_EQ(row.size(), 2u);
    }
    // Corrupt bytes: the text before them, and a note naming the file.
    std::string corrupt = whole;
    for (size_t i = whole.size() / 2; i < whole.size() / 2 + 64; ++i) corrupt[i] = char(corrupt[i] ^ 0x5a);
    writeFile(dir / "bad.csv.gz", corrupt);
    auto r = recording::readDataFile((dir / "bad.csv.gz").string());
    ASSERT_TRUE(r) << r.message();
    EXPECT_NE(r->note.find("bad.csv.gz: compressed data corrupt"), std::string::npos) << r->note;
    // (Deflate has no check per block: what it decoded before it noticed may hold damaged rows,
    // which the recording reader then reports as rows that do not parse.)
    EXPECT_TRUE(r->truncated);
}

TEST(CompressedRecording, AKilledSessionIsReadUpToItsLastFlushAndReplaysItsWholeFrames) {
    const fs::path dir = workDir("gz_kill");
    const fs::path experiment = gzipExperiment(dir);
    const fs::path rec = dir / "rec";
    const pid_t pid = fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {  // the child records until it is killed
        app::RunOptions o = runOptions(experiment, rec, 2'000'000);
        app::SessionParts parts;
        parts.input.needsXr = false;
        std::ostringstream out, err;
        app::runSession(o, parts, out, err);
        _exit(3);
    }
    // Kill it once frames.csv.gz holds some flushed frames (each flush is half a second apart).
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
    std::error_code ec;
    while (std::chrono::steady_clock::now() < deadline) {
        if (fs::exists(rec / "frames.csv.gz", ec) && text(rec / "frames.csv.gz").size() > 20000) break;
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(230));  // somewhere between two flushes
    kill(pid, SIGKILL);
    int status = 0;
    waitpid(pid, &status, 0);
    ASSERT_TRUE(WIFSIGNALED(status)) << "the recording child ended by itself";

    auto r = app::readRecording(rec.string());
    ASSERT_TRUE(r) << r.message();
    EXPECT_FALSE(r->complete);
    ASSERT_GT(r->frames.size(), 100u);
    auto poses = recording::readDataFile((rec / "poses.csv.gz").string());
    ASSERT_TRUE(poses) << poses.message();
    EXPECT_TRUE(poses->truncated);  // no gzip trailer: the writer never closed it
    const uint64_t frames = r->frames.back().frame + 1;
    std::string log;
    ASSERT_EQ(replayCsv(rec, dir / "replayed.csv", log), app::kExitOk) << log;
    EXPECT_NE(log.find("the recording was not closed"), std::string::npos) << log;
    // Every frame frames.csv.gz lists is whole in poses.csv.gz, and the replay reproduces it.
    EXPECT_TRUE(readFile(dir / "replayed.csv") == posesBefore(poses->text, frames))
        << "replay of the killed recording differs from its poses.csv.gz (" << frames << " frames)";
}

TEST(CompressedRecording, AnUnknownCompressionIsAnErrorAtItsLine) {
    const std::string base = readFile(writeExperiment(workDir("gz_bad"), 90.0));
    auto bad = config::loadExperimentString(base + "[recording]\ncompression = \"zip\"\n", "bad.toml");
    ASSERT_FALSE(bad.ok());
    const size_t line = size_t(std::count(base.begin(), base.end(), '\n')) + 2;
    bool found = false;
    for (const config::Diagnostic& d : bad.diagnostics)
        if (d.message.find("[recording]: unknown compression 'zip'") != std::string::npos) {
            found = true;
            EXPECT_EQ(d.where.line, line);
            EXPECT_NE(d.hint.find("\"none\", \"gzip\""), std::string::npos) << d.hint;
        }
    EXPECT_TRUE(found);
    auto unknown = config::loadExperimentString(base + "[recording]\ncompresion = \"gzip\"\n", "typo.toml");
    EXPECT_FALSE(unknown.ok());
    auto good = config::loadExperimentString(base + "[recording]\ncompression = \"gzip\"\n", "good.toml");
    ASSERT_TRUE(good.ok());
    EXPECT_EQ(good.experiment->recording.compression, config::RecordingSpec::Compression::Gzip);
}
