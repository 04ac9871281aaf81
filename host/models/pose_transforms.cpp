// Host rotations and rigid placements (models/pose_transforms.hpp): quaternions of the joints'
// rotations, the fold of their gradients, and the objects' placement chain.
#include "handsplat/models/pose_transforms.hpp"

#include <Eigen/Geometry>
#include <Eigen/SVD>

namespace handsplat::models {
namespace {

Eigen::Vector4d qv(const std::vector<double>& v, size_t i) { return {v[i], v[i + 1], v[i + 2], v[i + 3]}; }
Eigen::Vector4d conj(const Eigen::Vector4d& q) { return {q[0], -q[1], -q[2], -q[3]}; }
// Hamilton product a ⊗ b, (w, x, y, z).
Eigen::Vector4d quat_mul(const Eigen::Vector4d& a, const Eigen::Vector4d& b) {
  return {a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3], a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
          a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1], a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]};
}
Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d S;
  S << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return S;
}

}  // namespace

Eigen::Vector4d rotation_to_quat(const Eigen::Matrix3d& R) {
  const Eigen::Quaterniond e(R);  // Eigen picks the branch with the largest diagonal term (Shepperd)
  Eigen::Vector4d q(e.w(), e.x(), e.y(), e.z());
  q.normalize();
  return q[0] < 0 ? Eigen::Vector4d(-q) : q;
}

namespace {
// Rotation and uniform scale of a 3x4 block's left 3x3 (nearest rotation by SVD).
Eigen::Matrix3d block_rotation(const std::vector<double>& A, int k, double* s) {
  Eigen::Matrix3d M;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) M(r, c) = A[k * 12 + 4 * r + c];
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d U = svd.matrixU(), V = svd.matrixV();
  if ((U * V.transpose()).determinant() < 0) U.col(2) = -U.col(2);
  if (s) *s = svd.singularValues().mean();
  return U * V.transpose();
}
}  // namespace

std::vector<double> joint_quats(int K, const std::vector<double>& A) {
  std::vector<double> Q(K * 4);
  Eigen::Vector4d q0;
  for (int k = 0; k < K; ++k) {
    Eigen::Vector4d qk = rotation_to_quat(block_rotation(A, k, nullptr));
    if (k == 0) q0 = qk;
    if (qk.dot(q0) < 0) qk = -qk;
    for (int c = 0; c < 4; ++c) Q[k * 4 + c] = qk[c];
  }
  return Q;
}

void fold_quat_grads(int K, const std::vector<double>& A, const std::vector<double>& Q, const std::vector<double>& v_Q,
                     std::vector<double>& v_A) {
  for (int k = 0; k < K; ++k) {
    double s = 1.0;
    const Eigen::Matrix3d R = block_rotation(A, k, &s);
    const Eigen::Vector4d h = quat_mul(conj(qv(Q, k * 4)), qv(v_Q, k * 4));
    // dL/dω = ½ vec(h); G = R [½ dL/dω]×, divided by s since the block is s R.
    const Eigen::Matrix3d G = R * skew(0.25 * h.tail<3>()) / s;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) v_A[k * 12 + 4 * r + c] += G(r, c);
  }
}

Eigen::Matrix3d rodrigues_d(const Eigen::Vector3d& r) {
  const double t = r.norm();
  if (t < 1e-12) return Eigen::Matrix3d::Identity() + skew(r);
  return Eigen::AngleAxisd(t, r / t).toRotationMatrix();
}

std::array<double, 12> rigid_transform(const Eigen::Vector3d& phi, const Eigen::Vector3d& gamma, double s) {
  const Eigen::Matrix3d R = rodrigues_d(phi);
  std::array<double, 12> A{};
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) A[4 * r + c] = s * R(r, c);
    A[4 * r + 3] = gamma[r];
  }
  return A;
}

void rigid_transform_vjp(const Eigen::Vector3d& phi, double s, const std::array<double, 12>& v_A,
                         Eigen::Vector3d& v_phi, Eigen::Vector3d& v_gamma) {
  const Eigen::Matrix3d R = rodrigues_d(phi);
  const double t2 = phi.squaredNorm();
  for (int i = 0; i < 3; ++i) {
    Eigen::Matrix3d dR;
    const Eigen::Vector3d e = Eigen::Vector3d::Unit(i);
    if (t2 < 1e-16) {
      dR = skew(e);
    } else {  // Gallego & Yezzi: dR/dφ_i = (φ_i [φ]× + [φ × ((I − R) e_i)]×) R / |φ|²
      dR = (phi[i] * skew(phi) + skew(phi.cross((Eigen::Matrix3d::Identity() - R) * e))) * R / t2;
    }
    double d = 0;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) d += v_A[4 * r + c] * s * dR(r, c);
    v_phi[i] = d;
    v_gamma[i] = v_A[4 * i + 3];
  }
}

}  // namespace handsplat::models
