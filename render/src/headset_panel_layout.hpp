#pragma once
// The headset panel's layout, in panel uv ((0,0) top left, (1,1) bottom right), shared by the
// CPU rasteriser (what is drawn where) and hitHeadsetPanel (what the pointer is over), so that
// the boxes a participant sees are the boxes the ray tests.
#include "posesynth/render/headset_panel.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace posesynth::render::panel_layout {

// The panel texture: its longer side is kTexels texels (the image is kTexels x kTexels; a panel
// uses the top left part that has its aspect ratio).
inline constexpr uint32_t kTexels = 1024;

struct Rect {
    float u0 = 0, v0 = 0, u1 = 0, v1 = 0;
    bool contains(glm::vec2 uv) const { return uv.x >= u0 && uv.x < u1 && uv.y >= v0 && uv.y < v1; }
};

// Texels the panel uses (width, height), from its size's aspect ratio.
inline glm::uvec2 texelExtent(glm::vec2 sizeMetres) {
    const float w = std::max(sizeMetres.x, 1e-6f), h = std::max(sizeMetres.y, 1e-6f);
    if (w >= h) return {kTexels, std::clamp(uint32_t(std::lround(float(kTexels) * h / w)), 16u, kTexels)};
    return {std::clamp(uint32_t(std::lround(float(kTexels) * w / h)), 16u, kTexels), kTexels};
}

inline constexpr float kMarginU = 0.04f;    // left and right margins
inline constexpr float kControlV0 = 0.56f;  // the row of options / the slider / the number box
inline constexpr float kControlV1 = 0.80f;
inline constexpr float kFooterV0 = 0.85f;     // the footer line starts here
inline constexpr float kOptionGapU = 0.015f;  // between option boxes

// Option box i of n (Choices).
inline Rect optionBox(int n, int i) {
    const float width = (1.0f - 2.0f * kMarginU - float(n - 1) * kOptionGapU) / float(std::max(n, 1));
    const float u0 = kMarginU + float(i) * (width + kOptionGapU);
    return {u0, kControlV0 + 0.02f, u0 + width, kControlV1};
}

// The slider's line: from (kSliderU0, kSliderV) to (kSliderU1, kSliderV); its row is the control
// row, where a ray gives a value.
inline constexpr float kSliderU0 = 0.12f;
inline constexpr float kSliderU1 = 0.88f;
inline constexpr float kSliderV = 0.64f;
inline Rect sliderRow() {
    return {0.0f, kControlV0, 1.0f, kControlV1};
}
inline float sliderValueAt(float u) {
    return std::clamp((u - kSliderU0) / (kSliderU1 - kSliderU0), 0.0f, 1.0f);
}

// The number box (Number).
inline Rect numberBox() {
    return {0.3f, kControlV0 + 0.02f, 0.7f, kControlV1};
}

// Where the body text ends (it is clipped there).
inline float bodyEndV(HeadsetPanel::Kind kind) {
    return kind == HeadsetPanel::Kind::Message ? kFooterV0 - 0.02f : kControlV0 - 0.01f;
}

}  // namespace posesynth::render::panel_layout
