#pragma once
// The messages of the multi-user protocol as plain structs, and their wire encoding
// (docs/network.md, "Wire format"). Pure and deterministic: no sockets, no crypto, no clocks.
//
// Every packet starts with a 5-byte header: the magic bytes 'P' 'S', the protocol version
// (u16, little-endian) and the message type (u8). The body follows, bit-packed (bitstream.hpp),
// padded with zero bits to a whole byte. decode() checks everything: the header, every length
// and range, printable UTF-8 in strings, zero padding and no trailing bytes; a failure is a
// Status whose message names the message and what is wrong ("rig message: thumbstick code 255 > 254",
// "hello message: truncated at byte 12 (client nonce)", "unknown message type 0x3f",
// "protocol version 4, this build speaks 3"). Decoders never throw and never read out of bounds.
//
// Versions: the header and the Hello and Refuse messages keep their layout in every protocol
// version, so a server can read any client's Hello and answer with a Refuse the client can read
// (VersionMismatch, with the server's version). Every other message decodes only at
// kProtocolVersion.

#include "posesynth/core/parameters.hpp"
#include "posesynth/core/result.hpp"
#include "posesynth/core/rig.hpp"

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace posesynth::net {

inline constexpr uint16_t kProtocolVersion = 3;  // 3: mixed Poses in the PoseFrame (docs/network.md, "Pose frames")
inline constexpr std::array<uint8_t, 2> kMagic{'P', 'S'};
inline constexpr size_t kHeaderBytes = 5;

// Limits every decoder enforces (and every encoder refuses to exceed).
inline constexpr size_t kMaxNameBytes = 64;   // user, converter and parameter names
inline constexpr size_t kMaxTextBytes = 256;  // free texts (a refusal's reason)
inline constexpr size_t kMaxSceneChunkBytes = 64 * 1024;
inline constexpr uint32_t kMaxSceneBundleBytes = 1u << 30;  // 1 GiB: what a client may be asked to buffer
inline constexpr size_t kMaxParamChanges = 256;             // per Params message
inline constexpr uint8_t kMaxUsers = 64;                    // user indices 0 .. kMaxUsers - 1
inline constexpr double kMaxTickRateHz = 1000.0;

inline constexpr size_t kNonceBytes = 32;
inline constexpr size_t kMacBytes = 32;
using Nonce = std::array<uint8_t, kNonceBytes>;
using Mac = std::array<uint8_t, kMacBytes>;

enum class MessageType : uint8_t {
    Hello = 0x01,        // C->S
    Challenge = 0x02,    // S->C
    Auth = 0x03,         // C->S
    Welcome = 0x04,      // S->C
    Refuse = 0x05,       // S->C
    SceneChunk = 0x06,   // S->C, reliable
    Rig = 0x07,          // C->S, unreliable
    PoseFrame = 0x08,    // S->C, unreliable (pose_codec.hpp)
    Params = 0x09,       // S->C, reliable
    UserEvent = 0x0a,    // S->C, reliable
    Ping = 0x0b,         // C->S
    Pong = 0x0c,         // S->C
    Leave = 0x0d,        // C->S
    Resume = 0x0e,       // C->S, between Challenge and Auth
    SessionInfo = 0x0f,  // S->C, right after Welcome
    RigRelay = 0x10,     // S->C, unreliable, every tick but in lockstep (self view)
    RigShort = 0x11,     // C->S, unreliable: a RigMessage in the short form (RigMessage::shortForm)
};
std::string_view messageTypeName(MessageType type);  // "hello", "rig", ...

struct Header {
    uint16_t version = kProtocolVersion;
    MessageType type = MessageType::Hello;
};
// Checks the magic bytes and that the type is known; any version is accepted (see above).
core::Result<Header> peekHeader(std::span<const uint8_t> packet);

// What an encode() did. On failure (a string too long or not printable UTF-8, a list too long,
// a value out of range) nothing is appended.
struct Encoded {
    core::Status status;
    size_t bytes = 0;      // appended to the output
    uint32_t clamped = 0;  // values clamped to their wire range or replaced because not finite
    explicit operator bool() const { return status.isOk(); }
};

struct Hello {
    uint16_t protocolVersion = kProtocolVersion;  // sent as the header's version
    std::string userName;                         // the user asked for; empty = any free one
    Nonce clientNonce{};
};

struct Challenge {
    Nonce serverNonce{};
};

struct Auth {
    Mac mac{};
};

inline constexpr size_t kTokenBytes = 16;
inline constexpr size_t kHashBytes = 32;
using SessionToken = std::array<uint8_t, kTokenBytes>;
using ContentHash = std::array<uint8_t, kHashBytes>;

// What a client says about itself before it authenticates (optional; sent after the Challenge,
// before the Auth, on the reliable channel). `token`: the session token an earlier Welcome of this
// server gave it, so the server retires the client's stale connection at once. `sceneHash`: the
// scene bundle it already holds (contentHash of its bytes), so the server does not send it again.
// `needsMotion`: it replays its user's headless_motion (a simulated headset); a real headset's
// client does not receive the clip. `heldFiles`: the scene files (model and motion files, by
// contentHash) in its cache, at most kMaxHeldFiles, none twice: the server leaves their bytes out.
inline constexpr size_t kMaxHeldFiles = 64;
inline constexpr size_t kMaxSceneFiles = 64;  // files one scene may carry apart from its bundle
struct Resume {
    std::optional<SessionToken> token;
    std::optional<ContentHash> sceneHash;
    bool needsMotion = false;
    std::vector<ContentHash> heldFiles;
};

// A scene file the server sends after the bundle (SessionInfo::sentFiles).
struct SceneFileRef {
    ContentHash hash{};
    uint32_t bytes = 0;
};

// Sent right after the Welcome. `token`: what the client presents when it comes back. `tick`: the
// server's next tick (a lockstep client starts its ticks there). `sceneFollows`: the scene bundle's
// chunks follow (else the client's copy, named by its Resume's sceneHash, is the scene).
// `replacedStale`: the client's token retired a connection of its own that the server still held.
// `sentFiles` (only when sceneFollows; at most kMaxSceneFiles, none twice): the scene files whose
// bytes follow the bundle's in the scene chunks, in this order; Welcome::sceneBundleBytes counts
// the bundle and them. The bundle's other files are those of the Resume's heldFiles.
struct SessionInfo {
    SessionToken token{};
    uint32_t tick = 0;
    bool sceneFollows = true;
    bool replacedStale = false;
    std::vector<SceneFileRef> sentFiles;
};

struct Welcome {
    uint8_t userIndex = 0;     // < kMaxUsers
    std::string userName;      // not empty
    double tickRateHz = 90.0;  // finite, in (0, kMaxTickRateHz]
    bool lockstep = false;
    Mac serverMac{};                // the server's proof of the key, over the client nonce
    uint32_t sceneBundleBytes = 0;  // <= kMaxSceneBundleBytes
};

enum class RefuseReason : uint8_t { VersionMismatch, BadKey, ServerFull, UnknownUser, UserTaken, Malformed, Other };
std::string_view refuseReasonName(RefuseReason reason);

struct Refuse {
    RefuseReason reason = RefuseReason::Other;
    std::string text;                           // <= kMaxTextBytes
    uint16_t serverVersion = kProtocolVersion;  // sent as the header's version
};

struct SceneChunk {
    uint32_t offset = 0;        // of data in the bundle
    uint32_t total = 0;         // the bundle's size, <= kMaxSceneBundleBytes
    std::vector<uint8_t> data;  // <= kMaxSceneChunkBytes, offset + size <= total, empty only if total is 0
};

// One client's tracked rig for one frame (the core::Rig plus stream bookkeeping).
// Encoding: a bind point is sent when any of its flags is set; its position only when
// positionValid and its rotation only when orientationValid (otherwise they decode as zero /
// identity). Points other than the head go relative to the head when it is sent and they are
// within 2 m of it. A controller is sent when any of its inputs is not zero: trigger and grip in
// 8 bits ([0, 1]), thumbsticks in 8 bits each ([-1, 1], zero exact), the two buttons as bits.
// A hand is sent when valid: 26 joints, the palm's position absolute, the others relative to it.
// core::Rig::sampleTime is not sent (it decodes as 0): the times below carry it.
struct RigMessage {
    uint32_t sequence = 0;
    std::optional<uint32_t> lockstepTick;  // the server tick this rig is for, in lockstep mode
    int64_t sampleHostNs = 0;              // client host clock when the rig was sampled
    int64_t displayHostNs = 0;             // the device's (predicted) display time of the rig, host clock
    std::optional<uint32_t> poseAck;       // the newest PoseFrame tick the client decoded
    bool calibrate = false;                // the calibrate gesture
    core::Rig rig;
    // The short form (what a streaming Client sends; docs/network.md, "The Rig message"): the
    // sequence and the ack as their low 16 bits, the sample time in microseconds as its low 32
    // bits (whole, in ns, when timeFull), the display time as a delta in microseconds, rig points
    // near the head within +-1 m. What decode() yields for it is partial until completeShortRig().
    bool shortForm = false;
    bool timeFull = true;  // short form: the sample time goes whole
    // Hand joints as the 20 finger-chain positions the IK aims fingers along (ik::FullBodySolver),
    // no rotations; the wrist and metacarpal joints decode at the palm, rotations as identity.
    bool compactHands = false;
};

// Extends a decoded short-form rig against the receiver's references: the newest sequence it
// took (none: the low bits are the sequence), the newest tick it sent (for the ack) and a recent
// full time of the sender's clock in ns (a full-time rig or a Ping's send time). Returns false
// (and leaves msg as it was) when the rig's time is partial and there is no time reference.
bool completeShortRig(RigMessage& msg, std::optional<uint32_t> lastSequence, std::optional<uint32_t> newestTick,
                      std::optional<int64_t> senderTimeNs);

// A batch of parameter changes as the server's core::ParameterPath applied them. On the wire:
// the kind (Parameter or Enable; Invalid is refused), the converter name (not empty), then for a
// Parameter its name (not empty) and value (finite, as a double), for an Enable one bit (value
// != 0); an Enable therefore decodes with value 0 or 1 and an empty name.
struct Params {
    uint64_t frame = 0;                          // the frame at which the changes apply
    std::vector<core::ParameterChange> changes;  // <= kMaxParamChanges
};

enum class UserEventKind : uint8_t { Joined, Left, Rejoined };
// What a left user's avatar does; the values are config::UserSpec::OnLeave's.
enum class OnLeave : uint8_t { Freeze = 1, Hide = 2, Rest = 3 };

struct UserEvent {
    UserEventKind kind = UserEventKind::Joined;
    uint8_t userIndex = 0;  // < kMaxUsers
    std::string userName;   // not empty
    OnLeave onLeave = OnLeave::Freeze;
};

struct Ping {
    int64_t clientSendNs = 0;
    uint32_t sequence = 0;
};

struct Pong {
    int64_t clientSendNs = 0;  // echoed
    uint32_t sequence = 0;     // echoed
    int64_t serverReceiveNs = 0;
    int64_t serverSendNs = 0;
};

struct Leave {};

// Every tick, with the PoseFrame (docs/network.md, "Self view"): each rig of the graph that fed
// the tick, as the server used it. `ageNs`: the tick's evaluation time minus the rig's sample
// time (server clock), so a client can tell how old each user's share of the tick is; `rig`: the
// rig itself (self_view = "local": the client evaluates the graph with it), never the receiver's
// own (its client has a newer one). On the wire (protocol version 2) the rig travels inline in the
// short form's body: points near the head in 11 bits, hands compact when `rig->compactHands` (the
// finger chains in the grip's frame, all the graph reads of a hand: a client's compact hands as the
// server decoded them go through bit for bit), else full; its sequence (1 bit when it is the tick),
// sample time on the server's clock (1 bit when it is evalServerNs - ageNs, else the difference),
// lockstep tick, ack and calibrate bit. The display time is not relayed (it decodes as 0); a decoded
// rig has shortForm false (its times are whole) and compactHands as it came.
struct RelayedRig {
    uint8_t rigIndex = 0;  // the graph's rig (core::Graph::rig), < kMaxUsers
    int64_t ageNs = 0;
    std::optional<RigMessage> rig;
};
// `forwarded`: not a tick's rigs but one client's rig, forwarded to the other clients as soon as
// the server received it (self_view = "local"); `tick` is then the server's last tick and
// `evalServerNs` the time it was forwarded (the rig's age is measured to it).
struct RigRelay {
    uint32_t tick = 0;
    int64_t evalServerNs = 0;      // the tick's evaluation time, server clock
    bool forwarded = false;        // a rig forwarded on arrival, not a tick's
    std::vector<RelayedRig> rigs;  // <= kMaxUsers, rig indices increasing
};

// encode() appends one packet to `out`; decode() reads exactly one packet (the whole span).
Encoded encode(const Hello& msg, std::vector<uint8_t>& out);
Encoded encode(const Challenge& msg, std::vector<uint8_t>& out);
Encoded encode(const Auth& msg, std::vector<uint8_t>& out);
Encoded encode(const Welcome& msg, std::vector<uint8_t>& out);
Encoded encode(const Refuse& msg, std::vector<uint8_t>& out);
Encoded encode(const SceneChunk& msg, std::vector<uint8_t>& out);
Encoded encode(const RigMessage& msg, std::vector<uint8_t>& out);  // allocates nothing once out has capacity
Encoded encode(const Params& msg, std::vector<uint8_t>& out);
Encoded encode(const UserEvent& msg, std::vector<uint8_t>& out);
Encoded encode(const Ping& msg, std::vector<uint8_t>& out);
Encoded encode(const Pong& msg, std::vector<uint8_t>& out);
Encoded encode(const Leave& msg, std::vector<uint8_t>& out);
Encoded encode(const Resume& msg, std::vector<uint8_t>& out);
Encoded encode(const SessionInfo& msg, std::vector<uint8_t>& out);
Encoded encode(const RigRelay& msg, std::vector<uint8_t>& out);  // allocates nothing once out has capacity

core::Status decode(std::span<const uint8_t> packet, Hello& msg);
core::Status decode(std::span<const uint8_t> packet, Challenge& msg);
core::Status decode(std::span<const uint8_t> packet, Auth& msg);
core::Status decode(std::span<const uint8_t> packet, Welcome& msg);
core::Status decode(std::span<const uint8_t> packet, Refuse& msg);
core::Status decode(std::span<const uint8_t> packet, SceneChunk& msg);
core::Status decode(std::span<const uint8_t> packet, RigMessage& msg);  // allocates nothing
core::Status decode(std::span<const uint8_t> packet, Params& msg);
core::Status decode(std::span<const uint8_t> packet, UserEvent& msg);
core::Status decode(std::span<const uint8_t> packet, Ping& msg);
core::Status decode(std::span<const uint8_t> packet, Pong& msg);
core::Status decode(std::span<const uint8_t> packet, Leave& msg);
core::Status decode(std::span<const uint8_t> packet, Resume& msg);
core::Status decode(std::span<const uint8_t> packet, SessionInfo& msg);
core::Status decode(std::span<const uint8_t> packet, RigRelay& msg);  // allocates nothing once msg.rigs has room

// Every message but PoseFrame (which needs the receiver's PoseFrameDecoder, pose_codec.hpp).
using Message = std::variant<Hello, Challenge, Auth, Welcome, Refuse, SceneChunk, RigMessage, Params, UserEvent, Ping,
                             Pong, Leave, Resume, SessionInfo, RigRelay>;
// Decodes whichever message the header names; a PoseFrame packet is an error here.
core::Status decodeMessage(std::span<const uint8_t> packet, Message& msg);

// Printable UTF-8 of at most maxBytes bytes: well-formed (no overlong forms, surrogates or code
// points above U+10FFFF), no control characters (C0, DEL, C1). Empty text passes.
core::Status checkText(std::string_view text, size_t maxBytes);

}  // namespace posesynth::net
