// `posesynth study` through the real binary on the simulated runtime and lavapipe: a study of
// 2 blocks x 3 conditions x 2 trials with a questionnaire after each block (tests/e2e/study_2x3x2.toml),
// answered by the scripted controller input of config/experiments/study/scripted_answers.toml.
// Participants 1-6 take the six rows of the balanced Latin square; a run killed with SIGKILL in
// the middle is finished by --resume with every trial exactly once; the folder refuses what would
// overwrite or mix data.
#include "../support/test_files.hpp"
#include "posesynth/render/image_io.hpp"

#include "../support/child_process.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace fs = std::filesystem;
namespace render = posesynth::render;

using posesynth::test::readFile;

namespace {

const std::string kBinary = POSESYNTH_BINARY;
const std::string kStudy = std::string(POSESYNTH_SOURCE_DIR) + "/tests/e2e/study_2x3x2.toml";
// One trial and a three-item questionnaire, for the panel in the eye captures and the pointer ray.
const std::string kPanelStudy = std::string(POSESYNTH_SOURCE_DIR) + "/tests/e2e/study_panel.toml";
// Small eye images: the test is about the protocol, not the pixels.
const std::vector<std::string> kEnv{"POSESYNTH_SIM_RESOLUTION=160x160"};

fs::path freshDir(const std::string& name) {
    return posesynth::test::freshDir(POSESYNTH_TEST_WORK_DIR, name);
}

pid_t spawn(const std::vector<std::string>& args, const fs::path& log, const std::vector<std::string>& env = kEnv) {
    return posesynth::testing::spawnLogged(kBinary, args, log, env);
}

int waitFor(pid_t pid, int timeoutSeconds) {
    return posesynth::testing::waitFor(pid, timeoutSeconds, 10);
}

std::pair<int, std::string> run(const std::vector<std::string>& args, const fs::path& log,
                                const std::vector<std::string>& env = kEnv) {
    const pid_t pid = spawn(args, log, env);
    if (pid < 0) return {-1, "spawn failed"};
    const int rc = waitFor(pid, 240);
    return {rc, readFile(log)};
}

std::vector<std::string> study(const fs::path& out, const std::string& participant, const std::string& file = kStudy) {
    return {"study", file, "--participant", participant, "--headless", "--out", out.string()};
}

// A CSV file of the study (no quoted fields with commas in these columns) as header -> values rows.
std::vector<std::map<std::string, std::string>> readCsv(const fs::path& p) {
    std::vector<std::map<std::string, std::string>> rows;
    std::istringstream in(readFile(p));
    std::string line;
    std::vector<std::string> header;
    while (std::getline(in, line)) {
        std::vector<std::string> fields;
        std::string field;
        std::istringstream l(line);
        while (std::getline(l, field, ',')) fields.push_back(field);
        if (header.empty()) {
            header = fields;
            continue;
        }
        std::map<std::string, std::string> row;
        for (size_t i = 0; i < header.size() && i < fields.size(); ++i) row[header[i]] = fields[i];
        rows.push_back(row);
    }
    return rows;
}

size_t dataRows(const fs::path& p) {
    const std::string text = readFile(p);
    const size_t lines = size_t(std::count(text.begin(), text.end(), '\n'));
    return lines > 0 ? lines - 1 : 0;
}

// Williams' design for 3 conditions, written out: rows 1-3 and their mirror images.
const std::vector<std::vector<std::string>> kLatinRows{
    {"w25", "w50", "w75"}, {"w50", "w75", "w25"}, {"w75", "w25", "w50"},
    {"w75", "w50", "w25"}, {"w25", "w75", "w50"}, {"w50", "w25", "w75"},
};

// What the script answers every item (its comment says why): likert 5, vas 60, choice 3, number 6.
const std::map<std::string, std::string> kScripted{{"agency", "5"}, {"own", "60"}, {"lead", "3"}, {"count", "6"}};

void expectAnswersOfTheScript(const fs::path& dir) {
    const auto answers = readCsv(dir / "answers.csv");
    ASSERT_EQ(answers.size(), 8u) << "4 items after each of the 2 blocks";
    for (size_t i = 0; i < answers.size(); ++i) {
        const auto& a = answers[i];
        EXPECT_EQ(a.at("plan_index"), i < 4 ? "5" : "11") << "after the block's last trial";
        EXPECT_EQ(a.at("block"), i < 4 ? "1" : "2");
        EXPECT_EQ(a.at("value"), kScripted.at(a.at("item"))) << a.at("item");
        EXPECT_GT(std::stod(a.at("response_time_s")), 0.1);
        EXPECT_LT(std::stod(a.at("response_time_s")), 1.0);
        EXPECT_GT(std::stoul(a.at("answered_frame")), std::stoul(a.at("shown_frame")));
    }
    EXPECT_EQ(answers[2].at("label"), "both");
}

int freePort() {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
    socklen_t len = sizeof a;
    ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
    ::close(fd);
    return ntohs(a.sin_port);
}

// One JSON-RPC call on a fresh connection; null when nobody answers.
nlohmann::json call(int port, const std::string& method, const std::string& token) {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(uint16_t(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    nlohmann::json out = nullptr;
    if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0) {
        const std::string line =
            nlohmann::json{{"jsonrpc", "2.0"}, {"id", 1}, {"method", method}, {"params", {{"token", token}}}}.dump() +
            "\n";
        ::send(fd, line.data(), line.size(), MSG_NOSIGNAL);
        std::string buf;
        char tmp[4096];
        pollfd p{fd, POLLIN, 0};
        while (buf.find('\n') == std::string::npos && ::poll(&p, 1, 3000) > 0) {
            const ssize_t n = ::recv(fd, tmp, sizeof tmp, 0);
            if (n <= 0) break;
            buf.append(tmp, size_t(n));
        }
        if (buf.find('\n') != std::string::npos) out = nlohmann::json::parse(buf.substr(0, buf.find('\n')));
    }
    ::close(fd);
    return out;
}

}  // namespace

TEST(StudyRunner, TheControlApiPausesRepeatsAndSkipsTrialsAndEachIsLogged) {
    const fs::path out = freshDir("study_api");
    const fs::path token = out / "token.txt";
    std::ofstream(token) << "s3cret\n";
    const int port = freePort();
    auto args = study(out, "5");
    args.insert(args.end(), {"--realtime", "--control-port", std::to_string(port), "--control-token", token.string()});
    const pid_t pid = spawn(args, out / "log.txt");
    ASSERT_GT(pid, 0);
    nlohmann::json status = nullptr;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (std::chrono::steady_clock::now() < deadline) {
        status = call(port, "study.status", "s3cret");
        if (status.is_object() && status.contains("result") && status["result"]["trial"] == 2) break;
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    ASSERT_TRUE(status.is_object() && status.contains("result")) << status.dump() << readFile(out / "log.txt");
    EXPECT_EQ(status["result"]["participant"], "5");
    EXPECT_EQ(status["result"]["trials"], 12);
    EXPECT_EQ(status["result"]["block"], "B1");
    const auto paused = call(port, "study.pause", "s3cret");
    EXPECT_EQ(paused["result"]["accepted"], "pause") << paused.dump();
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    EXPECT_EQ(call(port, "study.status", "s3cret")["result"]["paused"], true);
    EXPECT_EQ(call(port, "study.unpause", "s3cret")["result"]["accepted"], "unpause");
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    EXPECT_EQ(call(port, "study.repeat", "s3cret")["result"]["accepted"], "repeat");
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    EXPECT_EQ(call(port, "study.skip", "s3cret")["result"]["accepted"], "skip");
    const auto bogus = call(port, "study.bogus", "s3cret");
    EXPECT_EQ(bogus["error"]["code"], -32006) << bogus.dump();
    EXPECT_NE(bogus["error"]["message"].get<std::string>().find("study.skip"), std::string::npos);
    ASSERT_EQ(waitFor(pid, 120), 0) << readFile(out / "log.txt");

    const fs::path dir = out / "sub-5" / "ses-1";
    const auto trials = readCsv(dir / "trials.csv");
    ASSERT_EQ(trials.size(), 12u);
    std::map<std::string, int> seen;
    int skipped = 0;
    for (const auto& t : trials) {
        ++seen[t.at("plan_index")];
        skipped += t.at("ended") == "skipped";
    }
    EXPECT_EQ(seen.size(), 12u) << "every trial once, the skipped one too";
    EXPECT_EQ(skipped, 1);
    const std::string events = readFile(dir / "events.csv");
    for (const char* e : {",pause,", ",unpause,", ",repeat,", ",skip,"})
        EXPECT_NE(events.find(e), std::string::npos) << e;
    // ... and in the recording, as trial events.
    const std::string params = readFile(dir / "recording" / "params.csv");
    for (const char* e : {"study.pause", "study.repeat", "study.skip"})
        EXPECT_NE(params.find(e), std::string::npos) << e;
}

TEST(StudyRunner, ParticipantsOneToSixTakeEachLatinRowOnceAndTheScriptedAnswersAreRecorded) {
    const fs::path out = freshDir("study_latin");
    std::set<std::vector<std::string>> orders;
    for (int p = 1; p <= 6; ++p) {
        SCOPED_TRACE("participant " + std::to_string(p));
        const auto [rc, log] = run(study(out, std::to_string(p)), out / ("log" + std::to_string(p) + ".txt"));
        ASSERT_EQ(rc, 0) << log;
        EXPECT_NE(log.find("ended by study finished"), std::string::npos) << log;
        const fs::path dir = out / ("sub-" + std::to_string(p)) / "ses-1";
        const auto trials = readCsv(dir / "trials.csv");
        ASSERT_EQ(trials.size(), 12u) << readFile(dir / "trials.csv");
        std::vector<std::string> order;
        for (size_t i = 0; i < trials.size(); ++i) {
            const auto& t = trials[i];
            EXPECT_EQ(t.at("participant"), std::to_string(p));
            EXPECT_EQ(t.at("session"), "1");
            EXPECT_EQ(t.at("plan_index"), std::to_string(i));
            EXPECT_EQ(t.at("block"), i < 6 ? "1" : "2");
            EXPECT_EQ(t.at("trial"), std::to_string(i % 6 + 1));
            EXPECT_EQ(t.at("ended"), "duration");
            // Each block runs the participant's row, two trials per condition.
            EXPECT_EQ(t.at("condition"), kLatinRows[size_t(p - 1)][(i % 6) / 2]) << i;
            const std::string a = t.at("condition") == "w25" ? "0.25" : t.at("condition") == "w50" ? "0.5" : "0.75";
            EXPECT_NE(t.at("parameters").find("mix.weight/userA/Spine=" + a), std::string::npos) << t.at("parameters");
            const double length = std::stod(t.at("end_time_s")) - std::stod(t.at("start_time_s"));
            EXPECT_GE(length, 0.25);
            EXPECT_LT(length, 0.3);
            order.push_back(t.at("condition"));
        }
        orders.insert(order);
        expectAnswersOfTheScript(dir);
        const auto protocol = nlohmann::json::parse(readFile(dir / "protocol.json"));
        EXPECT_EQ(protocol["latin_row"], p);
        EXPECT_EQ(protocol["protocol"]["trials"].size(), 12u);
        EXPECT_EQ(protocol["protocol_hash"].get<std::string>().size(), 16u);
        // The condition changes went through the parameter path into the recording, as did the trial events.
        const std::string params = readFile(dir / "recording" / "params.csv");
        EXPECT_NE(params.find(",study,parameter,mix,weight/userA/Spine,"), std::string::npos);
        EXPECT_NE(params.find("study.start"), std::string::npos);
        // A finished session refuses to run again, and nothing changes.
        const std::string before = readFile(dir / "trials.csv");
        const auto [again, againLog] = run(study(out, std::to_string(p)), out / "again.txt");
        EXPECT_EQ(again, 4) << againLog;
        EXPECT_NE(againLog.find("already holds a finished session"), std::string::npos) << againLog;
        EXPECT_EQ(readFile(dir / "trials.csv"), before);
    }
    EXPECT_EQ(orders.size(), 6u) << "six different orders";
}

TEST(StudyRunner, TheBidsExportOfAStudyRecordingHasItsTrialsAsEvents) {
    const fs::path out = freshDir("study_bids");
    const auto [rc, log] = run(study(out, "2"), out / "log.txt");
    ASSERT_EQ(rc, 0) << log;
    const fs::path dir = out / "sub-2" / "ses-1";
    const auto [exported, exportLog] =
        run({"export", (dir / "recording").string(), "--bids", (out / "bids").string(), "--task", "study"},
            out / "export.txt");
    ASSERT_EQ(exported, 0) << exportLog;
    const fs::path events = out / "bids" / "sub-A" / "motion" / "sub-A_task-study_events.tsv";
    ASSERT_TRUE(fs::exists(events)) << exportLog;
    std::istringstream in(readFile(events));
    std::string line;
    std::getline(in, line);
    EXPECT_EQ(line, "onset\tduration\ttrial_type\tconverter\tname\tvalue\torigin\tpayload");
    std::vector<std::string> conditions;
    double lastOnset = -1.0;
    while (std::getline(in, line)) {
        std::vector<std::string> f;
        std::string cell;
        std::istringstream l(line);
        while (std::getline(l, cell, '\t')) f.push_back(cell);
        ASSERT_EQ(f.size(), 8u) << line;
        EXPECT_GE(std::stod(f[0]), lastOnset) << "sorted by onset";
        lastOnset = std::stod(f[0]);
        if (f[2] != "trial") continue;
        conditions.push_back(f[4]);
        EXPECT_GE(std::stod(f[1]), 0.25) << line;
        EXPECT_LT(std::stod(f[1]), 0.3) << line;
        EXPECT_EQ(f[6], "study");
    }
    ASSERT_EQ(conditions.size(), 12u) << readFile(events);
    for (size_t i = 0; i < conditions.size(); ++i) EXPECT_EQ(conditions[i], kLatinRows[1][(i % 6) / 2]) << i;

    // The export with its trial events is a valid BIDS dataset (when scripts/setup.sh installed
    // the validator; the plain recording's export is checked in BidsExport.PassesTheBidsValidator).
    const fs::path validator =
        fs::path(POSESYNTH_SOURCE_DIR) / "build-tools" / "bids-validator" / "node_modules" / ".bin" / "bids-validator";
    if (!fs::exists(validator))
        GTEST_SKIP() << "SKIPPED: the BIDS validator is not installed (" << validator.string() << ")";
    const fs::path report = out / "validator.txt";
    const std::string command =
        "'" + validator.string() + "' '" + (out / "bids").string() + "' > '" + report.string() + "' 2>&1";
    const int validated = std::system(command.c_str());
    const std::string text = readFile(report);
    EXPECT_EQ(validated, 0) << text;
    EXPECT_EQ(text.find("[ERR]"), std::string::npos) << text;
}

TEST(StudyRunner, AKilledRunIsFinishedByResumeWithEveryTrialOnce) {
    const fs::path out = freshDir("study_resume");
    const fs::path dir = out / "sub-3" / "ses-1";
    const pid_t pid = spawn(study(out, "3"), out / "first.txt");
    ASSERT_GT(pid, 0);
    // Kill it (SIGKILL: no clean-up) once a few trials are done, while a trial runs.
    const auto lastEvent = [&] {
        const std::string e = readFile(dir / "events.csv");
        const size_t end = e.rfind('\n');
        const size_t begin = end == std::string::npos || end == 0 ? std::string::npos : e.rfind('\n', end - 1);
        return begin == std::string::npos ? std::string() : e.substr(begin + 1, end - begin - 1);
    };
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
    while (!(dataRows(dir / "trials.csv") >= 4 && lastEvent().find(",start,") != std::string::npos) &&
           std::chrono::steady_clock::now() < deadline)
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
    kill(pid, SIGKILL);
    int status = 0;
    waitpid(pid, &status, 0);
    ASSERT_TRUE(WIFSIGNALED(status)) << readFile(out / "first.txt");
    const std::string killedIn = lastEvent();
    const size_t doneBefore = dataRows(dir / "trials.csv");
    ASSERT_GE(doneBefore, 4u);
    ASSERT_LT(doneBefore, 12u) << "killed too late to test a resume";
    // Most likely still in the trial that had started (the run may have gone a frame further).
    std::cout << "killed after " << doneBefore << " trials; last event: " << killedIn << "\n";
    const std::string trialsBefore = readFile(dir / "trials.csv");

    // Without --resume the folder is refused and left as it is.
    const auto [refused, refusedLog] = run(study(out, "3"), out / "refused.txt");
    EXPECT_EQ(refused, 4) << refusedLog;
    EXPECT_NE(refusedLog.find("already holds a started session"), std::string::npos) << refusedLog;
    EXPECT_NE(refusedLog.find("--resume"), std::string::npos) << refusedLog;
    EXPECT_EQ(readFile(dir / "trials.csv"), trialsBefore);

    auto args = study(out, "3");
    args.push_back("--resume");
    const auto [rc, log] = run(args, out / "resume.txt");
    ASSERT_EQ(rc, 0) << log;
    EXPECT_NE(log.find("resuming after " + std::to_string(doneBefore) + " done"), std::string::npos) << log;
    // Appended, not rewritten: the first run's rows are still the file's beginning.
    EXPECT_EQ(readFile(dir / "trials.csv").substr(0, trialsBefore.size()), trialsBefore);
    const auto trials = readCsv(dir / "trials.csv");
    ASSERT_EQ(trials.size(), 12u);
    std::map<std::string, int> seen;
    for (const auto& t : trials) ++seen[t.at("plan_index")];
    for (int i = 0; i < 12; ++i) EXPECT_EQ(seen[std::to_string(i)], 1) << "trial " << i;
    for (size_t i = 0; i < trials.size(); ++i) {
        EXPECT_EQ(trials[i].at("condition"), kLatinRows[2][(std::stoul(trials[i].at("plan_index")) % 6) / 2]);
        EXPECT_EQ(trials[i].at("recording"), i < doneBefore ? "recording" : "recording-2");
    }
    expectAnswersOfTheScript(dir);
    EXPECT_TRUE(fs::exists(dir / "recording" / "meta.json"));
    EXPECT_TRUE(fs::exists(dir / "recording-2" / "meta.json"));
    const std::string events = readFile(dir / "events.csv");
    EXPECT_NE(events.find(",resume,"), std::string::npos);
    EXPECT_NE(events.find(",finished,"), std::string::npos);

    // Nothing is left to resume.
    const auto [done, doneLog] = run(args, out / "done.txt");
    EXPECT_EQ(done, 4) << doneLog;
    EXPECT_NE(doneLog.find("nothing to resume"), std::string::npos) << doneLog;
}

TEST(StudyRunner, AResumeWithAChangedProtocolIsRefused) {
    const fs::path out = freshDir("study_changed");
    auto first = study(out, "4");
    first.insert(first.end(), {"--seconds", "1"});  // stops early: an unfinished session
    const auto [rc, log] = run(first, out / "first.txt");
    ASSERT_EQ(rc, 0) << log;
    EXPECT_NE(log.find("continue with --resume"), std::string::npos) << log;
    const fs::path dir = out / "sub-4" / "ses-1";
    const std::string trialsBefore = readFile(dir / "trials.csv");

    // The same study with one trial lasting longer.
    std::string text = readFile(kStudy);
    text.replace(text.find("duration 0.25"), 13, "duration 0.5");
    const std::string motion = std::string(POSESYNTH_SOURCE_DIR) + "/config/experiments/study/scripted_answers.toml";
    const std::string relative = "../../config/experiments/study/scripted_answers.toml";
    text.replace(text.find(relative), relative.size(), motion);
    const fs::path changed = out / "changed.toml";
    std::ofstream(changed) << text;
    auto args = study(out, "4", changed.string());
    args.push_back("--resume");
    const auto [refused, refusedLog] = run(args, out / "changed.txt");
    EXPECT_EQ(refused, 4) << refusedLog;
    EXPECT_NE(refusedLog.find("differs from the experiment file"), std::string::npos) << refusedLog;
    EXPECT_NE(refusedLog.find(dir.string()), std::string::npos) << "names the folder: " << refusedLog;
    EXPECT_EQ(readFile(dir / "trials.csv"), trialsBefore);
    EXPECT_FALSE(fs::exists(dir / "recording-2"));
}

TEST(StudyRunner, BadCommandLinesAreRefusedBeforeAnythingIsWritten) {
    const fs::path out = freshDir("study_bad");
    auto [rc, log] = run(study(out, "../x"), out / "a.txt");
    EXPECT_EQ(rc, 2) << log;
    EXPECT_NE(log.find("letters or digits"), std::string::npos) << log;
    std::tie(rc, log) = run(study(out, "P1"), out / "b.txt");
    EXPECT_EQ(rc, 2) << log;
    EXPECT_NE(log.find("needs a participant number"), std::string::npos) << log;
    std::tie(rc, log) =
        run(study(out, "1", std::string(POSESYNTH_SOURCE_DIR) + "/config/experiments/coembodiment_weighted.toml"),
            out / "c.txt");
    EXPECT_EQ(rc, 1) << log;
    EXPECT_NE(log.find("has no [study] section"), std::string::npos) << log;
    auto resume = study(out, "1");
    resume.push_back("--resume");
    std::tie(rc, log) = run(resume, out / "d.txt");
    EXPECT_EQ(rc, 4) << log;
    EXPECT_NE(log.find("holds no session to resume"), std::string::npos) << log;
    EXPECT_FALSE(fs::exists(out / "sub-P1"));
    EXPECT_FALSE(fs::exists(out / "sub-1"));
}

namespace {

// The frame of the first events.csv row with this event (and detail, when given); -1 if none.
long eventFrame(const fs::path& dir, const std::string& event, const std::string& detail = {}) {
    for (const auto& e : readCsv(dir / "events.csv"))
        if (e.at("event") == event && (detail.empty() || e.at("detail") == detail)) return std::stol(e.at("frame"));
    return -1;
}

// The panel's highlight colour (kHighlight of render's panel rasteriser, sRGB 240,170,40).
bool isHighlight(const uint8_t* p) {
    return p[0] > 190 && p[1] > 120 && p[1] < 215 && p[2] < 110;
}

struct Highlight {
    int count = 0;
    double meanX = 0.0;
};
Highlight highlightIn(const render::RgbaImage& img) {
    Highlight h;
    double sum = 0.0;
    for (uint32_t y = 0; y < img.height; ++y)
        for (uint32_t x = 0; x < img.width; ++x)
            if (isHighlight(img.pixel(x, y))) ++h.count, sum += x;
    if (h.count) h.meanX = sum / h.count;
    return h;
}

// Mean absolute difference (0..255) of the RGB channels of two images of the same size, over the
// rectangle [x0, x1) x [y0, y1).
double meanDifference(const render::RgbaImage& a, const render::RgbaImage& b, uint32_t x0, uint32_t y0, uint32_t x1,
                      uint32_t y1) {
    double sum = 0.0;
    for (uint32_t y = y0; y < y1; ++y)
        for (uint32_t x = x0; x < x1; ++x)
            for (int c = 0; c < 3; ++c) sum += std::abs(int(a.pixel(x, y)[c]) - int(b.pixel(x, y)[c]));
    return sum / (3.0 * double(x1 - x0) * double(y1 - y0));
}

}  // namespace

// The questionnaire is visible in the eye captures: the head stands still looking ahead, so the
// panel (1 m ahead, 0.9 x 0.5 m, 90-degree eyes) covers x 0.29..0.74, y 0.375..0.625 of the left
// eye; there the frames during the item differ from a frame of the running trial (panel hidden),
// and the highlighted option moves right with the script's second thumbstick push.
TEST(StudyRunner, TheQuestionnaireIsVisibleInTheEyeCapturesAndItsHighlightFollowsTheThumbstick) {
    const fs::path out = freshDir("study_panel");
    auto args = study(out, "1", kPanelStudy);
    args.insert(args.end(), {"--capture", (out / "frames").string(), "--capture-every", "2"});
    fs::create_directories(out / "frames");
    // Bigger eyes than the other tests (the option boxes are ~1/12 of the panel's width).
    const auto [rc, log] = run(args, out / "log.txt", {"POSESYNTH_SIM_RESOLUTION=320x320"});
    ASSERT_EQ(rc, 0) << log;
    const fs::path dir = out / "sub-1" / "ses-1";
    const long started = eventFrame(dir, "start"), ended = eventFrame(dir, "end");
    const long shown = eventFrame(dir, "item", "q/agency"), answered = eventFrame(dir, "answer", "q/agency=5");
    ASSERT_TRUE(started >= 0 && ended > started + 4 && shown >= ended && answered > shown + 10)
        << readFile(dir / "events.csv");
    const auto capture = [&](long frame) {
        frame += frame % 2;  // every second frame is captured
        char name[64];
        std::snprintf(name, sizeof name, "frame_%06ld_left.png", frame);
        return render::readPng((out / "frames" / name).string());
    };
    const auto running = capture(started + 2);
    ASSERT_TRUE(running) << running.message();
    ASSERT_EQ(running->width, 320u);
    const uint32_t x0 = 96, x1 = 234, y0 = 124, y1 = 196;  // inside the panel's projection
    EXPECT_EQ(highlightIn(running.value()).count, 0) << "no panel while the trial runs";
    std::vector<Highlight> seen;
    double minDifference = 1e9;
    for (long f = shown + 2; f < answered - 1; f += 2) {
        const auto img = capture(f);
        ASSERT_TRUE(img) << img.message();
        minDifference = std::min(minDifference, meanDifference(img.value(), running.value(), x0, y0, x1, y1));
        const Highlight h = highlightIn(img.value());
        if (h.count > 0) seen.push_back(h);
    }
    // The panel's area changed visibly in every frame of the item (lit text, boxes on a dark board).
    EXPECT_GT(minDifference, 8.0);
    ASSERT_GE(seen.size(), 2u) << "the thumbstick's pushes highlight an option";
    EXPECT_GT(seen.front().count, 20) << "a highlighted box is more than a few pixels";
    EXPECT_GT(seen.back().meanX, seen.front().meanX + 8.0) << "the second push moves the highlight one box right";
    for (const Highlight& h : seen) {  // within the panel, around its middle boxes (4 and 5 of 7)
        EXPECT_GT(h.meanX, 140.0);
        EXPECT_LT(h.meanX, 200.0);
    }
}

// Answering by pointer ray: the right controller's aim ray rests on the second likert box, the
// first choice and the slider at 15 (tests/e2e/study_pointer_motion.toml); the trigger confirms.
// No thumbstick is touched.
TEST(StudyRunner, AnswersByPointerRayAreRecorded) {
    const fs::path out = freshDir("study_pointer");
    std::string text = readFile(kPanelStudy);
    const std::string relative = "../../config/experiments/study/scripted_answers.toml";
    text.replace(text.find(relative), relative.size(),
                 std::string(POSESYNTH_SOURCE_DIR) + "/tests/e2e/study_pointer_motion.toml");
    const fs::path file = out / "pointer.toml";
    std::ofstream(file) << text;
    const pid_t pid = spawn(study(out, "1", file.string()), out / "log.txt");
    ASSERT_GT(pid, 0);
    // Without the pointer nothing answers and the study would wait: a minute is plenty (~1 s).
    ASSERT_EQ(waitFor(pid, 60), 0) << readFile(out / "log.txt") << readFile(out / "sub-1" / "ses-1" / "events.csv");
    const auto answers = readCsv(out / "sub-1" / "ses-1" / "answers.csv");
    ASSERT_EQ(answers.size(), 3u) << readFile(out / "sub-1" / "ses-1" / "answers.csv");
    EXPECT_EQ(answers[0].at("item"), "agency");
    EXPECT_EQ(answers[0].at("value"), "2") << "the second of 7 boxes";
    EXPECT_EQ(answers[1].at("item"), "own");
    EXPECT_EQ(answers[1].at("value"), "15") << "the slider where the ray meets its line";
    EXPECT_EQ(answers[2].at("item"), "lead");
    EXPECT_EQ(answers[2].at("value"), "1");
    EXPECT_EQ(answers[2].at("label"), "me");
}
