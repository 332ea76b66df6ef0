// Session recordings through the real binary on the simulated runtime and lavapipe: the headset
// user's rig (OpenXR binds, hand joints) recorded and replayed bit for bit, and a run killed with
// SIGKILL whose recording still holds all but (at most) its last second.
#include "../support/child_process.hpp"
#include "../support/test_files.hpp"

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
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace fs = std::filesystem;

using posesynth::test::readFile;

namespace {

const std::string kBinary = POSESYNTH_BINARY;
const std::string kDefault = std::string(POSESYNTH_SOURCE_DIR) + "/config/experiments/coembodiment_weighted.toml";

fs::path freshDir(const std::string& name) {
    return posesynth::test::freshDir(POSESYNTH_TEST_WORK_DIR, name);
}

// `env`: NAME=VALUE entries added to this process's environment for the child.
pid_t spawn(const std::vector<std::string>& args, const fs::path& log, const std::vector<std::string>& env = {}) {
    return posesynth::testing::spawnLogged(kBinary, args, log, env);
}

int waitFor(pid_t pid, int timeoutSeconds) {
    return posesynth::testing::waitFor(pid, timeoutSeconds, 20);
}

std::pair<int, std::string> run(const std::vector<std::string>& args, const fs::path& dir, int timeoutSeconds = 180,
                                const std::vector<std::string>& env = {}) {
    const fs::path log = dir / "log.txt";
    const pid_t pid = spawn(args, log, env);
    if (pid < 0) return {-1, "spawn failed"};
    const int rc = waitFor(pid, timeoutSeconds);
    return {rc, readFile(log)};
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

// One JSON-RPC call on a fresh connection (token as a param); null when nobody answers.
nlohmann::json call(int port, const std::string& method, const std::string& token,
                    nlohmann::json params = nlohmann::json::object()) {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(uint16_t(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    nlohmann::json out = nullptr;
    params["token"] = token;
    if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0) {
        const std::string line =
            nlohmann::json{{"jsonrpc", "2.0"}, {"id", 1}, {"method", method}, {"params", params}}.dump() + "\n";
        ::send(fd, line.data(), line.size(), MSG_NOSIGNAL);
        std::string buf;
        char tmp[4096];
        pollfd p{fd, POLLIN, 0};
        while (buf.find('\n') == std::string::npos && ::poll(&p, 1, 3000) > 0) {
            const ssize_t n = ::recv(fd, tmp, sizeof tmp, 0);
            if (n <= 0) break;
            buf.append(tmp, size_t(n));
        }
        if (buf.find('\n') != std::string::npos)
            out = nlohmann::json::parse(buf.substr(0, buf.find('\n')), nullptr, false);
    }
    ::close(fd);
    return out;
}

int freeUdpPort() {
    const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
    socklen_t len = sizeof a;
    ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
    ::close(fd);
    return ntohs(a.sin_port);
}

// A control API connection kept open for notifications.
class Subscriber {
public:
    explicit Subscriber(int port) {
        fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
        sockaddr_in a{};
        a.sin_family = AF_INET;
        a.sin_port = htons(uint16_t(port));
        a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
        connected_ = ::connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
    }
    ~Subscriber() { ::close(fd_); }
    bool connected() const { return connected_; }
    void send(const nlohmann::json& request) {
        const std::string line = request.dump() + "\n";
        ::send(fd_, line.data(), line.size(), MSG_NOSIGNAL);
    }
    // The next message whose "method" (notifications) or "id" (answers) matches; null after the timeout.
    nlohmann::json next(const std::string& method, int id, std::chrono::milliseconds timeout) {
        const auto deadline = std::chrono::steady_clock::now() + timeout;
        while (true) {
            for (size_t nl; (nl = buf_.find('\n')) != std::string::npos;) {
                nlohmann::json m = nlohmann::json::parse(buf_.substr(0, nl), nullptr, false);
                buf_.erase(0, nl + 1);
                seen_.push_back(m.dump());
                if (!m.is_object()) continue;
                if (!method.empty() && m.value("method", std::string()) == method) return m;
                if (method.empty() && m.contains("id") && m["id"] == id) return m;
            }
            const auto left =
                std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
            if (left.count() <= 0) return nullptr;
            pollfd p{fd_, POLLIN, 0};
            if (::poll(&p, 1, int(left.count())) <= 0) return nullptr;
            char tmp[4096];
            const ssize_t n = ::recv(fd_, tmp, sizeof tmp, 0);
            if (n <= 0) return nullptr;
            buf_.append(tmp, size_t(n));
        }
    }
    std::string seen() const {
        std::string s;
        for (const std::string& m : seen_) s += m + "\n";
        return s;
    }

private:
    int fd_ = -1;
    bool connected_ = false;
    std::string buf_;
    std::vector<std::string> seen_;
};

}  // namespace

// posesynth serve with the control API: a subscribed script hears a network client join and
// leave, by user name (SessionParts::network.clientEvent -> ControlServer::clientChanged).
TEST(StudyE2E, ServeNotifiesClientJoinedAndLeft) {
    const fs::path dir = freshDir("study_client_events");
    std::ofstream(dir / "token.txt") << "clients-test\n";
    const fs::path key = dir / "session.key";
    ASSERT_EQ(run({"serve", "--new-key", key.string()}, dir, 30).first, 0);
    const std::string exp = std::string(POSESYNTH_SOURCE_DIR) + "/config/experiments/network/coembodiment_live.toml";
    const int controlPort = freePort();
    const int udpPort = freeUdpPort();
    const pid_t server =
        spawn({"serve", exp, "--key-file", key.string(), "--port", std::to_string(udpPort), "--seconds", "30",
               "--control-port", std::to_string(controlPort), "--control-token", (dir / "token.txt").string()},
              dir / "serve.log");
    ASSERT_GT(server, 0);
    pid_t client = -1;
    auto stop = [&] {
        for (pid_t p : {client, server})
            if (p > 0) {
                kill(p, SIGTERM);
                waitFor(p, 10);
            }
        client = -1;
    };
    // The API is up once the server prints its port; retry the connection until then.
    std::unique_ptr<Subscriber> sub;
    for (int i = 0; i < 100 && !(sub && sub->connected()); ++i) {
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
        sub = std::make_unique<Subscriber>(controlPort);
    }
    ASSERT_TRUE(sub && sub->connected()) << readFile(dir / "serve.log");
    sub->send({{"jsonrpc", "2.0"}, {"id", 1}, {"method", "auth"}, {"params", {{"token", "clients-test"}}}});
    sub->send({{"jsonrpc", "2.0"},
               {"id", 2},
               {"method", "subscribe"},
               {"params", {{"events", {"client_joined", "client_left"}}}}});
    const nlohmann::json subscribed = sub->next("", 2, std::chrono::seconds(5));
    ASSERT_TRUE(subscribed.is_object() && subscribed.contains("result")) << sub->seen() << readFile(dir / "serve.log");

    client = spawn({"join", "127.0.0.1:" + std::to_string(udpPort), "--key-file", key.string(), "--as", "B",
                    "--headless", "--realtime", "--seconds", "25"},
                   dir / "join.log");
    ASSERT_GT(client, 0);
    const nlohmann::json joined = sub->next("client_joined", 0, std::chrono::seconds(8));
    if (!joined.is_object()) stop();
    ASSERT_TRUE(joined.is_object()) << sub->seen() << readFile(dir / "serve.log") << readFile(dir / "join.log");
    EXPECT_EQ(joined["params"]["name"], "B");

    // Once its frame loop runs (SIGTERM then ends the session cleanly), stop the client: it says goodbye.
    for (int i = 0; i < 200 && readFile(dir / "join.log").find("session: FOCUSED") == std::string::npos; ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    kill(client, SIGTERM);
    EXPECT_EQ(waitFor(client, 10), 0) << readFile(dir / "join.log");
    client = -1;
    const nlohmann::json left = sub->next("client_left", 0, std::chrono::seconds(5));
    stop();
    ASSERT_TRUE(left.is_object()) << sub->seen() << readFile(dir / "serve.log");
    EXPECT_EQ(left["params"]["name"], "B");
}

TEST(StudyE2E, HeadsetSessionRecordingReplaysBitForBit) {
    const fs::path dir = freshDir("study_bitexact");
    auto [rc, log] = run({"run", kDefault, "--headless", "--frames", "60", "--record", (dir / "rec").string()}, dir);
    ASSERT_EQ(rc, 0) << log;
    EXPECT_NE(log.find("recorded session: "), std::string::npos) << log;
    // The simulated headset has articulated hands: they are part of the recording.
    EXPECT_GT(readFile(dir / "rec" / "hands.csv").size(), 10000u);
    auto [rc2, log2] = run({"replay", (dir / "rec").string(), "--csv", (dir / "replayed.csv").string()}, dir);
    ASSERT_EQ(rc2, 0) << log2;
    const std::string recorded = readFile(dir / "rec" / "poses.csv");
    ASSERT_GT(recorded.size(), 100000u);
    EXPECT_TRUE(recorded == readFile(dir / "replayed.csv")) << "the replayed Poses differ from the recorded ones";

    // The whole application again, the recorded headset user driving the headless run.
    auto [rc3, log3] = run({"replay", (dir / "rec").string(), "--headless", "--record", (dir / "again").string()}, dir);
    ASSERT_EQ(rc3, 0) << log3;
    EXPECT_NE(log3.find("user A replays its recorded rig"), std::string::npos) << log3;
    const std::string again = readFile(dir / "again" / "rigs.csv");
    EXPECT_GT(std::count(again.begin(), again.end(), '\n'), 100);
    EXPECT_TRUE(recorded == readFile(dir / "again" / "poses.csv")) << "the whole-application replay's Poses differ";
}

// The experiment time of every frame of a recording (frames.csv).
std::vector<double> frameTimes(const fs::path& rec) {
    std::istringstream rows(readFile(rec / "frames.csv"));
    std::string row;
    std::getline(rows, row);  // header
    std::vector<double> times;
    while (std::getline(rows, row)) times.push_back(std::stod(row.substr(row.find(',') + 1)));
    return times;
}

// A real-time session at 60 Hz whose Poses depend on time (one-euro smoothing, a delay in ms), replayed
// through the whole application at the replay's own 90 Hz fixed steps: the replay evaluates every
// frame at the recorded clock, so its Poses are the recorded ones byte for byte.
TEST(StudyE2E, RealtimeRecordingReplaysThroughTheWholeAppBitForBit) {
    const fs::path dir = freshDir("study_realtime_replay");
    std::ofstream(dir / "timed.toml") << R"(version = 1
name = "Smoothed and delayed"
rate_hz = 90
[poses]
body = "humanoid"
smoothed = "humanoid"
delayed = "humanoid"
[[converters]]
name = "trackA"
type = "ik"
user = "A"
output = "body"
[[converters]]
name = "smoothA"
type = "smooth"
input = "body"
output = "smoothed"
min_cutoff = 1.5
beta = 0.3
[[converters]]
name = "lag"
type = "delay"
input = "smoothed"
output = "delayed"
ms = 100
max_ms = 1000
[users.A]
source = "headset"
headless_motion = "/usr/share/assimp/models/BVH/01_01.bvh"
[[avatars]]
pose = "delayed"
)";
    const fs::path rec = dir / "rec";
    auto [rc, log] = run(
        {"run", (dir / "timed.toml").string(), "--headless", "--realtime", "--frames", "90", "--record", rec.string()},
        dir, 180, {"POSESYNTH_SIM_REFRESH_HZ=60"});
    ASSERT_EQ(rc, 0) << log;
    const std::vector<double> times = frameTimes(rec);
    ASSERT_GT(times.size(), 60u);
    // The recorded clock is not the one a 90 Hz fixed-step run would have (the replay's own).
    EXPECT_GT(times[30], 31.0 / 90.0) << "the session did not run at 60 Hz";

    auto [rc2, log2] = run({"replay", rec.string(), "--headless", "--record", (dir / "again").string()}, dir);
    ASSERT_EQ(rc2, 0) << log2;
    EXPECT_NE(log2.find("user A replays its recorded rig"), std::string::npos) << log2;
    EXPECT_EQ(frameTimes(dir / "again"), times);
    const std::string recorded = readFile(rec / "poses.csv");
    ASSERT_GT(recorded.size(), 100000u);
    EXPECT_TRUE(recorded == readFile(dir / "again" / "poses.csv"))
        << "the Poses of the whole-application replay differ from the recorded ones";
}

// rigs.csv / hands.csv rows by (frame, user[, hand]) -> the fields.
std::map<std::string, std::vector<std::string>> csvRows(const fs::path& file, size_t keyColumns, std::string& header) {
    std::istringstream in(readFile(file));
    std::getline(in, header);
    std::map<std::string, std::vector<std::string>> rows;
    std::string line;
    while (std::getline(in, line)) {
        std::vector<std::string> f;
        std::istringstream fields(line);
        for (std::string x; std::getline(fields, x, ',');) f.push_back(x);
        std::string key;
        for (size_t k = 0; k < keyColumns && k < f.size(); ++k) key += f[k] + ",";
        rows[key] = f;
    }
    return rows;
}

// A recording drives the simulated runtime: the recorded headset user, played through OpenXR
// (headless_motion = the recording), gives the rigs it was recorded with. Floats go through the
// runtime's XrPosef (float, as recorded) and one interpolation between equal keys (a lerp whose
// result is normalised), so they agree to within 1e-6 (m, quaternion components, input values), not
// bit for bit; flags exactly. Hand joint positions too; their orientations are re-derived by the
// runtime from the positions (its scripted hands have no per-joint twist), within 1e-3.
TEST(StudyE2E, RecordingDrivesTheSimulatedRuntime) {
    const fs::path dir = freshDir("study_recorded_motion");
    const std::string exp = std::string(POSESYNTH_SOURCE_DIR) + "/config/experiments/tracked_mirror.toml";
    auto [rc, log] = run({"run", exp, "--headless", "--frames", "60", "--record", (dir / "rec").string()}, dir);
    ASSERT_EQ(rc, 0) << log;
    // The same experiment, its headset user's motion now the recording (LOCAL_FLOOR, as recorded).
    std::string text = readFile(exp);
    text = std::regex_replace(text, std::regex("headless_motion = \"[^\"]*\""), "headless_motion = \"rec#A\"");
    ASSERT_NE(text.find("rec#A"), std::string::npos);
    std::ofstream(dir / "from_recording.toml") << text;
    auto [rc2, log2] = run({"run", (dir / "from_recording.toml").string(), "--headless", "--frames", "60", "--record",
                            (dir / "again").string()},
                           dir);
    ASSERT_EQ(rc2, 0) << log2;
    EXPECT_NE(log2.find("floor space LOCAL_FLOOR"), std::string::npos) << log2;

    std::string header;
    const auto recorded = csvRows(dir / "rec" / "rigs.csv", 2, header);
    const auto again = csvRows(dir / "again" / "rigs.csv", 2, header);
    ASSERT_GT(recorded.size(), 55u);
    std::vector<std::string> columns;
    std::istringstream h(header);
    for (std::string c; std::getline(h, c, ',');) columns.push_back(c);
    size_t compared = 0, moving = 0;
    for (const auto& [key, want] : recorded) {
        const auto it = again.find(key);
        ASSERT_NE(it, again.end()) << "frame,user " << key << " missing from the run driven by the recording";
        const std::vector<std::string>& got = it->second;
        ASSERT_EQ(got.size(), want.size());
        for (size_t c = 6; c < want.size(); ++c) {  // after frame,user and the times, calibrate
            const std::string& name = columns[c];
            const bool flag = name.ends_with("_valid") || name.ends_with("_tracked") || name.ends_with("primary") ||
                              name.ends_with("secondary");
            if (flag)
                EXPECT_EQ(got[c], want[c]) << key << name;
            else
                EXPECT_NEAR(std::stod(got[c]), std::stod(want[c]), 1e-6) << key << name;
            ++compared;
        }
        moving += want[6] != recorded.begin()->second[6];  // hmd_px
    }
    EXPECT_GT(moving, 30u) << "the recorded head does not move: the comparison proves little";
    EXPECT_GT(compared, 9000u);  // 61 frames x 156 values

    const auto hands = csvRows(dir / "rec" / "hands.csv", 3, header);
    const auto handsAgain = csvRows(dir / "again" / "hands.csv", 3, header);
    ASSERT_GT(hands.size(), 100u);
    for (const auto& [key, want] : hands) {
        const auto it = handsAgain.find(key);
        ASSERT_NE(it, handsAgain.end()) << key;
        for (size_t c = 4; c < want.size(); ++c)
            EXPECT_NEAR(std::stod(it->second[c]), std::stod(want[c]), (c - 4) % 7 < 3 ? 1e-6 : 1e-3) << key << c;
    }

    // Bad input: a folder that is not a recording, a user not in it; the message names the file.
    fs::create_directories(dir / "empty");
    auto [rc3, log3] = run({"run", (dir / "from_recording.toml").string(), "--headless", "--frames", "3"}, dir, 60,
                           {"POSESYNTH_SIM_MOTION=" + (dir / "empty").string()});
    EXPECT_EQ(rc3, 1) << log3;
    EXPECT_NE(log3.find((dir / "empty" / "meta.json").string() + ": missing; not a PoseSynth recording"),
              std::string::npos)
        << log3;
    auto [rc4, log4] = run({"run", (dir / "from_recording.toml").string(), "--headless", "--frames", "3"}, dir, 60,
                           {"POSESYNTH_SIM_MOTION=" + (dir / "rec").string() + "#Z"});
    EXPECT_EQ(rc4, 1) << log4;
    EXPECT_NE(log4.find((dir / "rec" / "meta.json").string() + ": no user 'Z' in this recording (users: A)"),
              std::string::npos)
        << log4;
}

// A recording started and stopped from the control API in the middle of a session (its first
// frame is the session's frame N, its parameters start from a snapshot) replays through the whole
// application at the recorded frame numbers and times: byte for byte what the offline replay
// (--csv) gives. Neither equals the recording itself in every row: converters with state (the IK's
// history) start afresh at frame N, while in the session they had run since frame 0.
TEST(StudyE2E, RecordingStartedFromTheApiReplaysThroughTheWholeAppAsOffline) {
    const fs::path dir = freshDir("study_api_replay");
    std::ofstream(dir / "token.txt") << "api-replay\n";
    const int port = freePort();
    const fs::path rec = dir / "rec";
    const pid_t pid = spawn({"run", kDefault, "--headless", "--realtime", "--seconds", "60", "--control-port",
                             std::to_string(port), "--control-token", (dir / "token.txt").string()},
                            dir / "log.txt");
    ASSERT_GT(pid, 0);
    auto frameNow = [&]() -> int64_t {
        const nlohmann::json a = call(port, "session.info", "api-replay");
        return a.is_object() && a.contains("result") ? a["result"]["frame"].get<int64_t>() : -1;
    };
    auto waitForFrame = [&](int64_t frame) {
        const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
        while (frameNow() < frame && std::chrono::steady_clock::now() < deadline)
            std::this_thread::sleep_for(std::chrono::milliseconds(20));
    };
    waitForFrame(30);
    const nlohmann::json started = call(port, "recording.start", "api-replay", {{"dir", rec.string()}});
    const nlohmann::json changed = call(port, "parameters.set", "api-replay",
                                        {{"converter", "mix"}, {"name", "weight/userA/Spine"}, {"value", 0.25}});
    waitForFrame(frameNow() + 90);
    const nlohmann::json stopped = call(port, "recording.stop", "api-replay");
    kill(pid, SIGTERM);
    EXPECT_EQ(waitFor(pid, 30), 0) << readFile(dir / "log.txt");
    ASSERT_TRUE(started.contains("result")) << started.dump();
    ASSERT_TRUE(stopped.contains("result")) << stopped.dump();
    EXPECT_TRUE(changed.contains("result")) << changed.dump();
    const uint64_t first = started["result"]["first_frame"].get<uint64_t>();
    EXPECT_GE(first, 30u);

    auto [rc, log] = run({"replay", rec.string(), "--headless", "--record", (dir / "again").string()}, dir);
    ASSERT_EQ(rc, 0) << log;
    auto [rc2, log2] = run({"replay", rec.string(), "--csv", (dir / "offline.csv").string()}, dir);
    ASSERT_EQ(rc2, 0) << log2;
    const std::string offline = readFile(dir / "offline.csv");
    ASSERT_GT(offline.size(), 100000u);
    const std::string firstRow = std::to_string(first) + ",";
    EXPECT_EQ(offline.compare(offline.find('\n') + 1, firstRow.size(), firstRow), 0)
        << "the replay does not start at the recording's first frame " << first;
    EXPECT_TRUE(offline == readFile(dir / "again" / "poses.csv"))
        << "the whole-application replay of an API-started recording differs from the offline replay";
}

TEST(StudyE2E, SigkillLosesAtMostTheLastSecond) {
    const fs::path dir = freshDir("study_sigkill");
    std::ofstream(dir / "token.txt") << "kill-test\n";
    const int port = freePort();
    const fs::path rec = dir / "rec";
    const pid_t pid = spawn({"run", kDefault, "--headless", "--realtime", "--seconds", "120", "--record", rec.string(),
                             "--control-port", std::to_string(port), "--control-token", (dir / "token.txt").string()},
                            dir / "log.txt");
    ASSERT_GT(pid, 0);
    // Let it run about three seconds, then ask the frame it is on and kill it right away.
    uint64_t frame = 0;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(90);
    while (std::chrono::steady_clock::now() < deadline) {
        const nlohmann::json a = call(port, "session.info", "kill-test");
        if (a.is_object() && a.contains("result") && a["result"]["frame"].get<uint64_t>() >= 270) break;
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    const nlohmann::json last = call(port, "session.info", "kill-test");
    ASSERT_TRUE(last.is_object() && last.contains("result")) << readFile(dir / "log.txt");
    frame = last["result"]["frame"].get<uint64_t>();
    const double timeAtKill = last["result"]["time"].get<double>();
    kill(pid, SIGKILL);
    int status = 0;
    waitpid(pid, &status, 0);
    ASSERT_TRUE(WIFSIGNALED(status));

    // The whole frames the recording lists, and the session time of the last of them.
    const std::string framesCsv = readFile(rec / "frames.csv");
    std::istringstream rows(framesCsv.substr(0, framesCsv.rfind('\n') + 1));
    std::string row;
    std::getline(rows, row);  // header
    uint64_t wholeFrames = 0;
    double lastTime = -1.0;
    while (std::getline(rows, row)) {
        ++wholeFrames;
        lastTime = std::stod(row.substr(row.find(',') + 1));
    }
    std::cout << "SIGKILL at frame " << frame << " (t=" << timeAtKill << " s): the recording lists " << wholeFrames
              << " whole frames, the last at t=" << lastTime << " s\n";
    // Loses at most the last second of session time (load may slow the frames, not the bound).
    EXPECT_GE(lastTime, timeAtKill - 1.0);

    auto [rc, log] = run({"replay", rec.string(), "--csv", (dir / "replayed.csv").string()}, dir);
    ASSERT_EQ(rc, 0) << log;
    EXPECT_NE(log.find("the recording was not closed"), std::string::npos) << log;
    std::smatch m;
    ASSERT_TRUE(std::regex_search(log, m, std::regex("replayed (\\d+) frames"))) << log;
    // Every whole frame is replayed, and none that was not recorded.
    EXPECT_EQ(std::stoull(m[1]), wholeFrames);
    // The whole frames read back are the recorded ones exactly.
    const std::string poses = readFile(rec / "poses.csv");
    const std::string replayedPoses = readFile(dir / "replayed.csv");
    ASSERT_GT(replayedPoses.size(), 1000u);
    ASSERT_GE(poses.size(), replayedPoses.size()) << "poses.csv lags frames.csv";
    EXPECT_EQ(poses.compare(0, replayedPoses.size(), replayedPoses), 0);
}
