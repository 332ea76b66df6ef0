#include "posesynth/core/math.hpp"

#include <algorithm>
#include <array>

namespace posesynth::core {

Quat slerpShortest(Quat a, Quat b, float t) {
    float cosTheta = glm::dot(a, b);
    if (cosTheta < 0.0f) {
        b = -b;
        cosTheta = -cosTheta;
    }
    Quat result;
    if (cosTheta > 0.9995f) {
        // Nearly parallel: sin(theta) is tiny, normalised lerp is exact to float precision.
        result = Quat{a.w + t * (b.w - a.w), a.x + t * (b.x - a.x), a.y + t * (b.y - a.y), a.z + t * (b.z - a.z)};
    } else {
        const float theta = std::acos(std::min(cosTheta, 1.0f));
        const float sinTheta = std::sin(theta);
        const float wa = std::sin((1.0f - t) * theta) / sinTheta;
        const float wb = std::sin(t * theta) / sinTheta;
        result = Quat{wa * a.w + wb * b.w, wa * a.x + wb * b.x, wa * a.y + wb * b.y, wa * a.z + wb * b.z};
    }
    const float len = glm::length(result);
    return len > 0.0f ? result / len : kIdentityQuat;
}

namespace {

// 1 / (i (2i + 1)): the series' denominators, so a table costs no division.
constexpr std::array<float, SlerpTable::kTerms> kSeriesDenominators = [] {
    std::array<float, SlerpTable::kTerms> d{};
    for (int i = 1; i < SlerpTable::kTerms; ++i) d[static_cast<size_t>(i)] = 1.0f / static_cast<float>(i * (2 * i + 1));
    return d;
}();

void fillSeries(float s, float* c) {
    c[0] = s;
    for (int i = 1; i < SlerpTable::kTerms; ++i) {
        const float fi = static_cast<float>(i);
        c[i] = c[i - 1] * (s * s - fi * fi) * kSeriesDenominators[static_cast<size_t>(i)];
    }
}

}  // namespace

SlerpTable SlerpTable::make(float t) {
    SlerpTable table;
    table.t = t;
    table.upperHalf = t >= 0.5f;
    const float half = table.upperHalf ? 2.0f * t - 1.0f : 2.0f * t;
    fillSeries(1.0f - half, table.halfA);
    fillSeries(half, table.halfB);
    return table;
}

float angleBetween(const Quat& a, const Quat& b) {
    // atan2 of the relative rotation's vector and scalar parts: accurate near 0, unlike acos(dot).
    const Quat r = glm::conjugate(glm::normalize(a)) * glm::normalize(b);
    return 2.0f * std::atan2(glm::length(Vec3{r.x, r.y, r.z}), std::abs(r.w));
}

Quat quatFromAxisAngle(const Vec3& axis, float radians) {
    const float len = glm::length(axis);
    if (!(len > 0.0f)) return kIdentityQuat;
    const Vec3 n = axis / len;
    const float s = std::sin(0.5f * radians);
    return Quat{std::cos(0.5f * radians), n.x * s, n.y * s, n.z * s};
}

Quat quatFromEulerDegrees(const Vec3& degrees) {
    const Vec3 r = glm::radians(degrees);
    const Quat qx = quatFromAxisAngle({1, 0, 0}, r.x);
    const Quat qy = quatFromAxisAngle({0, 1, 0}, r.y);
    const Quat qz = quatFromAxisAngle({0, 0, 1}, r.z);
    return qz * qy * qx;
}

Quat reflectRotation(const Quat& q, const Vec3& n) {
    // M R M is a rotation by the same angle about -M·axis = 2(n·v)n - v for the vector part v.
    const Vec3 v{q.x, q.y, q.z};
    const Vec3 r = 2.0f * glm::dot(n, v) * n - v;
    return Quat{q.w, r.x, r.y, r.z};
}

Vec3 reflectPoint(const Vec3& p, const Vec3& planePoint, const Vec3& n) {
    return p - 2.0f * glm::dot(p - planePoint, n) * n;
}

Quat rotationFromTwoReflections(const Vec3& a, const Vec3& b) {
    // Reflections as unit pure quaternions: M_a M_b v = (a b) v (a b)*, and a b = -a·b + a×b.
    // The negation of a quaternion is the same rotation, so use (a·b, b×a).
    const Vec3 c = glm::cross(b, a);
    return glm::normalize(Quat{glm::dot(a, b), c.x, c.y, c.z});
}

}  // namespace posesynth::core
