// The control API under many and misbehaving clients (issue 20): a long batch beside a single
// request, the connection cap, the idle timeout, a message over the size limit, the listen
// backlog, the file-descriptor limit, wrong tokens, and numbers JSON cannot carry. The server runs
// against a small session stand-in whose frame thread polls the gate at 90 Hz.
#include "posesynth/app/control.hpp"
#include "posesynth/config/experiment.hpp"
#include "study_test_support.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <arpa/inet.h>
#include <dirent.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <thread>

using namespace posesynth;
using namespace study_test;
using nlohmann::json;
using std::chrono::milliseconds;

namespace {

using Clock = std::chrono::steady_clock;

// A session without sources or rendering: the experiment's graph, its parameter path, and a
// frame thread that runs the gate's jobs every 11 ms.
class FakeSession final : public app::ControlBackend {
public:
    explicit FakeSession(const std::string& name) {
        const fs::path dir = workDir(name);
        auto loaded = config::loadExperimentFile(writeExperiment(dir, 90.0).string());
        EXPECT_TRUE(loaded.ok());
        experiment_ = std::make_unique<config::Experiment>(std::move(*loaded.experiment));
        path_ = std::make_unique<core::ParameterPath>(experiment_->graph);
        thread_ = std::thread([this] {
            while (!stop_.load()) {
                path_->applyDue(frame_ + 1);
                if (!paused.load()) gate_.poll();
                ++frame_;
                std::this_thread::sleep_for(milliseconds(11));
            }
        });
    }
    ~FakeSession() override {
        stop_.store(true);
        thread_.join();
    }
    core::ParameterPath& parameters() override { return *path_; }
    core::Graph& graph() override { return experiment_->graph; }
    app::FrameGate& gate() override { return gate_; }
    const std::vector<std::string>& users() const override { return users_; }
    std::string experimentName() const override { return "fake"; }
    uint64_t frame() const override { return frame_; }
    double time() const override { return double(frame_) / 90.0; }
    void markEvent(const std::string&, const std::string&) override {}
    std::atomic<bool> paused{false};  // the frame thread stops running the gate's jobs
    core::Result<json> recording(const std::string&, const std::string&) override { return json{{"recording", false}}; }

private:
    std::unique_ptr<config::Experiment> experiment_;
    std::unique_ptr<core::ParameterPath> path_;
    app::FrameGate gate_;
    std::vector<std::string> users_{"A", "B"};
    std::atomic<uint64_t> frame_{0};
    std::atomic<bool> stop_{false};
    std::thread thread_;
};

const std::string kToken = "let-me-in";

struct Served {
    FakeSession session;
    std::unique_ptr<app::ControlServer> server;
    Served(const std::string& name, app::ControlOptions o) : session(name) {
        o.token = kToken;
        auto s = app::ControlServer::start(o, session);
        EXPECT_TRUE(s) << s.message();
        if (s) server = std::move(s.value());
    }
    int port() const { return server->port(); }
};

int connectTo(int port) {
    const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd < 0) return -1;
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(uint16_t(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
        ::close(fd);
        return -1;
    }
    const int one = 1;
    ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    return fd;
}

// One connection, line by line.
class Conn {
public:
    explicit Conn(int port) : fd_(connectTo(port)) {}
    explicit Conn(int fd, bool) : fd_(fd) {}
    ~Conn() { close(); }
    void close() {
        if (fd_ >= 0) ::close(fd_);
        fd_ = -1;
    }
    bool ok() const { return fd_ >= 0; }
    int fd() const { return fd_; }
    bool sendAll(const std::string& text) {
        for (size_t at = 0; at < text.size();) {
            const ssize_t n = ::send(fd_, text.data() + at, text.size() - at, MSG_NOSIGNAL);
            if (n <= 0) return false;
            at += size_t(n);
        }
        return true;
    }
    // The next line as JSON; null on timeout or when the server closed the connection (eof()).
    json read(milliseconds timeout = milliseconds(10000)) {
        const auto deadline = Clock::now() + timeout;
        while (true) {
            if (const size_t nl = buf_.find('\n'); nl != std::string::npos) {
                const std::string line = buf_.substr(0, nl);
                buf_.erase(0, nl + 1);
                return json::parse(line, nullptr, false);
            }
            const auto left = std::chrono::duration_cast<milliseconds>(deadline - Clock::now()).count();
            if (left <= 0 || eof_) return nullptr;
            pollfd p{fd_, POLLIN, 0};
            if (::poll(&p, 1, int(left)) <= 0) continue;
            char tmp[65536];
            const ssize_t n = ::recv(fd_, tmp, sizeof tmp, 0);
            if (n <= 0) {
                eof_ = true;
                continue;
            }
            buf_.append(tmp, size_t(n));
        }
    }
    bool eof() const { return eof_; }
    // Whether anything can be read right now.
    bool readable() {
        if (!buf_.empty()) return true;
        pollfd p{fd_, POLLIN, 0};
        return ::poll(&p, 1, 0) > 0;
    }
    json call(const std::string& method, const json& params = json::object()) {
        sendAll(json{{"jsonrpc", "2.0"}, {"id", nextId_++}, {"method", method}, {"params", params}}.dump() + "\n");
        return read();
    }

private:
    int fd_ = -1;
    int nextId_ = 1;
    std::string buf_;
    bool eof_ = false;
};

int code(const json& a) {
    return a.is_object() && a.contains("error") ? a["error"].value("code", 0) : 0;
}
std::string text(const json& a) {
    return a.is_object() && a.contains("error") ? a["error"].value("message", "") : "";
}

std::string sessionInfoBatch(size_t n) {
    json batch = json::array();
    for (size_t i = 0; i < n; ++i) batch.push_back({{"jsonrpc", "2.0"}, {"id", i}, {"method", "session.info"}});
    return batch.dump() + "\n";
}

}  // namespace

TEST(ControlFairness, ALongBatchDoesNotHoldAnotherConnection) {
    Served s("fair", {});
    Conn a(s.port()), b(s.port());
    ASSERT_TRUE(a.ok() && b.ok());
    ASSERT_EQ(a.call("auth", {{"token", kToken}}).value("result", json()).value("ok", false), true);
    ASSERT_EQ(b.call("auth", {{"token", kToken}}).value("result", json()).value("ok", false), true);

    // 300 reads on one connection: each waits for a frame, so the batch takes 300 frames.
    const auto t0 = Clock::now();
    ASSERT_TRUE(a.sendAll(sessionInfoBatch(300)));
    std::this_thread::sleep_for(milliseconds(100));  // the batch is being served
    const auto t1 = Clock::now();
    const json single = b.call("session.info");
    const double singleMs = std::chrono::duration<double, std::milli>(Clock::now() - t1).count();
    ASSERT_TRUE(single.contains("result")) << single.dump();
    EXPECT_FALSE(a.readable()) << "the single request waited for the whole batch";

    const json batch = a.read(milliseconds(60000));
    const double batchMs = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    ASSERT_TRUE(batch.is_array()) << batch.dump();
    ASSERT_EQ(batch.size(), 300u);
    for (size_t i = 0; i < batch.size(); ++i) {
        EXPECT_EQ(batch[i].value("id", -1), int(i));
        EXPECT_TRUE(batch[i].contains("result"));
    }
    std::cout << "control API: session.info beside a batch of 300 answered in " << singleMs << " ms; the batch in "
              << batchMs << " ms\n";
}

TEST(ControlLimits, ConnectionsBeyondTheCapGetAnErrorLineThenClose) {
    app::ControlOptions o;
    o.maxConnections = 3;
    Served s("cap", o);
    std::vector<std::unique_ptr<Conn>> held;
    for (int i = 0; i < 3; ++i) {
        held.push_back(std::make_unique<Conn>(s.port()));
        ASSERT_TRUE(held.back()->call("auth", {{"token", kToken}}).contains("result"));
    }
    Conn extra(s.port());
    ASSERT_TRUE(extra.ok());
    const json refused = extra.read();
    EXPECT_EQ(code(refused), -32004) << refused.dump();
    EXPECT_EQ(text(refused),
              "too many connections: the control API serves at most 3 at once; this connection is closed");
    EXPECT_TRUE(extra.read(milliseconds(5000)).is_null());
    EXPECT_TRUE(extra.eof());
    // The three are served still, and a place that frees is taken again.
    EXPECT_TRUE(held[0]->call("session.info").contains("result"));
    held[2]->close();
    bool servedAgain = false;
    for (int attempt = 0; attempt < 100 && !servedAgain; ++attempt) {
        Conn again(s.port());
        servedAgain = again.call("auth", {{"token", kToken}}).contains("result");
        if (!servedAgain) std::this_thread::sleep_for(milliseconds(20));
    }
    EXPECT_TRUE(servedAgain);
}

TEST(ControlLimits, AnIdleConnectionIsToldAndClosed) {
    app::ControlOptions o;
    o.idleTimeout = milliseconds(300);
    Served s("idle", o);
    Conn silent(s.port()), working(s.port());
    ASSERT_TRUE(working.call("auth", {{"token", kToken}}).contains("result"));
    const json told = silent.read();
    EXPECT_EQ(code(told), -32004) << told.dump();
    EXPECT_NE(text(told).find("idle timeout: no request for 300 ms and no token shown"), std::string::npos)
        << told.dump();
    EXPECT_TRUE(silent.read(milliseconds(5000)).is_null());
    EXPECT_TRUE(silent.eof());
    // A connection that showed the token has the longer timeout.
    std::this_thread::sleep_for(milliseconds(400));
    EXPECT_TRUE(working.call("session.info").contains("result"));
}

TEST(ControlLimits, AMessageOverTheLimitGetsAReadableErrorAndTheConnectionGoesOn) {
    Served s("big", {});
    Conn c(s.port());
    ASSERT_TRUE(c.call("auth", {{"token", kToken}}).contains("result"));
    // A 15.9 MB batch of valid requests, with its line end.
    const std::string pad(150, 'x');
    std::string line = "[";
    for (int i = 0; i < 100000; ++i)
        line += (i ? "," : "") +
                json{{"jsonrpc", "2.0"}, {"id", i}, {"method", "auth"}, {"params", {{"token", pad}}}}.dump();
    line += "]\n";
    ASSERT_GT(line.size(), 15u << 20);
    std::thread sender([&] { EXPECT_TRUE(c.sendAll(line)); });
    const json tooBig = c.read(milliseconds(30000));
    sender.join();
    EXPECT_EQ(code(tooBig), -32600) << tooBig.dump();
    EXPECT_EQ(text(tooBig),
              "invalid request: a message (one line) may be at most 1 MiB; this one is longer and was skipped: split "
              "the batch");
    // The connection carries on: the next request is answered.
    const json next = c.call("session.info");
    EXPECT_TRUE(next.contains("result")) << next.dump();

    // A batch under the size limit but with more requests than a batch may hold.
    const json many = [&] {
        json b = json::array();
        for (int i = 0; i < 1001; ++i) b.push_back({{"jsonrpc", "2.0"}, {"id", i}, {"method", "auth"}});
        c.sendAll(b.dump() + "\n");
        return c.read();
    }();
    EXPECT_EQ(text(many), "invalid request: a batch of 1001 requests; at most 1000 in one batch") << many.dump();
    // A batch of 1000, 300 KB, arriving in several pieces, is served whole.
    json full = json::array();
    for (int i = 0; i < 1000; ++i)
        full.push_back(
            {{"jsonrpc", "2.0"}, {"id", i}, {"method", "auth"}, {"params", {{"token", kToken}, {"pad", pad}}}});
    const std::string fullLine = full.dump() + "\n";
    ASSERT_GT(fullLine.size(), 150000u);
    c.sendAll(fullLine.substr(0, 70000));
    std::this_thread::sleep_for(milliseconds(50));
    c.sendAll(fullLine.substr(70000));
    const json answers = c.read(milliseconds(30000));
    ASSERT_TRUE(answers.is_array()) << answers.dump().substr(0, 300);
    EXPECT_EQ(answers.size(), 1000u);
}

// A client that sends faster than it is served is held back by TCP: the server stops reading it
// once 64 KiB are received and not answered, so what it takes in stays bounded.
TEST(ControlLimits, ReceivedButUnansweredBytesAreBounded) {
    app::ControlOptions o;
    o.maxPendingBytes = 64 << 10;
    o.frameTimeout = milliseconds(50);
    Served s("pending", o);
    s.session.paused.store(true);  // every read waits its 50 ms and is answered -32002
    Conn c(s.port());
    ASSERT_TRUE(c.call("auth", {{"token", kToken}}).contains("result"));
    ::fcntl(c.fd(), F_SETFL, ::fcntl(c.fd(), F_GETFL) | O_NONBLOCK);
    std::string lines;
    for (int i = 0; i < 1000; ++i)
        lines += R"({"jsonrpc":"2.0","id":1,"method":"session.info"})"
                 "\n";
    // Write until the socket stays full for a second (or 128 MB went in).
    size_t written = 0;
    const size_t cap = size_t(128) << 20;
    while (written < cap) {
        const ssize_t n = ::send(c.fd(), lines.data(), lines.size(), MSG_NOSIGNAL);
        if (n > 0) {
            written += size_t(n);
            continue;
        }
        pollfd p{c.fd(), POLLOUT, 0};
        if (::poll(&p, 1, 1000) <= 0) break;
    }
    // The kernel's socket buffers hold some megabytes; the server took 64 KiB and a read pass.
    EXPECT_LT(written, size_t(48) << 20) << "the server read everything it was sent";
    const json first = c.read();
    EXPECT_EQ(code(first), -32002) << first.dump();
    s.session.paused.store(false);
}

namespace {

// The listening socket of `port` in this process, found among its descriptors.
int listeningSocket(int port) {
    DIR* d = ::opendir("/proc/self/fd");
    int found = -1;
    while (dirent* e = d ? ::readdir(d) : nullptr) {
        const int fd = std::atoi(e->d_name);
        if (e->d_name[0] == '.' || fd == ::dirfd(d)) continue;
        int listening = 0;
        socklen_t len = sizeof listening;
        sockaddr_in a{};
        socklen_t alen = sizeof a;
        if (::getsockopt(fd, SOL_SOCKET, SO_ACCEPTCONN, &listening, &len) == 0 && listening &&
            ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &alen) == 0 && a.sin_family == AF_INET &&
            ntohs(a.sin_port) == port)
            found = fd;
    }
    if (d) ::closedir(d);
    return found;
}

}  // namespace

TEST(ControlLimits, TheListenBacklogHoldsABurstOfConnects) {
    Served s("backlog", {});
    // For a listening socket Linux reports the accept queue's limit in tcpi_sacked.
    const int fd = listeningSocket(s.port());
    ASSERT_GE(fd, 0);
    tcp_info info{};
    socklen_t len = sizeof info;
    ASSERT_EQ(::getsockopt(fd, IPPROTO_TCP, TCP_INFO, &info, &len), 0);
    int somaxconn = 4096;
    std::ifstream("/proc/sys/net/core/somaxconn") >> somaxconn;
    EXPECT_EQ(int(info.tcpi_sacked), std::min(4096, somaxconn));
    EXPECT_GE(info.tcpi_sacked, 128u);

    // 1,000 connects one after the other, each closed at once: every one completes.
    const auto t0 = Clock::now();
    int connected = 0;
    for (int i = 0; i < 1000; ++i) {
        const int c = connectTo(s.port());
        connected += c >= 0;
        if (c >= 0) ::close(c);
    }
    EXPECT_EQ(connected, 1000);
    std::cout << "control API: 1000 sequential connects in " << std::chrono::duration<double>(Clock::now() - t0).count()
              << " s\n";
    Conn after(s.port());
    EXPECT_TRUE(after.call("auth", {{"token", kToken}}).contains("result"));
}

TEST(ControlLimits, AtTheDescriptorLimitANewConnectionIsRefusedPolitely) {
    app::ControlOptions o;
    o.maxConnections = 100000;  // the descriptor limit, not the cap, is what is reached here
    Served s("fdlimit", o);
    std::vector<std::unique_ptr<Conn>> held;
    for (int i = 0; i < 3; ++i) {
        held.push_back(std::make_unique<Conn>(s.port()));
        ASSERT_TRUE(held.back()->call("auth", {{"token", kToken}}).contains("result"));
    }
    rlimit old{};
    ASSERT_EQ(::getrlimit(RLIMIT_NOFILE, &old), 0);
    // Lower the limit to just above the highest descriptor open, then fill every free one but one:
    // the client's socket takes that one, and the server's accept() finds none.
    int highest = 0;
    for (int fd = 0; fd < 4096; ++fd)
        if (::fcntl(fd, F_GETFD) != -1) highest = fd;
    rlimit low = old;
    low.rlim_cur = rlim_t(highest + 8);
    ASSERT_EQ(::setrlimit(RLIMIT_NOFILE, &low), 0);
    std::vector<int> fillers;
    for (int fd; (fd = ::dup(0)) >= 0;) fillers.push_back(fd);
    ASSERT_FALSE(fillers.empty());
    ::close(fillers.back());
    fillers.pop_back();
    Conn refused(connectTo(s.port()), true);
    const bool clientGotASocket = refused.ok();
    const json answer = clientGotASocket ? refused.read(milliseconds(5000)) : json();
    // Back to normal before any assertion.
    refused.close();
    for (int fd : fillers) ::close(fd);
    ::setrlimit(RLIMIT_NOFILE, &old);

    ASSERT_TRUE(clientGotASocket);
    EXPECT_EQ(code(answer), -32004) << answer.dump();
    EXPECT_EQ(text(answer),
              "too many connections: the session is out of file descriptors (ulimit -n); this connection is closed");
    // The server carries on: the connections it had, and new ones.
    EXPECT_TRUE(held[0]->call("session.info").contains("result"));
    Conn after(s.port());
    EXPECT_TRUE(after.call("auth", {{"token", kToken}}).contains("result"));
}

TEST(ControlAuth, WrongTokensAreLimitedOverEveryConnection) {
    app::ControlOptions o;
    o.freeWrongTokens = 5;
    o.wrongTokenGap = milliseconds(1000);
    Served s("tokens", o);
    Conn a(s.port()), b(s.port());
    for (int i = 0; i < 5; ++i) {
        const json r = a.call("auth", {{"token", "guess" + std::to_string(i)}});
        EXPECT_EQ(text(r), "unauthorized: wrong token") << r.dump();
    }
    // The sixth, from another connection and as params.token, is refused without being checked;
    // so is the right token: a refusal tells nothing.
    const json sixth = b.call("session.info", {{"token", "guess5"}});
    EXPECT_EQ(code(sixth), -32005) << sixth.dump();
    EXPECT_NE(text(sixth).find("too many wrong tokens: none is checked for another"), std::string::npos);
    EXPECT_EQ(code(a.call("auth", {{"token", kToken}})), -32005);
    // After the gap one token is checked again.
    bool in = false;
    for (int attempt = 0; attempt < 100 && !in; ++attempt) {
        const json r = a.call("auth", {{"token", kToken}});
        in = r.contains("result");
        if (!in) {
            EXPECT_EQ(code(r), -32005) << r.dump();
            std::this_thread::sleep_for(milliseconds(50));
        }
    }
    EXPECT_TRUE(in);
    // A burst of guesses: only the first after each gap is checked.
    int checked = 0;
    for (int i = 0; i < 100; ++i) checked += code(b.call("auth", {{"token", "burst"}})) == -32001;
    EXPECT_LE(checked, 3) << "wrong tokens checked in a burst of 100";
}

TEST(ControlNumbers, NaNAndOverflowAreNamedWithTheirField) {
    Served s("numbers", {});
    bool authed = true;
    auto answer = [&](const std::string& line) { return json::parse(s.server->handle(line, authed)); };
    const json nan = answer(
        R"({"jsonrpc":"2.0","id":1,"method":"parameters.set","params":{"converter":"lag","name":"ms","value":NaN}})");
    EXPECT_EQ(code(nan), -32700);
    EXPECT_EQ(text(nan),
              "parse error: params.value: NaN is not a number the API accepts (JSON has no NaN or Infinity): send a "
              "finite number");
    const json big = answer(
        R"({"jsonrpc":"2.0","id":2,"method":"parameters.set","params":{"converter":"lag","name":"ms","value":1e309}})");
    EXPECT_EQ(code(big), -32700);
    EXPECT_EQ(text(big),
              "parse error: params.value: 1e309 is beyond the range of a double (at most about 1.8e308 either way): "
              "send a smaller number");
    const json inf = answer(
        R"({"jsonrpc":"2.0","id":3,"method":"weights.set","params":{"converter":"mix","weights":{"userA":-Infinity}}})");
    EXPECT_NE(text(inf).find("params.weights.userA: -Infinity is not a number the API accepts"), std::string::npos)
        << inf.dump();
    const json inBatch = answer(
        R"([{"jsonrpc":"2.0","id":1,"method":"session.info"},)"
        R"({"jsonrpc":"2.0","id":2,"method":"parameters.set","params":{"changes":[{"value":1},{"value":Infinity}]}}])");
    EXPECT_NE(text(inBatch).find("parse error: [1].params.changes[1].value: Infinity is not a number"),
              std::string::npos)
        << inBatch.dump();
    // Other bad text still says where it stops being JSON.
    const json broken = answer(R"({"jsonrpc":"2.0","id":4,"params":{"value":tru}})");
    EXPECT_EQ(code(broken), -32700);
    EXPECT_NE(text(broken).find("parse error: not valid JSON (in params.value, byte"), std::string::npos)
        << broken.dump();
    // Over a socket, the same answer.
    Conn c(s.port());
    c.sendAll(R"({"jsonrpc":"2.0","id":5,"method":"auth","params":{"token":NaN}})"
              "\n");
    EXPECT_NE(text(c.read()).find("params.token: NaN is not a number the API accepts"), std::string::npos);
}

namespace {

struct Ran {
    int exit = -1;
    std::string output;  // stdout and stderr
};

Ran runClient(const std::string& args) {
    const std::string command =
        "python3 " + std::string(POSESYNTH_SOURCE_DIR) + "/scripts/posesynth_control.py " + args + " 2>&1";
    Ran r;
    FILE* p = ::popen(command.c_str(), "r");
    if (!p) return r;
    char buf[4096];
    for (size_t n; (n = std::fread(buf, 1, sizeof buf, p)) > 0;) r.output.append(buf, n);
    const int status = ::pclose(p);
    r.exit = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    return r;
}

}  // namespace

// scripts/posesynth_control.py against a real server: a wrong, missing or empty token file, or no
// session on the port, is one line of error and a non-zero exit, never a traceback.
TEST(ControlPythonClient, MistakesAreOneLineErrorsWithoutATraceback) {
    if (std::system("python3 -c 'import json, socket' > /dev/null 2>&1") != 0) GTEST_SKIP() << "no python3";
    Served s("python", {});
    const fs::path dir = workDir("python_files");
    writeFile(dir / "right.txt", kToken + "\n");
    writeFile(dir / "wrong.txt", "not-the-token\n");
    writeFile(dir / "empty.txt", "\n");
    const std::string port = "--port " + std::to_string(s.port());

    const Ran ok = runClient(port + " --token-file " + (dir / "right.txt").string() + " session.info");
    EXPECT_EQ(ok.exit, 0) << ok.output;
    EXPECT_NE(ok.output.find("\"experiment\": \"fake\""), std::string::npos) << ok.output;

    auto oneLine = [](const Ran& r, const std::string& expected) {
        EXPECT_NE(r.exit, 0) << r.output;
        EXPECT_EQ(r.output.find("Traceback"), std::string::npos) << r.output;
        EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << r.output;
        EXPECT_EQ(r.output, expected);
    };
    const std::string wrong = (dir / "wrong.txt").string();
    oneLine(runClient(port + " --token-file " + wrong + " session.info"),
            "error: the session refused the token from " + wrong + " (wrong token)\n");
    const std::string missing = (dir / "missing.txt").string();
    oneLine(runClient(port + " --token-file " + missing + " session.info"),
            "error: token file: No such file or directory: " + missing + "\n");
    const std::string empty = (dir / "empty.txt").string();
    oneLine(runClient(port + " --token-file " + empty + " session.info"),
            "error: token file: " + empty + ": the first line (the token) is empty\n");
    const std::string right = (dir / "right.txt").string();
    const Ran nobody = runClient("--port 1 --token-file " + right + " session.info");
    oneLine(nobody, "error: 127.0.0.1:1: Connection refused\n");
    const Ran badMethod = runClient(port + " --token-file " + right + " no.such.method");
    EXPECT_EQ(badMethod.exit, 1);
    EXPECT_EQ(badMethod.output.find("Traceback"), std::string::npos) << badMethod.output;
    EXPECT_NE(badMethod.output.find("error: unknown method 'no.such.method'"), std::string::npos) << badMethod.output;
}

// A token or port problem is reported before the session sets up OpenXR: here the runtime named
// does not exist, so a check made after it would report the runtime instead.
TEST(ControlEarlyChecks, TokenAndPortProblemsComeBeforeTheRuntime) {
    const fs::path dir = workDir("early");
    auto attempt = [&](int port, const std::string& tokenFile, std::string& err) {
        app::RunOptions o;
        o.file = writeExperiment(dir, 90.0).string();
        o.frames = 3;
        o.runtime = (dir / "no_such_runtime.json").string();
        o.controlPort = port;
        o.controlTokenFile = tokenFile;
        app::SessionParts parts;
        parts.input.needsXr = true;
        std::ostringstream out, errs;
        const int code = app::runSession(o, parts, out, errs);
        err = out.str() + errs.str();
        return code;
    };
    std::string err;
    EXPECT_EQ(attempt(0, "", err), app::kExitFailure);
    EXPECT_NE(err.find("control API: needs a token file"), std::string::npos) << err;
    EXPECT_EQ(err.find("runtime"), std::string::npos) << err;

    writeFile(dir / "empty.txt", "\n");
    EXPECT_EQ(attempt(0, (dir / "empty.txt").string(), err), app::kExitFailure);
    EXPECT_NE(err.find("the first line (the token) is empty"), std::string::npos) << err;
    EXPECT_EQ(err.find("runtime"), std::string::npos) << err;

    const int holder = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ASSERT_EQ(::bind(holder, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    ASSERT_EQ(::listen(holder, 1), 0);
    socklen_t len = sizeof a;
    ::getsockname(holder, reinterpret_cast<sockaddr*>(&a), &len);
    writeFile(dir / "token.txt", "t\n");
    const int taken = ntohs(a.sin_port);
    EXPECT_EQ(attempt(taken, (dir / "token.txt").string(), err), app::kExitFailure);
    EXPECT_NE(err.find("control API: cannot listen on 127.0.0.1:" + std::to_string(taken)), std::string::npos) << err;
    EXPECT_EQ(err.find("runtime"), std::string::npos) << err;
    ::close(holder);

    // With the token and a free port the runtime is what fails, after the socket was opened.
    EXPECT_EQ(attempt(0, (dir / "token.txt").string(), err), app::kExitUsage);
    EXPECT_NE(err.find("--runtime: "), std::string::npos) << err;
}
