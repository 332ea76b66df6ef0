#pragma once
// The kinds of rig source a user's `source` may name in an experiment file ([users.NAME]
// source = "..."), with a one-line description each. The experiment loader accepts exactly the
// kinds listed here and lists them in its hints. Built in: "headset", "clip", "remote" and
// "none" (the loader knows their fields). The app adds the kinds of the rig sources it
// registers (runtime/app/src/rig_sources.cpp, docs/architecture.md "How to add a rig source");
// such a kind reads the user-table keys it declares, kept as text in UserSpec::sourceOptions.
// Each kind says whether it works offline (RigSourceKind::offline). Kinds are added at start-up, before experiments are
// loaded; reading is then thread-safe.
#include <string>
#include <string_view>
#include <vector>

namespace posesynth::config {

struct RigSourceKind {
    std::string name;               // as experiment files write it: source = "name"
    std::string description;        // one line: what drives the user's rig
    std::vector<std::string> keys;  // the [users.NAME] keys this kind reads, besides `source`
    // The source works offline: it needs no headset (no OpenXR) and its rig is a function of the
    // sample request alone (the experiment time and frame) and the user's keys, so `posesynth
    // evaluate` and an offline replay (`replay --csv`, for a user the recording lacks) drive the
    // user with it on their fixed-step clock and stay deterministic. False: those commands leave
    // the user at rest (a live device: headset, remote; or a source that reads the wall clock or
    // the network). Built in: only "clip" is offline. A kind says so where it is registered.
    bool offline = false;
};

class RigSourceKinds {
public:
    // The process-wide list, with the built-in kinds.
    static RigSourceKinds& global();

    // False when the name is empty or taken (a second registration of the same kind is harmless).
    bool add(RigSourceKind kind);
    const RigSourceKind* find(std::string_view name) const;
    const std::vector<RigSourceKind>& kinds() const { return kinds_; }
    // "\"headset\", \"clip\", ...": for hints.
    std::string quotedNames() const;

private:
    std::vector<RigSourceKind> kinds_;
};

}  // namespace posesynth::config
