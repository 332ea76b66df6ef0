// The self view's parts (net_client_view.hpp): the section the server appends to each scene
// bundle, and the experiment's graph evaluated on the client.
#include "posesynth/app/net_client_view.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>

namespace posesynth::app {

namespace {

constexpr uint8_t kSectionMagic[4] = {'P', 'S', 'S', 'V'};
constexpr size_t kMaxSectionBytes = 16u << 20;

}  // namespace

void appendSelfViewSection(std::vector<uint8_t>& bundle, const SelfViewSection& section) {
    const nlohmann::json j{
        {"self_view", section.selfView == config::SessionSpec::SelfView::Server ? "server" : "local"},
        {"experiment_file", section.experimentFile},
        {"experiment", section.experimentText},
        {"rigs", section.rigs}};
    const std::string text = j.dump();
    bundle.insert(bundle.end(), text.begin(), text.end());
    const uint32_t n = uint32_t(text.size());
    for (int i = 0; i < 4; ++i) bundle.push_back(uint8_t(n >> (8 * i)));
    bundle.insert(bundle.end(), kSectionMagic, kSectionMagic + 4);
}

std::span<const uint8_t> splitSelfViewSection(std::span<const uint8_t> bundle, std::optional<SelfViewSection>& out) {
    out.reset();
    if (bundle.size() < 8 || !std::equal(kSectionMagic, kSectionMagic + 4, bundle.end() - 4)) return bundle;
    uint32_t n = 0;
    for (int i = 0; i < 4; ++i) n |= uint32_t(bundle[bundle.size() - 8 + size_t(i)]) << (8 * i);
    if (n > kMaxSectionBytes || size_t(n) > bundle.size() - 8) return bundle;
    const size_t start = bundle.size() - 8 - n;
    const auto j = nlohmann::json::parse(bundle.begin() + ptrdiff_t(start), bundle.end() - 8, nullptr, false);
    if (j.is_discarded() || !j.is_object()) return bundle.first(start);
    SelfViewSection s;
    const auto str = [&](const char* key) {
        return j.contains(key) && j[key].is_string() ? j[key].get<std::string>() : std::string();
    };
    s.selfView =
        str("self_view") == "server" ? config::SessionSpec::SelfView::Server : config::SessionSpec::SelfView::Local;
    s.experimentFile = str("experiment_file");
    s.experimentText = str("experiment");
    if (j.contains("rigs") && j["rigs"].is_array())
        for (const auto& r : j["rigs"])
            if (r.is_string()) s.rigs.push_back(r.get<std::string>());
    out = std::move(s);
    return bundle.first(start);
}

core::Result<std::unique_ptr<LocalView>> LocalView::create(const SelfViewSection& section,
                                                           const config::Experiment& scene,
                                                           const std::string& ownUser) {
    if (section.experimentText.empty()) return core::Status::error("the server sent no experiment text");
    auto loaded = config::loadExperimentString(section.experimentText, section.experimentFile);
    if (!loaded.ok()) {
        std::string why = "the experiment does not load on this machine";
        for (const config::Diagnostic& d : loaded.diagnostics)
            if (d.severity == config::Diagnostic::Severity::Error) {
                why += ": " + d.format();
                break;
            }
        return core::Status::error(why);
    }
    auto view = std::unique_ptr<LocalView>(new LocalView());
    view->experiment_ = std::make_unique<config::Experiment>(std::move(*loaded.experiment));
    core::Graph& graph = view->experiment_->graph;
    if (graph.rigCount() != section.rigs.size())
        return core::Status::error("the experiment has " + std::to_string(graph.rigCount()) + " rigs here, " +
                                   std::to_string(section.rigs.size()) + " on the server");
    for (size_t r = 0; r < graph.rigCount(); ++r)
        if (graph.rigName(r) != section.rigs[r])
            return core::Status::error("rig " + std::to_string(r) + " is '" + graph.rigName(r) + "' here, '" +
                                       section.rigs[r] + "' on the server");
    for (size_t i = 0; i < scene.graph.poseCount(); ++i) {
        const auto p = graph.findPose(scene.graph.poseName(i));
        if (!p || !graph.pose(*p).layout->sameShape(*scene.graph.pose(i).layout))
            return core::Status::error("the scene's Pose '" + scene.graph.poseName(i) + "' is not the graph's");
        view->poseOf_.push_back(*p);
    }
    view->ownRig_ = graph.findRig(ownUser);
    view->path_ = std::make_unique<core::ParameterPath>(graph);
    return view;
}

void LocalView::setOwnRig(const core::RigSample& sample) {
    own_ = sample.rig;
    haveOwn_ = true;
}

void LocalView::applyParams(const net::Params& params, std::ostream& err) {
    if (params.changes.empty()) return;
    if (auto s = path_->submit(params.changes, std::nullopt, "server"); !s)
        err << "self view: a parameter change from the server does not apply here: " << s.message() << '\n';
}

void LocalView::restPoses(std::span<const size_t> scenePoses) {
    core::Graph& graph = experiment_->graph;
    for (size_t i : scenePoses)
        if (i < poseOf_.size()) graph.setPose(poseOf_[i], core::Pose::rest(graph.pose(poseOf_[i]).layout));
}

void LocalView::evaluate(core::Graph& shown, const core::EvalContext& context, const net::RigRelay* relay) {
    core::Graph& graph = experiment_->graph;
    if (relay)
        for (const net::RelayedRig& r : relay->rigs)
            if (r.rig && r.rigIndex < graph.rigCount() && (!ownRig_ || r.rigIndex != *ownRig_))
                graph.setRig(r.rigIndex, r.rig->rig);
    evaluateWithOwn(shown, context);
}

void LocalView::evaluate(core::Graph& shown, const core::EvalContext& context,
                         std::span<const net::RigMessage* const> rigs) {
    core::Graph& graph = experiment_->graph;
    for (size_t r = 0; r < rigs.size() && r < graph.rigCount(); ++r)
        if (rigs[r] && (!ownRig_ || r != *ownRig_)) graph.setRig(r, rigs[r]->rig);
    evaluateWithOwn(shown, context);
}

// The own rig of this frame over whatever the server relayed of it, then the graph.
void LocalView::evaluateWithOwn(core::Graph& shown, const core::EvalContext& context) {
    core::Graph& graph = experiment_->graph;
    path_->applyDue(context.frame);
    if (ownRig_ && haveOwn_) graph.setRig(*ownRig_, own_);
    graph.evaluate(context);
    for (size_t i = 0; i < poseOf_.size() && i < shown.poseCount(); ++i) shown.setPose(i, graph.pose(poseOf_[i]));
}

}  // namespace posesynth::app
