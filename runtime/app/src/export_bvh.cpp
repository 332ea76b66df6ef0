// A recorded Pose as a BVH clip (docs/recording.md, "Export"): the hierarchy from the layout's rest
// offsets, centimetres, rotation channels Zrotation Xrotation Yrotation (R = Rz * Rx * Ry, the
// order of the CMU clips and MotionBuilder's default), one motion line per recorded frame.
#include "export_data.hpp"
#include "posesynth/app/output_file.hpp"

#include <charconv>
#include <cmath>
#include <string>
#include <vector>

namespace posesynth::app {

namespace {

constexpr double kCentimetres = 100.0;
constexpr double kDegrees = 57.29577951308232;

void putNumber(std::string& out, double v) {
    if (std::abs(v) < 5e-10) v = 0.0;  // no "-0" or 1e-17 noise
    char buf[40];
    auto r = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::fixed, 6);
    out.append(buf, r.ptr);
}

// Euler angles (degrees) of R = Rz(z) * Rx(x) * Ry(y). x from atan2 (asin loses digits near
// +-90 degrees); only at an exact gimbal lock (cos x = 0) is y set to 0 and z + y put into z.
core::Vec3 eulerZxy(const core::Quat& q) {
    const glm::dmat3 m = glm::mat3_cast(glm::dquat(q.w, q.x, q.y, q.z));  // m[column][row]
    const double m21 = m[1][2], m20 = m[0][2], m22 = m[2][2], m01 = m[1][0], m11 = m[1][1];
    const double cx = std::sqrt(m20 * m20 + m22 * m22);
    const double x = std::atan2(m21, cx);
    double y = 0.0, z = 0.0;
    if (cx > 1e-12) {
        y = std::atan2(-m20, m22);
        z = std::atan2(-m01, m11);
    } else {
        z = std::atan2(m[0][1], m[0][0]);
    }
    return {float(x * kDegrees), float(y * kDegrees), float(z * kDegrees)};
}

std::string bvhName(const std::string& name) {
    std::string out;
    for (char c : name) out += (c == ' ' || c == '\t' || c == '{' || c == '}') ? '_' : c;
    return out.empty() ? std::string("joint") : out;
}

struct Hierarchy {
    std::vector<std::vector<size_t>> children;
    std::vector<size_t> roots;
    std::vector<size_t> order;  // joints in the depth-first order of the file (its motion columns)
};

Hierarchy hierarchyOf(const core::PoseLayout& layout) {
    Hierarchy h;
    h.children.resize(layout.jointCount());
    for (size_t j = 0; j < layout.jointCount(); ++j) {
        const int32_t p = layout.parent(j);
        (p == core::PoseLayout::kRoot ? h.roots : h.children[size_t(p)]).push_back(j);
    }
    return h;
}

void putOffset(std::string& out, const std::string& indent, const core::Vec3& v) {
    out += indent + "OFFSET ";
    putNumber(out, v.x * kCentimetres);
    out += ' ';
    putNumber(out, v.y * kCentimetres);
    out += ' ';
    putNumber(out, v.z * kCentimetres);
    out += '\n';
}

void writeJoint(std::string& out, const core::PoseLayout& layout, Hierarchy& h, size_t j, size_t depth,
                bool positions) {
    const std::string indent(depth * 2, ' ');
    out += indent + (depth == 0 ? "ROOT " : "JOINT ") + bvhName(layout.jointName(j)) + "\n" + indent + "{\n";
    putOffset(out, indent + "  ", layout.restOffset(j));
    out += indent + (positions ? "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
                               : "  CHANNELS 3 Zrotation Xrotation Yrotation\n");
    h.order.push_back(j);
    for (size_t c : h.children[j]) writeJoint(out, layout, h, c, depth + 1, false);
    if (h.children[j].empty()) {  // a leaf: an End Site along its own bone, so importers draw it
        const core::Vec3 o = layout.restOffset(j);
        const float len = glm::length(o);
        const core::Vec3 tip = len > 1e-6f ? o * (0.25f) : core::Vec3(0.0f, 0.05f, 0.0f);
        out += indent + "  End Site\n" + indent + "  {\n";
        putOffset(out, indent + "    ", tip);
        out += indent + "  }\n";
    }
    out += indent + "}\n";
}

void putRotation(std::string& out, const core::Quat& q) {
    const core::Vec3 e = eulerZxy(q);
    for (float a : {e.z, e.x, e.y}) {
        out += ' ';
        putNumber(out, a);
    }
}

void putPosition(std::string& out, const core::Vec3& p) {
    for (float c : {p.x, p.y, p.z}) {
        out += ' ';
        putNumber(out, c * kCentimetres);
    }
}

}  // namespace

core::Status writeBvh(const PoseTrack& track, double frameTime, const std::string& path) {
    const core::PoseLayout& layout = *track.layout;
    Hierarchy h = hierarchyOf(layout);
    std::string out = "HIERARCHY\n";
    // One root joint carries the anchor (world position and rotation); several are children of an
    // "<Pose>_anchor" root that does.
    const bool single = h.roots.size() == 1;
    if (single) {
        writeJoint(out, layout, h, h.roots[0], 0, true);
    } else {
        out += "ROOT " + bvhName(track.name) +
               "_anchor\n{\n  OFFSET 0.000000 0.000000 0.000000\n"
               "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n";
        for (size_t r : h.roots) writeJoint(out, layout, h, r, 1, true);
        out += "}\n";
        // writeJoint wrote the roots as JOINT at depth 1: right for a child of the anchor root.
    }
    out += "MOTION\nFrames: " + std::to_string(track.poses.size()) + "\nFrame Time: ";
    char buf[40];
    out.append(buf, std::to_chars(buf, buf + sizeof buf, frameTime, std::chars_format::fixed, 9).ptr);
    out += '\n';
    for (const core::Pose& pose : track.poses) {
        std::string line;
        if (!single) {
            putPosition(line, pose.anchorPosition);
            putRotation(line, pose.anchorRotation);
        }
        for (size_t j : h.order) {
            const bool root = layout.parent(j) == core::PoseLayout::kRoot;
            if (root && single) {  // world: anchor * (rest offset + pelvis offset, joint rotation)
                const core::Vec3 world =
                    pose.anchorPosition + pose.anchorRotation * (layout.restOffset(j) + pose.pelvisOffset);
                putPosition(line, world - layout.restOffset(j));
                putRotation(line, pose.anchorRotation * pose.joints[j]);
            } else if (root) {
                putPosition(line, pose.pelvisOffset);
                putRotation(line, pose.joints[j]);
            } else {
                putRotation(line, pose.joints[j]);
            }
        }
        out.append(line, line.empty() ? 0 : 1);  // without the leading space
        out += '\n';
    }
    return writeWholeFile(path, out);
}

}  // namespace posesynth::app
