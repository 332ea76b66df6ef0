// The Resume and SessionInfo messages (protocol version 2): a client coming back, and what the
// server tells a client about the session it joined. Split from messages.cpp by concern.
#include "posesynth/net/messages.hpp"

#include "wire.hpp"

#include <algorithm>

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

// A hash list: a 7-bit count, then the hashes; more than `max` or one listed twice is refused.
void readHashes(In& in, std::vector<ContentHash>& out, size_t max, const char* what) {
    out.clear();
    const size_t count = size_t(in.u(7, what));
    if (!in.ok()) return;
    if (count > max) {
        in.fail(std::string(what) + ": " + std::to_string(count) + " listed, at most " + std::to_string(max));
        return;
    }
    for (size_t i = 0; i < count && in.ok(); ++i) {
        ContentHash h{};
        in.fixedBytes(h, what);
        if (std::find(out.begin(), out.end(), h) != out.end()) {
            in.fail(std::string(what) + ": a hash listed twice");
            return;
        }
        out.push_back(h);
    }
}

}  // namespace

Encoded encode(const Resume& msg, std::vector<uint8_t>& out) {
    Out o(out);
    wire::writeHeader(o.w, kProtocolVersion, MessageType::Resume);
    writeOptionalBytes(o.w, msg.token);
    writeOptionalBytes(o.w, msg.sceneHash);
    o.w.boolean(msg.needsMotion);
    const size_t n = std::min(msg.heldFiles.size(), kMaxHeldFiles);
    o.w.bits(uint32_t(n), 7);
    for (size_t i = 0; i < n; ++i)
        for (uint8_t b : msg.heldFiles[i]) o.w.bits(b, 8);
    return o.done();
}

core::Status decode(std::span<const uint8_t> packet, Resume& msg) {
    In in(packet, MessageType::Resume);
    readOptionalBytes(in, msg.token, "token flag", "session token");
    readOptionalBytes(in, msg.sceneHash, "scene hash flag", "scene hash");
    msg.needsMotion = in.flag("needs motion");
    readHashes(in, msg.heldFiles, kMaxHeldFiles, "held files");
    return in.finish();
}

Encoded encode(const SessionInfo& msg, std::vector<uint8_t>& out) {
    Out o(out);
    wire::writeHeader(o.w, kProtocolVersion, MessageType::SessionInfo);
    for (uint8_t b : msg.token) o.w.bits(b, 8);
    o.w.bits(msg.tick, 32);
    o.w.boolean(msg.sceneFollows);
    o.w.boolean(msg.replacedStale);
    const size_t n = msg.sceneFollows ? std::min(msg.sentFiles.size(), kMaxSceneFiles) : 0;
    o.w.bits(uint32_t(n), 7);
    for (size_t i = 0; i < n; ++i) {
        for (uint8_t b : msg.sentFiles[i].hash) o.w.bits(b, 8);
        o.w.bits(msg.sentFiles[i].bytes, 32);
    }
    return o.done();
}

core::Status decode(std::span<const uint8_t> packet, SessionInfo& msg) {
    In in(packet, MessageType::SessionInfo);
    in.fixedBytes(msg.token, "session token");
    msg.tick = static_cast<uint32_t>(in.u(32, "tick"));
    msg.sceneFollows = in.flag("scene follows");
    msg.replacedStale = in.flag("replaced stale");
    msg.sentFiles.clear();
    const size_t count = size_t(in.u(7, "sent files"));
    if (in.ok() && (count > kMaxSceneFiles || (count > 0 && !msg.sceneFollows)))
        in.fail("sent files: " + std::to_string(count) + (msg.sceneFollows ? " listed, at most 64" : " with no scene"));
    uint64_t total = 0;
    for (size_t i = 0; i < count && in.ok(); ++i) {
        SceneFileRef f;
        in.fixedBytes(f.hash, "sent file hash");
        f.bytes = uint32_t(in.u(32, "sent file bytes"));
        total += f.bytes;
        for (const SceneFileRef& g : msg.sentFiles)
            if (g.hash == f.hash) in.fail("sent files: a hash listed twice");
        if (total > kMaxSceneBundleBytes) in.fail("sent files: over the scene's size limit");
        msg.sentFiles.push_back(f);
    }
    return in.finish();
}

}  // namespace posesynth::net
