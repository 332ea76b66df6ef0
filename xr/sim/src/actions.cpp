// Actions, interaction profiles, action spaces, hand tracking and Vive trackers.
#include "functions.hpp"

#include <algorithm>

#include <cstring>

namespace posesynth::xrsim {
namespace {

enum Source : int {
    TriggerValue, TriggerClick, TriggerTouch, SqueezeValue, SqueezeClick, SqueezeForce, Thumbstick, ThumbstickX,
    ThumbstickY, ThumbstickClick, ThumbstickTouch, AClick, ATouch, BClick, BTouch, XClick, XTouch, YClick, YTouch,
    MenuClick, SystemClick, SystemTouch, SelectClick, Trackpad, TrackpadX, TrackpadY, TrackpadClick, TrackpadTouch,
    TrackpadForce, ThumbrestTouch, GripPose, AimPose, Haptic, SourceCount
};

enum class SourceType : uint8_t { Bool, Float, Vec2, Pose, Haptic };

struct SourceInfo {
    const char* subpath;  // below the top-level path
    SourceType type;
};
constexpr SourceInfo kSources[SourceCount] = {
    {"input/trigger/value", SourceType::Float},    {"input/trigger/click", SourceType::Bool},
    {"input/trigger/touch", SourceType::Bool},     {"input/squeeze/value", SourceType::Float},
    {"input/squeeze/click", SourceType::Bool},     {"input/squeeze/force", SourceType::Float},
    {"input/thumbstick", SourceType::Vec2},        {"input/thumbstick/x", SourceType::Float},
    {"input/thumbstick/y", SourceType::Float},     {"input/thumbstick/click", SourceType::Bool},
    {"input/thumbstick/touch", SourceType::Bool},  {"input/a/click", SourceType::Bool},
    {"input/a/touch", SourceType::Bool},           {"input/b/click", SourceType::Bool},
    {"input/b/touch", SourceType::Bool},           {"input/x/click", SourceType::Bool},
    {"input/x/touch", SourceType::Bool},           {"input/y/click", SourceType::Bool},
    {"input/y/touch", SourceType::Bool},           {"input/menu/click", SourceType::Bool},
    {"input/system/click", SourceType::Bool},      {"input/system/touch", SourceType::Bool},
    {"input/select/click", SourceType::Bool},      {"input/trackpad", SourceType::Vec2},
    {"input/trackpad/x", SourceType::Float},       {"input/trackpad/y", SourceType::Float},
    {"input/trackpad/click", SourceType::Bool},    {"input/trackpad/touch", SourceType::Bool},
    {"input/trackpad/force", SourceType::Float},   {"input/thumbrest/touch", SourceType::Bool},
    {"input/grip/pose", SourceType::Pose},         {"input/aim/pose", SourceType::Pose},
    {"output/haptic", SourceType::Haptic},
};

constexpr int kLeft = 1, kRight = 2, kHands = 3, kTracker = 4;
struct ProfileSource {
    int where;
    Source source;
};
struct Profile {
    const char* path;
    std::vector<ProfileSource> sources;
};

const std::vector<Profile>& profiles() {
    // Preference order: the first profile with suggestions for a hand becomes current.
    static const std::vector<Profile> table = {
        {"/interaction_profiles/valve/index_controller",
         {{kHands, SystemClick}, {kHands, SystemTouch}, {kHands, AClick}, {kHands, ATouch}, {kHands, BClick},
          {kHands, BTouch}, {kHands, SqueezeValue}, {kHands, SqueezeForce}, {kHands, TriggerValue},
          {kHands, TriggerClick}, {kHands, TriggerTouch}, {kHands, Thumbstick}, {kHands, ThumbstickX},
          {kHands, ThumbstickY}, {kHands, ThumbstickClick}, {kHands, ThumbstickTouch}, {kHands, Trackpad},
          {kHands, TrackpadX}, {kHands, TrackpadY}, {kHands, TrackpadForce}, {kHands, TrackpadTouch},
          {kHands, GripPose}, {kHands, AimPose}, {kHands, Haptic}}},
        {"/interaction_profiles/oculus/touch_controller",
         {{kLeft, XClick}, {kLeft, XTouch}, {kLeft, YClick}, {kLeft, YTouch}, {kLeft, MenuClick}, {kRight, AClick},
          {kRight, ATouch}, {kRight, BClick}, {kRight, BTouch}, {kRight, SystemClick}, {kHands, SqueezeValue},
          {kHands, TriggerValue}, {kHands, TriggerTouch}, {kHands, Thumbstick}, {kHands, ThumbstickX},
          {kHands, ThumbstickY}, {kHands, ThumbstickClick}, {kHands, ThumbstickTouch}, {kHands, ThumbrestTouch},
          {kHands, GripPose}, {kHands, AimPose}, {kHands, Haptic}}},
        {"/interaction_profiles/khr/simple_controller",
         {{kHands, SelectClick}, {kHands, MenuClick}, {kHands, GripPose}, {kHands, AimPose}, {kHands, Haptic}}},
        {"/interaction_profiles/microsoft/motion_controller",
         {{kHands, MenuClick}, {kHands, SqueezeClick}, {kHands, TriggerValue}, {kHands, Thumbstick},
          {kHands, ThumbstickX}, {kHands, ThumbstickY}, {kHands, ThumbstickClick}, {kHands, Trackpad},
          {kHands, TrackpadX}, {kHands, TrackpadY}, {kHands, TrackpadClick}, {kHands, TrackpadTouch},
          {kHands, GripPose}, {kHands, AimPose}, {kHands, Haptic}}},
        {"/interaction_profiles/htc/vive_controller",
         {{kHands, SystemClick}, {kHands, SqueezeClick}, {kHands, MenuClick}, {kHands, TriggerClick},
          {kHands, TriggerValue}, {kHands, Trackpad}, {kHands, TrackpadX}, {kHands, TrackpadY},
          {kHands, TrackpadClick}, {kHands, TrackpadTouch}, {kHands, GripPose}, {kHands, AimPose}, {kHands, Haptic}}},
        {"/interaction_profiles/htc/vive_tracker_htcx",
         {{kTracker, MenuClick}, {kTracker, TriggerClick}, {kTracker, SqueezeClick}, {kTracker, TriggerValue},
          {kTracker, Trackpad}, {kTracker, TrackpadX}, {kTracker, TrackpadY}, {kTracker, TrackpadClick},
          {kTracker, TrackpadTouch}, {kTracker, GripPose}, {kTracker, Haptic}}},
    };
    return table;
}
constexpr size_t kTrackerProfile = 5;

// Top-level paths: 0 and 1 the hands, 2 .. 2 + kTrackerSiteCount - 1 the tracker roles in
// core::kTrackerSites order, then the head and the gamepad.
constexpr int kTopFirstTracker = 2;
constexpr int kTopHead = kTopFirstTracker + static_cast<int>(core::kTrackerSiteCount);
constexpr int kTopGamepad = kTopHead + 1;
constexpr int kTopCount = kTopGamepad + 1;

// The tracker site of top-level path `index` (kTopFirstTracker <= index < kTopHead).
core::BindPoint trackerAt(int index) { return core::kTrackerSites[static_cast<size_t>(index - kTopFirstTracker)]; }

std::string topLevelName(int index) {
    if (index == 0) return "/user/hand/left";
    if (index == 1) return "/user/hand/right";
    if (index == kTopHead) return "/user/head";
    if (index == kTopGamepad) return "/user/gamepad";
    return "/user/vive_tracker_htcx/role/" + std::string(core::snakeName(trackerAt(index)));
}

int profileIndex(const Instance& inst, XrPath path) {
    const std::string* s = pathString(inst, path);
    if (!s) return -1;
    for (size_t i = 0; i < profiles().size(); ++i)
        if (*s == profiles()[i].path) return static_cast<int>(i);
    return -1;
}

bool compatible(XrActionType action, SourceType source) {
    switch (action) {
        case XR_ACTION_TYPE_BOOLEAN_INPUT:
        case XR_ACTION_TYPE_FLOAT_INPUT: return source == SourceType::Bool || source == SourceType::Float;
        case XR_ACTION_TYPE_VECTOR2F_INPUT: return source == SourceType::Vec2;
        case XR_ACTION_TYPE_POSE_INPUT: return source == SourceType::Pose;
        case XR_ACTION_TYPE_VIBRATION_OUTPUT: return source == SourceType::Haptic;
        default: return false;
    }
}

// Resolves a binding path of a profile to (top level, source); false if the profile lacks it.
bool resolveBinding(const Instance& inst, size_t profile, const std::string& path, int& top, int& source) {
    for (int t = 0; t < kTopGamepad; ++t) {
        const std::string prefix = topLevelName(t) + "/";
        if (path.compare(0, prefix.size(), prefix) != 0) continue;
        const bool hand = t < 2;
        if (t == kTopHead) continue;
        const std::string sub = path.substr(prefix.size());
        for (const ProfileSource& ps : profiles()[profile].sources) {
            const int mask = hand ? (t == 0 ? kLeft : kRight) : kTracker;
            if (!(ps.where & mask)) continue;
            const std::string full = kSources[ps.source].subpath;
            // A path may omit the component (e.g. .../input/trigger): the first listed component wins.
            if (full == sub || (full.size() > sub.size() && full.compare(0, sub.size(), sub) == 0 && full[sub.size()] == '/')) {
                top = t;
                source = ps.source;
                return true;
            }
        }
        return false;
    }
    (void)inst;
    return false;
}

bool validName(const char* name, size_t max) {
    const size_t n = strnlen(name, max);
    if (n == 0 || n == max) return false;
    for (size_t i = 0; i < n; ++i) {
        const char c = name[i];
        if (!((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '-' || c == '_' || c == '.')) return false;
    }
    return true;
}

float sourceValue(const InputSample& in, int source, float& x, float& y) {
    x = y = 0.0f;
    switch (source) {
        case TriggerValue: return in.trigger;
        case TriggerClick:
        case SelectClick: return in.trigger >= 0.5f ? 1.0f : 0.0f;
        case TriggerTouch: return in.trigger > 0.0f ? 1.0f : 0.0f;
        case SqueezeValue:
        case SqueezeForce: return in.squeeze;
        case SqueezeClick: return in.squeeze >= 0.5f ? 1.0f : 0.0f;
        case Thumbstick:
        case Trackpad: x = in.thumbstickX; y = in.thumbstickY; return 0.0f;
        case ThumbstickX:
        case TrackpadX: return in.thumbstickX;
        case ThumbstickY:
        case TrackpadY: return in.thumbstickY;
        case ThumbstickClick:
        case TrackpadClick: return in.thumbstickClick ? 1.0f : 0.0f;
        case ThumbstickTouch:
        case TrackpadTouch: return (in.thumbstickClick || in.thumbstickX != 0.0f || in.thumbstickY != 0.0f) ? 1.0f : 0.0f;
        case AClick:
        case ATouch: return in.a ? 1.0f : 0.0f;
        case BClick:
        case BTouch: return in.b ? 1.0f : 0.0f;
        case XClick:
        case XTouch: return in.x ? 1.0f : 0.0f;
        case YClick:
        case YTouch: return in.y ? 1.0f : 0.0f;
        case MenuClick: return in.menu ? 1.0f : 0.0f;
        default: return 0.0f;
    }
}

bool topPresent(const Instance& inst, int top) {
    if (top < 2) return true;
    if (top >= kTopHead) return false;
    return inst.motion.present(trackerAt(top));
}

bool setAttachedTo(const Session& s, const ActionSet* set) {
    return std::find(s.attachedSets.begin(), s.attachedSets.end(), set) != s.attachedSets.end();
}

// Slot of a subaction path in an action's state array: 0 for XR_NULL_PATH, -1 if not listed.
int subactionSlot(const Action& a, XrPath path) {
    if (path == XR_NULL_PATH) return 0;
    for (size_t i = 0; i < a.subactions.size(); ++i)
        if (a.subactions[i] == path) return static_cast<int>(i) + 1;
    return -1;
}

XrResult getState(XrSession session, const XrActionStateGetInfo* info, XrActionType type, Session*& s, Action*& a,
                  const ActionState*& state) {
    if (XrResult r = checkSession(session, s); r != XR_SUCCESS) return r;
    if (!info || info->type != XR_TYPE_ACTION_STATE_GET_INFO) return XR_ERROR_VALIDATION_FAILURE;
    a = lookupHandle<Action>(info->action, Kind::Action);
    if (!a) return XR_ERROR_HANDLE_INVALID;
    if (!setAttachedTo(*s, a->set)) return XR_ERROR_ACTIONSET_NOT_ATTACHED;
    if (a->type != type) return XR_ERROR_ACTION_TYPE_MISMATCH;
    if (info->subactionPath != XR_NULL_PATH && !pathString(*s->instance, info->subactionPath)) return XR_ERROR_PATH_INVALID;
    const int slot = subactionSlot(*a, info->subactionPath);
    if (slot < 0) return XR_ERROR_PATH_UNSUPPORTED;
    state = &a->states[static_cast<size_t>(slot)];
    return XR_SUCCESS;
}

XrResult lossOk(const Session& s) { return s.instance->lossPending ? XR_SESSION_LOSS_PENDING : XR_SUCCESS; }

}  // namespace

static_assert(kTopCount == std::tuple_size_v<decltype(Instance::topLevelPaths)>, "Instance::topLevelPaths does not fit");

void internTopLevelPaths(Instance& inst) {
    for (int t = 0; t < kTopCount; ++t) inst.topLevelPaths[static_cast<size_t>(t)] = internPath(inst, topLevelName(t));
}

int topLevelIndex(const Instance& inst, XrPath path) {
    if (path == XR_NULL_PATH) return -1;
    for (int t = 0; t < kTopCount; ++t)
        if (inst.topLevelPaths[static_cast<size_t>(t)] == path) return t;
    return -1;
}

bool actionPoseDevice(const Session& s, const Action& action, XrPath subaction, core::BindPoint& device, bool& aim) {
    if (!s.profilesChosen) return false;
    for (const Binding& b : action.bindings) {
        if (b.source != GripPose && b.source != AimPose) continue;
        if (s.currentProfile[b.topLevel] != b.profile) continue;
        if (subaction != XR_NULL_PATH && topLevelIndex(*s.instance, subaction) != b.topLevel) continue;
        if (!topPresent(*s.instance, b.topLevel)) continue;
        aim = b.source == AimPose;
        device = b.topLevel < kTopFirstTracker ? core::gripSite(b.topLevel) : trackerAt(b.topLevel);
        return true;
    }
    return false;
}

void syncInputProfiles(Session& s) {
    if (s.profilesChosen) return;
    s.profilesChosen = true;
    Instance& inst = *s.instance;
    bool any = false;
    for (int top = 0; top < kTopHead; ++top) {
        if (!topPresent(inst, top)) continue;
        for (size_t p = 0; p < profiles().size() && !s.currentProfile[top]; ++p) {
            if ((top < 2) == (p == kTrackerProfile)) continue;
            const XrPath profilePath = internPath(inst, profiles()[p].path);
            for (const ActionSet* set : s.attachedSets)
                for (const Action* a : set->actions)
                    for (const Binding& b : a->bindings)
                        if (b.profile == profilePath && b.topLevel == top) s.currentProfile[top] = profilePath;
        }
        any = any || s.currentProfile[top];
    }
    if (any) {
        XrEventDataInteractionProfileChanged e{XR_TYPE_EVENT_DATA_INTERACTION_PROFILE_CHANGED};
        e.session = toHandle<XrSession>(&s);
        pushEvent(inst, &e, sizeof(e));
    }
}

XrResult xrCreateActionSet(XrInstance instance, const XrActionSetCreateInfo* info, XrActionSet* out) {
    std::lock_guard lock(runtime().mutex);
    Instance* inst = nullptr;
    if (XrResult r = checkInstance(instance, inst); r != XR_SUCCESS) return r;
    if (!info || !out || info->type != XR_TYPE_ACTION_SET_CREATE_INFO) return XR_ERROR_VALIDATION_FAILURE;
    if (!validName(info->actionSetName, XR_MAX_ACTION_SET_NAME_SIZE)) return XR_ERROR_PATH_FORMAT_INVALID;
    if (strnlen(info->localizedActionSetName, XR_MAX_LOCALIZED_ACTION_SET_NAME_SIZE) == 0) return XR_ERROR_LOCALIZED_NAME_INVALID;
    for (const ActionSet* s : inst->actionSets) {
        if (s->name == info->actionSetName) return XR_ERROR_NAME_DUPLICATED;
        if (s->localizedName == info->localizedActionSetName) return XR_ERROR_LOCALIZED_NAME_DUPLICATED;
    }
    ActionSet* set = create<ActionSet>(Kind::ActionSet);
    set->instance = inst;
    set->name = info->actionSetName;
    set->localizedName = info->localizedActionSetName;
    set->priority = info->priority;
    inst->actionSets.push_back(set);
    *out = toHandle<XrActionSet>(set);
    return XR_SUCCESS;
}

XrResult xrDestroyAction(XrAction action) {
    std::lock_guard lock(runtime().mutex);
    Action* a = lookupHandle<Action>(action, Kind::Action);
    if (!a) return XR_ERROR_HANDLE_INVALID;
    // Action spaces of this action stay valid handles but locate as untracked.
    if (Session* s = a->set->instance->session) {
        for (Space* sp : s->spaces)
            if (sp->action == a) sp->action = nullptr;
    }
    auto& list = a->set->actions;
    list.erase(std::remove(list.begin(), list.end(), a), list.end());
    destroyObject(a);
    return XR_SUCCESS;
}

XrResult xrDestroyActionSet(XrActionSet actionSet) {
    std::lock_guard lock(runtime().mutex);
    ActionSet* set = lookupHandle<ActionSet>(actionSet, Kind::ActionSet);
    if (!set) return XR_ERROR_HANDLE_INVALID;
    for (Action* a : std::vector<Action*>(set->actions)) posesynth::xrsim::xrDestroyAction(toHandle<XrAction>(a));
    auto& list = set->instance->actionSets;
    list.erase(std::remove(list.begin(), list.end(), set), list.end());
    if (Session* s = set->instance->session) {
        auto& att = s->attachedSets;
        att.erase(std::remove(att.begin(), att.end(), set), att.end());
    }
    destroyObject(set);
    return XR_SUCCESS;
}

XrResult xrCreateAction(XrActionSet actionSet, const XrActionCreateInfo* info, XrAction* out) {
    std::lock_guard lock(runtime().mutex);
    ActionSet* set = lookupHandle<ActionSet>(actionSet, Kind::ActionSet);
    if (!set) return XR_ERROR_HANDLE_INVALID;
    Instance& inst = *set->instance;
    if (inst.lost) return XR_ERROR_INSTANCE_LOST;
    if (!info || !out || info->type != XR_TYPE_ACTION_CREATE_INFO) return XR_ERROR_VALIDATION_FAILURE;
    if (set->attached) return XR_ERROR_ACTIONSETS_ALREADY_ATTACHED;
    switch (info->actionType) {
        case XR_ACTION_TYPE_BOOLEAN_INPUT:
        case XR_ACTION_TYPE_FLOAT_INPUT:
        case XR_ACTION_TYPE_VECTOR2F_INPUT:
        case XR_ACTION_TYPE_POSE_INPUT:
        case XR_ACTION_TYPE_VIBRATION_OUTPUT: break;
        default: return XR_ERROR_VALIDATION_FAILURE;
    }
    if (!validName(info->actionName, XR_MAX_ACTION_NAME_SIZE)) return XR_ERROR_PATH_FORMAT_INVALID;
    if (strnlen(info->localizedActionName, XR_MAX_LOCALIZED_ACTION_NAME_SIZE) == 0) return XR_ERROR_LOCALIZED_NAME_INVALID;
    for (const Action* a : set->actions) {
        if (a->name == info->actionName) return XR_ERROR_NAME_DUPLICATED;
        if (a->localizedName == info->localizedActionName) return XR_ERROR_LOCALIZED_NAME_DUPLICATED;
    }
    if (info->countSubactionPaths > 0 && !info->subactionPaths) return XR_ERROR_VALIDATION_FAILURE;
    std::vector<XrPath> subactions;
    for (uint32_t i = 0; i < info->countSubactionPaths; ++i) {
        const XrPath p = info->subactionPaths[i];
        if (!pathString(inst, p)) return XR_ERROR_PATH_INVALID;
        if (topLevelIndex(inst, p) < 0) return XR_ERROR_PATH_UNSUPPORTED;
        if (std::find(subactions.begin(), subactions.end(), p) != subactions.end()) return XR_ERROR_PATH_UNSUPPORTED;
        subactions.push_back(p);
    }
    Action* a = create<Action>(Kind::Action);
    a->set = set;
    a->name = info->actionName;
    a->localizedName = info->localizedActionName;
    a->type = info->actionType;
    a->subactions = std::move(subactions);
    a->states.assign(a->subactions.size() + 1, ActionState{});
    set->actions.push_back(a);
    *out = toHandle<XrAction>(a);
    return XR_SUCCESS;
}

XrResult xrSuggestInteractionProfileBindings(XrInstance instance, const XrInteractionProfileSuggestedBinding* info) {
    std::lock_guard lock(runtime().mutex);
    Instance* inst = nullptr;
    if (XrResult r = checkInstance(instance, inst); r != XR_SUCCESS) return r;
    if (!info || info->type != XR_TYPE_INTERACTION_PROFILE_SUGGESTED_BINDING) return XR_ERROR_VALIDATION_FAILURE;
    if (!pathString(*inst, info->interactionProfile)) return XR_ERROR_PATH_INVALID;
    const int profile = profileIndex(*inst, info->interactionProfile);
    if (profile < 0) return XR_ERROR_PATH_UNSUPPORTED;
    if (static_cast<size_t>(profile) == kTrackerProfile && !inst->ext[static_cast<size_t>(Ext::ViveTracker)])
        return XR_ERROR_PATH_UNSUPPORTED;
    if (info->countSuggestedBindings == 0 || !info->suggestedBindings) return XR_ERROR_VALIDATION_FAILURE;
    std::vector<std::pair<Action*, Binding>> resolved;
    for (uint32_t i = 0; i < info->countSuggestedBindings; ++i) {
        const XrActionSuggestedBinding& sb = info->suggestedBindings[i];
        Action* a = lookupHandle<Action>(sb.action, Kind::Action);
        if (!a || a->set->instance != inst) return XR_ERROR_HANDLE_INVALID;
        if (a->set->attached) return XR_ERROR_ACTIONSETS_ALREADY_ATTACHED;
        const std::string* path = pathString(*inst, sb.binding);
        if (!path) return XR_ERROR_PATH_INVALID;
        Binding b;
        b.profile = info->interactionProfile;
        b.path = sb.binding;
        if (!resolveBinding(*inst, static_cast<size_t>(profile), *path, b.topLevel, b.source)) return XR_ERROR_PATH_UNSUPPORTED;
        // Subaction-filtered actions can only bind below their subaction paths.
        if (!a->subactions.empty()) {
            bool listed = false;
            for (XrPath p : a->subactions) listed = listed || topLevelIndex(*inst, p) == b.topLevel;
            if (!listed) return XR_ERROR_PATH_UNSUPPORTED;
        }
        resolved.emplace_back(a, b);
    }
    // A new suggestion for a profile replaces the previous one.
    for (ActionSet* set : inst->actionSets)
        for (Action* a : set->actions)
            a->bindings.erase(std::remove_if(a->bindings.begin(), a->bindings.end(),
                                             [&](const Binding& b) { return b.profile == info->interactionProfile; }),
                              a->bindings.end());
    for (auto& [a, b] : resolved)
        if (compatible(a->type, kSources[b.source].type)) a->bindings.push_back(b);
    return XR_SUCCESS;
}

XrResult xrAttachSessionActionSets(XrSession session, const XrSessionActionSetsAttachInfo* info) {
    std::lock_guard lock(runtime().mutex);
    Session* s = nullptr;
    if (XrResult r = checkSession(session, s); r != XR_SUCCESS) return r;
    if (!info || info->type != XR_TYPE_SESSION_ACTION_SETS_ATTACH_INFO || info->countActionSets == 0 || !info->actionSets)
        return XR_ERROR_VALIDATION_FAILURE;
    if (s->actionSetsAttached) return XR_ERROR_ACTIONSETS_ALREADY_ATTACHED;
    for (uint32_t i = 0; i < info->countActionSets; ++i) {
        ActionSet* set = lookupHandle<ActionSet>(info->actionSets[i], Kind::ActionSet);
        if (!set || set->instance != s->instance) return XR_ERROR_HANDLE_INVALID;
    }
    for (uint32_t i = 0; i < info->countActionSets; ++i) {
        ActionSet* set = lookupHandle<ActionSet>(info->actionSets[i], Kind::ActionSet);
        set->attached = true;
        s->attachedSets.push_back(set);
    }
    s->actionSetsAttached = true;
    return lossOk(*s);
}

XrResult xrGetCurrentInteractionProfile(XrSession session, XrPath topLevelUserPath, XrInteractionProfileState* state) {
    std::lock_guard lock(runtime().mutex);
    Session* s = nullptr;
    if (XrResult r = checkSession(session, s); r != XR_SUCCESS) return r;
    if (!state || state->type != XR_TYPE_INTERACTION_PROFILE_STATE) return XR_ERROR_VALIDATION_FAILURE;
    if (!s->actionSetsAttached) return XR_ERROR_ACTIONSET_NOT_ATTACHED;
    if (!pathString(*s->instance, topLevelUserPath)) return XR_ERROR_PATH_INVALID;
    const int top = topLevelIndex(*s->instance, topLevelUserPath);
    if (top < 0) return XR_ERROR_PATH_UNSUPPORTED;
    state->interactionProfile = s->currentProfile[top];
    return lossOk(*s);
}

XrResult xrSyncActions(XrSession session, const XrActionsSyncInfo* info) {
    std::lock_guard lock(runtime().mutex);
    Session* s = nullptr;
    if (XrResult r = checkSession(session, s); r != XR_SUCCESS) return r;
    if (!info || info->type != XR_TYPE_ACTIONS_SYNC_INFO) return XR_ERROR_VALIDATION_FAILURE;
    if (info->countActiveActionSets > 0 && !info->activeActionSets) return XR_ERROR_VALIDATION_FAILURE;
    Instance& inst = *s->instance;
    for (uint32_t i = 0; i < info->countActiveActionSets; ++i) {
        const XrActiveActionSet& as = info->activeActionSets[i];
        ActionSet* set = lookupHandle<ActionSet>(as.actionSet, Kind::ActionSet);
        if (!set) return XR_ERROR_HANDLE_INVALID;
        if (!setAttachedTo(*s, set)) return XR_ERROR_ACTIONSET_NOT_ATTACHED;
        if (as.subactionPath != XR_NULL_PATH) {
            if (!pathString(inst, as.subactionPath)) return XR_ERROR_PATH_INVALID;
            if (topLevelIndex(inst, as.subactionPath) < 0) return XR_ERROR_PATH_UNSUPPORTED;
        }
    }
    if (s->actionSetsAttached) syncInputProfiles(*s);
    const bool focused = s->state == XR_SESSION_STATE_FOCUSED;
    const XrTime now = s->lastPredicted ? s->lastPredicted : runtimeNow(inst);
    const double t = motionTime(inst, now);
    const InputSample inputs[2] = {inst.motion.input(0, t), inst.motion.input(1, t)};
    for (ActionSet* set : s->attachedSets) {
        // Which top levels this set is active for (all when XR_NULL_PATH is given).
        bool activeSet = false;
        bool topActive[kTopCount] = {};
        for (uint32_t i = 0; i < info->countActiveActionSets; ++i) {
            const XrActiveActionSet& as = info->activeActionSets[i];
            if (lookupHandle<ActionSet>(as.actionSet, Kind::ActionSet) != set) continue;
            activeSet = true;
            if (as.subactionPath == XR_NULL_PATH) std::fill(std::begin(topActive), std::end(topActive), true);
            else topActive[topLevelIndex(inst, as.subactionPath)] = true;
        }
        for (Action* a : set->actions) {
            for (size_t slot = 0; slot < a->states.size(); ++slot) {
                ActionState next;
                const int slotTop = slot == 0 ? -1 : topLevelIndex(inst, a->subactions[slot - 1]);
                if (focused && activeSet) {
                    for (const Binding& b : a->bindings) {
                        if (s->currentProfile[b.topLevel] != b.profile || !topActive[b.topLevel]) continue;
                        if (slotTop >= 0 && b.topLevel != slotTop) continue;
                        if (!topPresent(inst, b.topLevel)) continue;
                        float x = 0.0f, y = 0.0f;
                        const float v = b.topLevel < 2 ? sourceValue(inputs[b.topLevel], b.source, x, y) : 0.0f;
                        if (!next.active || std::abs(v) > std::abs(next.value)) next.value = v;
                        if (!next.active || x * x + y * y > next.x * next.x + next.y * next.y) next.x = x, next.y = y;
                        next.active = true;
                    }
                }
                ActionState& cur = a->states[slot];
                float value = next.value;
                if (a->type == XR_ACTION_TYPE_BOOLEAN_INPUT) value = value >= 0.5f ? 1.0f : 0.0f;
                next.value = value;
                next.changed = next.active && cur.active && (next.value != cur.value || next.x != cur.x || next.y != cur.y);
                next.lastChange = next.changed ? now : (next.active && !cur.active ? now : cur.lastChange);
                cur = next;
            }
        }
    }
    if (!focused) return XR_SESSION_NOT_FOCUSED;
    return lossOk(*s);
}

// The shared body of the xrGetActionState* calls: look the state up, check the output struct's
// type, let `fill` write the value fields, then the fields every state has.
template <class State, class Fill>
XrResult getActionState(XrSession session, const XrActionStateGetInfo* info, XrActionType type, XrStructureType stateType,
                        State* state, Fill fill) {
    std::lock_guard lock(runtime().mutex);
    Session* s = nullptr;
    Action* a = nullptr;
    const ActionState* st = nullptr;
    if (XrResult r = getState(session, info, type, s, a, st); r != XR_SUCCESS) return r;
    if (!state || state->type != stateType) return XR_ERROR_VALIDATION_FAILURE;
    fill(*st, *state);
    state->isActive = st->active;
    return lossOk(*s);
}

template <class State>
void fillChange(const ActionState& st, State& state) {
    state.changedSinceLastSync = st.changed;
    state.lastChangeTime = st.lastChange;
}

XrResult xrGetActionStateBoolean(XrSession session, const XrActionStateGetInfo* info, XrActionStateBoolean* state) {
    return getActionState(session, info, XR_ACTION_TYPE_BOOLEAN_INPUT, XR_TYPE_ACTION_STATE_BOOLEAN, state,
                          [](const ActionState& st, XrActionStateBoolean& out) {
                              out.currentState = st.value >= 0.5f ? XR_TRUE : XR_FALSE;
                              fillChange(st, out);
                          });
}

XrResult xrGetActionStateFloat(XrSession session, const XrActionStateGetInfo* info, XrActionStateFloat* state) {
    return getActionState(session, info, XR_ACTION_TYPE_FLOAT_INPUT, XR_TYPE_ACTION_STATE_FLOAT, state,
                          [](const ActionState& st, XrActionStateFloat& out) {
                              out.currentState = st.value;
                              fillChange(st, out);
                          });
}

XrResult xrGetActionStateVector2f(XrSession session, const XrActionStateGetInfo* info, XrActionStateVector2f* state) {
    return getActionState(session, info, XR_ACTION_TYPE_VECTOR2F_INPUT, XR_TYPE_ACTION_STATE_VECTOR2F, state,
                          [](const ActionState& st, XrActionStateVector2f& out) {
                              out.currentState = {st.x, st.y};
                              fillChange(st, out);
                          });
}

XrResult xrGetActionStatePose(XrSession session, const XrActionStateGetInfo* info, XrActionStatePose* state) {
    return getActionState(session, info, XR_ACTION_TYPE_POSE_INPUT, XR_TYPE_ACTION_STATE_POSE, state,
                          [](const ActionState&, XrActionStatePose&) {});
}

XrResult xrCreateActionSpace(XrSession session, const XrActionSpaceCreateInfo* info, XrSpace* out) {
    std::lock_guard lock(runtime().mutex);
    Session* s = nullptr;
    if (XrResult r = checkSession(session, s); r != XR_SUCCESS) return r;
    if (!info || !out || info->type != XR_TYPE_ACTION_SPACE_CREATE_INFO) return XR_ERROR_VALIDATION_FAILURE;
    Action* a = lookupHandle<Action>(info->action, Kind::Action);
    if (!a) return XR_ERROR_HANDLE_INVALID;
    if (a->type != XR_ACTION_TYPE_POSE_INPUT) return XR_ERROR_ACTION_TYPE_MISMATCH;
    if (info->subactionPath != XR_NULL_PATH && !pathString(*s->instance, info->subactionPath)) return XR_ERROR_PATH_INVALID;
    if (subactionSlot(*a, info->subactionPath) < 0) return XR_ERROR_PATH_UNSUPPORTED;
    if (!validPose(info->poseInActionSpace)) return XR_ERROR_POSE_INVALID;
    Space* sp = create<Space>(Kind::Space);
    sp->session = s;
    sp->isAction = true;
    sp->action = a;
    sp->subaction = info->subactionPath;
    sp->offset = fromXr(info->poseInActionSpace);
    sp->offset.rotation = glm::normalize(sp->offset.rotation);
    s->spaces.push_back(sp);
    *out = toHandle<XrSpace>(sp);
    return lossOk(*s);
}

XrResult xrEnumerateBoundSourcesForAction(XrSession session, const XrBoundSourcesForActionEnumerateInfo* info,
                                          uint32_t capacity, uint32_t* count, XrPath* sources) {
    std::lock_guard lock(runtime().mutex);
    Session* s = nullptr;
    if (XrResult r = checkSession(session, s); r != XR_SUCCESS) return r;
    if (!info || info->type != XR_TYPE_BOUND_SOURCES_FOR_ACTION_ENUMERATE_INFO) return XR_ERROR_VALIDATION_FAILURE;
    Action* a = lookupHandle<Action>(info->action, Kind::Action);
    if (!a) return XR_ERROR_HANDLE_INVALID;
    if (!setAttachedTo(*s, a->set)) return XR_ERROR_ACTIONSET_NOT_ATTACHED;
    std::vector<XrPath> bound;
    for (const Binding& b : a->bindings)
        if (s->currentProfile[b.topLevel] == b.profile && topPresent(*s->instance, b.topLevel)) bound.push_back(b.path);
    return twoCall(capacity, count, sources, static_cast<uint32_t>(bound.size()), [&](XrPath& p, uint32_t i) { p = bound[i]; });
}

XrResult xrGetInputSourceLocalizedName(XrSession session, const XrInputSourceLocalizedNameGetInfo* info, uint32_t capacity,
                                       uint32_t* count, char* buffer) {
    std::lock_guard lock(runtime().mutex);
    Session* s = nullptr;
    if (XrResult r = checkSession(session, s); r != XR_SUCCESS) return r;
    if (!info || info->type != XR_TYPE_INPUT_SOURCE_LOCALIZED_NAME_GET_INFO || info->whichComponents == 0)
        return XR_ERROR_VALIDATION_FAILURE;
    const std::string* p = pathString(*s->instance, info->sourcePath);
    if (!p) return XR_ERROR_PATH_INVALID;
    return copyString("Simulated " + *p, capacity, count, buffer);
}

XrResult xrApplyHapticFeedback(XrSession session, const XrHapticActionInfo* info, const XrHapticBaseHeader* feedback) {
    std::lock_guard lock(runtime().mutex);
    Session* s = nullptr;
    if (XrResult r = checkSession(session, s); r != XR_SUCCESS) return r;
    if (!info || info->type != XR_TYPE_HAPTIC_ACTION_INFO || !feedback || feedback->type != XR_TYPE_HAPTIC_VIBRATION)
        return XR_ERROR_VALIDATION_FAILURE;
    Action* a = lookupHandle<Action>(info->action, Kind::Action);
    if (!a) return XR_ERROR_HANDLE_INVALID;
    if (!setAttachedTo(*s, a->set)) return XR_ERROR_ACTIONSET_NOT_ATTACHED;
    if (a->type != XR_ACTION_TYPE_VIBRATION_OUTPUT) return XR_ERROR_ACTION_TYPE_MISMATCH;
    if (subactionSlot(*a, info->subactionPath) < 0) return XR_ERROR_PATH_UNSUPPORTED;
    return s->state == XR_SESSION_STATE_FOCUSED ? lossOk(*s) : XR_SESSION_NOT_FOCUSED;
}

XrResult xrStopHapticFeedback(XrSession session, const XrHapticActionInfo* info) {
    std::lock_guard lock(runtime().mutex);
    Session* s = nullptr;
    if (XrResult r = checkSession(session, s); r != XR_SUCCESS) return r;
    if (!info || info->type != XR_TYPE_HAPTIC_ACTION_INFO) return XR_ERROR_VALIDATION_FAILURE;
    Action* a = lookupHandle<Action>(info->action, Kind::Action);
    if (!a) return XR_ERROR_HANDLE_INVALID;
    if (!setAttachedTo(*s, a->set)) return XR_ERROR_ACTIONSET_NOT_ATTACHED;
    if (a->type != XR_ACTION_TYPE_VIBRATION_OUTPUT) return XR_ERROR_ACTION_TYPE_MISMATCH;
    if (subactionSlot(*a, info->subactionPath) < 0) return XR_ERROR_PATH_UNSUPPORTED;
    return s->state == XR_SESSION_STATE_FOCUSED ? lossOk(*s) : XR_SESSION_NOT_FOCUSED;
}

// ---- XR_EXT_hand_tracking ----

XrResult xrCreateHandTrackerEXT(XrSession session, const XrHandTrackerCreateInfoEXT* info, XrHandTrackerEXT* out) {
    std::lock_guard lock(runtime().mutex);
    Session* s = nullptr;
    if (XrResult r = checkSession(session, s); r != XR_SUCCESS) return r;
    if (!info || !out || info->type != XR_TYPE_HAND_TRACKER_CREATE_INFO_EXT) return XR_ERROR_VALIDATION_FAILURE;
    if (info->hand != XR_HAND_LEFT_EXT && info->hand != XR_HAND_RIGHT_EXT) return XR_ERROR_VALIDATION_FAILURE;
    if (info->handJointSet != XR_HAND_JOINT_SET_DEFAULT_EXT) return XR_ERROR_VALIDATION_FAILURE;
    HandTracker* h = create<HandTracker>(Kind::HandTracker);
    h->session = s;
    h->hand = info->hand == XR_HAND_LEFT_EXT ? 0 : 1;
    s->handTrackers.push_back(h);
    *out = toHandle<XrHandTrackerEXT>(h);
    return lossOk(*s);
}

XrResult xrDestroyHandTrackerEXT(XrHandTrackerEXT tracker) {
    std::lock_guard lock(runtime().mutex);
    HandTracker* h = lookupHandle<HandTracker>(tracker, Kind::HandTracker);
    if (!h) return XR_ERROR_HANDLE_INVALID;
    auto& list = h->session->handTrackers;
    list.erase(std::remove(list.begin(), list.end(), h), list.end());
    destroyObject(h);
    return XR_SUCCESS;
}

XrResult xrLocateHandJointsEXT(XrHandTrackerEXT tracker, const XrHandJointsLocateInfoEXT* info, XrHandJointLocationsEXT* out) {
    std::lock_guard lock(runtime().mutex);
    HandTracker* h = lookupHandle<HandTracker>(tracker, Kind::HandTracker);
    if (!h) return XR_ERROR_HANDLE_INVALID;
    Session& s = *h->session;
    if (s.instance->lost) return XR_ERROR_INSTANCE_LOST;
    if (!info || info->type != XR_TYPE_HAND_JOINTS_LOCATE_INFO_EXT || !out || out->type != XR_TYPE_HAND_JOINT_LOCATIONS_EXT)
        return XR_ERROR_VALIDATION_FAILURE;
    if (out->jointCount != XR_HAND_JOINT_COUNT_EXT || !out->jointLocations) return XR_ERROR_VALIDATION_FAILURE;
    if (info->time <= 0) return XR_ERROR_TIME_INVALID;
    Space* base = lookupHandle<Space>(info->baseSpace, Kind::Space);
    if (!base) return XR_ERROR_HANDLE_INVALID;
    XrHandJointVelocitiesEXT* velocities = nullptr;
    for (auto* next = static_cast<XrBaseOutStructure*>(out->next); next; next = next->next)
        if (next->type == XR_TYPE_HAND_JOINT_VELOCITIES_EXT) velocities = reinterpret_cast<XrHandJointVelocitiesEXT*>(next);
    if (velocities && (velocities->jointCount != XR_HAND_JOINT_COUNT_EXT || !velocities->jointVelocities))
        return XR_ERROR_VALIDATION_FAILURE;
    const Instance& inst = *s.instance;
    const core::BindPoint device = core::gripSite(h->hand);
    std::array<core::Transform, kHandJointCount> joints[3];
    std::array<float, kHandJointCount> radii;
    bool tracked = false;
    auto solve = [&](XrTime time, std::array<core::Transform, kHandJointCount>& outJoints) {
        bool devTracked = false, present = false, baseTracked = false;
        const double t = motionTime(inst, time);
        const core::Transform grip = devicePose(inst, device, t, devTracked, present);
        core::Transform b;
        spacePose(*base, time, b, baseTracked);
        inst.motion.handJoints(h->hand, t, inverse(b) * grip, outJoints, radii);
        return devTracked && baseTracked;
    };
    tracked = solve(info->time, joints[0]);
    out->isActive = tracked ? XR_TRUE : XR_FALSE;
    for (uint32_t i = 0; i < XR_HAND_JOINT_COUNT_EXT; ++i) {
        XrHandJointLocationEXT& j = out->jointLocations[i];
        j.pose = tracked ? toXr(joints[0][i]) : XrPosef{{0, 0, 0, 1}, {0, 0, 0}};
        j.radius = radii[i];
        j.locationFlags = tracked ? (XR_SPACE_LOCATION_POSITION_VALID_BIT | XR_SPACE_LOCATION_ORIENTATION_VALID_BIT |
                                     XR_SPACE_LOCATION_POSITION_TRACKED_BIT | XR_SPACE_LOCATION_ORIENTATION_TRACKED_BIT)
                                  : 0;
    }
    if (velocities) {
        constexpr XrTime dt = 1000000;
        if (tracked) {
            solve(info->time - dt, joints[1]);
            solve(info->time + dt, joints[2]);
        }
        for (uint32_t i = 0; i < XR_HAND_JOINT_COUNT_EXT; ++i) {
            XrHandJointVelocityEXT& v = velocities->jointVelocities[i];
            v.velocityFlags = 0;
            v.linearVelocity = {0, 0, 0};
            v.angularVelocity = {0, 0, 0};
            if (!tracked) continue;
            const core::Vec3 lin = (joints[2][i].position - joints[1][i].position) / 2e-3f;
            v.linearVelocity = {lin.x, lin.y, lin.z};
            v.velocityFlags = XR_SPACE_VELOCITY_LINEAR_VALID_BIT;
        }
    }
    return lossOk(s);
}

// ---- XR_HTCX_vive_tracker_interaction ----

XrResult xrEnumerateViveTrackerPathsHTCX(XrInstance instance, uint32_t capacity, uint32_t* count, XrViveTrackerPathsHTCX* paths) {
    std::lock_guard lock(runtime().mutex);
    Instance* inst = nullptr;
    if (XrResult r = checkInstance(instance, inst); r != XR_SUCCESS) return r;
    if (capacity > 0 && paths)
        for (uint32_t i = 0; i < std::min<uint32_t>(capacity, static_cast<uint32_t>(inst->trackerPaths.size())); ++i)
            if (paths[i].type != XR_TYPE_VIVE_TRACKER_PATHS_HTCX) return XR_ERROR_VALIDATION_FAILURE;
    return twoCall(capacity, count, paths, static_cast<uint32_t>(inst->trackerPaths.size()),
                   [&](XrViveTrackerPathsHTCX& p, uint32_t i) {
                       p.persistentPath = inst->trackerPaths[i].persistentPath;
                       p.rolePath = inst->trackerPaths[i].rolePath;
                   });
}

}  // namespace posesynth::xrsim
