// png_not_blank FILE...: exit 0 when every PNG decodes and shows a picture, i.e. more than 1 % of
// its pixels differ clearly from its most common colour (a cleared-only or black frame fails).
#include "posesynth/render/image_io.hpp"

#include <cstdio>
#include <cstdlib>
#include <map>

int main(int argc, char** argv) {
    if (argc < 2) {
        std::fprintf(stderr, "usage: png_not_blank FILE.png...\n");
        return 2;
    }
    int failures = 0;
    for (int i = 1; i < argc; ++i) {
        auto image = posesynth::render::readPng(argv[i]);
        if (!image) {
            std::fprintf(stderr, "%s\n", image.message().c_str());
            ++failures;
            continue;
        }
        std::map<uint32_t, size_t> counts;
        const auto& px = image->rgba;
        for (size_t p = 0; p + 3 < px.size(); p += 4) ++counts[(px[p] << 16) | (px[p + 1] << 8) | px[p + 2]];
        uint32_t common = 0;
        size_t best = 0;
        for (const auto& [c, n] : counts)
            if (n > best) best = n, common = c;
        size_t differing = 0;
        for (size_t p = 0; p + 3 < px.size(); p += 4) {
            const int dr = std::abs(int(px[p]) - int((common >> 16) & 255));
            const int dg = std::abs(int(px[p + 1]) - int((common >> 8) & 255));
            const int db = std::abs(int(px[p + 2]) - int(common & 255));
            differing += (dr + dg + db) > 30 ? 1 : 0;
        }
        const size_t total = px.size() / 4;
        if (total == 0 || differing * 100 <= total) {
            std::fprintf(stderr, "%s: blank (%zu of %zu pixels differ from the background)\n", argv[i], differing, total);
            ++failures;
        } else {
            std::printf("%s: %zu of %zu pixels drawn\n", argv[i], differing, total);
        }
    }
    return failures == 0 ? 0 : 1;
}
