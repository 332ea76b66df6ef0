#pragma once
// The PoseFrame message: every shared Pose of one server tick, quantised (quantise.hpp) and
// delta-coded against a frame the receiver has acknowledged (docs/network.md, "Pose frames").
//
// Both sides hold a fixed list of layouts (the Poses every frame carries, in order) and a ring of
// the last `history` frames as quantised integers. A frame is coded against a baseline: the
// acknowledged tick when the sender still holds it, else the rest Pose (identity rotations, zero
// positions), which makes a "full" frame. Only values whose quantised integers differ from the
// baseline's are sent, with presence bits per Pose, per part (anchor position, anchor rotation,
// pelvis offset), per joint group and per joint; a sent value is the difference of the integers
// in a short variable-length code (the joints' own since protocol version 2, fitted to tracked
// motion: posesynth_net_bench prints what it is fitted to; since version 3 each changed group
// takes that table or a Rice code, masked or not, whichever costs least). A Pose that blends
// earlier Poses of its frame (a mixer's output; same layout shape) is coded, per group, against
// its baseline plus the weighted moves of up to two of them, in integers (version 3). The
// receiver rebuilds from its own copy of the baseline and the Poses it decoded before in the
// frame, so decoded Poses equal the sender's quantised values bit for bit
// (PoseFrameEncoder::reconstruct).
// Nothing here allocates after construction.

#include "posesynth/core/pose.hpp"
#include "posesynth/core/pose_layout.hpp"
#include "posesynth/core/result.hpp"
#include "posesynth/net/messages.hpp"
#include "posesynth/net/quantise.hpp"

#include <cstdint>
#include <optional>
#include <span>
#include <vector>

namespace posesynth::net {

inline constexpr size_t kDefaultPoseHistory = 32;  // ticks kept by sender and receiver
inline constexpr size_t kMaxPoseHistory = 255;     // the baseline distance is sent in 8 bits
inline constexpr size_t kMaxFramePoses = 255;

struct PoseFrameTimes {
    int64_t evalServerNs = 0;       // server clock: when the tick was evaluated
    int64_t oldestRigServerNs = 0;  // server clock: sample time of the oldest rig that fed the tick
};

struct PoseFrameInfo {
    uint32_t tick = 0;
    std::optional<uint32_t> baselineTick;  // empty: a full frame
    PoseFrameTimes times;
};

// The quantised values of one Pose.
struct QuantPose {
    QuantPosition anchorPosition;
    QuantRotation anchorRotation;
    QuantPosition pelvisOffset;
    std::vector<QuantRotation> joints;
};

// Quantises a Pose (joint count = q.joints.size()); returns how many values were clamped.
uint32_t quantisePose(const core::Pose& pose, QuantPose& q);
// Writes the values into `out` (same joint count; the layout is left alone).
void dequantisePose(const QuantPose& q, core::Pose& out);

// The server side, one per Pose list (shared by every receiver: they all get the same quantised
// tick and differ only in the baseline they have acknowledged).
class PoseFrameEncoder {
public:
    // history in [2, kMaxPoseHistory]; layouts.size() in [1, kMaxFramePoses].
    explicit PoseFrameEncoder(std::vector<core::LayoutPtr> layouts, size_t history = kDefaultPoseHistory);

    // Quantises tick `tick`'s Poses (poses[i] has layouts[i]'s joint count) once and keeps them
    // in the ring; returns how many values were clamped to their range. Ticks must increase (each
    // tick is set once: a receiver may already hold it as a baseline); when they start again
    // (a new session), reset() first.
    uint32_t setFrame(uint32_t tick, std::span<const core::Pose* const> poses);
    // Forgets every frame: the next encodes are full frames.
    void reset();

    // Appends the current tick's PoseFrame packet for a receiver that has acknowledged
    // `ackedTick`: a delta against it when the ring still holds it, else a full frame.
    // Before the first setFrame it appends nothing and fails.
    Encoded encode(const PoseFrameTimes& times, std::optional<uint32_t> ackedTick, std::vector<uint8_t>& out) const;

    // The current tick's Pose `index` exactly as every receiver decodes it.
    void reconstruct(size_t index, core::Pose& out) const;
    // The current tick's Pose `index` as the integers it is sent as (for size measurements).
    const QuantPose& quantised(size_t index) const;
    std::optional<uint32_t> tick() const;
    // Whether encode() would code against ackedTick (it is held and older than the current tick).
    bool holds(uint32_t ackedTick) const;
    std::span<const core::LayoutPtr> layouts() const { return layouts_; }

private:
    struct Slot {
        std::optional<uint32_t> tick;
        std::vector<QuantPose> poses;
    };
    std::vector<core::LayoutPtr> layouts_;
    std::vector<Slot> ring_;
    std::vector<QuantPose> rest_;   // the baseline of full frames
    std::vector<uint32_t> shapes_;  // per Pose: the first Pose of its layout's shape (mixes)
    std::optional<uint32_t> current_;
};

// The client side.
class PoseFrameDecoder {
public:
    explicit PoseFrameDecoder(std::vector<core::LayoutPtr> layouts, size_t history = kDefaultPoseHistory);

    // Decodes one PoseFrame packet into `poses` (poses[i] has layouts[i]'s joint count) and keeps
    // it as a possible baseline. On failure `poses` and the ring are untouched; a frame whose
    // baseline is not held fails with "pose frame 1234: baseline tick 1200 is not held" (the
    // sender then falls back to a full frame once the client acknowledges a newer tick).
    core::Status decode(std::span<const uint8_t> packet, PoseFrameInfo& info, std::span<core::Pose* const> poses);

    // The newest tick decoded: what the client acknowledges.
    std::optional<uint32_t> newestTick() const { return newest_; }
    // Forgets every frame. Call it when connecting to a server again: its ticks start anew, and
    // old ticks held here would otherwise pass for baselines or hide the new ones.
    void reset();
    std::span<const core::LayoutPtr> layouts() const { return layouts_; }

private:
    struct Slot {
        std::optional<uint32_t> tick;
        std::vector<QuantPose> poses;
    };
    std::vector<core::LayoutPtr> layouts_;
    std::vector<Slot> ring_;
    std::vector<QuantPose> scratch_;  // decoded here first, so a bad packet changes nothing
    std::vector<QuantPose> rest_;     // the baseline of full frames
    std::vector<uint32_t> shapes_;    // per Pose: the first Pose of its layout's shape (mixes)
    std::optional<uint32_t> newest_;
};

}  // namespace posesynth::net
