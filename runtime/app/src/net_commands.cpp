#include "posesynth/app/net_commands.hpp"

#include "posesynth/app/cli.hpp"
#include "posesynth/app/experiment_check.hpp"
#include "posesynth/app/frame_stats.hpp"
#include "posesynth/app/join_cache.hpp"
#include "posesynth/app/net_client_view.hpp"
#include "posesynth/app/scene_bundle.hpp"
#include "posesynth/app/session_parts.hpp"
#include "posesynth/net/session.hpp"

#include <signal.h>
#include <unistd.h>

#include <cerrno>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>

namespace posesynth::app {

namespace {

// ---- the server's parts ------------------------------------------------------------------------

// A remote user's rig: the newest one its client sent (lockstep: exactly the current tick's).
// While the client is away the user's rig keeps its last value (on_leave = "freeze"); "rest" and
// "hide" disable the user's converters instead (NetServerPump::onUserChange).
class RemoteRigSource final : public core::RigSource {
public:
    RemoteRigSource(net::Server& server, size_t user, bool lockstep)
        : server_(server), user_(user), lockstep_(lockstep) {}
    std::string_view kind() const override { return "remote"; }
    std::string describe() const override { return "joins over the network (posesynth join)"; }
    bool sample(const core::SampleRequest& request, core::RigSample& out) override {
        if (!server_.connected(user_)) return false;
        if (lockstep_) return server_.rigForTick(user_, uint32_t(request.frame), out);
        return server_.latestRig(user_, out);
    }

private:
    net::Server& server_;
    size_t user_;
    bool lockstep_;
};

class NetServerPump final : public FrameSync,
                            public PoseVisibility,
                            public SessionReport,
                            public PoseSink,
                            public RigObserver {
public:
    NetServerPump(const config::Experiment& experiment, std::vector<std::string> remoteUsers, bool lockstep,
                  std::ostream& out)
        : remoteUsers_(std::move(remoteUsers)), lockstep_(lockstep), out_(out) {
        for (const std::string& u : remoteUsers_) userPoses_.push_back(posesOfUser(experiment, u));
        selfViewLocal_ = experiment.session.selfView == config::SessionSpec::SelfView::Local;
        const core::Graph& graph = experiment.graph;
        for (size_t r = 0; r < graph.rigCount() && r < net::kMaxUsers; ++r) {
            RelayEntry e;
            e.name = graph.rigName(r);
            e.rig.rigIndex = uint8_t(r);
            const auto it = std::find(remoteUsers_.begin(), remoteUsers_.end(), e.name);
            e.rig.remoteUser = it == remoteUsers_.end() ? -1 : int(it - remoteUsers_.begin());
            relay_.push_back(std::move(e));
        }
        relayRigs_.reserve(relay_.size());
    }
    void attach(net::Server* server) {
        server_ = server;
        // self_view = "local": each remote user's rig goes on to the other clients as it arrives.
        if (!selfViewLocal_ || lockstep_) return;
        std::vector<int> rigOfUser(remoteUsers_.size(), -1);
        for (const RelayEntry& e : relay_)
            if (e.rig.remoteUser >= 0) rigOfUser[size_t(e.rig.remoteUser)] = e.rig.rigIndex;
        server_->setRigForwarding(rigOfUser);
    }

    // FrameSync, PoseVisibility, SessionReport
    void pump(int64_t deadlineNs) override { server_->service(deadlineNs); }
    bool readyFor(uint64_t frame) override {
        server_->setTick(uint32_t(frame));  // where a (re)joining lockstep client starts
        if (!lockstep_) return true;
        // Every connected user's rig for the tick (all of them before the start): a client that
        // vanished is dropped after the timeout and the session carries on without it.
        return server_->lockstepReady(uint32_t(frame));
    }
    bool poseHidden(size_t pose) const override { return pose < hidden_.size() && hidden_[pose]; }
    void summarize(std::ostream& out, nlohmann::json& network) override {
        const net::LinkStats s = server_->stats();
        const double seconds = std::max(1e-3, double(net::monotonicNs() - startNs_) * 1e-9);
        out << "network (server): " << ticks_ << " ticks evaluated and sent; " << s.packetsReceived << " packets in, "
            << s.packetsSent << " out, " << s.packetsLost << " rig packets lost, " << s.malformed
            << " malformed dropped; " << double(s.bytesReceived) / seconds << " B/s in, "
            << double(s.bytesSent) / seconds << " B/s out\n";
        summarizeUsers(out, network);
        nlohmann::json drops = nlohmann::json::object();
        for (const auto& [reason, n] : server_->drops()) {
            out << "  refused or dropped: " << n << " x " << reason << '\n';
            drops[reason] = n;
        }
        network["drops"] = drops;
        network["ticks"] = ticks_;
        network["role"] = "server";
        network["bytes_per_second_in"] = double(s.bytesReceived) / seconds;
        network["bytes_per_second_out"] = double(s.bytesSent) / seconds;
        network["packets_lost"] = s.packetsLost;
        network["malformed_packets"] = s.malformed;
        network["joins"] = joins_;
        network["leaves"] = leaves_;
        network["self_view"] = selfViewLocal_ ? "local" : "server";
        for (const char* key : {"own_motion_to_display_ms", "partner_pose_age_ms", "jitter_buffer_ms"})
            network[key] = "measured by each client (join --summary)";
        network["join_ms"] = joinTimes(out);
    }

    // RigObserver: the newest rig of each of the graph's users, for the relay.
    void observeRig(const core::SampleRequest&, size_t, std::string_view name, const core::RigSample& sample) override {
        for (RelayEntry& e : relay_)
            if (e.name == name) {
                e.sample = sample;
                e.have = true;
            }
    }

    // Every join's time at the server (first connection packet to the scene delivered), over all
    // users: samples, median, p99, max; each user's are in its entry.
    nlohmann::json joinTimes(std::ostream& out) const {
        std::vector<double> all;
        for (size_t u = 0; u < remoteUsers_.size(); ++u) {
            const std::vector<double> ms = server_->userRecord(u).joinMs;
            all.insert(all.end(), ms.begin(), ms.end());
        }
        if (all.empty()) return {{"samples", 0}};
        std::sort(all.begin(), all.end());
        auto at = [&](double q) { return all[std::min(all.size() - 1, size_t(q * double(all.size() - 1) + 0.5))]; };
        out << "  joins at the server: " << all.size() << ", median " << at(0.5) << " ms, max " << all.back()
            << " ms (first connection packet to the scene delivered)\n";
        return {{"samples", all.size()}, {"median", at(0.5)}, {"p99", at(0.99)}, {"max", all.back()}};
    }

    // Every user that took part, also those whose client has left.
    void summarizeUsers(std::ostream& out, nlohmann::json& network) {
        nlohmann::json users = nlohmann::json::object();
        for (size_t u = 0; u < remoteUsers_.size(); ++u) {
            const net::UserRecord r = server_->userRecord(u);
            const uint32_t reconnects = r.joins > 0 ? r.joins - 1 : 0;
            users[remoteUsers_[u]] = {{"connected", server_->connected(u)},
                                      {"connected_seconds", r.connectedSeconds},
                                      {"joins", r.joins},
                                      {"reconnects", reconnects},
                                      {"round_trip_ms", r.link.roundTripMs},
                                      {"clock_offset_ms", r.link.clockOffsetMs},
                                      {"packets_lost", r.link.packetsLost},
                                      {"bytes_in", r.link.bytesReceived},
                                      {"bytes_out", r.link.bytesSent},
                                      {"scene_bytes", r.lastSceneBytes},
                                      {"scene_bytes_sent", r.sceneBytes},
                                      {"join_ms", r.joinMs}};
            if (r.joins == 0) {
                out << "  user " << remoteUsers_[u] << ": never joined\n";
                continue;
            }
            out << "  user " << remoteUsers_[u] << ": connected " << r.connectedSeconds << " s"
                << (server_->connected(u) ? " (still)" : " (left)") << ", " << reconnects << " reconnect(s), "
                << r.link.packetsLost << " rig packets lost, " << r.link.bytesReceived << " B in, " << r.link.bytesSent
                << " B out, scene " << r.lastSceneBytes << " B (" << r.sceneBytes << " B sent in all)\n";
        }
        network["users"] = users;
    }

    // PoseSink: every tick's Poses to every client.
    void consume(const FrameOutput& frame) override {
        if (ptrs_.size() != frame.graph->poseCount()) {
            ptrs_.resize(frame.graph->poseCount());
            hidden_.resize(frame.graph->poseCount(), 0);
        }
        for (size_t i = 0; i < ptrs_.size(); ++i) ptrs_[i] = &frame.graph->pose(i);
        tick_ = uint32_t(frame.context.frame);
        server_->broadcastPoses(tick_, ptrs_, frame.oldestRigNs);
        // Every rig's age, and (self_view = "local") the rigs, so that clients evaluate the graph too.
        // Not in lockstep: a lockstep client shows exactly the server's ticks.
        if (!lockstep_) relayRigs();
        ++ticks_;
    }

    void relayRigs() {
        relayRigs_.clear();
        for (RelayEntry& e : relay_)
            if (e.have) {
                e.rig.sample = &e.sample;
                relayRigs_.push_back(e.rig);
            }
        server_->broadcastRigs(tick_, relayRigs_, selfViewLocal_);
    }

    void wire(core::Graph& graph, core::ParameterPath& path) {
        graph_ = &graph;
        path_ = &path;
        hidden_.assign(graph.poseCount(), 0);
        path.addListener([this](const core::AppliedChange& c) {
            net::Params p;
            p.frame = c.frame;
            p.changes.push_back(c.change);
            server_->broadcastParams(p);
        });
    }

    // The whole current state, for a client joining now.
    net::Params state() const {
        net::Params p;
        for (size_t c = 0; c < graph_->converterCount(); ++c) {
            const core::Converter& conv = graph_->converter(c);
            p.changes.push_back({core::ParameterChange::Kind::Enable, conv.name(), "", conv.enabled() ? 1.0 : 0.0});
            for (const core::ParameterInfo& info : conv.parameters())
                if (auto v = conv.parameterAsSet(info); v && std::isfinite(*v))
                    p.changes.push_back({core::ParameterChange::Kind::Parameter, conv.name(), info.name, *v});
        }
        return p;
    }

    void onUserChange(size_t user, bool joined, config::UserSpec::OnLeave mode) {
        (joined ? joins_ : leaves_)++;
        out_ << "user " << remoteUsers_[user] << (joined ? " joined" : " left") << '\n';
        if (mode == config::UserSpec::OnLeave::Freeze) return;
        // rest / hide: the user's bodies stop following its (stale) rig and go back to rest;
        // "hide" also takes them out of the picture.
        std::vector<core::ParameterChange> batch;
        for (size_t c = 0; c < graph_->converterCount(); ++c)
            if (graph_->converter(c).rigName() == remoteUsers_[user])
                batch.push_back(
                    {core::ParameterChange::Kind::Enable, graph_->converter(c).name(), "", joined ? 1.0 : 0.0});
        if (!batch.empty()) path_->submit(std::move(batch), std::nullopt, joined ? "client joined" : "client left");
        for (const std::string& pose : userPoses_[user])
            if (auto i = graph_->findPose(pose)) {
                if (!joined) graph_->setPose(*i, core::Pose::rest(graph_->pose(*i).layout));
                if (mode == config::UserSpec::OnLeave::Hide) hidden_[*i] = joined ? 0 : 1;
            }
    }

private:
    struct RelayEntry {
        std::string name;
        net::RelayRig rig;
        core::RigSample sample;
        bool have = false;
    };
    net::Server* server_ = nullptr;
    std::vector<RelayEntry> relay_;
    std::vector<net::RelayRig> relayRigs_;
    bool selfViewLocal_ = true;
    uint32_t tick_ = 0;
    std::vector<std::string> remoteUsers_;
    std::vector<std::vector<std::string>> userPoses_;
    bool lockstep_;
    std::ostream& out_;
    core::Graph* graph_ = nullptr;
    core::ParameterPath* path_ = nullptr;
    std::vector<const core::Pose*> ptrs_;
    std::vector<uint8_t> hidden_;
    uint64_t joins_ = 0;
    uint64_t leaves_ = 0;
    uint64_t ticks_ = 0;
    int64_t startNs_ = net::monotonicNs();
};

core::Result<net::SessionKey> keyFrom(const std::string& path, const char* flag) {
    if (path.empty())
        return core::Status::error(
            std::string("a session key is needed: ") + flag +
            " FILE (make one with 'posesynth serve --new-key FILE'; copy it to every headset machine)");
    return net::loadKeyFile(path);
}

// The scene folders of clients that were killed (their process is gone): a client removes its own
// folder when it ends, and the next client on the machine removes those left behind.
void removeStaleSceneFolders() {
    std::error_code ec;
    const std::filesystem::path tmp = std::filesystem::temp_directory_path(ec);
    if (ec) return;
    for (const auto& entry : std::filesystem::directory_iterator(tmp, ec)) {
        const std::string name = entry.path().filename().string();
        constexpr std::string_view kPrefix = "posesynth-join-";
        if (name.rfind(kPrefix, 0) != 0 || !entry.is_directory(ec)) continue;
        char* end = nullptr;
        const long pid = std::strtol(name.c_str() + kPrefix.size(), &end, 10);
        if (pid <= 0 || *end != '\0' || pid == long(::getpid())) continue;
        if (::kill(pid_t(pid), 0) != 0 && errno == ESRCH) std::filesystem::remove_all(entry.path(), ec);
    }
}

// serve --remote A,B: those users join over the network whatever their source in the file.
bool markRemote(config::Experiment& experiment, const std::vector<std::string>& remote, std::ostream& err) {
    for (const std::string& name : remote) {
        auto it = std::find_if(experiment.users.begin(), experiment.users.end(),
                               [&](const auto& u) { return u.name == name; });
        if (it == experiment.users.end()) {
            std::string names;
            for (const auto& u : experiment.users) names += (names.empty() ? "" : ", ") + u.name;
            err << "--remote: the experiment has no user '" << name << "' (users: " << (names.empty() ? "none" : names)
                << ")\n";
            return false;
        }
        if (it->source == config::UserSpec::Source::Headset && it->headlessMotion.empty()) it->headlessMotion = {};
        if (it->source == config::UserSpec::Source::Clip) it->headlessMotion = {};
        it->source = config::UserSpec::Source::Remote;
    }
    return true;
}

// Each client gets only what it uses: its own user's motion clip, and that only when its headset
// is simulated (join --headless). [user][0]: without the clip, [1]: with it.
// The model and motion files go apart from the bundle, by their hash: a client is sent those its
// cache lacks (net::ServerOptions::userSceneFiles).
bool userScenes(const config::Experiment& experiment, const std::vector<std::string>& remoteUsers,
                const SelfViewSection& selfView, net::ServerOptions& so, std::ostream& out, std::ostream& err) {
    for (const std::string& user : remoteUsers) {
        std::array<std::vector<uint8_t>, 2> pair;
        std::array<std::vector<std::shared_ptr<const std::vector<uint8_t>>>, 2> files;
        std::array<uint64_t, 2> fileBytes{};
        for (size_t withMotion = 0; withMotion < 2; ++withMotion) {
            auto parts = makeSceneParts(experiment, withMotion ? user : std::string());
            if (!parts) {
                err << "serve: " << parts.message() << '\n';
                return false;
            }
            pair[withMotion] = std::move(parts->bundle);
            files[withMotion] = std::move(parts->files);
            for (const auto& f : files[withMotion]) fileBytes[withMotion] += f->size();
            appendSelfViewSection(pair[withMotion], selfView);  // the graph for the client's self view
        }
        out << "scene for user " << user << ": " << pair[0].size() + fileBytes[0] << " B (" << files[0].size()
            << " files " << fileBytes[0] << " B, sent when a client lacks them), " << pair[1].size() + fileBytes[1]
            << " B with its headless_motion (join --headless)\n";
        so.userScenes.push_back(std::move(pair));
        so.userSceneFiles.push_back(std::move(files));
    }
    return true;
}

// What every client's scene bundle ends with: the experiment file's text (a client with
// self_view = "local" builds the same graph from it), the graph's rig names and self_view.
SelfViewSection selfViewSectionOf(const config::Experiment& experiment, const std::string& file) {
    SelfViewSection section;
    section.selfView = experiment.session.selfView;
    section.experimentFile = file;
    std::ifstream in(file, std::ios::binary);
    std::stringstream text;
    text << in.rdbuf();
    section.experimentText = text.str();
    for (size_t r = 0; r < experiment.graph.rigCount(); ++r) section.rigs.push_back(experiment.graph.rigName(r));
    return section;
}

// self_view = "local" (the server's [session]): the experiment's graph on this client. It falls
// back to the server's Poses, saying why, when the graph cannot be built here; lockstep always
// shows the server's exact ticks.
void setUpSelfView(NetClientPump& pump, const std::optional<SelfViewSection>& section, const config::Experiment& scene,
                   const std::string& user, bool lockstep, std::ostream& out) {
    if (!section) {
        out << "self view: server (the server sent no self-view section)\n";
        return;
    }
    if (section->selfView == config::SessionSpec::SelfView::Server || lockstep) {
        pump.setRigNames(section->rigs, user);
        out << "self view: server" << (lockstep ? " (lockstep shows the server's ticks)" : "") << '\n';
        return;
    }
    auto local = LocalView::create(*section, scene, user);
    if (!local) {
        pump.setRigNames(section->rigs, user);
        out << "self view: server (local asked for, but " << local.message() << ")\n";
        return;
    }
    pump.setLocalView(std::move(local.value()), section->rigs, user);
    out << "self view: local (this client evaluates the graph with its own rig; the others' rigs come from the "
           "server)\n";
}

// --new-key FILE: writes a new key, or keeps the one FILE already holds (with a note), so the
// recipe can run again; a FILE that is not a key is an error and stays as it is.
bool newKey(const std::string& path, std::ostream& out, std::ostream& err) {
    if (net::writeKeyFile(path, net::generateKey())) {
        out << "new session key: " << path << " (copy it to every headset machine; keep it private)\n";
        return true;
    }
    auto existing = net::loadKeyFile(path);
    if (!existing) {
        err << "--new-key: " << existing.message() << " (an existing file is never overwritten)\n";
        return false;
    }
    out << "session key: " << path << " exists already: using it (remove it for a new one)\n";
    return true;
}

}  // namespace

int serve(const ServeOptions& o, std::ostream& out, std::ostream& err) {
    out.setf(std::ios::unitbuf);  // the log line by line: nothing is lost when the server is killed
    if (!o.newKey.empty()) {
        if (!newKey(o.newKey, out, err)) return kExitFailure;
        if (o.run.file.empty()) return kExitOk;
    }
    if (o.run.file.empty()) {
        err << "serve: an experiment file is needed (posesynth serve EXPERIMENT)\n";
        return kExitUsage;
    }
    auto loaded = loadExperimentFor(ExperimentCommand::Serve, o.run.file, err);
    const size_t errors = printDiagnostics(loaded.diagnostics, err);
    if (!loaded.ok()) {
        err << o.run.file << ": " << errors << " error(s); nothing served\n";
        return kExitFailure;
    }
    auto experiment = std::make_unique<config::Experiment>(std::move(*loaded.experiment));
    if (!markRemote(*experiment, o.remote, err)) return kExitUsage;
    std::vector<std::string> remoteUsers;
    std::vector<net::UserSlot> slots;
    bool hasHeadset = false;
    for (const config::UserSpec& u : experiment->users) {
        hasHeadset = hasHeadset || u.source == config::UserSpec::Source::Headset;
        if (u.source != config::UserSpec::Source::Remote) continue;
        remoteUsers.push_back(u.name);
        slots.push_back({u.name, static_cast<net::OnLeave>(u.onLeave)});
    }
    if (remoteUsers.empty()) {
        err << o.run.file << ": no user has source = \"remote\", so no client could join"
            << "\n  hint: [users.B] source = \"remote\", or serve --remote B\n";
        return kExitFailure;
    }
    const std::string keyPath = !o.keyFile.empty()  ? o.keyFile
                                : !o.newKey.empty() ? o.newKey
                                                    : experiment->session.keyFile;
    auto key = keyFrom(keyPath, "--key-file");
    if (!key) {
        err << "serve: " << key.message() << '\n';
        return kExitUsage;
    }
    const SelfViewSection selfView = selfViewSectionOf(*experiment, o.run.file);
    net::ServerOptions so;
    if (!userScenes(*experiment, remoteUsers, selfView, so, out, err)) return kExitFailure;

    const bool lockstep = o.lockstep || experiment->session.lockstep;
    so.port = uint16_t(o.port >= 0 ? o.port : experiment->session.port);
    so.key = key.value();
    so.users = slots;
    so.maxClients = size_t(experiment->session.maxClients);
    so.tickRateHz = experiment->rateHz;
    so.lockstep = lockstep;
    so.timeoutSeconds = experiment->session.timeoutSeconds;
    for (size_t i = 0; i < experiment->graph.poseCount(); ++i)
        so.poseLayouts.push_back(experiment->graph.pose(i).layout);
    so.log = [&out](const std::string& line) { out << "net: " << line << '\n'; };

    std::vector<config::UserSpec::OnLeave> onLeave;
    for (const config::UserSpec& u : experiment->users)
        if (u.source == config::UserSpec::Source::Remote) onLeave.push_back(u.onLeave);
    NetServerPump pump(*experiment, remoteUsers, lockstep, out);
    auto server = net::Server::start(std::move(so));
    if (!server) {
        err << "serve: " << server.message() << '\n';
        return kExitNetwork;
    }
    pump.attach(server.value().get());
    out << "serving " << (experiment->name.empty() ? o.run.file : experiment->name) << " on UDP port "
        << server.value()->port() << " for remote user(s)";
    for (const std::string& u : remoteUsers) out << ' ' << u;
    out << (lockstep ? " (lockstep)" : "") << '\n' << std::flush;

    SessionParts parts;
    parts.input.experiment = std::move(experiment);
    parts.input.needsXr = hasHeadset;
    net::Server* s = server.value().get();
    parts.sources.add(
        config::UserSpec::Source::Remote,
        [s, &remoteUsers, lockstep](const config::UserSpec& u,
                                    RigSourceContext&) -> core::Result<std::unique_ptr<core::RigSource>> {
            const size_t index =
                size_t(std::find(remoteUsers.begin(), remoteUsers.end(), u.name) - remoteUsers.begin());
            return std::unique_ptr<core::RigSource>(std::make_unique<RemoteRigSource>(*s, index, lockstep));
        });
    parts.sinks.push_back(&pump);
    parts.rigObservers.push_back(&pump);
    parts.network.sync = &pump;
    parts.network.visibility = &pump;
    parts.network.report = &pump;
    parts.onGraph = [&pump, s](core::Graph& graph, core::ParameterPath& path) {
        pump.wire(graph, path);
        s->setStateProvider([&pump] { return pump.state(); });
    };
    s->onUserChange([&pump, &onLeave, &parts, &remoteUsers](size_t user, bool joined) {
        pump.onUserChange(user, joined, onLeave[user]);
        if (parts.network.clientEvent)
            parts.network.clientEvent(joined, remoteUsers[user]);  // the control API's notifications
    });
    // The window's control panel lists the connected clients.
    parts.panel.clients = [s, &remoteUsers](std::vector<PanelClientRow>& rows) {
        for (size_t u = 0; u < remoteUsers.size(); ++u) {
            if (!s->connected(u)) continue;
            const net::LinkStats st = s->userStats(u);
            const double expected = double(st.packetsReceived + st.packetsLost);
            rows.push_back(
                {remoteUsers[u], st.roundTripMs, expected > 0.0 ? 100.0 * double(st.packetsLost) / expected : 0.0});
        }
    };
    return runSession(o.run, parts, out, err);
}

int join(const JoinOptions& o, std::ostream& out, std::ostream& err) {
    out.setf(std::ios::unitbuf);  // the log line by line: nothing is lost when the client is killed
    std::string host = o.address;
    uint16_t port = 7420;
    if (const auto colon = o.address.rfind(':'); colon != std::string::npos && o.address.find(':') == colon) {
        host = o.address.substr(0, colon);
        const std::string p = o.address.substr(colon + 1);
        char* end = nullptr;
        const long v = std::strtol(p.c_str(), &end, 10);
        if (p.empty() || *end != '\0' || v < 1 || v > 65535) {
            err << "join: '" << p << "' is not a port number (1 to 65535)\n";
            return kExitUsage;
        }
        port = uint16_t(v);
    }
    if (host.empty()) {
        err << "join: no host in '" << o.address << "' (HOST[:PORT])\n";
        return kExitUsage;
    }
    auto key = keyFrom(o.keyFile, "--key-file");
    if (!key) {
        err << "join: " << key.message() << '\n';
        return kExitUsage;
    }
    net::ClientOptions co;
    co.host = host;
    co.port = port;
    co.key = key.value();
    co.wantedUser = o.as;
    co.connectTimeoutSeconds = o.connectTimeoutSeconds;
    co.reconnect = o.reconnect;
    co.needsMotion = o.run.headless;  // the simulated headset replays the user's headless_motion
    co.log = [&out](const std::string& line) { out << "net: " << line << '\n'; };
    co.fileName = sceneFileName;  // errors name a scene file by its name in the bundle
    // What an earlier join on this machine left: the scene it held, and its token when that
    // process is gone (a restarted join is the same client coming back).
    const JoinCache cache = JoinCache::fromEnvironment();
    JoinCache::Previous previous = cache.previous(host, port, o.as);
    co.token = previous.token;
    co.cachedScene = std::move(previous.scene);
    co.heldFiles = cache.heldFiles();  // the model and motion files the server need not send
    net::JoinError why = net::JoinError::None;
    auto client = net::Client::connect(co, &why);
    if (!client) {
        err << "join: " << client.message() << '\n';
        return why == net::JoinError::Refused ? kExitRefused : kExitNetwork;
    }
    net::Client& c = *client.value();
    const std::string user = c.welcome().userName;
    out << "joined " << host << ":" << port << " as user " << user << (c.welcome().lockstep ? " (lockstep)" : "")
        << '\n';

    removeStaleSceneFolders();  // of older versions, which unpacked each join's scene in the temp folder
    const net::ContentHash sceneHash = net::contentHash(c.sceneBundle());
    std::string cacheError;
    const std::filesystem::path folder = cache.keep(c.sceneBundle(), sceneHash, &cacheError);
    if (folder.empty()) {
        err << "join: " << cacheError << " (set POSESYNTH_CACHE_DIR to a writable folder)\n";
        return kExitFailure;
    }
    cache.remember(host, port, o.as, c.sessionToken(), sceneHash);
    std::map<std::string, std::vector<std::string>> userPoses;
    std::optional<SelfViewSection> selfView;
    const std::span<const uint8_t> sceneBytes = splitSelfViewSection(c.sceneBundle(), selfView);
    auto scene = readJoinedScene(c, cache, sceneBytes, sceneHash, folder, user, userPoses, co.log);
    if (!scene) {
        err << "join: " << scene.message() << '\n';
        return kExitFailure;
    }
    if (!checkJoinedScene(*scene.value(), err)) return kExitFailure;
    std::vector<core::LayoutPtr> layouts;
    for (size_t i = 0; i < scene.value()->graph.poseCount(); ++i)
        layouts.push_back(scene.value()->graph.pose(i).layout);
    c.setLayouts(layouts);

    ClientViewOptions view;
    view.lockstep = c.welcome().lockstep;
    view.tickRateHz = c.welcome().tickRateHz;
    const char* fixedEnv = std::getenv("POSESYNTH_SIM_FIXED_STEP");
    view.fixedStep = (o.run.headless && !o.run.realtime && (o.run.runtime.empty() || o.run.runtime == "sim")) ||
                     (fixedEnv && std::string(fixedEnv) == "1");
    NetClientPump pump(c, *scene.value(), view, out, err);
    pump.setUserPoses(*scene.value(), userPoses);
    setUpSelfView(pump, selfView, *scene.value(), user, view.lockstep, out);
    SessionParts parts;
    parts.input.experiment = std::move(scene.value());
    parts.network.sync = &pump;
    parts.network.poses = &pump;
    parts.network.visibility = &pump;
    parts.network.report = &pump;
    const bool lockstep = c.welcome().lockstep;
    // A rig carries what the server's converters read: no aim poses (no converter reads them), and
    // hand joints only for an experiment that tracks hands ([xr] hand_tracking), as the compact
    // finger chains (docs/network.md, "The Rig message").
    const bool handJoints = parts.input.experiment->xr.handTracking;
    parts.network.localRig = [&c, &pump, lockstep, handJoints](const core::RigSample& sample, uint64_t frame) {
        core::RigSample sent = sample;  // on the stack: the frame path allocates nothing
        sent.rig[core::BindPoint::LeftAim] = core::TrackedPose{};
        sent.rig[core::BindPoint::RightAim] = core::TrackedPose{};
        if (!handJoints) sent.rig.hands[0].valid = sent.rig.hands[1].valid = false;
        c.sendRig(sent, lockstep ? std::optional<uint32_t>(c.lockstepTick(frame)) : std::nullopt);
        pump.ownRig(sent);  // the self view evaluates what the server receives
    };
    RunOptions ro = o.run;
    if (ro.file.empty()) ro.file = host + ":" + std::to_string(port);
    ro.panel = false;  // the panel is the server's: a client's changes would not reach the session
    const int status = runSession(ro, parts, out, err);
    std::string reason;
    if (status == kExitOk && pump.wantsExit(reason) && reason.rfind("error:", 0) == 0) return kExitNetwork;
    return status;
}

}  // namespace posesynth::app
