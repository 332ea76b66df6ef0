#pragma once
// The control API for trial scripts (docs/control-api.md): JSON-RPC 2.0, one message per line,
// over TCP on 127.0.0.1. It runs on its own threads (a socket thread and a few workers that serve
// the connections in turn, so no client holds another up) and never blocks the frame loop:
// parameter changes go through core::ParameterPath (applied at a frame boundary), reads and
// recording commands are jobs the frame thread runs once per frame (FrameGate), and notifications
// leave the frame thread as plain numbers in a small ring the socket thread turns into JSON.
#include "posesynth/config/experiment.hpp"
#include "posesynth/core/graph.hpp"
#include "posesynth/core/parameters.hpp"
#include "posesynth/core/result.hpp"

#include <nlohmann/json.hpp>

#include <array>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace posesynth::app {

// Jobs another thread hands the frame thread. poll() costs one atomic load when nothing waits.
class FrameGate {
public:
    // Queues `job` and waits until the frame thread ran it. False (and the job never runs) when
    // the frame thread did not get to it within `timeout`.
    bool run(std::function<void()> job, std::chrono::milliseconds timeout);
    // Frame thread: runs what is queued.
    void poll();

private:
    struct Pending {
        std::function<void()> job;
        bool done = false;
        bool cancelled = false;
    };
    std::mutex mutex_;
    std::condition_variable cv_;
    std::deque<std::shared_ptr<Pending>> queue_;
    std::atomic<bool> any_{false};
};

// What the server needs from the session. Everything except parameters() and the immutable
// structure of graph() is used inside FrameGate jobs only, i.e. on the frame thread.
class ControlBackend {
public:
    virtual ~ControlBackend() = default;
    virtual core::ParameterPath& parameters() = 0;
    // Converter names, types, inputs and parameter lists are fixed once the graph is bound, so the
    // server thread may read them; values and enable flags only inside a gate job.
    virtual core::Graph& graph() = 0;
    virtual FrameGate& gate() = 0;
    virtual const std::vector<std::string>& users() const = 0;
    virtual std::string experimentName() const = 0;
    // Frame thread: the last frame evaluated.
    virtual uint64_t frame() const = 0;
    // Frame thread: that frame's session time in seconds (the `time` column of frames.csv).
    virtual double time() const = 0;
    // Frame thread: a trial event at the current frame (recorded when a recording runs).
    virtual void markEvent(const std::string& label, const std::string& payloadJson) = 0;
    // Frame thread: "start" (dir may be empty: a name is chosen), "stop", "rotate", "status".
    virtual core::Result<nlohmann::json> recording(const std::string& action, const std::string& dir) = 0;
    // Frame thread: the study.* methods ("status", "start", "end", "pause", "unpause", "repeat",
    // "skip"); an error when no study runs.
    virtual core::Result<nlohmann::json> study(const std::string& /*action*/) {
        return core::Result<nlohmann::json>::failure("no study runs in this session (posesynth study)");
    }
};

struct ControlOptions {
    int port = 0;       // 0: any free port (see ControlServer::port())
    std::string token;  // required; callers send it with `auth` or as params.token
    std::chrono::milliseconds frameTimeout{2000};
    // Limits (docs/control-api.md, "Limits"); tests shorten the times.
    size_t maxConnections = 64;                             // beyond: an error line, then closed
    size_t maxMessageBytes = size_t(1) << 20;               // one line (a request or a batch)
    size_t maxBatch = 1000;                                 // requests in one batch
    size_t maxPendingBytes = size_t(4) << 20;               // received, not yet answered: reading pauses
    size_t maxUnsentBytes = size_t(16) << 20;               // answers and notifications the client has not read
    std::chrono::milliseconds idleTimeout{10000};           // a connection that has not shown the token
    std::chrono::milliseconds trustedIdleTimeout{3600000};  // one that has (and is not subscribed)
    int freeWrongTokens = 5;                                // then at most one wrong token per `wrongTokenGap`
    std::chrono::milliseconds wrongTokenGap{1000};
    size_t workers = 4;  // connections served at the same time
};

// The control API's settings, checked, and its listening socket, opened, before the session sets
// up OpenXR and Vulkan: a missing or empty token file or a port in use fails the run at once.
// Move-only; a PreparedControl that is never started closes its socket.
class PreparedControl {
public:
    PreparedControl() = default;
    PreparedControl(PreparedControl&& o) noexcept { *this = std::move(o); }
    PreparedControl& operator=(PreparedControl&& o) noexcept;
    ~PreparedControl();
    bool active() const { return listenFd_ >= 0; }
    int port() const { return port_; }
    const std::string& tokenFile() const { return tokenFile_; }
    ControlOptions options;

private:
    friend class ControlServer;
    friend core::Result<PreparedControl> listenForControl(ControlOptions options, std::string tokenFile);
    int listenFd_ = -1;
    int port_ = 0;
    std::string tokenFile_;
};

// Binds 127.0.0.1:options.port and listens (options.token must be set).
core::Result<PreparedControl> listenForControl(ControlOptions options, std::string tokenFile = {});
// The session's control API from the command line (portFlag -1: the file's [control] port, if any;
// tokenFlag empty: the file's token_file): reads the token and opens the socket. Inactive (and no
// error) when no port is asked for.
core::Result<PreparedControl> prepareControl(const config::ControlSpec& file, int portFlag,
                                             const std::string& tokenFlag);

class ControlServer {
public:
    // Listens on 127.0.0.1 and starts the server thread.
    static core::Result<std::unique_ptr<ControlServer>> start(const ControlOptions& options, ControlBackend& backend);
    // Serves on a socket prepareControl() or listenForControl() opened.
    static core::Result<std::unique_ptr<ControlServer>> start(PreparedControl prepared, ControlBackend& backend);
    ~ControlServer();
    ControlServer(const ControlServer&) = delete;
    ControlServer& operator=(const ControlServer&) = delete;

    int port() const { return port_; }

    // ---- notifications, from the frame thread (no allocation, no blocking on clients) ----
    bool hasSubscribers() const { return subscribers_.load(std::memory_order_relaxed) > 0; }
    void frameDone(uint64_t frame, double frameMs);
    void bindChanged(uint64_t frame, size_t user, size_t bind, bool lost);
    // For a networked session (runtime/net): a client joined or left. Any thread.
    void clientChanged(bool joined, const std::string& name);

    // One request (a line of JSON text) -> the response line (empty for notifications). Public so
    // tests can call it without a socket; `authed` is the connection's auth state.
    std::string handle(const std::string& line, bool& authed);

private:
    struct Notice {
        enum class Kind : uint8_t { Frame, BindLost, BindFound } kind = Kind::Frame;
        uint64_t frame = 0;
        double value = 0.0;
        uint32_t user = 0;
        uint32_t bind = 0;
    };
    struct Client;
    struct Methods;
    ControlServer(const ControlOptions& options, ControlBackend& backend);
    // control_serve.cpp: the socket thread and the workers.
    void serve();
    void work();
    void acceptConnections();
    void reapClosed();
    void readFrom(Client& c);
    void takeLines(Client& c);
    void queueIfWaiting(Client& c);
    void serveInline(Client& c);
    void finishUnit(Client& c, bool wasSubscribed);
    void writeTo(Client& c);
    void closeFinished();
    void checkIdle();
    void wake();
    bool serveOneUnit(Client& c);
    std::string answerLine(const std::string& text, bool oversized, Client& c);
    // control.cpp: one request.
    nlohmann::json call(const nlohmann::json& request, bool& authed, Client* client);
    nlohmann::json dispatch(const std::string& method, const nlohmann::json& params, bool& authed, Client* client);
    void checkToken(const nlohmann::json& token);
    void deliverNotices();
    void pushNotice(const Notice& n);

    ControlOptions options_;
    ControlBackend& backend_;
    int listenFd_ = -1;
    int port_ = 0;
    int wakeFd_ = -1;     // eventfd: a worker finished a unit
    int reserveFd_ = -1;  // kept open to accept-and-refuse at the fd limit (EMFILE)
    std::chrono::steady_clock::time_point listenPausedUntil_{};
    std::thread thread_;
    std::vector<std::thread> workers_;
    std::atomic<bool> stop_{false};
    std::atomic<int> subscribers_{0};
    // Connections: the vector is the socket thread's; a Client's shared fields (see Client) are
    // guarded by mutex_, and a Client is served by at most one worker at a time.
    std::vector<std::unique_ptr<Client>> clients_;
    std::mutex mutex_;
    std::condition_variable workCv_;
    std::deque<Client*> ready_;  // connections with a request to serve, in turn
    // Wrong tokens, over every connection (auth attempts are rate limited).
    std::mutex authMutex_;
    int wrongTokens_ = 0;
    std::chrono::steady_clock::time_point lastWrongToken_{};
    std::mutex noticeMutex_;
    std::array<Notice, 256> notices_{};
    size_t noticeHead_ = 0, noticeCount_ = 0;
    uint64_t noticesDropped_ = 0;
    std::vector<nlohmann::json> clientEvents_;  // guarded by noticeMutex_
};

}  // namespace posesynth::app
