// MANO forward pass (shape and pose blend shapes, kinematic chain, linear blend skinning) and its
// forward-mode analytic Jacobians wrt [Φ, θ, β, Γ]. Partners: include/handsplat/models/hand_model.hpp,
// host/models/hand_model_io.cpp (load/save), tests/models/test_hand_model.cpp (finite-difference checks).
#include "handsplat/models/hand_model.hpp"

#include <fmt/format.h>

#include <cmath>
#include <stdexcept>

namespace handsplat::models {
namespace {

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d k;
  k << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return k;
}

// R = I + a K + b K², K = [r]x, with a = sinθ/θ, b = (1-cosθ)/θ² and their derivatives divided by θ,
// c = a'/θ and d = b'/θ; the Taylor branch keeps all four accurate to ~1e-12 near θ = 0.
struct RodriguesCoeffs {
  double a, b, c, d;
};
RodriguesCoeffs rodrigues_coeffs(double theta) {
  const double t2 = theta * theta;
  if (theta < 1e-2) {
    return {1 - t2 / 6 + t2 * t2 / 120, 0.5 - t2 / 24 + t2 * t2 / 720, -1.0 / 3 + t2 / 30 - t2 * t2 / 840,
            -1.0 / 12 + t2 / 180 - t2 * t2 / 6720};
  }
  const double s = std::sin(theta), co = std::cos(theta);
  return {s / theta, (1 - co) / t2, (theta * co - s) / (t2 * theta), (theta * s - 2 * (1 - co)) / (t2 * t2)};
}

using Mat34 = Eigen::Matrix<double, 3, 4>;

}  // namespace

Eigen::Matrix3d rodrigues(const Eigen::Vector3d& r) {
  const RodriguesCoeffs k = rodrigues_coeffs(r.norm());
  const Eigen::Matrix3d K = skew(r);
  return Eigen::Matrix3d::Identity() + k.a * K + k.b * K * K;
}

std::array<Eigen::Matrix3d, 3> rodrigues_jacobian(const Eigen::Vector3d& r) {
  // d/dr_i of I + a K + b K²: a K_i + b (K_i K + K K_i) + (a'·r_i/θ) K + (b'·r_i/θ) K².
  const RodriguesCoeffs k = rodrigues_coeffs(r.norm());
  const Eigen::Matrix3d K = skew(r);
  const Eigen::Matrix3d K2 = K * K;
  std::array<Eigen::Matrix3d, 3> out;
  for (int i = 0; i < 3; ++i) {
    const Eigen::Matrix3d Ki = skew(Eigen::Vector3d::Unit(i));
    out[i] = k.a * Ki + k.b * (Ki * K + K * Ki) + k.c * r(i) * K + k.d * r(i) * K2;
  }
  return out;
}

Eigen::Matrix<double, kNumParams, 1> HandParams::to_vector() const {
  Eigen::Matrix<double, kNumParams, 1> v;
  v << global_orient, pose, shape, transl;
  return v;
}

HandParams HandParams::from_vector(const Eigen::Matrix<double, kNumParams, 1>& v) {
  HandParams p;
  p.global_orient = v.segment<3>(kPhiOffset);
  p.pose = v.segment<kNumPose>(kThetaOffset);
  p.shape = v.segment<kNumShape>(kBetaOffset);
  p.transl = v.segment<3>(kGammaOffset);
  return p;
}

HandParams mirror_hand_params(const HandParams& p) {
  // M R(a) M = R(det(M)·M a) for the reflection M = diag(-1, 1, 1), i.e. (ax, -ay, -az).
  HandParams m = p;
  m.global_orient.tail<2>() *= -1;
  for (int j = 0; j < kNumPose / 3; ++j) m.pose.segment<2>(3 * j + 1) *= -1;
  m.transl.x() *= -1;
  return m;
}

Eigen::Matrix4d HandOutput::transform(int k) const {
  Eigen::Matrix4d a = Eigen::Matrix4d::Identity();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) a(r, c) = transforms(k, 4 * r + c);
  return a;
}

Eigen::Matrix<double, kNumParams, 1> HandJacobians::vjp(
    const Eigen::Matrix<double, kNumJoints21, 3, Eigen::RowMajor>& grad_joints21,
    const Eigen::Matrix<double, kNumJoints, 12, Eigen::RowMajor>& grad_transforms) const {
  // Row-major storage makes the flat views match the Jacobians' row layouts (3j + c, 12k + e).
  const Eigen::Map<const Eigen::Matrix<double, 3 * kNumJoints21, 1>> gj(grad_joints21.data());
  const Eigen::Map<const Eigen::Matrix<double, 12 * kNumJoints, 1>> ga(grad_transforms.data());
  return joints21.transpose() * gj + transforms.transpose() * ga;
}

HandModel::HandModel(HandModelData data, const std::string& what) : data_(std::move(data)) {
  const auto& d = data_;
  const int V = d.num_vertices();
  auto bad = [&](const std::string& msg) { throw std::runtime_error(fmt::format("{}: {}", what, msg)); };
  auto check_shape = [&](const char* field, Eigen::Index rows, Eigen::Index cols, Eigen::Index want_rows,
                         Eigen::Index want_cols) {
    if (rows != want_rows || cols != want_cols)
      bad(fmt::format("{} is {}x{}, expected {}x{}", field, rows, cols, want_rows, want_cols));
  };
  auto check_finite = [&](const char* field, const auto& m) {
    if (!m.allFinite()) bad(fmt::format("{} contains NaN or Inf", field));
  };
  if (V < 1) bad("v_template has no vertices");
  if (d.num_faces() < 1) bad("faces is empty");
  check_shape("faces", d.faces.rows(), d.faces.cols(), d.faces.rows(), 3);
  check_shape("j_regressor", d.j_regressor.rows(), d.j_regressor.cols(), kNumJoints, V);
  check_shape("weights", d.weights.rows(), d.weights.cols(), V, kNumJoints);
  check_shape("shapedirs", d.shapedirs.rows(), d.shapedirs.cols(), 3 * V, kNumShape);
  check_shape("posedirs", d.posedirs.rows(), d.posedirs.cols(), 3 * V, kNumPoseFeatures);
  check_finite("v_template", d.v_template);
  check_finite("j_regressor", d.j_regressor);
  check_finite("weights", d.weights);
  check_finite("shapedirs", d.shapedirs);
  check_finite("posedirs", d.posedirs);
  check_finite("hands_mean", d.hands_mean);
  for (Eigen::Index f = 0; f < d.faces.rows(); ++f)
    for (int c = 0; c < 3; ++c)
      if (d.faces(f, c) < 0 || d.faces(f, c) >= V)
        bad(fmt::format("faces[{}][{}] = {} is out of range [0, {})", f, c, d.faces(f, c), V));
  for (int v = 0; v < V; ++v) {
    const double s = d.weights.row(v).sum();
    if (std::abs(s - 1.0) > 1e-3) bad(fmt::format("weights row {} sums to {}, expected 1", v, s));
  }
  if (d.parents != kManoParents) bad("parents differ from the MANO tree [-1,0,1,2,0,4,5,0,7,8,0,10,11,0,13,14]");
  for (int i = 0; i < kNumFingertips; ++i)
    if (d.fingertip_ids[i] < 0 || d.fingertip_ids[i] >= V)
      bad(fmt::format("fingertip_ids[{}] = {} is out of range [0, {})", i, d.fingertip_ids[i], V));
  flat_hand_mean_ = d.flat_hand_mean_default;

  // The rest joints are linear in β: J = J_reg T + (J_reg S) β, so both parts are precomputed.
  j_template_.setZero();
  j_shapedirs_.setZero(3 * kNumJoints, kNumShape);
  for (int c = 0; c < 3; ++c) {
    const Eigen::VectorXd jt = d.j_regressor * d.v_template.col(c);
    Eigen::MatrixXd sc(V, kNumShape);
    for (int v = 0; v < V; ++v) sc.row(v) = d.shapedirs.row(3 * v + c);
    const Eigen::MatrixXd js = d.j_regressor * sc;
    for (int k = 0; k < kNumJoints; ++k) {
      j_template_(3 * k + c) = jt(k);
      j_shapedirs_.row(3 * k + c) = js.row(k);
    }
  }
}

Eigen::Matrix<double, 48, 1> HandModel::full_pose(const HandParams& p) const {
  Eigen::Matrix<double, 48, 1> f;
  f << p.global_orient, p.pose;
  if (!flat_hand_mean_) f.tail<kNumPose>() += data_.hands_mean;
  return f;
}

HandOutput HandModel::forward(const HandParams& p) const { return evaluate(p, nullptr, false); }

HandOutput HandModel::forward_with_jacobians(const HandParams& p, HandJacobians& jac, bool with_vertices) const {
  return evaluate(p, &jac, with_vertices);
}

HandOutput HandModel::evaluate(const HandParams& p, HandJacobians* jac, bool with_vertices) const {
  const auto& d = data_;
  if (d.num_vertices() == 0) throw std::runtime_error("HandModel::forward: the model is empty (not loaded)");
  if (!p.to_vector().allFinite()) throw std::runtime_error("HandModel::forward: parameters contain NaN or Inf");
  const int V = d.num_vertices();
  HandOutput out;
  out.full_pose = full_pose(p);

  std::array<Eigen::Matrix3d, kNumJoints> R;
  for (int k = 0; k < kNumJoints; ++k) R[k] = rodrigues(out.full_pose.segment<3>(3 * k));

  const Eigen::Matrix<double, 3 * kNumJoints, 1> jflat = j_template_ + j_shapedirs_ * p.shape;
  std::array<Eigen::Vector3d, kNumJoints> J;
  for (int k = 0; k < kNumJoints; ++k) {
    J[k] = jflat.segment<3>(3 * k);
    out.rest_joints.row(k) = J[k].transpose();
  }

  // Shape and pose blend shapes. The pose feature is (R_k - I) row-major for k = 1..15, as in MANO.
  const Eigen::VectorXd shaped_flat = d.shapedirs * p.shape;
  Eigen::Matrix<double, kNumPoseFeatures, 1> feature;
  for (int k = 1; k < kNumJoints; ++k)
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) feature(9 * (k - 1) + 3 * a + b) = R[k](a, b) - (a == b ? 1.0 : 0.0);
  const Eigen::VectorXd pose_flat = d.posedirs * feature;
  out.v_shaped.resize(V, 3);
  RowMatrix<3> v_posed(V, 3);
  for (int v = 0; v < V; ++v) {
    for (int c = 0; c < 3; ++c) {
      out.v_shaped(v, c) = d.v_template(v, c) + shaped_flat(3 * v + c);
      v_posed(v, c) = out.v_shaped(v, c) + pose_flat(3 * v + c);
    }
  }

  // Kinematic chain: G_k = G_parent · [R_k, J_k - J_parent]; Rg, t are its rotation and translation.
  std::array<Eigen::Matrix3d, kNumJoints> Rg;
  std::array<Eigen::Vector3d, kNumJoints> t;
  for (int k = 0; k < kNumJoints; ++k) {
    const int par = d.parents[k];
    if (par < 0) {
      Rg[k] = R[k];
      t[k] = J[k];
    } else {
      Rg[k] = Rg[par] * R[k];
      t[k] = Rg[par] * (J[k] - J[par]) + t[par];
    }
  }
  for (int k = 0; k < kNumJoints; ++k) {
    Mat34 a;
    a.leftCols<3>() = Rg[k];
    a.col(3) = t[k] - Rg[k] * J[k] + p.transl;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) out.transforms(k, 4 * r + c) = a(r, c);
  }

  // LBS: blend the 3x4 transforms per vertex, then apply to the pose-corrected rest vertex.
  const RowMatrixXd blended = d.weights * out.transforms;  // [V, 12]
  out.vertices.resize(V, 3);
  for (int v = 0; v < V; ++v) {
    for (int r = 0; r < 3; ++r)
      out.vertices(v, r) = blended(v, 4 * r) * v_posed(v, 0) + blended(v, 4 * r + 1) * v_posed(v, 1) +
                           blended(v, 4 * r + 2) * v_posed(v, 2) + blended(v, 4 * r + 3);
  }
  for (int k = 0; k < kNumJoints; ++k) out.joints21.row(k) = (t[k] + p.transl).transpose();
  for (int i = 0; i < kNumFingertips; ++i) out.joints21.row(kNumJoints + i) = out.vertices.row(d.fingertip_ids[i]);

  if (!jac) return out;

  // Forward-mode derivatives, one parameter column q at a time; each column touches only what q moves.
  std::array<std::array<Eigen::Matrix3d, 3>, kNumJoints> dR;
  for (int k = 0; k < kNumJoints; ++k) dR[k] = rodrigues_jacobian(out.full_pose.segment<3>(3 * k));
  jac->joints21.setZero();
  jac->transforms.setZero();
  std::array<Eigen::Matrix3d, kNumJoints> dRg;
  std::array<Eigen::Vector3d, kNumJoints> dt, dJ;
  for (int q = 0; q < kNumParams; ++q) {
    const int pose_joint = q < kBetaOffset ? q / 3 : -1;
    const int beta = q >= kBetaOffset && q < kGammaOffset ? q - kBetaOffset : -1;
    Eigen::Vector3d dgamma = Eigen::Vector3d::Zero();
    if (q >= kGammaOffset) dgamma(q - kGammaOffset) = 1;
    for (int k = 0; k < kNumJoints; ++k)
      dJ[k] = beta >= 0 ? Eigen::Vector3d(j_shapedirs_.block<3, 1>(3 * k, beta)) : Eigen::Vector3d::Zero();
    for (int k = 0; k < kNumJoints; ++k) {
      const int par = d.parents[k];
      const bool rot = k == pose_joint;
      if (par < 0) {
        dRg[k] = rot ? dR[k][q % 3] : Eigen::Matrix3d::Zero();
        dt[k] = dJ[k];
      } else {
        dRg[k] = dRg[par] * R[k];
        if (rot) dRg[k] += Rg[par] * dR[k][q % 3];
        dt[k] = dRg[par] * (J[k] - J[par]) + Rg[par] * (dJ[k] - dJ[par]) + dt[par];
      }
      const Eigen::Vector3d dtrans = dt[k] - dRg[k] * J[k] - Rg[k] * dJ[k] + dgamma;
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) jac->transforms(12 * k + 4 * r + c, q) = dRg[k](r, c);
        jac->transforms(12 * k + 4 * r + 3, q) = dtrans(r);
      }
      jac->joints21.block<3, 1>(3 * k, q) = dt[k] + dgamma;
    }
  }

  // Vertices: dv = (Σ_k w_k dA_k)[v_posed; 1] + (Σ_k w_k R_k) dv_posed, where v_posed depends on β
  // through S and on θ_k (k >= 1) through the posedirs block of joint k: d(R_k - I) = dR_k.
  auto vertex_jacobian = [&](int v) {
    Eigen::Matrix<double, 3, kNumParams> g;
    const Eigen::Vector4d x(v_posed(v, 0), v_posed(v, 1), v_posed(v, 2), 1.0);
    Eigen::Matrix<double, 12, kNumParams> dblend = Eigen::Matrix<double, 12, kNumParams>::Zero();
    for (int k = 0; k < kNumJoints; ++k)
      if (d.weights(v, k) != 0) dblend += d.weights(v, k) * jac->transforms.block<12, kNumParams>(12 * k, 0);
    Eigen::Matrix3d Rb;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) Rb(r, c) = blended(v, 4 * r + c);
    Eigen::Matrix<double, 3, kNumParams> dvp = Eigen::Matrix<double, 3, kNumParams>::Zero();
    dvp.block<3, kNumShape>(0, kBetaOffset) = d.shapedirs.block<3, kNumShape>(3 * v, 0);
    for (int k = 1; k < kNumJoints; ++k) {
      const auto P = d.posedirs.block<3, 9>(3 * v, 9 * (k - 1));
      for (int a = 0; a < 3; ++a) {
        const Eigen::Matrix<double, 3, 3, Eigen::RowMajor> drk = dR[k][a];  // row-major = feature order
        dvp.col(3 * k + a) = P * Eigen::Map<const Eigen::Matrix<double, 9, 1>>(drk.data());
      }
    }
    for (int r = 0; r < 3; ++r) g.row(r) = x.transpose() * dblend.block<4, kNumParams>(4 * r, 0);
    g += Rb * dvp;
    return g;
  };
  for (int i = 0; i < kNumFingertips; ++i)
    jac->joints21.block<3, kNumParams>(3 * (kNumJoints + i), 0) = vertex_jacobian(d.fingertip_ids[i]);
  if (with_vertices) {
    jac->vertices.resize(3 * V, kNumParams);
    for (int v = 0; v < V; ++v) jac->vertices.block<3, kNumParams>(3 * v, 0) = vertex_jacobian(v);
  } else {
    jac->vertices.resize(0, kNumParams);
  }
  return out;
}

}  // namespace handsplat::models
