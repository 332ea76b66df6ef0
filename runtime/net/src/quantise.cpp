#include "posesynth/net/quantise.hpp"

#include <algorithm>
#include <cmath>

namespace posesynth::net {

namespace {

// 1/sqrt 2 spread over kRotationMax steps: the grid of the three small components.
constexpr float kRotationStep = 0.70710678118654752f / float(kRotationMax);

float component(const core::Quat& q, int i) {
    switch (i) {
        case 0:
            return q.w;
        case 1:
            return q.x;
        case 2:
            return q.y;
        default:
            return q.z;
    }
}

// Squared distance between two unit quaternions in the same hemisphere: it orders candidates
// like the rotation angle between them, and unlike the dot product (a cosine near 1) it keeps
// its precision at angles of a few 1e-4 rad.
double distance2(const core::Quat& a, const core::Quat& b) {
    const double dw = double(a.w) - b.w, dx = double(a.x) - b.x, dy = double(a.y) - b.y, dz = double(a.z) - b.z;
    return dw * dw + dx * dx + dy * dy + dz * dz;
}

}  // namespace

core::Quat dequantiseRotation(const QuantRotation& q) {
    float v[4];
    float sum = 0.0f;
    int k = 0;
    const int largest = q.largest & 3;
    for (int i = 0; i < 4; ++i) {
        if (i == largest) continue;
        v[i] = float(std::clamp<int32_t>(q.c[k++], -kRotationMax, kRotationMax)) * kRotationStep;
        sum += v[i] * v[i];
    }
    v[largest] = std::sqrt(std::max(0.0f, 1.0f - sum));
    // Only integers the encoder never produces can leave the unit sphere (sum > 1); the three
    // components are then at least 0.7 long, so the division is safe.
    if (sum > 1.0f) {
        const float inv = 1.0f / std::sqrt(sum);
        for (float& c : v) c *= inv;
    }
    return core::Quat(v[0], v[1], v[2], v[3]);
}

QuantRotation quantiseRotation(const core::Quat& input, bool* clamped) {
    const float len2 = input.w * input.w + input.x * input.x + input.y * input.y + input.z * input.z;
    if (!std::isfinite(len2) || !(len2 > 1e-12f)) {
        if (clamped) *clamped = true;
        return kIdentityRotation;
    }
    // Joints at rest are common (fingers without hand tracking); identity is exact on the grid.
    if (input.x == 0.0f && input.y == 0.0f && input.z == 0.0f && input.w > 0.0f) return kIdentityRotation;
    const float inv = 1.0f / std::sqrt(len2);
    core::Quat q(input.w * inv, input.x * inv, input.y * inv, input.z * inv);

    int largest = 0;
    for (int i = 1; i < 4; ++i)
        if (std::fabs(component(q, i)) > std::fabs(component(q, largest))) largest = i;
    const float sign = component(q, largest) < 0.0f ? -1.0f : 1.0f;
    q = core::Quat(sign * q.w, sign * q.x, sign * q.y, sign * q.z);

    // Scaled components and the grid cell around them.
    float scaled[3];
    int32_t low[3];
    int k = 0;
    for (int i = 0; i < 4; ++i) {
        if (i == largest) continue;
        scaled[k] = component(q, i) / kRotationStep;
        low[k] = std::clamp(static_cast<int32_t>(std::floor(scaled[k])), -kRotationMax, kRotationMax);
        ++k;
    }
    // The nearest grid point is not always the best rotation (the reconstructed largest
    // component moves too), so try the cell's corners; this keeps the worst case under 0.1 deg.
    QuantRotation best;
    best.largest = static_cast<uint8_t>(largest);
    double bestDistance = 1e30;
    for (int corner = 0; corner < 8; ++corner) {
        QuantRotation candidate;
        candidate.largest = static_cast<uint8_t>(largest);
        for (int j = 0; j < 3; ++j)
            candidate.c[j] = static_cast<int16_t>(std::min(low[j] + ((corner >> j) & 1), kRotationMax));
        const double d = distance2(q, dequantiseRotation(candidate));
        if (d < bestDistance) {
            bestDistance = d;
            best = candidate;
        }
    }
    return best;
}

QuantPosition quantisePosition(const core::Vec3& p, unsigned bits, bool* clamped) {
    const int32_t hi = positionMax(bits);
    const int32_t lo = -hi - 1;
    QuantPosition q;
    for (int i = 0; i < 3; ++i) {
        const float v = p[i];
        if (!std::isfinite(v)) {
            if (clamped) *clamped = true;
            q.c[i] = 0;
            continue;
        }
        const float s = std::nearbyint(v / kPositionStep);
        if (s > float(hi) || s < float(lo)) {
            if (clamped) *clamped = true;
            q.c[i] = s > 0.0f ? hi : lo;
        } else {
            q.c[i] = static_cast<int32_t>(s);
        }
    }
    return q;
}

core::Vec3 dequantisePosition(const QuantPosition& p) {
    return {float(p.c[0]) * kPositionStep, float(p.c[1]) * kPositionStep, float(p.c[2]) * kPositionStep};
}

}  // namespace posesynth::net
