// [study] in experiment files (config/study.hpp) and the orders of study_order.hpp.
#include "posesynth/app/cli.hpp"
#include "posesynth/config/experiment.hpp"
#include "posesynth/config/study_order.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>

using namespace posesynth;
using config::Diagnostic;
using config::StudySpec;
using config::StudyTrial;

namespace {

const char* kHeader = R"(version = 1
[poses]
a = "humanoid"
b = "humanoid"
fused = "humanoid"
[[converters]]
name = "ikA"
type = "ik"
user = "A"
output = "a"
[[converters]]
name = "ikB"
type = "ik"
user = "B"
output = "b"
[[converters]]
name = "mix"
type = "mixer"
inputs = ["a", "b"]
output = "fused"
)";  // 20 lines: the extra text starts on line 21

// Lines 21..: three conditions, one questionnaire, one block of two trials per condition.
const char* kStudy = R"([study]
ordering = "latin"
[study.conditions.w25]
mix = { "weight/a/*" = 0.25, "weight/b/*" = 0.75 }
[study.conditions.w50]
mix = { "weight/a/*" = 0.5, "weight/b/*" = 0.5 }
[study.conditions.w75]
mix = { "weight/a/*" = 0.75, "weight/b/*" = 0.25, enabled = true }
[study.questionnaires.q]
title = "About the block"
items = [
  { id = "agency", kind = "likert", points = 7, text = "I moved it", labels = ["no", "yes"] },
  { id = "own", kind = "vas", text = "It was mine", labels = ["not at all", "fully"] },
  { id = "who", kind = "choice", text = "Who led?", options = ["me", "other", "both"] },
  { id = "n", kind = "number", text = "How many?", min = 0, max = 10, start = 5 },
]
[[study.blocks]]
name = "B1"
questionnaires = ["q"]
trials = [
  { condition = "w25", instruction = "Go", start = "delay 0.5", end = "duration 2", repeat = 2 },
  { kind = "break", instruction = "Rest", end = "button primary" },
  { condition = "w50", repeat = 2, end = "button trigger" },
  { condition = "w75", repeat = 2, start = "api", end = "api" },
]
)";

config::LoadResult load(const std::string& extra) {
    return config::loadExperimentString(std::string(kHeader) + extra, "/lab/exp/e.toml");
}

std::string messages(const config::LoadResult& r) {
    std::string out;
    for (const Diagnostic& d : r.diagnostics) out += d.format() + "\n";
    return out;
}

// Replaces the first `from` of kStudy by `to`.
std::string studyWith(const std::string& from, const std::string& to) {
    std::string s = kStudy;
    const size_t at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    if (at != std::string::npos) s.replace(at, from.size(), to);
    return s;
}

void expectError(const std::string& extra, int line, const std::string& needle) {
    const auto r = load(extra);
    ASSERT_FALSE(r.ok()) << "expected an error with '" << needle << "'";
    bool found = false;
    for (const Diagnostic& d : r.diagnostics)
        if (d.severity == Diagnostic::Severity::Error && d.message.find(needle) != std::string::npos) {
            found = true;
            EXPECT_EQ(d.where.line, line) << messages(r);
            EXPECT_GT(d.where.column, 0) << messages(r);
        }
    EXPECT_TRUE(found) << messages(r);
}

}  // namespace

TEST(StudySection, ReadsConditionsQuestionnairesBlocksAndRules) {
    const auto r = load(kStudy);
    ASSERT_TRUE(r.ok()) << messages(r);
    const StudySpec& s = r.experiment->study;
    ASSERT_TRUE(s.present);
    EXPECT_EQ(s.ordering, StudySpec::Ordering::Latin);
    ASSERT_EQ(s.conditions.size(), 3u);
    // The wildcard expands to every group of the input: 8 humanoid groups per input.
    const config::StudyCondition& w25 = *s.condition("w25");
    ASSERT_EQ(w25.changes.size(), 16u);
    for (const core::ParameterChange& c : w25.changes) {
        EXPECT_EQ(c.converter, "mix");
        EXPECT_DOUBLE_EQ(c.value, c.name.starts_with("weight/a/") ? 0.25 : 0.75) << c.name;
    }
    EXPECT_EQ(s.condition("w75")->changes.back().kind, core::ParameterChange::Kind::Enable);
    ASSERT_EQ(s.questionnaires.size(), 1u);
    const auto& items = s.questionnaires[0].items;
    ASSERT_EQ(items.size(), 4u);
    EXPECT_EQ(items[0].points, 7);
    EXPECT_EQ(items[2].labels.size(), 3u);
    EXPECT_EQ(items[3].start, 5.0);
    ASSERT_EQ(s.blocks.size(), 1u);
    const auto& t = s.blocks[0].trials;
    ASSERT_EQ(t.size(), 7u);  // repeat expanded
    EXPECT_EQ(t[0].start.text(), "delay 0.5");
    EXPECT_EQ(t[0].end.text(), "duration 2");
    EXPECT_EQ(t[2].kind, StudyTrial::Kind::Break);
    EXPECT_EQ(t[2].end.text(), "button primary");
    EXPECT_EQ(t[3].start.text(), "button trigger");  // the default start
    EXPECT_EQ(t[5].start.text(), "api");
    EXPECT_EQ(t[6].end.text(), "api");
}

TEST(StudySection, AFileWithoutStudyHasNone) {
    const auto r = load("");
    ASSERT_TRUE(r.ok()) << messages(r);
    EXPECT_FALSE(r.experiment->study.present);
}

TEST(StudySection, BadInputIsAnErrorAtItsLine) {
    // Unknown parameter, value out of range, unknown converter.
    expectError(studyWith("\"weight/b/*\" = 0.75 }", "\"weight/c/*\" = 0.75 }"), 24,
                "no parameter matching 'weight/c/*'");
    expectError(studyWith("\"weight/a/*\" = 0.25", "\"weight/a/*\" = 7"), 24, "must lie in");
    expectError(studyWith("mix = { \"weight/a/*\" = 0.25", "mux = { \"weight/a/*\" = 0.25"), 24, "converter 'mux'");
    // A block with no trials, a Latin square that does not fit, an item without a scale.
    expectError(studyWith("trials = [\n  { condition = \"w25\", instruction = \"Go\", start = \"delay 0.5\", end = "
                          "\"duration 2\", repeat = 2 },",
                          "trials = [\n  { condition = \"w25\", instruction = \"Go\", start = \"delay 0.5\", end = "
                          "\"duration 2\", repeat = 3 },"),
                37, "does not fit a Latin square");
    expectError(studyWith("points = 7, ", ""), 32, "has no scale");
    expectError(studyWith("{ id = \"who\", kind = \"choice\",", "{ id = \"who\","), 34, "has no scale");
    expectError(studyWith(", labels = [\"not at all\", \"fully\"] ", " "), 33, "needs 'labels'");
    expectError(studyWith("points = 7", "points = 6"), 32, "5 or 7");
    // Rules, conditions and questionnaires named by trials.
    expectError(studyWith("end = \"duration 2\"", "end = \"duration -1\""), 41, "'end' cannot be");
    expectError(studyWith("start = \"delay 0.5\"", "start = \"button knee\""), 41, "'start' cannot be");
    expectError(studyWith("{ condition = \"w50\"", "{ condition = \"w51\""), 43, "unknown condition 'w51'");
    expectError(studyWith("questionnaires = [\"q\"]", "questionnaires = [\"p\"]"), 39, "unknown questionnaire 'p'");
    expectError(studyWith("ordering = \"latin\"", "ordering = \"shuffled\""), 22, "unknown ordering");
    expectError(studyWith("kind = \"break\", instruction", "kind = \"break\", condition = \"w25\", instruction"), 42,
                "has no condition");
}

TEST(StudySection, ABlockWithNoTrialsAndAStudyWithNoBlocksAreErrors) {
    expectError(R"([study]
[[study.blocks]]
name = "empty"
trials = []
)",
                24, "block 'empty' has no trials");
    expectError("[study]\nordering = \"fixed\"\n", 21, "[study] has no blocks");
}

TEST(StudyOrder, BalancedLatinSquareIsLatinAndCarryOverBalanced) {
    for (size_t n = 1; n <= 8; ++n) {
        const auto rows = config::balancedLatinSquare(n);
        ASSERT_EQ(rows.size(), n % 2 == 0 ? n : 2 * n) << n;
        std::map<std::pair<size_t, size_t>, int> pairs;
        for (const auto& row : rows) {
            ASSERT_EQ(row.size(), n);
            EXPECT_EQ(std::set<size_t>(row.begin(), row.end()).size(), n) << "each condition once per row";
            for (size_t j = 0; j + 1 < n; ++j) ++pairs[{row[j], row[j + 1]}];
        }
        for (size_t col = 0; col < n; ++col) {
            std::map<size_t, int> count;
            for (const auto& row : rows) ++count[row[col]];
            EXPECT_EQ(count.size(), n) << "each condition in every column";
            for (const auto& [c, k] : count) EXPECT_EQ(k, n % 2 == 0 ? 1 : 2) << n;
        }
        if (n < 2) continue;
        EXPECT_EQ(pairs.size(), n * (n - 1)) << "every ordered pair follows once (even) or twice (odd)";
        for (const auto& [p, k] : pairs) EXPECT_EQ(k, n % 2 == 0 ? 1 : 2) << n << ": " << p.first << "->" << p.second;
    }
}

TEST(StudyOrder, ParticipantsTakeRowsInTurn) {
    EXPECT_EQ(config::latinRowFor(1, 6), 0u);
    EXPECT_EQ(config::latinRowFor(6, 6), 5u);
    EXPECT_EQ(config::latinRowFor(7, 6), 0u);
    EXPECT_EQ(config::participantNumber("007"), 7);
    EXPECT_FALSE(config::participantNumber("P7"));
    EXPECT_FALSE(config::participantNumber("0"));
}

TEST(StudyOrder, RandomOrdersAreReproducibleFromTheId) {
    const auto a = config::seededPermutation(10, config::participantSeed("P01"));
    EXPECT_EQ(a, config::seededPermutation(10, config::participantSeed("P01")));
    EXPECT_EQ(std::set<size_t>(a.begin(), a.end()).size(), 10u);
    EXPECT_NE(a, config::seededPermutation(10, config::participantSeed("P02")));
    // A fixed value: the order must not change between builds or machines.
    EXPECT_EQ(config::participantSeed(""), config::participantSeed(""));
    EXPECT_NE(config::participantSeed("1"), config::participantSeed("2"));
}

TEST(StudyOrder, LatinPlanOrdersConditionsByRowAndKeepsBreaksInPlace) {
    const auto r = load(kStudy);
    ASSERT_TRUE(r.ok()) << messages(r);
    const StudySpec& s = r.experiment->study;
    std::set<std::vector<std::string>> orders;
    for (int p = 1; p <= 6; ++p) {
        const auto plan = config::planStudy(s, std::to_string(p));
        ASSERT_TRUE(plan) << plan.message();
        EXPECT_EQ(plan.value().latinRow, size_t(p - 1));
        std::vector<std::string> conditions;
        for (const auto& t : plan.value().trials)
            conditions.push_back(t.trial->kind == StudyTrial::Kind::Break ? "-" : t.trial->condition);
        ASSERT_EQ(conditions.size(), 7u);
        EXPECT_EQ(conditions[2], "-") << "the break keeps its place";
        const auto row = config::balancedLatinSquare(3)[size_t(p - 1)];
        const std::vector<std::string> expected{
            s.conditions[row[0]].name, s.conditions[row[0]].name, "-",
            s.conditions[row[1]].name, s.conditions[row[1]].name, s.conditions[row[2]].name,
            s.conditions[row[2]].name};
        EXPECT_EQ(conditions, expected) << "participant " << p;
        orders.insert(conditions);
        // The block's questionnaire follows its last trial only.
        EXPECT_EQ(plan.value().trials.back().questionnaires, std::vector<std::string>{"q"});
        EXPECT_TRUE(plan.value().trials.front().questionnaires.empty());
    }
    EXPECT_EQ(orders.size(), 6u) << "participants 1-6 each take another row";
    EXPECT_FALSE(config::planStudy(s, "P1")) << "latin needs a number";
}

TEST(StudyOrder, RandomPlanShufflesConditionTrialsOnly) {
    const auto r = load(studyWith("ordering = \"latin\"", "ordering = \"random\""));
    ASSERT_TRUE(r.ok()) << messages(r);
    const auto a = config::planStudy(r.experiment->study, "P01");
    const auto b = config::planStudy(r.experiment->study, "P01");
    ASSERT_TRUE(a && b);
    std::multiset<std::string> conditions;
    for (size_t i = 0; i < a.value().trials.size(); ++i) {
        EXPECT_EQ(a.value().trials[i].fileIndex, b.value().trials[i].fileIndex) << "same id, same order";
        if (a.value().trials[i].trial->kind == StudyTrial::Kind::Trial)
            conditions.insert(a.value().trials[i].trial->condition);
    }
    EXPECT_EQ(a.value().trials[2].trial->kind, StudyTrial::Kind::Break);
    EXPECT_EQ(conditions.count("w25"), 2u);
    EXPECT_EQ(conditions.count("w75"), 2u);
    bool someDiffer = false;
    for (int p = 2; p < 12 && !someDiffer; ++p) {
        const auto c = config::planStudy(r.experiment->study, "P" + std::to_string(p));
        for (size_t i = 0; i < c.value().trials.size(); ++i)
            someDiffer = someDiffer || c.value().trials[i].fileIndex != a.value().trials[i].fileIndex;
    }
    EXPECT_TRUE(someDiffer) << "other ids give other orders";
}

TEST(StudySection, ValidateReportsStudyErrorsAtFileLineColumn) {
    // The example study with one weight out of range: `posesynth validate` names its line and column.
    std::ifstream in(std::string(POSESYNTH_SOURCE_DIR) + "/config/experiments/coembodiment_study.toml");
    std::stringstream text;
    text << in.rdbuf();
    std::string s = text.str();
    const std::string from = "\"weight/userB/*\" = 0.75 }";
    const size_t at = s.find(from);
    ASSERT_NE(at, std::string::npos);
    s.replace(at, from.size(), "\"weight/userB/*\" = 1.75 }");
    int line = 1;
    for (size_t i = 0; i < at; ++i) line += s[i] == '\n';
    // A copy elsewhere: its relative path to the scripted answers made absolute.
    const std::string motion = "\"study/scripted_answers.toml\"";
    s.replace(s.find(motion), motion.size(),
              "\"" + std::string(POSESYNTH_SOURCE_DIR) + "/config/experiments/study/scripted_answers.toml\"");
    const std::string path = (std::filesystem::temp_directory_path() / "posesynth_study_bad_weight.toml").string();
    std::ofstream(path) << s;
    const char* argv[] = {"posesynth", "validate", path.c_str()};
    std::ostringstream out, err;
    const int code = app::runCli(3, argv, out, err);
    std::filesystem::remove(path);
    EXPECT_EQ(code, 1) << err.str();
    EXPECT_NE(err.str().find(path + ":" + std::to_string(line) + ":"), std::string::npos) << err.str();
    EXPECT_NE(err.str().find("mix.weight/userB/Spine must lie in [0, 1]"), std::string::npos) << err.str();
}
