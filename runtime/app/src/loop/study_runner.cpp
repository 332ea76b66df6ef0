#include "loop/study_runner.hpp"

#include "loop/users.hpp"
#include "posesynth/app/pose_csv.hpp"
#include "study.hpp"

#include <nlohmann/json.hpp>

#include <charconv>
#include <cmath>
#include <iostream>
#include <optional>

namespace posesynth::app {

namespace {

using config::StudyItem;
using config::StudyRule;
using config::StudyTrial;

constexpr float kPress = 0.5f;     // trigger / grip value that counts as pressed
constexpr float kStickOn = 0.6f;   // thumbstick x past this is a push
constexpr float kStickOff = 0.3f;  // ... and back within this releases it
constexpr double kVasStep = 10.0;  // a push moves the slider this far (0..100)

std::string number(double v) {
    char buf[32];
    const auto r = std::to_chars(buf, buf + sizeof buf, v);
    return std::string(buf, r.ptr);
}

// "mix.weight/a/Spine=0.25;..." for trials.csv.
std::string parameterText(const config::StudyCondition* c) {
    if (!c) return {};
    std::string out;
    for (const core::ParameterChange& p : c->changes) {
        if (!out.empty()) out += ';';
        out += p.kind == core::ParameterChange::Kind::Enable ? p.converter + ".enabled=" + (p.value != 0.0 ? "1" : "0")
                                                             : p.converter + "." + p.name + "=" + number(p.value);
    }
    return out;
}

int optionCount(const StudyItem& item) {
    return item.kind == StudyItem::Kind::Likert ? item.points : int(item.labels.size());
}

}  // namespace

int StudyRunner::setUp(Users& users, StudyTools* tools) {
    if (!active()) return kExitOk;
    tools_ = tools;
    users.addObserver(this);
    fixed_ = csvField(study().participant) + "," + std::to_string(study().session);
    items_.reserve(64);
    answers_.reserve(64);
    index_ = 0;
    while (index_ < study().plan.trials.size() && study().files->done(index_)) ++index_;
    view_.command = [this](const char* action) { return bool(control(action)); };
    if (tools_) tools_->setStudyControl([this](const std::string& action) { return control(action); });
    refreshView();
    return kExitOk;
}

void StudyRunner::updateTimeLeft() {
    view_.timeLeft = -1.0;
    if (state_ != State::Running || current().trial->end.kind != StudyRule::Kind::Duration) return;
    view_.timeLeft = std::max(0.0, current().trial->end.seconds - ((paused_ ? pausedAt_ : lastTime_) - stateSince_));
}

void StudyRunner::observeRig(const core::SampleRequest&, size_t, std::string_view name, const core::RigSample& sample) {
    if (!active() || name != study().headsetUser) return;
    const core::Rig& rig = sample.rig;
    Input in;
    for (const core::ControllerInput& c : rig.controllers) {
        in.trigger = in.trigger || c.trigger >= kPress;
        in.grip = in.grip || c.grip >= kPress;
        in.primary = in.primary || c.primaryButton;
        in.secondary = in.secondary || c.secondaryButton;
    }
    // The stick with the larger push; a push holds until the stick comes back near the centre.
    const float x = std::fabs(rig.controllers[0].thumbstickX) > std::fabs(rig.controllers[1].thumbstickX)
                        ? rig.controllers[0].thumbstickX
                        : rig.controllers[1].thumbstickX;
    in.stick = x > kStickOn ? 1 : x < -kStickOn ? -1 : (std::fabs(x) > kStickOff ? now_.stick : 0);
    now_ = in;
    const core::TrackedPose& head = rig[core::BindPoint::Head];
    headValid_ = head.usable();
    if (headValid_) head_ = head.pose;
    const core::TrackedPose* aims[2] = {&rig[core::BindPoint::LeftAim], &rig[core::BindPoint::RightAim]};
    for (size_t h = 0; h < 2; ++h) {
        aimValid_[h] = aims[h]->usable();
        if (aimValid_[h]) aim_[h] = aims[h]->pose;
    }
}

bool StudyRunner::post(StudyCommand command) {
    uint8_t expected = 0;
    return posted_.compare_exchange_strong(expected, uint8_t(command));
}

bool StudyRunner::pressed(config::StudyButton b) const {
    switch (b) {
        case config::StudyButton::Trigger:
            return now_.trigger && !before_.trigger;
        case config::StudyButton::Grip:
            return now_.grip && !before_.grip;
        case config::StudyButton::Primary:
            return now_.primary && !before_.primary;
        case config::StudyButton::Secondary:
            return now_.secondary && !before_.secondary;
        case config::StudyButton::Invalid:
            break;
    }
    return false;
}

void StudyRunner::event(const FrameTime& now, const std::string& name, const std::string& detail) {
    const long plan = index_ < study().plan.trials.size() ? long(index_) : -1;
    study().files->writeEvent(fixed_, now.frame, now.experimentTime, name, plan, detail);
    if (tools_) {
        nlohmann::json payload = {{"participant", study().participant}, {"session", study().session}};
        if (plan >= 0) {
            payload["plan_index"] = plan;
            payload["block"] = study().spec->blocks[current().block].name;
            payload["trial"] = current().position + 1;
            payload["condition"] = current().trial->condition;
        }
        if (!detail.empty()) payload["detail"] = detail;
        tools_->markEvent("study." + name, payload.dump());
    }
}

void StudyRunner::step(const FrameTime& now) {
    if (!active() || study().finished) return;
    env_.headsetPanel.pointerHit.reset();  // the questionnaire's pointer ray sets it again
    lastTime_ = now.experimentTime;
    updateTimeLeft();
    if (const auto c = StudyCommand(posted_.exchange(0)); c != StudyCommand::None) handleCommand(c, now);
    if (state_ == State::Done || paused_) {
        before_ = now_;
        return;
    }
    if (index_ >= study().plan.trials.size()) {  // nothing (left) to run
        nextTrial(now);
        return;
    }
    if (!begun_) {
        begun_ = true;
        if (study().files->resumed())
            event(now, "resume", study().files->recordingName());
        else
            event(now, "session_start", study().files->recordingName());
        beginTrial(now);
    }
    const StudyTrial& trial = *current().trial;
    const double elapsed = now.experimentTime - stateSince_;
    if (state_ == State::Instruction) {
        const StudyRule& r = trial.start;
        if ((r.kind == StudyRule::Kind::Delay && elapsed >= r.seconds) ||
            (r.kind == StudyRule::Kind::Button && pressed(r.button)))
            startRunning(now);
    } else if (state_ == State::Running) {
        const StudyRule& r = trial.end;
        if (r.kind == StudyRule::Kind::Duration && elapsed >= r.seconds)
            endRunning(now, "duration");
        else if (r.kind == StudyRule::Kind::Button && pressed(r.button))
            endRunning(now, "button");
    } else if (state_ == State::Questionnaire) {
        handleQuestionnaire(now);
    }
    before_ = now_;
}

void StudyRunner::handleCommand(StudyCommand c, const FrameTime& now) {
    if (state_ == State::Done || !begun_) return;
    switch (c) {
        case StudyCommand::Start:
            if (!paused_ && state_ == State::Instruction) startRunning(now);
            break;
        case StudyCommand::End:
            if (!paused_ && state_ == State::Running) endRunning(now, "api");
            break;
        case StudyCommand::Pause:
            if (paused_) break;
            paused_ = true;
            pausedAt_ = now.experimentTime;
            env_.headsetPanel.visible = true;
            env_.headsetPanel.kind = render::HeadsetPanel::Kind::Message;
            env_.headsetPanel.title = "Paused";
            env_.headsetPanel.body = "Please wait for the experimenter.";
            env_.headsetPanel.footer.clear();
            placePanel();
            event(now, "pause");
            refreshView();
            break;
        case StudyCommand::Unpause:
            if (!paused_) break;
            paused_ = false;
            stateSince_ += now.experimentTime - pausedAt_;
            itemTime_ += now.experimentTime - pausedAt_;
            event(now, "unpause");
            refreshView();
            if (state_ == State::Questionnaire)
                fillItemPanel();
            else if (state_ == State::Instruction || current().trial->kind != StudyTrial::Kind::Trial)
                fillInstructionPanel();
            else
                env_.headsetPanel.visible = false;
            break;
        case StudyCommand::Repeat:
            paused_ = false;
            event(now, "repeat",
                  state_ == State::Instruction ? "instruction"
                  : state_ == State::Running   ? "running"
                                               : "questionnaire");
            beginTrial(now);  // the same trial again: nothing of the attempt is kept
            break;
        case StudyCommand::Skip:
            paused_ = false;
            if (state_ == State::Instruction) record_.startFrame = now.frame, record_.startTime = now.experimentTime;
            answers_.clear();
            event(now, "skip");
            completeTrial(now, "skipped");
            break;
        case StudyCommand::None:
            break;
    }
}

void StudyRunner::beginTrial(const FrameTime& now) {
    record_ = {};
    record_.planIndex = index_;
    answers_.clear();
    state_ = State::Instruction;
    stateSince_ = now.experimentTime;
    fillInstructionPanel();
    placePanel();
    event(now, "instruction", current().trial->start.text());
    refreshView();
}

void StudyRunner::startRunning(const FrameTime& now) {
    const config::PlannedTrial& p = current();
    record_.startFrame = now.frame;
    record_.startTime = now.experimentTime;
    state_ = State::Running;
    stateSince_ = now.experimentTime;
    if (p.trial->kind == StudyTrial::Kind::Trial) {
        const config::StudyCondition* c = study().spec->condition(p.trial->condition);
        if (c && !c->changes.empty())
            if (const core::Status s = env_.parameters->submit(c->changes, now.frame, "study"); !s)
                env_.err << "study: condition '" << c->name << "': " << s.message() << '\n';
        env_.headsetPanel.visible = false;
    } else {
        fillInstructionPanel();  // a break or calibration keeps its text up while it lasts
    }
    event(now, "start", p.trial->end.text());
    refreshView();
}

void StudyRunner::endRunning(const FrameTime& now, const char* how) {
    record_.endFrame = now.frame;
    record_.endTime = now.experimentTime;
    record_.ended = how;
    const StudyTrial& trial = *current().trial;
    if (trial.kind == StudyTrial::Kind::Calibration) {
        // The T-pose measurement of every converter that calibrates, through the one parameter path.
        std::vector<core::ParameterChange> batch;
        core::Graph& graph = env_.experiment->graph;
        for (size_t i = 0; i < graph.converterCount(); ++i) {
            core::ParameterChange c{core::ParameterChange::Kind::Parameter, graph.converter(i).name(),
                                    std::string(core::kCalibrateParameter.name), 1.0};
            if (env_.parameters->check(c)) batch.push_back(std::move(c));
        }
        if (!batch.empty()) (void)env_.parameters->submit(std::move(batch), now.frame, "study");
    }
    event(now, "end", how);
    items_.clear();
    for (const std::string& name : current().questionnaires)
        if (const config::StudyQuestionnaire* q = study().spec->questionnaire(name))
            for (const StudyItem& item : q->items) items_.push_back({q, &item});
    if (items_.empty()) {
        completeTrial(now, how);
        return;
    }
    state_ = State::Questionnaire;
    item_ = 0;
    showItem(now);
    refreshView();
}

void StudyRunner::completeTrial(const FrameTime& now, const char* how) {
    if (record_.ended.empty() || std::string(how) == "skipped") {
        record_.ended = how;
        record_.endFrame = now.frame;
        record_.endTime = now.experimentTime;
    }
    study().files->writeTrial(fixed_, trialFields(), record_, answers_, answerFields());
    if (study().files->writeFailed()) env_.err << "study: cannot write to " << study().files->dir() << '\n';
    nextTrial(now);
}

void StudyRunner::nextTrial(const FrameTime& now) {
    while (index_ < study().plan.trials.size() && study().files->done(index_)) ++index_;
    if (index_ >= study().plan.trials.size()) {
        state_ = State::Done;
        study().finished = true;
        env_.headsetPanel.visible = true;
        env_.headsetPanel.kind = render::HeadsetPanel::Kind::Message;
        env_.headsetPanel.title = "Thank you";
        env_.headsetPanel.body = "The study is over.";
        env_.headsetPanel.footer.clear();
        event(now, "finished");
        refreshView();
        return;
    }
    beginTrial(now);
}

void StudyRunner::finish(const FrameTime& last) {
    if (!active() || study().finished) return;
    event(last, "stopped",
          state_ == State::Running         ? "running"
          : state_ == State::Questionnaire ? "questionnaire"
                                           : "instruction");
}

std::string StudyRunner::trialFields() const {
    const config::PlannedTrial& p = current();
    const config::StudyBlock& b = study().spec->blocks[p.block];
    return std::to_string(p.block + 1) + "," + csvField(b.name) + "," + std::to_string(p.position + 1) + "," +
           std::to_string(index_) + "," + config::studyTrialKindName(p.trial->kind) + "," +
           csvField(p.trial->condition) + "," + csvField(parameterText(study().spec->condition(p.trial->condition)));
}

std::string StudyRunner::answerFields() const {
    const config::PlannedTrial& p = current();
    const config::StudyBlock& b = study().spec->blocks[p.block];
    return std::to_string(p.block + 1) + "," + csvField(b.name) + "," + std::to_string(p.position + 1) + "," +
           std::to_string(index_) + "," + config::studyTrialKindName(p.trial->kind) + "," +
           csvField(p.trial->condition);
}

void StudyRunner::refreshView() {
    PanelStudyView& v = view_;
    const StudySession& s = study();
    v.active = true;
    v.participant = s.participant;
    v.trials = s.plan.trials.size();
    v.done = s.files->doneCount();
    v.paused = paused_;
    v.state = state_ == State::Done          ? "done"
              : state_ == State::Instruction ? "instruction"
              : state_ == State::Running     ? "running"
                                             : "questionnaire";
    v.timeLeft = -1.0;
    if (state_ == State::Done) {
        v.trial = 0;
        return;
    }
    const config::PlannedTrial& p = current();
    v.trial = index_ + 1;
    v.block = s.spec->blocks[p.block].name;
    v.trialInBlock = p.position + 1;
    v.blockTrials = s.spec->blocks[p.block].trials.size();
    v.condition =
        p.trial->kind == StudyTrial::Kind::Trial ? p.trial->condition : config::studyTrialKindName(p.trial->kind);
}

core::Result<nlohmann::json> StudyRunner::control(const std::string& action) {
    using R = core::Result<nlohmann::json>;
    static const std::pair<const char*, StudyCommand> kCommands[] = {
        {"start", StudyCommand::Start},     {"end", StudyCommand::End},       {"pause", StudyCommand::Pause},
        {"unpause", StudyCommand::Unpause}, {"repeat", StudyCommand::Repeat}, {"skip", StudyCommand::Skip}};
    nlohmann::json out = {
        {"participant", view_.participant},
        {"session", study().session},
        {"state", view_.state},
        {"paused", view_.paused},
        {"trial", view_.trial},
        {"trials", view_.trials},
        {"done", view_.done},
        {"block", view_.block},
        {"trial_in_block", view_.trialInBlock},
        {"block_trials", view_.blockTrials},
        {"condition", view_.condition},
        {"time_left", view_.timeLeft >= 0.0 ? nlohmann::json(view_.timeLeft) : nlohmann::json(nullptr)}};
    if (action == "status") return out;
    for (const auto& [name, command] : kCommands) {
        if (action != name) continue;
        if (state_ == State::Done) return R::failure("the study is finished");
        if (command == StudyCommand::Start && state_ != State::Instruction)
            return R::failure(std::string("no trial is waiting to start (state: ") + view_.state + ")");
        if (command == StudyCommand::End && state_ != State::Running)
            return R::failure(std::string("no trial is running (state: ") + view_.state + ")");
        if (!post(command)) return R::failure("another study command is still waiting for the next frame");
        out["accepted"] = name;
        return out;
    }
    return R::failure("unknown study method 'study." + action +
                      "' (study.status, study.start, study.end, study.pause, study.unpause, study.repeat, study.skip)");
}

// ---- questionnaires ------------------------------------------------------------------------------
// Thumbstick left/right moves the highlight (likert, choice), the slider (vas, steps of 10 on 0..100)
// or the number (its step); the first push only activates the item at its middle (likert, choice,
// vas) or its start value (number), and the trigger confirms an activated item.

void StudyRunner::showItem(const FrameTime& now) {
    itemFrame_ = now.frame;
    itemTime_ = now.experimentTime;
    highlight_ = -1;
    pointed_ = -1;
    const StudyItem& item = *items_[item_].second;
    numberValue_ = item.start;
    fillItemPanel();
    placePanel();
    event(now, "item", items_[item_].first->name + "/" + item.id);
}

void StudyRunner::handleQuestionnaire(const FrameTime& now) {
    const StudyItem& item = *items_[item_].second;
    const int push = now_.stick != before_.stick ? now_.stick : 0;
    if (push != 0) {
        if (highlight_ < 0) {
            highlight_ = item.kind == StudyItem::Kind::Vas      ? 50
                         : item.kind == StudyItem::Kind::Number ? 1
                                                                : optionCount(item) / 2;
        } else if (item.kind == StudyItem::Kind::Vas) {
            highlight_ = std::clamp(highlight_ + push * int(kVasStep), 0, 100);
        } else if (item.kind == StudyItem::Kind::Number) {
            numberValue_ = std::clamp(numberValue_ + push * item.step, item.min, item.max);
        } else {
            highlight_ = std::clamp(highlight_ + push, 0, optionCount(item) - 1);
        }
        fillItemPanel();
    }
    if (pointAtItem()) fillItemPanel();
    if (highlight_ >= 0 && pressed(config::StudyButton::Trigger)) answerItem(now);
}

// The pointer ray of the right controller's aim pose (else the left's) against the panel: the dot
// where it meets it; moving onto another option (or slider step) selects it, so the thumbstick can
// still move the answer while the pointer rests. The number item is answered with the thumbstick.
bool StudyRunner::pointAtItem() {
    render::HeadsetPanel& p = env_.headsetPanel;
    std::optional<render::HeadsetPanelHit> hit;
    for (const size_t h : {size_t(1), size_t(0)}) {
        if (!aimValid_[h]) continue;
        const glm::vec3 origin = aim_[h].position;
        hit = render::hitHeadsetPanel(p, origin, aim_[h].rotation * glm::vec3(0.0f, 0.0f, -1.0f));
        if (hit) break;
    }
    p.pointerHit.reset();
    if (!hit) {
        pointed_ = -1;
        return false;
    }
    p.pointerHit = hit->point;
    int over = -1;
    if (p.kind == render::HeadsetPanel::Kind::Choices)
        over = hit->option;
    else if (p.kind == render::HeadsetPanel::Kind::Slider && hit->sliderValue)
        over = int(std::lround(*hit->sliderValue * 100.0f));
    const bool moved = over >= 0 && over != pointed_ && over != highlight_;
    pointed_ = over;
    if (moved) highlight_ = over;
    return moved;
}

void StudyRunner::answerItem(const FrameTime& now) {
    const auto& [q, item] = items_[item_];
    StudyAnswer a;
    a.questionnaire = q->name;
    a.item = item->id;
    a.kind = config::studyItemKindName(item->kind);
    a.shownFrame = itemFrame_;
    a.answeredFrame = now.frame;
    a.responseSeconds = now.experimentTime - itemTime_;
    switch (item->kind) {
        case StudyItem::Kind::Likert:
        case StudyItem::Kind::Choice:
            a.value = highlight_ + 1;
            a.label = env_.headsetPanel.options[size_t(highlight_)];
            break;
        case StudyItem::Kind::Vas:
            a.value = highlight_;
            break;
        case StudyItem::Kind::Number:
            a.value = numberValue_;
            break;
        case StudyItem::Kind::Invalid:
            break;
    }
    event(now, "answer", q->name + "/" + item->id + "=" + number(a.value));
    answers_.push_back(std::move(a));
    if (++item_ < items_.size()) {
        showItem(now);
        return;
    }
    completeTrial(now, record_.ended.c_str());
}

void StudyRunner::fillItemPanel() {
    render::HeadsetPanel& p = env_.headsetPanel;
    const auto& [q, item] = items_[item_];
    p.visible = true;
    p.title = q->title + " (" + std::to_string(item_ + 1) + " of " + std::to_string(items_.size()) + ")";
    p.body = item->text;
    p.options.clear();
    p.highlighted = -1;
    p.value = -1.0f;
    p.footer = highlight_ < 0 ? "Point at an answer or push the thumbstick"
                              : "Trigger to confirm (point or thumbstick left/right to change)";
    switch (item->kind) {
        case StudyItem::Kind::Likert:
            p.kind = render::HeadsetPanel::Kind::Choices;
            for (int i = 0; i < item->points; ++i)
                p.options.push_back(item->labels.size() == size_t(item->points)
                                        ? std::to_string(i + 1) + " " + item->labels[size_t(i)]
                                        : std::to_string(i + 1));
            if (item->labels.size() == 2)
                p.footer = "1 = " + item->labels[0] + ", " + std::to_string(item->points) + " = " + item->labels[1] +
                           ". " + p.footer;
            p.highlighted = highlight_;
            break;
        case StudyItem::Kind::Choice:
            p.kind = render::HeadsetPanel::Kind::Choices;
            p.options = item->labels;
            p.highlighted = highlight_;
            break;
        case StudyItem::Kind::Vas:
            p.kind = render::HeadsetPanel::Kind::Slider;
            p.options = item->labels;
            p.value = highlight_ < 0 ? -1.0f : float(highlight_) / 100.0f;
            break;
        case StudyItem::Kind::Number:
            p.kind = render::HeadsetPanel::Kind::Number;
            // The panel's contract: body holds the number being entered; the wording moves to the title.
            p.title += ": " + item->text;
            p.footer = highlight_ < 0 ? "Push the thumbstick to answer"
                                      : "Thumbstick left/right to change, trigger to confirm";
            p.body = highlight_ < 0 ? std::string() : number(numberValue_);
            break;
        case StudyItem::Kind::Invalid:
            break;
    }
}

void StudyRunner::fillInstructionPanel() {
    render::HeadsetPanel& p = env_.headsetPanel;
    const config::PlannedTrial& t = current();
    const config::StudyBlock& b = study().spec->blocks[t.block];
    p.visible = true;
    p.kind = render::HeadsetPanel::Kind::Message;
    p.options.clear();
    p.highlighted = -1;
    p.value = -1.0f;
    const char* what = t.trial->kind == StudyTrial::Kind::Break         ? "Break"
                       : t.trial->kind == StudyTrial::Kind::Calibration ? "Calibration"
                                                                        : "Trial";
    p.title = std::string(what) + " " + std::to_string(t.position + 1) + " of " + std::to_string(b.trials.size()) +
              " (" + b.name + ")";
    p.body = t.trial->instruction;
    const StudyRule& r = state_ == State::Running ? t.trial->end : t.trial->start;
    const std::string verb = state_ == State::Running ? "to go on" : "to start";
    p.footer = r.kind == StudyRule::Kind::Button
                   ? std::string("Press ") + config::studyButtonName(r.button) + " " + verb
               : r.kind == StudyRule::Kind::Api ? std::string("The experimenter will go on")
                                                : std::string();
}

// About 1 m in front of the head, at eye height, turned to face it (the panel's +Z toward the
// viewer), placed once when it appears so it does not follow every head movement.
void StudyRunner::placePanel() {
    render::HeadsetPanel& p = env_.headsetPanel;
    if (!headValid_) return;  // keep the default place
    core::Vec3 forward = head_.rotation * core::Vec3(0.0f, 0.0f, -1.0f);
    forward.y = 0.0f;
    const float len = std::sqrt(forward.x * forward.x + forward.z * forward.z);
    forward = len > 1e-3f ? forward / len : core::Vec3(0.0f, 0.0f, -1.0f);
    p.center = head_.position + forward * 1.0f;
    const float yaw = std::atan2(-forward.x, -forward.z);
    p.orientation = core::Quat(std::cos(yaw * 0.5f), 0.0f, std::sin(yaw * 0.5f), 0.0f);
}

}  // namespace posesynth::app
