#pragma once
// A flat panel placed in the scene and drawn in the eye views (and the spectator): the study
// runner's instruction texts and questionnaire items, shown to the participant in the headset.
// The study runner (runtime/app) fills it each frame; the renderer only draws what it is given
// (Renderer::setHeadsetPanel). Interaction (which option a pointer ray hits) is a pure function
// of this description: hitHeadsetPanel below.
#include <glm/gtc/quaternion.hpp>
#include <glm/vec2.hpp>
#include <glm/vec3.hpp>

#include <optional>
#include <string>
#include <vector>

namespace posesynth::render {

struct HeadsetPanel {
    enum class Kind {
        Message,  // title + body text only (instructions, breaks, "wait for the experimenter")
        Choices,  // a row of options (Likert points, single choice): `options`, one highlighted
        Slider,   // a visual-analogue line with anchor labels at its ends, a marker at `value`
        Number,   // a number being entered: `body` holds the digits typed so far
    };
    bool visible = false;
    Kind kind = Kind::Message;
    // Stage space: the panel's centre, orientation (its +Z faces the viewer) and size in metres.
    glm::vec3 center{0.0f, 1.5f, -1.0f};
    glm::quat orientation{1.0f, 0.0f, 0.0f, 0.0f};
    glm::vec2 sizeMetres{0.9f, 0.5f};
    std::string title;                 // e.g. "Question 2 of 5"
    std::string body;                  // the instruction or the item's wording (UTF-8, wrapped)
    std::vector<std::string> options;  // Choices: one label per option; Slider: the two anchors
    int highlighted = -1;              // Choices: the option under the pointer / thumbstick, -1 none
    float value = -1.0f;               // Slider: 0..1, negative = not set yet
    std::string footer;                // e.g. "Trigger to confirm"
    // Stage space: where the controller's pointer ray meets the panel (hitHeadsetPanel's point),
    // drawn as a dot on the panel; none, or a point off the panel, draws no dot.
    std::optional<glm::vec3> pointerHit;
};

// Where a ray meets a visible panel's front side.
struct HeadsetPanelHit {
    glm::vec3 point{0.0f};  // stage space
    float distance = 0.0f;  // from the ray's origin, in metres
    glm::vec2 uv{0.0f};     // on the panel: (0,0) its top left corner, (1,1) its bottom right
    int option = -1;        // Choices: the option box under the ray, -1 between / outside the boxes
    // Slider: the value (0..1, clamped at the line's ends) when the ray is within the slider's row.
    std::optional<float> sliderValue;
};

// The ray (origin, direction; need not be unit) against the panel: none when the panel is not
// visible, the ray is parallel to it, comes from behind it, or meets its plane behind the origin
// or outside the rectangle. Uses the same layout as the renderer draws (option boxes, slider line).
std::optional<HeadsetPanelHit> hitHeadsetPanel(const HeadsetPanel& panel, glm::vec3 rayOrigin, glm::vec3 rayDirection);

}  // namespace posesynth::render
