#pragma once
// `posesynth study`'s protocol in the frame loop (docs/study.md): a state machine advanced once a
// frame, before the parameter path applies what is due, so that a trial's condition (one batch
// through core::ParameterPath) is applied at the trial's first frame. Per trial:
//   instruction (in the headset panel) -> start rule -> running -> end rule -> its questionnaires'
//   items one by one -> the next trial not yet done.
// It reads the headset user's controllers (a rig observer), fills RunEnv::headsetPanel, marks
// trial events in the session recording and writes the session folder (study_session.hpp).
// Commands from the control API and the panel (start, end, pause, repeat, skip) are posted from
// any thread and taken at the next frame boundary.
#include "loop/run_env.hpp"
#include "posesynth/app/panel_study.hpp"
#include "study_session.hpp"

#include <nlohmann/json.hpp>

#include <array>
#include <atomic>
#include <string>
#include <vector>

namespace posesynth::app {

class StudyTools;
class Users;

enum class StudyCommand : uint8_t { None = 0, Start = 1, End = 2, Pause = 3, Unpause = 4, Repeat = 5, Skip = 6 };

class StudyRunner final : public RigObserver {
public:
    explicit StudyRunner(RunEnv& env) : env_(env) {}
    bool active() const { return env_.parts.study != nullptr; }
    // Observes the rigs; trial events go to `tools`' recording (null: none). No study: nothing.
    int setUp(Users& users, StudyTools* tools);
    // Frame thread, before ParameterPath::applyDue(now.frame).
    void step(const FrameTime& now);
    bool finished() const { return env_.parts.study && env_.parts.study->finished; }
    // The run is over: logs how it ended.
    void finish(const FrameTime& last);

    void observeRig(const core::SampleRequest& request, size_t user, std::string_view name,
                    const core::RigSample& sample) override;
    // Any thread: taken at the next frame. False when another command is still waiting.
    bool post(StudyCommand command);
    // The panel's study section, kept up to date on the frame thread.
    const PanelStudyView* view() const { return active() ? &view_ : nullptr; }
    // Frame thread (a control API job): "status", or a command's name (study.* methods).
    core::Result<nlohmann::json> control(const std::string& action);

private:
    enum class State { Instruction, Running, Questionnaire, Done };
    struct Input {
        bool trigger = false, grip = false, primary = false, secondary = false;
        int stick = 0;  // -1 left, +1 right (past the dead zone)
    };
    void beginTrial(const FrameTime& now);
    void startRunning(const FrameTime& now);
    void endRunning(const FrameTime& now, const char* how);
    void showItem(const FrameTime& now);
    void answerItem(const FrameTime& now);
    void completeTrial(const FrameTime& now, const char* how);
    void nextTrial(const FrameTime& now);
    void handleCommand(StudyCommand c, const FrameTime& now);
    void handleQuestionnaire(const FrameTime& now);
    bool pointAtItem();  // the controllers' pointer rays; true when the answer changed
    bool pressed(config::StudyButton button) const;
    void placePanel();
    void fillInstructionPanel();
    void fillItemPanel();
    void refreshView();
    void updateTimeLeft();  // the view's texts, at each transition
    void event(const FrameTime& now, const std::string& name, const std::string& detail = {});
    std::string trialFields() const;
    std::string answerFields() const;
    const config::PlannedTrial& current() const { return study().plan.trials[index_]; }
    StudySession& study() const { return *env_.parts.study; }

    RunEnv& env_;
    StudyTools* tools_ = nullptr;
    std::string fixed_;  // "participant,session" of every row
    std::atomic<uint8_t> posted_{0};
    // The headset user's controllers: this frame's and the previous frame's.
    Input now_, before_;
    core::Transform head_{};
    bool headValid_ = false;
    // The controllers' aim poses (0 left, 1 right) for the pointer ray.
    std::array<core::Transform, 2> aim_{};
    std::array<bool, 2> aimValid_{};
    int pointed_ = -1;  // the option / slider step the pointer was over last frame (-1: none)

    State state_ = State::Instruction;
    size_t index_ = 0;  // into the plan
    bool paused_ = false;
    bool begun_ = false;
    double stateSince_ = 0.0;  // experiment time the state began, shifted by pauses
    double pausedAt_ = 0.0;
    StudyTrialRecord record_;
    std::vector<StudyAnswer> answers_;
    std::vector<std::pair<const config::StudyQuestionnaire*, const config::StudyItem*>> items_;
    size_t item_ = 0;
    uint64_t itemFrame_ = 0;
    double itemTime_ = 0.0;
    int highlight_ = -1;  // choices: the option; vas: 0..100 in steps of 10 (or -1); number: touched
    double numberValue_ = 0.0;
    double lastTime_ = 0.0;
    PanelStudyView view_;
};

}  // namespace posesynth::app
