#pragma once
// The experiment file's scene sections: [[avatars]], [users.NAME], [scene], [xr], [control], [recording]
// (docs/experiment-format.md). Read after the Poses and converters are known.
#include "posesynth/config/experiment.hpp"

namespace posesynth::config {

using tomlread::quotedList;  // "a", "b", "c": the list of valid names in hints

// `path` as written in experiment file `file`: absolute as it is, relative against the file's folder.
std::string resolvePath(const std::string& file, const std::string& path);

struct SceneSections {
    std::vector<AvatarSpec> avatars;
    std::vector<UserSpec> users;  // in the order of `rigNames`
    SceneSpec scene;
    XrSpec xr;
    SessionSpec session;
    ControlSpec control;
    RecordingSpec recording;
};

// `poses`: declared Pose names; `terminalPoses`: Poses no converter reads (default avatars);
// `rigNames`: users read by converters, in declaration order. Errors go to `diagnostics`.
SceneSections readSceneSections(const Node& root, const std::string& file, const std::vector<std::string>& poses,
                                const std::vector<std::string>& terminalPoses,
                                const std::vector<std::string>& rigNames, Diagnostics& diagnostics);

}  // namespace posesynth::config
