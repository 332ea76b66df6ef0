// The headset panel's CPU rasteriser: rectangles and glyphs from Dear ImGui's font atlas, blended
// into an sRGB RGBA8 image (see headset_panel_raster.hpp). No ImGui context is needed: only an
// ImFontAtlas, which is independent of the experimenter window's UI.
#include "headset_panel_raster.hpp"

#include "headset_panel_layout.hpp"

#include <imgui.h>

#include <algorithm>
#include <cmath>
#include <string>

namespace posesynth::render {

struct PanelFonts {
    ImFontAtlas atlas;
    ImFont* small = nullptr;  // 26 px: footer, option labels too wide for `text`
    ImFont* text = nullptr;   // 39 px: body, option labels, slider anchors
    ImFont* large = nullptr;  // 52 px: title, the number being typed
    const unsigned char* alpha = nullptr;
    int width = 0, height = 0;
    bool ok = false;
};

namespace {

using panel_layout::kTexels;

struct Rgb {
    uint8_t r, g, b;
};
constexpr Rgb kBorder{92, 102, 122};
constexpr Rgb kBackground{24, 28, 36};
constexpr Rgb kTitle{246, 246, 246};
constexpr Rgb kBody{216, 221, 229};
constexpr Rgb kFooter{150, 160, 176};
constexpr Rgb kBox{52, 58, 72};
constexpr Rgb kBoxEdge{112, 122, 142};
constexpr Rgb kBoxText{232, 232, 232};
constexpr Rgb kHighlight{240, 170, 40};
constexpr Rgb kHighlightEdge{255, 224, 150};
constexpr Rgb kHighlightText{18, 18, 18};
constexpr Rgb kLine{200, 206, 216};

enum class Align { Left, Centre, Right };

// Pixel rectangle [x0, x1) x [y0, y1).
struct Box {
    int x0, y0, x1, y1;
};

class Canvas {
public:
    Canvas(uint8_t* rgba, const PanelFonts& fonts, int width, int height)
        : rgba_(rgba), fonts_(fonts), width_(width), height_(height) {}
    int width() const { return width_; }
    int height() const { return height_; }

    void fill(Box b, Rgb c) {
        b = clip(b, {0, 0, width_, height_});
        for (int y = b.y0; y < b.y1; ++y)
            for (int x = b.x0; x < b.x1; ++x) put(x, y, c);
    }
    void stroke(Box b, int t, Rgb c) {
        fill({b.x0, b.y0, b.x1, b.y0 + t}, c);
        fill({b.x0, b.y1 - t, b.x1, b.y1}, c);
        fill({b.x0, b.y0, b.x0 + t, b.y1}, c);
        fill({b.x1 - t, b.y0, b.x1, b.y1}, c);
    }

    // `text` wrapped at word boundaries (or inside a word too long for a line) into `area`, lines
    // that do not fit cut off; returns the lines laid out. With draw = false only counts them.
    int text(const ImFont& font, const std::string& str, Box area, Align align, Rgb ink, bool draw = true) {
        const char* p = str.data();
        const char* const end = p + str.size();
        const float lineHeight = std::ceil(font.FontSize * 1.08f);
        const float maxWidth = float(area.x1 - area.x0);
        int lines = 0;
        float y = float(area.y0);
        while (p < end && y + font.FontSize <= float(area.y1) + 0.5f) {
            const char* lineEnd = end;
            const char* next = end;
            const char* breakEnd = nullptr;
            const char* breakNext = nullptr;
            float width = 0.0f;
            for (const char* q = p; q < end;) {
                unsigned c = 0;
                const char* after = decodeUtf8(q, end, c);
                if (c == '\n') {
                    lineEnd = q;
                    next = after;
                    break;
                }
                const float advance = font.FindGlyph(ImWchar(glyphOf(c)))->AdvanceX;
                if (width + advance > maxWidth && q > p) {
                    lineEnd = breakEnd ? breakEnd : q;
                    next = breakEnd ? breakNext : q;
                    break;
                }
                if (glyphOf(c) == ' ') {
                    breakEnd = q;
                    breakNext = after;
                }
                width += advance;
                q = after;
            }
            if (draw) drawLine(font, p, lineEnd, area, y, align, ink);
            ++lines;
            y += lineHeight;
            p = next;
            while (p < end && *p == ' ') ++p;
        }
        return lines;
    }
    float lineHeight(const ImFont& font) const { return std::ceil(font.FontSize * 1.08f); }
    // Whether every word of `str` fits `width` (else text() breaks words inside).
    bool wordsFit(const ImFont& font, const std::string& str, float width) const {
        const char* p = str.data();
        const char* const end = p + str.size();
        while (p < end) {
            const char* word = p;
            while (p < end && *p != ' ' && *p != '\n') ++p;
            if (measure(font, word, p) > width) return false;
            if (p < end) ++p;
        }
        return true;
    }

private:
    static Box clip(Box b, Box to) {
        return {std::max(b.x0, to.x0), std::max(b.y0, to.y0), std::min(b.x1, to.x1), std::min(b.y1, to.y1)};
    }
    void put(int x, int y, Rgb c) {
        uint8_t* p = rgba_ + (size_t(y) * kTexels + size_t(x)) * 4;
        p[0] = c.r;
        p[1] = c.g;
        p[2] = c.b;
        p[3] = 255;
    }
    void blend(int x, int y, Rgb c, int a) {
        uint8_t* p = rgba_ + (size_t(y) * kTexels + size_t(x)) * 4;
        p[0] = uint8_t(p[0] + ((int(c.r) - p[0]) * a) / 255);
        p[1] = uint8_t(p[1] + ((int(c.g) - p[1]) * a) / 255);
        p[2] = uint8_t(p[2] + ((int(c.b) - p[2]) * a) / 255);
    }
    // Control characters are drawn as spaces.
    static unsigned glyphOf(unsigned c) { return c < 0x20 ? ' ' : c; }
    static const char* decodeUtf8(const char* p, const char* end, unsigned& out) {
        const auto b = static_cast<unsigned char>(*p);
        int extra = b < 0x80 ? 0 : (b >> 5) == 0x6 ? 1 : (b >> 4) == 0xE ? 2 : (b >> 3) == 0x1E ? 3 : -1;
        if (extra < 0 || end - p <= extra) {
            out = 0xFFFD;  // not UTF-8: the font's fallback glyph
            return p + 1;
        }
        unsigned c = extra == 0 ? b : b & (0x3Fu >> extra);
        for (int i = 1; i <= extra; ++i) {
            const auto cont = static_cast<unsigned char>(p[i]);
            if ((cont & 0xC0) != 0x80) {
                out = 0xFFFD;
                return p + 1;
            }
            c = (c << 6) | (cont & 0x3Fu);
        }
        out = c > 0xFFFF ? 0xFFFD : c;  // ImWchar is 16 bits
        return p + extra + 1;
    }
    float measure(const ImFont& font, const char* p, const char* end) const {
        float w = 0.0f;
        while (p < end) {
            unsigned c = 0;
            p = decodeUtf8(p, end, c);
            w += font.FindGlyph(ImWchar(glyphOf(c)))->AdvanceX;
        }
        return w;
    }
    void drawLine(const ImFont& font, const char* p, const char* end, Box area, float y, Align align, Rgb c) {
        const float w = measure(font, p, end);
        float x = float(area.x0);
        if (align == Align::Centre) x = 0.5f * float(area.x0 + area.x1) - 0.5f * w;
        if (align == Align::Right) x = float(area.x1) - w;
        x = std::max(std::round(x), float(area.x0));
        const Box limit = clip(area, {0, 0, width_, height_});
        while (p < end) {
            unsigned ch = 0;
            p = decodeUtf8(p, end, ch);
            const ImFontGlyph* g = font.FindGlyph(ImWchar(glyphOf(ch)));
            if (g->Visible) drawGlyph(*g, int(x + g->X0), int(std::round(y + g->Y0)), limit, c);
            x += g->AdvanceX;
        }
    }
    void drawGlyph(const ImFontGlyph& g, int dx, int dy, Box limit, Rgb c) {
        const int sx = int(std::lround(g.U0 * float(fonts_.width))), sy = int(std::lround(g.V0 * float(fonts_.height)));
        const int w = int(std::lround((g.U1 - g.U0) * float(fonts_.width)));
        const int h = int(std::lround((g.V1 - g.V0) * float(fonts_.height)));
        for (int y = 0; y < h; ++y) {
            if (dy + y < limit.y0 || dy + y >= limit.y1) continue;
            for (int x = 0; x < w; ++x) {
                if (dx + x < limit.x0 || dx + x >= limit.x1) continue;
                const int a = fonts_.alpha[size_t(sy + y) * size_t(fonts_.width) + size_t(sx + x)];
                if (a) blend(dx + x, dy + y, c, a);
            }
        }
    }

    uint8_t* rgba_;
    const PanelFonts& fonts_;
    int width_, height_;
};

Box toPixels(const panel_layout::Rect& r, int w, int h) {
    return {int(std::lround(r.u0 * float(w))), int(std::lround(r.v0 * float(h))), int(std::lround(r.u1 * float(w))),
            int(std::lround(r.v1 * float(h)))};
}

void drawChoices(Canvas& cv, const PanelFonts& f, const HeadsetPanel& panel) {
    const int n = int(panel.options.size());
    for (int i = 0; i < n; ++i) {
        const Box b = toPixels(panel_layout::optionBox(n, i), cv.width(), cv.height());
        const bool on = i == panel.highlighted;
        cv.fill(b, on ? kHighlight : kBox);
        cv.stroke(b, on ? 5 : 3, on ? kHighlightEdge : kBoxEdge);
        const Box inner{b.x0 + 6, b.y0 + 6, b.x1 - 6, b.y1 - 6};
        const Rgb ink = on ? kHighlightText : kBoxText;
        const std::string& label = panel.options[size_t(i)];
        const ImFont& font = cv.wordsFit(*f.text, label, float(inner.x1 - inner.x0)) ? *f.text : *f.small;
        const int lines = cv.text(font, label, inner, Align::Centre, ink, false);
        const int textHeight = int(float(lines) * cv.lineHeight(font));
        const int top = std::max(inner.y0, (inner.y0 + inner.y1 - textHeight) / 2);
        cv.text(font, label, {inner.x0, top, inner.x1, inner.y1}, Align::Centre, ink);
    }
}

void drawSlider(Canvas& cv, const PanelFonts& f, const HeadsetPanel& panel) {
    using namespace panel_layout;
    const int w = cv.width(), h = cv.height();
    const int x0 = int(std::lround(kSliderU0 * float(w))), x1 = int(std::lround(kSliderU1 * float(w)));
    const int y = int(std::lround(kSliderV * float(h)));
    cv.fill({x0, y - 3, x1, y + 3}, kLine);
    cv.fill({x0 - 3, y - 18, x0 + 3, y + 18}, kLine);
    cv.fill({x1 - 3, y - 18, x1 + 3, y + 18}, kLine);
    const int labelTop = y + 26, labelBottom = int(std::lround(kControlV1 * float(h)));
    const int margin = int(std::lround(kMarginU * float(w)));
    if (!panel.options.empty())
        cv.text(*f.text, panel.options[0], {margin, labelTop, w / 2 - 8, labelBottom}, Align::Left, kBody);
    if (panel.options.size() > 1)
        cv.text(*f.text, panel.options[1], {w / 2 + 8, labelTop, w - margin, labelBottom}, Align::Right, kBody);
    if (panel.value >= 0.0f) {
        const int x = int(std::lround(float(x0) + std::min(panel.value, 1.0f) * float(x1 - x0)));
        cv.fill({x - 10, y - 26, x + 10, y + 26}, kHighlight);
        cv.stroke({x - 10, y - 26, x + 10, y + 26}, 3, kHighlightEdge);
    }
}

void drawNumber(Canvas& cv, const PanelFonts& f, const HeadsetPanel& panel) {
    const Box b = toPixels(panel_layout::numberBox(), cv.width(), cv.height());
    cv.fill(b, kBox);
    cv.stroke(b, 3, kBoxEdge);
    const int top = (b.y0 + b.y1 - int(cv.lineHeight(*f.large))) / 2;
    cv.text(*f.large, panel.body.empty() ? std::string("_") : panel.body, {b.x0 + 8, top, b.x1 - 8, b.y1},
            Align::Centre, panel.body.empty() ? kFooter : kTitle);
}

}  // namespace

PanelRaster::PanelRaster() : fonts_(std::make_unique<PanelFonts>()) {
    PanelFonts& f = *fonts_;
    ImFontConfig config;
    config.OversampleH = config.OversampleV = 1;  // one atlas texel per panel texel
    config.PixelSnapH = true;
    config.SizePixels = 26.0f;
    f.small = f.atlas.AddFontDefault(&config);
    config.SizePixels = 39.0f;
    f.text = f.atlas.AddFontDefault(&config);
    config.SizePixels = 52.0f;
    f.large = f.atlas.AddFontDefault(&config);
    unsigned char* pixels = nullptr;
    if (f.small && f.text && f.large && f.atlas.Build()) {
        f.atlas.GetTexDataAsAlpha8(&pixels, &f.width, &f.height);
        f.alpha = pixels;
        f.ok = pixels != nullptr && f.width > 0 && f.height > 0;
    }
}

PanelRaster::~PanelRaster() = default;
bool PanelRaster::ok() const {
    return fonts_->ok;
}

void PanelRaster::draw(const HeadsetPanel& panel, uint8_t* rgba) const {
    const glm::uvec2 extent = panel_layout::texelExtent(panel.sizeMetres);
    const int w = int(extent.x), h = int(extent.y);
    Canvas whole(rgba, *fonts_, int(kTexels), int(kTexels));
    whole.fill({0, 0, int(kTexels), int(kTexels)}, kBorder);  // also what linear filtering sees past the edge
    if (!fonts_->ok) return;
    Canvas cv(rgba, *fonts_, w, h);
    cv.fill({4, 4, w - 4, h - 4}, kBackground);
    const PanelFonts& f = *fonts_;
    const int margin = int(std::lround(panel_layout::kMarginU * float(w)));
    const int titleTop = std::max(12, margin * 2 / 3);
    cv.text(*f.large, panel.title, {margin, titleTop, w - margin, titleTop + int(cv.lineHeight(*f.large))}, Align::Left,
            kTitle);
    const int rule = titleTop + int(cv.lineHeight(*f.large)) + 6;
    cv.fill({margin, rule, w - margin, rule + 2}, kBorder);
    const int bodyEnd = int(std::lround(panel_layout::bodyEndV(panel.kind) * float(h)));
    if (panel.kind != HeadsetPanel::Kind::Number)
        cv.text(*f.text, panel.body, {margin, rule + 14, w - margin, bodyEnd}, Align::Left, kBody);
    switch (panel.kind) {
        case HeadsetPanel::Kind::Choices:
            drawChoices(cv, f, panel);
            break;
        case HeadsetPanel::Kind::Slider:
            drawSlider(cv, f, panel);
            break;
        case HeadsetPanel::Kind::Number:
            drawNumber(cv, f, panel);
            break;
        case HeadsetPanel::Kind::Message:
            break;
    }
    const int footerTop = int(std::lround(panel_layout::kFooterV0 * float(h)));
    cv.text(*f.small, panel.footer, {margin, footerTop, w - margin, h - 6}, Align::Centre, kFooter);
}

}  // namespace posesynth::render
