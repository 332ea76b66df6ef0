#include "posesynth/app/control.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <set>

namespace posesynth::app {

using nlohmann::json;

// ---- FrameGate -------------------------------------------------------------------------------

bool FrameGate::run(std::function<void()> job, std::chrono::milliseconds timeout) {
    auto p = std::make_shared<Pending>();
    p->job = std::move(job);
    std::unique_lock lock(mutex_);
    queue_.push_back(p);
    any_.store(true, std::memory_order_release);
    if (cv_.wait_for(lock, timeout, [&] { return p->done; })) return true;
    // Not run yet: take it back. (poll() marks a job done only after running it, under the lock
    // it took the job with, so a job that started is waited for.)
    auto it = std::find(queue_.begin(), queue_.end(), p);
    if (it != queue_.end()) {
        queue_.erase(it);
        p->cancelled = true;
        if (queue_.empty()) any_.store(false, std::memory_order_release);
        return false;
    }
    cv_.wait(lock, [&] { return p->done; });
    return true;
}

void FrameGate::poll() {
    if (!any_.load(std::memory_order_acquire)) return;
    std::unique_lock lock(mutex_);
    while (!queue_.empty()) {
        std::shared_ptr<Pending> p = std::move(queue_.front());
        queue_.pop_front();
        lock.unlock();
        p->job();
        lock.lock();
        p->done = true;
    }
    any_.store(false, std::memory_order_release);
    lock.unlock();
    cv_.notify_all();
}

// ---- the server ------------------------------------------------------------------------------

namespace {

constexpr int kParseError = -32700;
constexpr int kInvalidRequest = -32600;
constexpr int kMethodNotFound = -32601;
constexpr int kInvalidParams = -32602;
constexpr int kUnauthorized = -32001;
constexpr int kFrameLoopBusy = -32002;
constexpr int kRecordingError = -32003;
constexpr size_t kMaxLine = 1u << 20;

struct RpcError {
    int code;
    std::string message;
};

[[noreturn]] void invalidParams(std::string message) {
    throw RpcError{kInvalidParams, std::move(message)};
}

const char* kEvents[] = {"frame", "bind_lost", "bind_found", "client_joined", "client_left"};

std::string joined(const std::vector<std::string>& items) {
    std::string out;
    for (const std::string& s : items) out += (out.empty() ? "" : ", ") + s;
    return out.empty() ? "none" : out;
}

std::optional<uint64_t> atFrame(const json& params) {
    if (!params.contains("at_frame") || params["at_frame"].is_null()) return std::nullopt;
    const json& f = params["at_frame"];
    if (!f.is_number_integer() || f.get<int64_t>() < 0)
        invalidParams("at_frame must be a non-negative integer (a frame number)");
    return f.get<uint64_t>();
}

std::string stringParam(const json& params, const char* key) {
    if (!params.contains(key)) invalidParams(std::string("missing '") + key + "'");
    if (!params[key].is_string()) invalidParams(std::string("'") + key + "' must be a string");
    return params[key].get<std::string>();
}

double numberValue(const json& v, const std::string& what) {
    if (!v.is_number()) invalidParams(what + " must be a number");
    return v.get<double>();
}

}  // namespace

struct ControlServer::Client {
    int fd = -1;
    std::string in, out;
    bool authed = false;
    bool closing = false;
    std::set<std::string> events;
    uint64_t frameEvery = 90;
    uint64_t count = 0;
    double sumMs = 0.0, maxMs = 0.0;
};

ControlServer::ControlServer(const ControlOptions& options, ControlBackend& backend)
    : options_(options), backend_(backend) {}

core::Result<std::unique_ptr<ControlServer>> ControlServer::start(const ControlOptions& options,
                                                                  ControlBackend& backend) {
    if (options.token.empty()) return core::Status::error("control API: no token (give a token file)");
    std::unique_ptr<ControlServer> s(new ControlServer(options, backend));
    s->listenFd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (s->listenFd_ < 0) return core::Status::error(std::string("control API: socket: ") + std::strerror(errno));
    const int one = 1;
    ::setsockopt(s->listenFd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(uint16_t(options.port));
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);  // local scripts only
    if (::bind(s->listenFd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0 || ::listen(s->listenFd_, 8) != 0)
        return core::Status::error("control API: cannot listen on 127.0.0.1:" + std::to_string(options.port) + ": " +
                                   std::strerror(errno));
    socklen_t len = sizeof addr;
    ::getsockname(s->listenFd_, reinterpret_cast<sockaddr*>(&addr), &len);
    s->port_ = ntohs(addr.sin_port);
    ::fcntl(s->listenFd_, F_SETFL, O_NONBLOCK);
    s->thread_ = std::thread([p = s.get()] { p->serve(); });
    return s;
}

ControlServer::~ControlServer() {
    stop_.store(true);
    if (thread_.joinable()) thread_.join();
    for (auto& c : clients_) ::close(c->fd);
    if (listenFd_ >= 0) ::close(listenFd_);
}

void ControlServer::pushNotice(const Notice& n) {
    std::lock_guard lock(noticeMutex_);
    if (noticeCount_ == notices_.size()) {  // the server thread fell behind: drop the oldest
        noticeHead_ = (noticeHead_ + 1) % notices_.size();
        --noticeCount_;
        ++noticesDropped_;
    }
    notices_[(noticeHead_ + noticeCount_) % notices_.size()] = n;
    ++noticeCount_;
}

void ControlServer::frameDone(uint64_t frame, double frameMs) {
    if (!hasSubscribers()) return;
    pushNotice({Notice::Kind::Frame, frame, frameMs, 0, 0});
}

void ControlServer::bindChanged(uint64_t frame, size_t user, size_t bind, bool lost) {
    if (!hasSubscribers()) return;
    pushNotice({lost ? Notice::Kind::BindLost : Notice::Kind::BindFound, frame, 0.0, uint32_t(user), uint32_t(bind)});
}

void ControlServer::clientChanged(bool joinedNow, const std::string& name) {
    std::lock_guard lock(noticeMutex_);
    clientEvents_.push_back(
        {{"jsonrpc", "2.0"}, {"method", joinedNow ? "client_joined" : "client_left"}, {"params", {{"name", name}}}});
}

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
    for (auto& c : clients_) {
        if (c->events.empty()) continue;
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

void ControlServer::serve() {
    std::vector<pollfd> fds;
    char buf[65536];
    while (!stop_.load()) {
        fds.clear();
        fds.push_back({listenFd_, POLLIN, 0});
        for (auto& c : clients_) fds.push_back({c->fd, short(POLLIN | (c->out.empty() ? 0 : POLLOUT)), 0});
        ::poll(fds.data(), fds.size(), 10);
        if (fds[0].revents & POLLIN) {
            while (true) {
                const int fd = ::accept4(listenFd_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
                if (fd < 0) break;
                const int one = 1;
                ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
                auto c = std::make_unique<Client>();
                c->fd = fd;
                clients_.push_back(std::move(c));
            }
        }
        for (size_t i = 1; i < fds.size() && i - 1 < clients_.size(); ++i) {
            Client& c = *clients_[i - 1];
            if (!(fds[i].revents & (POLLIN | POLLHUP | POLLERR))) continue;
            const ssize_t n = ::recv(c.fd, buf, sizeof buf, 0);
            if (n <= 0) {
                if (n == 0 || (errno != EAGAIN && errno != EINTR)) c.closing = true;
                continue;
            }
            c.in.append(buf, size_t(n));
            size_t start = 0;
            for (size_t nl; (nl = c.in.find('\n', start)) != std::string::npos; start = nl + 1) {
                std::string line = c.in.substr(start, nl - start);
                if (!line.empty() && line.back() == '\r') line.pop_back();
                if (line.find_first_not_of(" \t") == std::string::npos) continue;
                bool wasSubscribed = !c.events.empty();
                std::string response;
                try {
                    json request = json::parse(line, nullptr, false);
                    if (request.is_discarded()) {
                        response = json{{"jsonrpc", "2.0"},
                                        {"id", nullptr},
                                        {"error", {{"code", kParseError}, {"message", "parse error: not valid JSON"}}}}
                                       .dump();
                    } else if (request.is_array()) {
                        json out = json::array();
                        for (const json& r : request) {
                            json one = call(r, c.authed, &c);
                            if (!one.is_null()) out.push_back(std::move(one));
                        }
                        if (request.empty())
                            out = {{"jsonrpc", "2.0"},
                                   {"id", nullptr},
                                   {"error", {{"code", kInvalidRequest}, {"message", "invalid request: empty batch"}}}};
                        if (!out.empty()) response = out.dump();
                    } else {
                        json one = call(request, c.authed, &c);
                        if (!one.is_null()) response = one.dump();
                    }
                } catch (const std::exception& e) {
                    response =
                        json{{"jsonrpc", "2.0"},
                             {"id", nullptr},
                             {"error", {{"code", -32603}, {"message", std::string("internal error: ") + e.what()}}}}
                            .dump();
                }
                if (!response.empty()) c.out += response + "\n";
                const bool subscribed = !c.events.empty();
                if (subscribed != wasSubscribed) subscribers_.fetch_add(subscribed ? 1 : -1);
            }
            c.in.erase(0, start);
            if (c.in.size() > kMaxLine) {
                c.out += json{{"jsonrpc", "2.0"},
                              {"id", nullptr},
                              {"error",
                               {{"code", kParseError},
                                {"message", "parse error: message longer than 1 MiB without a line end"}}}}
                             .dump() +
                         "\n";
                c.in.clear();
                c.closing = true;
            }
        }
        deliverNotices();
        for (auto& c : clients_) {
            while (!c->out.empty()) {
                const ssize_t n = ::send(c->fd, c->out.data(), c->out.size(), MSG_NOSIGNAL);
                if (n <= 0) {
                    if (n < 0 && errno != EAGAIN && errno != EINTR) c->closing = true, c->out.clear();
                    break;
                }
                c->out.erase(0, size_t(n));
            }
            if (c->out.size() > (16u << 20)) {  // a subscriber that never reads
                c->out.clear();
                c->closing = true;
            }
        }
        for (size_t i = 0; i < clients_.size();) {
            Client& c = *clients_[i];
            if (c.closing && c.out.empty()) {
                if (!c.events.empty()) subscribers_.fetch_sub(1);
                ::close(c.fd);
                clients_.erase(clients_.begin() + long(i));
            } else {
                ++i;
            }
        }
    }
}

std::string ControlServer::handle(const std::string& line, bool& authed) {
    json request = json::parse(line, nullptr, false);
    if (request.is_discarded())
        return json{{"jsonrpc", "2.0"},
                    {"id", nullptr},
                    {"error", {{"code", kParseError}, {"message", "parse error: not valid JSON"}}}}
            .dump();
    json r = call(request, authed, nullptr);
    return r.is_null() ? std::string() : r.dump();
}

json ControlServer::call(const json& request, bool& authed, Client* client) {
    json id = nullptr;
    auto error = [&](int code, const std::string& message) {
        return json{{"jsonrpc", "2.0"}, {"id", id}, {"error", {{"code", code}, {"message", message}}}};
    };
    if (!request.is_object()) return error(kInvalidRequest, "invalid request: expected a JSON object");
    const bool notification = !request.contains("id");
    if (request.contains("id")) {
        const json& i = request["id"];
        if (!i.is_string() && !i.is_number() && !i.is_null())
            return error(kInvalidRequest, "invalid request: id must be a string, number or null");
        id = i;
    }
    if (request.value("jsonrpc", json()) != "2.0")
        return error(kInvalidRequest, "invalid request: \"jsonrpc\" must be \"2.0\"");
    if (!request.contains("method") || !request["method"].is_string())
        return error(kInvalidRequest, "invalid request: \"method\" must be a string");
    const std::string method = request["method"].get<std::string>();
    json params = request.value("params", json::object());
    if (!params.is_object())
        return error(kInvalidParams, "invalid params: \"params\" must be an object (named parameters)");
    json result;
    try {
        if (method != "auth" && !authed) {
            if (!params.contains("token"))
                throw RpcError{kUnauthorized, "unauthorized: call auth with the token first, or pass params.token"};
            if (!params["token"].is_string() || params["token"].get<std::string>() != options_.token)
                throw RpcError{kUnauthorized, "unauthorized: wrong token"};
        }
        result = dispatch(method, params, authed, client);
    } catch (const RpcError& e) {
        if (notification) return nullptr;
        return error(e.code, (e.code == kInvalidParams ? "invalid params: " : "") + e.message);
    } catch (const json::exception& e) {
        if (notification) return nullptr;
        return error(kInvalidParams, std::string("invalid params: ") + e.what());
    }
    if (notification) return nullptr;
    return json{{"jsonrpc", "2.0"}, {"id", id}, {"result", result}};
}

json ControlServer::dispatch(const std::string& method, const json& params, bool& authed, Client* client) {
    core::Graph& graph = backend_.graph();
    core::ParameterPath& path = backend_.parameters();
    auto onFrame = [&](const std::function<void()>& job) {
        if (!backend_.gate().run(job, options_.frameTimeout))
            throw RpcError{kFrameLoopBusy, "the frame loop did not answer within " +
                                               std::to_string(options_.frameTimeout.count()) +
                                               " ms (is the session running?)"};
    };
    auto converterNamed = [&](const std::string& name) -> core::Converter& {
        if (core::Converter* c = graph.findConverter(name)) return *c;
        std::vector<std::string> names;
        for (size_t i = 0; i < graph.converterCount(); ++i) names.push_back(graph.converter(i).name());
        invalidParams("no converter named '" + name + "' (converters: " + joined(names) + ")");
    };
    auto submit = [&](std::vector<core::ParameterChange> batch, const json& p) {
        const auto at = atFrame(p);
        if (core::Status s = path.submit(std::move(batch), at, "api"); !s) invalidParams(s.message());
        return json{{"queued", true}, {"at_frame", at ? json(*at) : json(nullptr)}};
    };

    if (method == "auth") {
        if (!params.contains("token") || !params["token"].is_string()) invalidParams("auth needs {\"token\": \"...\"}");
        if (params["token"].get<std::string>() != options_.token)
            throw RpcError{kUnauthorized, "unauthorized: wrong token"};
        authed = true;
        return {{"ok", true}};
    }
    if (method == "session.info") {
        json out = {{"experiment", backend_.experimentName()}, {"users", backend_.users()}};
        onFrame([&] {
            out["frame"] = backend_.frame();
            out["time"] = backend_.time();
            auto rec = backend_.recording("status", "");
            out["recording"] = rec ? rec.value() : json(nullptr);
        });
        return out;
    }
    if (method == "converters.list") {
        json out = json::array();
        onFrame([&] {
            for (size_t i = 0; i < graph.converterCount(); ++i) {
                const core::Converter& c = graph.converter(i);
                json ps = json::array();
                for (const core::ParameterInfo& p : c.parameters())
                    ps.push_back({{"name", p.name},
                                  {"min", p.minValue},
                                  {"max", p.maxValue},
                                  {"value", c.parameterAsSet(p).value_or(0.0)},
                                  {"description", p.description}});
                json e = {{"name", c.name()},     {"type", c.typeName()}, {"enabled", c.enabled()},
                          {"inputs", c.inputs()}, {"output", c.output()}, {"parameters", ps}};
                if (!c.rigName().empty()) e["user"] = std::string(c.rigName());
                out.push_back(std::move(e));
            }
        });
        return out;
    }
    if (method == "weights.get" || method == "weights.set") {
        core::Converter& c = converterNamed(stringParam(params, "converter"));
        // The converter's weight grid: the parameters it declares as (input, group) cells.
        std::vector<core::ParameterInfo> cells;
        std::vector<std::string> groups;
        for (core::ParameterInfo& p : c.parameters()) {
            if (!p.weight) continue;
            if (std::find(groups.begin(), groups.end(), p.weight->group) == groups.end())
                groups.push_back(p.weight->group);
            cells.push_back(std::move(p));
        }
        if (cells.empty())
            invalidParams("converter '" + c.name() + "' is a " + std::string(c.typeName()) + ", not a mixer");
        auto cell = [&cells](const std::string& input, const std::string& group) -> const core::ParameterInfo* {
            for (const core::ParameterInfo& p : cells)
                if (p.weight->input == input && p.weight->group == group) return &p;
            return nullptr;
        };
        if (method == "weights.get") {
            json out = {
                {"converter", c.name()}, {"inputs", c.inputs()}, {"groups", groups}, {"weights", json::object()}};
            onFrame([&] {
                for (const core::ParameterInfo& p : cells)
                    out["weights"][p.weight->input][p.weight->group] = c.parameterAsSet(p).value_or(0.0);
            });
            return out;
        }
        if (!params.contains("weights") || !params["weights"].is_object() || params["weights"].empty())
            invalidParams("weights.set needs \"weights\": {input: weight} or {input: {group: weight}}");
        std::vector<std::string> only = groups;
        if (params.contains("groups")) {
            if (!params["groups"].is_array() || params["groups"].empty())
                invalidParams("'groups' must be a non-empty array of joint group names");
            only.clear();
            for (const json& g : params["groups"]) {
                if (!g.is_string() || std::find(groups.begin(), groups.end(), g.get<std::string>()) == groups.end())
                    invalidParams("mixer '" + c.name() + "' has no joint group " + g.dump() +
                                  " (groups: " + joined(groups) + ")");
                only.push_back(g.get<std::string>());
            }
        }
        std::vector<core::ParameterChange> batch;
        for (const auto& [input, w] : params["weights"].items()) {
            if (std::find(c.inputs().begin(), c.inputs().end(), input) == c.inputs().end())
                invalidParams("mixer '" + c.name() + "' has no input '" + input + "' (inputs: " + joined(c.inputs()) +
                              ")");
            if (w.is_object()) {
                for (const auto& [group, v] : w.items()) {
                    const core::ParameterInfo* p = cell(input, group);
                    if (!p)
                        invalidParams("mixer '" + c.name() + "' has no joint group '" + group +
                                      "' (groups: " + joined(groups) + ")");
                    batch.push_back({core::ParameterChange::Kind::Parameter, c.name(), p->name,
                                     numberValue(v, "weight of '" + input + "' for '" + group + "'")});
                }
            } else {
                const double v = numberValue(w, "weight of '" + input + "'");
                for (const std::string& g : only)
                    if (const core::ParameterInfo* p = cell(input, g))
                        batch.push_back({core::ParameterChange::Kind::Parameter, c.name(), p->name, v});
            }
        }
        return submit(std::move(batch), params);
    }
    if (method == "parameters.get") {
        core::Converter& c = converterNamed(stringParam(params, "converter"));
        std::vector<core::ParameterInfo> infos = c.parameters();
        std::vector<std::string> names;
        for (const core::ParameterInfo& p : infos) names.push_back(p.name);
        if (params.contains("name")) {
            const std::string name = stringParam(params, "name");
            if (std::find(names.begin(), names.end(), name) == names.end())
                invalidParams("converter '" + c.name() + "' has no parameter '" + name + "' (it has: " + joined(names) +
                              ")");
            names = {name};
        }
        json out = {{"converter", c.name()}, {"values", json::object()}};
        onFrame([&] {
            out["enabled"] = c.enabled();
            for (const core::ParameterInfo& p : infos)
                if (std::find(names.begin(), names.end(), p.name) != names.end())
                    out["values"][p.name] = c.parameterAsSet(p).value_or(0.0);
        });
        return out;
    }
    if (method == "parameters.set") {
        std::vector<core::ParameterChange> batch;
        auto add = [&](const json& item) {
            if (!item.is_object()) invalidParams("each change must be {\"converter\", \"name\", \"value\"}");
            const std::string conv = stringParam(item, "converter");
            converterNamed(conv);
            if (item.contains("values")) {
                if (!item["values"].is_object()) invalidParams("'values' must be an object {parameter: value}");
                for (const auto& [n, v] : item["values"].items())
                    batch.push_back({core::ParameterChange::Kind::Parameter, conv, n, numberValue(v, conv + "." + n)});
                return;
            }
            const std::string name = stringParam(item, "name");
            if (!item.contains("value")) invalidParams("missing 'value' for " + conv + "." + name);
            batch.push_back(
                {core::ParameterChange::Kind::Parameter, conv, name, numberValue(item["value"], conv + "." + name)});
        };
        if (params.contains("changes")) {
            if (!params["changes"].is_array() || params["changes"].empty())
                invalidParams("'changes' must be a non-empty array");
            for (const json& item : params["changes"]) add(item);
        } else {
            add(params);
        }
        return submit(std::move(batch), params);
    }
    if (method == "converters.enable") {
        if (!params.contains("enabled") || !params["enabled"].is_boolean())
            invalidParams("'enabled' must be true or false");
        const double on = params["enabled"].get<bool>() ? 1.0 : 0.0;
        std::vector<core::ParameterChange> batch;
        if (params.contains("converters")) {
            if (!params["converters"].is_array() || params["converters"].empty())
                invalidParams("'converters' must be a non-empty array of names");
            for (const json& n : params["converters"]) {
                if (!n.is_string()) invalidParams("'converters' must hold names");
                batch.push_back(
                    {core::ParameterChange::Kind::Enable, converterNamed(n.get<std::string>()).name(), {}, on});
            }
        } else {
            batch.push_back(
                {core::ParameterChange::Kind::Enable, converterNamed(stringParam(params, "converter")).name(), {}, on});
        }
        return submit(std::move(batch), params);
    }
    if (method == "calibrate") {
        const std::string user = stringParam(params, "user");
        std::vector<core::ParameterChange> batch;
        for (size_t i = 0; i < graph.converterCount(); ++i) {
            const core::Converter& c = graph.converter(i);
            const core::ParameterChange change{core::ParameterChange::Kind::Parameter, c.name(),
                                               std::string(core::kCalibrateParameter.name), 1.0};
            if (c.rigName() == user && path.check(change)) batch.push_back(change);
        }
        if (batch.empty())
            invalidParams("no converter calibrates user '" + user + "' (users: " + joined(backend_.users()) + ")");
        json out = submit(std::move(batch), params);
        out["user"] = user;
        return out;
    }
    if (method == "event") {
        const std::string label = stringParam(params, "label");
        if (label.empty()) invalidParams("'label' must not be empty");
        const std::string payload = params.contains("payload") ? params["payload"].dump() : std::string("null");
        uint64_t frame = 0;
        onFrame([&] {
            backend_.markEvent(label, payload);
            frame = backend_.frame();
        });
        return {{"label", label}, {"frame", frame}};
    }
    if (method == "recording.start" || method == "recording.stop" || method == "recording.rotate" ||
        method == "recording.status") {
        const std::string action = method.substr(std::string("recording.").size());
        std::string dir;
        if (params.contains("dir")) dir = stringParam(params, "dir");
        core::Result<json> out = core::Status::error("not run");
        onFrame([&] { out = backend_.recording(action, dir); });
        if (!out) throw RpcError{kRecordingError, out.message()};
        return out.value();
    }
    if (method == "subscribe" || method == "unsubscribe") {
        if (!client) invalidParams("subscriptions need a connection");
        std::set<std::string> events;
        if (params.contains("events")) {
            if (!params["events"].is_array()) invalidParams("'events' must be an array of names");
            for (const json& e : params["events"]) {
                const std::string name = e.is_string() ? e.get<std::string>() : e.dump();
                if (std::find(std::begin(kEvents), std::end(kEvents), name) == std::end(kEvents))
                    invalidParams("unknown event '" + name +
                                  "' (events: frame, bind_lost, bind_found, client_joined, client_left)");
                events.insert(name);
            }
        } else {
            events.insert(std::begin(kEvents), std::end(kEvents));
        }
        if (method == "unsubscribe") {
            for (const std::string& e : events) client->events.erase(e);
        } else {
            if (params.contains("frame_every")) {
                const json& n = params["frame_every"];
                if (!n.is_number_integer() || n.get<int64_t>() < 1)
                    invalidParams("'frame_every' must be a positive integer");
                client->frameEvery = n.get<uint64_t>();
            }
            client->events.insert(events.begin(), events.end());
        }
        return {{"events", client->events}, {"frame_every", client->frameEvery}};
    }
    throw RpcError{
        kMethodNotFound,
        "unknown method '" + method +
            "' (methods: auth, session.info, converters.list, converters.enable, weights.get, weights.set, "
            "parameters.get, parameters.set, calibrate, event, recording.start, recording.stop, recording.rotate, "
            "recording.status, subscribe, unsubscribe)"};
}

}  // namespace posesynth::app
