// Parameter values are recorded and answered as they were set (issue 20): a float parameter set
// to 0.7 or 0.89 (from the API as a double, from the panel as the float the slider holds) reads
// "0.7" / "0.89" in params.csv and in the control API's answers, never the float widened to a
// double (0.699999988079071, 0.8899999856948853).
#include "posesynth/app/control.hpp"
#include "posesynth/app/recording.hpp"
#include "posesynth/core/mixer.hpp"
#include "study_test_support.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <atomic>
#include <chrono>
#include <sstream>
#include <thread>

using namespace posesynth;
using namespace study_test;

namespace {

// The params.csv rows of `converter`.`name`, as text.
std::vector<std::string> rowsOf(const std::string& csv, const std::string& converter, const std::string& name) {
    std::vector<std::string> rows;
    std::istringstream in(csv);
    std::string line;
    while (std::getline(in, line))
        if (line.find("," + converter + "," + name + ",") != std::string::npos) rows.push_back(line);
    return rows;
}

}  // namespace

TEST(ValuesAsSet, RecordedAsTheShortestTextOfTheParametersType) {
    const fs::path dir = workDir("values_as_set");
    app::RunOptions o;
    o.file = writeExperiment(dir, 600.0).string();
    o.frames = 40;
    o.recordFile = (dir / "rec").string();
    app::SessionParts parts;
    parts.input.needsXr = false;
    parts.onGraph = [](core::Graph&, core::ParameterPath& path) {
        using K = core::ParameterChange::Kind;
        // As the API sends it (a double) and as the panel does (its slider's float, widened).
        EXPECT_TRUE(path.submit({{K::Parameter, "mix", "weight/userA/Head", 0.7}}, 10, "api"));
        EXPECT_TRUE(path.submit({{K::Parameter, "mix", "weight/userA/Spine", double(0.89f)}}, 20, "panel"));
        // A double parameter keeps every digit it was given.
        EXPECT_TRUE(path.submit({{K::Parameter, "lag", "ms", 12.345678901234}}, 30, "api"));
    };
    std::ostringstream out, err;
    ASSERT_EQ(app::runSession(o, parts, out, err), app::kExitOk) << out.str() << err.str();
    const std::string csv = readFile(dir / "rec" / "params.csv");

    const auto head = rowsOf(csv, "mix", "weight/userA/Head");
    ASSERT_EQ(head.size(), 2u) << csv;  // the snapshot at the start, then the change
    EXPECT_NE(head[0].find(",snapshot,"), std::string::npos) << head[0];
    EXPECT_NE(head[0].find(",0.7,"), std::string::npos) << "the experiment's 0.7 snapshot: " << head[0];
    EXPECT_NE(head[1].find("10,api,"), std::string::npos) << head[1];
    EXPECT_NE(head[1].find(",0.7,"), std::string::npos) << head[1];
    const auto spine = rowsOf(csv, "mix", "weight/userA/Spine");
    ASSERT_EQ(spine.size(), 2u) << csv;
    EXPECT_NE(spine[1].find("20,panel,"), std::string::npos) << spine[1];
    EXPECT_NE(spine[1].find(",0.89,"), std::string::npos) << spine[1];
    const auto ms = rowsOf(csv, "lag", "ms");
    ASSERT_EQ(ms.size(), 2u) << csv;
    EXPECT_NE(ms[1].find(",12.345678901234,"), std::string::npos) << ms[1];
    EXPECT_EQ(csv.find("99999"), std::string::npos) << "a float widened to a double was written:\n" << csv;
}

namespace {

// The least a control server needs: the graph, its path and a frame thread that applies what is
// due and runs the server's jobs.
class Backend final : public app::ControlBackend {
public:
    explicit Backend(core::Graph& graph) : graph_(graph), path_(graph) {
        frameThread_ = std::thread([this] {
            while (!stop_) {
                path_.applyDue(frame_++);
                gate_.poll();
                std::this_thread::sleep_for(std::chrono::milliseconds(1));
            }
        });
    }
    ~Backend() override {
        stop_ = true;
        frameThread_.join();
    }
    core::ParameterPath& parameters() override { return path_; }
    core::Graph& graph() override { return graph_; }
    app::FrameGate& gate() override { return gate_; }
    const std::vector<std::string>& users() const override { return users_; }
    std::string experimentName() const override { return "values"; }
    uint64_t frame() const override { return frame_; }
    double time() const override { return 0.0; }
    void markEvent(const std::string&, const std::string&) override {}
    core::Result<nlohmann::json> recording(const std::string&, const std::string&) override {
        return core::Status::error("no recording here");
    }
    // Waits until the changes queued so far were applied.
    void settle() {
        while (path_.pending() > 0) std::this_thread::sleep_for(std::chrono::milliseconds(1));
        gate_.run([] {}, std::chrono::milliseconds(2000));
    }

private:
    core::Graph& graph_;
    core::ParameterPath path_;
    app::FrameGate gate_;
    std::vector<std::string> users_;
    std::atomic<uint64_t> frame_{0};
    std::atomic<bool> stop_{false};
    std::thread frameThread_;
};

core::Graph mixGraph() {
    auto layout = core::humanoidLayout();
    std::vector<core::PoseDecl> poses{{"userA", layout}, {"userB", layout}, {"fused", layout}};
    std::vector<std::unique_ptr<core::Converter>> converters;
    converters.push_back(std::make_unique<core::PoseMixer>("mix", std::vector<std::string>{"userA", "userB"}, "fused"));
    auto built = core::Graph::build(std::move(poses), std::move(converters));
    EXPECT_TRUE(std::holds_alternative<core::Graph>(built));
    return std::move(std::get<core::Graph>(built));
}

}  // namespace

TEST(ValuesAsSet, ControlApiAnswersTheValueThatWasSet) {
    core::Graph graph = mixGraph();
    Backend backend(graph);
    auto server = app::ControlServer::start({0, "token", std::chrono::milliseconds(2000)}, backend);
    ASSERT_TRUE(server) << server.message();
    bool authed = true;
    auto call = [&](const std::string& method, const nlohmann::json& params) {
        return server.value()->handle(
            nlohmann::json{{"jsonrpc", "2.0"}, {"id", 1}, {"method", method}, {"params", params}}.dump(), authed);
    };
    const std::string set = call("weights.set", {{"converter", "mix"}, {"weights", {{"userA", 0.7}, {"userB", 0.89}}}});
    ASSERT_NE(set.find("\"queued\":true"), std::string::npos) << set;
    // As the panel sends it: the slider's float.
    ASSERT_TRUE(backend.parameters().submit(
        {{core::ParameterChange::Kind::Parameter, "mix", "weight/userB/Head", double(0.3f)}}, std::nullopt, "panel"));
    backend.settle();

    // The number each answer writes for a value (nlohmann::json writes a double's shortest text).
    const std::string weights = call("weights.get", {{"converter", "mix"}});
    const nlohmann::json w = nlohmann::json::parse(weights)["result"]["weights"];
    EXPECT_EQ(w["userA"]["Head"].dump(), "0.7") << weights;
    EXPECT_EQ(w["userA"]["Spine"].dump(), "0.7") << weights;
    EXPECT_EQ(w["userB"]["Spine"].dump(), "0.89") << weights;
    EXPECT_EQ(w["userB"]["Head"].dump(), "0.3") << weights;
    EXPECT_EQ(weights.find("9999"), std::string::npos) << weights;
    const std::string one = call("parameters.get", {{"converter", "mix"}, {"name", "weight/userB/Spine"}});
    EXPECT_EQ(nlohmann::json::parse(one)["result"]["values"]["weight/userB/Spine"].dump(), "0.89") << one;
    const std::string list = call("converters.list", nlohmann::json::object());
    EXPECT_NE(list.find("\"name\":\"weight/userA/Spine\",\"value\":0.7}"), std::string::npos) << list;
    EXPECT_EQ(list.find("9999"), std::string::npos) << list;
}
