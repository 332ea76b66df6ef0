// The RigRelay message (docs/network.md, "Self view"): every tick, the rigs that fed it, so that a
// client can evaluate the graph itself. Split from messages.cpp by concern.
#include "posesynth/net/messages.hpp"

#include "wire.hpp"

namespace posesynth::net {

using wire::In;
using wire::Out;

namespace {

constexpr unsigned kRigIndexBits = 6;  // < kMaxUsers
constexpr unsigned kRigLengthBits = 16;

}  // namespace

Encoded encode(const RigRelay& msg, std::vector<uint8_t>& out) {
    // A nested Rig message is encoded here first (the length goes before it); kept between calls.
    thread_local std::vector<uint8_t> nested;
    if (msg.rigs.size() > kMaxUsers) {
        Out o(out);
        return o.failed("rig relay message: " + std::to_string(msg.rigs.size()) + " rigs > " +
                        std::to_string(kMaxUsers));
    }
    Out o(out);
    wire::writeHeader(o.w, kProtocolVersion, MessageType::RigRelay);
    o.w.bits(msg.tick, 32);
    o.w.signedBits(msg.evalServerNs, 64);
    o.w.boolean(msg.forwarded);
    o.w.bits(msg.rigs.size(), wire::bitsFor(kMaxUsers));
    int last = -1;
    uint32_t clamped = 0;
    for (const RelayedRig& r : msg.rigs) {
        if (r.rigIndex >= kMaxUsers || int(r.rigIndex) <= last)
            return o.failed("rig relay message: rig index " + std::to_string(r.rigIndex) +
                            (r.rigIndex >= kMaxUsers ? " >= 64" : " not increasing"));
        last = r.rigIndex;
        o.w.bits(r.rigIndex, kRigIndexBits);
        wire::writeVarSigned(o.w, r.ageNs);
        o.w.boolean(r.rig.has_value());
        if (!r.rig) continue;
        nested.clear();
        const Encoded e = encode(*r.rig, nested);
        if (!e) return o.failed("rig relay message: rig " + std::to_string(r.rigIndex) + ": " + e.status.message());
        clamped += e.clamped;
        o.w.bits(nested.size(), kRigLengthBits);
        o.w.bytes(nested);
    }
    return o.done(clamped);
}

core::Status decode(std::span<const uint8_t> packet, RigRelay& msg) {
    In in(packet, MessageType::RigRelay);
    msg.tick = static_cast<uint32_t>(in.u(32, "tick"));
    msg.evalServerNs = in.s(64, "evaluation time");
    msg.forwarded = in.flag("forwarded");
    const size_t count = in.u(wire::bitsFor(kMaxUsers), "rig count");
    if (in.ok() && count > kMaxUsers) in.fail("rig count " + std::to_string(count) + " > 64");
    if (!in.ok()) return in.finish();
    msg.rigs.resize(count);
    int last = -1;
    for (size_t i = 0; i < count && in.ok(); ++i) {
        RelayedRig& r = msg.rigs[i];
        r.rigIndex = static_cast<uint8_t>(in.u(kRigIndexBits, "rig index"));
        if (in.ok() && int(r.rigIndex) <= last) in.fail("rig index " + std::to_string(r.rigIndex) + " not increasing");
        last = r.rigIndex;
        r.ageNs = in.varSigned("rig age");
        if (!in.flag("rig follows")) {
            r.rig.reset();
            continue;
        }
        const size_t length = in.u(kRigLengthBits, "rig length");
        const std::span<const uint8_t> bytes = in.alignedBytes(length, "rig");
        if (!in.ok()) break;
        if (!r.rig) r.rig.emplace();
        if (auto s = decode(bytes, *r.rig); !s) in.fail("rig " + std::to_string(r.rigIndex) + ": " + s.message());
    }
    return in.finish();
}

}  // namespace posesynth::net
