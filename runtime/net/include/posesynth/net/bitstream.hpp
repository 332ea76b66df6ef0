#pragma once
// Bit-level writer and reader for the wire format (docs/network.md, "Wire format"). Values are
// packed least significant bit first into bytes filled from bit 0 upwards, so the format does
// not depend on the host's byte order. The reader never reads past its span: a read that would
// fails, returns zero and leaves the reader failed (sticky), so a decoder can read a whole
// message and check once. Neither class throws or allocates (the writer appends to a vector the
// caller owns, which allocates only when it has to grow).

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace posesynth::net {

class BitWriter {
public:
    // Appends after whatever `out` already holds (a started byte is never shared with it).
    explicit BitWriter(std::vector<uint8_t>& out) : out_(out), startBytes_(out.size()) {}

    // The low `bits` bits of value (0..64 bits).
    void bits(uint64_t value, unsigned bits);
    void boolean(bool value) { bits(value ? 1u : 0u, 1); }
    // Two's complement in `bits` bits (1..64); the caller has range-checked the value.
    void signedBits(int64_t value, unsigned bits) { this->bits(static_cast<uint64_t>(value), bits); }
    // Pads to the next byte boundary with zero bits, then copies the bytes.
    void bytes(std::span<const uint8_t> data);
    void alignToByte() { bitInByte_ = 0; }

    // Bits written by this writer so far.
    size_t bitCount() const { return (out_.size() - startBytes_) * 8 - (bitInByte_ == 0 ? 0 : 8 - bitInByte_); }

private:
    std::vector<uint8_t>& out_;
    size_t startBytes_;
    unsigned bitInByte_ = 0;  // bits used in out_.back(); 0 = start a new byte next
};

class BitReader {
public:
    explicit BitReader(std::span<const uint8_t> data) : data_(data) {}

    // Zero (and failed() from then on) when fewer than `bits` bits are left.
    uint64_t bits(unsigned bits);
    bool boolean() { return bits(1) != 0; }
    // Sign-extends a `bits`-bit two's complement value (1..64 bits).
    int64_t signedBits(unsigned bits);
    // Skips to the next byte boundary, then copies out.size() bytes (all zero on failure).
    void bytes(std::span<uint8_t> out);
    // A view of the next `count` bytes after aligning (empty and failed when fewer are left).
    std::span<const uint8_t> byteView(size_t count);
    void alignToByte() { bitPos_ = (bitPos_ + 7) / 8 * 8; }

    bool failed() const { return failed_; }
    // Where the reader is (on failure: where the read that failed started).
    size_t bitPosition() const { return bitPos_; }
    size_t bytePosition() const { return bitPos_ / 8; }
    size_t bitsLeft() const { return data_.size() * 8 - bitPos_; }
    // True when every bit from the current position to the end of the data is zero (padding).
    bool restIsZero() const;

private:
    std::span<const uint8_t> data_;
    size_t bitPos_ = 0;
    bool failed_ = false;
};

}  // namespace posesynth::net
