#pragma once
// [study]: a whole study protocol in the experiment file (docs/experiment-format.md#study):
// named conditions (run-time parameter values), blocks of trials with start and end rules,
// questionnaires, and how the trials of a block are ordered for a participant. Read after the
// graph is built, so that every condition is checked against the parameters the graph declares.

#include "posesynth/core/graph.hpp"
#include "posesynth/core/parameters.hpp"
#include "posesynth/tomlread/reader.hpp"

#include <cstdint>
#include <string>
#include <vector>

namespace posesynth::config {

// A condition: the parameter changes that make it, applied as one batch at a trial's first frame.
struct StudyCondition {
    std::string name;
    std::vector<core::ParameterChange> changes;  // wildcards already expanded, in file order
    tomlread::SourceLocation where;
};

// Controller buttons a rule can wait for (either controller's press counts).
enum class StudyButton { Invalid = 0, Trigger = 1, Grip = 2, Primary = 3, Secondary = 4 };
const char* studyButtonName(StudyButton button);

// How a trial starts ("delay S", "button NAME", "api") or ends ("duration S", "button NAME", "api").
struct StudyRule {
    enum class Kind { Invalid = 0, Delay = 1, Duration = 2, Button = 3, Api = 4 };
    Kind kind = Kind::Invalid;
    double seconds = 0.0;
    StudyButton button = StudyButton::Invalid;
    std::string text() const;  // as the file writes it: "delay 0.5", "button trigger", "api"
};

struct StudyItem {
    enum class Kind { Invalid = 0, Likert = 1, Vas = 2, Choice = 3, Number = 4 };
    Kind kind = Kind::Invalid;
    std::string id;    // the answers.csv `item` column
    std::string text;  // the wording shown to the participant
    int points = 0;    // likert: 5 or 7
    // likert: two labels (the ends) or one per point; vas: the two ends; choice: the options.
    std::vector<std::string> labels;
    double min = 0.0, max = 100.0, start = 0.0, step = 1.0;  // number: range, first value, thumbstick step
    tomlread::SourceLocation where;
};
const char* studyItemKindName(StudyItem::Kind kind);

struct StudyQuestionnaire {
    std::string name;
    std::string title;  // shown above every item; default: the name
    std::vector<StudyItem> items;
    tomlread::SourceLocation where;
};

struct StudyTrial {
    enum class Kind { Invalid = 0, Trial = 1, Break = 2, Calibration = 3 };
    Kind kind = Kind::Trial;
    std::string condition;                    // Trial: one of the study's conditions; empty for breaks and calibration
    std::string instruction;                  // shown before the trial starts (breaks and calibration: during them)
    StudyRule start;                          // default: "button trigger"
    StudyRule end;                            // default: Trial "duration 10"; Break and Calibration "button trigger"
    std::vector<std::string> questionnaires;  // after the trial, in this order
    tomlread::SourceLocation where;
};
const char* studyTrialKindName(StudyTrial::Kind kind);

struct StudyBlock {
    std::string name;
    std::vector<StudyTrial> trials;           // `repeat` already expanded
    std::vector<std::string> questionnaires;  // after the block's last trial
    tomlread::SourceLocation where;
};

struct StudySpec {
    enum class Ordering { Invalid = 0, Fixed = 1, Random = 2, Latin = 3 };
    bool present = false;  // the file has a [study] table
    Ordering ordering = Ordering::Fixed;
    std::vector<StudyCondition> conditions;
    std::vector<StudyQuestionnaire> questionnaires;
    std::vector<StudyBlock> blocks;
    tomlread::SourceLocation where;

    const StudyCondition* condition(const std::string& name) const;
    const StudyQuestionnaire* questionnaire(const std::string& name) const;
};
const char* studyOrderingName(StudySpec::Ordering ordering);

// Reads root["study"] (absent: present = false). Every problem is an error in `diagnostics` at
// its field; the parameters of conditions are checked against `graph`'s converters.
StudySpec readStudySection(const tomlread::Node& root, const core::Graph& graph, tomlread::Diagnostics& diagnostics);

}  // namespace posesynth::config
