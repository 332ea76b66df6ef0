#include "control_detail.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <set>
#include <utility>

namespace posesynth::app {

using nlohmann::json;
using namespace control_detail;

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

constexpr int kBacklog = 4096;  // the kernel caps it at net.core.somaxconn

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

// Compares every byte whatever the first difference, so the time taken tells nothing.
bool sameToken(const std::string& a, const std::string& b) {
    unsigned diff = a.size() == b.size() ? 0u : 1u;
    for (size_t i = 0; i < a.size(); ++i) diff |= unsigned(uint8_t(a[i]) ^ uint8_t(i < b.size() ? b[i] : 0));
    return diff == 0;
}

std::string readToken(const std::string& tokenFile, core::Status& status) {
    if (tokenFile.empty()) {
        status = core::Status::error("control API: needs a token file (--control-token FILE or [control] token_file)");
        return {};
    }
    std::ifstream in(tokenFile);
    if (!in) {
        status = core::Status::error("control API: " + tokenFile + ": cannot read the token file");
        return {};
    }
    std::string token;
    std::getline(in, token);
    while (!token.empty() && (token.back() == '\r' || token.back() == ' ' || token.back() == '\t')) token.pop_back();
    if (token.empty())
        status = core::Status::error("control API: " + tokenFile + ": the first line (the token) is empty");
    return token;
}

}  // namespace

// ---- the listening socket, opened before the session is set up --------------------------------

PreparedControl& PreparedControl::operator=(PreparedControl&& o) noexcept {
    if (this != &o) {
        if (listenFd_ >= 0) ::close(listenFd_);
        options = std::move(o.options);
        listenFd_ = std::exchange(o.listenFd_, -1);
        port_ = o.port_;
        tokenFile_ = std::move(o.tokenFile_);
    }
    return *this;
}

PreparedControl::~PreparedControl() {
    if (listenFd_ >= 0) ::close(listenFd_);
}

core::Result<PreparedControl> listenForControl(ControlOptions options, std::string tokenFile) {
    if (options.token.empty()) return core::Status::error("control API: no token (give a token file)");
    PreparedControl p;
    p.listenFd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (p.listenFd_ < 0) return core::Status::error(std::string("control API: socket: ") + std::strerror(errno));
    const int one = 1;
    ::setsockopt(p.listenFd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(uint16_t(options.port));
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);  // local scripts only
    if (::bind(p.listenFd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0 ||
        ::listen(p.listenFd_, kBacklog) != 0)
        return core::Status::error("control API: cannot listen on 127.0.0.1:" + std::to_string(options.port) + ": " +
                                   std::strerror(errno));
    socklen_t len = sizeof addr;
    ::getsockname(p.listenFd_, reinterpret_cast<sockaddr*>(&addr), &len);
    p.port_ = ntohs(addr.sin_port);
    ::fcntl(p.listenFd_, F_SETFL, O_NONBLOCK);
    p.options = std::move(options);
    p.tokenFile_ = std::move(tokenFile);
    return p;
}

core::Result<PreparedControl> prepareControl(const config::ControlSpec& file, int portFlag,
                                             const std::string& tokenFlag) {
    const int port = portFlag >= 0 ? portFlag : (file.port > 0 ? file.port : -1);
    if (port < 0) return PreparedControl{};
    const std::string tokenFile = !tokenFlag.empty() ? tokenFlag : file.tokenFile;
    core::Status status;
    ControlOptions options;
    options.port = port;
    options.token = readToken(tokenFile, status);
    if (!status) return status;
    return listenForControl(std::move(options), tokenFile);
}

ControlServer::ControlServer(const ControlOptions& options, ControlBackend& backend)
    : options_(options), backend_(backend) {}

core::Result<std::unique_ptr<ControlServer>> ControlServer::start(const ControlOptions& options,
                                                                  ControlBackend& backend) {
    auto prepared = listenForControl(options);
    if (!prepared) return core::Status::error(prepared.message());
    return start(std::move(prepared.value()), backend);
}

core::Result<std::unique_ptr<ControlServer>> ControlServer::start(PreparedControl prepared, ControlBackend& backend) {
    if (!prepared.active()) return core::Status::error("control API: no listening socket");
    std::unique_ptr<ControlServer> s(new ControlServer(prepared.options, backend));
    s->listenFd_ = std::exchange(prepared.listenFd_, -1);
    s->port_ = prepared.port_;
    s->wakeFd_ = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
    if (s->wakeFd_ < 0) return core::Status::error(std::string("control API: eventfd: ") + std::strerror(errno));
    s->reserveFd_ = ::open("/dev/null", O_RDONLY | O_CLOEXEC);
    s->thread_ = std::thread([p = s.get()] { p->serve(); });
    for (size_t i = 0; i < std::max<size_t>(1, s->options_.workers); ++i)
        s->workers_.emplace_back([p = s.get()] { p->work(); });
    return s;
}

ControlServer::~ControlServer() {
    {
        std::lock_guard lock(mutex_);
        stop_.store(true);
    }
    workCv_.notify_all();
    if (thread_.joinable()) thread_.join();
    for (std::thread& w : workers_) w.join();
    for (auto& c : clients_) ::close(c->fd);
    for (int fd : {listenFd_, wakeFd_, reserveFd_})
        if (fd >= 0) ::close(fd);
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

std::string ControlServer::handle(const std::string& line, bool& authed) {
    json request = json::parse(line, nullptr, false);
    if (request.is_discarded()) return errorLine(kParseError, describeBadJson(line));
    json r = call(request, authed, nullptr);
    return r.is_null() ? std::string() : r.dump();
}

// A wrong token is answered at once up to `freeWrongTokens` of them (over every connection);
// after that at most one token a `wrongTokenGap` is checked, the others refused unseen, until a
// minute passes without a wrong one.
void ControlServer::checkToken(const json& token) {
    std::lock_guard lock(authMutex_);
    const Clock::time_point now = Clock::now();
    if (wrongTokens_ > 0 && now - lastWrongToken_ > std::chrono::minutes(1)) wrongTokens_ = 0;
    if (wrongTokens_ >= options_.freeWrongTokens && now < lastWrongToken_ + options_.wrongTokenGap) {
        const auto wait =
            std::chrono::ceil<std::chrono::milliseconds>(lastWrongToken_ + options_.wrongTokenGap - now).count();
        throw RpcError{kTooManyWrongTokens, "too many wrong tokens: none is checked for another " +
                                                std::to_string(wait) + " ms (after " +
                                                std::to_string(options_.freeWrongTokens) + " wrong tokens, one per " +
                                                std::to_string(options_.wrongTokenGap.count()) + " ms)"};
    }
    if (!token.is_string() || !sameToken(token.get<std::string>(), options_.token)) {
        ++wrongTokens_;
        lastWrongToken_ = now;
        throw RpcError{kUnauthorized, "unauthorized: wrong token"};
    }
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
            checkToken(params["token"]);
            if (client) client->proved = true;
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

// ---- the methods -------------------------------------------------------------------------------

// One request's context; each method a function of its own, its body as the method table reads.
struct ControlServer::Methods {
    ControlServer& server;
    ControlBackend& backend_;
    const json& params;
    bool& authed;
    Client* client;
    core::Graph& graph;
    core::ParameterPath& path;

    void onFrame(const std::function<void()>& job) {
        if (!backend_.gate().run(job, server.options_.frameTimeout))
            throw RpcError{kFrameLoopBusy, "the frame loop did not answer within " +
                                               std::to_string(server.options_.frameTimeout.count()) +
                                               " ms (is the session running?)"};
    }
    core::Converter& converterNamed(const std::string& name) {
        if (core::Converter* c = graph.findConverter(name)) return *c;
        std::vector<std::string> names;
        for (size_t i = 0; i < graph.converterCount(); ++i) names.push_back(graph.converter(i).name());
        invalidParams("no converter named '" + name + "' (converters: " + joined(names) + ")");
    }
    json submit(std::vector<core::ParameterChange> batch, const json& p) {
        const auto at = atFrame(p);
        if (core::Status s = path.submit(std::move(batch), at, "api"); !s) invalidParams(s.message());
        return json{{"queued", true}, {"at_frame", at ? json(*at) : json(nullptr)}};
    }

    json auth() {
        if (!params.contains("token") || !params["token"].is_string()) invalidParams("auth needs {\"token\": \"...\"}");
        server.checkToken(params["token"]);
        authed = true;
        return {{"ok", true}};
    }

    json sessionInfo() {
        json out = {{"experiment", backend_.experimentName()}, {"users", backend_.users()}};
        onFrame([&] {
            out["frame"] = backend_.frame();
            out["time"] = backend_.time();
            auto rec = backend_.recording("status", "");
            out["recording"] = rec ? rec.value() : json(nullptr);
        });
        return out;
    }

    json convertersList() {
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

    // weights.get and weights.set: the converter named by params.converter and its weight grid,
    // the parameters it declares as (input, group) cells.
    struct WeightGrid {
        core::Converter* converter = nullptr;
        std::vector<core::ParameterInfo> cells;
        std::vector<std::string> groups;
        const core::ParameterInfo* cell(const std::string& input, const std::string& group) const {
            for (const core::ParameterInfo& p : cells)
                if (p.weight->input == input && p.weight->group == group) return &p;
            return nullptr;
        }
    };
    WeightGrid mixer() {
        WeightGrid grid;
        core::Converter& c = converterNamed(stringParam(params, "converter"));
        grid.converter = &c;
        for (core::ParameterInfo& p : c.parameters()) {
            if (!p.weight) continue;
            if (std::find(grid.groups.begin(), grid.groups.end(), p.weight->group) == grid.groups.end())
                grid.groups.push_back(p.weight->group);
            grid.cells.push_back(std::move(p));
        }
        if (grid.cells.empty())
            invalidParams("converter '" + c.name() + "' is a " + std::string(c.typeName()) + ", not a mixer");
        return grid;
    }

    json weightsGet() {
        const WeightGrid grid = mixer();
        core::Converter& c = *grid.converter;
        json out = {{"converter", c.name()}, {"inputs", c.inputs()}, {"groups", grid.groups}, {"weights", json::object()}};
        onFrame([&] {
            for (const core::ParameterInfo& p : grid.cells)
                out["weights"][p.weight->input][p.weight->group] = c.parameterAsSet(p).value_or(0.0);
        });
        return out;
    }

    json weightsSet() {
        const WeightGrid grid = mixer();
        core::Converter& c = *grid.converter;
        const std::vector<std::string>& groups = grid.groups;
        auto cell = [&grid](const std::string& input, const std::string& group) { return grid.cell(input, group); };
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

    json parametersGet() {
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

    json parametersSet() {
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

    json convertersEnable() {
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

    json calibrate() {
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

    json event() {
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

    json recording(const std::string& method) {
        const std::string action = method.substr(std::string("recording.").size());
        std::string dir;
        if (params.contains("dir")) dir = stringParam(params, "dir");
        core::Result<json> out = core::Status::error("not run");
        onFrame([&] { out = backend_.recording(action, dir); });
        if (!out) throw RpcError{kRecordingError, out.message()};
        return out.value();
    }

    json study(const std::string& action) {
        core::Result<json> out = core::Status::error("not run");
        onFrame([&] { out = backend_.study(action); });
        if (!out) throw RpcError{kStudyError, out.message()};
        return out.value();
    }

    json subscribe(const std::string& method) {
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
        uint64_t frameEvery = 0;
        if (method == "subscribe" && params.contains("frame_every")) {
            const json& n = params["frame_every"];
            if (!n.is_number_integer() || n.get<int64_t>() < 1)
                invalidParams("'frame_every' must be a positive integer");
            frameEvery = n.get<uint64_t>();
        }
        std::lock_guard lock(server.mutex_);  // the socket thread reads them to send notifications
        if (method == "unsubscribe") {
            for (const std::string& e : events) client->events.erase(e);
        } else {
            if (frameEvery > 0) client->frameEvery = frameEvery;
            client->events.insert(events.begin(), events.end());
        }
        return {{"events", client->events}, {"frame_every", client->frameEvery}};
    }
};

json ControlServer::dispatch(const std::string& method, const json& params, bool& authed, Client* client) {
    Methods m{*this, backend_, params, authed, client, backend_.graph(), backend_.parameters()};
    if (method == "auth") return m.auth();
    if (method == "session.info") return m.sessionInfo();
    if (method == "converters.list") return m.convertersList();
    if (method == "weights.get") return m.weightsGet();
    if (method == "weights.set") return m.weightsSet();
    if (method == "parameters.get") return m.parametersGet();
    if (method == "parameters.set") return m.parametersSet();
    if (method == "converters.enable") return m.convertersEnable();
    if (method == "calibrate") return m.calibrate();
    if (method == "event") return m.event();
    if (method == "recording.start" || method == "recording.stop" || method == "recording.rotate" ||
        method == "recording.status")
        return m.recording(method);
    if (method == "subscribe" || method == "unsubscribe") return m.subscribe(method);
    if (method.starts_with("study.")) return m.study(method.substr(6));
    throw RpcError{
        kMethodNotFound,
        "unknown method '" + method +
            "' (methods: auth, session.info, converters.list, converters.enable, weights.get, weights.set, "
            "parameters.get, parameters.set, calibrate, event, recording.start, recording.stop, recording.rotate, "
            "recording.status, subscribe, unsubscribe, study.status, study.start, study.end, study.pause, study.unpause, "
            "study.repeat, study.skip)"};
}

}  // namespace posesynth::app
