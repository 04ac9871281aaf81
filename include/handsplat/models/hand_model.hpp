// MANO-compatible hand layer: (Φ, θ, β, Γ) -> vertices, 21 joints and the 16 LBS transforms A_k, with
// analytic Jacobians of joints and A_k. Implemented in host/models/hand_model.cpp (forward, Jacobians)
// and host/models/hand_model_io.cpp (the folder format of docs/hand_model_format.md, via io/npy.hpp).
#pragma once

#include <Eigen/Core>
#include <array>
#include <filesystem>
#include <string>

namespace handsplat::models {

// Dimensions fixed by MANO.
inline constexpr int kNumJoints = 16;         // kinematic joints, MANO order (see kJointNames)
inline constexpr int kNumJoints21 = 21;       // 16 joints + 5 fingertip vertices
inline constexpr int kNumFingertips = 5;      // thumb, index, middle, ring, pinky
inline constexpr int kNumShape = 10;          // β
inline constexpr int kNumPose = 45;           // θ: 15 non-root joints x axis-angle
inline constexpr int kNumPoseFeatures = 135;  // 15 x (R_k - I) flattened row-major
// Flat parameter vector used by every Jacobian: [Φ(3), θ(45), β(10), Γ(3)].
inline constexpr int kNumParams = 61;
inline constexpr int kPhiOffset = 0;
inline constexpr int kThetaOffset = 3;
inline constexpr int kBetaOffset = 48;
inline constexpr int kGammaOffset = 58;

// MANO joint order and tree: wrist, index1-3, middle1-3, pinky1-3, ring1-3, thumb1-3.
inline constexpr std::array<int, kNumJoints> kManoParents = {-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14};
// joints21 order (as smplx's MANO layer): the 16 MANO joints, then the fingertips 16..20 in the order
// thumb, index, middle, ring, pinky.
inline constexpr std::array<const char*, kNumJoints21> kJointNames = {
    "wrist",  "index1", "index2",    "index3",    "middle1",    "middle2",  "middle3",
    "pinky1", "pinky2", "pinky3",    "ring1",     "ring2",      "ring3",    "thumb1",
    "thumb2", "thumb3", "thumb_tip", "index_tip", "middle_tip", "ring_tip", "pinky_tip"};
// The common 21-joint order (OpenPose, ARCTIC, HO3D, FreiHAND): wrist, then per finger base..tip in
// the order thumb, index, middle, ring, pinky. standard[i] = joints21[kStandardFromJoints21[i]].
inline constexpr std::array<int, kNumJoints21> kStandardFromJoints21 = {0, 13, 14, 15, 16, 1,  2, 3, 17, 4, 5,
                                                                        6, 18, 10, 11, 12, 19, 7, 8, 9,  20};

enum class HandSide { kRight, kLeft };

template <int Cols>
using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Cols, Cols == 1 ? Eigen::ColMajor : Eigen::RowMajor>;
using RowMatrixXd = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using RowMatrixXi = Eigen::Matrix<int, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// The arrays of a model, in the layout of the .npy files (C order). V vertices, F faces.
struct HandModelData {
  std::string name;  // e.g. "procedural_right", "mano_right"
  HandSide side = HandSide::kRight;
  bool flat_hand_mean_default = false;  // what HandModel starts with (HOLD and ARCTIC use false)
  RowMatrix<3> v_template;              // [V, 3] metres
  RowMatrixXi faces;                    // [F, 3] vertex ids, counter-clockwise seen from outside
  RowMatrixXd j_regressor;              // [16, V] dense; J = j_regressor * v_shaped
  RowMatrixXd weights;                  // [V, 16] skinning weights, rows sum to 1
  RowMatrixXd shapedirs;                // [3V, 10]: row 3v+c is component c of vertex v (= npy [V,3,10])
  RowMatrixXd posedirs;                 // [3V, 135]: same row layout (= npy [V,3,135])
  Eigen::Matrix<double, kNumPose, 1> hands_mean = Eigen::Matrix<double, kNumPose, 1>::Zero();  // axis-angle
  std::array<int, kNumJoints> parents = kManoParents;
  std::array<int, kNumFingertips> fingertip_ids{};  // vertex ids: thumb, index, middle, ring, pinky

  int num_vertices() const { return static_cast<int>(v_template.rows()); }
  int num_faces() const { return static_cast<int>(faces.rows()); }
  bool is_right() const { return side == HandSide::kRight; }
};

// One hand's parameters. Axis-angle vectors (radians), metres.
struct HandParams {
  Eigen::Vector3d global_orient = Eigen::Vector3d::Zero();  // Φ: rotation of joint 0 about J_0
  Eigen::Matrix<double, kNumPose, 1> pose = Eigen::Matrix<double, kNumPose, 1>::Zero();     // θ: joints 1..15
  Eigen::Matrix<double, kNumShape, 1> shape = Eigen::Matrix<double, kNumShape, 1>::Zero();  // β
  Eigen::Vector3d transl = Eigen::Vector3d::Zero();  // Γ: added after everything

  Eigen::Matrix<double, kNumParams, 1> to_vector() const;  // [Φ, θ, β, Γ]
  static HandParams from_vector(const Eigen::Matrix<double, kNumParams, 1>& v);
};

// Parameters of the mirrored hand: if left is the x-mirror (M = diag(-1,1,1)) of right, then
// left.forward(mirror_hand_params(p)) = M · right.forward(p) for vertices, joints and M·A_k·M.
// Axis-angle (ax, ay, az) -> (ax, -ay, -az) for Φ and θ; Γ -> (-Γx, Γy, Γz); β unchanged.
HandParams mirror_hand_params(const HandParams& p);

struct HandOutput {
  RowMatrix<3> vertices;                                             // [V, 3] posed, placed (includes Γ)
  Eigen::Matrix<double, kNumJoints21, 3, Eigen::RowMajor> joints21;  // posed, placed; order kJointNames
  // The LBS transforms, row k = the top 3x4 of A_k flattened row-major (entry (r, c) at 4r + c).
  // A_k includes Φ, the rest-joint removal and Γ:  A_k = T(Γ) · G_k · [I, -J_k(β)], where G_k is the
  // world transform of joint k (rotation about the rest joints). So for any point x in the rest
  // (shaped, pose-corrected) space:  x_posed = Σ_k w_k A_k [x; 1], and vertices = Σ_k w_vk A_k [v_posed; 1].
  Eigen::Matrix<double, kNumJoints, 12, Eigen::RowMajor> transforms;
  Eigen::Matrix<double, kNumJoints, 3, Eigen::RowMajor> rest_joints;  // J(β) = J_reg (T + Sβ)
  RowMatrix<3> v_shaped;                                              // [V, 3] T + Sβ (rest pose, no pose correctives)
  Eigen::Matrix<double, 48, 1> full_pose;  // [Φ, θ + hands_mean (unless flat)] actually applied

  Eigen::Matrix4d transform(int k) const;  // A_k as a 4x4 with last row [0 0 0 1]
};

// Jacobians with respect to the flat parameters [Φ(3), θ(45), β(10), Γ(3)] (column order).
// With flat_hand_mean = false the derivative wrt θ equals that wrt the full pose (θ + hands_mean).
struct HandJacobians {
  Eigen::Matrix<double, 3 * kNumJoints21, kNumParams> joints21;   // row 3j + c: d joints21(j, c)
  Eigen::Matrix<double, 12 * kNumJoints, kNumParams> transforms;  // row 12k + 4r + c: d A_k(r, c)
  RowMatrixXd vertices;  // [3V, 61] row 3v + c; empty unless requested (it is 1.1 MB for MANO)

  // Chain rule for a loss L: dL/dparams = J_jointsᵀ vec(dL/djoints21) + J_transformsᵀ vec(dL/dA).
  Eigen::Matrix<double, kNumParams, 1> vjp(
      const Eigen::Matrix<double, kNumJoints21, 3, Eigen::RowMajor>& grad_joints21,
      const Eigen::Matrix<double, kNumJoints, 12, Eigen::RowMajor>& grad_transforms) const;
};

class HandModel {
 public:
  HandModel() = default;
  // Validates every shape and value (finite, faces in range, parents a tree in MANO order, weights
  // rows summing to 1 within 1e-3, fingertip ids in range); throws std::runtime_error naming `what`.
  explicit HandModel(HandModelData data, const std::string& what = "hand model");

  // Reads a model folder (model.json + .npy arrays, docs/hand_model_format.md). Errors name the file,
  // the field, what was found and what was expected.
  static HandModel load(const std::filesystem::path& dir);
  // Writes the folder atomically file by file; float32 by default (the shipped format).
  void save(const std::filesystem::path& dir, bool float64 = false) const;

  const HandModelData& data() const { return data_; }
  int num_vertices() const { return data_.num_vertices(); }
  int num_faces() const { return data_.num_faces(); }
  bool is_right() const { return data_.is_right(); }
  bool flat_hand_mean() const { return flat_hand_mean_; }
  void set_flat_hand_mean(bool flat) { flat_hand_mean_ = flat; }

  // The 48-vector [Φ, θ (+ hands_mean unless flat_hand_mean)].
  Eigen::Matrix<double, 48, 1> full_pose(const HandParams& p) const;
  HandOutput forward(const HandParams& p) const;
  // Forward plus analytic Jacobians (joints21, transforms; vertices when with_vertices).
  HandOutput forward_with_jacobians(const HandParams& p, HandJacobians& jac, bool with_vertices = false) const;

 private:
  HandOutput evaluate(const HandParams& p, HandJacobians* jac, bool with_vertices) const;

  HandModelData data_;
  bool flat_hand_mean_ = false;
  Eigen::Matrix<double, 3 * kNumJoints, Eigen::Dynamic> j_shapedirs_;  // J_reg applied to shapedirs [48, 10]
  Eigen::Matrix<double, 3 * kNumJoints, 1> j_template_;                // J_reg · T, [48]
};

// Rodrigues' formula, R = exp([r]x); exact near r = 0 (Taylor branch).
Eigen::Matrix3d rodrigues(const Eigen::Vector3d& r);
// dR/dr_i for i = 0, 1, 2 (Gallego & Yezzi 2015, "A compact formula for the derivative of a 3-D rotation
// in exponential coordinates"; the r -> 0 limit is the generator [e_i]x).
std::array<Eigen::Matrix3d, 3> rodrigues_jacobian(const Eigen::Vector3d& r);

}  // namespace handsplat::models
