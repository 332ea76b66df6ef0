#pragma once
// The files of a recording on disk: plain CSV or gzip-compressed CSV (`.csv.gz`, zlib), written as
// the session goes and read back by the one reader (docs/recording.md, "Compressed recordings").
//
// A compressed file is one gzip stream that the writer sync-flushes (Z_SYNC_FLUSH) at every
// flush of the recording: everything fed before a flush is on disk as whole deflate blocks, so a
// file cut off by a crash or SIGKILL decompresses (gzip -dc, pandas, R, readDataFile) up to at
// least its last flush, without the gzip trailer that close() adds.
#include "posesynth/core/result.hpp"

#include <cstdint>
#include <cstdio>
#include <string>
#include <string_view>

namespace posesynth::recording {

enum class Compression { None, Gzip };

// "none" / "gzip": the names the experiment file's [recording] compression takes.
const char* compressionName(Compression compression);
// The file name a recording uses for `csvName` ("rigs.csv" -> "rigs.csv.gz" when compressed).
std::string dataFileName(std::string_view csvName, Compression compression);

// One output file of a recording. Writes go straight to the file (plain) or through deflate
// (gzip; the compressed bytes reach the file as zlib's 64 KiB buffer fills and at every flush()).
// No allocation after open(); a failed write is kept in error() and later writes are dropped.
class DataFileWriter {
public:
    DataFileWriter() = default;
    ~DataFileWriter();
    DataFileWriter(const DataFileWriter&) = delete;
    DataFileWriter& operator=(const DataFileWriter&) = delete;

    // Creates (truncates) `path`. False with error() naming the file when it cannot be written.
    bool open(const std::string& path, Compression compression);
    bool isOpen() const { return file_ != nullptr || gz_ != nullptr; }
    // Appends bytes (whole rows, so a plain file holds only whole rows at any time).
    bool write(std::string_view bytes);
    // Gzip: a sync flush, so that everything written so far decompresses from the file alone.
    // Plain: nothing (writes are unbuffered).
    bool flush();
    // Flushes, writes the gzip trailer and closes. False if any write failed.
    bool close();

    const std::string& path() const { return path_; }
    const std::string& error() const { return error_; }
    bool failed() const { return !error_.empty(); }

private:
    void fail(const char* what);

    std::string path_;
    std::string error_;
    std::FILE* file_ = nullptr;
    void* gz_ = nullptr;  // gzFile, kept out of this header
};

// A recording file's whole text: `path` as is, or decompressed when it starts with the gzip
// magic bytes. A compressed stream that ends early (the writer was killed) gives the text that
// came before the cut; a stream that is corrupt gives the text before the corruption and says so
// in `note` ("path: compressed data corrupt after N bytes of text"). Missing or unreadable:
// an error "path: missing or unreadable".
struct DataFileText {
    std::string text;
    bool truncated = false;  // a gzip stream without its end (cut off or corrupt)
    std::string note;        // set when the stream was corrupt
};
core::Result<DataFileText> readDataFile(const std::string& path);

// `dir/csvName` when it exists, else `dir/csvName.gz` when that exists, else `dir/csvName`
// (which then fails to open with the usual message).
std::string findDataFile(const std::string& dir, std::string_view csvName);

}  // namespace posesynth::recording
