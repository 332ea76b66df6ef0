// posesynth_fuzz: a seeded mutation loop over the loaders that read files from users and from the
// machine: experiment files (TOML), BVH clips, glTF/VRM models and OpenXR runtime manifests.
//
// Each target first replays its regression corpus (tests/fuzz/corpus/<target>/: inputs that once
// crashed, hung or were accepted wrongly), then mutates its seeds (the shipped examples, the
// fixtures, assimp-testmodels clips and models, generated files) for a fixed time with a fixed
// seed. A loader must answer every input with a result or an error: an escaped exception, a
// crash, a sanitizer report or an input that takes longer than the hang limit fails the run, and
// the input is written to --out (to be added to the corpus once fixed).
//
//   posesynth_fuzz --target experiment|bvh|gltf|manifest --seconds S [--seed N] [--corpus DIR]
//                  [--source DIR] [--out DIR]

#include "posesynth/avatars/bvh.hpp"
#include "posesynth/avatars/bvh_humanoid.hpp"
#include "posesynth/avatars/gltf.hpp"
#include "posesynth/avatars/procedural.hpp"
#include "posesynth/config/experiment.hpp"
#include "posesynth/core/file_read.hpp"
#include "posesynth/xr/runtimes.hpp"

#include <fcntl.h>
#include <unistd.h>
#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <functional>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#if defined(__SANITIZE_ADDRESS__)
#include <sanitizer/common_interface_defs.h>
#endif

namespace fs = std::filesystem;
using namespace posesynth;

namespace {

constexpr unsigned kHangSeconds = 20;  // one input; generous for the sanitizer build

// The input being tried, kept where a signal handler can write it out.
std::string gCurrent;
char gCrashPath[4096] = {};

void dumpCurrent() {
    const int fd = ::open(gCrashPath, O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd < 0) return;
    size_t done = 0;
    while (done < gCurrent.size()) {
        const ssize_t n = ::write(fd, gCurrent.data() + done, gCurrent.size() - done);
        if (n <= 0) break;
        done += static_cast<size_t>(n);
    }
    ::close(fd);
    const char msg[] = "posesynth_fuzz: the failing input was written to ";
    [[maybe_unused]] ssize_t w = ::write(2, msg, sizeof msg - 1);
    w = ::write(2, gCrashPath, std::strlen(gCrashPath));
    w = ::write(2, "\n", 1);
}

void onFatalSignal(int sig) {
    dumpCurrent();
    if (sig == SIGALRM) {
        const char msg[] = "posesynth_fuzz: HANG: one input took longer than the limit\n";
        [[maybe_unused]] ssize_t w = ::write(2, msg, sizeof msg - 1);
        ::_exit(3);
    }
    std::signal(sig, SIG_DFL);
    ::raise(sig);
}

void handle(int sig) {
    struct sigaction sa {};
    sa.sa_handler = onFatalSignal;
    sa.sa_flags = SA_ONSTACK;  // a stack overflow leaves no room on the normal stack
    sigemptyset(&sa.sa_mask);
    ::sigaction(sig, &sa, nullptr);
}

void installHandlers() {
    static std::vector<char> altStack(size_t{256} << 10);
    stack_t ss{};
    ss.ss_sp = altStack.data();
    ss.ss_size = altStack.size();
    ::sigaltstack(&ss, nullptr);
    handle(SIGALRM);
    handle(SIGABRT);
#if defined(__SANITIZE_ADDRESS__)
    // The sanitizers report SEGV themselves; they call this before exiting.
    __sanitizer_set_death_callback(dumpCurrent);
#else
    handle(SIGSEGV);
    handle(SIGBUS);
    handle(SIGFPE);
#endif
}

std::string readAll(const fs::path& p) {
    auto r = core::readFileBounded(p, core::kMaxAssetBytes, "seed");
    return r ? r.value() : std::string();
}

// ---- targets --------------------------------------------------------------------------------

struct Target {
    std::string name;
    std::function<void(const std::string&)> run;  // must return normally for every input
    std::vector<std::string> seeds;
};

fs::path scratchDir() {
    static const fs::path d = [] {
        const fs::path p = fs::temp_directory_path() / ("posesynth_fuzz_" + std::to_string(::getpid()));
        fs::create_directories(p);
        return p;
    }();
    return d;
}

void runExperiment(const std::string& text) {
    (void)config::loadExperimentString(text, "fuzz.toml");
}

void runBvh(const std::string& text) {
    auto clip = avatars::parseBvh(text, "fuzz.bvh");
    if (!clip) return;
    avatars::PrepareOptions o;
    o.maxFrames = 50;
    (void)avatars::prepareClip(std::move(clip.value()), "fuzz.bvh", o);
}

void runGltf(const std::string& bytes) {
    // External files resolve against an empty folder: a mutated uri reads nothing from the machine.
    static const fs::path base = scratchDir() / "gltf_base";
    fs::create_directories(base);
    avatars::LoadOptions o;
    (void)avatars::loadAvatarFromMemory({reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size()}, "fuzz.glb", o,
                                        base);
}

void runManifest(const std::string& text) {
    static const fs::path file = scratchDir() / "manifest.json";
    std::FILE* f = std::fopen(file.c_str(), "wb");
    if (!f) return;
    std::fwrite(text.data(), 1, text.size(), f);
    std::fclose(f);
    (void)xr::readRuntimeManifest(file);
}

// A large clip cut to its hierarchy and a few frames, so that each mutation is cheap to parse.
std::string shortenBvh(const std::string& text, size_t frames) {
    const size_t motion = text.find("MOTION");
    if (motion == std::string::npos) return text;
    size_t pos = motion;
    for (size_t lines = 0; lines < 3 + frames && pos != std::string::npos; ++lines) pos = text.find('\n', pos + 1);
    std::string out = text.substr(0, pos == std::string::npos ? text.size() : pos + 1);
    const size_t f = out.find("Frames:", motion);
    if (f != std::string::npos) {
        const size_t end = out.find('\n', f);
        out.replace(f, end - f, "Frames: " + std::to_string(frames));
    }
    return out;
}

void addFiles(std::vector<std::string>& seeds, const fs::path& dir, const std::vector<std::string>& exts,
              size_t maxBytes, bool recursive = false) {
    std::error_code ec;
    if (!fs::is_directory(dir, ec)) return;
    std::vector<fs::path> files;
    auto consider = [&](const fs::directory_entry& e) {
        std::error_code e2;
        if (!e.is_regular_file(e2)) return;
        const std::string ext = e.path().extension().string();
        if (std::find(exts.begin(), exts.end(), ext) == exts.end()) return;
        if (e.file_size(e2) <= maxBytes) files.push_back(e.path());
    };
    if (recursive)
        for (fs::recursive_directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) consider(*it);
    else
        for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) consider(*it);
    std::sort(files.begin(), files.end());  // a fixed order: the same seed gives the same inputs
    for (const fs::path& p : files) seeds.push_back(readAll(p));
}

std::vector<std::string> corpus(const fs::path& dir) {
    std::vector<std::string> out;
    addFiles(out, dir, {".toml", ".bvh", ".gltf", ".glb", ".json", ".txt"}, core::kMaxAssetBytes);
    return out;
}

Target makeTarget(const std::string& name, const fs::path& source) {
    Target t;
    t.name = name;
    if (name == "experiment") {
        t.run = runExperiment;
        addFiles(t.seeds, source / "config/experiments", {".toml"}, 1 << 20);
    } else if (name == "bvh") {
        t.run = runBvh;
        std::vector<std::string> clips;
        addFiles(clips, "/usr/share/assimp/models/BVH", {".bvh"}, 16 << 20);
        for (const std::string& c : clips) t.seeds.push_back(shortenBvh(c, 20));
        t.seeds.push_back(
            "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation "
            "Yrotation\n"
            "  JOINT Spine\n  {\n    OFFSET 0 1 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n    End Site\n    {\n"
            "      OFFSET 0 1 0\n    }\n  }\n}\nMOTION\nFrames: 2\nFrame Time: 0.0333333\n0 0 0 0 0 0 0 0 0\n1 2 3 4 5 "
            "6 7 8 9\n");
    } else if (name == "gltf") {
        t.run = runGltf;
        for (const bool binary : {true, false}) {
            avatars::WriteOptions o;
            o.binary = binary;
            o.humanoid = binary ? avatars::HumanoidExtension::Vrm1 : avatars::HumanoidExtension::Vrm0;
            const fs::path p = scratchDir() / (binary ? "seed.glb" : "seed.gltf");
            if (avatars::writeGltf(avatars::makeMannequin(core::leftArmLayout()), p, o)) t.seeds.push_back(readAll(p));
        }
        addFiles(t.seeds, "/usr/share/assimp/models/glTF2", {".gltf", ".glb"}, 48 << 10, true);
    } else if (name == "manifest") {
        t.run = runManifest;
        t.seeds.push_back(
            "{\n  \"file_format_version\": \"1.0.0\",\n  \"runtime\": {\n    \"name\": \"Fuzz\",\n"
            "    \"library_path\": \"./libfuzz.so\"\n  }\n}\n");
        t.seeds.push_back(
            "{\"file_format_version\": \"1.0.0\", \"runtime\": {\"library_path\": \"libx.so\", "
            "\"functions\": {\"xrNegotiateLoaderRuntimeInterface\": \"f\"}}, \"extra\": [1, 2.5, null, true]}");
    }
    return t;
}

// ---- mutations ------------------------------------------------------------------------------

const std::vector<std::string> kTokens = {
    "1e999",
    "-1e999",
    "nan",
    "inf",
    "-inf",
    "1e308",
    "1e39",
    "-1e39",
    "1e-320",
    "1e20",
    "-1",
    "0",
    "-0",
    "2147483648",
    "99999999999999999999999",
    "0.5",
    "\"",
    "\\",
    "[",
    "]",
    "{",
    "}",
    ",",
    "=",
    ":",
    "\n",
    "\r\n",
    "#",
    "\"\"\"",
    "'''",
    "[[",
    "]]",
    "\x00",
    "\xff",
    "\xc3\x28",
    "true",
    "null",
    "End Site",
    "JOINT",
    "CHANNELS 7",
    "OFFSET",
    "MOTION",
    "Frames: 999999999",
    "Frame Time: 0",
    "version = 1",
    "[poses]",
    "glTF",
    "\"uri\": \"/dev/zero\"",
};

class Mutator {
public:
    explicit Mutator(uint64_t seed) : rng_(seed) {}

    std::string mutate(const std::vector<std::string>& seeds) {
        std::string s = seeds[pick(seeds.size())];
        const size_t rounds = 1 + pick(4);
        for (size_t r = 0; r < rounds; ++r) step(s, seeds);
        if (s.size() > (size_t{8} << 20)) s.resize(size_t{8} << 20);
        return s;
    }

private:
    size_t pick(size_t n) { return n == 0 ? 0 : std::uniform_int_distribution<size_t>(0, n - 1)(rng_); }

    void step(std::string& s, const std::vector<std::string>& seeds) {
        const size_t pos = pick(s.size() + 1);
        switch (pick(9)) {
            case 0:  // flip bits
                for (size_t i = 0, n = 1 + pick(8); i < n && !s.empty(); ++i)
                    s[pick(s.size())] ^= static_cast<char>(1u << pick(8));
                break;
            case 1:  // delete a range
                if (!s.empty()) s.erase(pos, 1 + pick(std::min<size_t>(s.size(), 256)));
                break;
            case 2: {  // duplicate a range
                if (s.empty()) break;
                const size_t from = pick(s.size());
                const std::string piece = s.substr(from, 1 + pick(512));
                s.insert(pos, piece);
                break;
            }
            case 3:  // insert a token
                s.insert(pos, kTokens[pick(kTokens.size())]);
                break;
            case 4: {  // replace a number with a token
                const size_t d = s.find_first_of("0123456789", pos);
                if (d == std::string::npos) break;
                size_t e = d;
                while (e < s.size() &&
                       (std::isdigit(static_cast<unsigned char>(s[e])) || s[e] == '.' || s[e] == 'e' || s[e] == '-'))
                    ++e;
                s.replace(d, e - d, kTokens[pick(20)]);
                break;
            }
            case 5:  // truncate
                s.resize(pos);
                break;
            case 6: {  // splice with another seed
                const std::string& other = seeds[pick(seeds.size())];
                const size_t from = pick(other.size() + 1);
                s = s.substr(0, pos) + other.substr(from);
                break;
            }
            case 7: {  // deep nesting
                const size_t depth = 1 + pick(pick(2) ? 300 : 30000);
                const char open = "[{"[pick(2)];
                s.insert(pos, std::string(depth, open));
                break;
            }
            default:  // replace one byte with a structural character
                if (!s.empty()) s[pick(s.size())] = "[]{}\",=:\n\0#"[pick(11)];
                break;
        }
    }

    std::mt19937_64 rng_;
};

// ---- driver ---------------------------------------------------------------------------------

bool tryInput(const Target& t, const std::string& input, const std::string& label) {
    gCurrent = input;
    ::alarm(kHangSeconds);
    try {
        t.run(input);
    } catch (const std::exception& e) {
        ::alarm(0);
        dumpCurrent();
        std::cerr << "posesynth_fuzz: " << t.name << ": " << label << ": an exception escaped the loader: " << e.what()
                  << '\n';
        return false;
    } catch (...) {
        ::alarm(0);
        dumpCurrent();
        std::cerr << "posesynth_fuzz: " << t.name << ": " << label << ": a non-standard exception escaped the loader\n";
        return false;
    }
    ::alarm(0);
    return true;
}

int usage() {
    std::cerr << "usage: posesynth_fuzz --target experiment|bvh|gltf|manifest --seconds S [--seed N] [--corpus DIR] "
                 "[--source DIR] [--out DIR]\n";
    return 2;
}

}  // namespace

int main(int argc, char** argv) {
    std::string targetName, corpusDir, sourceDir = ".", outDir = fs::temp_directory_path().string();
    double seconds = 10.0;
    uint64_t seed = 12;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        if (i + 1 >= argc) return usage();
        const std::string v = argv[++i];
        if (a == "--target")
            targetName = v;
        else if (a == "--seconds")
            seconds = std::stod(v);
        else if (a == "--seed")
            seed = std::stoull(v);
        else if (a == "--corpus")
            corpusDir = v;
        else if (a == "--source")
            sourceDir = v;
        else if (a == "--out")
            outDir = v;
        else
            return usage();
    }
    if (targetName != "experiment" && targetName != "bvh" && targetName != "gltf" && targetName != "manifest")
        return usage();
    if (const char* env = std::getenv("POSESYNTH_FUZZ_SECONDS"); env && *env) seconds = std::stod(env);
    fs::create_directories(outDir);
    std::snprintf(gCrashPath, sizeof gCrashPath, "%s/fuzz-failure-%s-seed%llu", outDir.c_str(), targetName.c_str(),
                  static_cast<unsigned long long>(seed));
    installHandlers();

    Target target = makeTarget(targetName, sourceDir);
    const std::vector<std::string> regression = corpusDir.empty() ? std::vector<std::string>{} : corpus(corpusDir);
    for (size_t i = 0; i < regression.size(); ++i)
        if (!tryInput(target, regression[i], "corpus input " + std::to_string(i + 1))) return 1;
    target.seeds.insert(target.seeds.end(), regression.begin(), regression.end());
    if (target.seeds.empty()) {
        std::cerr << "posesynth_fuzz: " << targetName << ": no seeds found\n";
        return 1;
    }
    for (size_t i = 0; i < target.seeds.size(); ++i)
        if (!tryInput(target, target.seeds[i], "seed " + std::to_string(i + 1))) return 1;

    Mutator mutator(seed);
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    size_t runs = 0;
    while (std::chrono::steady_clock::now() < end) {
        if (!tryInput(target, mutator.mutate(target.seeds),
                      "mutation " + std::to_string(runs + 1) + " of seed " + std::to_string(seed)))
            return 1;
        ++runs;
    }
    std::error_code ec;
    fs::remove_all(scratchDir(), ec);
    std::cout << "posesynth_fuzz: " << targetName << ": " << regression.size() << " corpus inputs, "
              << target.seeds.size() << " seeds, " << runs << " mutations in " << seconds << " s (seed " << seed
              << "): no crash, hang or escaped exception\n";
    return 0;
}
