#include "posesynth/app/output_file.hpp"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <system_error>

namespace posesynth::app {

namespace fs = std::filesystem;

namespace {

core::Status createParent(const std::string& path, std::string_view flag) {
    const fs::path parent = fs::path(path).parent_path();
    if (parent.empty()) return core::Status::ok();
    std::error_code ec;
    fs::create_directories(parent, ec);
    if (ec)
        return core::Status::error(std::string(flag) + ": cannot create the folder " + parent.string() + ": " +
                                   ec.message());
    return core::Status::ok();
}

}  // namespace

core::Status checkOutputFile(const std::string& path, std::string_view flag) {
    if (path.empty()) return core::Status::error(std::string(flag) + ": empty path");
    std::error_code ec;
    if (fs::is_directory(path, ec)) return core::Status::error(std::string(flag) + ": " + path + " is a directory");
    if (auto s = createParent(path, flag); !s) return s;
    // "a": creates the file if needed without truncating what a previous run left.
    std::FILE* f = std::fopen(path.c_str(), "a");
    if (!f) return core::Status::error(std::string(flag) + ": cannot write " + path + ": " + std::strerror(errno));
    std::fclose(f);
    return core::Status::ok();
}

core::Status checkOutputDirectory(const std::string& dir, std::string_view flag) {
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (ec) return core::Status::error(std::string(flag) + ": cannot create " + dir + ": " + ec.message());
    if (!fs::is_directory(dir, ec)) return core::Status::error(std::string(flag) + ": " + dir + " is not a directory");
    const fs::path probe = fs::path(dir) / ".posesynth_write_test";
    std::FILE* f = std::fopen(probe.c_str(), "w");
    if (!f) return core::Status::error(std::string(flag) + ": cannot write into " + dir + ": " + std::strerror(errno));
    std::fclose(f);
    fs::remove(probe, ec);
    return core::Status::ok();
}

core::Status writeWholeFile(const std::string& path, std::string_view text) {
    std::FILE* f = std::fopen(path.c_str(), "w");
    if (!f) return core::Status::error(path + ": cannot write: " + std::strerror(errno));
    const bool written = std::fwrite(text.data(), 1, text.size(), f) == text.size();
    int writeErrno = errno;
    const bool flushed = std::fflush(f) == 0;
    if (written && !flushed) writeErrno = errno;
    const bool closed = std::fclose(f) == 0;
    if (written && flushed && !closed) writeErrno = errno;
    if (!written || !flushed || !closed)
        return core::Status::error(path + ": write failed: " + std::strerror(writeErrno));
    return core::Status::ok();
}

void OutputFailures::add(std::string message) {
    messages_.push_back(std::move(message));
}

}  // namespace posesynth::app
