// The study section of the control panel (panel_study.hpp).
#include "posesynth/app/panel_study.hpp"

#include <imgui.h>

namespace posesynth::app {

void drawStudySection(const PanelStudyView& v) {
    if (!v.active) return;
    if (!ImGui::CollapsingHeader("study", ImGuiTreeNodeFlags_DefaultOpen)) return;
    ImGui::Text("participant %s   %zu of %zu trials done", v.participant.c_str(), v.done, v.trials);
    if (v.trial == 0) {
        ImGui::Text("finished");
        return;
    }
    ImGui::Text("block %s   trial %zu of %zu   (%zu of %zu in all)", v.block.c_str(), v.trialInBlock, v.blockTrials,
                v.trial, v.trials);
    ImGui::Text("condition %s   %s%s", v.condition.c_str(), v.state, v.paused ? " (paused)" : "");
    if (v.timeLeft >= 0.0) ImGui::Text("time left %.1f s", v.timeLeft);
    if (!v.command) return;
    const bool waiting = v.state[0] == 'i';
    const bool running = v.state[0] == 'r';
    if (waiting && ImGui::Button("start##study")) v.command("start");
    if (waiting || running) ImGui::SameLine();
    if (running && ImGui::Button("end##study")) v.command("end");
    if (waiting || running) ImGui::SameLine();
    if (ImGui::Button(v.paused ? "unpause##study" : "pause##study")) v.command(v.paused ? "unpause" : "pause");
    ImGui::SameLine();
    if (ImGui::Button("repeat##study")) v.command("repeat");
    ImGui::SameLine();
    if (ImGui::Button("skip##study")) v.command("skip");
}

}  // namespace posesynth::app
