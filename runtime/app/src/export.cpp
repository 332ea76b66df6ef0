#include "posesynth/app/export.hpp"

#include "export_data.hpp"
#include "posesynth/app/cli.hpp"
#include "posesynth/recording/data_file.hpp"

#include <CLI/CLI.hpp>

#include <charconv>
#include <filesystem>

namespace posesynth::app {

namespace fs = std::filesystem;

namespace {

core::Result<LoadedRecording> loadRecording(const std::string& dir) {
    auto read = recording::readRecording(dir);
    if (!read) return read.status();
    // Relative paths in the stored text resolve against where the file was (as replay does).
    config::LoadResult loaded = config::loadExperimentString(read->experimentText, read->experimentFile);
    if (!loaded.ok()) {
        std::string first;
        for (const config::Diagnostic& d : loaded.diagnostics)
            if (d.severity == config::Diagnostic::Severity::Error) {
                first = d.format();
                break;
            }
        return core::Status::error(dir + ": the experiment stored in the recording does not load: " + first);
    }
    return LoadedRecording{std::move(read.value()), std::move(*loaded.experiment)};
}

bool parseFloats(const std::vector<std::string>& f, size_t at, float* out, size_t n) {
    for (size_t k = 0; k < n; ++k) {
        const std::string& s = f[at + k];
        auto r = std::from_chars(s.data(), s.data() + s.size(), out[k]);
        if (r.ec != std::errc() || r.ptr != s.data() + s.size()) return false;
    }
    return true;
}

// Fills `track` from the rows of one Pose; `expect` is the next row's index in the frame (0: @anchor,
// 1: @pelvis, 2 + j: joint j). Returns what is wrong with the row, or an empty string.
std::string takeRow(const std::vector<std::string>& f, PoseTrack& track, size_t& expect) {
    const core::PoseLayout& layout = *track.layout;
    float v[7];
    if (!parseFloats(f, 4, v, 7)) return "not a number";
    uint64_t frame = 0;
    double time = 0.0;
    if (std::from_chars(f[0].data(), f[0].data() + f[0].size(), frame).ec != std::errc() ||
        std::from_chars(f[1].data(), f[1].data() + f[1].size(), time).ec != std::errc())
        return "frame or time_s is not a number";
    const std::string& joint = f[3];
    if (expect == 0) {
        if (joint != "@anchor") return "expected the @anchor row of a frame, found '" + joint + "'";
        core::Pose pose = core::Pose::rest(track.layout);
        pose.anchorRotation = glm::normalize(core::Quat(v[0], v[1], v[2], v[3]));
        pose.anchorPosition = {v[4], v[5], v[6]};
        track.poses.push_back(std::move(pose));
        track.frames.push_back(frame);
        track.times.push_back(time);
    } else if (frame != track.frames.back()) {
        return "frame " + std::to_string(track.frames.back()) + " of Pose '" + track.name + "' ends early";
    } else if (expect == 1) {
        if (joint != "@pelvis") return "expected the @pelvis row, found '" + joint + "'";
        track.poses.back().pelvisOffset = {v[4], v[5], v[6]};
    } else {
        const size_t j = expect - 2;
        if (joint != layout.jointName(j))
            return "expected joint '" + layout.jointName(j) + "' (layout " + layout.name() + "), found '" + joint + "'";
        track.poses.back().joints[j] = glm::normalize(core::Quat(v[0], v[1], v[2], v[3]));
    }
    expect = expect == layout.jointCount() + 1 ? 0 : expect + 1;
    return {};
}

}  // namespace

core::Result<PoseTrack> readPoseTrack(const LoadedRecording& loaded, const std::string& pose) {
    const core::Graph& graph = loaded.experiment.graph;
    PoseTrack track;
    track.name = pose;
    std::string names;
    for (size_t p = 0; p < graph.poseCount(); ++p) {
        names += (names.empty() ? "" : ", ") + graph.poseName(p);
        if (graph.poseName(p) == pose) track.layout = graph.pose(p).layout;
    }
    if (!track.layout)
        return core::Status::error(loaded.rec.dir + ": no Pose '" + pose + "' in this recording (Poses: " + names +
                                   ")");
    const std::string path = recording::findDataFile(loaded.rec.dir, "poses.csv");
    auto read = recording::readDataFile(path);
    if (!read) return read.status();
    const std::string& text = read->text;
    const uint64_t whole = loaded.rec.frames.empty() ? 0 : loaded.rec.frames.back().frame + 1;
    std::vector<std::string> fields;
    size_t expect = 0, line = 0;
    for (size_t pos = 0; pos < text.size();) {
        const size_t nl = text.find('\n', pos);
        if (nl == std::string::npos) break;  // a torn last row
        const std::string_view row(text.data() + pos, nl - pos);
        pos = nl + 1;
        if (++line == 1) continue;  // the header
        if (!recording::splitCsvRow(row, fields) || fields.size() != 11)
            return core::Status::error(path + ":" + std::to_string(line) + ": expected 11 fields");
        if (fields[2] != pose) continue;
        uint64_t frame = 0;
        std::from_chars(fields[0].data(), fields[0].data() + fields[0].size(), frame);
        if (expect == 0 && frame >= whole) break;  // past the frames every file holds whole
        if (const std::string why = takeRow(fields, track, expect); !why.empty())
            return core::Status::error(path + ":" + std::to_string(line) + ": " + why);
    }
    if (expect != 0) {  // the last frame was cut off
        track.poses.pop_back();
        track.frames.pop_back();
        track.times.pop_back();
    }
    if (track.poses.empty()) return core::Status::error(path + ": no whole frame of Pose '" + pose + "'");
    return track;
}

double meanFrameInterval(const LoadedRecording& loaded) {
    const auto& f = loaded.rec.frames;
    if (f.size() < 2 || !(f.back().timeSeconds > f.front().timeSeconds)) return 1.0 / loaded.experiment.rateHz;
    return (f.back().timeSeconds - f.front().timeSeconds) / double(f.size() - 1);
}

CLI::App* addExportCommand(CLI::App& app, ExportOptions& o) {
    auto* cmd =
        app.add_subcommand("export", "a session recording as BVH or BIDS-Motion (docs/recording.md, \"Export\")");
    cmd->add_option("dir", o.dir, "recording folder (made by run --record DIR)")->required();
    cmd->add_option("--bvh", o.bvh, "POSE OUT.bvh: one recorded Pose as a BVH clip")->expected(2);
    cmd->add_option("--bids", o.bidsOut, "OUT: the users' devices as a BIDS-Motion dataset (a folder)");
    cmd->add_option("--task", o.task, "BIDS task label (letters and digits; default: from the experiment's name)");
    cmd->add_option("--session", o.session, "BIDS session label (letters and digits; default: none)");
    return cmd;
}

int exportRecording(const ExportOptions& o, std::ostream& out, std::ostream& err) {
    if (o.bvh.empty() && o.bidsOut.empty()) {
        err << "export: nothing to export; give --bvh POSE OUT.bvh and/or --bids OUT\n";
        return kExitFailure;
    }
    auto loaded = loadRecording(o.dir);
    if (!loaded) {
        err << "export: " << loaded.message() << '\n';
        return kExitFailure;
    }
    for (const std::string& d : loaded->rec.damage) err << "warning: " << d << '\n';
    if (loaded->rec.frames.empty()) {
        err << "export: " << o.dir << ": no whole frame to export\n";
        return kExitFailure;
    }
    if (o.bvh.size() == 2) {
        const std::string& pose = o.bvh[0];
        const std::string& file = o.bvh[1];
        auto track = readPoseTrack(loaded.value(), pose);
        if (!track) {
            err << "export: " << track.message() << '\n';
            return kExitFailure;
        }
        if (core::Status s = writeBvh(track.value(), meanFrameInterval(loaded.value()), file); !s) {
            err << "export: " << s.message() << '\n';
            return kExitFailure;
        }
        std::error_code ec;
        out << "BVH: " << fs::absolute(file, ec).lexically_normal().string() << " (Pose " << pose << ", "
            << track->poses.size() << " frames)\n";
    }
    if (!o.bidsOut.empty()) {
        if (core::Status s = writeBids(loaded.value(), o, out); !s) {
            err << "export: " << s.message() << '\n';
            return kExitFailure;
        }
    }
    return kExitOk;
}

}  // namespace posesynth::app
