#include "client_impl.hpp"

namespace posesynth::net {

bool Client::Impl::join(std::string& why, JoinError& code) {
    connectStartNs = monotonicNs();
    const int64_t deadline = connectStartNs + int64_t(options.connectTimeoutSeconds * 1e9);
    if (!startConnect(options.connectTimeoutSeconds)) {
        code = error;
        why = refusal;
        return false;
    }
    while (!(state == State::Streaming && bundleComplete)) {
        const int64_t now = monotonicNs();
        // A retried attempt refused as "user taken" may be refused by this client's own earlier
        // attempt (its Welcome lost on the way): the server retires that silent connection soon,
        // so try again until the deadline rather than give up.
        if (error == JoinError::Refused && refuseReason == RefuseReason::UserTaken && joinAttempts > 1 &&
            now + kRetryPeriodNs < deadline) {
            error = JoinError::None;
            state = State::Down;
            nextRetryNs = now + kRetryPeriodNs;
            log("the user is still held by this client's earlier attempt: trying again");
        }
        const bool refused = error == JoinError::Refused || error == JoinError::Protocol;
        if (refused || now > deadline) {
            code = error;
            why = refusal;
            if (!refused && refuseReason == RefuseReason::UserTaken && !refusal.empty()) {
                code = JoinError::Refused;  // still taken at the deadline: the refusal stands
            } else if (!refused || why.empty()) {
                code = everConnected ? JoinError::Timeout : JoinError::Unreachable;
                why = code == JoinError::Unreachable
                          ? "no PoseSynth server answers there (is 'posesynth serve' running, and the port right?)"
                          : "the server did not complete the handshake in time (connect timeout " +
                                std::to_string(options.connectTimeoutSeconds) + " s)";
            }
            if (peer) enet_peer_disconnect_now(peer, 0);
            peer = nullptr;
            return false;
        }
        // The server drops a connection that has not said Hello within 1 s, telling it by one
        // datagram a lossy link may lose: a handshake with no answer for 1.5 s starts afresh.
        // ENet's own retries of a connection request back off (doubling): a burst of lost
        // datagrams would cost seconds; a fresh request every second does not.
        const bool handshaking =
            state == State::AwaitChallenge || state == State::AwaitWelcome || state == State::AwaitSession;
        if ((handshaking && now - stageSinceNs > kHandshakeStepNs) ||
            (state == State::Connecting && now - stageSinceNs > kConnectStepNs)) {
            if (peer) enet_peer_reset(peer);
            peer = nullptr;
            state = State::Down;
            nextRetryNs = now;
        }
        if (state == State::Down && now >= nextRetryNs) {
            // Start again: a new connection, a new handshake, the scene from the start.
            error = JoinError::None;
            welcomed = false;
            bundleComplete = false;
            if (!startConnect(double(deadline - now) * 1e-9)) {
                code = error;
                why = refusal;
                return false;
            }
        }
        serviceOnce(10);
    }
    const int64_t end = monotonicNs();
    joinMs = double(end - connectStartNs) * 1e-6;
    // Where the time went: the connection (with every attempt before the last), the handshake,
    // the scene.
    auto ms = [](int64_t a, int64_t b) { return std::to_string((std::max(b, a) - a) / 1'000'000); };
    const int64_t connected = std::max(connectedAtNs, connectStartNs);
    const int64_t welcomeAt = std::max(welcomedAtNs, connected);
    log("joined in " + ms(connectStartNs, end) + " ms: connection " + ms(connectStartNs, connected) +
        " ms, handshake " + ms(connected, welcomeAt) + " ms, scene " + ms(welcomeAt, end) + " ms (" +
        std::to_string(sceneBytes / 1024) + " KiB), " + std::to_string(joinAttempts) + " attempt(s)");
    sessionTimeout();
    return true;
}

Client::Client(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

Client::~Client() {
    if (!impl_ || !impl_->host) return;
    impl_->keepalive.reset();
    impl_->closing = true;
    if (impl_->peer && impl_->state == Impl::State::Streaming) {
        impl_->sendMessage(Leave{});
        // After the Leave is delivered (a plain disconnect would discard it at the server), and
        // with data that says so: the server logs a leave, not a loss.
        enet_peer_disconnect_later(impl_->peer, kDisconnectLeave);
        const int64_t end = monotonicNs() + 300'000'000;
        while (impl_->peer && monotonicNs() < end) impl_->serviceOnce(10);
    }
    enet_host_destroy(impl_->host);
}

core::Result<std::unique_ptr<Client>> Client::connect(ClientOptions options, JoinError* why) {
    auto setWhy = [&](JoinError e) {
        if (why) *why = e;
    };
    auto impl = std::make_unique<Impl>();
    if (!impl->enet.ok() || !cryptoReady()) {
        setWhy(JoinError::Unreachable);
        return core::Status::error("the network libraries (ENet, libsodium) could not start");
    }
    impl->options = std::move(options);
    if (!impl->options.cachedScene.empty()) impl->cachedHash = contentHash(impl->options.cachedScene);
    impl->host = enet_host_create(nullptr, 1, kChannels, 0, 0);
    if (!impl->host) {
        setWhy(JoinError::Unreachable);
        return core::Status::error("cannot open a UDP socket");
    }
    impl->packet.reserve(kMaxPacketBytes);
    std::unique_ptr<Client> client(new Client(std::move(impl)));
    Impl& m = *client->impl_;
    const std::string where = m.options.host + ":" + std::to_string(m.options.port);
    std::string text;
    JoinError code = JoinError::None;
    if (!m.join(text, code)) {
        setWhy(code);
        return core::Status::error(where + ": " + text);
    }
    setWhy(JoinError::None);
    // Serviced 2 ms after the owner's last call: Pose frames get their arrival times (jitter.hpp).
    m.keepalive = std::make_unique<Keepalive>(m.host, m.mutex, 2);
    return client;
}

core::Status Client::refetchFiles(const std::vector<ContentHash>& damaged, JoinError* why) {
    Impl& m = *impl_;
    m.keepalive.reset();  // join() services the host itself
    auto isDamaged = [&](const ContentHash& h) {
        return std::find(damaged.begin(), damaged.end(), h) != damaged.end();
    };
    std::erase_if(m.options.heldFiles, isDamaged);
    std::erase_if(m.files, [&](const SceneFile& f) { return isDamaged(f.hash); });
    for (const SceneFile& f : m.files)  // received before: held now (the caller kept them)
        if (std::find(m.options.heldFiles.begin(), m.options.heldFiles.end(), f.hash) == m.options.heldFiles.end())
            m.options.heldFiles.insert(m.options.heldFiles.begin(), f.hash);
    m.files.clear();
    // The same client coming back (its token, the bundle it holds): the server retires this
    // connection and sends the bundle with the files the Resume no longer lists.
    m.options.token = m.session.token;
    m.options.wantedUser = m.welcome.userName;  // the user it has, also where the token is not known
    m.options.cachedScene = m.bundle;
    m.cachedHash = contentHash(m.bundle);
    if (m.peer) enet_peer_reset(m.peer);  // silently: the new connection replaces it (same socket)
    m.peer = nullptr;
    m.state = Impl::State::Down;
    m.welcomed = false;
    m.bundleComplete = false;
    m.bundleHash.reset();
    m.error = JoinError::None;
    m.refusal.clear();
    m.nextRetryNs = 0;
    const double before = m.joinMs;
    std::string text;
    JoinError code = JoinError::None;
    const bool ok = m.join(text, code);
    m.joinMs += before;  // the join's time: both connections
    if (why) *why = ok ? JoinError::None : code;
    m.keepalive = std::make_unique<Keepalive>(m.host, m.mutex, 2);
    if (!ok) return core::Status::error(m.options.host + ":" + std::to_string(m.options.port) + ": " + text);
    return core::Status::ok();
}

const Welcome& Client::welcome() const {
    return impl_->welcome;
}
const std::vector<uint8_t>& Client::sceneBundle() const {
    return impl_->bundle;
}
const std::vector<Client::SceneFile>& Client::sceneFiles() const {
    return impl_->files;
}

void Client::setLayouts(std::vector<core::LayoutPtr> layouts) {
    Impl& m = *impl_;
    m.frames.assign(kJitterFrames, {});
    for (Impl::Frame& f : m.frames)
        for (const core::LayoutPtr& l : layouts) f.poses.push_back(core::Pose::rest(l));
    m.decodeTargets.reserve(layouts.size());
    m.decoder = std::make_unique<PoseFrameDecoder>(std::move(layouts));
    m.jitter.setInterval(1000.0 / std::max(1.0, m.welcome.tickRateHz));
}

void Client::service(int64_t deadlineNs) {
    Impl& m = *impl_;
    std::lock_guard lock(m.mutex);
    ENetEvent ev;
    while (m.keepalive->take(ev, &m.receiveNs)) m.handle(ev);
    while (true) {
        m.housekeeping();
        const int64_t now = monotonicNs();
        const uint32_t waitMs = deadlineNs > now ? uint32_t(std::min<int64_t>((deadlineNs - now) / 1'000'000, 50)) : 0;
        m.serviceOnce(waitMs);
        // Less than a millisecond left (ENet waits in whole milliseconds): return, do not spin.
        if (waitMs == 0 || monotonicNs() >= deadlineNs) break;
    }
    m.keepalive->serviced();
    enet_host_flush(m.host);
}

void Client::sendRig(const core::RigSample& sample, std::optional<uint32_t> lockstepTick) {
    Impl& m = *impl_;
    std::lock_guard lock(m.mutex);
    if (m.state != Impl::State::Streaming) return;
    m.rig.sequence = ++m.rigSequence;
    // The short form; the whole sample time in the first rigs of a connection and every 64th, so
    // the server always holds a recent one to extend the others against (its pings too).
    m.rig.shortForm = true;
    m.rig.timeFull = m.rigsThisConnection < 16 || m.rigSequence % 64 == 0;
    ++m.rigsThisConnection;
    m.rig.compactHands = m.options.compactHands;
    m.rig.lockstepTick = lockstepTick;
    m.rig.sampleHostNs = sample.hostTimeNs;
    m.rig.displayHostNs = sample.displayTimeNs;
    m.rig.poseAck = m.decoder ? m.decoder->newestTick() : std::nullopt;
    m.rig.calibrate = sample.calibrate;
    m.rig.rig = sample.rig;
    m.packet.clear();
    if (!encode(m.rig, m.packet)) return;
    m.send(lockstepTick ? kReliable : kStream, lockstepTick ? ENET_PACKET_FLAG_RELIABLE : ENET_PACKET_FLAG_UNSEQUENCED);
    enet_host_flush(m.host);
}

const RigRelay* Client::relayAt(int64_t displayNs) const {
    return impl_->relay.at(double(displayNs) + impl_->offsetNs - impl_->delayNs());
}
const RigRelay* Client::relayForTick(uint32_t tick) const {
    return impl_->relay.forTick(tick);
}
const RigMessage* Client::relayedRig(uint8_t rigIndex, int64_t nowNs) const {
    return impl_->relay.rigAt(rigIndex, nowNs + int64_t(impl_->offsetNs));
}
const RigBufferEstimator* Client::rigBuffer(uint8_t rigIndex) const {
    return impl_->relay.buffer(rigIndex);
}
int64_t Client::toLocalNs(int64_t serverNs) const {
    return serverNs - int64_t(impl_->offsetNs);
}
const JitterEstimator& Client::jitter() const {
    return impl_->jitter;
}

double Client::displayDelayMs() const {
    return impl_->delayNs() * 1e-6;
}
bool Client::connected() const {
    return impl_->state == Impl::State::Streaming;
}
const SessionToken& Client::sessionToken() const {
    return impl_->session.token;
}
uint64_t Client::sceneBytes() const {
    return impl_->sceneBytes;
}
double Client::joinMs() const {
    return impl_->joinMs;
}

uint32_t Client::lockstepTick(uint64_t frame) {
    Impl& m = *impl_;
    if (m.tickResync) {
        m.tickOffset = int64_t(m.session.tick) - int64_t(frame);
        m.tickResync = false;
    }
    return uint32_t(int64_t(frame) + m.tickOffset);
}
void Client::holdLockstepTick() {
    --impl_->tickOffset;
}
bool Client::gaveUp() const {
    return impl_->gaveUp || impl_->error == JoinError::Refused;
}
uint32_t Client::reconnects() const {
    return impl_->reconnects;
}

LinkStats Client::stats() const {
    LinkStats s = impl_->stats;
    s.packetsLost = impl_->lostBefore;
    if (impl_->firstTick && impl_->lastTick) {
        const uint64_t span = uint64_t(*impl_->lastTick - *impl_->firstTick) + 1;
        s.packetsLost += span > impl_->framesReceived ? span - impl_->framesReceived : 0;
    }
    s.roundTripMs = impl_->rttNs * 1e-6;
    s.clockOffsetMs = impl_->offsetNs * 1e-6;
    return s;
}

std::vector<Params> Client::takeParams() {
    return std::exchange(impl_->params, {});
}
std::vector<UserEvent> Client::takeUserEvents() {
    return std::exchange(impl_->userEvents, {});
}

}  // namespace posesynth::net
