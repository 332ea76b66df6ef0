// A `posesynth join` client's network parts of the frame loop (net_client_view.hpp): receiving,
// the Poses it shows (the server's through the jitter buffer, or its own graph's with
// self_view = "local"), lockstep's bounded wait, and the summary's network figures.
#include "posesynth/app/net_client_view.hpp"

#include "posesynth/core/clock.hpp"

#include <algorithm>

namespace posesynth::app {

namespace {

constexpr int64_t kLockstepStallNs = 10'000'000'000;  // no Pose frame for this long: the session stalled

nlohmann::json distribution(const LogHistogram& h) {
    return {{"samples", h.count()}, {"median", h.quantile(0.5)}, {"p99", h.quantile(0.99)}, {"max", h.max()}};
}

}  // namespace

NetClientPump::NetClientPump(net::Client& client, const config::Experiment& scene, ClientViewOptions options,
                             std::ostream& out, std::ostream& err)
    : client_(client), options_(options), out_(out), err_(err) {
    for (size_t i = 0; i < scene.graph.poseCount(); ++i)
        scratch_.push_back(core::Pose::rest(scene.graph.pose(i).layout));
    for (core::Pose& p : scratch_) ptrs_.push_back(&p);
    hidden_.assign(scratch_.size(), 0);
}

void NetClientPump::setUserPoses(const config::Experiment& scene,
                                 const std::map<std::string, std::vector<std::string>>& poses) {
    for (const auto& [user, names] : poses)
        for (const std::string& n : names)
            if (auto i = scene.graph.findPose(n)) userPoses_[user].push_back(*i);
}

void NetClientPump::setRigNames(std::vector<std::string> rigNames, const std::string& ownUser) {
    rigNames_ = std::move(rigNames);
    ownRigIndex_.reset();
    for (size_t r = 0; r < rigNames_.size(); ++r)
        if (rigNames_[r] == ownUser) ownRigIndex_ = r;
    partnerAges_.assign(rigNames_.size(), LogHistogram());
    rigBuffers_.assign(rigNames_.size(), LogHistogram());
    partnerRigs_.assign(std::min<size_t>(rigNames_.size(), net::kMaxUsers), nullptr);
}

void NetClientPump::setLocalView(std::unique_ptr<LocalView> view, std::vector<std::string> rigNames,
                                 const std::string& ownUser) {
    local_ = std::move(view);
    setRigNames(std::move(rigNames), ownUser);
}

void NetClientPump::ownRig(const core::RigSample& sample) {
    own_ = sample;
    haveOwn_ = true;
    if (local_) local_->setOwnRig(sample);
}

void NetClientPump::pump(int64_t deadlineNs) {
    client_.service(deadlineNs);
    for (const net::Params& p : client_.takeParams()) {
        ++paramBatches_;
        if (local_) local_->applyParams(p, err_);
        if (p.changes.size() == 1 && paramBatches_ > 1)
            out_ << "parameter (frame " << p.frame << "): " << p.changes[0].converter
                 << (p.changes[0].kind == core::ParameterChange::Kind::Enable ? " enabled = "
                                                                              : "." + p.changes[0].name + " = ")
                 << p.changes[0].value << '\n';
    }
    for (const net::UserEvent& ev : client_.takeUserEvents()) {
        const bool left = ev.kind == net::UserEventKind::Left;
        out_ << "user " << ev.userName << (left ? " left" : " joined") << '\n';
        const auto it = userPoses_.find(ev.userName);
        if (it == userPoses_.end()) continue;
        if (ev.onLeave == net::OnLeave::Hide)
            for (size_t i : it->second) hidden_[i] = left ? 1 : 0;
        // "rest" and "hide": the server puts the user's bodies back to rest; so does the local graph.
        if (left && local_ && ev.onLeave != net::OnLeave::Freeze) local_->restPoses(it->second);
    }
    const bool connected = client_.connected();
    if (wasConnected_ && !connected) err_ << "lost the server; reconnecting\n";
    if (!wasConnected_ && connected && everConnected_) out_ << "server back: rejoined\n";
    wasConnected_ = connected;
    everConnected_ = everConnected_ || connected;
}

bool NetClientPump::fillPoses(core::Graph& graph, const core::SampleRequest& request) {
    if (options_.lockstep)
        fillLockstep(graph, request);
    else
        fillStreaming(graph, request);
    return true;  // the scene's graph has no converters: it shows what was filled in
}

// Lockstep shows exactly tick t at frame t. The wait is on the frame thread between xrBeginFrame
// and xrEndFrame, so it is bounded by one frame period: a tick that has not come by then is a
// miss (the frame shows the last Poses, the miss is counted). In fixed-step simulated time there
// is no display deadline: the frame waits for its tick (the reproducible runs of the tests).
void NetClientPump::fillLockstep(core::Graph& graph, const core::SampleRequest& request) {
    const int64_t now = net::monotonicNs();
    const int64_t periodNs = int64_t(1e9 / std::max(1.0, options_.tickRateHz));
    const uint32_t tick = client_.lockstepTick(request.frame);
    const int64_t deadline = now + (options_.fixedStep ? kLockstepStallNs : periodNs);
    if (client_.waitPosesForTick(tick, deadline, ptrs_)) {
        missingSinceNs_ = 0;
        for (size_t i = 0; i < scratch_.size(); ++i) graph.setPose(i, scratch_[i]);
        return;
    }
    // A lockstep session ends with the server (its tick count is the session's length).
    if (!client_.connected()) {
        lockstepEnded_ = true;
        return;
    }
    if (missingSinceNs_ == 0) missingSinceNs_ = now;
    if (options_.fixedStep || net::monotonicNs() - missingSinceNs_ >= kLockstepStallNs) lockstepStalled_ = true;
}

void NetClientPump::fillStreaming(core::Graph& graph, const core::SampleRequest& request) {
    // What arrived since the frame began (the client's keepalive thread holds it, with its arrival
    // times): the newest Pose frames and rigs are picked at the latest point, just before the graph.
    client_.service(0);
    const int64_t display = request.displayTimeNs ? request.displayTimeNs : net::monotonicNs();
    double age = -1.0;
    uint32_t shownTick = 0;
    const bool have = client_.posesAt(display, ptrs_, &age, &shownTick);
    if (have && age >= 0.0) ages_.add(age);
    if (have) jitterDepth_.add(client_.displayDelayMs());
    if (local_) {
        // The client's own rig of this frame, each partner's newest through its rig buffer.
        const int64_t now = net::monotonicNs();
        for (size_t r = 0; r < partnerRigs_.size(); ++r)
            partnerRigs_[r] = ownRigIndex_ && r == *ownRigIndex_ ? nullptr : client_.relayedRig(uint8_t(r), now);
        local_->evaluate(graph, {request.experimentTime, request.frame}, partnerRigs_);
        if (haveOwn_ && own_.hostTimeNs && local_->ownRig() && display >= own_.hostTimeNs)
            ownMotion_.add(core::nsToMs(display - own_.hostTimeNs));
        recordPartnerRigs(display);
        return;
    }
    if (!have) return;
    for (size_t i = 0; i < scratch_.size(); ++i) graph.setPose(i, scratch_[i]);
    recordRelayAges(client_.relayForTick(shownTick), display);
}

// Local view: each partner's rig used this frame, its sample time -> display, and its buffer.
void NetClientPump::recordPartnerRigs(int64_t displayNs) {
    for (size_t r = 0; r < partnerRigs_.size() && r < partnerAges_.size(); ++r) {
        if (const net::RigBufferEstimator* b = client_.rigBuffer(uint8_t(r)); b && partnerRigs_[r])
            rigBuffers_[r].add(b->depthMs());
        if (!partnerRigs_[r]) continue;
        const double ms = core::nsToMs(displayNs - client_.toLocalNs(partnerRigs_[r]->sampleHostNs));
        if (ms >= 0.0) partnerAges_[r].add(ms);
    }
}

// Server view: from the shown tick's ages, every user's share (the client's own too).
void NetClientPump::recordRelayAges(const net::RigRelay* relay, int64_t displayNs) {
    if (!relay) return;
    for (const net::RelayedRig& r : relay->rigs) {
        if (r.rigIndex >= partnerAges_.size()) continue;
        const bool own = ownRigIndex_ && r.rigIndex == *ownRigIndex_;
        const double ms = core::nsToMs(displayNs - client_.toLocalNs(relay->evalServerNs - r.ageNs));
        if (ms < 0.0) continue;
        if (own)
            ownMotion_.add(ms);
        else
            partnerAges_[r.rigIndex].add(ms);
    }
}

bool NetClientPump::wantsExit(std::string& reason) {
    if (lockstepStalled_) {
        reason = "error: lockstep stalled (no Pose frame from the server in 10 s)";
        return true;
    }
    if (lockstepEnded_) {
        reason = "the server ended the lockstep session";
        return true;
    }
    if (!client_.gaveUp()) return false;
    reason = "error: server gone";
    return true;
}

void NetClientPump::summarizeAges(std::ostream& out, nlohmann::json& network) {
    network["self_view"] = local_ ? "local" : "server";
    const net::JitterEstimator& jitter = client_.jitter();
    if (options_.lockstep) {
        // Lockstep shows exactly tick t at frame t: no age or buffer is measured there.
        for (const char* key : {"pose_age_at_display_ms", "own_motion_to_display_ms", "partner_pose_age_ms",
                                "jitter_buffer_ms", "rig_buffer_ms"})
            network[key] = "not measured (lockstep)";
        network["lockstep_missed_frames"] = client_.lockstepMisses();
        out << "  lockstep: " << client_.lockstepMisses() << " frame(s) shown without their tick (missed)\n";
        return;
    }
    network["pose_age_at_display_ms"] = distribution(ages_);
    if (ownMotion_.count() > 0)
        network["own_motion_to_display_ms"] = distribution(ownMotion_);
    else
        network["own_motion_to_display_ms"] = ownRigIndex_ ? "not measured (no rig of this client's user was shown)"
                                                           : "not measured (this client's user feeds no converter)";
    nlohmann::json partners = nlohmann::json::object();
    for (size_t r = 0; r < partnerAges_.size(); ++r)
        if ((!ownRigIndex_ || r != *ownRigIndex_) && r < rigNames_.size())
            partners[rigNames_[r]] = partnerAges_[r].count() > 0 ? distribution(partnerAges_[r])
                                                                 : nlohmann::json("not measured (no rig received)");
    network["partner_pose_age_ms"] = partners;
    nlohmann::json buffer = distribution(jitterDepth_);
    buffer["min_ms"] = jitter.minDepthMs();
    buffer["max_ms"] = jitter.maxDepthMs();
    buffer["k"] = jitter.bounds().k;
    buffer["deviation_ms"] = jitter.deviationMs();
    network["jitter_buffer_ms"] = buffer;
    summarizeRigBuffers(out, network);
    out << "  self view " << (local_ ? "local" : "server") << ": own motion to display median "
        << ownMotion_.quantile(0.5) << " ms (p99 " << ownMotion_.quantile(0.99) << "); jitter buffer median "
        << jitterDepth_.quantile(0.5) << " ms (p99 " << jitterDepth_.quantile(0.99) << ", bounds "
        << jitter.minDepthMs() << " to " << jitter.maxDepthMs() << ")\n";
    for (size_t r = 0; r < partnerAges_.size(); ++r)
        if ((!ownRigIndex_ || r != *ownRigIndex_) && r < rigNames_.size() && partnerAges_[r].count() > 0)
            out << "  user " << rigNames_[r] << "'s share: Pose age at display median " << partnerAges_[r].quantile(0.5)
                << " ms (p99 " << partnerAges_[r].quantile(0.99) << ")\n";
}

// Local view: each partner's rig buffer. Its transit is the link's share of the partner's Pose
// age (measured on rigs as they arrive); a partner whose rig stops (a frozen headset, a client
// gone with on_leave = "freeze") ages in partner_pose_age_ms while its transit stays the link's.
void NetClientPump::summarizeRigBuffers(std::ostream& out, nlohmann::json& network) {
    if (!local_) {
        network["rig_buffer_ms"] = "not used (self_view = \"server\")";
        return;
    }
    nlohmann::json buffers = nlohmann::json::object();
    for (size_t r = 0; r < partnerAges_.size() && r < rigNames_.size(); ++r) {
        if (ownRigIndex_ && r == *ownRigIndex_) continue;
        const net::RigBufferEstimator* b = client_.rigBuffer(uint8_t(r));
        if (!b || rigBuffers_[r].count() == 0) {
            buffers[rigNames_[r]] = "not measured (no rig received)";
            continue;
        }
        nlohmann::json j = distribution(rigBuffers_[r]);
        j["transit_ms"] = b->transitMs();
        j["deviation_ms"] = b->deviationMs();
        j["hold_ms"] = b->holdMs();
        j["k"] = b->bounds().k;
        j["max_hold_ms"] = b->bounds().maxMs;
        buffers[rigNames_[r]] = j;
        out << "  user " << rigNames_[r] << "'s rigs: transit " << b->transitMs() << " ms, rig buffer median "
            << rigBuffers_[r].quantile(0.5) << " ms (p99 " << rigBuffers_[r].quantile(0.99) << ")\n";
    }
    network["rig_buffer_ms"] = buffers;
}

void NetClientPump::summarize(std::ostream& out, nlohmann::json& network) {
    const net::LinkStats s = client_.stats();
    const double seconds = std::max(1e-3, double(net::monotonicNs() - startNs_) * 1e-9);
    out << "network (client): round trip " << s.roundTripMs << " ms, clock offset " << s.clockOffsetMs << " ms, ";
    if (options_.lockstep)
        out << "Pose age at display not measured (lockstep), ";
    else
        out << "Pose age at display median " << ages_.quantile(0.5) << " ms (p99 " << ages_.quantile(0.99) << "), ";
    out << s.packetsLost << " Pose frames lost, " << double(s.bytesReceived) / seconds << " B/s in, "
        << double(s.bytesSent) / seconds << " B/s out, " << client_.reconnects() << " reconnect(s); joined in "
        << client_.joinMs() << " ms, scene " << client_.sceneBytes() << " B\n";
    network["role"] = "client";
    network["user"] = client_.welcome().userName;
    network["round_trip_ms"] = s.roundTripMs;
    network["clock_offset_ms"] = s.clockOffsetMs;
    network["join_ms"] = client_.joinMs();
    network["scene_bytes"] = client_.sceneBytes();
    summarizeAges(out, network);
    network["packets_lost"] = s.packetsLost;
    network["malformed_packets"] = s.malformed;
    network["bytes_per_second_in"] = double(s.bytesReceived) / seconds;
    network["bytes_per_second_out"] = double(s.bytesSent) / seconds;
    network["reconnects"] = client_.reconnects();
    network["lockstep"] = options_.lockstep;
}

}  // namespace posesynth::app
