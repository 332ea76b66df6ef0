#pragma once
// The headset panel drawn on the CPU into an RGBA8 (sRGB) image, with Dear ImGui's font atlas
// (the default font, ProggyClean, baked at 2x, 3x and 4x its design size so that it stays crisp) and
// the layout of headset_panel_layout.hpp. Run only when the panel's content changes.
#include "posesynth/render/headset_panel.hpp"

#include <cstdint>
#include <memory>

namespace posesynth::render {

struct PanelFonts;  // the ImGui font atlas (headset_panel_raster.cpp)

class PanelRaster {
public:
    PanelRaster();  // builds the font atlas; ok() says whether it could
    ~PanelRaster();
    PanelRaster(const PanelRaster&) = delete;
    PanelRaster& operator=(const PanelRaster&) = delete;
    bool ok() const;
    // Draws the panel into `rgba` (panel_layout::kTexels square, 4 bytes a texel, rows top down):
    // the part of panel_layout::texelExtent(panel.sizeMetres); the rest gets the border colour.
    void draw(const HeadsetPanel& panel, uint8_t* rgba) const;

private:
    std::unique_ptr<PanelFonts> fonts_;
};

}  // namespace posesynth::render
