// Rotations and rigid placements on the host, in double precision: the sign-aligned joint quaternions
// the posing kernel blends (kernels/agent/pose.cl via ops/agent), the fold of their gradients back
// into the 3x4 transforms, and an object's placement A = [s R(φ) | γ] with its chain to (φ, γ).
// Partners: host/models/pose_transforms.cpp, tests/models/test_pose_transforms.cpp.
#pragma once

#include <Eigen/Core>
#include <array>
#include <vector>

namespace handsplat::models {

// Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's branch choice), with w >= 0.
Eigen::Vector4d rotation_to_quat(const Eigen::Matrix3d& R);
// The quaternions Q [K, 4] of the rotation blocks of A [K, 12] (orthonormalised by SVD for safety), each
// sign-aligned with Q_0 so that blending never averages q and -q.
std::vector<double> joint_quats(int K, const std::vector<double>& A);
// Folds dL/dQ_k into dL/dA_k (rotation block): with Q_k moving as dQ = ½ Q ⊗ (0, ω) when R_k → R_k e^[ω]×,
// dL/dω = ½ vec(Q̄_k ⊗ v_Q); the matrix G = R_k [½ dL/dω]× gives ⟨G, R_k [ω]×⟩ = dL/dω · ω for every ω,
// which is all a chain through rotation-valued A_k(params) needs. Adds G into v_A [K, 12] in place.
void fold_quat_grads(int K, const std::vector<double>& A, const std::vector<double>& Q, const std::vector<double>& v_Q,
                     std::vector<double>& v_A);

// Rigid placement of an object (eq. 3 of the paper, with a scale): A = [s R(φ) | γ] as a [12] 3x4 block,
// and the chain dL/dA -> (dL/dφ, dL/dγ) (Rodrigues' derivative after Gallego & Yezzi 2015). s is not
// learned, so it gets no gradient.
std::array<double, 12> rigid_transform(const Eigen::Vector3d& phi, const Eigen::Vector3d& gamma, double s);
void rigid_transform_vjp(const Eigen::Vector3d& phi, double s, const std::array<double, 12>& v_A,
                         Eigen::Vector3d& v_phi, Eigen::Vector3d& v_gamma);
// R(φ) through Eigen's angle-axis (first order below |φ| = 1e-12): the objects' rotation. The hand
// model's joints use rodrigues() of hand_model.hpp, whose closed form comes with its Jacobian.
Eigen::Matrix3d rodrigues_d(const Eigen::Vector3d& r);

}  // namespace handsplat::models
