#pragma once
// One way to read an input file whole. Every loader goes through it so that a path naming a
// directory, a device (/dev/zero), a FIFO or a huge file gets the same clear error instead of an
// exception, a hang or unbounded memory use.

#include "posesynth/core/result.hpp"

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

namespace posesynth::core {

// Size caps of the loaders (bytes). Generous for real assets, small enough that a wrong path
// cannot exhaust memory.
inline constexpr std::uintmax_t kMaxExperimentBytes = std::uintmax_t{16} << 20;  // 16 MiB of TOML
inline constexpr std::uintmax_t kMaxManifestBytes = std::uintmax_t{1} << 20;     // 1 MiB of JSON
inline constexpr std::uintmax_t kMaxAssetBytes = std::uintmax_t{1} << 30;        // 1 GiB: BVH, glTF, images

// The whole content of a regular file of at most `maxBytes`. Failures name the path and say why:
// "no such file", "is a directory", "is not a regular file", "larger than ...", "cannot open",
// "read error". `what` names the kind of file in the size message ("experiment file").
Result<std::string> readFileBounded(const std::filesystem::path& path, std::uintmax_t maxBytes,
                                    std::string_view what = "file");

}  // namespace posesynth::core
