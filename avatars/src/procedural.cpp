#include "posesynth/avatars/procedural.hpp"

#include <glm/geometric.hpp>
#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>
#include <string>

namespace posesynth::avatars {
namespace {

using core::Vec3;

// Linear RGB, saturated and far apart in hue so a test can find a group in a rendered image.
constexpr std::array<glm::vec4, kGroupColorCount> kColors{{
    {1.00f, 0.85f, 0.00f, 1.0f},  // 0 Spine: yellow
    {1.00f, 0.00f, 1.00f, 1.0f},  // 1 Head: magenta
    {1.00f, 0.00f, 0.00f, 1.0f},  // 2 Left Arm: red
    {0.00f, 0.10f, 1.00f, 1.0f},  // 3 Right Arm: blue
    {1.00f, 0.35f, 0.00f, 1.0f},  // 4 Left Finger: orange
    {0.00f, 1.00f, 1.00f, 1.0f},  // 5 Right Finger: cyan
    {0.00f, 1.00f, 0.00f, 1.0f},  // 6 Left Leg: green
    {0.45f, 0.00f, 1.00f, 1.0f},  // 7 Right Leg: violet
    {1.00f, 0.00f, 0.40f, 1.0f},  // 8 extra group 1: rose
    {0.55f, 1.00f, 0.00f, 1.0f},  // 9 extra group 2: lime
    {0.00f, 0.55f, 1.00f, 1.0f},  // 10 extra group 3: azure
    {0.00f, 1.00f, 0.50f, 1.0f},  // 11 extra group 4: spring green
    {0.75f, 0.00f, 0.75f, 1.0f},  // 12 extra group 5: purple
    {0.60f, 0.30f, 0.00f, 1.0f},  // 13 extra group 6: brown
}};

constexpr std::array<std::string_view, 8> kHumanoidLabels{
    "Spine", "Head", "Left Arm", "Right Arm", "Left Finger", "Right Finger", "Left Leg", "Right Leg",
};

struct Builder {
    Primitive* prim = nullptr;
    uint16_t joint = 0;

    uint32_t vertex(const Vec3& p, const Vec3& n) {
        Vertex v;
        v.position = p;
        v.normal = n;
        v.joints = glm::u16vec4(joint, 0, 0, 0);
        v.weights = glm::vec4(1.0f, 0.0f, 0.0f, 0.0f);
        prim->vertices.push_back(v);
        return static_cast<uint32_t>(prim->vertices.size() - 1);
    }

    // A planar quad p0..p3 in cyclic order, front face toward `outward`.
    void quad(Vec3 p0, Vec3 p1, Vec3 p2, Vec3 p3, const Vec3& outward) {
        Vec3 n = glm::cross(p1 - p0, p2 - p0);
        if (glm::dot(n, n) < 1e-20f) n = glm::cross(p2 - p0, p3 - p0);
        if (glm::dot(n, outward) < 0.0f) {
            std::swap(p1, p3);
            n = -n;
        }
        const float len = glm::length(n);
        n = len > 0.0f ? n / len : glm::normalize(outward);
        const uint32_t a = vertex(p0, n), b = vertex(p1, n), c = vertex(p2, n), d = vertex(p3, n);
        for (const uint32_t i : {a, b, c, a, c, d}) prim->indices.push_back(i);
    }

    // Tapered box from a to b; cross-section (w0 x d0) at a, (w1 x d1) at b.
    void taperedBox(const Vec3& a, const Vec3& b, float w0, float d0, float w1, float d1) {
        const Vec3 axis = glm::normalize(b - a);
        // Depth axis: the forward axis (+Z) made perpendicular to the bone, unless the bone points
        // (nearly) forward, then up (+Y).
        const Vec3 ref = std::abs(axis.z) < 0.9f ? Vec3{0, 0, 1} : Vec3{0, 1, 0};
        const Vec3 v = glm::normalize(ref - axis * glm::dot(ref, axis));
        const Vec3 u = glm::cross(v, axis);
        const std::array<glm::vec2, 4> signs{{{-1, -1}, {1, -1}, {1, 1}, {-1, 1}}};
        std::array<Vec3, 4> ca{}, cb{};
        for (size_t k = 0; k < 4; ++k) {
            ca[k] = a + u * (0.5f * w0 * signs[k].x) + v * (0.5f * d0 * signs[k].y);
            cb[k] = b + u * (0.5f * w1 * signs[k].x) + v * (0.5f * d1 * signs[k].y);
        }
        const Vec3 centre = 0.5f * (a + b);
        for (size_t k = 0; k < 4; ++k) {
            const size_t k1 = (k + 1) % 4;
            const Vec3 faceCentre = 0.25f * (ca[k] + ca[k1] + cb[k1] + cb[k]);
            quad(ca[k], ca[k1], cb[k1], cb[k], faceCentre - centre);
        }
        quad(ca[0], ca[1], ca[2], ca[3], -axis);
        quad(cb[0], cb[1], cb[2], cb[3], axis);
    }

    void cube(const Vec3& c, float size) {
        const float h = 0.5f * size;
        taperedBox(c - Vec3{0, h, 0}, c + Vec3{0, h, 0}, size, size, size, size);
    }

    // Ellipsoid with smooth normals, `segments` around Y and segments / 2 rings.
    void ellipsoid(const Vec3& c, const Vec3& r, int segments) {
        const int lon = std::max(segments, 4);
        const int lat = std::max(lon / 2, 2);
        const uint32_t first = static_cast<uint32_t>(prim->vertices.size());
        const float pi = 3.14159265358979f;
        for (int i = 0; i <= lat; ++i) {
            const float theta = pi * static_cast<float>(i) / static_cast<float>(lat);  // from +Y down
            for (int k = 0; k <= lon; ++k) {
                const float phi = 2.0f * pi * static_cast<float>(k) / static_cast<float>(lon);
                const Vec3 s{std::sin(theta) * std::sin(phi), std::cos(theta), std::sin(theta) * std::cos(phi)};
                const Vec3 p = c + s * r;
                vertex(p, glm::normalize(s / r));
            }
        }
        const auto at = [&](int i, int k) { return first + static_cast<uint32_t>(i * (lon + 1) + k); };
        const auto tri = [&](uint32_t a, uint32_t b, uint32_t d) {
            const Vec3& pa = prim->vertices[a].position;
            const Vec3& pb = prim->vertices[b].position;
            const Vec3& pd = prim->vertices[d].position;
            const Vec3 n = glm::cross(pb - pa, pd - pa);
            if (glm::dot(n, n) < 1e-20f) return;  // degenerate at the poles
            if (glm::dot(n, (pa + pb + pd) / 3.0f - c) < 0.0f) std::swap(b, d);
            for (const uint32_t x : {a, b, d}) prim->indices.push_back(x);
        };
        for (int i = 0; i < lat; ++i)
            for (int k = 0; k < lon; ++k) {
                tri(at(i, k), at(i + 1, k), at(i + 1, k + 1));
                tri(at(i, k), at(i + 1, k + 1), at(i, k + 1));
            }
    }
};

bool isTrunkGroup(const core::PoseLayout& layout, size_t joint) {
    return layout.groups()[layout.groupOf(joint)].label == "Spine";
}

}  // namespace

glm::vec4 groupColor(size_t groupIndex) { return kColors[groupIndex % kGroupColorCount]; }

int humanoidGroupIndex(std::string_view label) {
    for (size_t i = 0; i < kHumanoidLabels.size(); ++i)
        if (kHumanoidLabels[i] == label) return static_cast<int>(i);
    return -1;
}

glm::vec4 groupColorFor(const core::PoseLayout& layout, size_t group) {
    const int known = humanoidGroupIndex(layout.groups()[group].label);
    if (known >= 0) return groupColor(static_cast<size_t>(known));
    size_t ordinal = 0;
    for (size_t g = 0; g < group; ++g)
        if (humanoidGroupIndex(layout.groups()[g].label) < 0) ++ordinal;
    return groupColor(kHumanoidLabels.size() + ordinal);
}

AvatarModel makeMannequin(core::LayoutPtr layoutPtr, const MannequinOptions& options) {
    assert(layoutPtr && "makeMannequin needs a layout");
    const core::PoseLayout& layout = *layoutPtr;
    const size_t n = layout.jointCount();
    assert(n <= 65535 && "skin joint indices are 16-bit");

    AvatarModel model;
    model.name = "mannequin:" + layout.name();
    model.mappingSource = "procedural";
    model.layout = layoutPtr;
    model.nodes.resize(n);
    model.skinJoints.resize(n);
    model.nodeOfJoint.resize(n);

    std::vector<Vec3> restPos(n);
    std::vector<std::vector<size_t>> children(n);
    for (size_t j = 0; j < n; ++j) {
        const int32_t p = layout.parent(j);
        restPos[j] = (p == core::PoseLayout::kRoot ? Vec3{0.0f} : restPos[static_cast<size_t>(p)]) + layout.restOffset(j);
        if (p != core::PoseLayout::kRoot) children[static_cast<size_t>(p)].push_back(j);
        Node& node = model.nodes[j];
        node.name = layout.jointName(j);
        node.parent = p;
        node.restLocal = core::Transform{layout.restOffset(j), core::kIdentityQuat};
        model.skinJoints[j].node = static_cast<uint32_t>(j);
        model.skinJoints[j].inverseBind = glm::translate(glm::mat4(1.0f), -restPos[j]);
        model.nodeOfJoint[j] = static_cast<int32_t>(j);
    }

    const size_t groupCount = layout.groupCount();
    model.materials.resize(groupCount);
    model.primitives.resize(groupCount);
    for (size_t g = 0; g < groupCount; ++g) {
        model.materials[g].name = layout.groups()[g].label;
        model.materials[g].baseColor = groupColorFor(layout, g);
        model.primitives[g].material = static_cast<uint32_t>(g);
    }

    const float t = std::max(options.thickness, 0.01f);
    const auto limbWidth = [&](float len) { return std::clamp(0.32f * len, 0.01f, 0.11f) * t; };
    std::vector<float> incomingWidth(n, 0.02f * t);
    for (size_t j = 0; j < n; ++j) {
        Builder b{&model.primitives[layout.groupOf(j)], static_cast<uint16_t>(j)};
        const bool isHead = layout.jointName(j) == "Head";
        if (isHead) {
            const float r = options.headRadius;
            b.ellipsoid(restPos[j] + Vec3{0.0f, 0.8f * r, 0.01f}, Vec3{0.8f * r, r, 0.9f * r}, options.headSegments);
        }
        bool drewBone = false;
        for (const size_t c : children[j]) {
            const Vec3 d = restPos[c] - restPos[j];
            const float len = glm::length(d);
            if (len < 1e-3f) continue;
            drewBone = true;
            if (isHead) continue;  // the ellipsoid covers the head's bones (e.g. to the jaw)
            if (isTrunkGroup(layout, j) && isTrunkGroup(layout, c)) {
                const float w = options.torsoWidth * t, dd = options.torsoDepth * t;
                b.taperedBox(restPos[j], restPos[c], 0.9f * w, 0.9f * dd, w, dd);
                incomingWidth[c] = 0.5f * dd;
            } else {
                const float w = limbWidth(len);
                b.taperedBox(restPos[j], restPos[c], w, w, 0.75f * w, 0.75f * w);
                incomingWidth[c] = 0.75f * w;
            }
        }
        if (!drewBone && !isHead) b.cube(restPos[j], std::max(incomingWidth[j], 0.01f * t));
    }

    bool any = false;
    for (const Primitive& p : model.primitives)
        for (const Vertex& v : p.vertices) {
            model.boundsMin = any ? glm::min(model.boundsMin, v.position) : v.position;
            model.boundsMax = any ? glm::max(model.boundsMax, v.position) : v.position;
            any = true;
        }
    return model;
}

}  // namespace posesynth::avatars
