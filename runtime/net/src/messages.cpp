#include "posesynth/net/messages.hpp"

#include "wire.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>

namespace posesynth::net {

std::string_view messageTypeName(MessageType type) {
    switch (type) {
        case MessageType::Hello:
            return "hello";
        case MessageType::Challenge:
            return "challenge";
        case MessageType::Auth:
            return "auth";
        case MessageType::Welcome:
            return "welcome";
        case MessageType::Refuse:
            return "refuse";
        case MessageType::SceneChunk:
            return "scene chunk";
        case MessageType::Rig:
            return "rig";
        case MessageType::PoseFrame:
            return "pose frame";
        case MessageType::Params:
            return "params";
        case MessageType::UserEvent:
            return "user event";
        case MessageType::Ping:
            return "ping";
        case MessageType::Pong:
            return "pong";
        case MessageType::Leave:
            return "leave";
        case MessageType::Resume:
            return "resume";
        case MessageType::SessionInfo:
            return "session info";
        case MessageType::RigRelay:
            return "rig relay";
        case MessageType::RigShort:
            return "rig";
    }
    return "unknown";
}

std::string_view refuseReasonName(RefuseReason reason) {
    switch (reason) {
        case RefuseReason::VersionMismatch:
            return "protocol version mismatch";
        case RefuseReason::BadKey:
            return "wrong session key";
        case RefuseReason::ServerFull:
            return "server full";
        case RefuseReason::UnknownUser:
            return "unknown user";
        case RefuseReason::UserTaken:
            return "user already taken";
        case RefuseReason::Malformed:
            return "malformed message";
        case RefuseReason::Other:
            return "other";
    }
    return "unknown";
}

namespace {

constexpr uint8_t kLastType = static_cast<uint8_t>(MessageType::RigShort);

std::string hex2(unsigned v) {
    char buf[8];
    std::snprintf(buf, sizeof buf, "0x%02x", v & 0xffu);
    return buf;
}

}  // namespace

core::Status checkText(std::string_view text, size_t maxBytes) {
    if (text.size() > maxBytes)
        return core::Status::error("text of " + std::to_string(text.size()) + " bytes > " + std::to_string(maxBytes));
    size_t i = 0;
    while (i < text.size()) {
        const auto b0 = static_cast<unsigned char>(text[i]);
        uint32_t cp = 0;
        size_t len = 0;
        if (b0 < 0x80) {
            cp = b0;
            len = 1;
        } else if (b0 >= 0xc2 && b0 <= 0xdf) {
            cp = b0 & 0x1fu;
            len = 2;
        } else if (b0 >= 0xe0 && b0 <= 0xef) {
            cp = b0 & 0x0fu;
            len = 3;
        } else if (b0 >= 0xf0 && b0 <= 0xf4) {
            cp = b0 & 0x07u;
            len = 4;
        } else {
            return core::Status::error("invalid UTF-8 at byte " + std::to_string(i));
        }
        if (text.size() - i < len) return core::Status::error("truncated UTF-8 sequence at byte " + std::to_string(i));
        for (size_t k = 1; k < len; ++k) {
            const auto b = static_cast<unsigned char>(text[i + k]);
            if ((b & 0xc0u) != 0x80u) return core::Status::error("invalid UTF-8 at byte " + std::to_string(i + k));
            cp = (cp << 6) | (b & 0x3fu);
        }
        const bool overlong = (len == 3 && cp < 0x800) || (len == 4 && cp < 0x10000);
        if (overlong || cp > 0x10ffff || (cp >= 0xd800 && cp <= 0xdfff))
            return core::Status::error("invalid UTF-8 at byte " + std::to_string(i));
        if (cp < 0x20 || cp == 0x7f || (cp >= 0x80 && cp <= 0x9f))
            return core::Status::error("control character " + hex2(cp) + " at byte " + std::to_string(i));
        i += len;
    }
    return core::Status::ok();
}

core::Result<Header> peekHeader(std::span<const uint8_t> packet) {
    if (packet.size() < kHeaderBytes)
        return core::Status::error("packet of " + std::to_string(packet.size()) + " bytes is shorter than the " +
                                   std::to_string(kHeaderBytes) + "-byte header");
    if (packet[0] != kMagic[0] || packet[1] != kMagic[1])
        return core::Status::error("not a PoseSynth packet (magic bytes " + hex2(packet[0]) + " " + hex2(packet[1]) +
                                   ")");
    const uint8_t type = packet[4];
    if (type == 0 || type > kLastType) return core::Status::error("unknown message type " + hex2(type));
    return Header{static_cast<uint16_t>(packet[2] | (packet[3] << 8)), static_cast<MessageType>(type)};
}

namespace wire {

void writeHeader(BitWriter& w, uint16_t version, MessageType type) {
    w.bits(kMagic[0], 8);
    w.bits(kMagic[1], 8);
    w.bits(version, 16);
    w.bits(static_cast<uint8_t>(type), 8);
}

void writeText(BitWriter& w, std::string_view text, size_t maxBytes) {
    w.bits(text.size(), bitsFor(maxBytes));
    for (char c : text) w.bits(static_cast<unsigned char>(c), 8);
}

void writeDouble(BitWriter& w, double value) {
    w.bits(std::bit_cast<uint64_t>(value), 64);
}

namespace {
constexpr unsigned kVarBits[4] = {12, 20, 28, 64};
}

void writeVarSigned(BitWriter& w, int64_t value) {
    for (unsigned cls = 0; cls < 4; ++cls) {
        const unsigned bits = kVarBits[cls];
        const int64_t lim = bits >= 64 ? 0 : (int64_t{1} << (bits - 1));
        if (bits >= 64 || (value >= -lim && value < lim)) {
            w.bits(cls, 2);
            w.signedBits(value, bits);
            return;
        }
    }
}

void writeRotation(BitWriter& w, const QuantRotation& q) {
    w.bits(q.largest, 2);
    for (int16_t c : q.c) w.signedBits(c, kRotationComponentBits);
}

void writePosition(BitWriter& w, const QuantPosition& q, unsigned bits) {
    for (int32_t c : q.c) w.signedBits(c, bits);
}

In::In(std::span<const uint8_t> packet, MessageType expected, bool anyVersion)
    : r_(packet), name_(messageTypeName(expected)), size_(packet.size()) {
    auto header = peekHeader(packet);
    if (!header) {
        status_ = core::Status::error(std::string(name_) + " message: " + header.message());
        return;
    }
    if (header->type != expected) {
        status_ = core::Status::error("expected a " + std::string(name_) + " message, got a " +
                                      std::string(messageTypeName(header->type)) + " message (type " +
                                      hex2(static_cast<uint8_t>(header->type)) + ")");
        return;
    }
    version_ = header->version;
    if (!anyVersion && version_ != kProtocolVersion) {
        status_ = core::Status::error("protocol version " + std::to_string(version_) + ", this build speaks " +
                                      std::to_string(kProtocolVersion) + " (" + std::string(name_) + " message)");
        return;
    }
    r_.bits(kHeaderBytes * 8);
}

void In::fail(const std::string& what) {
    if (ok()) status_ = core::Status::error(std::string(name_) + " message: " + what);
}

void In::truncated(const char* field) {
    fail("truncated at byte " + std::to_string(r_.bytePosition()) + " of " + std::to_string(size_) + " (" + field +
         ")");
}

uint64_t In::u(unsigned bits, const char* field) {
    if (!ok()) return 0;
    const uint64_t v = r_.bits(bits);
    if (r_.failed()) truncated(field);
    return v;
}

int64_t In::s(unsigned bits, const char* field) {
    if (!ok()) return 0;
    const int64_t v = r_.signedBits(bits);
    if (r_.failed()) truncated(field);
    return v;
}

double In::f64(const char* field) {
    return std::bit_cast<double>(u(64, field));
}

int64_t In::varSigned(const char* field) {
    const auto cls = static_cast<unsigned>(u(2, field));
    return s(kVarBits[cls & 3u], field);
}

void In::text(std::string& out, size_t maxBytes, bool allowEmpty, const char* field) {
    out.clear();
    const uint64_t length = u(bitsFor(maxBytes), field);
    if (!ok()) return;
    if (length > maxBytes) {
        fail(std::string(field) + " of " + std::to_string(length) + " bytes > " + std::to_string(maxBytes));
        return;
    }
    if (length * 8 > r_.bitsLeft()) {
        truncated(field);
        return;
    }
    for (uint64_t i = 0; i < length; ++i) out.push_back(static_cast<char>(u(8, field)));
    if (!allowEmpty && out.empty()) {
        fail(std::string(field) + " is empty");
        return;
    }
    if (auto st = checkText(out, maxBytes); !st) fail(std::string(field) + ": " + st.message());
}

void In::fixedBytes(std::span<uint8_t> out, const char* field) {
    for (uint8_t& b : out) b = static_cast<uint8_t>(u(8, field));
}

std::span<const uint8_t> In::alignedBytes(size_t count, const char* field) {
    if (!ok()) return {};
    auto view = r_.byteView(count);
    if (r_.failed()) {
        truncated(field);
        return {};
    }
    return view;
}

QuantRotation In::rotation(const char* field) {
    QuantRotation q;
    q.largest = static_cast<uint8_t>(u(2, field));
    for (int16_t& c : q.c) {
        c = static_cast<int16_t>(s(kRotationComponentBits, field));
        // -1024 fits the field but is outside the grid; the encoder never sends it.
        if (ok() && c < -kRotationMax)
            fail(std::string(field) + ": rotation component " + std::to_string(c) + " < -" +
                 std::to_string(kRotationMax));
    }
    return q;
}

QuantPosition In::position(unsigned bits, const char* field) {
    QuantPosition q;
    for (int32_t& c : q.c) c = static_cast<int32_t>(s(bits, field));
    return q;
}

core::Status In::finish() {
    if (!ok()) return status_;
    if (r_.bitsLeft() >= 8) {
        fail(std::to_string(r_.bitsLeft() / 8) + " trailing byte(s) after the message (at byte " +
             std::to_string((r_.bitPosition() + 7) / 8) + ")");
    } else if (!r_.restIsZero()) {
        fail("non-zero padding bits in the last byte");
    }
    return status_;
}

}  // namespace wire

using wire::In;
using wire::Out;

namespace {

core::Status textError(std::string_view message, std::string_view field, const core::Status& st) {
    return core::Status::error(std::string(message) + " message: " + std::string(field) + ": " + st.message());
}

// For encoders: a text the decoder would refuse is refused here already.
bool badText(Out& o, Encoded& result, std::string_view message, std::string_view field, std::string_view text,
             size_t maxBytes, bool allowEmpty) {
    core::Status st = checkText(text, maxBytes);
    if (st && !allowEmpty && text.empty()) st = core::Status::error("is empty");
    if (st) return false;
    result = o.failed(textError(message, field, st).message());
    return true;
}

}  // namespace

// --- handshake -------------------------------------------------------------------------------

Encoded encode(const Hello& msg, std::vector<uint8_t>& out) {
    Out o(out);
    Encoded result;
    if (badText(o, result, "hello", "user name", msg.userName, kMaxNameBytes, true)) return result;
    wire::writeHeader(o.w, msg.protocolVersion, MessageType::Hello);
    wire::writeText(o.w, msg.userName, kMaxNameBytes);
    for (uint8_t b : msg.clientNonce) o.w.bits(b, 8);
    return o.done();
}

core::Status decode(std::span<const uint8_t> packet, Hello& msg) {
    In in(packet, MessageType::Hello, /*anyVersion=*/true);
    msg.protocolVersion = in.version();
    in.text(msg.userName, kMaxNameBytes, true, "user name");
    in.fixedBytes(msg.clientNonce, "client nonce");
    return in.finish();
}

Encoded encode(const Challenge& msg, std::vector<uint8_t>& out) {
    Out o(out);
    wire::writeHeader(o.w, kProtocolVersion, MessageType::Challenge);
    for (uint8_t b : msg.serverNonce) o.w.bits(b, 8);
    return o.done();
}

core::Status decode(std::span<const uint8_t> packet, Challenge& msg) {
    In in(packet, MessageType::Challenge);
    in.fixedBytes(msg.serverNonce, "server nonce");
    return in.finish();
}

Encoded encode(const Auth& msg, std::vector<uint8_t>& out) {
    Out o(out);
    wire::writeHeader(o.w, kProtocolVersion, MessageType::Auth);
    for (uint8_t b : msg.mac) o.w.bits(b, 8);
    return o.done();
}

core::Status decode(std::span<const uint8_t> packet, Auth& msg) {
    In in(packet, MessageType::Auth);
    in.fixedBytes(msg.mac, "mac");
    return in.finish();
}

namespace {
bool tickRateOk(double hz) {
    return std::isfinite(hz) && hz > 0.0 && hz <= kMaxTickRateHz;
}
}  // namespace

Encoded encode(const Welcome& msg, std::vector<uint8_t>& out) {
    Out o(out);
    Encoded result;
    if (badText(o, result, "welcome", "user name", msg.userName, kMaxNameBytes, false)) return result;
    if (msg.userIndex >= kMaxUsers)
        return o.failed("welcome message: user index " + std::to_string(msg.userIndex) +
                        " >= " + std::to_string(kMaxUsers));
    if (!tickRateOk(msg.tickRateHz))
        return o.failed("welcome message: tick rate " + std::to_string(msg.tickRateHz) + " Hz is not in (0, 1000]");
    if (msg.sceneBundleBytes > kMaxSceneBundleBytes)
        return o.failed("welcome message: scene bundle of " + std::to_string(msg.sceneBundleBytes) + " bytes > " +
                        std::to_string(kMaxSceneBundleBytes));
    wire::writeHeader(o.w, kProtocolVersion, MessageType::Welcome);
    o.w.bits(msg.userIndex, 8);
    wire::writeText(o.w, msg.userName, kMaxNameBytes);
    wire::writeDouble(o.w, msg.tickRateHz);
    o.w.boolean(msg.lockstep);
    for (uint8_t b : msg.serverMac) o.w.bits(b, 8);
    o.w.bits(msg.sceneBundleBytes, 32);
    return o.done();
}

core::Status decode(std::span<const uint8_t> packet, Welcome& msg) {
    In in(packet, MessageType::Welcome);
    msg.userIndex = static_cast<uint8_t>(in.u(8, "user index"));
    if (in.ok() && msg.userIndex >= kMaxUsers)
        in.fail("user index " + std::to_string(msg.userIndex) + " >= " + std::to_string(kMaxUsers));
    in.text(msg.userName, kMaxNameBytes, false, "user name");
    msg.tickRateHz = in.f64("tick rate");
    if (in.ok() && !tickRateOk(msg.tickRateHz))
        in.fail("tick rate " + std::to_string(msg.tickRateHz) + " Hz is not in (0, 1000]");
    msg.lockstep = in.flag("lockstep");
    in.fixedBytes(msg.serverMac, "server mac");
    msg.sceneBundleBytes = static_cast<uint32_t>(in.u(32, "scene bundle size"));
    if (in.ok() && msg.sceneBundleBytes > kMaxSceneBundleBytes)
        in.fail("scene bundle of " + std::to_string(msg.sceneBundleBytes) + " bytes > " +
                std::to_string(kMaxSceneBundleBytes));
    return in.finish();
}

Encoded encode(const Refuse& msg, std::vector<uint8_t>& out) {
    Out o(out);
    Encoded result;
    if (badText(o, result, "refuse", "text", msg.text, kMaxTextBytes, true)) return result;
    if (msg.reason > RefuseReason::Other)
        return o.failed("refuse message: unknown reason " + std::to_string(static_cast<unsigned>(msg.reason)));
    wire::writeHeader(o.w, msg.serverVersion, MessageType::Refuse);
    o.w.bits(static_cast<uint8_t>(msg.reason), 8);
    wire::writeText(o.w, msg.text, kMaxTextBytes);
    return o.done();
}

core::Status decode(std::span<const uint8_t> packet, Refuse& msg) {
    In in(packet, MessageType::Refuse, /*anyVersion=*/true);
    msg.serverVersion = in.version();
    const auto reason = in.u(8, "reason");
    if (in.ok() && reason > static_cast<uint8_t>(RefuseReason::Other))
        in.fail("unknown reason " + std::to_string(reason));
    msg.reason = static_cast<RefuseReason>(reason);
    in.text(msg.text, kMaxTextBytes, true, "text");
    return in.finish();
}

// --- scene -----------------------------------------------------------------------------------

namespace {
constexpr unsigned kChunkSizeBits = wire::bitsFor(kMaxSceneChunkBytes);

std::string chunkRangeError(uint64_t offset, uint64_t size, uint64_t total) {
    if (total > kMaxSceneBundleBytes)
        return "bundle of " + std::to_string(total) + " bytes > " + std::to_string(kMaxSceneBundleBytes);
    if (size > kMaxSceneChunkBytes)
        return "chunk of " + std::to_string(size) + " bytes > " + std::to_string(kMaxSceneChunkBytes);
    if (offset + size > total)
        return "chunk [" + std::to_string(offset) + ", " + std::to_string(offset + size) + ") runs past the bundle's " +
               std::to_string(total) + " bytes";
    if (size == 0 && total != 0) return "empty chunk of a non-empty bundle";
    return {};
}
}  // namespace

Encoded encode(const SceneChunk& msg, std::vector<uint8_t>& out) {
    Out o(out);
    if (auto e = chunkRangeError(msg.offset, msg.data.size(), msg.total); !e.empty())
        return o.failed("scene chunk message: " + e);
    wire::writeHeader(o.w, kProtocolVersion, MessageType::SceneChunk);
    o.w.bits(msg.offset, 32);
    o.w.bits(msg.total, 32);
    o.w.bits(msg.data.size(), kChunkSizeBits);
    o.w.bytes(msg.data);
    return o.done();
}

core::Status decode(std::span<const uint8_t> packet, SceneChunk& msg) {
    In in(packet, MessageType::SceneChunk);
    msg.offset = static_cast<uint32_t>(in.u(32, "offset"));
    msg.total = static_cast<uint32_t>(in.u(32, "total"));
    const uint64_t size = in.u(kChunkSizeBits, "chunk size");
    if (in.ok()) {
        if (auto e = chunkRangeError(msg.offset, size, msg.total); !e.empty()) in.fail(e);
    }
    const auto view = in.alignedBytes(in.ok() ? size : 0, "chunk data");
    msg.data.assign(view.begin(), view.end());
    return in.finish();
}

// --- parameters, users, clocks ---------------------------------------------------------------

namespace {
constexpr unsigned kChangeCountBits = wire::bitsFor(kMaxParamChanges);

using Kind = core::ParameterChange::Kind;

std::string changeError(const core::ParameterChange& c) {
    if (c.kind != Kind::Parameter && c.kind != Kind::Enable)
        return "unknown change kind " + std::to_string(static_cast<unsigned>(c.kind));
    if (!std::isfinite(c.value)) return "value is not finite";
    if (c.kind == Kind::Enable && !c.name.empty()) return "an enable change names a parameter";
    if (c.kind == Kind::Parameter && c.name.empty()) return "parameter name is empty";
    if (c.converter.empty()) return "converter name is empty";
    if (auto st = checkText(c.converter, kMaxNameBytes); !st) return "converter name: " + st.message();
    if (auto st = checkText(c.name, kMaxNameBytes); !st) return "parameter name: " + st.message();
    return {};
}
}  // namespace

Encoded encode(const Params& msg, std::vector<uint8_t>& out) {
    Out o(out);
    if (msg.changes.size() > kMaxParamChanges)
        return o.failed("params message: " + std::to_string(msg.changes.size()) + " changes > " +
                        std::to_string(kMaxParamChanges));
    for (size_t i = 0; i < msg.changes.size(); ++i)
        if (auto e = changeError(msg.changes[i]); !e.empty())
            return o.failed("params message: change " + std::to_string(i) + ": " + e);
    wire::writeHeader(o.w, kProtocolVersion, MessageType::Params);
    o.w.bits(msg.frame, 64);
    o.w.bits(msg.changes.size(), kChangeCountBits);
    for (const core::ParameterChange& c : msg.changes) {
        o.w.bits(static_cast<uint8_t>(c.kind), 2);
        wire::writeText(o.w, c.converter, kMaxNameBytes);
        if (c.kind == Kind::Parameter) {
            wire::writeText(o.w, c.name, kMaxNameBytes);
            wire::writeDouble(o.w, c.value);
        } else {
            o.w.boolean(c.value != 0.0);
        }
    }
    return o.done();
}

core::Status decode(std::span<const uint8_t> packet, Params& msg) {
    In in(packet, MessageType::Params);
    msg.frame = in.u(64, "frame");
    const uint64_t count = in.u(kChangeCountBits, "change count");
    if (in.ok() && count > kMaxParamChanges)
        in.fail(std::to_string(count) + " changes > " + std::to_string(kMaxParamChanges));
    if (!in.ok()) return in.status();
    msg.changes.resize(count);
    for (size_t i = 0; i < count && in.ok(); ++i) {
        core::ParameterChange& c = msg.changes[i];
        const auto kind = in.u(2, "change kind");
        if (in.ok() && kind != static_cast<unsigned>(Kind::Parameter) && kind != static_cast<unsigned>(Kind::Enable)) {
            in.fail("change " + std::to_string(i) + ": unknown change kind " + std::to_string(kind));
            break;
        }
        c.kind = static_cast<Kind>(kind);
        in.text(c.converter, kMaxNameBytes, false, "converter name");
        if (c.kind == Kind::Parameter) {
            in.text(c.name, kMaxNameBytes, false, "parameter name");
            c.value = in.f64("value");
        } else {
            c.name.clear();
            c.value = in.flag("enable") ? 1.0 : 0.0;
        }
        if (in.ok())
            if (auto e = changeError(c); !e.empty()) in.fail("change " + std::to_string(i) + ": " + e);
    }
    return in.finish();
}

Encoded encode(const UserEvent& msg, std::vector<uint8_t>& out) {
    Out o(out);
    Encoded result;
    if (badText(o, result, "user event", "user name", msg.userName, kMaxNameBytes, false)) return result;
    if (msg.userIndex >= kMaxUsers)
        return o.failed("user event message: user index " + std::to_string(msg.userIndex) +
                        " >= " + std::to_string(kMaxUsers));
    if (msg.kind > UserEventKind::Rejoined || msg.onLeave < OnLeave::Freeze || msg.onLeave > OnLeave::Rest)
        return o.failed("user event message: unknown event kind or on_leave mode");
    wire::writeHeader(o.w, kProtocolVersion, MessageType::UserEvent);
    o.w.bits(static_cast<uint8_t>(msg.kind), 2);
    o.w.bits(msg.userIndex, 8);
    wire::writeText(o.w, msg.userName, kMaxNameBytes);
    o.w.bits(static_cast<uint8_t>(msg.onLeave), 8);
    return o.done();
}

core::Status decode(std::span<const uint8_t> packet, UserEvent& msg) {
    In in(packet, MessageType::UserEvent);
    const auto kind = in.u(2, "event kind");
    if (in.ok() && kind > static_cast<unsigned>(UserEventKind::Rejoined))
        in.fail("unknown event kind " + std::to_string(kind));
    msg.kind = static_cast<UserEventKind>(kind);
    msg.userIndex = static_cast<uint8_t>(in.u(8, "user index"));
    if (in.ok() && msg.userIndex >= kMaxUsers)
        in.fail("user index " + std::to_string(msg.userIndex) + " >= " + std::to_string(kMaxUsers));
    in.text(msg.userName, kMaxNameBytes, false, "user name");
    const auto onLeave = in.u(8, "on_leave mode");
    if (in.ok() && (onLeave < static_cast<unsigned>(OnLeave::Freeze) || onLeave > static_cast<unsigned>(OnLeave::Rest)))
        in.fail("unknown on_leave mode " + std::to_string(onLeave));
    msg.onLeave = static_cast<OnLeave>(onLeave);
    return in.finish();
}

Encoded encode(const Ping& msg, std::vector<uint8_t>& out) {
    Out o(out);
    wire::writeHeader(o.w, kProtocolVersion, MessageType::Ping);
    o.w.signedBits(msg.clientSendNs, 64);
    o.w.bits(msg.sequence, 32);
    return o.done();
}

core::Status decode(std::span<const uint8_t> packet, Ping& msg) {
    In in(packet, MessageType::Ping);
    msg.clientSendNs = in.s(64, "client send time");
    msg.sequence = static_cast<uint32_t>(in.u(32, "sequence"));
    return in.finish();
}

Encoded encode(const Pong& msg, std::vector<uint8_t>& out) {
    Out o(out);
    wire::writeHeader(o.w, kProtocolVersion, MessageType::Pong);
    o.w.signedBits(msg.clientSendNs, 64);
    o.w.bits(msg.sequence, 32);
    o.w.signedBits(msg.serverReceiveNs, 64);
    o.w.signedBits(msg.serverSendNs, 64);
    return o.done();
}

core::Status decode(std::span<const uint8_t> packet, Pong& msg) {
    In in(packet, MessageType::Pong);
    msg.clientSendNs = in.s(64, "client send time");
    msg.sequence = static_cast<uint32_t>(in.u(32, "sequence"));
    msg.serverReceiveNs = in.s(64, "server receive time");
    msg.serverSendNs = in.s(64, "server send time");
    return in.finish();
}

Encoded encode(const Leave&, std::vector<uint8_t>& out) {
    Out o(out);
    wire::writeHeader(o.w, kProtocolVersion, MessageType::Leave);
    return o.done();
}

core::Status decode(std::span<const uint8_t> packet, Leave&) {
    In in(packet, MessageType::Leave);
    return in.finish();
}

namespace {
template <class T>
core::Status decodeAs(std::span<const uint8_t> packet, Message& msg) {
    return decode(packet, msg.emplace<T>());
}
}  // namespace

core::Status decodeMessage(std::span<const uint8_t> packet, Message& msg) {
    auto header = peekHeader(packet);
    if (!header) return header.status();
    switch (header->type) {
        case MessageType::Hello:
            return decodeAs<Hello>(packet, msg);
        case MessageType::Challenge:
            return decodeAs<Challenge>(packet, msg);
        case MessageType::Auth:
            return decodeAs<Auth>(packet, msg);
        case MessageType::Welcome:
            return decodeAs<Welcome>(packet, msg);
        case MessageType::Refuse:
            return decodeAs<Refuse>(packet, msg);
        case MessageType::SceneChunk:
            return decodeAs<SceneChunk>(packet, msg);
        case MessageType::Rig:
        case MessageType::RigShort:
            return decodeAs<RigMessage>(packet, msg);
        case MessageType::Params:
            return decodeAs<Params>(packet, msg);
        case MessageType::UserEvent:
            return decodeAs<UserEvent>(packet, msg);
        case MessageType::Ping:
            return decodeAs<Ping>(packet, msg);
        case MessageType::Pong:
            return decodeAs<Pong>(packet, msg);
        case MessageType::Leave:
            return decodeAs<Leave>(packet, msg);
        case MessageType::Resume:
            return decodeAs<Resume>(packet, msg);
        case MessageType::SessionInfo:
            return decodeAs<SessionInfo>(packet, msg);
        case MessageType::RigRelay:
            return decodeAs<RigRelay>(packet, msg);
        case MessageType::PoseFrame:
            break;
    }
    return core::Status::error("pose frame message: decode it with the receiver's PoseFrameDecoder");
}

}  // namespace posesynth::net
