// posesynth_ik_accuracy: accuracy of the full-body IK (runtime/ik) against motion-capture clips.
//
//   posesynth_ik_accuracy [--json] [--plot-dir DIR] [--max-frames N] [--metres-per-unit X]
//                         [--per-joint] [--modes 3,4,4c,5,6,7] FILE.bvh...
//
// Without files: every *.bvh in /usr/share/assimp/models/BVH (Debian assimp-testmodels) whose
// skeleton maps onto the humanoid; the others are listed as skipped. Each clip is evaluated in
// 3-point (HMD + wrists) and 6-point (+ waist and feet) mode, or in the modes --modes lists (4: + a
// waist tracker, 4c: + a chest tracker, 5: + foot trackers, 7: + all three; these have no target); see mocap_eval.hpp for the units,
// axes, ground and calibration conventions.
//
// Exit status: 0 all clips read (unmappable ones skipped with a note) and at least one evaluated,
// 1 a file could not be read or parsed (named on stderr; the other clips are still evaluated) or
// every clip was skipped, 2 bad command line.

#include "mocap_eval.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

namespace {

using namespace posesynth;
using ik_eval::TrackingMode;

constexpr const char* kDefaultClipDir = "/usr/share/assimp/models/BVH";

struct Options {
    bool json = false;
    bool perJoint = false;
    std::string plotDir;
    size_t maxFrames = 0;
    float metresPerUnit = 0.0f;
    std::vector<std::string> files;
    std::vector<TrackingMode> modes{TrackingMode::ThreePoint, TrackingMode::SixPoint};
};

void usage(std::ostream& out) {
    out << "usage: posesynth_ik_accuracy [--json] [--plot-dir DIR] [--max-frames N] [--metres-per-unit X]\n"
           "                             [--per-joint] [--modes 3,4,4c,5,6,7] [FILE.bvh...]\n"
           "  --modes: tracked points to evaluate, comma-separated (default 3,6): 3 HMD + wrists, 4 + waist,\n"
           "           4c + chest, 5 + feet, 6 + waist and feet, 7 + waist, chest and feet.\n"
           "  Without files: every *.bvh in "
        << kDefaultClipDir << " whose skeleton maps.\n";
}

std::optional<Options> parseArgs(int argc, char** argv) {
    Options o;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        auto value = [&](const char* what) -> std::optional<std::string> {
            if (i + 1 >= argc) {
                std::cerr << "posesynth_ik_accuracy: " << a << " needs " << what << "\n";
                return std::nullopt;
            }
            return std::string(argv[++i]);
        };
        if (a == "--json") {
            o.json = true;
        } else if (a == "--per-joint") {
            o.perJoint = true;
        } else if (a == "--plot-dir") {
            const auto v = value("a directory");
            if (!v) return std::nullopt;
            o.plotDir = *v;
        } else if (a == "--modes") {
            const auto v = value("a list such as 3,6");
            if (!v) return std::nullopt;
            o.modes.clear();
            std::stringstream list(*v);
            std::string item;
            while (std::getline(list, item, ',')) {
                std::optional<TrackingMode> mode;
                if (item == "4c") mode = TrackingMode::FourPointChest;
                else if (item.size() == 1) mode = ik::trackerSetFromPoints(item[0] - '0');
                if (!mode) {
                    std::cerr << "posesynth_ik_accuracy: --modes wants 3, 4, 4c, 5, 6 or 7, comma-separated; got '" << item
                              << "'\n";
                    return std::nullopt;
                }
                if (std::find(o.modes.begin(), o.modes.end(), *mode) == o.modes.end()) o.modes.push_back(*mode);
            }
            if (o.modes.empty()) {
                std::cerr << "posesynth_ik_accuracy: --modes needs at least one mode\n";
                return std::nullopt;
            }
        } else if (a == "--max-frames") {
            const auto v = value("a frame count");
            if (!v) return std::nullopt;
            char* end = nullptr;
            const long long n = std::strtoll(v->c_str(), &end, 10);
            if (v->empty() || *end != '\0' || n < 0) {
                std::cerr << "posesynth_ik_accuracy: --max-frames wants a non-negative integer, got '" << *v << "'\n";
                return std::nullopt;
            }
            o.maxFrames = static_cast<size_t>(n);
        } else if (a == "--metres-per-unit") {
            const auto v = value("a scale");
            if (!v) return std::nullopt;
            char* end = nullptr;
            const float s = std::strtof(v->c_str(), &end);
            if (v->empty() || *end != '\0' || !(s > 0.0f) || !std::isfinite(s)) {
                std::cerr << "posesynth_ik_accuracy: --metres-per-unit wants a positive number, got '" << *v << "'\n";
                return std::nullopt;
            }
            o.metresPerUnit = s;
        } else if (a == "-h" || a == "--help") {
            usage(std::cout);
            std::exit(0);
        } else if (a.size() > 1 && a[0] == '-') {
            std::cerr << "posesynth_ik_accuracy: unknown option '" << a << "'\n";
            return std::nullopt;
        } else {
            o.files.push_back(a);
        }
    }
    return o;
}

std::string jsonString(std::string_view s) {
    std::string out = "\"";
    for (const char c : s) {
        switch (c) {
            case '"':
                out += "\\\"";
                break;
            case '\\':
                out += "\\\\";
                break;
            case '\n':
                out += "\\n";
                break;
            case '\t':
                out += "\\t";
                break;
            case '\r':
                out += "\\r";
                break;
            default:
                if (static_cast<unsigned char>(c) < 0x20) {
                    char buf[8];
                    std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(static_cast<unsigned char>(c)));
                    out += buf;
                } else {
                    out += c;
                }
        }
    }
    return out + "\"";
}

std::string num(double v, int precision = 4) {
    if (!std::isfinite(v)) return "null";
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.*f", precision, v);
    return buf;
}

std::string fixed(double v, int precision) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.*f", precision, v);
    return buf;
}

std::string baseName(const std::string& path) {
    return std::filesystem::path(path).filename().string();
}

struct ClipResult {
    std::string file;
    ik_eval::PreparedClip prepared;
    std::vector<ik_eval::Evaluation> evaluations;
};

struct Note {
    std::string file;
    std::string message;
};

bool hasTarget(const ik_eval::Evaluation& e) { return std::isfinite(ik_eval::mpjpeTargetCm(e.mode)); }

bool met(const ik_eval::Evaluation& e) {
    return e.metrics.nonFiniteFrames == 0 && e.metrics.mpjpeCm <= ik_eval::mpjpeTargetCm(e.mode);
}

void printText(const std::vector<ClipResult>& results, const std::vector<Note>& skipped,
               const std::vector<Note>& errors, bool perJoint) {
    std::cout << "PoseSynth full-body IK accuracy against motion capture\n"
                 "targets: 6-point MPJPE <= "
              << ik_eval::mpjpeTargetCm(TrackingMode::SixPoint)
              << " cm, 3-point MPJPE <= " << ik_eval::mpjpeTargetCm(TrackingMode::ThreePoint) << " cm\n\n";
    for (const ClipResult& r : results) {
        const ik_eval::PreparedClip& p = r.prepared;
        std::cout << baseName(r.file) << ": scheme " << p.mapping.scheme << ", units " << p.units.how << ", yaw "
                  << p.facing.yawDegrees << " deg, ground shift " << fixed(p.groundShift, 3) << " m (sole "
                  << fixed(p.soleHeight, 3) << " m), " << p.frameCount << "/" << p.clip.frameCount << " frames at "
                  << fixed(1.0 / p.frameTime, 1) << " Hz, " << p.evaluatedJoints.size() << " joints, " << p.bones.size()
                  << " bones";
        if (p.skippedFrames > 0) std::cout << "; first " << p.skippedFrames << " frame(s) skipped: " << p.skippedWhy;
        if (!p.mapping.unmapped.empty()) {
            std::cout << "; unmapped:";
            for (const std::string& u : p.mapping.unmapped) std::cout << ' ' << u;
        }
        std::cout << "\n";
    }
    if (!results.empty()) std::cout << "\n";

    char line[256];
    std::snprintf(line, sizeof line, "%-18s %7s %-15s %9s %10s %13s %13s %9s %6s %s\n", "clip", "frames", "mode",
                  "MPJPE cm", "MPJRE deg", "jitter m/s^3", "truth m/s^3", "target", "met", "us/frame");
    std::cout << line;
    for (const ClipResult& r : results)
        for (const ik_eval::Evaluation& e : r.evaluations) {
            const ik_eval::Metrics& m = e.metrics;
            const std::string target = hasTarget(e) ? "<= " + fixed(ik_eval::mpjpeTargetCm(e.mode), 0) + " cm" : "-";
            std::snprintf(line, sizeof line, "%-18s %7zu %-15s %9.2f %10.2f %13.1f %13.1f %9s %6s %.1f\n",
                          baseName(r.file).c_str(), m.frames, std::string(ik_eval::modeName(e.mode)).c_str(), m.mpjpeCm,
                          m.mpjreDeg, m.jitterPredicted, m.jitterGroundTruth, target.c_str(), !hasTarget(e) ? "-" : met(e) ? "yes" : "NO",
                          m.frames ? e.solveSecondsTotal * 1e6 / static_cast<double>(m.frames) : 0.0);
            std::cout << line;
            if (m.nonFiniteFrames > 0)
                std::cout << "  warning: " << m.nonFiniteFrames << " frames with non-finite predicted positions\n";
        }
    if (perJoint)
        for (const ClipResult& r : results)
            for (const ik_eval::Evaluation& e : r.evaluations) {
                std::cout << "\n"
                          << baseName(r.file) << " " << ik_eval::modeName(e.mode) << " per-joint mean error (cm):\n";
                for (size_t i = 0; i < e.metrics.joints.size(); ++i) {
                    std::snprintf(line, sizeof line, "  %-14s %7.2f\n",
                                  r.prepared.layout->jointName(e.metrics.joints[i]).c_str(),
                                  e.metrics.perJointMeanCm[i]);
                    std::cout << line;
                }
            }
    for (const Note& s : skipped) std::cout << "note: skipped " << s.file << ": " << s.message << "\n";
    for (const Note& s : errors) std::cout << "error: " << s.message << "\n";
}

void printJson(const std::vector<ClipResult>& results, const std::vector<Note>& skipped,
               const std::vector<Note>& errors) {
    std::ostringstream o;
    o << "{\n  \"targets\": {\"sixPointMpjpeCm\": " << num(ik_eval::mpjpeTargetCm(TrackingMode::SixPoint), 1)
      << ", \"threePointMpjpeCm\": " << num(ik_eval::mpjpeTargetCm(TrackingMode::ThreePoint), 1) << "},\n";
    o << "  \"clips\": [";
    for (size_t c = 0; c < results.size(); ++c) {
        const ClipResult& r = results[c];
        const ik_eval::PreparedClip& p = r.prepared;
        o << (c ? "," : "") << "\n    {\"file\": " << jsonString(r.file)
          << ", \"clip\": " << jsonString(baseName(r.file)) << ", \"scheme\": " << jsonString(p.mapping.scheme)
          << ", \"metresPerUnit\": " << num(p.units.metresPerUnit, 6) << ", \"units\": " << jsonString(p.units.how)
          << ", \"yawDegrees\": " << p.facing.yawDegrees << ", \"groundShiftM\": " << num(p.groundShift, 4)
          << ", \"soleHeightM\": " << num(p.soleHeight, 4) << ", \"frames\": " << p.frameCount
          << ", \"clipFrames\": " << p.clip.frameCount << ", \"frameTime\": " << num(p.frameTime, 6)
          << ",\n     \"unmapped\": [";
        for (size_t i = 0; i < p.mapping.unmapped.size(); ++i)
            o << (i ? ", " : "") << jsonString(p.mapping.unmapped[i]);
        o << "],\n     \"results\": [";
        for (size_t k = 0; k < r.evaluations.size(); ++k) {
            const ik_eval::Evaluation& e = r.evaluations[k];
            const ik_eval::Metrics& m = e.metrics;
            o << (k ? "," : "") << "\n       {\"mode\": " << jsonString(ik_eval::modeName(e.mode))
              << ", \"frames\": " << m.frames << ", \"mpjpeCm\": " << num(m.mpjpeCm)
              << ", \"mpjreDeg\": " << num(m.mpjreDeg) << ", \"jitterMps3\": " << num(m.jitterPredicted, 2)
              << ", \"jitterGroundTruthMps3\": " << num(m.jitterGroundTruth, 2)
              << ", \"targetMpjpeCm\": " << num(ik_eval::mpjpeTargetCm(e.mode), 1)
              << ", \"met\": " << (!hasTarget(e) ? "null" : met(e) ? "true" : "false") << ", \"nonFiniteFrames\": " << m.nonFiniteFrames
              << ", \"solveMicrosPerFrame\": "
              << num(m.frames ? e.solveSecondsTotal * 1e6 / static_cast<double>(m.frames) : 0.0, 2)
              << ",\n        \"perJointMeanCm\": {";
            for (size_t i = 0; i < m.joints.size(); ++i)
                o << (i ? ", " : "") << jsonString(p.layout->jointName(m.joints[i])) << ": "
                  << num(m.perJointMeanCm[i]);
            o << "}}";
        }
        o << "\n     ]}";
    }
    o << "\n  ],\n  \"skipped\": [";
    for (size_t i = 0; i < skipped.size(); ++i)
        o << (i ? ", " : "") << "{\"file\": " << jsonString(skipped[i].file)
          << ", \"reason\": " << jsonString(skipped[i].message) << "}";
    o << "],\n  \"errors\": [";
    for (size_t i = 0; i < errors.size(); ++i)
        o << (i ? ", " : "") << "{\"file\": " << jsonString(errors[i].file)
          << ", \"message\": " << jsonString(errors[i].message) << "}";
    o << "]\n}\n";
    std::cout << o.str();
}

}  // namespace

int main(int argc, char** argv) {
    const std::optional<Options> parsed = parseArgs(argc, argv);
    if (!parsed) {
        usage(std::cerr);
        return 2;
    }
    Options options = *parsed;
    const bool defaultSet = options.files.empty();
    std::vector<Note> errors, skipped;
    if (defaultSet) {
        std::error_code ec;
        for (const auto& entry : std::filesystem::directory_iterator(kDefaultClipDir, ec))
            if (entry.is_regular_file() && entry.path().extension() == ".bvh")
                options.files.push_back(entry.path().string());
        if (ec) {
            std::cerr << "posesynth_ik_accuracy: " << kDefaultClipDir << ": " << ec.message()
                      << " (install assimp-testmodels or name BVH files)\n";
            return 1;
        }
        std::sort(options.files.begin(), options.files.end());
        if (options.files.empty()) {
            std::cerr << "posesynth_ik_accuracy: no *.bvh files in " << kDefaultClipDir << "\n";
            return 1;
        }
    }
    if (!options.plotDir.empty()) {
        std::error_code ec;
        std::filesystem::create_directories(options.plotDir, ec);
        if (ec) {
            std::cerr << "posesynth_ik_accuracy: cannot create plot directory " << options.plotDir << ": "
                      << ec.message() << "\n";
            return 1;
        }
    }

    ik_eval::PrepareOptions prepareOptions;
    prepareOptions.maxFrames = options.maxFrames;
    prepareOptions.metresPerUnit = options.metresPerUnit;
    std::vector<ClipResult> results;
    for (const std::string& file : options.files) {
        core::Result<avatars::BvhClip> clip = avatars::loadBvhFile(file);
        if (!clip) {
            std::cerr << "posesynth_ik_accuracy: " << clip.message() << "\n";
            errors.push_back({file, clip.message()});
            continue;
        }
        core::Result<ik_eval::PreparedClip> prepared =
            ik_eval::prepareClip(std::move(clip.value()), file, prepareOptions);
        if (!prepared) {
            // A skeleton this tool cannot map is a limitation of the tool, not bad input.
            skipped.push_back({file, prepared.message()});
            continue;
        }
        ClipResult r{file, std::move(prepared.value()), {}};
        bool failed = false;
        for (const TrackingMode mode : options.modes) {
            core::Result<ik_eval::Evaluation> e = ik_eval::evaluateSolver(r.prepared, mode);
            if (!e) {
                std::cerr << "posesynth_ik_accuracy: " << e.message() << "\n";
                errors.push_back({file, e.message()});
                failed = true;
                break;
            }
            if (!options.plotDir.empty()) {
                const std::string stem = std::filesystem::path(file).stem().string();
                const std::string svgPath = (std::filesystem::path(options.plotDir) /
                                             (stem + "_" + std::to_string(mode.points()) + "point" + (mode.waist ? "_waist" : "") +
                                              (mode.chest ? "_chest" : "") + (mode.feet ? "_feet" : "") + ".svg"))
                                                .string();
                std::ofstream out(svgPath);
                out << ik_eval::errorPlotSvg(r.prepared, e.value());
                if (!out) {
                    std::cerr << "posesynth_ik_accuracy: cannot write " << svgPath << "\n";
                    errors.push_back({file, "cannot write " + svgPath});
                }
            }
            r.evaluations.push_back(std::move(e.value()));
        }
        if (!failed) results.push_back(std::move(r));
    }

    if (options.json)
        printJson(results, skipped, errors);
    else
        printText(results, skipped, errors, options.perJoint);
    if (results.empty() && errors.empty()) {
        // Every clip was skipped: nothing was measured, which a script must not read as success.
        std::cerr << "posesynth_ik_accuracy: no clip could be evaluated (every one was skipped)\n";
        return 1;
    }
    return errors.empty() ? 0 : 1;
}
