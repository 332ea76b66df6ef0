#include "posesynth/app/pose_csv.hpp"

#include <cerrno>
#include <cstring>

namespace posesynth::app {

PoseCsvWriter::PoseCsvWriter(const std::string& path, const core::Graph& graph, std::vector<size_t> poses)
    : graph_(graph), poses_(std::move(poses)), path_(path) {
    file_ = std::fopen(path.c_str(), "w");
    if (!file_) {
        error_ = path + ": cannot write: " + std::strerror(errno);
        return;
    }
    size_t maxJoints = 0;
    for (size_t p : poses_) maxJoints = std::max(maxJoints, graph_.pose(p).jointCount());
    world_.resize(maxJoints);
    if (std::fputs("frame,time_s,pose,joint,qw,qx,qy,qz,px,py,pz\n", file_) < 0) failed_ = true;
}

PoseCsvWriter::~PoseCsvWriter() { close(); }

void PoseCsvWriter::write(const core::EvalContext& context) {
    if (!ok()) return;
    auto row = [&](const std::string& pose, const std::string& joint, const core::Quat& q, const core::Vec3& p) {
        if (std::fprintf(file_, "%llu,%.6f,%s,%s,%.7f,%.7f,%.7f,%.7f,%.6f,%.6f,%.6f\n",
                         static_cast<unsigned long long>(context.frame), context.timeSeconds, pose.c_str(), joint.c_str(),
                         double(q.w), double(q.x), double(q.y), double(q.z), double(p.x), double(p.y), double(p.z)) < 0)
            failed_ = true;
    };
    for (size_t p : poses_) {
        const core::Pose& pose = graph_.pose(p);
        const std::string& name = graph_.poseName(p);
        const std::span<core::Transform> world(world_.data(), pose.jointCount());
        core::computeWorldTransforms(pose, world);
        row(name, "@anchor", pose.anchorRotation, pose.anchorPosition);
        row(name, "@pelvis", core::kIdentityQuat, pose.pelvisOffset);
        for (size_t j = 0; j < pose.jointCount(); ++j)
            row(name, pose.layout->jointName(j), pose.joints[j], world[j].position);
    }
    if (failed_) error_ = path_ + ": write failed: " + std::strerror(errno);
}

bool PoseCsvWriter::close() {
    if (!file_) return !failed_ && error_.empty();
    if (std::fclose(file_) != 0 && !failed_) {
        failed_ = true;
        error_ = path_ + ": write failed: " + std::strerror(errno);
    }
    file_ = nullptr;
    return !failed_;
}

}  // namespace posesynth::app
