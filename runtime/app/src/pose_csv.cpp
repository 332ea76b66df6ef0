#include "posesynth/app/pose_csv.hpp"

#include "posesynth/core/file_read.hpp"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cstring>

namespace posesynth::app {

std::string csvField(std::string_view text) {
    if (text.find_first_of(",\"\r\n") == std::string_view::npos) return std::string(text);
    std::string out = "\"";
    for (const char c : text) {
        if (c == '"') out += '"';
        out += c;
    }
    out += '"';
    return out;
}

namespace {
constexpr size_t kFlushBytes = size_t{1} << 20;
}

PoseCsvWriter::PoseCsvWriter(const std::string& path, const core::Graph& graph, std::vector<size_t> poses,
                             recording::Compression compression)
    : graph_(graph), poses_(std::move(poses)), compression_(compression), path_(path) {
    // Plain files are written unbuffered: this class buffers whole frames itself, so a plain file
    // never holds half a row.
    if (!out_.open(path, compression)) {
        error_ = out_.error();
        return;
    }
    size_t maxJoints = 0;
    for (size_t p : poses_) {
        const core::Pose& pose = graph_.pose(p);
        maxJoints = std::max(maxJoints, pose.jointCount());
        poseNames_.push_back(csvField(graph_.poseName(p)));
        jointNames_.emplace_back();
        for (size_t j = 0; j < pose.jointCount(); ++j)
            jointNames_.back().push_back(csvField(pose.layout->jointName(j)));
    }
    world_.resize(maxJoints);
    pending_.reserve(2 * kFlushBytes);
    pending_ = "frame,time_s,pose,joint,qw,qx,qy,qz,px,py,pz\n";
    lastFlush_ = std::chrono::steady_clock::now();
    flush();  // the header now: an unwritable file shows before the first frame
}

PoseCsvWriter::~PoseCsvWriter() {
    close();
}

void PoseCsvWriter::fail() {
    if (!failed_) error_ = out_.failed() ? out_.error() : path_ + ": write failed: " + std::strerror(errno);
    failed_ = true;
}

void PoseCsvWriter::write(const core::EvalContext& context) {
    if (!ok()) return;
    // std::to_chars with a fixed precision prints exactly what printf's %.7f / %.6f prints (both
    // round the binary value correctly), several times faster: this runs on the frame thread.
    char prefix[64];
    char* p = std::to_chars(prefix, prefix + sizeof prefix, context.frame).ptr;
    *p++ = ',';
    p = std::to_chars(p, prefix + sizeof prefix - 1, context.timeSeconds, std::chars_format::fixed, 6).ptr;
    *p++ = ',';
    const std::string_view framePrefix(prefix, size_t(p - prefix));
    char number[400];
    auto row = [&](const std::string& pose, const std::string& joint, const core::Quat& q, const core::Vec3& v) {
        pending_ += framePrefix;
        pending_ += pose;
        pending_ += ',';
        pending_ += joint;
        char* n = number;
        char* const last = number + sizeof number;
        for (const float c : {q.w, q.x, q.y, q.z}) {
            *n++ = ',';
            n = std::to_chars(n, last, double(c), std::chars_format::fixed, 7).ptr;
        }
        for (const float c : {v.x, v.y, v.z}) {
            *n++ = ',';
            n = std::to_chars(n, last, double(c), std::chars_format::fixed, 6).ptr;
        }
        *n++ = '\n';
        pending_.append(number, size_t(n - number));
    };
    for (size_t i = 0; i < poses_.size(); ++i) {
        const core::Pose& pose = graph_.pose(poses_[i]);
        const std::span<core::Transform> world(world_.data(), pose.jointCount());
        core::computeWorldTransforms(pose, world);
        row(poseNames_[i], "@anchor", pose.anchorRotation, pose.anchorPosition);
        row(poseNames_[i], "@pelvis", core::kIdentityQuat, pose.pelvisOffset);
        for (size_t j = 0; j < pose.jointCount(); ++j)
            row(poseNames_[i], jointNames_[i][j], pose.joints[j], world[j].position);
    }
    // Compressed: every frame goes to deflate now, so the compression work is spread over the
    // frames instead of landing on the frame of a flush.
    if (compression_ == recording::Compression::Gzip) {
        if (!out_.write(pending_)) fail();
        pending_.clear();
    }
    // Half the reserve: the next frame fits without growing the buffer unless a single frame is
    // larger than a megabyte.
    if (pending_.size() * 2 > pending_.capacity() || std::chrono::steady_clock::now() - lastFlush_ >= kFlushInterval)
        flush();
}

bool PoseCsvWriter::flush() {
    lastFlush_ = std::chrono::steady_clock::now();
    if (!out_.isOpen() || failed_) return false;
    if (!out_.write(pending_) || !out_.flush()) fail();
    pending_.clear();  // keeps the capacity
    return !failed_;
}

bool PoseCsvWriter::close() {
    if (!out_.isOpen()) return !failed_ && error_.empty();
    flush();
    if (!out_.close()) fail();
    return !failed_;
}

core::Result<CsvTable> parseCsv(std::string_view text, const std::string& name) {
    using R = core::Result<CsvTable>;
    CsvTable table;
    std::vector<std::string> row;
    std::string field;
    size_t line = 1;
    bool quoted = false, fieldStarted = false, afterQuote = false;
    size_t i = 0;
    auto endRow = [&] {
        row.push_back(std::move(field));
        field.clear();
        fieldStarted = afterQuote = false;
        if (table.header.empty())
            table.header = std::move(row);
        else
            table.rows.push_back(std::move(row));
        row.clear();
    };
    for (; i < text.size(); ++i) {
        const char c = text[i];
        if (quoted) {
            if (c == '"') {
                if (i + 1 < text.size() && text[i + 1] == '"') {
                    field += '"';
                    ++i;
                } else {
                    quoted = false;
                    afterQuote = true;
                }
            } else {
                if (c == '\n') ++line;
                field += c;
            }
            continue;
        }
        if (c == ',') {
            row.push_back(std::move(field));
            field.clear();
            fieldStarted = afterQuote = false;
        } else if (c == '\n' || c == '\r') {
            if (c == '\r' && i + 1 < text.size() && text[i + 1] == '\n') ++i;
            ++line;
            endRow();
        } else if (c == '"' && !fieldStarted && field.empty()) {
            quoted = true;
            fieldStarted = true;
        } else if (afterQuote) {
            return R::failure(name + ":" + std::to_string(line) + ": text after a closing quote");
        } else {
            fieldStarted = true;
            field += c;
        }
    }
    // No final line break: the writer stopped inside this row.
    if (quoted || fieldStarted || !row.empty() || !field.empty()) ++table.tornRows;
    if (table.header.empty()) return R::failure(name + ": no header row");
    for (size_t r = 0; r < table.rows.size(); ++r)
        if (table.rows[r].size() != table.header.size()) {
            if (r + 1 == table.rows.size() && table.rows[r].size() < table.header.size()) {
                table.rows.pop_back();
                ++table.tornRows;
                break;
            }
            return R::failure(name + ": record " + std::to_string(r + 2) + " has " +
                              std::to_string(table.rows[r].size()) + " fields, the header " +
                              std::to_string(table.header.size()));
        }
    return table;
}

core::Result<CsvTable> readCsv(const std::string& path) {
    auto text = recording::readDataFile(path);
    if (!text) return core::Result<CsvTable>::failure(text.message());
    if (!text->note.empty()) return core::Result<CsvTable>::failure(text->note);
    return parseCsv(text->text, path);
}

}  // namespace posesynth::app
