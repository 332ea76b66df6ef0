#pragma once
// What a `posesynth join` client shows (docs/network.md, "Self view" and "Jitter buffer"): the
// frame loop's network parts of a client (NetClientPump), and, for self_view = "local", the
// experiment's graph evaluated on the client (LocalView) with its own newest rig and the rigs the
// server relays. The self-view section rides at the end of the scene bundle (selfViewSection).
#include "posesynth/app/frame_stats.hpp"
#include "posesynth/app/session_parts.hpp"
#include "posesynth/config/experiment.hpp"
#include "posesynth/net/session.hpp"

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <ostream>
#include <span>
#include <string>
#include <vector>

namespace posesynth::app {

// What the server adds to every client's scene bundle for the self view: the experiment file's
// text (the client builds the same graph from it), the graph's rig names in rig order (the
// RigRelay's rig indices) and the [session] self_view.
struct SelfViewSection {
    config::SessionSpec::SelfView selfView = config::SessionSpec::SelfView::Local;
    std::string experimentFile;  // the server's path, for messages only
    std::string experimentText;
    std::vector<std::string> rigs;
};
// Appends the section to a scene bundle: its JSON, its length (u32, little-endian), "PSSV".
void appendSelfViewSection(std::vector<uint8_t>& bundle, const SelfViewSection& section);
// Splits a received bundle: the scene bundle before the section, and the section (none when the
// bundle has none or it is unreadable: the client then shows the server's Poses).
std::span<const uint8_t> splitSelfViewSection(std::span<const uint8_t> bundle, std::optional<SelfViewSection>& out);

// The experiment's whole graph on the client, matched to the scene's Poses by name.
class LocalView {
public:
    // Fails (with the reason) when the text does not load here (a plugin converter, a file it
    // reads) or its Poses or rigs do not match the scene's.
    static core::Result<std::unique_ptr<LocalView>> create(const SelfViewSection& section,
                                                           const config::Experiment& scene, const std::string& ownUser);
    // The client's own user's rig index (none: its user feeds no converter).
    std::optional<size_t> ownRig() const { return ownRig_; }
    size_t rigCount() const { return experiment_->graph.rigCount(); }
    const std::string& rigName(size_t i) const { return experiment_->graph.rigName(i); }
    void setOwnRig(const core::RigSample& sample);
    // The server's parameter changes (its state when joining, then every change), applied here too.
    void applyParams(const net::Params& params, std::ostream& err);
    // A user left with on_leave = "rest" or "hide": its bodies go back to rest, as on the server.
    void restPoses(std::span<const size_t> scenePoses);
    // Evaluates with the own rig and the relay's rigs (those it carries; the others keep their
    // last) and writes every Pose into the scene's graph `shown`. Allocates nothing.
    void evaluate(core::Graph& shown, const core::EvalContext& context, const net::RigRelay* relay);
    // The same with a rig per rig index (null: that rig keeps its last), as the pump picks them
    // from the client's rig buffers (net::Client::relayedRig).
    void evaluate(core::Graph& shown, const core::EvalContext& context, std::span<const net::RigMessage* const> rigs);

private:
    void evaluateWithOwn(core::Graph& shown, const core::EvalContext& context);
    std::unique_ptr<config::Experiment> experiment_;
    std::unique_ptr<core::ParameterPath> path_;
    std::vector<size_t> poseOf_;  // scene Pose -> local Pose
    std::optional<size_t> ownRig_;
    bool haveOwn_ = false;
    core::Rig own_;
};

struct ClientViewOptions {
    bool lockstep = false;
    // Simulated headset in fixed-step time (join --headless without --realtime): there is no
    // display deadline, so a lockstep frame waits for its tick (up to 10 s) instead of one period.
    bool fixedStep = false;
    double tickRateHz = 90.0;
};

class NetClientPump final : public FrameSync, public PoseSupplier, public PoseVisibility, public SessionReport {
public:
    NetClientPump(net::Client& client, const config::Experiment& scene, ClientViewOptions options, std::ostream& out,
                  std::ostream& err);
    // The Poses of each user (to hide them when the user leaves with on_leave = "hide").
    void setUserPoses(const config::Experiment& scene, const std::map<std::string, std::vector<std::string>>& poses);
    // self_view = "local": the graph evaluated here. Null (or never called): the server's Poses.
    void setLocalView(std::unique_ptr<LocalView> view, std::vector<std::string> rigNames, const std::string& ownUser);
    // The server's rig names without a local view (self_view = "server"): per-user Pose ages.
    void setRigNames(std::vector<std::string> rigNames, const std::string& ownUser);
    // The client's own rig, every frame (before fillPoses).
    void ownRig(const core::RigSample& sample);
    bool localView() const { return local_ != nullptr; }
    uint64_t lockstepMisses() const { return client_.lockstepMisses(); }

    void pump(int64_t deadlineNs) override;
    bool fillPoses(core::Graph& graph, const core::SampleRequest& request) override;
    bool poseHidden(size_t pose) const override { return pose < hidden_.size() && hidden_[pose]; }
    bool wantsExit(std::string& reason) override;
    void summarize(std::ostream& out, nlohmann::json& network) override;

private:
    void fillLockstep(core::Graph& graph, const core::SampleRequest& request);
    void fillStreaming(core::Graph& graph, const core::SampleRequest& request);
    void recordRelayAges(const net::RigRelay* relay, int64_t displayNs);
    void recordPartnerRigs(int64_t displayNs);
    void summarizeAges(std::ostream& out, nlohmann::json& network);
    void summarizeRigBuffers(std::ostream& out, nlohmann::json& network);

    net::Client& client_;
    ClientViewOptions options_;
    std::ostream& out_;
    std::ostream& err_;
    std::vector<core::Pose> scratch_;
    std::vector<core::Pose*> ptrs_;
    std::vector<uint8_t> hidden_;
    std::map<std::string, std::vector<size_t>> userPoses_;
    std::unique_ptr<LocalView> local_;
    std::vector<std::string> rigNames_;
    std::optional<size_t> ownRigIndex_;
    core::RigSample own_;
    bool haveOwn_ = false;
    LogHistogram ages_;                                // the oldest rig of the shown tick -> display (as before)
    LogHistogram ownMotion_;                           // the client's own rig -> display
    std::vector<LogHistogram> partnerAges_;            // per rig: its sample -> display
    std::vector<LogHistogram> rigBuffers_;             // per rig (local view): its rig buffer's depth each frame
    std::vector<const net::RigMessage*> partnerRigs_;  // per rig (local view): this frame's
    LogHistogram jitterDepth_;                         // the jitter buffer's depth each frame
    uint64_t paramBatches_ = 0;
    bool wasConnected_ = true;
    bool everConnected_ = true;
    bool lockstepStalled_ = false;
    bool lockstepEnded_ = false;
    int64_t missingSinceNs_ = 0;  // lockstep: the first frame of a run of misses
    int64_t startNs_ = net::monotonicNs();
};

}  // namespace posesynth::app
