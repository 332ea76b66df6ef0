#pragma once
// Placing a headset user ([users.NAME] position / heading, or align_to a clip user's start): the
// user's floor space is moved as a whole, their devices (every bind and hand joint of the rig) and
// their eye views by the same rigid transform, so the participant sees their own body from inside
// wherever it is put. `position` is where the floor space's origin goes (under LOCAL_FLOOR: where
// the participant stood when the session started); `heading` (degrees about +Y, 0 = +Z, 90 = +X)
// is where the floor space's forward (-Z, the way a participant faces at the start under
// LOCAL_FLOOR) then points. Without `heading` the space keeps its orientation. A remote user is
// placed by its join client, whose experiment (from the scene bundle) has the placement on its own
// headset user; the server takes that rig as it arrives.
#include "posesynth/config/experiment.hpp"
#include "posesynth/core/math.hpp"
#include "posesynth/core/rig.hpp"
#include "posesynth/core/rig_source.hpp"

#include <memory>

namespace posesynth::app {

// The move of this user's floor space; identity when the user is not placed or not a headset user.
core::Transform floorPlacement(const config::UserSpec& user);
// That of the experiment's headset user (identity without one): what the eye views are moved by.
core::Transform headsetPlacement(const config::Experiment& experiment);
// Every bind pose and hand joint of the rig moved by `placement`. No allocation.
void placeRig(const core::Transform& placement, core::Rig& rig);
// The source, its samples placed for this user: only a live headset source (kind "headset"); any
// other (a replay's, which hands back devices recorded as placed) is returned as it is.
std::unique_ptr<core::RigSource> placedSource(const config::UserSpec& user, std::unique_ptr<core::RigSource> source);

}  // namespace posesynth::app
