#include "posesynth/render/image_io.hpp"

#include <png.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <memory>

namespace posesynth::render {
namespace {
struct FileCloser {
    void operator()(std::FILE* f) const { std::fclose(f); }
};

// What libpng said, and errno at that moment (a failed fwrite: a full disk, a read-only file).
struct PngError {
    char message[160] = {};
    int err = 0;
};

[[noreturn]] void onPngError(png_structp png, png_const_charp message) {
    auto* e = static_cast<PngError*>(png_get_error_ptr(png));
    e->err = errno;
    std::snprintf(e->message, sizeof e->message, "%s", message ? message : "unknown error");
    png_longjmp(png, 1);
}

void onPngWarning(png_structp, png_const_charp) {}  // nothing a user can act on; not printed
}  // namespace

// libpng reports errors by longjmp; everything that owns memory lives outside the setjmp frame.
core::Status writePng(const std::string& path, const RgbaImage& image) {
    if (image.width == 0 || image.height == 0 || image.rgba.size() != size_t(image.width) * image.height * 4)
        return core::Status::error(path + ": image is empty or its pixel buffer does not match its size");
    std::unique_ptr<std::FILE, FileCloser> file(std::fopen(path.c_str(), "wb"));
    if (!file) return core::Status::error(path + ": cannot open for writing: " + std::strerror(errno));
    // Not a local of this frame: it changes between setjmp and longjmp.
    static thread_local PngError error;
    error = PngError{};
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &error, onPngError, onPngWarning);
    if (!png) return core::Status::error(path + ": png_create_write_struct failed");
    png_infop info = png_create_info_struct(png);
    if (!info || setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, &info);
        std::string why = error.message[0] ? std::string(error.message) : std::string("libpng failed");
        if (error.err != 0) why += std::string(" (") + std::strerror(error.err) + ")";
        return core::Status::error(path + ": write failed: " + why);
    }
    png_init_io(png, file.get());
    png_set_IHDR(png, info, image.width, image.height, 8, PNG_COLOR_TYPE_RGBA, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    for (uint32_t y = 0; y < image.height; ++y)
        png_write_row(png, const_cast<png_bytep>(image.rgba.data() + size_t(y) * image.width * 4));
    png_write_end(png, nullptr);
    png_destroy_write_struct(&png, &info);
    if (std::fflush(file.get()) != 0) return core::Status::error(path + ": write failed: " + std::strerror(errno));
    if (std::fclose(file.release()) != 0) return core::Status::error(path + ": write failed: " + std::strerror(errno));
    return core::Status::ok();
}

core::Result<RgbaImage> readPng(const std::string& path) {
    png_image png{};
    png.version = PNG_IMAGE_VERSION;
    if (!png_image_begin_read_from_file(&png, path.c_str()))
        return core::Result<RgbaImage>::failure(path + ": cannot read PNG: " + png.message);
    png.format = PNG_FORMAT_RGBA;
    RgbaImage image;
    image.width = png.width;
    image.height = png.height;
    image.rgba.resize(PNG_IMAGE_SIZE(png));
    if (!png_image_finish_read(&png, nullptr, image.rgba.data(), 0, nullptr)) {
        const std::string why = png.message;
        png_image_free(&png);
        return core::Result<RgbaImage>::failure(path + ": cannot decode PNG: " + why);
    }
    return image;
}

}  // namespace posesynth::render
