// The frame loop of `posesynth run` allocates nothing in steady state: two in-process runs of the
// same experiment that differ only in length allocate the same number of times (set-up and
// tear-down are identical; the 180 extra frames add nothing). Counts operator new in this
// process, the xr layer, the renderer, the app and the simulated runtime included.
#include "posesynth/app/run.hpp"
#include "../support/allocation_counter.hpp"

#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

using namespace posesynth;

namespace {

uint64_t allocationsOfARun(int64_t frames, std::string& output) {
    app::RunOptions o;
    o.file = std::string(POSESYNTH_SOURCE_DIR) + "/config/experiments/coembodiment_weighted.toml";
    o.headless = true;
    o.frames = frames;
    std::ostringstream out, err;
    test::AllocationCounter counter;
    const int rc = app::runExperiment(o, out, err);
    const uint64_t n = counter.stop();
    output = out.str() + err.str();
    EXPECT_EQ(rc, 0) << output;
    return n;
}

}  // namespace

TEST(RunAllocations, SteadyStateFramesDoNotAllocate) {
    std::string shortRun, longRun;
    allocationsOfARun(30, shortRun);  // warm-up: first-use allocations of libraries and drivers
    const uint64_t a = allocationsOfARun(60, shortRun);
    const uint64_t b = allocationsOfARun(240, longRun);
    ASSERT_NE(shortRun.find("frames submitted: 60 "), std::string::npos) << shortRun;
    ASSERT_NE(longRun.find("frames submitted: 240 "), std::string::npos) << longRun;
    EXPECT_GT(a, 1000u) << "the counter must see the set-up's allocations";
    EXPECT_EQ(b, a) << "180 more frames allocated " << (int64_t(b) - int64_t(a)) << " more times";
}

namespace {

// The same with a session recording and the control API on: the recorder's rows go into
// buffers reserved up front and whole frames to the files, the server thread idles without
// allocating.
const std::string kDefaultExperiment =
    std::string(POSESYNTH_SOURCE_DIR) + "/config/experiments/coembodiment_weighted.toml";

uint64_t allocationsOfARecordedRun(int64_t frames, const std::string& dir, std::string& output,
                                   const std::string& experiment = kDefaultExperiment) {
    app::RunOptions o;
    o.file = experiment;
    o.headless = true;
    o.frames = frames;
    o.recordFile = dir;
    o.controlPort = 0;
    o.controlTokenFile = dir + ".token";
    std::filesystem::remove_all(dir);
    std::ofstream(o.controlTokenFile) << "t\n";
    std::ostringstream out, err;
    test::AllocationCounter counter;
    const int rc = app::runExperiment(o, out, err);
    const uint64_t n = counter.stop();
    output = out.str() + err.str();
    EXPECT_EQ(rc, 0) << output;
    return n;
}

}  // namespace

TEST(RunAllocations, SteadyStateFramesDoNotAllocateWhileRecording) {
    const std::string base =
        (std::filesystem::temp_directory_path() / ("posesynth_alloc_rec_" + std::to_string(getpid()))).string();
    std::string shortRun, longRun;
    allocationsOfARecordedRun(30, base + "_w", shortRun);
    const uint64_t a = allocationsOfARecordedRun(60, base + "_a", shortRun);
    const uint64_t b = allocationsOfARecordedRun(240, base + "_b", longRun);
    ASSERT_NE(longRun.find("recorded session: "), std::string::npos) << longRun;
    EXPECT_EQ(b, a) << "180 more recorded frames allocated " << (int64_t(b) - int64_t(a)) << " more times";
    for (const char* s : {"_w", "_a", "_b"}) {
        std::filesystem::remove_all(base + s);
        std::filesystem::remove(base + s + ".token");
    }
}

// The same with [recording] compression = "gzip": every frame's rows go through deflate (zlib's
// buffers are set up by the first write; this counts operator new, not zlib's malloc).
TEST(RunAllocations, SteadyStateFramesDoNotAllocateWhileRecordingCompressed) {
    const std::string base =
        (std::filesystem::temp_directory_path() / ("posesynth_alloc_gz_" + std::to_string(getpid()))).string();
    const std::string experiment = base + ".toml";
    {
        std::ifstream in(kDefaultExperiment);
        std::stringstream text;
        text << in.rdbuf();
        std::ofstream(experiment) << text.str() << "\n[recording]\ncompression = \"gzip\"\n";
    }
    std::string shortRun, longRun;
    allocationsOfARecordedRun(30, base + "_w", shortRun, experiment);
    const uint64_t a = allocationsOfARecordedRun(60, base + "_a", shortRun, experiment);
    const uint64_t b = allocationsOfARecordedRun(240, base + "_b", longRun, experiment);
    ASSERT_NE(longRun.find("recorded session: "), std::string::npos) << longRun;
    EXPECT_TRUE(std::filesystem::exists(base + "_b/poses.csv.gz"));
    EXPECT_EQ(b, a) << "180 more recorded frames allocated " << (int64_t(b) - int64_t(a)) << " more times";
    for (const char* s : {"_w", "_a", "_b"}) {
        std::filesystem::remove_all(base + s);
        std::filesystem::remove(base + s + ".token");
    }
    std::filesystem::remove(experiment);
}
