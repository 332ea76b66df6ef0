// The Resume and SessionInfo messages (protocol version 2): a client coming back, and what the
// server tells a client about the session it joined. Split from messages.cpp by concern.
#include "posesynth/net/messages.hpp"

#include "wire.hpp"

namespace posesynth::net {

using wire::In;
using wire::Out;

namespace {

template <size_t N>
void writeOptionalBytes(BitWriter& w, const std::optional<std::array<uint8_t, N>>& bytes) {
    w.boolean(bytes.has_value());
    if (bytes)
        for (uint8_t b : *bytes) w.bits(b, 8);
}

template <size_t N>
void readOptionalBytes(In& in, std::optional<std::array<uint8_t, N>>& out, const char* flag, const char* field) {
    out.reset();
    if (!in.flag(flag)) return;
    std::array<uint8_t, N> bytes{};
    in.fixedBytes(bytes, field);
    out = bytes;
}

}  // namespace

Encoded encode(const Resume& msg, std::vector<uint8_t>& out) {
    Out o(out);
    wire::writeHeader(o.w, kProtocolVersion, MessageType::Resume);
    writeOptionalBytes(o.w, msg.token);
    writeOptionalBytes(o.w, msg.sceneHash);
    o.w.boolean(msg.needsMotion);
    return o.done();
}

core::Status decode(std::span<const uint8_t> packet, Resume& msg) {
    In in(packet, MessageType::Resume);
    readOptionalBytes(in, msg.token, "token flag", "session token");
    readOptionalBytes(in, msg.sceneHash, "scene hash flag", "scene hash");
    msg.needsMotion = in.flag("needs motion");
    return in.finish();
}

Encoded encode(const SessionInfo& msg, std::vector<uint8_t>& out) {
    Out o(out);
    wire::writeHeader(o.w, kProtocolVersion, MessageType::SessionInfo);
    for (uint8_t b : msg.token) o.w.bits(b, 8);
    o.w.bits(msg.tick, 32);
    o.w.boolean(msg.sceneFollows);
    o.w.boolean(msg.replacedStale);
    return o.done();
}

core::Status decode(std::span<const uint8_t> packet, SessionInfo& msg) {
    In in(packet, MessageType::SessionInfo);
    in.fixedBytes(msg.token, "session token");
    msg.tick = static_cast<uint32_t>(in.u(32, "tick"));
    msg.sceneFollows = in.flag("scene follows");
    msg.replacedStale = in.flag("replaced stale");
    return in.finish();
}

}  // namespace posesynth::net
