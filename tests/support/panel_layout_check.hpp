#pragma once
// Layout checks on the items a ControlPanel drew (ControlPanel::items()), shared by the headless
// layout test and the window test under Xvfb.
#include "posesynth/app/panel.hpp"

#include <algorithm>
#include <span>
#include <sstream>
#include <string>
#include <vector>

namespace posesynth::test {

inline std::string describe(const app::PanelItem& i) {
    std::ostringstream s;
    s << '\'' << i.what << "' [" << i.rect.x0 << ", " << i.rect.y0 << " .. " << i.rect.x1 << ", " << i.rect.y1
      << "] clip [" << i.clip.x0 << " .. " << i.clip.x1 << "]";
    return s.str();
}

// What is wrong with one frame's layout (empty: nothing): items cut by their clip rect or reaching
// out of the panel, and pairs of items that overlap.
inline std::vector<std::string> panelLayoutProblems(std::span<const app::PanelItem> items, float width) {
    std::vector<std::string> problems;
    constexpr float kSlack = 0.5f;  // rounding of ImGui's pixel positions
    for (const app::PanelItem& i : items) {
        if (!i.visible) continue;
        if (i.rect.x0 < i.clip.x0 - kSlack || i.rect.x1 > i.clip.x1 + kSlack)
            problems.push_back("clipped: " + describe(i));
        if (i.rect.x0 < -kSlack || i.rect.x1 > width + kSlack) problems.push_back("out of the panel: " + describe(i));
        if (!(i.rect.x1 > i.rect.x0) || !(i.rect.y1 > i.rect.y0)) problems.push_back("empty: " + describe(i));
    }
    for (size_t a = 0; a < items.size(); ++a)
        for (size_t b = a + 1; b < items.size(); ++b) {
            const app::PanelRect &p = items[a].rect, &q = items[b].rect;
            if (!items[a].visible || !items[b].visible) continue;
            const float w = std::min(p.x1, q.x1) - std::max(p.x0, q.x0);
            const float h = std::min(p.y1, q.y1) - std::max(p.y0, q.y0);
            if (w > kSlack && h > kSlack)
                problems.push_back("overlap: " + describe(items[a]) + " and " + describe(items[b]));
        }
    return problems;
}

}  // namespace posesynth::test
