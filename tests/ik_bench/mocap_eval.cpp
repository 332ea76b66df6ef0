#include "mocap_eval.hpp"

#include <glm/geometric.hpp>
#include <glm/gtc/quaternion.hpp>

#include <algorithm>
#include <array>
#include <cassert>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>

namespace posesynth::ik_eval {
namespace {

using core::Quat;
using core::Transform;
using core::Vec3;

std::string formatFloat(double v, int precision) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.*f", precision, v);
    return buf;
}

}  // namespace

std::string modeName(TrackingMode mode) { return ik::trackerSetName(mode); }

double mpjpeTargetCm(TrackingMode mode) {
    if (mode == TrackingMode::ThreePoint) return 10.0;
    if (mode == TrackingMode::SixPoint) return 3.0;
    return std::numeric_limits<double>::quiet_NaN();
}

void fillRig(const core::PoseLayout& layout, std::span<const Transform> bones, const ik::DeviceOffsets& offsets,
             TrackingMode mode, double sampleTime, core::Rig& rig) {
    ik::devicesFromBones(layout, bones, offsets, mode, sampleTime, rig);
}

Metrics computeMetrics(std::span<const Vec3> predicted, std::span<const Vec3> truth, size_t jointStride, size_t frames,
                       std::span<const uint32_t> joints, std::span<const std::pair<uint32_t, uint32_t>> bones,
                       double frameTime) {
    assert(predicted.size() >= frames * jointStride && truth.size() >= frames * jointStride);
    Metrics m;
    m.frames = frames;
    m.joints.assign(joints.begin(), joints.end());
    m.perJointMeanCm.assign(joints.size(), 0.0);
    m.perFrameCm.assign(frames * joints.size(), std::numeric_limits<float>::quiet_NaN());
    std::vector<char> good(frames, 1);
    for (size_t f = 0; f < frames; ++f)
        for (const uint32_t j : joints)
            if (!core::isFinite(predicted[f * jointStride + j])) good[f] = 0;

    double positionSum = 0.0, angleSum = 0.0;
    size_t goodFrames = 0, angleCount = 0;
    for (size_t f = 0; f < frames; ++f) {
        if (!good[f]) {
            ++m.nonFiniteFrames;
            continue;
        }
        ++goodFrames;
        const Vec3* p = &predicted[f * jointStride];
        const Vec3* t = &truth[f * jointStride];
        for (size_t i = 0; i < joints.size(); ++i) {
            const double e = glm::length(glm::dvec3(p[joints[i]]) - glm::dvec3(t[joints[i]])) * 100.0;
            m.perFrameCm[f * joints.size() + i] = static_cast<float>(e);
            m.perJointMeanCm[i] += e;
            positionSum += e;
        }
        for (const auto& [a, b] : bones) {
            const glm::dvec3 dp = glm::dvec3(p[b]) - glm::dvec3(p[a]);
            const glm::dvec3 dt = glm::dvec3(t[b]) - glm::dvec3(t[a]);
            angleSum += std::atan2(glm::length(glm::cross(dp, dt)), glm::dot(dp, dt));
            ++angleCount;
        }
    }
    if (goodFrames > 0 && !joints.empty()) {
        for (double& v : m.perJointMeanCm) v /= static_cast<double>(goodFrames);
        m.mpjpeCm = positionSum / static_cast<double>(goodFrames * joints.size());
    }
    if (angleCount > 0) m.mpjreDeg = glm::degrees(angleSum / static_cast<double>(angleCount));

    // Jitter: |p[t+3] - 3 p[t+2] + 3 p[t+1] - p[t]| / dt^3 over every evaluated joint.
    if (frames >= 4 && frameTime > 0.0) {
        const double dt3 = frameTime * frameTime * frameTime;
        double sumP = 0.0, sumT = 0.0;
        size_t count = 0;
        for (size_t f = 0; f + 3 < frames; ++f) {
            if (!good[f] || !good[f + 1] || !good[f + 2] || !good[f + 3]) continue;
            for (const uint32_t j : joints) {
                auto third = [&](std::span<const Vec3> s) {
                    const auto at = [&](size_t k) { return glm::dvec3(s[(f + k) * jointStride + j]); };
                    return glm::length(at(3) - 3.0 * at(2) + 3.0 * at(1) - at(0)) / dt3;
                };
                sumP += third(predicted);
                sumT += third(truth);
                ++count;
            }
        }
        if (count > 0) {
            m.jitterPredicted = sumP / static_cast<double>(count);
            m.jitterGroundTruth = sumT / static_cast<double>(count);
        }
    }
    return m;
}

Evaluation evaluateWith(const PreparedClip& prepared, TrackingMode mode, const ik::DeviceOffsets& offsets,
                        const Predictor& predictor) {
    const size_t n = prepared.layout->jointCount();
    const size_t frames = prepared.frameCount;
    std::vector<Vec3> predicted(frames * n, Vec3{0.0f});
    std::vector<Vec3> truth(frames * n, Vec3{0.0f});
    std::vector<Transform> bones(n);
    FrameScratch scratch;
    core::Rig rig;
    Evaluation ev;
    ev.mode = mode;
    double seconds = 0.0;
    for (size_t f = 0; f < frames; ++f) {
        groundTruthBones(prepared, f, scratch, bones);
        for (size_t j = 0; j < n; ++j) truth[f * n + j] = bones[j].position;
        fillRig(*prepared.layout, bones, offsets, mode, static_cast<double>(f) * prepared.frameTime, rig);
        const auto start = std::chrono::steady_clock::now();
        predictor(rig, f, std::span<Vec3>(&predicted[f * n], n));
        seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    }
    ev.solveSecondsTotal = seconds;
    ev.metrics =
        computeMetrics(predicted, truth, n, frames, prepared.evaluatedJoints, prepared.bones, prepared.frameTime);
    return ev;
}

core::Result<Evaluation> evaluateSolver(const PreparedClip& prepared, TrackingMode mode,
                                        const ik::SolverSettings& settings) {
    ik::SolverSettings s = settings;
    s.calibration = ik::Calibration{};  // the layout already has the performer's proportions
    ik::FullBodySolver solver;
    const core::Status status = solver.setup(prepared.layout, s);
    if (!status) return core::Result<Evaluation>::failure(prepared.name + ": solver setup failed: " + status.message());
    core::Pose pose = core::Pose::rest(prepared.layout);
    std::vector<Transform> world(prepared.layout->jointCount());
    return evaluateWith(prepared, mode, s.offsets, [&](const core::Rig& rig, size_t, std::span<Vec3> out) {
        solver.solve(rig, rig.sampleTime, pose);
        core::computeWorldTransforms(pose, world);
        for (size_t j = 0; j < out.size(); ++j) out[j] = world[j].position;
    });
}

std::string errorPlotSvg(const PreparedClip& prepared, const Evaluation& evaluation) {
    const Metrics& m = evaluation.metrics;
    const core::PoseLayout& layout = *prepared.layout;
    struct Series {
        std::string label;
        std::vector<size_t> columns;  // indices into m.joints
    };
    std::vector<Series> series;
    for (const core::JointGroup& g : layout.groups()) {
        Series s{g.label, {}};
        for (size_t i = 0; i < m.joints.size(); ++i)
            if (layout.groupOf(m.joints[i]) == static_cast<uint32_t>(&g - layout.groups().data()))
                s.columns.push_back(i);
        if (!s.columns.empty()) series.push_back(std::move(s));
    }
    const size_t frames = m.frames;
    const size_t cols = m.joints.size();
    auto groupValue = [&](const Series& s, size_t f) {
        double sum = 0.0;
        for (const size_t c : s.columns) sum += m.perFrameCm[f * cols + c];
        return sum / static_cast<double>(s.columns.size());
    };
    const double target = mpjpeTargetCm(evaluation.mode);  // NaN: the mode has none
    double yMax = std::isfinite(target) ? target : 1.0;
    for (const Series& s : series)
        for (size_t f = 0; f < frames; ++f) {
            const double v = groupValue(s, f);
            if (std::isfinite(v)) yMax = std::max(yMax, v);
        }
    // A "nice" axis range and tick step (1, 2 or 5 times a power of ten, about 6 ticks).
    auto niceStep = [](double range) {
        const double raw = range / 6.0;
        const double mag = std::pow(10.0, std::floor(std::log10(raw)));
        const double r = raw / mag;
        return (r < 1.5 ? 1.0 : r < 3.5 ? 2.0 : r < 7.5 ? 5.0 : 10.0) * mag;
    };
    const double yStep = niceStep(yMax);
    yMax = std::ceil(yMax / yStep) * yStep;
    const double duration = std::max(1e-9, static_cast<double>(frames > 1 ? frames - 1 : 1) * prepared.frameTime);
    const double xStep = niceStep(duration);

    constexpr double W = 1000, H = 520, L = 70, R = 190, T = 50, B = 60;
    const double plotW = W - L - R, plotH = H - T - B;
    auto X = [&](double t) { return L + t / duration * plotW; };
    auto Y = [&](double v) { return T + plotH - std::min(v, yMax) / yMax * plotH; };
    static constexpr std::array<const char*, 8> palette{"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e",
                                                        "#9467bd", "#8c564b", "#e377c2", "#17becf"};
    auto esc = [](std::string_view s) {
        std::string out;
        for (const char c : s) {
            if (c == '&')
                out += "&amp;";
            else if (c == '<')
                out += "&lt;";
            else if (c == '>')
                out += "&gt;";
            else if (c == '"')
                out += "&quot;";
            else
                out += c;
        }
        return out;
    };
    std::ostringstream svg;
    svg << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << W << "\" height=\"" << H << "\" viewBox=\"0 0 " << W
        << ' ' << H << "\" font-family=\"sans-serif\" font-size=\"12\">\n";
    svg << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
    const size_t slash = prepared.name.find_last_of('/');
    const std::string title = slash == std::string::npos ? prepared.name : prepared.name.substr(slash + 1);
    svg << "<text x=\"" << L << "\" y=\"28\" font-size=\"15\">" << esc(title) << " \u2014 " << modeName(evaluation.mode)
        << ": per-joint-group position error (MPJPE " << formatFloat(m.mpjpeCm, 2) << " cm)</text>\n";
    // Grid, ticks and labels.
    for (double v = 0.0; v <= yMax + 1e-9; v += yStep) {
        svg << "<line x1=\"" << L << "\" y1=\"" << Y(v) << "\" x2=\"" << L + plotW << "\" y2=\"" << Y(v)
            << "\" stroke=\"#e0e0e0\"/>\n";
        svg << "<text x=\"" << L - 6 << "\" y=\"" << Y(v) + 4 << "\" text-anchor=\"end\">"
            << formatFloat(v, yStep < 1 ? 1 : 0) << "</text>\n";
    }
    for (double t = 0.0; t <= duration + 1e-9; t += xStep) {
        svg << "<line x1=\"" << X(t) << "\" y1=\"" << T + plotH << "\" x2=\"" << X(t) << "\" y2=\"" << T + plotH + 5
            << "\" stroke=\"black\"/>\n";
        svg << "<text x=\"" << X(t) << "\" y=\"" << T + plotH + 18 << "\" text-anchor=\"middle\">"
            << formatFloat(t, xStep < 1 ? 1 : 0) << "</text>\n";
    }
    svg << "<line x1=\"" << L << "\" y1=\"" << T << "\" x2=\"" << L << "\" y2=\"" << T + plotH
        << "\" stroke=\"black\"/>\n";
    svg << "<line x1=\"" << L << "\" y1=\"" << T + plotH << "\" x2=\"" << L + plotW << "\" y2=\"" << T + plotH
        << "\" stroke=\"black\"/>\n";
    svg << "<text x=\"" << L + plotW / 2 << "\" y=\"" << H - 15 << "\" text-anchor=\"middle\">time (s)</text>\n";
    svg << "<text x=\"18\" y=\"" << T + plotH / 2 << "\" text-anchor=\"middle\" transform=\"rotate(-90 18 "
        << T + plotH / 2 << ")\">position error (cm)</text>\n";
    // Target line.
    if (std::isfinite(target))
        svg << "<line x1=\"" << L << "\" y1=\"" << Y(target) << "\" x2=\"" << L + plotW << "\" y2=\"" << Y(target)
            << "\" stroke=\"black\" stroke-dasharray=\"6 4\"/>\n";
    // Polylines, at most ~2 points per horizontal pixel; a NaN frame breaks the line.
    const size_t stride = std::max<size_t>(1, frames / static_cast<size_t>(plotW * 2));
    for (size_t s = 0; s < series.size(); ++s) {
        std::string points;
        auto flush = [&] {
            if (!points.empty())
                svg << "<polyline fill=\"none\" stroke-width=\"1.2\" stroke=\"" << palette[s % palette.size()]
                    << "\" points=\"" << points << "\"/>\n";
            points.clear();
        };
        for (size_t f = 0; f < frames; f += stride) {
            const double v = groupValue(series[s], f);
            if (!std::isfinite(v)) {
                flush();
                continue;
            }
            points += formatFloat(X(static_cast<double>(f) * prepared.frameTime), 1) + "," + formatFloat(Y(v), 1) + " ";
        }
        flush();
    }
    // Legend.
    const double lx = L + plotW + 20;
    double ly = T + 10;
    for (size_t s = 0; s < series.size(); ++s, ly += 20) {
        svg << "<line x1=\"" << lx << "\" y1=\"" << ly << "\" x2=\"" << lx + 24 << "\" y2=\"" << ly << "\" stroke=\""
            << palette[s % palette.size()] << "\" stroke-width=\"2\"/>\n";
        svg << "<text x=\"" << lx + 30 << "\" y=\"" << ly + 4 << "\">" << esc(series[s].label) << "</text>\n";
    }
    svg << "<line x1=\"" << lx << "\" y1=\"" << ly << "\" x2=\"" << lx + 24 << "\" y2=\"" << ly
        << "\" stroke=\"black\" stroke-dasharray=\"6 4\"/>\n";
    svg << "<text x=\"" << lx + 30 << "\" y=\"" << ly + 4 << "\">target " << formatFloat(target, 0) << " cm</text>\n";
    svg << "</svg>\n";
    return svg.str();
}

}  // namespace posesynth::ik_eval
