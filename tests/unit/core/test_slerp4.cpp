// The mixer's four-lane slerp (slerpShortestInPlace) gives the same bits as slerpShortest pair by
// pair, for every split of a group into lanes and remainder, both halves of t, antipodal and equal
// pairs, and pairs whose blend would vanish.
#include "posesynth/core/math.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <iterator>
#include <random>
#include <vector>

using namespace posesynth::core;

namespace {

Quat randomUnit(std::mt19937& rng) {
    std::normal_distribution<float> n(0.0f, 1.0f);
    Quat q{n(rng), n(rng), n(rng), n(rng)};
    const float len = std::sqrt(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z);
    return len > 1e-3f ? q * (1.0f / len) : kIdentityQuat;
}

}  // namespace

TEST(SlerpFourLanes, SameBitsAsThePairwiseSlerp) {
    std::mt19937 rng(11);
    for (const float t : {0.0f, 0.05f, 0.3f, 0.4999f, 0.5f, 0.7f, 0.95f, 1.0f}) {
        const SlerpTable table = SlerpTable::make(t);
        for (size_t count = 0; count <= 13; ++count) {
            std::vector<Quat> a(count), b(count);
            for (size_t k = 0; k < count; ++k) {
                a[k] = randomUnit(rng);
                switch (k % 5) {
                    case 0:
                        b[k] = randomUnit(rng);
                        break;
                    case 1:
                        b[k] = a[k] * -1.0f;
                        break;  // the same rotation, other hemisphere
                    case 2:
                        b[k] = a[k];
                        break;
                    case 3:
                        b[k] = Quat(-a[k].x, a[k].w, -a[k].z, a[k].y);
                        break;  // 180 degrees apart
                    default:
                        b[k] = Quat(0.0f, 0.0f, 0.0f, 0.0f);
                        break;  // degenerate input
                }
            }
            std::vector<Quat> expected(count);
            for (size_t k = 0; k < count; ++k) expected[k] = slerpShortest(a[k], b[k], table);
            std::vector<Quat> got = a;
            slerpShortestInPlace(got.data(), b.data(), count, table);
            for (size_t k = 0; k < count; ++k)
                EXPECT_EQ(std::memcmp(&got[k], &expected[k], sizeof(Quat)), 0)
                    << "t " << t << ", count " << count << ", joint " << k << ": " << got[k].w << ' ' << got[k].x << ' '
                    << got[k].y << ' ' << got[k].z << " vs " << expected[k].w << ' ' << expected[k].x << ' '
                    << expected[k].y << ' ' << expected[k].z;
        }
    }
}

// Per-lane tables (slerpShortestLanes, what the mixer runs over a whole Pose whose groups have
// different weights): every joint gets slerpShortest's bits for its own table, whatever lane and
// block it lands in, runs that start and end inside a block included.
TEST(SlerpFourLanes, PerLaneTablesGiveEachJointItsOwnTablesBits) {
    std::mt19937 rng(12);
    const float ts[] = {0.05f, 0.3f, 0.4999f, 0.5f, 0.7f, 0.95f, 1.0f};
    for (size_t count = 1; count <= 23; ++count) {
        for (size_t first = 0; first < 4; ++first) {
            // Joints [first, first + count) of a run; "groups" of 1-5 joints with their own t.
            std::vector<SlerpLanes> blocks((first + count + 3) / 4 + 1);
            std::vector<SlerpTable> tableOf(count);
            for (size_t k = 0; k < count;) {
                const size_t size = std::min<size_t>(1 + rng() % 5, count - k);
                const SlerpTable table = SlerpTable::make(ts[rng() % std::size(ts)]);
                setSlerpLanes(blocks.data(), first + k, size, table);
                for (size_t j = 0; j < size; ++j) tableOf[k + j] = table;
                k += size;
            }
            std::vector<Quat> a(first + count), b(first + count);
            for (size_t k = 0; k < a.size(); ++k) {
                a[k] = randomUnit(rng);
                b[k] = k % 3 == 0 ? a[k] * -1.0f : randomUnit(rng);
            }
            // The lanes before `first` belong to the block but not to the run: run from a whole block.
            std::vector<Quat> got = a;
            for (size_t k = 0; k < first; ++k) setSlerpLanes(blocks.data(), k, 1, SlerpTable::make(0.5f));
            slerpShortestLanes(got.data(), b.data(), first + count, blocks.data());
            for (size_t k = 0; k < count; ++k) {
                const Quat expected = slerpShortest(a[first + k], b[first + k], tableOf[k]);
                EXPECT_EQ(std::memcmp(&got[first + k], &expected, sizeof(Quat)), 0)
                    << "count " << count << ", first " << first << ", joint " << k << ", t " << tableOf[k].t;
            }
        }
    }
}

// The mixer's first slerp of a group reads the first contributor's joints and writes the output
// (slerpShortestLanes with a separate first operand): each joint gets slerpShortest's bits for its
// table, the operands stay as they were, and nothing past the count is written.
TEST(SlerpFourLanes, SeparateFirstOperandGivesTheSameBits) {
    std::mt19937 rng(13);
    const float ts[] = {0.05f, 0.3f, 0.4999f, 0.5f, 0.7f, 0.95f, 1.0f};
    for (size_t count = 1; count <= 23; ++count) {
        std::vector<SlerpLanes> blocks((count + 3) / 4);
        std::vector<SlerpTable> tableOf(count);
        for (size_t k = 0; k < count;) {
            const size_t size = std::min<size_t>(1 + rng() % 5, count - k);
            const SlerpTable table = SlerpTable::make(ts[rng() % std::size(ts)]);
            setSlerpLanes(blocks.data(), k, size, table);
            for (size_t j = 0; j < size; ++j) tableOf[k + j] = table;
            k += size;
        }
        std::vector<Quat> a(count), b(count);
        for (size_t k = 0; k < count; ++k) {
            a[k] = randomUnit(rng);
            b[k] = k % 4 == 1 ? a[k] * -1.0f : k % 7 == 3 ? Quat(0.0f, 0.0f, 0.0f, 0.0f) : randomUnit(rng);
        }
        const std::vector<Quat> a0 = a, b0 = b;
        const Quat marker(7.0f, 7.0f, 7.0f, 7.0f);
        std::vector<Quat> dst(count + 1, marker);
        slerpShortestLanes(dst.data(), a.data(), b.data(), count, blocks.data());
        for (size_t k = 0; k < count; ++k) {
            const Quat expected = slerpShortest(a[k], b[k], tableOf[k]);
            EXPECT_EQ(std::memcmp(&dst[k], &expected, sizeof(Quat)), 0) << "count " << count << ", joint " << k;
        }
        EXPECT_EQ(std::memcmp(&dst[count], &marker, sizeof(Quat)), 0) << "count " << count << ": written past the end";
        EXPECT_EQ(std::memcmp(a.data(), a0.data(), count * sizeof(Quat)), 0) << "count " << count;
        EXPECT_EQ(std::memcmp(b.data(), b0.data(), count * sizeof(Quat)), 0) << "count " << count;
    }
}
