// The host pose transforms (models/pose_transforms.hpp): quaternions of rotation matrices, and the
// fold of dL/dQ into dL/dA with the rigid placement chain against central finite differences.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "handsplat/models/pose_transforms.hpp"
#include "support/finite_diff.hpp"
#include "support/random_data.hpp"

namespace handsplat::models {
namespace {

using Vec = std::vector<double>;
using test::dot;

TEST(PoseTransforms, RotationToQuatRoundTrips) {
  std::mt19937 rng(7);
  for (int t = 0; t < 20; ++t) {
    Eigen::Vector3d phi = Eigen::Vector3d::Random() * 3.0;
    if (t == 0) phi = {M_PI, 0, 0};  // 180°: the trace branch would divide by ~0
    const Eigen::Matrix3d R = rodrigues_d(phi);
    const Eigen::Vector4d q = rotation_to_quat(R);
    const Eigen::Matrix3d R2 = Eigen::Quaterniond(q[0], q[1], q[2], q[3]).toRotationMatrix();
    EXPECT_LT((R - R2).norm(), 1e-12);
    EXPECT_GE(q[0], 0.0);
  }
}

// L(φ, γ) = c·Q(A(φ)) + d·A(φ, γ): the fold of dL/dQ into dL/dA, then the rigid chain, against FD in φ.
TEST(PoseTransforms, QuatFoldAndRigidChainMatchFiniteDifferences) {
  std::mt19937 rng(8);
  const Vec c = test::uniform_vector<double>(rng, 4), d = test::uniform_vector<double>(rng, 12);
  const double s = 0.8;
  const Eigen::Vector3d gamma(0.1, -0.2, 0.5);
  auto loss = [&](const Vec& p) {
    const Eigen::Vector3d phi(p[0], p[1], p[2]), gm(p[3], p[4], p[5]);
    const auto a = rigid_transform(phi, gm, s);
    const Vec A(a.begin(), a.end());
    return dot(c, joint_quats(1, A)) + dot(d, A);
  };
  for (const Vec& p0 : {Vec{0.3, -1.1, 0.7, 0.1, -0.2, 0.5}, Vec{2.9, 0.2, -0.4, 0.1, -0.2, 0.5}}) {
    const Eigen::Vector3d phi(p0[0], p0[1], p0[2]);
    const auto a = rigid_transform(phi, gamma, s);
    const Vec A(a.begin(), a.end());
    const Vec Q = joint_quats(1, A);
    Vec vA = d;
    fold_quat_grads(1, A, Q, c, vA);
    std::array<double, 12> va{};
    std::copy(vA.begin(), vA.end(), va.begin());
    Eigen::Vector3d vphi, vgamma;
    rigid_transform_vjp(phi, s, va, vphi, vgamma);
    // Both chains are exact; step 1e-6 leaves truncation and rounding near 1e-10 on these O(1) losses.
    test::expect_matches_finite_differences(loss, p0, {vphi[0], vphi[1], vphi[2], vgamma[0], vgamma[1], vgamma[2]},
                                            {1e-6, 1e-6, 1e-6}, "rigid chain");
  }
}

}  // namespace
}  // namespace handsplat::models
