#pragma once
// Quantisation of rotations and positions for the wire (docs/network.md, "Quantisation").
//
// Rotations: "smallest three". The component of largest magnitude is dropped (its index in
// 2 bits) after flipping the sign of the quaternion so that it is positive (q and -q are the same
// rotation); the other three lie in [-1/sqrt 2, 1/sqrt 2] and are sent as signed integers
// in [-kRotationMax, kRotationMax] (11 bits each, zero exact), 35 bits per rotation. The encoder
// tries the 8 neighbouring grid points and keeps the one whose reconstruction is closest to the
// input, which bounds the rotation error to under 0.1 degree (tests/unit/net: worst case found
// over a random sweep and the worst-case region near |w| = |x| = |y| = |z| = 1/2).
//
// Positions: multiples of 1/1024 m (about 0.98 mm; error <= 0.49 mm per axis, so <= 0.85 mm
// in 3D), signed integers of a width
// that sets the range (kWorldPositionBits: +-32 m; kPelvisOffsetBits: +-8 m; kNearPositionBits:
// +-2 m for rig points relative to the head; kHandJointBits: +-0.5 m for hand joints relative
// to the palm). A value outside its range (or not finite) is clamped to it on the encode side
// and counted (the caller's EncodeInfo::clamped), never sent as garbage.
//
// Decoding is a pure function of the integers, so the sender, which keeps the integers it sent,
// and the receiver reconstruct bit-identical floats. Every decoded rotation is finite and unit.

#include "posesynth/core/math.hpp"

#include <cstdint>

namespace posesynth::net {

inline constexpr unsigned kRotationComponentBits = 11;
inline constexpr int32_t kRotationMax = (1 << (kRotationComponentBits - 1)) - 1;  // 1023 = 1/sqrt 2
inline constexpr unsigned kRotationBits = 2 + 3 * kRotationComponentBits;         // 35

inline constexpr float kPositionStep = 1.0f / 1024.0f;  // metres, exact in binary
inline constexpr unsigned kWorldPositionBits = 16;      // +-32 m: anchors, rig points, palms
inline constexpr unsigned kPelvisOffsetBits = 14;       // +-8 m: the pelvis offset (anchor frame)
inline constexpr unsigned kNearPositionBits = 12;       // +-2 m: rig points relative to the head
inline constexpr unsigned kHandJointBits = 10;          // +-0.5 m: hand joints relative to the palm

// Largest integer of a signed field of `bits` bits; the field's range is [-max-1, max].
constexpr int32_t positionMax(unsigned bits) {
    return (1 << (bits - 1)) - 1;
}

struct QuantRotation {
    uint8_t largest = 0;       // 0 w, 1 x, 2 y, 3 z: the dropped component
    int16_t c[3] = {0, 0, 0};  // the other three in w, x, y, z order, in [-kRotationMax, kRotationMax]
    friend bool operator==(const QuantRotation&, const QuantRotation&) = default;
};

struct QuantPosition {
    int32_t c[3] = {0, 0, 0};  // units of kPositionStep
    friend bool operator==(const QuantPosition&, const QuantPosition&) = default;
};

// Quantises q (normalised first; a non-finite or zero quaternion becomes identity and sets
// *clamped). Identity quantises exactly.
QuantRotation quantiseRotation(const core::Quat& q, bool* clamped = nullptr);
// Finite and unit for every input, including integers out of range (not produced by the encoder).
core::Quat dequantiseRotation(const QuantRotation& q);

// Rounds to the nearest step and clamps each component to a signed `bits`-bit range; non-finite
// components become 0. Either sets *clamped.
QuantPosition quantisePosition(const core::Vec3& p, unsigned bits, bool* clamped = nullptr);
core::Vec3 dequantisePosition(const QuantPosition& p);

// The identity/zero values that a full (non-delta) Pose is coded against.
inline constexpr QuantRotation kIdentityRotation{};
inline constexpr QuantPosition kZeroPosition{};

}  // namespace posesynth::net
