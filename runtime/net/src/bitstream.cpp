#include "posesynth/net/bitstream.hpp"

#include <algorithm>
#include <cstring>

namespace posesynth::net {

void BitWriter::bits(uint64_t value, unsigned count) {
    if (count < 64) value &= (uint64_t{1} << count) - 1;
    while (count > 0) {
        if (bitInByte_ == 0) out_.push_back(0);
        const unsigned take = std::min(count, 8u - bitInByte_);
        const auto chunk = static_cast<uint8_t>(value & ((1u << take) - 1));
        out_.back() = static_cast<uint8_t>(out_.back() | (chunk << bitInByte_));
        value = take < 64 ? value >> take : 0;
        count -= take;
        bitInByte_ = (bitInByte_ + take) & 7u;
    }
}

void BitWriter::bytes(std::span<const uint8_t> data) {
    alignToByte();
    out_.insert(out_.end(), data.begin(), data.end());
}

uint64_t BitReader::bits(unsigned count) {
    if (failed_ || count > bitsLeft()) {
        failed_ = true;
        return 0;
    }
    uint64_t value = 0;
    unsigned have = 0;
    while (have < count) {
        const size_t byte = bitPos_ / 8;
        const unsigned offset = static_cast<unsigned>(bitPos_ & 7u);
        const unsigned take = std::min(count - have, 8u - offset);
        const uint64_t chunk = (static_cast<unsigned>(data_[byte]) >> offset) & ((1u << take) - 1);
        value |= chunk << have;
        have += take;
        bitPos_ += take;
    }
    return value;
}

int64_t BitReader::signedBits(unsigned count) {
    const uint64_t raw = bits(count);
    if (count >= 64) return static_cast<int64_t>(raw);
    const uint64_t sign = uint64_t{1} << (count - 1);
    return static_cast<int64_t>((raw ^ sign) - sign);  // sign extension without shifts of negatives
}

std::span<const uint8_t> BitReader::byteView(size_t count) {
    if (failed_) return {};
    const size_t start = (bitPos_ + 7) / 8;
    if (start > data_.size() || count > data_.size() - start) {
        failed_ = true;
        return {};
    }
    bitPos_ = (start + count) * 8;
    return data_.subspan(start, count);
}

void BitReader::bytes(std::span<uint8_t> out) {
    const auto view = byteView(out.size());
    if (view.size() == out.size() && !out.empty()) {
        std::memcpy(out.data(), view.data(), out.size());
    } else if (failed_) {
        std::fill(out.begin(), out.end(), uint8_t{0});
    }
}

bool BitReader::restIsZero() const {
    size_t pos = bitPos_;
    if ((pos & 7u) != 0) {
        const unsigned offset = static_cast<unsigned>(pos & 7u);
        if ((data_[pos / 8] >> offset) != 0) return false;
        pos = (pos / 8 + 1) * 8;
    }
    for (size_t i = pos / 8; i < data_.size(); ++i)
        if (data_[i] != 0) return false;
    return true;
}

}  // namespace posesynth::net
