// The control API from a client over a real socket, against an in-process session (two clip
// users, the frame loop on its own 90 Hz clock): every method, the bad requests, and that the
// session carries on. Prints the round trip of a set-weight call (measured, not asserted).
#include "posesynth/app/recording.hpp"
#include "study_test_support.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <iostream>
#include <thread>

using namespace posesynth;
using namespace study_test;
using nlohmann::json;

namespace {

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

class LineClient {
public:
    explicit LineClient(int port) {
        for (int attempt = 0; attempt < 200 && fd_ < 0; ++attempt) {
            const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
            sockaddr_in a{};
            a.sin_family = AF_INET;
            a.sin_port = htons(uint16_t(port));
            a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
            if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0) {
                fd_ = fd;
                const int one = 1;
                ::setsockopt(fd_, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
            } else {
                ::close(fd);
                std::this_thread::sleep_for(std::chrono::milliseconds(25));
            }
        }
    }
    ~LineClient() {
        if (fd_ >= 0) ::close(fd_);
    }
    bool connected() const { return fd_ >= 0; }

    void send(const std::string& line) { ::send(fd_, (line + "\n").data(), line.size() + 1, MSG_NOSIGNAL); }
    // The next message; null after 5 s without one.
    json read() {
        const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
        while (true) {
            const size_t nl = buf_.find('\n');
            if (nl != std::string::npos) {
                const std::string line = buf_.substr(0, nl);
                buf_.erase(0, nl + 1);
                return json::parse(line);
            }
            const auto left =
                std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now())
                    .count();
            if (left <= 0) return nullptr;
            pollfd p{fd_, POLLIN, 0};
            if (::poll(&p, 1, int(left)) <= 0) continue;
            char tmp[65536];
            const ssize_t n = ::recv(fd_, tmp, sizeof tmp, 0);
            if (n <= 0) return nullptr;
            buf_.append(tmp, size_t(n));
        }
    }
    // The next answer (not a notification); notifications are kept.
    json answer() {
        while (true) {
            json m = read();
            if (m.is_null() || m.contains("id") || m.is_array()) return m;
            notes.push_back(m);
        }
    }
    json rawCall(const std::string& line) {
        send(line);
        return answer();
    }
    json call(const std::string& method, const json& params = json::object()) {
        const int id = nextId_++;
        send(json{{"jsonrpc", "2.0"}, {"id", id}, {"method", method}, {"params", params}}.dump());
        json a = answer();
        EXPECT_EQ(a.value("id", -1), id) << a.dump();
        return a;
    }
    json waitFor(const std::string& method) {
        for (auto& n : notes)
            if (n["method"] == method) return n;
        const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
        while (std::chrono::steady_clock::now() < deadline) {
            json m = read();
            if (m.is_object() && m.value("method", "") == method) return m;
            if (m.is_object()) notes.push_back(m);
        }
        return nullptr;
    }
    std::vector<json> notes;

private:
    int fd_ = -1;
    int nextId_ = 1;
    std::string buf_;
};

int errorCode(const json& a) {
    return a.contains("error") ? a["error"].value("code", 0) : 0;
}
std::string errorText(const json& a) {
    return a.contains("error") ? a["error"].value("message", "") : "";
}

// User A's clip, but its HMD stops being tracked from frame 120 on (for bind_lost).
class LosingSource final : public core::RigSource {
public:
    explicit LosingSource(std::unique_ptr<core::RigSource> inner) : inner_(std::move(inner)) {}
    std::string_view kind() const override { return "clip"; }
    std::string describe() const override { return inner_->describe() + ", HMD lost from frame 120"; }
    bool sample(const core::SampleRequest& r, core::RigSample& out) override {
        if (!inner_->sample(r, out)) return false;
        if (r.frame >= 120) out.rig[core::BindPoint::Head].tracked = false;
        return true;
    }

private:
    std::unique_ptr<core::RigSource> inner_;
};

struct Session {
    fs::path dir;
    int port = 0;
    std::thread thread;
    int exitCode = -1;
    std::ostringstream out, err;
    app::SessionParts parts;
    app::RunOptions options;

    explicit Session(const std::string& name) : dir(workDir(name)) {
        writeFile(dir / "token.txt", "let-me-in\n");
        options.file = writeExperiment(dir, 90.0).string();
        options.seconds = 120.0;  // ended by the test
        options.recordFile = (dir / "rec").string();
        port = freePort();
        options.controlPort = port;
        options.controlTokenFile = (dir / "token.txt").string();
        parts.input.needsXr = false;
        const app::RigSourceRegistry builtin = app::RigSourceRegistry::builtin();
        parts.sources.add(
            config::UserSpec::Source::Clip,
            [builtin](const config::UserSpec& u,
                      app::RigSourceContext& c) -> core::Result<std::unique_ptr<core::RigSource>> {
                auto inner = builtin.create(u, c);
                if (!inner || u.name != "A") return inner;
                return std::unique_ptr<core::RigSource>(std::make_unique<LosingSource>(std::move(inner.value())));
            });
        thread = std::thread([this] { exitCode = app::runSession(options, parts, out, err); });
    }
    int stop() {
        app::requestInterrupt();
        thread.join();
        return exitCode;
    }
};

}  // namespace

TEST(ControlApi, EveryMethodFromAClientAndTheSessionCarriesOn) {
    Session s("api");
    LineClient c(s.port);
    ASSERT_TRUE(c.connected());

    // Guarded: nothing before auth, a wrong token is refused, the token as a param works.
    EXPECT_EQ(errorCode(c.call("converters.list")), -32001);
    EXPECT_EQ(errorCode(c.call("auth", {{"token", "guess"}})), -32001);
    EXPECT_EQ(errorText(c.call("auth", {{"token", "guess"}})), "unauthorized: wrong token");
    EXPECT_TRUE(c.call("session.info", {{"token", "let-me-in"}}).contains("result"));
    EXPECT_EQ(errorCode(c.call("session.info")), -32001);  // a param token does not log the connection in
    ASSERT_TRUE(c.call("auth", {{"token", "let-me-in"}}).contains("result"));
    ASSERT_TRUE(c.call("subscribe", {{"events", {"frame", "bind_lost"}}, {"frame_every", 10}}).contains("result"));

    // Malformed requests.
    EXPECT_EQ(errorCode(c.rawCall("{this is not json")), -32700);
    EXPECT_EQ(errorCode(c.rawCall(R"({"jsonrpc":"2.0","id":7,"method":42})")), -32600);
    EXPECT_EQ(errorCode(c.rawCall(R"({"jsonrpc":"1.0","id":8,"method":"session.info"})")), -32600);
    EXPECT_EQ(errorCode(c.rawCall(R"({"jsonrpc":"2.0","id":9,"method":"session.info","params":[1]})")), -32602);
    EXPECT_EQ(errorCode(c.call("no.such.method")), -32601);
    const json batch =
        c.rawCall(R"([{"jsonrpc":"2.0","id":"a","method":"session.info"},{"jsonrpc":"2.0","id":"b","method":"nope"}])");
    ASSERT_TRUE(batch.is_array());
    ASSERT_EQ(batch.size(), 2u);
    EXPECT_TRUE(batch[0].contains("result"));
    EXPECT_EQ(errorCode(batch[1]), -32601);

    // converters.list: every converter with its parameters, ranges and values.
    const json list = c.call("converters.list")["result"];
    ASSERT_EQ(list.size(), 4u);
    const auto mix = std::find_if(list.begin(), list.end(), [](const json& e) { return e["name"] == "mix"; });
    ASSERT_NE(mix, list.end());
    EXPECT_EQ((*mix)["type"], "mixer");
    EXPECT_TRUE((*mix)["enabled"].get<bool>());
    const auto weight = std::find_if((*mix)["parameters"].begin(), (*mix)["parameters"].end(),
                                     [](const json& p) { return p["name"] == "weight/userA/Left Arm"; });
    ASSERT_NE(weight, (*mix)["parameters"].end());
    EXPECT_NEAR((*weight)["value"].get<double>(), 0.7, 1e-6);
    EXPECT_EQ((*weight)["max"].get<double>(), 1.0);

    // weights: a batch at a given frame, applied whole at that frame boundary.
    const uint64_t now = c.call("session.info")["result"]["frame"].get<uint64_t>();
    const uint64_t at = now + 30;
    const json set = c.call("weights.set",
                            {{"converter", "mix"}, {"weights", {{"userA", 0.25}, {"userB", 0.75}}}, {"at_frame", at}});
    ASSERT_TRUE(set.contains("result")) << set.dump();
    EXPECT_EQ(set["result"]["at_frame"], at);
    json w = c.call("weights.get", {{"converter", "mix"}})["result"];
    EXPECT_NEAR(w["weights"]["userA"]["Head"].get<double>(), 0.7, 1e-6);  // not yet: frame `at` is ahead
    while (c.call("session.info")["result"]["frame"].get<uint64_t>() < at)
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    w = c.call("weights.get", {{"converter", "mix"}})["result"];
    for (const char* g : {"Head", "Spine", "Left Arm", "Right Leg"}) {
        EXPECT_NEAR(w["weights"]["userA"][g].get<double>(), 0.25, 1e-6) << g;
        EXPECT_NEAR(w["weights"]["userB"][g].get<double>(), 0.75, 1e-6) << g;
    }
    ASSERT_TRUE(c.call("weights.set", {{"converter", "mix"}, {"weights", {{"userA", {{"Left Arm", 0.0}}}}}})
                    .contains("result"));

    // Any parameter, several at once: all or nothing.
    const json bad = c.call("parameters.set", {{"changes",
                                                {{{"converter", "lag"}, {"name", "ms"}, {"value", 200}},
                                                 {{"converter", "lag"}, {"name", "ms"}, {"value", -5}}}}});
    EXPECT_EQ(errorCode(bad), -32602);
    EXPECT_NE(errorText(bad).find("lag.ms: -5"), std::string::npos) << bad.dump();
    ASSERT_TRUE(c.call("parameters.set", {{"changes",
                                           {{{"converter", "lag"}, {"name", "ms"}, {"value", 200}},
                                            {{"converter", "mix"}, {"name", "weight/userB/Head"}, {"value", 1.0}}}}})
                    .contains("result"));
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    EXPECT_EQ(c.call("parameters.get", {{"converter", "lag"}, {"name", "ms"}})["result"]["values"]["ms"].get<double>(),
              200.0);

    // Out of range, unknown names, bad frames: clear invalid-params errors.
    const json two = c.call("weights.set", {{"converter", "mix"}, {"weights", {{"userA", 2}}}});
    EXPECT_EQ(errorCode(two), -32602);
    EXPECT_NE(errorText(two).find("outside [0"), std::string::npos) << two.dump();
    EXPECT_NE(errorText(c.call("weights.set", {{"converter", "ghost"}, {"weights", {{"userA", 1}}}}))
                  .find("no converter named 'ghost'"),
              std::string::npos);
    EXPECT_NE(errorText(c.call("weights.set", {{"converter", "mix"}, {"weights", {{"userC", 1}}}}))
                  .find("has no input 'userC'"),
              std::string::npos);
    EXPECT_NE(errorText(c.call("weights.set", {{"converter", "lag"}, {"weights", {{"userA", 1}}}})).find("not a mixer"),
              std::string::npos);
    EXPECT_NE(errorText(c.call("parameters.set", {{"converter", "lag"}, {"name", "speed"}, {"value", 1}}))
                  .find("has no parameter 'speed'"),
              std::string::npos);
    EXPECT_EQ(errorCode(c.call("parameters.get", {{"converter", "lag"}, {"name", "speed"}})), -32602);
    EXPECT_EQ(errorCode(c.call("weights.set", {{"converter", "mix"}, {"weights", {{"userA", 0.5}}}, {"at_frame", -1}})),
              -32602);
    EXPECT_EQ(errorCode(c.call("weights.set", {{"converter", "mix"}, {"weights", {{"userA", "half"}}}})), -32602);

    // Enable / disable.
    ASSERT_TRUE(c.call("converters.enable", {{"converter", "lag"}, {"enabled", false}}).contains("result"));
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    EXPECT_FALSE(c.call("parameters.get", {{"converter", "lag"}})["result"]["enabled"].get<bool>());
    ASSERT_TRUE(c.call("converters.enable", {{"converters", {"lag"}}, {"enabled", true}}).contains("result"));
    EXPECT_EQ(errorCode(c.call("converters.enable", {{"converter", "lag"}, {"enabled", "yes"}})), -32602);

    // Calibrate a user; an unknown user is refused.
    ASSERT_TRUE(c.call("calibrate", {{"user", "B"}}).contains("result"));
    EXPECT_NE(errorText(c.call("calibrate", {{"user", "Z"}})).find("no converter calibrates user 'Z'"),
              std::string::npos);

    // Trial events, at the frame they were marked.
    const json ev =
        c.call("event", {{"label", "trial 1 start"}, {"payload", {{"condition", "sync, \"A\""}, {"n", 3}}}});
    ASSERT_TRUE(ev.contains("result")) << ev.dump();
    const uint64_t eventFrame = ev["result"]["frame"].get<uint64_t>();
    EXPECT_EQ(errorCode(c.call("event", {{"label", ""}})), -32602);

    // Recordings: status, rotate, stop, stop again (error), start.
    EXPECT_TRUE(c.call("recording.status")["result"]["recording"].get<bool>());
    const json rot = c.call("recording.rotate");
    ASSERT_TRUE(rot.contains("result")) << rot.dump();
    const std::string second = rot["result"]["started"].get<std::string>();
    EXPECT_EQ(second, fs::absolute(s.dir / "rec-part2").lexically_normal().string());
    ASSERT_TRUE(c.call("recording.stop").contains("result"));
    EXPECT_EQ(errorCode(c.call("recording.stop")), -32003);
    const json started = c.call("recording.start", {{"dir", (s.dir / "third").string()}});
    ASSERT_TRUE(started.contains("result")) << started.dump();
    EXPECT_EQ(errorCode(c.call("recording.start", {{"dir", (s.dir / "fourth").string()}})), -32003);

    // Notifications: frame times, and the HMD of user A lost at frame 120.
    const json frame = c.waitFor("frame");
    ASSERT_TRUE(frame.is_object());
    EXPECT_EQ(frame["params"]["frame"].get<uint64_t>() % 10, 0u);
    EXPECT_GT(frame["params"]["mean_ms"].get<double>(), 0.0);
    const json lost = c.waitFor("bind_lost");
    ASSERT_TRUE(lost.is_object());
    EXPECT_EQ(lost["params"]["user"], "A");
    EXPECT_EQ(lost["params"]["bind"], "HMD");
    EXPECT_EQ(lost["params"]["frame"], 120);
    EXPECT_EQ(errorCode(c.call("subscribe", {{"events", {"fireworks"}}})), -32602);
    EXPECT_TRUE(c.call("unsubscribe").contains("result"));

    // Round trip of a set-weight call (printed, not asserted: timing varies by machine).
    std::vector<double> us;
    for (int i = 0; i < 200; ++i) {
        const auto t0 = std::chrono::steady_clock::now();
        const json r = c.call("weights.set", {{"converter", "mix"}, {"weights", {{"userA", 0.5}, {"userB", 0.5}}}});
        us.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
        ASSERT_TRUE(r.contains("result"));
    }
    std::sort(us.begin(), us.end());
    std::cout << "control API weights.set round trip over 200 calls: median " << us[100] << " us, p99 " << us[198]
              << " us\n";

    // The session went on through all of it.
    const uint64_t before = c.call("session.info")["result"]["frame"].get<uint64_t>();
    std::this_thread::sleep_for(std::chrono::milliseconds(150));
    EXPECT_GT(c.call("session.info")["result"]["frame"].get<uint64_t>(), before);
    EXPECT_EQ(s.stop(), app::kExitOk) << s.out.str() << s.err.str();

    // What the API did is in the recordings: the changes and the event in the first one.
    auto first = app::readRecording((s.dir / "rec").string());
    ASSERT_TRUE(first) << first.message();
    bool sawWeights = false, sawEvent = false;
    for (const app::RecordedChange& ch : first->changes) {
        if (ch.origin == "api" && ch.converter == "mix" && ch.name == "weight/userA/Head" && ch.value == 0.25) {
            sawWeights = true;
            EXPECT_EQ(ch.frame, at);
        }
        if (ch.kind == app::RecordedChange::Kind::Event) {
            sawEvent = true;
            EXPECT_EQ(ch.name, "trial 1 start");
            EXPECT_EQ(ch.frame, eventFrame);
            EXPECT_EQ(json::parse(ch.payload)["condition"], "sync, \"A\"");
        }
    }
    EXPECT_TRUE(sawWeights);
    EXPECT_TRUE(sawEvent);
    for (const fs::path& p : {s.dir / "rec-part2", s.dir / "third"}) {
        auto r = app::readRecording(p.string());
        ASSERT_TRUE(r) << r.message();
        EXPECT_TRUE(r->complete);
        EXPECT_GT(r->frames.size(), 0u);
    }
}

TEST(ControlApi, APortWithoutATokenOrATakenPortIsAClearError) {
    const fs::path dir = workDir("noport");
    app::RunOptions o;
    o.file = writeExperiment(dir, 600.0).string();
    o.frames = 3;
    o.controlPort = 0;
    app::SessionParts parts;
    parts.input.needsXr = false;
    std::ostringstream out, err;
    EXPECT_EQ(app::runSession(o, parts, out, err), app::kExitFailure);
    EXPECT_NE(err.str().find("control API: needs a token file"), std::string::npos) << err.str();

    writeFile(dir / "empty.txt", "\n");
    o.controlTokenFile = (dir / "empty.txt").string();
    app::SessionParts parts2;
    parts2.input.needsXr = false;
    std::ostringstream out2, err2;
    EXPECT_EQ(app::runSession(o, parts2, out2, err2), app::kExitFailure);
    EXPECT_NE(err2.str().find("the first line (the token) is empty"), std::string::npos) << err2.str();

    // A port another program holds.
    const int holder = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ASSERT_EQ(::bind(holder, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    ASSERT_EQ(::listen(holder, 1), 0);
    socklen_t len = sizeof a;
    ::getsockname(holder, reinterpret_cast<sockaddr*>(&a), &len);
    writeFile(dir / "token.txt", "t\n");
    o.controlTokenFile = (dir / "token.txt").string();
    o.controlPort = ntohs(a.sin_port);
    app::SessionParts parts3;
    parts3.input.needsXr = false;
    std::ostringstream out3, err3;
    EXPECT_EQ(app::runSession(o, parts3, out3, err3), app::kExitFailure);
    EXPECT_NE(err3.str().find("control API: cannot listen on 127.0.0.1:" + std::to_string(o.controlPort)),
              std::string::npos)
        << err3.str();
    ::close(holder);
}

TEST(ControlApi, TheExperimentFileSectionIsCheckedWithFileAndLine) {
    const std::string text = "version = 1\n[poses]\na = \"humanoid\"\n[control]\nport = 99999\ncolour = 1\n";
    auto r = config::loadExperimentString(text, "api.toml");
    ASSERT_FALSE(r.ok());
    std::string all;
    for (const auto& d : r.diagnostics) all += d.format() + "\n";
    EXPECT_NE(all.find("api.toml:5:"), std::string::npos) << all;
    EXPECT_NE(all.find("'port' must be an integer in [1, 65535]"), std::string::npos) << all;
    EXPECT_NE(all.find("api.toml:6:1: error: [control]: unknown field 'colour'"), std::string::npos) << all;
    auto noToken =
        config::loadExperimentString("version = 1\n[poses]\na = \"humanoid\"\n[control]\nport = 7300\n", "t.toml");
    ASSERT_FALSE(noToken.ok());
    EXPECT_NE(noToken.diagnostics.at(0).message.find("a port needs a token_file"), std::string::npos);
    auto ok = config::loadExperimentString(
        "version = 1\n[poses]\na = \"humanoid\"\n[control]\nport = 7300\ntoken_file = \"tok.txt\"\n", "/lab/exp.toml");
    ASSERT_TRUE(ok.ok());
    EXPECT_EQ(ok.experiment->control.port, 7300);
    EXPECT_EQ(ok.experiment->control.tokenFile, "/lab/tok.txt");
}
