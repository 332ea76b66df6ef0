// The frame-time cost of a session recording (--record DIR) at 3 users: what the frame thread
// spends per frame on the rig rows (every bind, controller inputs, both hands), the clock row and
// every Pose (4 humanoid Poses), including the once-a-second writes, next to the graph's own
// evaluation of the same frame for scale.
//
//   ./build/tests/posesynth_study_bench
#include "posesynth/app/clip_user.hpp"
#include "posesynth/app/pose_csv.hpp"
#include "posesynth/app/recording.hpp"
#include "posesynth/config/experiment.hpp"

#include <benchmark/benchmark.h>

#include <unistd.h>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

namespace {

using namespace posesynth;
using app::ClipUser;
using app::ClipUserOptions;
namespace fs = std::filesystem;

const char* kBvh = "/usr/share/assimp/models/BVH/01_01.bvh";

std::string threeUsers() {
    std::string t =
        "version = 1\nname = \"three\"\n[poses]\nA = \"humanoid\"\nB = \"humanoid\"\nC = \"humanoid\"\nfused = "
        "\"humanoid\"\n";
    for (const char* u : {"A", "B", "C"})
        t += std::string("[[converters]]\nname = \"track") + u + "\"\ntype = \"ik\"\nuser = \"" + u +
             "\"\noutput = \"" + u + "\"\n";
    t += "[[converters]]\nname = \"mix\"\ntype = \"mixer\"\ninputs = [\"A\", \"B\", \"C\"]\noutput = \"fused\"\n"
         "weights = { A = 0.4, B = 0.3, C = 0.3 }\n";
    return t;
}

struct Fixture {
    config::Experiment experiment;
    std::vector<core::RigSample> samples;  // one per user, hands valid
    std::vector<ClipUser> clips;
};

std::unique_ptr<Fixture> makeFixture() {
    auto loaded = config::loadExperimentString(threeUsers(), "three.toml");
    if (!loaded.ok()) return nullptr;
    auto f = std::make_unique<Fixture>(Fixture{std::move(*loaded.experiment), {}, {}});
    for (int u = 0; u < 3; ++u) {
        ClipUserOptions o;
        o.startSeconds = 2.0 * u;
        auto clip = ClipUser::load(kBvh, o);
        if (!clip) return nullptr;
        f->clips.push_back(std::move(clip.value()));
        core::RigSample s;
        f->clips.back().sample(1.0, s.rig);
        for (auto& hand : s.rig.hands) {  // a headset with hand tracking sends 26 joints per hand
            hand.valid = true;
            for (size_t j = 0; j < hand.joints.size(); ++j)
                hand.joints[j].position = s.rig.points[1].pose.position + core::Vec3(0.01f * float(j));
        }
        s.hostTimeNs = 123456789012345;
        s.displayTimeNs = 123456800012345;
        f->samples.push_back(s);
        f->experiment.graph.setRig(size_t(u), s.rig);
    }
    f->experiment.graph.evaluate({1.0, 90});
    return f;
}

// The recorder's frame-thread cost, plain CSV or ([recording] compression = "gzip") .csv.gz.
void recordFrames3Users(benchmark::State& state, config::RecordingSpec::Compression compression) {
    auto f = makeFixture();
    if (!f) {
        state.SkipWithError("cannot load the experiment or the clip");
        return;
    }
    f->experiment.recording.compression = compression;
    const fs::path dir = fs::temp_directory_path() / ("posesynth_bench_record_" + std::to_string(getpid()));
    fs::remove_all(dir);
    app::RecordingSetup setup;
    setup.experiment = &f->experiment;
    setup.users = {"A", "B", "C"};
    auto w = app::RecordingWriter::open(dir.string(), setup);
    if (!w) {
        state.SkipWithError(w.message().c_str());
        return;
    }
    uint64_t frame = 0;
    for (auto _ : state) {
        for (size_t u = 0; u < 3; ++u) w.value()->rig(frame, u, f->samples[u]);
        w.value()->endFrame({double(frame) / 90.0, frame}, 0);
        ++frame;
    }
    (void)w.value()->close();
    state.counters["MB_per_s_at_90Hz"] = double(fs::file_size(recording::findDataFile(dir.string(), "rigs.csv")) +
                                                fs::file_size(recording::findDataFile(dir.string(), "hands.csv")) +
                                                fs::file_size(recording::findDataFile(dir.string(), "poses.csv"))) /
                                         double(frame) * 90.0 / 1e6;
    fs::remove_all(dir);
}
void BM_RecordFrame3Users(benchmark::State& state) {
    recordFrames3Users(state, config::RecordingSpec::Compression::None);
}
void BM_RecordFrame3UsersGzip(benchmark::State& state) {
    recordFrames3Users(state, config::RecordingSpec::Compression::Gzip);
}
BENCHMARK(BM_RecordFrame3Users)->Iterations(3000)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_RecordFrame3UsersGzip)->Iterations(3000)->Unit(benchmark::kMicrosecond);

// The share of BM_RecordFrame3Users that is poses.csv: the Pose CSV writer alone on the same graph.
void BM_PoseCsv4Poses(benchmark::State& state) {
    auto f = makeFixture();
    if (!f) {
        state.SkipWithError("cannot load the experiment or the clip");
        return;
    }
    const fs::path file = fs::temp_directory_path() / ("posesynth_bench_poses_" + std::to_string(getpid()) + ".csv");
    app::PoseCsvWriter w(file.string(), f->experiment.graph, {0, 1, 2, 3});
    uint64_t frame = 0;
    for (auto _ : state) {
        w.write({double(frame) / 90.0, frame});
        ++frame;
    }
    (void)w.close();
    fs::remove(file);
}
BENCHMARK(BM_PoseCsv4Poses)->Iterations(3000)->Unit(benchmark::kMicrosecond);

void BM_GraphFrame3Users(benchmark::State& state) {
    auto f = makeFixture();
    if (!f) {
        state.SkipWithError("cannot load the experiment or the clip");
        return;
    }
    uint64_t frame = 0;
    for (auto _ : state) {
        for (size_t u = 0; u < 3; ++u) {
            f->clips[u].sample(double(frame) / 90.0, f->samples[u].rig);
            f->experiment.graph.setRig(u, f->samples[u].rig);
        }
        f->experiment.graph.evaluate({double(frame) / 90.0, frame});
        ++frame;
    }
}
BENCHMARK(BM_GraphFrame3Users)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
