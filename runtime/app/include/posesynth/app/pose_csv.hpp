#pragma once
// Pose recordings as CSV, one row per (frame, Pose, joint): local rotation and world position.
// Columns: frame,time_s,pose,joint,qw,qx,qy,qz,px,py,pz
//  - joint "@anchor": the anchor rotation and position
//  - joint "@pelvis": q is identity, p is the pelvis offset (anchor frame)
//  - every joint of the layout: its local rotation and its world position (forward kinematics)
// Text fields are quoted per RFC 4180 when they hold a comma, a double quote or a line break, so
// any Pose or joint name keeps the row at 11 fields.

#include "posesynth/core/graph.hpp"
#include "posesynth/recording/data_file.hpp"

#include <chrono>
#include <string>
#include <string_view>
#include <vector>

namespace posesynth::app {

// One CSV field per RFC 4180: as is, or in double quotes with inner quotes doubled.
std::string csvField(std::string_view text);

class PoseCsvWriter {
public:
    // Opens (truncates) the file; check ok() and error(). With Compression::Gzip the file is a
    // .csv.gz stream: each frame is fed to deflate as it is written, and every flush() is a sync
    // flush, so a killed process leaves a file that decompresses up to the last flush.
    PoseCsvWriter(const std::string& path, const core::Graph& graph, std::vector<size_t> poses,
                  recording::Compression compression = recording::Compression::None);
    ~PoseCsvWriter();
    PoseCsvWriter(const PoseCsvWriter&) = delete;
    PoseCsvWriter& operator=(const PoseCsvWriter&) = delete;

    bool ok() const { return out_.isOpen() && !failed_; }
    const std::string& error() const { return error_; }
    // Appends one frame. Whole frames reach the file at least every `flushInterval` (and whenever
    // a megabyte is pending), so a killed process leaves the file ending at a frame boundary
    // (unless killed inside that one write). No allocation once the buffer has grown.
    void write(const core::EvalContext& context);
    // Writes what is pending (whole frames); false (with error()) if a write failed.
    bool flush();
    // Flushes and closes; false (with error()) if any write failed.
    bool close();

    static constexpr std::chrono::milliseconds kFlushInterval{1000};

private:
    void fail();

    const core::Graph& graph_;
    std::vector<size_t> poses_;
    std::vector<std::string> poseNames_;                // quoted as needed
    std::vector<std::vector<std::string>> jointNames_;  // per recorded Pose, quoted as needed
    recording::DataFileWriter out_;
    recording::Compression compression_;
    std::string path_;
    std::string error_;
    bool failed_ = false;
    std::vector<core::Transform> world_;
    std::string pending_;
    std::chrono::steady_clock::time_point lastFlush_;
};

// A recording read back (plain or .csv.gz, recording::readDataFile). A last row cut short (the writer was killed
// mid-write: no final line break, or too few fields) is dropped and counted in `tornRows`; any other malformed row is
// an error naming its line.
struct CsvTable {
    std::vector<std::string> header;
    std::vector<std::vector<std::string>> rows;
    size_t tornRows = 0;
};
core::Result<CsvTable> readCsv(const std::string& path);
// The same from text; `name` is used in messages.
core::Result<CsvTable> parseCsv(std::string_view text, const std::string& name);

}  // namespace posesynth::app
