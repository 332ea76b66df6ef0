#pragma once
// The session recording format (docs/recording.md): its columns and its reader. Below the app so
// that whatever replays a recording (posesynth replay, the simulated OpenXR runtime's recorded
// motion) reads it with the same code; the writer (runtime/app recording.hpp) uses the same columns.
#include "posesynth/core/result.hpp"
#include "posesynth/core/rig.hpp"
#include "posesynth/core/rig_source.hpp"

#include <nlohmann/json.hpp>

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace posesynth::recording {

// The version this build writes; readers refuse newer ones (their columns may mean other things).
inline constexpr int kRecordingFormatVersion = 1;

inline constexpr size_t kRigColumnsPerBind = 10;  // px py pz qw qx qy qz position_valid orientation_valid tracked
inline constexpr size_t kRigLeadColumns = 6;      // frame user sample_time_s host_time_ns display_time_ns calibrate
inline constexpr size_t kControllerColumns = 6;   // trigger grip thumbstick_x thumbstick_y primary secondary
inline constexpr size_t kHandLeadColumns = 4;     // frame user hand valid
inline constexpr const char* kControllerFields[kControllerColumns] = {"trigger",      "grip",    "thumbstick_x",
                                                                      "thumbstick_y", "primary", "secondary"};
// XR_EXT_hand_tracking's joints in its order, as column prefixes ("palm", "wrist", ... "little_tip").
extern const char* const kHandJointNames[core::kHandJointCount];
inline constexpr const char* kFramesHeader = "frame,time_s,display_time_ns\n";
inline constexpr const char* kParamsHeader = "frame,origin,kind,converter,name,value,payload\n";

// "Left Hand" -> "left_hand": column prefixes a data frame can use as identifiers.
std::string columnName(std::string_view bind);
std::string rigHeader();   // with its line end
std::string handHeader();  // with its line end

struct RecordedFrame {
    uint64_t frame = 0;
    double timeSeconds = 0.0;
    int64_t displayTimeNs = 0;
};

struct RecordedRig {
    uint64_t frame = 0;
    size_t user = 0;  // index into Recording::users
    core::RigSample sample;
};

struct RecordedChange {
    enum class Kind { Parameter, Enable, Event };
    uint64_t frame = 0;
    std::string origin;  // "api", "panel", "gesture", "snapshot", "replay", ...
    Kind kind = Kind::Parameter;
    std::string converter;
    std::string name;  // parameter name, or the event's label
    double value = 0.0;
    std::string payload;  // events: JSON text
};

struct Recording {
    std::string dir;
    nlohmann::json meta;
    int formatVersion = 0;
    std::string experimentFile;  // the path the experiment was loaded from
    std::string experimentText;
    std::vector<std::string> users;
    std::vector<RecordedFrame> frames;    // only frames every file holds whole
    std::vector<RecordedRig> rigs;        // in file order (by frame)
    std::vector<RecordedChange> changes;  // in file order (by frame)
    bool complete = false;                // meta.json says the writer closed it
    // Where reading stopped early, "file:line: what"; empty when every file was whole.
    std::vector<std::string> damage;
};

// Reads a recording folder. Missing or unreadable meta.json/frames.csv/rigs.csv/params.csv, or a
// newer format version, is an error; a torn last row or a corrupt row ends that file there (noted
// in `damage`) and `frames` keeps only the frames before the damage.
core::Result<Recording> readRecording(const std::string& dir);

// A recording named as a motion source: "DIR" or "DIR#USER" (headless_motion, POSESYNTH_SIM_MOTION).
struct RecordingRef {
    std::string dir;
    std::string user;  // empty: the only user, else the headset user
};
// True when `text` names a recording: DIR is a folder, or it ends in "#USER" (a motion file is
// never a folder). parseRecordingRef splits it.
bool namesRecording(const std::string& text);
RecordingRef parseRecordingRef(const std::string& text);
// The index of `wanted` in rec.users; empty `wanted`: the only user, else the one recorded from the
// headset. Errors name meta.json and list the users.
core::Result<size_t> chooseUser(const Recording& rec, const std::string& wanted);

// Splits one CSV row (RFC 4180: quoted fields, "" inside quotes). False on an unterminated quote.
bool splitCsvRow(std::string_view line, std::vector<std::string>& fields);

}  // namespace posesynth::recording
