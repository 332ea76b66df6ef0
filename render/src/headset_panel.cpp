// hitHeadsetPanel: a pointer ray against the participant's panel (pure; no GPU, no font).
#include "headset_panel_layout.hpp"

#include <glm/geometric.hpp>

namespace posesynth::render {

std::optional<HeadsetPanelHit> hitHeadsetPanel(const HeadsetPanel& panel, glm::vec3 rayOrigin, glm::vec3 rayDirection) {
    if (!panel.visible || !(panel.sizeMetres.x > 0.0f) || !(panel.sizeMetres.y > 0.0f)) return std::nullopt;
    const float length = glm::length(rayDirection);
    if (!(length > 1e-9f)) return std::nullopt;
    const glm::vec3 dir = rayDirection / length;
    const glm::quat q = glm::normalize(panel.orientation);
    const glm::vec3 normal = q * glm::vec3(0.0f, 0.0f, 1.0f);
    const glm::vec3 right = q * glm::vec3(1.0f, 0.0f, 0.0f);
    const glm::vec3 up = q * glm::vec3(0.0f, 1.0f, 0.0f);
    const float facing = glm::dot(dir, normal);
    if (!(facing < -1e-6f)) return std::nullopt;  // parallel, or towards the panel's back
    const float t = glm::dot(panel.center - rayOrigin, normal) / facing;
    if (!(t >= 0.0f)) return std::nullopt;  // the panel is behind the ray's origin
    HeadsetPanelHit hit;
    hit.point = rayOrigin + t * dir;
    hit.distance = t;
    const glm::vec3 local = hit.point - panel.center;
    hit.uv = {0.5f + glm::dot(local, right) / panel.sizeMetres.x, 0.5f - glm::dot(local, up) / panel.sizeMetres.y};
    if (hit.uv.x < 0.0f || hit.uv.x > 1.0f || hit.uv.y < 0.0f || hit.uv.y > 1.0f) return std::nullopt;
    if (panel.kind == HeadsetPanel::Kind::Choices) {
        const int n = int(panel.options.size());
        for (int i = 0; i < n; ++i)
            if (panel_layout::optionBox(n, i).contains(hit.uv)) hit.option = i;
    } else if (panel.kind == HeadsetPanel::Kind::Slider && panel_layout::sliderRow().contains(hit.uv)) {
        hit.sliderValue = panel_layout::sliderValueAt(hit.uv.x);
    }
    return hit;
}

}  // namespace posesynth::render
