#pragma once
// Files in tests: a fresh (emptied) folder, a whole file read as bytes, a text written. Header-only.

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace posesynth::test {

// root/name, emptied and created.
inline std::filesystem::path freshDir(const std::filesystem::path& root, const std::string& name) {
    const std::filesystem::path dir = root / name;
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    return dir;
}

// The whole file (empty when it cannot be read).
inline std::string readFile(const std::filesystem::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
}

inline void writeFile(const std::filesystem::path& p, const std::string& text) {
    std::ofstream out(p, std::ios::binary);
    out << text;
}

}  // namespace posesynth::test
