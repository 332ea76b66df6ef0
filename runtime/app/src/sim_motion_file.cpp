#include "posesynth/app/sim_motion_file.hpp"

#include "posesynth/avatars/bvh_humanoid.hpp"
#include "posesynth/core/rig.hpp"
#include "posesynth/ik/full_body.hpp"

#include <array>
#include <cstdio>
#include <vector>

namespace posesynth::app {

namespace {

// The six-point set ik::devicesFromBones fills for TrackerSet::SixPoint, by their motion file
// names (the simulated runtime's loadBvh keeps the same).
struct Device {
    core::BindPoint bind;
    const char* name;
};
constexpr std::array<Device, 6> kDevices{{{core::BindPoint::Head, "head"},
                                          {core::BindPoint::LeftHand, "left_hand"},
                                          {core::BindPoint::RightHand, "right_hand"},
                                          {core::BindPoint::Waist, "waist"},
                                          {core::BindPoint::LeftFoot, "left_foot"},
                                          {core::BindPoint::RightFoot, "right_foot"}}};

// One key: the time in µs steps, the position in 0.1 mm, the rotation as [w, x, y, z] in 1e-4.
void appendKey(std::string& out, double t, const core::TrackedPose& p) {
    char line[192];
    const core::Vec3& x = p.pose.position;
    const core::Quat& q = p.pose.rotation;
    std::snprintf(line, sizeof line, "{t=%.6f,position=[%.4f,%.4f,%.4f],rotation=[%.4f,%.4f,%.4f,%.4f]%s},\n", t,
                  double(x.x), double(x.y), double(x.z), double(q.w), double(q.x), double(q.y), double(q.z),
                  p.usable() ? "" : ",tracked=false");
    out += line;
}

}  // namespace

core::Result<std::string> deviceMotionOfClip(const std::string& bvhPath) {
    auto prepared = avatars::loadAndPrepare(bvhPath);
    if (!prepared) return core::Status::error(prepared.message());
    const avatars::PreparedClip& clip = prepared.value();
    if (clip.frameCount == 0) return core::Status::error(bvhPath + ": the clip has no frames");
    std::array<std::string, kDevices.size()> tracks;
    avatars::FrameScratch scratch;
    std::vector<core::Transform> bones(clip.layout->jointCount());
    core::Rig rig;
    const ik::DeviceOffsets offsets{};
    for (size_t f = 0; f < clip.frameCount; ++f) {
        const double t = double(f) * clip.frameTime;
        avatars::groundTruthBones(clip, f, scratch, bones);
        ik::devicesFromBones(*clip.layout, bones, offsets, ik::TrackerSet::SixPoint, t, rig);
        for (size_t d = 0; d < kDevices.size(); ++d) appendKey(tracks[d], t, rig[kDevices[d].bind]);
    }
    std::string out = "# The simulated devices' motion of " + bvhPath + " (made by posesynth serve)\nversion = 1\n";
    for (size_t d = 0; d < kDevices.size(); ++d)
        out += "\n[[device]]\nname = \"" + std::string(kDevices[d].name) + "\"\nkeys = [\n" + tracks[d] + "]\n";
    return out;
}

}  // namespace posesynth::app
