// The control API's connections (docs/control-api.md, "Serving and limits"): one socket thread
// accepts, reads, splits lines and sends; a few workers serve the requests, one request (or one
// request of a batch) of a connection at a time, taking the connections in turn. A read waits for
// a frame, so a long batch holds its own connection only: the others are served beside it.
#include "control_detail.hpp"

#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>

namespace posesynth::app {

using nlohmann::json;
using namespace control_detail;

namespace {

constexpr size_t kReadChunk = 65536;
constexpr size_t kReadPerPass = size_t(1) << 20;   // then the other connections get their turn
constexpr auto kLinger = std::chrono::seconds(1);  // after the last answer, for the client to close
constexpr auto kAcceptPause = std::chrono::milliseconds(100);
constexpr size_t kInlineBytes = 65536;  // longer requests are parsed by a worker

// The methods whose answer waits for the frame thread (see Methods::onFrame in control.cpp).
bool waitsForAFrame(const std::string& method) {
    return method == "session.info" || method == "converters.list" || method == "weights.get" ||
           method == "parameters.get" || method == "event" || method.starts_with("recording.");
}

// An error line to a connection that is refused, then closed. Best effort: it is a new
// connection, its socket buffer is empty, so the line fits.
void refuse(int fd, const std::string& message) {
    const std::string line = errorLine(kLimit, message) + "\n";
    [[maybe_unused]] const ssize_t n = ::send(fd, line.data(), line.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
    ::close(fd);
}

std::string duration(std::chrono::milliseconds t) {
    return t.count() % 1000 == 0 ? std::to_string(t.count() / 1000) + " s" : std::to_string(t.count()) + " ms";
}

std::string megabytes(size_t bytes) {
    if (bytes % (size_t(1) << 20) == 0) return std::to_string(bytes >> 20) + " MiB";
    return std::to_string(bytes) + " bytes";
}

}  // namespace

void ControlServer::wake() {
    const uint64_t one = 1;
    [[maybe_unused]] const ssize_t n = ::write(wakeFd_, &one, sizeof one);
}

// ---- the socket thread -----------------------------------------------------------------------

void ControlServer::serve() {
    std::vector<pollfd> fds;
    while (!stop_.load()) {
        const Clock::time_point now = Clock::now();
        if (reserveFd_ < 0) reserveFd_ = ::open("/dev/null", O_RDONLY | O_CLOEXEC);
        fds.clear();
        fds.push_back({now < listenPausedUntil_ ? -1 : listenFd_, POLLIN, 0});
        fds.push_back({wakeFd_, POLLIN, 0});
        {
            std::lock_guard lock(mutex_);
            for (auto& c : clients_) {
                short events = 0;
                if (!c->dead && !c->eof && c->pendingBytes < options_.maxPendingBytes) events |= POLLIN;
                if (!c->dead && !c->out.empty()) events |= POLLOUT;
                fds.push_back({events ? c->fd : -1, events, 0});
            }
        }
        ::poll(fds.data(), fds.size(), 10);
        if (fds[1].revents & POLLIN) {
            uint64_t count = 0;
            [[maybe_unused]] const ssize_t n = ::read(wakeFd_, &count, sizeof count);
        }
        for (size_t i = 0; i + 2 < fds.size(); ++i) {  // before accepting: that may close some
            if (!(fds[i + 2].revents & (POLLIN | POLLHUP | POLLERR))) continue;
            Client& c = *clients_[i];
            readFrom(c);
            serveInline(c);
            std::lock_guard lock(mutex_);
            queueIfWaiting(c);
        }
        if (fds[0].revents & POLLIN) acceptConnections();
        deliverNotices();
        for (auto& c : clients_) writeTo(*c);
        checkIdle();
        closeFinished();
    }
}

void ControlServer::acceptConnections() {
    while (true) {
        const int fd = ::accept4(listenFd_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
        if (fd < 0) {
            if (errno == EINTR || errno == ECONNABORTED) continue;
            if ((errno == EMFILE || errno == ENFILE) && reserveFd_ >= 0) {
                // Out of descriptors: the one kept for this takes the connection to refuse it, so it
                // leaves the queue (else poll() reports it again at once, and again).
                ::close(reserveFd_);
                const int spare = ::accept4(listenFd_, nullptr, nullptr, SOCK_CLOEXEC);
                if (spare >= 0)
                    refuse(spare,
                           "too many connections: the session is out of file descriptors (ulimit -n); "
                           "this connection is closed");
                reserveFd_ = ::open("/dev/null", O_RDONLY | O_CLOEXEC);
                if (spare >= 0 && reserveFd_ >= 0) continue;
            }
            if (errno != EAGAIN && errno != EWOULDBLOCK) listenPausedUntil_ = Clock::now() + kAcceptPause;
            return;
        }
        if (clients_.size() >= options_.maxConnections) reapClosed();
        std::lock_guard lock(mutex_);
        if (clients_.size() >= options_.maxConnections) {
            refuse(fd, "too many connections: the control API serves at most " +
                           std::to_string(options_.maxConnections) + " at once; this connection is closed");
            continue;
        }
        const int one = 1;
        ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
        auto c = std::make_unique<Client>();
        c->fd = fd;
        c->lastActive = Clock::now();
        clients_.push_back(std::move(c));
    }
}

// At the cap: connections whose clients have gone (a burst of short connections) are closed
// before a new one is refused for want of room.
void ControlServer::reapClosed() {
    std::vector<pollfd> fds;
    for (auto& c : clients_) fds.push_back({c->eof || c->dead ? -1 : c->fd, POLLIN | POLLRDHUP, 0});
    if (::poll(fds.data(), fds.size(), 0) > 0)
        for (size_t i = 0; i < fds.size(); ++i)
            if (fds[i].revents) readFrom(*clients_[i]);
    closeFinished();
}

void ControlServer::readFrom(Client& c) {
    char buf[kReadChunk];
    for (size_t total = 0; total < kReadPerPass;) {
        const ssize_t n = ::recv(c.fd, buf, sizeof buf, 0);
        if (n == 0) {
            c.eof = true;
            return;
        }
        if (n < 0) {
            if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) c.dead = true;
            return;
        }
        total += size_t(n);
        if (c.shutdownSent) continue;  // closing: what still comes is dropped
        c.in.append(buf, size_t(n));
        takeLines(c);
        if (size_t(n) < sizeof buf) return;
    }
}

// Complete lines go to the connection's queue; a line over the size limit is skipped to its end
// and answered, in its turn, with the size error, and the connection carries on.
void ControlServer::takeLines(Client& c) {
    std::lock_guard lock(mutex_);
    size_t start = 0;
    for (size_t nl; (nl = c.in.find('\n', start)) != std::string::npos; start = nl + 1) {
        if (c.discarding) {
            c.discarding = false;
            continue;
        }
        size_t end = nl;
        if (end > start && c.in[end - 1] == '\r') --end;
        if (c.in.find_first_not_of(" \t", start) >= end) continue;
        if (end - start > options_.maxMessageBytes) {
            c.lines.push_back({{}, true});
            continue;
        }
        c.lines.push_back({c.in.substr(start, end - start), false});
        c.pendingBytes += end - start;
    }
    c.in.erase(0, start);
    if (!c.discarding && c.in.size() > options_.maxMessageBytes) {
        c.lines.push_back({{}, true});
        c.discarding = true;
    }
    if (c.discarding) c.in.clear();
    c.lastActive = Clock::now();
}

// Under mutex_: a connection with requests waiting, that no worker holds, goes to the back of the
// workers' queue (unless too much of what it was sent is still unread).
void ControlServer::queueIfWaiting(Client& c) {
    if (c.busy || c.queued || c.closing || (c.lines.empty() && !c.inBatch) ||
        c.out.size() >= options_.maxUnsentBytes / 2)
        return;
    c.queued = true;
    ready_.push_back(&c);
    workCv_.notify_one();
}

// A request that does not wait for a frame (a change, auth, subscribe, an unknown method) is
// answered here at once when the connection has nothing else in hand: no hand-over to a worker
// and back. Reads, batches and long lines go to the workers.
void ControlServer::serveInline(Client& c) {
    for (int budget = 16; budget > 0; --budget) {
        std::string text;
        {
            std::lock_guard lock(mutex_);
            if (c.busy || c.queued || c.inBatch || c.closing || c.lines.empty() || c.lines.front().oversized ||
                c.lines.front().text.size() > kInlineBytes || c.out.size() >= options_.maxUnsentBytes / 2)
                return;
            text = c.lines.front().text;
        }
        json request = json::parse(text, nullptr, false);
        if (!request.is_object() || !request.contains("method") || !request["method"].is_string() ||
            waitsForAFrame(request["method"].get<std::string>()))
            return;
        bool wasSubscribed = false;
        {
            std::lock_guard lock(mutex_);
            c.lines.pop_front();
            c.pendingBytes -= text.size();
            c.busy = true;
            wasSubscribed = !c.events.empty();
        }
        std::string response;
        try {
            json one = call(request, c.authed, &c);
            if (!one.is_null()) response = one.dump() + "\n";
        } catch (const std::exception& e) {
            response = errorLine(kInternalError, std::string("internal error: ") + e.what()) + "\n";
        }
        std::lock_guard lock(mutex_);
        finishUnit(c, wasSubscribed);
        c.out += response;
    }
}

// Under mutex_: what a served request changed in the connection's shared state.
void ControlServer::finishUnit(Client& c, bool wasSubscribed) {
    c.busy = false;
    c.trusted = c.trusted || c.authed || c.proved;
    c.lastActive = Clock::now();
    const bool subscribed = !c.events.empty();
    if (subscribed != wasSubscribed) subscribers_.fetch_add(subscribed ? 1 : -1);
}

void ControlServer::writeTo(Client& c) {
    std::lock_guard lock(mutex_);
    while (!c.dead && !c.out.empty()) {
        const ssize_t n = ::send(c.fd, c.out.data(), c.out.size(), MSG_NOSIGNAL);
        if (n <= 0) {
            if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) c.dead = true;
            break;
        }
        c.out.erase(0, size_t(n));
    }
    if (c.out.size() > options_.maxUnsentBytes) c.dead = true;  // a subscriber that never reads
    if (c.dead) c.out.clear();
    queueIfWaiting(c);  // answers may have waited while too much was unsent
}

// A connection silent for too long is told so and closed: `idleTimeout` before it showed the
// token, `trustedIdleTimeout` after (never while it is subscribed or has requests in hand).
void ControlServer::checkIdle() {
    const Clock::time_point now = Clock::now();
    std::lock_guard lock(mutex_);
    for (auto& c : clients_) {
        if (c->closing || c->dead || c->busy || c->queued || !c->lines.empty() || c->inBatch) continue;
        if (c->trusted && !c->events.empty()) continue;
        const auto limit = c->trusted ? options_.trustedIdleTimeout : options_.idleTimeout;
        if (now - c->lastActive < limit) continue;
        c->out += errorLine(kLimit, "idle timeout: no request for " + duration(limit) +
                                        (c->trusted ? "" : " and no token shown") + "; the connection is closed") +
                  "\n";
        c->closing = true;
    }
}

// Closes what is done: a dead socket at once; a closing one once its last answer is sent (then it
// shuts down its side and waits a moment for the client to close, so no reset loses the answer);
// one whose client closed its side once everything it asked is answered.
void ControlServer::closeFinished() {
    const Clock::time_point now = Clock::now();
    std::lock_guard lock(mutex_);
    for (size_t i = 0; i < clients_.size();) {
        Client& c = *clients_[i];
        bool close = false;
        if (c.dead && c.queued) {  // nobody reads the answers: do not serve them
            ready_.erase(std::find(ready_.begin(), ready_.end(), &c));
            c.queued = false;
        }
        if (!c.busy && !c.queued) {
            const bool answered = c.lines.empty() && !c.inBatch && c.out.empty();
            if (c.dead) {
                close = true;
            } else if (c.closing && c.out.empty()) {
                if (!c.shutdownSent) {
                    ::shutdown(c.fd, SHUT_WR);
                    c.shutdownSent = true;
                    c.closeBy = now + kLinger;
                }
                close = c.eof || now >= c.closeBy;
            } else if (c.eof && answered) {
                close = true;
            }
        }
        if (!close) {
            ++i;
            continue;
        }
        if (!c.events.empty()) subscribers_.fetch_sub(1);
        ::close(c.fd);
        clients_.erase(clients_.begin() + long(i));
    }
}

// ---- the workers -----------------------------------------------------------------------------

void ControlServer::work() {
    std::unique_lock lock(mutex_);
    while (true) {
        workCv_.wait(lock, [&] { return stop_.load() || !ready_.empty(); });
        if (stop_.load()) return;
        Client* c = ready_.front();
        ready_.pop_front();
        c->queued = false;
        c->busy = true;
        const bool wasSubscribed = !c->events.empty();
        lock.unlock();
        serveOneUnit(*c);
        lock.lock();
        finishUnit(*c, wasSubscribed);
        queueIfWaiting(*c);  // at the back: the other connections first
        wake();
    }
}

// One step of a connection: the next line (a request, or a batch whose first request it serves)
// or the next request of the batch in hand.
bool ControlServer::serveOneUnit(Client& c) {
    std::string response;
    try {
        if (!c.inBatch) {
            Client::Line line;
            {
                std::lock_guard lock(mutex_);
                if (c.lines.empty()) return false;
                line = std::move(c.lines.front());
                c.lines.pop_front();
                c.pendingBytes -= line.text.size();
            }
            response = answerLine(line.text, line.oversized, c);
        }
        if (c.inBatch) {
            json one = call(c.batch[c.batchNext++], c.authed, &c);
            if (!one.is_null()) c.batchOut.push_back(std::move(one));
            if (c.batchNext == c.batch.size()) {
                c.inBatch = false;
                if (!c.batchOut.empty()) response = c.batchOut.dump();
                c.batch = c.batchOut = nullptr;
            }
        }
    } catch (const std::exception& e) {
        c.inBatch = false;
        c.batch = c.batchOut = nullptr;
        response = errorLine(kInternalError, std::string("internal error: ") + e.what());
    }
    if (!response.empty()) {
        std::lock_guard lock(mutex_);
        c.out += response + "\n";
    }
    return true;
}

// A line: the answer to a request, an error, or (a batch) nothing yet: its requests are served
// one per turn from c.batch.
std::string ControlServer::answerLine(const std::string& text, bool oversized, Client& c) {
    if (oversized)
        return errorLine(kInvalidRequest, "invalid request: a message (one line) may be at most " +
                                              megabytes(options_.maxMessageBytes) +
                                              "; this one is longer and was skipped: split the batch");
    json request = json::parse(text, nullptr, false);
    if (request.is_discarded()) return errorLine(kParseError, describeBadJson(text));
    if (!request.is_array()) {
        json one = call(request, c.authed, &c);
        return one.is_null() ? std::string() : one.dump();
    }
    if (request.empty()) return errorLine(kInvalidRequest, "invalid request: empty batch");
    if (request.size() > options_.maxBatch)
        return errorLine(kInvalidRequest, "invalid request: a batch of " + std::to_string(request.size()) +
                                              " requests; at most " + std::to_string(options_.maxBatch) +
                                              " in one batch");
    c.batch = std::move(request);
    c.batchOut = json::array();
    c.batchNext = 0;
    c.inBatch = true;
    return {};
}

// ---- notifications ---------------------------------------------------------------------------

void ControlServer::deliverNotices() {
    std::vector<Notice> notices;
    std::vector<json> events;
    {
        std::lock_guard lock(noticeMutex_);
        notices.reserve(noticeCount_);
        for (size_t i = 0; i < noticeCount_; ++i) notices.push_back(notices_[(noticeHead_ + i) % notices_.size()]);
        noticeHead_ = noticeCount_ = 0;
        events.swap(clientEvents_);
    }
    if (notices.empty() && events.empty()) return;
    const auto& users = backend_.users();
    std::lock_guard lock(mutex_);
    for (auto& c : clients_) {
        if (c->events.empty() || c->dead) continue;
        for (const Notice& n : notices) {
            if (n.kind == Notice::Kind::Frame) {
                if (!c->events.count("frame")) continue;
                ++c->count;
                c->sumMs += n.value;
                c->maxMs = std::max(c->maxMs, n.value);
                if (n.frame % c->frameEvery != 0) continue;
                const json m = {{"jsonrpc", "2.0"},
                                {"method", "frame"},
                                {"params",
                                 {{"frame", n.frame},
                                  {"frame_ms", n.value},
                                  {"mean_ms", c->sumMs / double(c->count)},
                                  {"max_ms", c->maxMs},
                                  {"frames", c->count}}}};
                c->out += m.dump() + "\n";
                c->count = 0;
                c->sumMs = c->maxMs = 0.0;
            } else {
                const char* name = n.kind == Notice::Kind::BindLost ? "bind_lost" : "bind_found";
                if (!c->events.count(name)) continue;
                const json m = {{"jsonrpc", "2.0"},
                                {"method", name},
                                {"params",
                                 {{"frame", n.frame},
                                  {"user", n.user < users.size() ? users[n.user] : std::to_string(n.user)},
                                  {"bind", core::bindName(static_cast<core::BindPoint>(n.bind))}}}};
                c->out += m.dump() + "\n";
            }
        }
        for (const json& e : events)
            if (c->events.count(e["method"].get<std::string>())) c->out += e.dump() + "\n";
    }
}

}  // namespace posesynth::app
