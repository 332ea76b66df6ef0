#include "posesynth/app/recording.hpp"

#include "posesynth/app/pose_csv.hpp"

#include <array>
#include <charconv>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>

#ifndef POSESYNTH_VERSION
#define POSESYNTH_VERSION "0.0.0"
#endif

namespace posesynth::app {

namespace fs = std::filesystem;
using namespace recording;

namespace {

// Shortest text that reads back to the same bits (std::to_chars without a precision).
void put(std::string& out, float v) {
    char buf[32];
    auto r = std::to_chars(buf, buf + sizeof buf, v);
    out.append(buf, r.ptr);
}
void putD(std::string& out, double v) {
    char buf[32];
    auto r = std::to_chars(buf, buf + sizeof buf, v);
    out.append(buf, r.ptr);
}
void putI(std::string& out, long long v) {
    char buf[24];
    auto r = std::to_chars(buf, buf + sizeof buf, v);
    out.append(buf, r.ptr);
}
void putU(std::string& out, unsigned long long v) {
    char buf[24];
    auto r = std::to_chars(buf, buf + sizeof buf, v);
    out.append(buf, r.ptr);
}

void putTransform(std::string& out, const core::Transform& t) {
    const float values[7] = {t.position.x, t.position.y, t.position.z, t.rotation.w,
                             t.rotation.x, t.rotation.y, t.rotation.z};
    for (float v : values) {
        out += ',';
        put(out, v);
    }
}

std::string isoUtc(std::chrono::system_clock::time_point t) {
    const std::time_t s = std::chrono::system_clock::to_time_t(t);
    std::tm tm{};
    gmtime_r(&s, &tm);
    char buf[40];
    std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
    return buf;
}

const char* kindName(core::ParameterChange::Kind k) {
    return k == core::ParameterChange::Kind::Enable ? "enable" : "parameter";
}

}  // namespace

// ---- writing -------------------------------------------------------------------------------

core::Result<std::unique_ptr<RecordingWriter>> RecordingWriter::open(const std::string& dir,
                                                                     const RecordingSetup& setup) {
    if (!setup.experiment) return core::Status::error("recording: no experiment");
    std::error_code ec;
    if (fs::exists(fs::path(dir) / "meta.json", ec))
        return core::Status::error(dir + ": holds a recording already; choose another folder");
    fs::create_directories(dir, ec);
    if (ec) return core::Status::error(dir + ": cannot create the recording folder: " + ec.message());
    std::unique_ptr<RecordingWriter> w(new RecordingWriter());
    w->dir_ = dir;
    if (setup.experiment->recording.compression == config::RecordingSpec::Compression::Gzip)
        w->compression_ = Compression::Gzip;
    for (const std::string& u : setup.users) w->users_.push_back(csvField(u));
    const config::Experiment& e = *setup.experiment;
    const core::Graph& graph = e.graph;

    nlohmann::json& m = w->meta_;
    const auto now = std::chrono::system_clock::now();
    m["format"] = "posesynth-recording";
    m["format_version"] = kRecordingFormatVersion;
    m["posesynth_version"] = POSESYNTH_VERSION;
    m["command"] = setup.command;
    if (!setup.replayOf.empty()) m["replay_of"] = setup.replayOf;
    m["start_wall_time"] = isoUtc(now);
    m["start_unix_ns"] = std::chrono::duration_cast<std::chrono::nanoseconds>(now.time_since_epoch()).count();
    m["experiment"] = {{"name", e.name},
                       {"file", fs::path(e.file).filename().string()},
                       {"path", fs::absolute(e.file, ec).lexically_normal().string()},
                       {"text", setup.experimentText}};
    m["rate_hz"] = e.rateHz;
    nlohmann::json poses = nlohmann::json::array();
    for (size_t p = 0; p < graph.poseCount(); ++p) {
        const core::Pose& pose = graph.pose(p);
        nlohmann::json joints = nlohmann::json::array();
        for (size_t j = 0; j < pose.jointCount(); ++j) joints.push_back(pose.layout->jointName(j));
        poses.push_back({{"name", graph.poseName(p)}, {"layout", pose.layout->name()}, {"joints", joints}});
    }
    m["poses"] = poses;
    nlohmann::json users = nlohmann::json::array();
    for (const std::string& u : setup.users) {
        std::string source = "unknown";
        for (const config::UserSpec& spec : e.users)
            if (spec.name == u) source = std::string(spec.kindName());
        users.push_back({{"name", u}, {"source", source}});
    }
    m["users"] = users;
    nlohmann::json binds = nlohmann::json::array();
    for (size_t b = 1; b < core::kBindPointCount; ++b) {
        const std::string_view name = core::bindName(static_cast<core::BindPoint>(b));
        binds.push_back({{"name", name}, {"columns", columnName(name)}});
    }
    m["binds"] = binds;
    m["hand_joints"] = kHandJointNames;
    const Compression c = w->compression_;
    m["compression"] = compressionName(c);
    m["files"] = {
        {dataFileName("frames.csv", c), "frame,time_s,display_time_ns: the clock each frame was evaluated at"},
        {dataFileName("rigs.csv", c), "one row per rig sample per user and frame"},
        {dataFileName("hands.csv", c), "articulated hand joints of the samples that had them"},
        {dataFileName("params.csv", c), "applied parameter changes, enable changes and trial events, by frame"},
        {dataFileName("poses.csv", c), "every Pose of every frame (the columns of posesynth evaluate)"}};
    m["complete"] = false;
    m["frames"] = 0;
    w->writeMeta(false);
    if (w->failed()) return core::Status::error(w->error_);

    if (!w->openFile(w->rigs_, "rigs.csv", rigHeader()) || !w->openFile(w->hands_, "hands.csv", handHeader()) ||
        !w->openFile(w->params_, "params.csv", kParamsHeader) ||
        !w->openFile(w->frames_csv_, "frames.csv", kFramesHeader))
        return core::Status::error(w->error_);
    w->rigs_.buffer.reserve(4u << 20);
    w->hands_.buffer.reserve(4u << 20);
    w->params_.buffer.reserve(256u << 10);
    w->frames_csv_.buffer.reserve(256u << 10);
    std::vector<size_t> all(graph.poseCount());
    for (size_t i = 0; i < all.size(); ++i) all[i] = i;
    w->poses_ = std::make_unique<PoseCsvWriter>((fs::path(dir) / dataFileName("poses.csv", c)).string(), graph,
                                                std::move(all), c);
    if (!w->poses_->ok()) return core::Status::error(w->poses_->error());
    w->lastFlush_ = std::chrono::steady_clock::now();
    return w;
}

RecordingWriter::~RecordingWriter() {
    (void)close();
}

bool RecordingWriter::openFile(File& file, const std::string& csvName, const std::string& header) {
    // Plain files are unbuffered: our own buffer holds whole frames.
    if (!file.out.open((fs::path(dir_) / dataFileName(csvName, compression_)).string(), compression_)) {
        error_ = file.out.error();
        return false;
    }
    file.buffer = header;
    flush(file);
    return error_.empty();
}

void RecordingWriter::write(File& file) {
    if (!file.out.isOpen() || file.buffer.empty()) return;
    if (error_.empty() && !file.out.write(file.buffer)) error_ = file.out.error();
    file.buffer.clear();
}

void RecordingWriter::flush(File& file) {
    write(file);
    if (file.out.isOpen() && error_.empty() && !file.out.flush()) error_ = file.out.error();
}

void RecordingWriter::flushAll() {
    // frames.csv last: a frame listed there has every row of it in the other files, poses.csv included.
    flush(rigs_);
    flush(hands_);
    flush(params_);
    if (poses_ && !poses_->flush() && error_.empty()) error_ = poses_->error();
    flush(frames_csv_);
    lastFlush_ = std::chrono::steady_clock::now();
}

void RecordingWriter::writeMeta(bool complete) {
    meta_["complete"] = complete;
    meta_["frames"] = frames_;
    if (complete) meta_["end_wall_time"] = isoUtc(std::chrono::system_clock::now());
    // Written aside and renamed, so a crash leaves the old meta.json or the new one, never half.
    const fs::path final = fs::path(dir_) / "meta.json";
    const fs::path temp = fs::path(dir_) / "meta.json.tmp";
    {
        std::ofstream out(temp);
        out << meta_.dump(2) << '\n';
        if (!out) {
            error_ = temp.string() + ": write failed";
            return;
        }
    }
    std::error_code ec;
    fs::rename(temp, final, ec);
    if (ec) error_ = final.string() + ": " + ec.message();
}

void RecordingWriter::rig(uint64_t frame, size_t user, const core::RigSample& s) {
    if (closed_ || user >= users_.size()) return;
    std::string& o = rigs_.buffer;
    putU(o, frame);
    o += ',';
    o += users_[user];
    o += ',';
    putD(o, s.rig.sampleTime);
    o += ',';
    putI(o, s.hostTimeNs);
    o += ',';
    putI(o, s.displayTimeNs);
    o += s.calibrate ? ",1" : ",0";
    for (size_t b = 1; b < core::kBindPointCount; ++b) {
        const core::TrackedPose& p = s.rig.points[b];
        putTransform(o, p.pose);
        o += p.positionValid ? ",1" : ",0";
        o += p.orientationValid ? ",1" : ",0";
        o += p.tracked ? ",1" : ",0";
    }
    for (const core::ControllerInput& c : s.rig.controllers) {
        for (float v : {c.trigger, c.grip, c.thumbstickX, c.thumbstickY}) {
            o += ',';
            put(o, v);
        }
        o += c.primaryButton ? ",1" : ",0";
        o += c.secondaryButton ? ",1" : ",0";
    }
    o += '\n';
    for (size_t h = 0; h < 2; ++h) {
        const core::HandJoints& hand = s.rig.hands[h];
        if (!hand.valid) continue;
        std::string& x = hands_.buffer;
        putU(x, frame);
        x += ',';
        x += users_[user];
        x += h == 0 ? ",left,1" : ",right,1";
        for (const core::Transform& t : hand.joints) putTransform(x, t);
        x += '\n';
    }
}

void RecordingWriter::changeRow(uint64_t frame, std::string_view origin, const core::ParameterChange& c) {
    std::string& o = params_.buffer;
    putU(o, frame);
    o += ',';
    o += csvField(origin);
    o += ',';
    o += kindName(c.kind);
    o += ',';
    o += csvField(c.converter);
    o += ',';
    o += csvField(c.name);
    o += ',';
    putD(o, c.value);
    o += ",\n";
}

void RecordingWriter::change(const core::AppliedChange& c) {
    if (!closed_) changeRow(c.frame, c.origin, c.change);
}

void RecordingWriter::snapshot(uint64_t frame, const core::ParameterChange& change) {
    if (!closed_) changeRow(frame, "snapshot", change);
}

void RecordingWriter::event(uint64_t frame, std::string_view origin, std::string_view label,
                            std::string_view payloadJson) {
    if (closed_) return;
    std::string& o = params_.buffer;
    putU(o, frame);
    o += ',';
    o += csvField(origin);
    o += ",event,,";
    o += csvField(label);
    o += ",,";
    o += csvField(payloadJson);
    o += '\n';
}

void RecordingWriter::endFrame(const core::EvalContext& context, int64_t displayTimeNs) {
    if (closed_) return;
    std::string& o = frames_csv_.buffer;
    putU(o, context.frame);
    o += ',';
    putD(o, context.timeSeconds);
    o += ',';
    putI(o, displayTimeNs);
    o += '\n';
    poses_->write(context);
    ++frames_;
    if (compression_ == Compression::Gzip) {  // deflate a frame at a time; frames.csv waits for flushAll
        write(rigs_);
        write(hands_);
        write(params_);
    }
    auto half = [](const File& f) { return f.buffer.size() * 2 > f.buffer.capacity(); };
    if (half(rigs_) || half(hands_) || half(params_) || half(frames_csv_) ||
        std::chrono::steady_clock::now() - lastFlush_ >= std::chrono::milliseconds(500))
        flushAll();
}

core::Status RecordingWriter::close() {
    if (closed_) return error_.empty() ? core::Status::ok() : core::Status::error(error_);
    flushAll();
    for (File* f : {&rigs_, &hands_, &params_, &frames_csv_})
        if (!f->out.close() && error_.empty()) error_ = f->out.error();
    if (poses_ && !poses_->close() && error_.empty()) error_ = poses_->error();
    closed_ = true;
    const std::string before = error_;
    writeMeta(true);
    if (!before.empty()) error_ = before;
    return error_.empty() ? core::Status::ok() : core::Status::error(error_);
}

}  // namespace posesynth::app
