#include "posesynth/core/file_read.hpp"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <memory>
#include <system_error>

namespace posesynth::core {

namespace {

std::string sizeText(std::uintmax_t bytes) {
    if (bytes >= (std::uintmax_t{1} << 20) && bytes % (std::uintmax_t{1} << 20) == 0)
        return std::to_string(bytes >> 20) + " MiB";
    return std::to_string(bytes) + " bytes";
}

struct FileCloser {
    void operator()(std::FILE* f) const { std::fclose(f); }
};

}  // namespace

Result<std::string> readFileBounded(const std::filesystem::path& path, std::uintmax_t maxBytes, std::string_view what) {
    namespace fs = std::filesystem;
    const std::string where = path.string();
    using R = Result<std::string>;
    std::error_code ec;
    const fs::file_status status = fs::status(path, ec);
    if (ec || !fs::exists(status)) {
        if (ec && ec != std::errc::no_such_file_or_directory && ec != std::errc::not_a_directory)
            return R::failure(where + ": cannot read (" + ec.message() + ")");
        return R::failure(where + ": no such file");
    }
    if (fs::is_directory(status)) return R::failure(where + ": is a directory, not a regular file");
    // Devices and FIFOs have no size to check and may never end (/dev/zero, a pipe).
    if (!fs::is_regular_file(status)) return R::failure(where + ": is not a regular file");
    const std::uintmax_t size = fs::file_size(path, ec);
    if (ec) return R::failure(where + ": cannot read (" + ec.message() + ")");
    const std::string tooLarge =
        where + ": larger than " + sizeText(maxBytes) + ", the limit for a " + std::string(what);
    if (size > maxBytes) return R::failure(tooLarge + " (" + std::to_string(size) + " bytes)");

    std::unique_ptr<std::FILE, FileCloser> file(std::fopen(where.c_str(), "rb"));
    if (!file) return R::failure(where + ": cannot open (" + std::strerror(errno) + ")");
    std::string text;
    text.resize(static_cast<size_t>(size));
    size_t got = size > 0 ? std::fread(text.data(), 1, text.size(), file.get()) : 0;
    if (std::ferror(file.get())) return R::failure(where + ": read error (" + std::strerror(errno) + ")");
    text.resize(got);
    // The file may have grown since it was measured; read on up to the cap, never past it.
    char chunk[4096];
    while (!std::feof(file.get())) {
        const size_t n = std::fread(chunk, 1, sizeof chunk, file.get());
        if (std::ferror(file.get())) return R::failure(where + ": read error (" + std::strerror(errno) + ")");
        if (text.size() + n > maxBytes) return R::failure(tooLarge);
        text.append(chunk, n);
        if (n == 0) break;
    }
    return text;
}

}  // namespace posesynth::core
