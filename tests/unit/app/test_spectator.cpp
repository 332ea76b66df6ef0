// [scene] spectator_follow: the spectator camera keeps its offsets from the followed user's anchor.
#include "posesynth/app/spectator.hpp"

#include <gtest/gtest.h>

using namespace posesynth;
using app::SpectatorFollow;

namespace {

core::Rig headAt(const core::Vec3& p, bool valid = true) {
    core::Rig rig;
    rig[core::BindPoint::Head].pose.position = p;
    rig[core::BindPoint::Head].positionValid = valid;
    rig[core::BindPoint::Head].orientationValid = valid;
    return rig;
}

void expectNear(const core::Vec3& got, const core::Vec3& want, float tol, const char* what) {
    EXPECT_NEAR(got.x, want.x, tol) << what;
    EXPECT_NEAR(got.y, want.y, tol) << what;
    EXPECT_NEAR(got.z, want.z, tol) << what;
}

}  // namespace

TEST(SpectatorFollow, CameraKeepsItsOffsetFromTheUsersFloorPointAndLooksAtThem) {
    SpectatorFollow follow({0.0f, 1.5f, 3.2f}, {0.0f, 1.0f, 0.0f});
    // Before the head is located: the camera is where the file puts it.
    follow.update(headAt({5, 5, 5}, false), 0.0);
    expectNear(follow.position(), {0.0f, 1.5f, 3.2f}, 1e-6f, "unlocated");
    // First fix: taken at once (no glide from the origin); height is not followed.
    follow.update(headAt({2.0f, 1.7f, -1.0f}), 0.1);
    expectNear(follow.anchor(), {2.0f, 0.0f, -1.0f}, 1e-6f, "anchor");
    expectNear(follow.position(), {2.0f, 1.5f, 2.2f}, 1e-6f, "position");
    expectNear(follow.target(), {2.0f, 1.0f, -1.0f}, 1e-6f, "target");
    // The user walks 1 m along -x and stays there: the camera follows, smoothly, and arrives.
    double t = 0.1;
    follow.update(headAt({1.0f, 1.7f, -1.0f}), t += 1.0 / 90.0);
    EXPECT_GT(follow.anchor().x, 1.5f) << "one frame later the camera has not jumped";
    EXPECT_LT(follow.anchor().x, 2.0f) << "but it moves toward the user";
    for (int i = 0; i < 180; ++i) follow.update(headAt({1.0f, 1.7f, -1.0f}), t += 1.0 / 90.0);
    expectNear(follow.position(), {1.0f, 1.5f, 2.2f}, 1e-3f, "after 2 s");
    expectNear(follow.target(), {1.0f, 1.0f, -1.0f}, 1e-3f, "after 2 s");
    // Lost head: the last anchor is kept (no snap back to the origin).
    follow.update(headAt({0, 0, 0}, false), t += 1.0);
    expectNear(follow.anchor(), {1.0f, 0.0f, -1.0f}, 1e-3f, "lost");
}

TEST(SpectatorFollow, NonFiniteHeadPositionsAreIgnoredAndNoSmoothingFollowsAtOnce) {
    SpectatorFollow follow({0.0f, 1.5f, 3.0f}, {0.0f, 1.0f, 0.0f}, 0.0);
    follow.update(headAt({1.0f, 1.6f, 1.0f}), 0.0);
    follow.update(headAt({3.0f, 1.6f, 0.0f}), 0.011);
    expectNear(follow.anchor(), {3.0f, 0.0f, 0.0f}, 1e-6f, "unsmoothed");
    follow.update(headAt({std::nanf(""), 1.6f, 0.0f}), 0.022);
    expectNear(follow.anchor(), {3.0f, 0.0f, 0.0f}, 1e-6f, "NaN ignored");
}

// [scene] mirror follow = "A": the mirror's centre keeps its offset from A's floor point (smoothed
// like the camera), its height as configured.
TEST(MirrorFollow, CentreMovesWithTheUsersFloorPoint) {
    app::MirrorFollow mirror({0.0f, 1.2f, 1.5f});
    expectNear(mirror.center(), {0.0f, 1.2f, 1.5f}, 1e-6f, "before the head is located");
    mirror.update(headAt({2.0f, 1.7f, -1.0f}), 0.0);
    expectNear(mirror.center(), {2.0f, 1.2f, 0.5f}, 1e-6f, "first fix");
    double t = 0.0;
    for (int i = 0; i < 180; ++i) mirror.update(headAt({-1.0f, 1.5f, 3.0f}), t += 1.0 / 90.0);
    expectNear(mirror.center(), {-1.0f, 1.2f, 4.5f}, 1e-3f, "after the user walked");
    mirror.update(headAt({0, 0, 0}, false), t += 1.0);
    expectNear(mirror.center(), {-1.0f, 1.2f, 4.5f}, 1e-3f, "lost head: kept");
}
