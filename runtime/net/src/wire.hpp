#pragma once
// Shared by the message and Pose frame codecs: header, checked reads with field names, texts,
// variable-length integers. Internal to runtime/net.

#include "posesynth/core/result.hpp"
#include "posesynth/net/bitstream.hpp"
#include "posesynth/net/messages.hpp"
#include "posesynth/net/quantise.hpp"

#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace posesynth::net::wire {

// Bits of a length field that can hold 0..max.
constexpr unsigned bitsFor(uint64_t max) {
    unsigned bits = 0;
    while (max > 0) {
        ++bits;
        max >>= 1;
    }
    return bits == 0 ? 1 : bits;
}

void writeHeader(BitWriter& w, uint16_t version, MessageType type);
void writeText(BitWriter& w, std::string_view text, size_t maxBytes);
void writeDouble(BitWriter& w, double value);
// Signed integer in a 2-bit size class (12, 20, 28 or 64 bits): short for small time deltas.
void writeVarSigned(BitWriter& w, int64_t value);
void writeRotation(BitWriter& w, const QuantRotation& q);
void writePosition(BitWriter& w, const QuantPosition& q, unsigned bits);

// Reads a packet with one error: the first failure, named after the message and the field.
class In {
public:
    // Checks the header; a version other than kProtocolVersion fails unless anyVersion.
    In(std::span<const uint8_t> packet, MessageType expected, bool anyVersion = false);

    bool ok() const { return status_.isOk(); }
    uint16_t version() const { return version_; }
    const core::Status& status() const { return status_; }

    uint64_t u(unsigned bits, const char* field);
    int64_t s(unsigned bits, const char* field);
    bool flag(const char* field) { return u(1, field) != 0; }
    double f64(const char* field);
    int64_t varSigned(const char* field);
    // The text must be printable UTF-8 of at most maxBytes (and not empty unless allowEmpty).
    void text(std::string& out, size_t maxBytes, bool allowEmpty, const char* field);
    void fixedBytes(std::span<uint8_t> out, const char* field);
    std::span<const uint8_t> alignedBytes(size_t count, const char* field);
    QuantRotation rotation(const char* field);
    QuantPosition position(unsigned bits, const char* field);

    // Records a range error: "<message> message: <what>". Only the first failure is kept.
    void fail(const std::string& what);
    // Padding must be zero bits and nothing may follow; returns the final status.
    core::Status finish();

private:
    void truncated(const char* field);

    BitReader r_;
    std::string_view name_;
    size_t size_ = 0;
    uint16_t version_ = 0;
    core::Status status_;
};

// Encoding helper: remembers where the packet started so a failed encode can be undone.
struct Out {
    std::vector<uint8_t>& out;
    size_t start;
    BitWriter w;
    explicit Out(std::vector<uint8_t>& o) : out(o), start(o.size()), w(o) {}
    Encoded done(uint32_t clamped = 0) const { return Encoded{core::Status::ok(), out.size() - start, clamped}; }
    Encoded failed(std::string message) const {
        out.resize(start);
        return Encoded{core::Status::error(std::move(message)), 0, 0};
    }
};

}  // namespace posesynth::net::wire
