// The RigRelay message (docs/network.md, "Self view"): every tick, the rigs that fed it, so that a
// client can evaluate the graph itself; and one client's rig forwarded on arrival. Each rig travels
// inline in the short form's body (rig_body.hpp: points near the head in 11 bits, compact hands
// when the sender asks for them) with its times on the server's clock. Split from messages.cpp by
// concern.
#include "posesynth/net/messages.hpp"

#include "rig_body.hpp"
#include "wire.hpp"

namespace posesynth::net {

using wire::In;
using wire::Out;

namespace {

constexpr unsigned kRigIndexBits = 6;  // < kMaxUsers

int64_t wrappingSub(int64_t a, int64_t b) {
    return static_cast<int64_t>(static_cast<uint64_t>(a) - static_cast<uint64_t>(b));
}

// A relayed rig's fields after its index, age and "rig follows" bit.
void writeRelayedRig(BitWriter& w, const RigRelay& msg, const RelayedRig& r, uint32_t& clamped) {
    const RigMessage& rig = *r.rig;
    const bool tickSequence = rig.sequence == msg.tick;
    w.boolean(tickSequence);
    if (!tickSequence) w.bits(rig.sequence, 32);
    // The sample time is nearly always the evaluation time minus the age: one bit then.
    const bool atAge = rig.sampleHostNs == wrappingSub(msg.evalServerNs, r.ageNs);
    w.boolean(atAge);
    if (!atAge) wire::writeVarSigned(w, wrappingSub(msg.evalServerNs, rig.sampleHostNs));
    w.boolean(rig.lockstepTick.has_value());
    if (rig.lockstepTick) w.bits(*rig.lockstepTick, 32);
    w.boolean(rig.poseAck.has_value());
    if (rig.poseAck) w.bits(*rig.poseAck, 32);
    w.boolean(rig.calibrate);
    wire::writeRigBody(w, rig.rig, {true, rig.compactHands, true}, clamped);
}

void readRelayedRig(In& in, const RigRelay& msg, const RelayedRig& r, RigMessage& rig) {
    rig.shortForm = false;  // the times are whole: nothing to complete
    rig.timeFull = true;
    rig.sequence = in.flag("rig sequence flag") ? msg.tick : static_cast<uint32_t>(in.u(32, "rig sequence"));
    rig.sampleHostNs = in.flag("rig sample time flag") ? wrappingSub(msg.evalServerNs, r.ageNs)
                                                       : wrappingSub(msg.evalServerNs, in.varSigned("rig sample time"));
    rig.displayHostNs = 0;  // not relayed
    rig.lockstepTick.reset();
    if (in.flag("rig lockstep flag")) rig.lockstepTick = static_cast<uint32_t>(in.u(32, "rig lockstep tick"));
    rig.poseAck.reset();
    if (in.flag("rig pose ack flag")) rig.poseAck = static_cast<uint32_t>(in.u(32, "rig pose ack"));
    rig.calibrate = in.flag("rig calibrate flag");
    rig.rig = core::Rig{};
    rig.compactHands = wire::readRigBody(in, rig.rig, true);
}

}  // namespace

Encoded encode(const RigRelay& msg, std::vector<uint8_t>& out) {
    Out o(out);
    if (msg.rigs.size() > kMaxUsers)
        return o.failed("rig relay message: " + std::to_string(msg.rigs.size()) + " rigs > " +
                        std::to_string(kMaxUsers));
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
        if (r.rig) writeRelayedRig(o.w, msg, r, clamped);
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
        if (!r.rig) r.rig.emplace();
        readRelayedRig(in, msg, r, *r.rig);
        // A failure inside a rig names the rig too (its fields are the Rig message's).
        if (!in.ok())
            return core::Status::error(in.status().message() + " (relayed rig " + std::to_string(r.rigIndex) + ")");
    }
    return in.finish();
}

}  // namespace posesynth::net
