#include "posesynth/core/graph.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <unordered_map>

namespace posesynth::core {

namespace {

std::string joinNames(const std::vector<std::string>& names) {
    std::string out;
    for (const std::string& n : names) out += (out.empty() ? "" : ", ") + n;
    return out;
}

// What two write masks share, in words.
std::string describeOverlap(const WriteMask& a, const WriteMask& b, const PoseLayout& layout) {
    if (a.anchor && b.anchor) return "the anchor";
    if (a.pelvis && b.pelvis) return "the pelvis offset";
    const int j = a.firstSharedJoint(b);
    const auto& group = layout.groups()[layout.groupOf(static_cast<size_t>(j))];
    return "group '" + group.label + "' (joint '" + layout.jointName(static_cast<size_t>(j)) + "')";
}

}  // namespace

// Graph::build in named steps, over the state they share. Each step adds what it finds wrong
// to `errors` and leaves the converters it could not place unbound, so later steps skip them.
struct Graph::Builder {
    Builder(Graph& g, std::vector<std::unique_ptr<Converter>>& convs)
        : graph(g),
          converters(convs),
          n(convs.size()),
          inputIdx(n),
          outputIdx(n, -1),
          bound(n, 0),
          dependents(n),
          done(n, 0) {}

    Graph& graph;
    std::vector<std::unique_ptr<Converter>>& converters;
    const size_t n;
    std::vector<GraphError> errors;
    std::unordered_map<std::string, size_t> poseIndex;
    std::vector<std::vector<size_t>> inputIdx;    // per converter: its input Poses
    std::vector<long> outputIdx;                  // per converter: its output Pose, -1 if undeclared
    std::vector<uint8_t> bound;                   // per converter
    std::vector<std::vector<size_t>> dependents;  // per converter: the converters reading its output
    std::vector<uint8_t> done;                    // per converter: ordered (or reported in a cycle)

    void declarePoses(std::vector<PoseDecl>& poses);
    void collectRigs();
    void bindConverters();
    // Resolves converter c's Pose names; false (errors added) if one is not declared.
    bool resolve(size_t c);
    void checkOverlaps();
    // Converter b depends on a when b reads a Pose that a writes; order_ gets them dependencies first.
    void order();
    // Whatever is bound and not ordered lies on or behind a cycle: report each cycle once.
    void reportCycles();
    void wire();
};

void Graph::Builder::declarePoses(std::vector<PoseDecl>& poses) {
    for (PoseDecl& decl : poses) {
        if (decl.name.empty()) {
            errors.push_back({"a Pose has an empty name", {}, {}});
            continue;
        }
        if (decl.name.find('/') != std::string::npos)
            errors.push_back({"Pose name '" + decl.name + "' contains '/', which parameter names reserve", {}, {decl.name}});
        if (!decl.layout) {
            errors.push_back({"Pose '" + decl.name + "' has no layout", {}, {decl.name}});
            continue;
        }
        if (!poseIndex.emplace(decl.name, graph.poses_.size()).second) {
            errors.push_back({"Pose '" + decl.name + "' is declared twice", {}, {decl.name}});
            continue;
        }
        graph.poseNames_.push_back(decl.name);
        graph.poses_.push_back(Pose::rest(decl.layout));
    }
}

void Graph::Builder::collectRigs() {
    for (const auto& conv : converters) {
        const std::string rig(conv->rigName());
        if (!rig.empty() && std::find(graph.rigNames_.begin(), graph.rigNames_.end(), rig) == graph.rigNames_.end())
            graph.rigNames_.push_back(rig);
    }
    graph.rigs_.assign(graph.rigNames_.size(), Rig{});
}

bool Graph::Builder::resolve(size_t c) {
    const Converter& conv = *converters[c];
    bool resolved = true;
    for (const std::string& in : conv.inputs()) {
        auto it = poseIndex.find(in);
        if (it == poseIndex.end()) {
            errors.push_back({"converter '" + conv.name() + "' reads Pose '" + in + "', which is not declared",
                              {conv.name()},
                              {in}});
            resolved = false;
        } else {
            inputIdx[c].push_back(it->second);
        }
    }
    auto out = poseIndex.find(conv.output());
    if (out == poseIndex.end()) {
        errors.push_back({"converter '" + conv.name() + "' writes Pose '" + conv.output() + "', which is not declared",
                          {conv.name()},
                          {conv.output()}});
        resolved = false;
    } else {
        outputIdx[c] = static_cast<long>(out->second);
    }
    return resolved;
}

void Graph::Builder::bindConverters() {
    std::unordered_map<std::string, size_t> converterIndex;
    for (size_t c = 0; c < n; ++c) {
        Converter& conv = *converters[c];
        if (conv.name().empty()) errors.push_back({"a converter has an empty name", {}, {}});
        else if (!converterIndex.emplace(conv.name(), c).second)
            errors.push_back({"converter name '" + conv.name() + "' is used twice", {conv.name()}, {}});
        if (!resolve(c)) continue;
        std::vector<LayoutPtr> layouts;
        for (size_t i : inputIdx[c]) layouts.push_back(graph.poses_[i].layout);
        BindContext context{layouts, graph.poses_[static_cast<size_t>(outputIdx[c])].layout, nullptr};
        if (!conv.rigName().empty()) context.rig = &graph.rigs_[*graph.findRig(conv.rigName())];
        if (Status s = conv.bind(context); !s) {
            std::vector<std::string> involved = conv.inputs();
            involved.push_back(conv.output());
            errors.push_back({s.message(), {conv.name()}, involved});
            continue;
        }
        bound[c] = 1;
    }
}

// Two writers of the same part of one Pose.
void Graph::Builder::checkOverlaps() {
    for (size_t a = 0; a < n; ++a) {
        if (!bound[a]) continue;
        for (size_t b = a + 1; b < n; ++b) {
            if (!bound[b] || outputIdx[a] != outputIdx[b]) continue;
            if (!converters[a]->writes().overlaps(converters[b]->writes())) continue;
            const Pose& target = graph.poses_[static_cast<size_t>(outputIdx[a])];
            errors.push_back({"converters '" + converters[a]->name() + "' and '" + converters[b]->name() +
                                  "' both write " +
                                  describeOverlap(converters[a]->writes(), converters[b]->writes(), *target.layout) +
                                  " of Pose '" + converters[a]->output() + "'",
                              {converters[b]->name(), converters[a]->name()},
                              {converters[a]->output()}});
        }
    }
}

void Graph::Builder::order() {
    std::vector<size_t> pending(n, 0);
    for (size_t b = 0; b < n; ++b) {
        if (!bound[b]) continue;
        for (size_t a = 0; a < n; ++a) {
            if (!bound[a]) continue;
            const auto& ins = inputIdx[b];
            if (std::find(ins.begin(), ins.end(), static_cast<size_t>(outputIdx[a])) == ins.end()) continue;
            dependents[a].push_back(b);
            ++pending[b];
        }
    }
    for (;;) {
        size_t next = n;
        for (size_t c = 0; c < n; ++c)
            if (bound[c] && !done[c] && pending[c] == 0) {
                next = c;
                break;
            }
        if (next == n) break;
        done[next] = 1;
        graph.order_.push_back(next);
        for (size_t d : dependents[next]) --pending[d];
    }
}

void Graph::Builder::reportCycles() {
    for (size_t start = 0; start < n; ++start) {
        if (!bound[start] || done[start]) continue;
        std::vector<size_t> path;
        std::vector<uint8_t> onPath(n, 0), visited(n, 0);
        std::vector<size_t> cycle;
        std::function<bool(size_t)> dfs = [&](size_t c) {
            visited[c] = onPath[c] = 1;
            path.push_back(c);
            for (size_t d : dependents[c]) {
                if (done[d]) continue;
                if (onPath[d]) {
                    cycle.assign(std::find(path.begin(), path.end(), d), path.end());
                    return true;
                }
                if (!visited[d] && dfs(d)) return true;
            }
            onPath[c] = 0;
            path.pop_back();
            return false;
        };
        if (!dfs(start)) continue;
        GraphError e;
        std::string text;
        for (size_t c : cycle) {
            text += "'" + converters[c]->name() + "' -> Pose '" + converters[c]->output() + "' -> ";
            e.converters.push_back(converters[c]->name());
            e.poses.push_back(converters[c]->output());
        }
        text += "'" + converters[cycle.front()]->name() + "'";
        e.message = "cycle: " + text;
        errors.push_back(std::move(e));
        for (size_t c : cycle) done[c] = 1;  // report each cycle once
    }
}

// The graph takes the converters and the per-converter input pointers and output indices.
void Graph::Builder::wire() {
    graph.converters_ = std::move(converters);
    graph.inputPtrs_.resize(n);
    graph.outputIndex_.resize(n);
    graph.written_.assign(graph.poses_.size(), 0);
    for (size_t c = 0; c < n; ++c) {
        for (size_t i : inputIdx[c]) graph.inputPtrs_[c].push_back(&graph.poses_[i]);
        graph.outputIndex_[c] = static_cast<size_t>(outputIdx[c]);
        graph.written_[graph.outputIndex_[c]] = 1;
    }
    graph.previous_ = graph.poses_;
}

std::variant<Graph, std::vector<GraphError>> Graph::build(std::vector<PoseDecl> poses,
                                                          std::vector<std::unique_ptr<Converter>> converters) {
    Graph graph;
    Builder b(graph, converters);
    b.declarePoses(poses);
    b.collectRigs();
    b.bindConverters();
    b.checkOverlaps();
    b.order();
    b.reportCycles();
    if (!b.errors.empty()) return std::move(b.errors);
    b.wire();
    return graph;
}

void Graph::evaluate(const EvalContext& context) {
    for (size_t c : order_) {
        Pose& out = poses_[outputIndex_[c]];
        converters_[c]->run(context, inputPtrs_[c], out);
        const SanitizeReport r = sanitizePose(out, previous_[outputIndex_[c]]);
        stats_.sanitizedValues += r.replaced + r.normalised;
    }
    for (size_t i = 0; i < poses_.size(); ++i) copyPoseValues(poses_[i], previous_[i]);
    ++stats_.frames;
}

void Graph::reset() {
    for (size_t i = 0; i < poses_.size(); ++i) {
        poses_[i] = Pose::rest(poses_[i].layout);
        previous_[i] = poses_[i];
    }
    for (auto& c : converters_) c->reset();
    stats_ = {};
}

std::optional<size_t> Graph::findPose(std::string_view name) const {
    for (size_t i = 0; i < poseNames_.size(); ++i)
        if (poseNames_[i] == name) return i;
    return std::nullopt;
}

Status Graph::setPose(size_t i, const Pose& value) {
    if (i >= poses_.size()) return Status::error("no Pose with index " + std::to_string(i));
    if (!value.layout || !value.layout->sameShape(*poses_[i].layout) || value.joints.size() != poses_[i].joints.size())
        return Status::error("Pose '" + poseNames_[i] + "' has layout '" + poses_[i].layout->name() +
                             "'; the value given has a different shape");
    copyPoseValues(value, poses_[i]);
    const SanitizeReport r = sanitizePose(poses_[i], previous_[i]);
    stats_.sanitizedValues += r.replaced + r.normalised;
    copyPoseValues(poses_[i], previous_[i]);
    return Status::ok();
}

std::optional<size_t> Graph::findRig(std::string_view name) const {
    for (size_t i = 0; i < rigNames_.size(); ++i)
        if (rigNames_[i] == name) return i;
    return std::nullopt;
}

void Graph::setRig(size_t i, const Rig& value) {
    Rig& rig = rigs_[i];
    rig = value;
    for (TrackedPose& p : rig.points) {
        const float len2 = glm::dot(p.pose.rotation, p.pose.rotation);
        if (!isFinite(p.pose.position)) p.positionValid = p.tracked = false;
        if (!isFinite(p.pose.rotation) || !(len2 > 1e-12f)) {
            p.orientationValid = p.tracked = false;
            p.pose.rotation = kIdentityQuat;
        } else {
            p.pose.rotation /= std::sqrt(len2);
        }
        if (!p.positionValid) p.pose.position = Vec3{0.0f};
    }
    for (HandJoints& hand : rig.hands)
        for (const Transform& j : hand.joints)
            if (!isFinite(j.position) || !isFinite(j.rotation)) hand.valid = false;
    if (!std::isfinite(rig.sampleTime)) rig.sampleTime = 0.0;
}

Converter* Graph::findConverter(std::string_view name) {
    for (auto& c : converters_)
        if (c->name() == name) return c.get();
    return nullptr;
}

std::string Graph::describeOrder() const {
    std::string out;
    size_t step = 1;
    for (size_t c : order_) {
        const Converter& conv = *converters_[c];
        out += std::to_string(step++) + ". " + conv.name() + " (" + std::string(conv.typeName()) + "): " +
               (conv.inputs().empty() ? std::string("(source)") : joinNames(conv.inputs())) + " -> " + conv.output() +
               (conv.enabled() ? "" : " [disabled]") + "\n";
    }
    return out;
}

std::vector<std::string> Graph::sourcePoses() const {
    std::vector<std::string> out;
    for (size_t i = 0; i < poses_.size(); ++i)
        if (!written_[i]) out.push_back(poseNames_[i]);
    return out;
}

}  // namespace posesynth::core
