#pragma once
// Session recordings (docs/recording.md): a folder of CSV files and a meta.json that pandas or R
// open without a custom reader, written as the session goes so that a crash loses at most the
// last second, and read back (tolerating a torn or corrupt tail) to replay a session exactly.
//
//   meta.json   format version, experiment (file name and its text), Poses and layouts, users, rate
//   frames.csv  frame,time_s,display_time_ns: the clock every frame was evaluated at
//   rigs.csv    every rig sample of every user: times, every bind with its flags, controller inputs
//   hands.csv   articulated hand joints, for the samples that had them
//   params.csv  every applied parameter change and trial event with its frame and origin
//   poses.csv   every Pose of every frame, in the columns of `posesynth evaluate`
// With [recording] compression = "gzip" in the experiment every CSV file is written as .csv.gz.
#include "posesynth/config/experiment.hpp"
#include "posesynth/core/parameters.hpp"
#include "posesynth/core/result.hpp"
#include "posesynth/core/rig_source.hpp"
#include "posesynth/recording/data_file.hpp"
#include "posesynth/recording/recording.hpp"

#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace posesynth::app {

class PoseCsvWriter;

struct RecordingSetup {
    const config::Experiment* experiment = nullptr;
    std::string experimentText;      // the experiment file's text as loaded (copied into meta.json)
    std::vector<std::string> users;  // rig users in feed order (the `user` column names them)
    std::string command;             // what made it ("run", "replay")
    std::string replayOf;            // the recording a replay came from, if any
};

// Writes one recording folder. Every call is on the frame thread; rows accumulate in memory and
// whole frames go to the files every half second (and whenever a buffer fills), so nothing
// per frame allocates once the buffers have grown and a SIGKILL loses at most about a second.
// Compressed (the experiment's [recording] compression = "gzip"): the rows of every file but
// frames.csv go to deflate at the end of each frame, and every half second each file is
// sync-flushed, frames.csv.gz last, so the kill guarantee is the same.
class RecordingWriter {
public:
    // Creates `dir` (which must not hold a recording already) and writes meta.json and the headers.
    static core::Result<std::unique_ptr<RecordingWriter>> open(const std::string& dir, const RecordingSetup& setup);
    ~RecordingWriter();
    RecordingWriter(const RecordingWriter&) = delete;
    RecordingWriter& operator=(const RecordingWriter&) = delete;

    // One rig sample of user `user` (an index into RecordingSetup::users) for `frame`.
    void rig(uint64_t frame, size_t user, const core::RigSample& sample);
    void change(const core::AppliedChange& change);
    // A snapshot row: the value a parameter (or enable flag) had when the recording started.
    void snapshot(uint64_t frame, const core::ParameterChange& change);
    // A trial event; `payloadJson` is JSON text (written as one quoted CSV field).
    void event(uint64_t frame, std::string_view origin, std::string_view label, std::string_view payloadJson);
    // Ends a frame: its clock row, its Poses, and a flush when a second has passed.
    void endFrame(const core::EvalContext& context, int64_t displayTimeNs);
    // Flushes everything and marks meta.json complete. Returns the first write error, if any.
    core::Status close();

    const std::string& dir() const { return dir_; }
    uint64_t frames() const { return frames_; }
    bool failed() const { return !error_.empty(); }
    const std::string& error() const { return error_; }

private:
    struct File {
        recording::DataFileWriter out;
        std::string buffer;
    };
    RecordingWriter() = default;
    bool openFile(File& file, const std::string& csvName, const std::string& header);
    void flushAll();
    void write(File& file);  // the buffer into the file (into deflate when compressed)
    void flush(File& file);  // write() and a sync flush
    void writeMeta(bool complete);
    void changeRow(uint64_t frame, std::string_view origin, const core::ParameterChange& change);

    std::string dir_;
    nlohmann::json meta_;
    std::vector<std::string> users_;  // as CSV fields (quoted where needed)
    File frames_csv_, rigs_, hands_, params_;
    std::unique_ptr<PoseCsvWriter> poses_;
    recording::Compression compression_ = recording::Compression::None;
    std::chrono::steady_clock::time_point lastFlush_;
    uint64_t frames_ = 0;
    std::string error_;
    bool closed_ = false;
};

// Reading is the recording module's (posesynth/recording/recording.hpp), named here as before.
using recording::kRecordingFormatVersion;
using recording::readRecording;
using recording::RecordedChange;
using recording::RecordedFrame;
using recording::RecordedRig;
using recording::Recording;
using recording::splitCsvRow;
// Fields are written with csvField (pose_csv.hpp).

}  // namespace posesynth::app
