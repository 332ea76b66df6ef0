// core::readFileBounded: the one file reader behind every loader.
#include "posesynth/core/file_read.hpp"

#include <gtest/gtest.h>

#include <sys/stat.h>
#include <unistd.h>
#include <filesystem>
#include <fstream>

using posesynth::core::readFileBounded;
namespace fs = std::filesystem;

namespace {
fs::path scratch(const std::string& name) {
    const fs::path dir = fs::temp_directory_path() / ("posesynth_file_read_" + std::to_string(::getpid()));
    fs::create_directories(dir);
    return dir / name;
}
}  // namespace

TEST(FileRead, ReadsARegularFileWhole) {
    const fs::path p = scratch("a.txt");
    std::ofstream(p, std::ios::binary) << "hello\0world";
    const auto r = readFileBounded(p, 100);
    ASSERT_TRUE(r.isOk()) << r.message();
    EXPECT_EQ(r.value(), "hello");
    std::ofstream(p, std::ios::binary).write("a\0b", 3);
    EXPECT_EQ(readFileBounded(p, 100).value(), std::string("a\0b", 3));
}

TEST(FileRead, DirectoryIsReportedAsADirectory) {
    const fs::path dir = scratch("folder");
    fs::create_directories(dir);
    const auto r = readFileBounded(dir, 100, "experiment file");
    ASSERT_FALSE(r.isOk());
    EXPECT_EQ(r.message(), dir.string() + ": is a directory, not a regular file");
}

TEST(FileRead, DevicesAndFifosAreNotReadWithoutEnd) {
    // /dev/zero never ends; a read without a cap would allocate until the process dies.
    const auto zero = readFileBounded("/dev/zero", 1 << 20);
    ASSERT_FALSE(zero.isOk());
    EXPECT_EQ(zero.message(), "/dev/zero: is not a regular file");
    const fs::path fifo = scratch("pipe");
    fs::remove(fifo);
    ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
    const auto pipe = readFileBounded(fifo, 100);  // opening it for reading would block forever
    ASSERT_FALSE(pipe.isOk());
    EXPECT_NE(pipe.message().find("is not a regular file"), std::string::npos);
}

TEST(FileRead, SizeCapIsEnforcedAndNamed) {
    const fs::path p = scratch("big.txt");
    std::ofstream(p, std::ios::binary) << std::string(4097, 'x');
    const auto r = readFileBounded(p, 4096, "BVH clip");
    ASSERT_FALSE(r.isOk());
    EXPECT_NE(r.message().find("larger than 4096 bytes, the limit for a BVH clip"), std::string::npos) << r.message();
    EXPECT_TRUE(readFileBounded(p, 4097).isOk());
}

TEST(FileRead, MissingFileSaysSo) {
    const auto r = readFileBounded("/nonexistent/dir/x.toml", 100);
    ASSERT_FALSE(r.isOk());
    EXPECT_EQ(r.message(), "/nonexistent/dir/x.toml: no such file");
}
