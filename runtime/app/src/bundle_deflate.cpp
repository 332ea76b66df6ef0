#include "bundle_deflate.hpp"

#include <zlib.h>

#include <algorithm>

namespace posesynth::app {

namespace {
constexpr uint8_t kMagic[4] = {'P', 'S', 'Z', '1'};
}

std::vector<uint8_t> deflateBundle(std::span<const uint8_t> raw) {
    uLongf size = compressBound(uLong(raw.size()));
    std::vector<uint8_t> out(8 + size_t(size));
    std::copy(kMagic, kMagic + 4, out.begin());
    const auto n = uint32_t(raw.size());
    for (int i = 0; i < 4; ++i) out[size_t(4 + i)] = uint8_t(n >> (8 * i));
    if (compress2(out.data() + 8, &size, raw.data(), uLong(raw.size()), 6) != Z_OK) return {raw.begin(), raw.end()};
    out.resize(8 + size_t(size));
    return out;
}

bool isDeflatedBundle(std::span<const uint8_t> bytes) {
    return bytes.size() >= 8 && std::equal(kMagic, kMagic + 4, bytes.begin());
}

core::Result<std::vector<uint8_t>> inflateBundle(std::span<const uint8_t> packed, size_t maxBytes) {
    if (!isDeflatedBundle(packed)) return core::Status::error("scene from the server: not a deflated scene bundle");
    uint32_t n = 0;
    for (int i = 0; i < 4; ++i) n |= uint32_t(packed[size_t(4 + i)]) << (8 * i);
    if (size_t(n) > maxBytes) return core::Status::error("scene from the server: inflates beyond its limit");
    std::vector<uint8_t> out(n);
    uLongf size = n;
    if (uncompress(out.data(), &size, packed.data() + 8, uLong(packed.size() - 8)) != Z_OK || size != n)
        return core::Status::error("scene from the server: the compressed bundle is damaged");
    return out;
}

}  // namespace posesynth::app
