// BitWriter / BitReader: exact round trips of every width, reads past the end fail cleanly and
// stickily, and the writer only appends.

#include "../../support/allocation_counter.hpp"

#include "posesynth/net/bitstream.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <random>
#include <vector>

using namespace posesynth::net;

TEST(BitStream, RoundTripsEveryWidthAndSignedValues) {
    std::mt19937_64 rng(7);
    struct Item {
        uint64_t value;
        unsigned bits;
    };
    std::vector<Item> items;
    for (int i = 0; i < 2000; ++i) {
        const unsigned bits = 1 + static_cast<unsigned>(rng() % 64);
        const uint64_t value = bits == 64 ? rng() : rng() & ((uint64_t{1} << bits) - 1);
        items.push_back({value, bits});
    }
    std::vector<uint8_t> buf;
    BitWriter w(buf);
    size_t total = 0;
    for (const Item& it : items) {
        w.bits(it.value, it.bits);
        total += it.bits;
    }
    w.signedBits(-5, 4);
    w.signedBits(-1, 64);
    w.signedBits(INT64_MIN, 64);
    w.signedBits(7, 4);
    total += 4 + 64 + 64 + 4;
    EXPECT_EQ(w.bitCount(), total);
    EXPECT_EQ(buf.size(), (total + 7) / 8);

    BitReader r(buf);
    for (const Item& it : items) ASSERT_EQ(r.bits(it.bits), it.value) << it.bits << " bits";
    EXPECT_EQ(r.signedBits(4), -5);
    EXPECT_EQ(r.signedBits(64), -1);
    EXPECT_EQ(r.signedBits(64), INT64_MIN);
    EXPECT_EQ(r.signedBits(4), 7);
    EXPECT_FALSE(r.failed());
    EXPECT_TRUE(r.restIsZero());
}

TEST(BitStream, LayoutIsLeastSignificantBitFirst) {
    std::vector<uint8_t> buf;
    BitWriter w(buf);
    w.bits(0x1, 1);
    w.bits(0x5, 3);     // bits 1..3
    w.bits(0xabc, 12);  // bits 4..15
    ASSERT_EQ(buf.size(), 2u);
    EXPECT_EQ(buf[0], 0xcb);  // 1 | 5 << 1 | 0xc << 4
    EXPECT_EQ(buf[1], 0xab);
}

TEST(BitStream, WriterAppendsAfterExistingBytesAndAllocatesNothingWithCapacity) {
    std::vector<uint8_t> buf{0xff, 0xee};
    buf.reserve(64);
    posesynth::test::AllocationCounter counter;
    BitWriter w(buf);
    w.bits(0, 1);
    w.bits(0x3ff, 10);
    const uint8_t payload[3] = {1, 2, 3};
    w.bytes(payload);
    EXPECT_EQ(counter.stop(), 0u);
    ASSERT_EQ(buf.size(), 2u + 2u + 3u);
    EXPECT_EQ(buf[0], 0xff);
    EXPECT_EQ(buf[1], 0xee);
    EXPECT_EQ(buf[2], 0xfe);  // bit 0 clear, then ten ones
    EXPECT_EQ(buf[3], 0x07);
    EXPECT_EQ(buf[4], 1);
    EXPECT_EQ(buf[6], 3);
}

TEST(BitStream, ReadPastTheEndFailsReturnsZeroAndStaysFailed) {
    const std::vector<uint8_t> buf{0xff, 0xff};
    BitReader r(buf);
    EXPECT_EQ(r.bits(12), 0xfffu);
    EXPECT_EQ(r.bits(5), 0u);  // only 4 left
    EXPECT_TRUE(r.failed());
    EXPECT_EQ(r.bitPosition(), 12u);  // the failed read did not move
    EXPECT_EQ(r.bits(1), 0u);         // sticky, although a bit is left
    EXPECT_TRUE(r.failed());

    BitReader r2(buf);
    uint8_t out[3] = {9, 9, 9};
    r2.bytes(out);
    EXPECT_TRUE(r2.failed());
    EXPECT_EQ(out[0], 0);
    EXPECT_EQ(out[2], 0);

    BitReader r3(std::span<const uint8_t>{});
    EXPECT_EQ(r3.bits(64), 0u);
    EXPECT_TRUE(r3.failed());
    BitReader r4(buf);
    EXPECT_TRUE(r4.byteView(3).empty());
    EXPECT_TRUE(r4.failed());
}

TEST(BitStream, ByteViewAlignsAndPaddingCheckSeesNonZeroBits) {
    const std::vector<uint8_t> buf{0x01, 0xaa, 0xbb, 0x80};
    BitReader r(buf);
    EXPECT_EQ(r.bits(1), 1u);
    const auto view = r.byteView(2);
    ASSERT_EQ(view.size(), 2u);
    EXPECT_EQ(view[0], 0xaa);
    EXPECT_EQ(view[1], 0xbb);
    EXPECT_EQ(r.bits(7), 0u);
    EXPECT_FALSE(r.restIsZero());  // bit 7 of the last byte is set
    EXPECT_EQ(r.bits(1), 1u);
    EXPECT_TRUE(r.restIsZero());
}
