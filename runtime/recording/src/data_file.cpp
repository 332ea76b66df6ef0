#include "posesynth/recording/data_file.hpp"

#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <climits>
#include <cstring>
#include <filesystem>
#include <vector>

namespace posesynth::recording {

namespace fs = std::filesystem;

namespace {
// deflate level 1: about 4x smaller than the text at a fraction of the cost of level 6 (measured in
// the README); the frame thread compresses as it records.
constexpr const char* kGzipMode = "wb1";
constexpr unsigned kGzipBuffer = 64u << 10;
}  // namespace

const char* compressionName(Compression compression) {
    return compression == Compression::Gzip ? "gzip" : "none";
}

std::string dataFileName(std::string_view csvName, Compression compression) {
    std::string name(csvName);
    if (compression == Compression::Gzip) name += ".gz";
    return name;
}

DataFileWriter::~DataFileWriter() {
    (void)close();
}

void DataFileWriter::fail(const char* what) {
    if (!error_.empty()) return;
    std::string why = std::strerror(errno);
    if (gz_) {
        int code = Z_OK;
        const char* message = gzerror(static_cast<gzFile>(gz_), &code);
        if (code != Z_ERRNO && message && *message) why = message;
    }
    error_ = path_ + ": " + what + ": " + why;
}

bool DataFileWriter::open(const std::string& path, Compression compression) {
    (void)close();
    path_ = path;
    error_.clear();
    if (compression == Compression::Gzip) {
        gzFile gz = gzopen(path.c_str(), kGzipMode);
        if (!gz) {
            error_ = path + ": cannot write: " + (errno ? std::strerror(errno) : "zlib could not open it");
            return false;
        }
        gz_ = gz;
        if (gzbuffer(gz, kGzipBuffer) != 0) fail("cannot set up compression");
        return error_.empty();
    }
    file_ = std::fopen(path.c_str(), "w");
    if (!file_) {
        error_ = path + ": cannot write: " + std::strerror(errno);
        return false;
    }
    std::setvbuf(file_, nullptr, _IONBF, 0);  // callers hand over whole rows; stdio never splits them
    return true;
}

bool DataFileWriter::write(std::string_view bytes) {
    if (!error_.empty() || bytes.empty()) return error_.empty();
    if (file_) {
        if (std::fwrite(bytes.data(), 1, bytes.size(), file_) != bytes.size()) fail("write failed");
    } else if (gz_) {
        while (!bytes.empty() && error_.empty()) {
            const unsigned n = bytes.size() > INT_MAX ? unsigned(INT_MAX) : unsigned(bytes.size());
            if (gzwrite(static_cast<gzFile>(gz_), bytes.data(), n) != int(n)) fail("write failed");
            bytes.remove_prefix(n);
        }
    }
    return error_.empty();
}

bool DataFileWriter::flush() {
    if (gz_ && error_.empty() && gzflush(static_cast<gzFile>(gz_), Z_SYNC_FLUSH) != Z_OK) fail("write failed");
    return error_.empty();
}

bool DataFileWriter::close() {
    if (file_) {
        if (std::fclose(file_) != 0) fail("write failed");
        file_ = nullptr;
    }
    if (gz_) {
        errno = 0;
        const int rc = gzclose(static_cast<gzFile>(gz_));
        gz_ = nullptr;
        if (rc != Z_OK && error_.empty())
            error_ = path_ + ": write failed: " + (errno ? std::strerror(errno) : "zlib could not finish the file");
    }
    return error_.empty();
}

namespace {

bool readBytes(const std::string& path, std::vector<unsigned char>& out) {
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (!f) return false;
    unsigned char chunk[1 << 16];
    size_t n = 0;
    while ((n = std::fread(chunk, 1, sizeof chunk, f)) > 0) out.insert(out.end(), chunk, chunk + n);
    const bool ok = !std::ferror(f);
    std::fclose(f);
    return ok;
}

// Inflates every gzip member of `in` (concatenated members are one file to gzip -dc too).
void inflateAll(const std::string& path, const std::vector<unsigned char>& in, DataFileText& out) {
    z_stream s{};
    if (inflateInit2(&s, 15 + 16) != Z_OK) {
        out.truncated = true;
        out.note = path + ": zlib could not start decompressing";
        return;
    }
    size_t fed = 0;  // bytes handed to zlib so far (in pieces: avail_in is 32 bits)
    auto refill = [&] {
        const size_t n = std::min(in.size() - fed, size_t{1} << 30);
        s.next_in = const_cast<unsigned char*>(in.data() + fed);
        s.avail_in = uInt(n);
        fed += n;
    };
    refill();
    char chunk[1 << 16];
    while (true) {
        s.next_out = reinterpret_cast<unsigned char*>(chunk);
        s.avail_out = sizeof chunk;
        const int rc = inflate(&s, Z_NO_FLUSH);
        out.text.append(chunk, sizeof chunk - s.avail_out);
        if (s.avail_in == 0 && fed < in.size()) refill();
        if (rc == Z_STREAM_END) {
            if (s.avail_in == 0) break;
            inflateReset(&s);  // another member follows
            continue;
        }
        if (rc == Z_OK || (rc == Z_BUF_ERROR && s.avail_in > 0)) continue;  // (the latter: just refilled)
        if (rc == Z_BUF_ERROR) {                                            // input ended inside the stream: cut off
            out.truncated = true;
            break;
        }
        out.truncated = true;
        out.note = path + ": compressed data corrupt after " + std::to_string(out.text.size()) + " bytes of text" +
                   (s.msg ? std::string(" (") + s.msg + ")" : std::string());
        break;
    }
    inflateEnd(&s);
}

}  // namespace

core::Result<DataFileText> readDataFile(const std::string& path) {
    std::error_code ec;
    std::vector<unsigned char> bytes;
    if (fs::is_directory(path, ec) || !readBytes(path, bytes))
        return core::Status::error(path + ": missing or unreadable");
    DataFileText out;
    if (bytes.size() >= 2 && bytes[0] == 0x1f && bytes[1] == 0x8b) {
        inflateAll(path, bytes, out);
    } else {
        out.text.assign(bytes.begin(), bytes.end());
    }
    return out;
}

std::string findDataFile(const std::string& dir, std::string_view csvName) {
    const fs::path plain = fs::path(dir) / std::string(csvName);
    std::error_code ec;
    if (fs::exists(plain, ec)) return plain.string();
    const fs::path gz = fs::path(dir) / (std::string(csvName) + ".gz");
    if (fs::exists(gz, ec)) return gz.string();
    return plain.string();
}

}  // namespace posesynth::recording
