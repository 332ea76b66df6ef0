#pragma once
// Experiment files (TOML, docs/experiment-format.md) -> plain structs -> a converter graph.
// Every problem is reported with file:line:column and, where it helps, a hint.

#include "posesynth/config/study.hpp"
#include "posesynth/core/graph.hpp"
#include "posesynth/tomlread/reader.hpp"

#include <array>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

namespace posesynth::config {

// Diagnostics and the opaque TOML view are shared with the other TOML readers (tomlread).
using tomlread::Diagnostic;
using tomlread::Diagnostics;
using tomlread::Node;
using tomlread::SourceLocation;

// What a converter factory gets: the converter's table with typed getters that report errors at
// the field's location, and a record of which fields were read so that unknown (misspelt) fields
// can be reported.
class ConverterSpec {
public:
    ConverterSpec(Node table, std::string name, std::string type, Diagnostics& diagnostics,
                  const std::map<std::string, core::LayoutPtr>& poseLayouts);

    const std::string& name() const { return name_; }
    const std::string& type() const { return type_; }
    const std::vector<std::string>& inputs() const { return inputs_; }
    const std::string& output() const { return output_; }
    Node table() const { return table_; }
    Diagnostics& diagnostics() { return diagnostics_; }
    // The layout of a declared Pose (nullptr if unknown), for factories that check names early.
    core::LayoutPtr layoutOf(const std::string& pose) const;

    bool has(std::string_view key) const;
    // Each getter marks the field as known; a wrong type or range is an error at the field.
    double number(std::string_view key, double fallback, double min = -1e30, double max = 1e30);
    int64_t integer(std::string_view key, int64_t fallback, int64_t min, int64_t max);
    bool boolean(std::string_view key, bool fallback);
    std::string string(std::string_view key, const std::string& fallback);
    // One of the given choices; anything else is an error listing them.
    std::string choice(std::string_view key, const std::string& fallback, const std::vector<std::string>& choices);
    std::vector<std::string> strings(std::string_view key);
    core::Vec3 vec3(std::string_view key, core::Vec3 fallback);
    // [x, y, z] Euler degrees (fixed X, then Y, then Z) or [w, x, y, z] quaternion.
    core::Quat rotation(std::string_view key, core::Quat fallback);
    // Marks a field as known without reading it (the factory reads it through table()).
    Node field(std::string_view key);
    void error(std::string_view key, std::string message, std::string hint = {});

    // Called by the loader after the factory: every field nobody read is reported.
    void reportUnknownFields();

    // Parse helpers shared with the loader, usable on any Node. Coordinates and Euler angles must
    // lie within +-1e6 (metres, degrees); quaternions are normalised (any finite non-zero value).
    static std::optional<core::Vec3> toVec3(const Node& node);
    static std::optional<core::Quat> toRotation(const Node& node);
    // The same, saying what is wrong in `problem` when it returns nullopt.
    static std::optional<core::Quat> toRotation(const Node& node, std::string& problem);

private:
    SourceLocation where(std::string_view key) const;

    Node table_;
    std::string name_;
    std::string type_;
    std::vector<std::string> inputs_;
    std::string output_;
    Diagnostics& diagnostics_;
    const std::map<std::string, core::LayoutPtr>& poseLayouts_;
    std::set<std::string, std::less<>> known_;
};

using ConverterFactory = std::function<std::unique_ptr<core::Converter>(ConverterSpec&)>;

// Converter types by the name used in experiment files. The built-in types are registered on
// first use; add your own before loading (docs/converters.md, "Writing a converter").
class ConverterRegistry {
public:
    struct Entry {
        std::string type;
        std::string summary;
        size_t minInputs = 1;
        size_t maxInputs = 1;
        ConverterFactory factory;
        std::string origin = {};  // empty: built in or registered by the program; else the plugin file
    };
    // The registry experiment files are loaded with: the built-in types, then whatever was added.
    static ConverterRegistry& global();
    // The built-in types only (what `posesynth converters` calls built-in; tests iterate it).
    static const ConverterRegistry& builtin();
    // A built-in type that lives in another module (runtime/ik's "ik", ik/converter/): the module
    // calls this from a static initialiser; global() and builtin() run every registration, also
    // one that comes after they were made. Returns true (for `const bool registered = ...`).
    static bool addBuiltin(void (*registration)(ConverterRegistry&));
    // False if the type name is empty or already taken, or the factory is empty.
    bool add(Entry entry);
    // Registers a converter class derived from core::ConverterType<T>: the type name and input
    // count come from T::kTypeName and T::kInputCount, so they are written once, in the class.
    template <class T>
    bool add(std::string summary, ConverterFactory factory) {
        return add(Entry{std::string(T::kTypeName), std::move(summary), T::kInputCount.min, T::kInputCount.max,
                         std::move(factory)});
    }
    const Entry* find(std::string_view type) const;
    std::vector<const Entry*> entries() const;

private:
    std::vector<Entry> entries_;
};

// [[avatars]]: which Pose drives which body in the scene (docs/experiment-format.md#avatars).
struct AvatarSpec {
    std::string pose;                // the Pose that drives it
    std::string model = "mannequin"; // "mannequin" (generated for the Pose's layout) or a model file
    std::string modelPath;           // the model file resolved against the experiment file's folder
    std::array<float, 4> tint{1.0f, 1.0f, 1.0f, 1.0f};  // multiplies the avatar's colours
    bool visible = true;
    // The body the headset user sees from inside: in the eye views its head (the joint "Head"
    // and everything below it) is not drawn, so it does not fill the view; the spectator view
    // and captures show it whole.
    bool firstPerson = false;
    // Where the avatar is drawn (`views = ["eyes", "mirror", "spectator"]`, any subset; default
    // all): directly in the headset's eye views, in the scene mirror's reflection (as seen from any
    // view), directly in the spectator camera (captures, window). E.g. a ghost for the experimenter
    // only: views = ["spectator"].
    struct Views {
        bool eyes = true;
        bool mirror = true;
        bool spectator = true;
    } views;
    std::map<std::string, std::string> boneMap;  // layout joint -> model node name overrides
    // How a model file is fitted to the scene, applied on load in this order (model files only;
    // docs/experiment-format.md#avatars): `scale` (uniform, > 0: 0.01 for a model authored in
    // centimetres), the `facing` turn ("auto": VRM 0.x models face -Z and are turned, others
    // face +Z; "+z": as authored; "-z": turned 180 degrees about +Y), then `rotation` and
    // `position` (metres) in the avatar's own frame: the Pose's anchor carries the result.
    enum class Facing { Auto = 0, PlusZ = 1, MinusZ = 2 };
    float scale = 1.0f;
    Facing facing = Facing::Auto;
    core::Quat rotation{core::kIdentityQuat};
    core::Vec3 position{0.0f};
    SourceLocation where;
    SourceLocation modelWhere;                        // where `model` is written
    std::map<std::string, SourceLocation> boneMapWhere;  // where each bone_map entry is written
};

// [users.NAME]: where a user's rig (read by ik converters with user = NAME) comes from.
struct UserSpec {
    // headset: this machine's OpenXR runtime; clip: a recording replayed as the user's devices;
    // remote: a headset client of `posesynth serve`; none: untracked (stays at rest); registered:
    // a kind the app registered (config::RigSourceKinds, rig_source_kinds.hpp), named by `kind`.
    enum class Source { Headset = 1, Clip = 2, None = 3, Remote = 4, Registered = 5 };
    // What a remote user's avatar does while its client is away (dropped, not yet joined).
    enum class OnLeave { Freeze = 1, Hide = 2, Rest = 3 };
    std::string name;
    Source source = Source::Headset;
    std::string kind;  // Registered: the kind's name as the file writes it
    // Registered: the kind's own keys of the user's table (RigSourceKind::keys), as text (numbers
    // in their shortest form, true/false).
    std::map<std::string, std::string> sourceOptions;
    std::map<std::string, SourceLocation> sourceOptionsWhere;  // where each of them is written
    // The source's name as experiment files write it ("headset", ..., or the registered kind).
    std::string_view kindName() const;
    OnLeave onLeave = OnLeave::Freeze;
    std::string clip;       // BVH file (source = "clip"), resolved against the experiment file
    int points = 3;         // devices taken from a clip: 3 (HMD, hands), 4 (+ waist), 5 (+ feet), 6 (+ waist, feet), 7 (+ chest)
    bool loop = true;
    double startSeconds = 0.0;
    core::Vec3 offset{0.0f};  // shifts the clip's performer, metres
    float yawDegrees = 0.0f;  // turns the clip's performer about +Y (about the world origin, before the offset)
    // Placement of a clip user's start (docs/experiment-format.md#placing-users): the start is the
    // floor point below the performer's hips and the hips' heading at start_s. `position` puts that
    // point there, `heading` (degrees about +Y: 0 faces +Z, 90 faces +X) turns the clip about it;
    // `alignTo` (another clip user) puts the start onto that user's placed start. Set by the
    // loader from the file; the app resolves alignTo into position and heading before use. On a
    // headset or remote user they place the user's whole floor space instead (devices and eye
    // views: app/user_placement.hpp); heading is then where the space's forward (-Z) points.
    std::optional<core::Vec3> position;
    std::optional<float> headingDegrees;
    std::string alignTo;
    SourceLocation alignToWhere;
    // Frames dropped from the clip's start (`skip_frames`): -1 = auto (a rest-pose first frame,
    // avatars::PrepareOptions::skipFrames), 0 = none, N = the first N frames.
    int skipFrames = -1;
    // Headset user in headless runs: what moves the simulated devices (a BVH clip or a scripted
    // motion .toml, xr/sim/README.md). Empty: the simulated user stands still.
    std::string headlessMotion;
    SourceLocation where;
    SourceLocation clipWhere;            // where `clip` is written
    SourceLocation headlessMotionWhere;  // where `headless_motion` is written
};

// "headset", "clip", "none", "remote" (as experiment files write them).
const char* sourceName(UserSpec::Source source);
const char* onLeaveName(UserSpec::OnLeave mode);

struct MirrorSpec {
    bool enabled = false;
    core::Vec3 center{0.0f, 1.2f, 1.5f};
    core::Vec3 normal{0.0f, 0.0f, -1.0f};  // the side the mirror shows
    float width = 2.0f;
    float height = 2.4f;
    // A user name (`follow = "A"`): `center` is then an offset (world axes) from that user's
    // anchor, the floor point below their head, as for spectator_follow; the normal stays as
    // given. Empty: the mirror is fixed in the world.
    std::string follow;
    SourceLocation followWhere;
};

// [scene]: what is drawn besides the avatars, and the spectator camera of captures and windows.
struct SceneSpec {
    bool floorGrid = true;
    MirrorSpec mirror;
    core::Vec3 spectatorPosition{0.0f, 1.5f, 3.2f};
    core::Vec3 spectatorTarget{0.0f, 1.0f, 0.0f};
    float spectatorFovDegrees = 60.0f;
    // A user name (`spectator_follow = "A"`): the spectator camera keeps spectatorPosition and
    // spectatorTarget as offsets (world axes) from that user's anchor, the floor point below the
    // user's head (docs/experiment-format.md#scene). Empty: a fixed camera.
    std::string spectatorFollow;
    SourceLocation spectatorFollowWhere;
    std::array<float, 3> background{0.55f, 0.6f, 0.65f};
};

// [xr]: OpenXR settings. Everything has a default; the command line overrides `runtime`.
struct XrSpec {
    std::string runtime;  // a runtime name (`posesynth runtimes`) or manifest path; "" = the active one
    // The gesture that triggers the ik converters' calibrate action (a T-pose measurement):
    // "both_primary" (A/X on both controllers), "menu", "both_triggers" or "none".
    std::string calibrateButton = "both_primary";
    bool handTracking = true;
    bool trackers = true;
    // The floor-level space binds and views are located in: "auto" (LOCAL_FLOOR, else STAGE, else
    // LOCAL with a floor estimate), "local_floor", "stage" (the room's frame, e.g. to share it with
    // recorded users) or "local".
    std::string floorSpace = "auto";
    // Vive-tracker role -> bind point ("waist" -> "Waist" by default), or "none" to leave a role
    // unbound. Role names are checked when the run starts (xr::trackerRoleFromName).
    std::map<std::string, std::string> trackerBinds;
    SourceLocation trackerBindsWhere;
    std::map<std::string, SourceLocation> trackerBindWhere;  // where each role is written
};

// [session]: a multi-user session served by `posesynth serve` (docs/network.md).
struct SessionSpec {
    uint16_t port = 7420;        // UDP
    int maxClients = 8;          // headset clients at once (at most the number of remote users counts)
    bool lockstep = false;       // the server evaluates tick t only when every client's rig for t is there
    std::string keyFile;         // resolved against the experiment file's folder; --key-file overrides
    double timeoutSeconds = 2.0; // a silent client is dropped (its user freed) after this
    // What a client shows of the shared bodies: Local evaluates the graph on the client with its
    // own newest rig and the others' relayed rigs; Server shows exactly the server's Poses.
    enum class SelfView { Local = 1, Server = 2 };
    SelfView selfView = SelfView::Local;
    SourceLocation where;
};

// [control]: the control API for trial scripts (docs/control-api.md). Off unless a port is given.
struct ControlSpec {
    int port = 0;           // 1..65535 on 127.0.0.1; 0 = off
    std::string tokenFile;  // resolved against the experiment file's folder; required when the port is set
    SourceLocation where;   // the [control] table
};

// [recording]: how this experiment's session recordings are written (docs/recording.md), whether
// started with --record DIR or from the control API.
struct RecordingSpec {
    enum class Compression { None = 1, Gzip = 2 };
    Compression compression = Compression::None;  // gzip: every CSV file as .csv.gz (zlib)
    SourceLocation where;                         // the [recording] table
};

struct Experiment {
    std::string file;
    int version = 0;
    std::string name;
    std::string description;
    double rateHz = 90.0;  // the clock of offline evaluation (`posesynth evaluate`)
    std::map<std::string, core::LayoutPtr> customLayouts;
    core::Graph graph;
    std::vector<AvatarSpec> avatars;  // empty: one mannequin per Pose that no converter reads
    std::vector<UserSpec> users;      // one per rig of the graph, in rig order (defaults filled in)
    SceneSpec scene;
    XrSpec xr;
    SessionSpec session;
    std::vector<std::string> plugins = {};  // [plugins] paths, resolved against the file's folder, loaded
    ControlSpec control = {};
    RecordingSpec recording = {};
    StudySpec study = {};  // [study]: present = false when the file has none
};

struct LoadResult {
    std::optional<Experiment> experiment;  // present when there is no error
    std::vector<Diagnostic> diagnostics;   // errors and warnings, in file order
    bool ok() const { return experiment.has_value(); }
};

LoadResult loadExperimentFile(const std::string& path);
// `sourceName` is what diagnostics call the file.
LoadResult loadExperimentString(std::string_view text, const std::string& sourceName);

}  // namespace posesynth::config
