#pragma once
// Pose recordings as CSV, one row per (frame, Pose, joint): local rotation and world position.
// Columns: frame,time_s,pose,joint,qw,qx,qy,qz,px,py,pz
//  - joint "@anchor": the anchor rotation and position
//  - joint "@pelvis": q is identity, p is the pelvis offset (anchor frame)
//  - every joint of the layout: its local rotation and its world position (forward kinematics)

#include "posesynth/core/graph.hpp"

#include <cstdio>
#include <string>
#include <vector>

namespace posesynth::app {

class PoseCsvWriter {
public:
    // Opens (truncates) the file; check ok() and error().
    PoseCsvWriter(const std::string& path, const core::Graph& graph, std::vector<size_t> poses);
    ~PoseCsvWriter();
    PoseCsvWriter(const PoseCsvWriter&) = delete;
    PoseCsvWriter& operator=(const PoseCsvWriter&) = delete;

    bool ok() const { return file_ != nullptr && !failed_; }
    const std::string& error() const { return error_; }
    void write(const core::EvalContext& context);
    // Flushes and closes; false (with error()) if any write failed.
    bool close();

private:
    const core::Graph& graph_;
    std::vector<size_t> poses_;
    std::FILE* file_ = nullptr;
    std::string path_;
    std::string error_;
    bool failed_ = false;
    std::vector<core::Transform> world_;
};

}  // namespace posesynth::app
