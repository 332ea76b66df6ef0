#pragma once
// The body of a Rig message after its time fields: bind points, controller inputs, hands
// (docs/network.md, "The Rig message"). Shared by the Rig codec (messages_rig.cpp) and the RigRelay
// codec (messages_relay.cpp), which carries relayed rigs in the short form's body. Internal to
// runtime/net.

#include "wire.hpp"

#include "posesynth/core/rig.hpp"

#include <cstdint>

namespace posesynth::net::wire {

struct RigBodyForm {
    bool shortForm = false;     // points near the head within +-1 m (11 bits), a compact flag per hand
    bool compactHands = false;  // short form only: hands as the 20 finger-chain positions
    // Rotations that decoded once (a relayed rig) go as the integers they came from, so that they
    // decode bit for bit again (see rotationCode in messages_rig.cpp).
    bool exactRotations = false;
};

// Appends the body; values out of range are clamped and counted in `clamped`.
void writeRigBody(BitWriter& w, const core::Rig& rig, RigBodyForm form, uint32_t& clamped);
// Reads the body into `rig` (which must be a default core::Rig); returns whether the hands came
// compact. Failures are recorded in `in`, named after the field.
bool readRigBody(In& in, core::Rig& rig, bool shortForm);

}  // namespace posesynth::net::wire
