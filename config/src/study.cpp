// [study] of an experiment file (docs/experiment-format.md#study): conditions checked against the
// graph's declared parameters, questionnaires, blocks of trials and the ordering, each problem
// reported at its field.
#include "posesynth/config/study.hpp"

#include <algorithm>
#include <map>
#include <sstream>

namespace posesynth::config {

using tomlread::checkNumber;
using tomlread::checkWhole;
using tomlread::Diagnostics;
using tomlread::Fields;
using tomlread::formatNumber;
using tomlread::Node;
using tomlread::quotedList;

const char* studyButtonName(StudyButton button) {
    switch (button) {
        case StudyButton::Trigger:
            return "trigger";
        case StudyButton::Grip:
            return "grip";
        case StudyButton::Primary:
            return "primary";
        case StudyButton::Secondary:
            return "secondary";
        case StudyButton::Invalid:
            break;
    }
    return "invalid";
}

std::string StudyRule::text() const {
    switch (kind) {
        case Kind::Delay:
            return "delay " + formatNumber(seconds);
        case Kind::Duration:
            return "duration " + formatNumber(seconds);
        case Kind::Button:
            return std::string("button ") + studyButtonName(button);
        case Kind::Api:
            return "api";
        case Kind::Invalid:
            break;
    }
    return "invalid";
}

const char* studyItemKindName(StudyItem::Kind kind) {
    switch (kind) {
        case StudyItem::Kind::Likert:
            return "likert";
        case StudyItem::Kind::Vas:
            return "vas";
        case StudyItem::Kind::Choice:
            return "choice";
        case StudyItem::Kind::Number:
            return "number";
        case StudyItem::Kind::Invalid:
            break;
    }
    return "invalid";
}

const char* studyTrialKindName(StudyTrial::Kind kind) {
    switch (kind) {
        case StudyTrial::Kind::Trial:
            return "trial";
        case StudyTrial::Kind::Break:
            return "break";
        case StudyTrial::Kind::Calibration:
            return "calibration";
        case StudyTrial::Kind::Invalid:
            break;
    }
    return "invalid";
}

const char* studyOrderingName(StudySpec::Ordering ordering) {
    switch (ordering) {
        case StudySpec::Ordering::Fixed:
            return "fixed";
        case StudySpec::Ordering::Random:
            return "random";
        case StudySpec::Ordering::Latin:
            return "latin";
        case StudySpec::Ordering::Invalid:
            break;
    }
    return "invalid";
}

const StudyCondition* StudySpec::condition(const std::string& name) const {
    for (const StudyCondition& c : conditions)
        if (c.name == name) return &c;
    return nullptr;
}

const StudyQuestionnaire* StudySpec::questionnaire(const std::string& name) const {
    for (const StudyQuestionnaire& q : questionnaires)
        if (q.name == name) return &q;
    return nullptr;
}

namespace {

constexpr double kMaxSeconds = 1e6;
constexpr int kMaxRepeat = 1000;

class StudyReader {
public:
    StudyReader(const core::Graph& graph, Diagnostics& d) : graph_(graph), d_(d) {}

    StudySpec read(const Node& study) {
        spec_.present = true;
        spec_.where = study.location();
        if (!study.isTable()) {
            d_.error(study.location(), "[study] must be a table, found " + study.typeName());
            return std::move(spec_);
        }
        Fields f(study, "[study]", d_);
        f.known({"ordering", "conditions", "questionnaires", "blocks"});
        readOrdering(f);
        readConditions(study["conditions"]);
        readQuestionnaires(study["questionnaires"]);
        readBlocks(study["blocks"]);
        if (spec_.ordering == StudySpec::Ordering::Latin) checkLatin(study["ordering"]);
        return std::move(spec_);
    }

private:
    void readOrdering(Fields& f) {
        const std::string ordering = f.string("ordering", "fixed");
        if (ordering == "fixed")
            spec_.ordering = StudySpec::Ordering::Fixed;
        else if (ordering == "random")
            spec_.ordering = StudySpec::Ordering::Random;
        else if (ordering == "latin")
            spec_.ordering = StudySpec::Ordering::Latin;
        else
            f.error(f["ordering"], "unknown ordering '" + ordering + "'",
                    "\"fixed\" (file order), \"random\" (seeded by the participant id) or \"latin\" (balanced Latin "
                    "square)");
    }

    // ---- conditions ----------------------------------------------------------------------------
    void readConditions(const Node& table) {
        if (!table.exists()) return;
        if (!table.isTable()) {
            d_.error(table.location(),
                     "[study] 'conditions' must be a table of named conditions, found " + table.typeName(),
                     "[study.conditions.NAME] CONVERTER = { PARAMETER = VALUE, enabled = true }");
            return;
        }
        for (const std::string& name : table.keys()) {
            StudyCondition c;
            c.name = name;
            c.where = table.keyLocation(name);
            const Node body = table[name];
            if (!body.isTable()) {
                d_.error(body.location(), "condition '" + name + "' must be a table, found " + body.typeName());
                continue;
            }
            for (const std::string& conv : body.keys()) readConverterValues(c, conv, body[conv]);
            spec_.conditions.push_back(std::move(c));
        }
    }

    const core::Converter* converterNamed(const std::string& name) const {
        for (size_t i = 0; i < graph_.converterCount(); ++i)
            if (graph_.converter(i).name() == name) return &graph_.converter(i);
        return nullptr;
    }

    std::vector<std::string> converterNames() const {
        std::vector<std::string> out;
        for (size_t i = 0; i < graph_.converterCount(); ++i) out.push_back(graph_.converter(i).name());
        return out;
    }

    void readConverterValues(StudyCondition& c, const std::string& conv, const Node& values) {
        const std::string who = "condition '" + c.name + "'";
        const core::Converter* converter = converterNamed(conv);
        if (!converter) {
            d_.error(values.location(), who + " sets converter '" + conv + "', which is not declared",
                     "converters: " + quotedList(converterNames()));
            return;
        }
        if (!values.isTable()) {
            d_.error(values.location(), who + ": '" + conv + "' must be a table, found " + values.typeName(),
                     conv + " = { PARAMETER = VALUE, enabled = true }");
            return;
        }
        const std::vector<core::ParameterInfo> declared = converter->parameters();
        for (const std::string& key : values.keys()) {
            const Node v = values[key];
            if (key == "enabled") {
                if (const auto on = v.asBool())
                    c.changes.push_back({core::ParameterChange::Kind::Enable, conv, {}, *on ? 1.0 : 0.0});
                else
                    d_.error(v.location(),
                             who + ": '" + conv + ".enabled' must be true or false, found " + v.typeName());
                continue;
            }
            readParameter(c, *converter, declared, key, v);
        }
    }

    // `key` is a parameter name, or a prefix ending in '*' that sets every parameter it matches.
    void readParameter(StudyCondition& c, const core::Converter& converter,
                       const std::vector<core::ParameterInfo>& declared, const std::string& key, const Node& v) {
        const std::string who = "condition '" + c.name + "'";
        const bool wildcard = !key.empty() && key.back() == '*';
        const std::string prefix = wildcard ? key.substr(0, key.size() - 1) : key;
        std::vector<const core::ParameterInfo*> matched;
        for (const core::ParameterInfo& p : declared)
            if (p.name != core::kCalibrateParameter.name && (wildcard ? p.name.starts_with(prefix) : p.name == key))
                matched.push_back(&p);
        if (matched.empty()) {
            std::vector<std::string> names;
            for (const core::ParameterInfo& p : declared)
                if (p.name != core::kCalibrateParameter.name) names.push_back(p.name);
            d_.error(v.location(),
                     who + ": converter '" + converter.name() + "' has no parameter " +
                         (wildcard ? "matching '" : "'") + key + "'",
                     names.empty() ? "it declares no parameters; 'enabled = true/false' switches it"
                                   : "its parameters: " + quotedList(names) + ", or 'enabled'");
            return;
        }
        for (const core::ParameterInfo* p : matched) {
            std::string problem;
            const auto value = checkNumber(v, p->minValue, p->maxValue, problem);
            if (!value) {
                d_.error(v.location(), who + ": " + converter.name() + "." + p->name + " " + problem,
                         p->description.empty() ? std::string() : p->description);
                return;
            }
            c.changes.push_back({core::ParameterChange::Kind::Parameter, converter.name(), p->name, *value});
        }
    }

    // ---- questionnaires ------------------------------------------------------------------------
    void readQuestionnaires(const Node& table) {
        if (!table.exists()) return;
        if (!table.isTable()) {
            d_.error(table.location(),
                     "[study] 'questionnaires' must be a table of named questionnaires, found " + table.typeName());
            return;
        }
        for (const std::string& name : table.keys()) {
            const Node q = table[name];
            StudyQuestionnaire out;
            out.name = name;
            out.where = table.keyLocation(name);
            if (!q.isTable()) {
                d_.error(q.location(), "questionnaire '" + name + "' must be a table, found " + q.typeName());
                continue;
            }
            Fields f(q, "questionnaire '" + name + "'", d_);
            f.known({"title", "items"});
            out.title = f.string("title", name);
            const Node items = q["items"];
            if (!items.isArray() || items.size() == 0)
                d_.error(items.exists() ? items.location() : out.where, "questionnaire '" + name + "' has no items",
                         "items = [ { id = \"q1\", kind = \"likert\", points = 7, text = \"...\", labels = [\"no\", "
                         "\"yes\"] } ]");
            for (size_t i = 0; items.isArray() && i < items.size(); ++i) readItem(out, items.at(i), i);
            spec_.questionnaires.push_back(std::move(out));
        }
    }

    std::vector<std::string> strings(const Fields& f, const Node& n, const std::string& key) {
        std::vector<std::string> out;
        if (!n.exists()) return out;
        for (size_t i = 0; n.isArray() && i < n.size(); ++i)
            if (const auto s = n.at(i).asString()) out.push_back(*s);
        if (!n.isArray() || out.size() != n.size()) {
            d_.error(n.location(), f.who() + ": '" + key + "' must be a list of strings");
            out.clear();
        }
        return out;
    }

    void readItem(StudyQuestionnaire& q, const Node& node, size_t index) {
        StudyItem item;
        item.where = node.location();
        const std::string who = "questionnaire '" + q.name + "' item " + std::to_string(index + 1);
        if (!node.isTable()) {
            d_.error(node.location(), who + " must be a table, found " + node.typeName());
            return;
        }
        Fields f(node, who, d_);
        f.known({"id", "kind", "text", "points", "labels", "options", "min", "max", "start", "step"});
        item.id = f.string("id", "");
        if (item.id.empty()) f.error(node, "needs an 'id' (the answers.csv item column)", "id = \"agency1\"");
        for (const StudyItem& other : q.items)
            if (!item.id.empty() && other.id == item.id) f.error(node["id"], "id '" + item.id + "' is used twice");
        item.text = f.string("text", "");
        if (item.text.empty()) f.error(node, "needs a 'text' (what the participant reads)");
        const std::string kind = f.string("kind", "");
        static const std::vector<std::string> kinds{"likert", "vas", "choice", "number"};
        if (kind == "likert")
            item.kind = StudyItem::Kind::Likert;
        else if (kind == "vas")
            item.kind = StudyItem::Kind::Vas;
        else if (kind == "choice")
            item.kind = StudyItem::Kind::Choice;
        else if (kind == "number")
            item.kind = StudyItem::Kind::Number;
        else {
            f.error(node["kind"].exists() ? node["kind"] : node,
                    kind.empty() ? "has no scale (no 'kind')" : "unknown kind '" + kind + "'",
                    "kind = " + quotedList(kinds));
            return;
        }
        readScale(f, node, item);
        q.items.push_back(std::move(item));
    }

    void readScale(Fields& f, const Node& node, StudyItem& item) {
        item.labels = strings(f, node[item.kind == StudyItem::Kind::Choice ? "options" : "labels"],
                              item.kind == StudyItem::Kind::Choice ? "options" : "labels");
        const auto wrongField = [&](const char* key) {
            if (node[key].exists())
                f.error(node[key],
                        std::string("'") + key + "' is not read by a " + studyItemKindName(item.kind) + " item");
        };
        switch (item.kind) {
            case StudyItem::Kind::Likert: {
                std::string problem;
                const Node points = node["points"];
                const auto p = points.exists() ? checkWhole(points, 5, 7, problem) : std::nullopt;
                if (!p || (*p != 5 && *p != 7))
                    f.error(points.exists() ? points : node,
                            points.exists() ? "'points' must be 5 or 7" : "has no scale (no 'points')",
                            "points = 5 or points = 7");
                else
                    item.points = int(*p);
                if (item.labels.size() != 2 && (item.points == 0 || item.labels.size() != size_t(item.points)))
                    f.error(node["labels"].exists() ? node["labels"] : node,
                            "a likert item needs 'labels': the two anchors, or one per point",
                            "labels = [\"strongly disagree\", \"strongly agree\"]");
                wrongField("options");
                break;
            }
            case StudyItem::Kind::Vas:
                if (item.labels.size() != 2)
                    f.error(node["labels"].exists() ? node["labels"] : node,
                            "a vas item needs 'labels': its two anchors", "labels = [\"not at all\", \"completely\"]");
                wrongField("points");
                wrongField("options");
                break;
            case StudyItem::Kind::Choice:
                if (item.labels.size() < 2)
                    f.error(node["options"].exists() ? node["options"] : node,
                            "a choice item needs at least two 'options'");
                wrongField("points");
                wrongField("labels");
                break;
            case StudyItem::Kind::Number:
                item.min = f.number("min", 0.0, -1e9, 1e9);
                item.max = f.number("max", 100.0, -1e9, 1e9);
                item.step = f.number("step", 1.0, 1e-9, 1e9);
                item.start = f.number("start", item.min, -1e9, 1e9);
                if (item.max <= item.min)
                    f.error(node["max"].exists() ? node["max"] : node, "'max' must be above 'min'");
                else if (item.start < item.min || item.start > item.max)
                    f.error(node["start"], "'start' must lie in [min, max]");
                wrongField("points");
                wrongField("labels");
                wrongField("options");
                break;
            case StudyItem::Kind::Invalid:
                break;
        }
    }

    // ---- blocks and trials ---------------------------------------------------------------------
    void readBlocks(const Node& blocks) {
        if (!blocks.exists() || !blocks.isArray() || blocks.size() == 0) {
            d_.error(blocks.exists() ? blocks.location() : spec_.where, "[study] has no blocks",
                     "[[study.blocks]] name = \"B1\" trials = [ { condition = \"...\" } ]");
            return;
        }
        for (size_t b = 0; b < blocks.size(); ++b) readBlock(blocks.at(b), b);
    }

    std::vector<std::string> questionnaireList(Fields& f, const Node& n) {
        std::vector<std::string> out = strings(f, n, "questionnaires");
        for (const std::string& q : out)
            if (!spec_.questionnaire(q)) {
                std::vector<std::string> names;
                for (const StudyQuestionnaire& known : spec_.questionnaires) names.push_back(known.name);
                f.error(n, "unknown questionnaire '" + q + "'",
                        names.empty() ? "declare it as [study.questionnaires." + q + "]"
                                      : "questionnaires: " + quotedList(names));
            }
        return out;
    }

    void readBlock(const Node& node, size_t index) {
        StudyBlock block;
        block.where = node.location();
        block.name = "block" + std::to_string(index + 1);
        if (!node.isTable()) {
            d_.error(node.location(), "[[study.blocks]] " + std::to_string(index + 1) + " must be a table");
            return;
        }
        Fields f(node, "block " + std::to_string(index + 1), d_);
        f.known({"name", "trials", "questionnaires"});
        block.name = f.string("name", block.name);
        block.questionnaires = questionnaireList(f, node["questionnaires"]);
        const Node trials = node["trials"];
        if (!trials.isArray() || trials.size() == 0) {
            d_.error(trials.exists() ? trials.location() : node.location(), "block '" + block.name + "' has no trials",
                     "trials = [ { condition = \"...\", instruction = \"...\", end = \"duration 30\" } ]");
        }
        for (size_t t = 0; trials.isArray() && t < trials.size(); ++t) readTrial(block, trials.at(t), t);
        spec_.blocks.push_back(std::move(block));
    }

    void readTrial(StudyBlock& block, const Node& node, size_t index) {
        const std::string who = "block '" + block.name + "' trial " + std::to_string(index + 1);
        if (!node.isTable()) {
            d_.error(node.location(), who + " must be a table, found " + node.typeName());
            return;
        }
        Fields f(node, who, d_);
        f.known({"kind", "condition", "instruction", "start", "end", "questionnaires", "repeat"});
        StudyTrial trial;
        trial.where = node.location();
        const std::string kind = f.string("kind", "trial");
        if (kind == "trial")
            trial.kind = StudyTrial::Kind::Trial;
        else if (kind == "break")
            trial.kind = StudyTrial::Kind::Break;
        else if (kind == "calibration")
            trial.kind = StudyTrial::Kind::Calibration;
        else
            f.error(node["kind"], "unknown kind '" + kind + "'", "kind = \"trial\", \"break\" or \"calibration\"");
        trial.condition = f.string("condition", "");
        if (trial.kind == StudyTrial::Kind::Trial) {
            if (trial.condition.empty())
                f.error(node, "needs a 'condition'");
            else if (!spec_.condition(trial.condition)) {
                std::vector<std::string> names;
                for (const StudyCondition& c : spec_.conditions) names.push_back(c.name);
                f.error(node["condition"], "unknown condition '" + trial.condition + "'",
                        names.empty() ? "declare it as [study.conditions." + trial.condition + "]"
                                      : "conditions: " + quotedList(names));
            }
        } else if (!trial.condition.empty()) {
            f.error(node["condition"], "a " + kind + " has no condition (the parameters stay as they are)");
        }
        trial.instruction = f.string("instruction", "");
        trial.start = rule(f, node["start"], true, {StudyRule::Kind::Button, 0.0, StudyButton::Trigger});
        const StudyRule defaultEnd = trial.kind == StudyTrial::Kind::Trial
                                         ? StudyRule{StudyRule::Kind::Duration, 10.0, StudyButton::Invalid}
                                         : StudyRule{StudyRule::Kind::Button, 0.0, StudyButton::Trigger};
        trial.end = rule(f, node["end"], false, defaultEnd);
        trial.questionnaires = questionnaireList(f, node["questionnaires"]);
        int64_t repeat = 1;
        if (const Node r = node["repeat"]; r.exists()) {
            std::string problem;
            if (const auto n = checkWhole(r, 1, kMaxRepeat, problem))
                repeat = *n;
            else
                f.error(r, "'repeat' " + problem);
        }
        for (int64_t i = 0; i < repeat; ++i) block.trials.push_back(trial);
    }

    StudyRule rule(Fields& f, const Node& n, bool start, StudyRule fallback) {
        if (!n.exists()) return fallback;
        const char* timed = start ? "delay" : "duration";
        const std::string forms =
            std::string("\"") + timed + " SECONDS\", \"button trigger|grip|primary|secondary\" or \"api\"";
        const auto text = n.asString();
        if (!text) {
            f.error(n, std::string("'") + (start ? "start" : "end") + "' must be a string, found " + n.typeName(),
                    forms);
            return fallback;
        }
        std::istringstream in(*text);
        std::string word, arg, extra;
        in >> word >> arg >> extra;
        StudyRule r;
        if (word == timed && !arg.empty() && extra.empty()) {
            char* end = nullptr;
            const double s = std::strtod(arg.c_str(), &end);
            if (end && *end == '\0' && s >= 0.0 && s <= kMaxSeconds)
                return {start ? StudyRule::Kind::Delay : StudyRule::Kind::Duration, s, {}};
        } else if (word == "button" && extra.empty()) {
            for (StudyButton b :
                 {StudyButton::Trigger, StudyButton::Grip, StudyButton::Primary, StudyButton::Secondary})
                if (arg == studyButtonName(b)) return {StudyRule::Kind::Button, 0.0, b};
        } else if (word == "api" && arg.empty()) {
            return {StudyRule::Kind::Api, 0.0, {}};
        }
        f.error(n, std::string("'") + (start ? "start" : "end") + "' cannot be '" + *text + "'",
                forms + " (seconds in [0, 1e6])");
        return fallback;
    }

    // A balanced Latin square orders the study's conditions: every block with trials must hold
    // each of them equally often.
    void checkLatin(const Node& at) {
        const size_t n = spec_.conditions.size();
        if (n < 2) {
            d_.error(at.location(),
                     "ordering = \"latin\" needs at least two conditions, the study has " + std::to_string(n),
                     "use ordering = \"fixed\"");
            return;
        }
        for (const StudyBlock& block : spec_.blocks) {
            std::map<std::string, size_t> count;
            size_t trials = 0;
            for (const StudyTrial& t : block.trials)
                if (t.kind == StudyTrial::Kind::Trial) ++count[t.condition], ++trials;
            if (trials == 0) continue;
            bool even = count.size() == n;
            for (const auto& [name, k] : count) even = even && k * n == trials;
            if (even) continue;
            std::string have;
            for (const StudyCondition& c : spec_.conditions)
                have += (have.empty() ? "" : ", ") + c.name + " x" + std::to_string(count[c.name]);
            d_.error(block.where,
                     "block '" + block.name + "' does not fit a Latin square over the " + std::to_string(n) +
                         " conditions: it has " + have,
                     "with ordering = \"latin\" every block holds each condition equally often (repeat = N)");
        }
    }

    const core::Graph& graph_;
    Diagnostics& d_;
    StudySpec spec_;
};

}  // namespace

StudySpec readStudySection(const Node& root, const core::Graph& graph, Diagnostics& diagnostics) {
    const Node study = root["study"];
    if (!study.exists()) return {};
    return StudyReader(graph, diagnostics).read(study);
}

}  // namespace posesynth::config
