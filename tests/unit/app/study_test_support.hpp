#pragma once
// Shared by the recording/replay and control API tests: a small two-user experiment whose users
// replay motion capture (no OpenXR, no Vulkan), run in-process on the frame loop's own clock.
#include "../../support/test_files.hpp"

#include "posesynth/app/cli.hpp"
#include "posesynth/app/run.hpp"
#include "posesynth/app/session_parts.hpp"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace study_test {

namespace fs = std::filesystem;

inline fs::path workDir(const std::string& name) {
    return posesynth::test::freshDir(
        fs::temp_directory_path() / ("posesynth_study_tests_" + std::to_string(::getpid())), name);
}

using posesynth::test::readFile;
using posesynth::test::writeFile;

// Two clip users through IK, a 70/30 mixer and a 50 ms delay behind it.
inline fs::path writeExperiment(const fs::path& dir, double rateHz) {
    const std::string bvh = "/usr/share/assimp/models/BVH/01_01.bvh";
    std::ostringstream t;
    t << "version = 1\nname = \"study test\"\nrate_hz = " << rateHz << "\n"
      << "[poses]\nuserA = \"humanoid\"\nuserB = \"humanoid\"\nfused = \"humanoid\"\nlate = \"humanoid\"\n"
      << "[[converters]]\nname = \"trackA\"\ntype = \"ik\"\nuser = \"A\"\noutput = \"userA\"\n"
      << "[[converters]]\nname = \"trackB\"\ntype = \"ik\"\nuser = \"B\"\noutput = \"userB\"\n"
      << "[[converters]]\nname = \"mix\"\ntype = \"mixer\"\ninputs = [\"userA\", \"userB\"]\noutput = \"fused\"\n"
      << "weights = { userA = 0.7, userB = 0.3 }\n"
      << "[[converters]]\nname = \"lag\"\ntype = \"delay\"\ninput = \"fused\"\noutput = \"late\"\nms = 50\nmax_ms = "
         "1000\n"
      << "[users.A]\nsource = \"clip\"\nclip = \"" << bvh << "\"\nstart_s = 1.0\n"
      << "[users.B]\nsource = \"clip\"\nclip = \"" << bvh << "\"\nstart_s = 6.0\n";
    const fs::path file = dir / "study.toml";
    writeFile(file, t.str());
    return file;
}

}  // namespace study_test
