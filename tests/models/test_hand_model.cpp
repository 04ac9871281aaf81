// The MANO layer: Rodrigues and its derivative, a hand-computed two-bone chain with shape and pose blend
// shapes, the 21-joint order, analytic Jacobians vs central differences, flat_hand_mean, validation and
// the folder format's errors. Partners: host/models/hand_model.cpp, host/models/hand_model_io.cpp.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <fstream>
#include <functional>

#include "handsplat/io/npy.hpp"
#include "handsplat/models/hand_model.hpp"
#include "models/hand_test_util.hpp"
#include "support/error_of.hpp"
#include "support/finite_diff.hpp"
#include "support/temp_dir.hpp"

namespace {

using handsplat::test::central_difference;
using handsplat::test::error_of;
using handsplat::test::numeric_jacobian;

using namespace handsplat::models;
using handsplat::test::procedural_hand;
using handsplat::test::random_hand_data;
using handsplat::test::random_params;
namespace fs = std::filesystem;

using handsplat::test::TempDir;

TEST(Rodrigues, MatchesEigenAngleAxis) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  for (double scale : {1.0, 1e-3, 1e-9}) {
    for (int t = 0; t < 20; ++t) {
      const Eigen::Vector3d r = scale * Eigen::Vector3d(u(rng), u(rng), u(rng));
      const Eigen::Matrix3d want = Eigen::AngleAxisd(r.norm(), r.normalized()).toRotationMatrix();
      EXPECT_LT((rodrigues(r) - want).cwiseAbs().maxCoeff(), 1e-14) << "r = " << r.transpose();
    }
  }
  EXPECT_EQ(rodrigues(Eigen::Vector3d::Zero()), Eigen::Matrix3d::Identity());
}

TEST(Rodrigues, JacobianMatchesCentralDifferences) {
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  for (double scale : {1.0, 0.02, 5e-3, 1e-7, 0.0}) {
    const Eigen::Vector3d r = scale * Eigen::Vector3d(u(rng), u(rng), u(rng));
    const auto jac = rodrigues_jacobian(r);
    Eigen::Vector3d x = r;
    for (int i = 0; i < 3; ++i) {
      const Eigen::Matrix3d fd = central_difference([&] { return rodrigues(x); }, x[i], 1e-6);
      EXPECT_LT((jac[i] - fd).cwiseAbs().maxCoeff(), 1e-8) << "scale " << scale << " component " << i;
    }
  }
}

// A model small enough to compute by hand: vertex k sits on joint k (the regressor picks it), and vertex 16 is
// skinned to index2 only, so it follows wrist -> index1 -> index2.
HandModelData chain_model() {
  const int V = 17;
  HandModelData d;
  d.name = "chain";
  d.v_template = RowMatrix<3>::Zero(V, 3);
  for (int k = 0; k < kNumJoints; ++k) d.v_template.row(k) << 0.01 * k, 0.002 * k * k, -0.003 * k;
  d.v_template.row(16) << 0.05, 0.02, 0.01;
  d.faces.resize(1, 3);
  d.faces << 0, 1, 16;
  d.j_regressor = RowMatrixXd::Zero(kNumJoints, V);
  for (int k = 0; k < kNumJoints; ++k) d.j_regressor(k, k) = 1;
  d.weights = RowMatrixXd::Zero(V, kNumJoints);
  for (int k = 0; k < kNumJoints; ++k) d.weights(k, k) = 1;
  d.weights(16, 2) = 1;
  d.shapedirs = RowMatrixXd::Zero(3 * V, kNumShape);
  d.shapedirs(3 * 1 + 0, 0) = 0.02;  // β0 moves vertex (= joint) 1 along x
  d.posedirs = RowMatrixXd::Zero(3 * V, kNumPoseFeatures);
  d.posedirs(3 * 16 + 1, 9 * 1 + 1) = 0.01;  // vertex 16, y += 0.01 · (R_2 - I)[0][1]
  d.hands_mean.setZero();
  d.fingertip_ids = {16, 15, 14, 13, 12};
  return d;
}

TEST(HandModel, HandComputedChainWithBlendShapes) {
  HandModel m(chain_model());
  HandParams p;
  p.global_orient = Eigen::Vector3d(M_PI / 2, 0, 0);        // 90° about x, about joint 0
  p.pose.segment<3>(0) = Eigen::Vector3d(0, 0, M_PI / 2);   // index1: 90° about z
  p.pose.segment<3>(3) = Eigen::Vector3d(0, 0, -M_PI / 2);  // index2: -90° about z
  p.shape(0) = 0.5;
  p.transl = Eigen::Vector3d(1, 2, 3);
  const HandOutput out = m.forward(p);

  const Eigen::Matrix3d Rx = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Eigen::Matrix3d Rz = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Vector3d J0 = m.data().v_template.row(0).transpose();
  const Eigen::Vector3d J1 = m.data().v_template.row(1).transpose() + Eigen::Vector3d(0.01, 0, 0);  // 0.5 · 0.02
  const Eigen::Vector3d J2 = m.data().v_template.row(2).transpose();
  const Eigen::Vector3d G = p.transl;
  // (R_2 - I)[0][1] = -sin(-90°) = 1, so the corrective adds 0.01 to y of vertex 16.
  const Eigen::Vector3d v16 = m.data().v_template.row(16).transpose() + Eigen::Vector3d(0, 0.01, 0);
  const Eigen::Vector3d want_j1 = G + J0 + Rx * (J1 - J0);
  const Eigen::Vector3d want_j2 = want_j1 + Rx * Rz * (J2 - J1);
  const Eigen::Vector3d want_v16 = want_j2 + Rx * (v16 - J2);  // Rz · Rz⁻¹ = I below index2

  EXPECT_LT((out.joints21.row(0).transpose() - (G + J0)).norm(), 1e-14);
  EXPECT_LT((out.joints21.row(1).transpose() - want_j1).norm(), 1e-14);
  EXPECT_LT((out.joints21.row(2).transpose() - want_j2).norm(), 1e-14);
  EXPECT_LT((out.vertices.row(16).transpose() - want_v16).norm(), 1e-14);
  EXPECT_EQ(out.joints21.row(16), out.vertices.row(16)) << "fingertip 0 is vertex 16";
  EXPECT_LT((out.rest_joints.row(1).transpose() - J1).norm(), 1e-15);
  // A_1 maps rest points: A_1 [J1; 1] is the posed joint 1; its rotation is Rx·Rz.
  const Eigen::Matrix4d A1 = out.transform(1);
  EXPECT_LT((A1.topLeftCorner<3, 3>() - Rx * Rz).cwiseAbs().maxCoeff(), 1e-14);
  EXPECT_LT(((A1 * J1.homogeneous()).head<3>() - want_j1).norm(), 1e-14);
  EXPECT_EQ(A1.row(3), Eigen::RowVector4d(0, 0, 0, 1));
}

TEST(HandModel, RestPoseJointsAreRegressorTimesTemplate) {
  HandModel m = procedural_hand(true);
  m.set_flat_hand_mean(true);
  const HandOutput out = m.forward(HandParams{});
  const RowMatrixXd want = m.data().j_regressor * m.data().v_template;
  for (int k = 0; k < kNumJoints; ++k) {
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(out.joints21(k, c), want(k, c), 1e-12) << kJointNames[k] << " component " << c;
      EXPECT_NEAR(out.rest_joints(k, c), want(k, c), 1e-12);
    }
    const Eigen::Matrix4d A = out.transform(k);
    EXPECT_LT((A - Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff(), 1e-15) << "A_" << k;
  }
  // The shipped weights are float32: rows sum to 1 within ~1e-7, so Σ_k w_k x moves x by that much.
  constexpr double kFloat32Weights = 1e-7;
  EXPECT_LT((out.vertices - m.data().v_template).cwiseAbs().maxCoeff(), kFloat32Weights);
  for (int i = 0; i < kNumFingertips; ++i)
    EXPECT_LT((out.joints21.row(kNumJoints + i) - m.data().v_template.row(m.data().fingertip_ids[i])).norm(),
              kFloat32Weights);
}

TEST(HandModel, JointOrderTables) {
  const char* standard[kNumJoints21] = {"wrist",      "thumb1", "thumb2",    "thumb3",  "thumb_tip", "index1",
                                        "index2",     "index3", "index_tip", "middle1", "middle2",   "middle3",
                                        "middle_tip", "ring1",  "ring2",     "ring3",   "ring_tip",  "pinky1",
                                        "pinky2",     "pinky3", "pinky_tip"};
  for (int i = 0; i < kNumJoints21; ++i) EXPECT_STREQ(kJointNames[kStandardFromJoints21[i]], standard[i]) << i;
  for (int k = 1; k < kNumJoints; ++k) EXPECT_LT(kManoParents[k], k);
  // The fingertips follow their own finger's last joint in the procedural hand (thumb, index, middle, ring, pinky).
  const HandModel m = procedural_hand(true);
  const HandOutput out = m.forward(HandParams{});
  const int last[kNumFingertips] = {15, 3, 6, 12, 9};
  for (int i = 0; i < kNumFingertips; ++i) {
    const double tip_to_own = (out.joints21.row(16 + i) - out.joints21.row(last[i])).norm();
    for (int j = 0; j < kNumFingertips; ++j) {
      if (j == i) continue;
      EXPECT_LT(tip_to_own, (out.joints21.row(16 + i) - out.joints21.row(last[j])).norm()) << i << j;
    }
  }
}

// Central differences of every output against the analytic Jacobian, one parameter at a time.
void check_jacobians(const HandModel& m, const HandParams& p, const std::string& what) {
  HandJacobians jac;
  const HandOutput out = m.forward_with_jacobians(p, jac, true);
  const HandOutput plain = m.forward(p);
  ASSERT_EQ(out.vertices, plain.vertices);
  ASSERT_EQ(jac.vertices.rows(), 3 * m.num_vertices());
  ASSERT_TRUE(jac.joints21.allFinite() && jac.transforms.allFinite() && jac.vertices.allFinite());
  constexpr double kTol = 2e-7;  // central-difference truncation (h² · third derivative) plus rounding
  // Every output in the analytic Jacobians' row order (all three are row-major): joints21, the
  // transforms, the vertices.
  const int J = 3 * kNumJoints21, T = 12 * kNumJoints, V = 3 * m.num_vertices();
  auto outputs = [&](const Eigen::Matrix<double, kNumParams, 1>& x) {
    const HandOutput o = m.forward(HandParams::from_vector(x));
    Eigen::VectorXd all(J + T + V);
    all << Eigen::Map<const Eigen::VectorXd>(o.joints21.data(), J),
        Eigen::Map<const Eigen::VectorXd>(o.transforms.data(), T),
        Eigen::Map<const Eigen::VectorXd>(o.vertices.data(), V);
    return all;
  };
  const Eigen::MatrixXd fd = numeric_jacobian(outputs, p.to_vector(), 1e-6);
  for (int q = 0; q < kNumParams; ++q) {
    for (int j = 0; j < kNumJoints21; ++j)
      for (int c = 0; c < 3; ++c)
        ASSERT_NEAR(jac.joints21(3 * j + c, q), fd(3 * j + c, q), kTol)
            << what << ": d joints21[" << kJointNames[j] << "][" << c << "] / d param " << q;
    for (int k = 0; k < kNumJoints; ++k)
      for (int e = 0; e < 12; ++e)
        ASSERT_NEAR(jac.transforms(12 * k + e, q), fd(J + 12 * k + e, q), kTol)
            << what << ": d A_" << k << "[" << e << "] / d param " << q;
    for (int v = 0; v < m.num_vertices(); ++v)
      for (int c = 0; c < 3; ++c)
        ASSERT_NEAR(jac.vertices(3 * v + c, q), fd(J + T + 3 * v + c, q), kTol)
            << what << ": d vertex " << v << "[" << c << "] / d param " << q;
  }
}

TEST(HandModel, JacobiansMatchFiniteDifferencesOnRandomDenseModel) {
  HandModel m(random_hand_data(40, 11));
  std::mt19937 rng(12);
  for (int t = 0; t < 3; ++t) check_jacobians(m, random_params(rng), "random model, trial " + std::to_string(t));
  m.set_flat_hand_mean(true);
  check_jacobians(m, HandParams{}, "random model, zero pose (Taylor branch)");
}

TEST(HandModel, JacobiansMatchFiniteDifferencesOnProceduralHand) {
  const HandModel m = procedural_hand(true);
  std::mt19937 rng(13);
  check_jacobians(m, random_params(rng), "procedural right");
  const HandModel left = procedural_hand(false);
  check_jacobians(left, random_params(rng, 1.0), "procedural left");
}

TEST(HandModel, VjpIsTheGradientOfALinearLoss) {
  const HandModel m(random_hand_data(30, 21));
  std::mt19937 rng(22);
  const HandParams p = random_params(rng);
  std::normal_distribution<double> n;
  Eigen::Matrix<double, kNumJoints21, 3, Eigen::RowMajor> gj;
  Eigen::Matrix<double, kNumJoints, 12, Eigen::RowMajor> ga;
  for (int i = 0; i < gj.size(); ++i) gj.data()[i] = n(rng);
  for (int i = 0; i < ga.size(); ++i) ga.data()[i] = n(rng);
  auto loss = [&](const HandParams& q) {
    const HandOutput o = m.forward(q);
    return (o.joints21.array() * gj.array()).sum() + (o.transforms.array() * ga.array()).sum();
  };
  HandJacobians jac;
  m.forward_with_jacobians(p, jac);
  EXPECT_EQ(jac.vertices.rows(), 0) << "vertex Jacobian only on request";
  const auto g = jac.vjp(gj, ga);
  const auto x = p.to_vector();
  for (int q = 0; q < kNumParams; ++q) {
    auto xp = x, xm = x;
    xp(q) += 1e-6;
    xm(q) -= 1e-6;
    const double fd = (loss(HandParams::from_vector(xp)) - loss(HandParams::from_vector(xm))) / 2e-6;
    EXPECT_NEAR(g(q), fd, 1e-6 * (1 + std::abs(fd))) << "param " << q;
  }
}

TEST(HandModel, FlatHandMeanBothWays) {
  HandModel m = procedural_hand(true);
  EXPECT_FALSE(m.flat_hand_mean()) << "the shipped model defaults to flat_hand_mean = false (HOLD, ARCTIC)";
  std::mt19937 rng(5);
  HandParams p = random_params(rng);
  // flat_hand_mean = false: θ is relative to hands_mean, so θ = 0 is the mean (curled) pose.
  const HandOutput curled = m.forward(HandParams{});
  m.set_flat_hand_mean(true);
  HandParams mean_pose;
  mean_pose.pose = m.data().hands_mean;
  const HandOutput same = m.forward(mean_pose);
  EXPECT_LT((curled.vertices - same.vertices).cwiseAbs().maxCoeff(), 1e-15);
  const HandOutput flat = m.forward(HandParams{});
  EXPECT_LT((flat.vertices - m.data().v_template).cwiseAbs().maxCoeff(), 1e-7) << "float32 weights";
  EXPECT_GT((curled.vertices - flat.vertices).cwiseAbs().maxCoeff(), 0.01) << "hands_mean is a visible curl";
  // Same thing for arbitrary θ, and the full pose reported.
  const HandOutput a = m.forward([&] {
    HandParams q = p;
    q.pose += m.data().hands_mean;
    return q;
  }());
  m.set_flat_hand_mean(false);
  const HandOutput b = m.forward(p);
  EXPECT_LT((a.vertices - b.vertices).cwiseAbs().maxCoeff(), 1e-14);
  EXPECT_LT((b.full_pose.tail<kNumPose>() - p.pose - m.data().hands_mean).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_EQ(b.full_pose.head<3>(), p.global_orient);
}

TEST(HandModel, MirroredParametersGiveTheMirroredHandOnASymmetricModel) {
  // Build the left model from a random right one exactly as MANO's left/right relation implies.
  HandModelData r = random_hand_data(25, 31);
  HandModelData l = r;
  l.side = HandSide::kLeft;
  const Eigen::Vector3d m(-1, 1, 1);
  for (int v = 0; v < r.num_vertices(); ++v) {
    l.v_template(v, 0) *= -1;
    l.shapedirs.row(3 * v) *= -1;
    for (int c = 0; c < 3; ++c)
      for (int f = 0; f < kNumPoseFeatures; ++f) {
        const int a = (f % 9) / 3, b = f % 3;
        l.posedirs(3 * v + c, f) *= m(c) * m(a) * m(b);
      }
  }
  for (int j = 0; j < 15; ++j) l.hands_mean.segment<2>(3 * j + 1) *= -1;
  const HandModel right(r), left(l);
  std::mt19937 rng(32);
  const HandParams p = random_params(rng);
  const HandOutput o_r = right.forward(p), o_l = left.forward(mirror_hand_params(p));
  const Eigen::Matrix3d M = m.asDiagonal();
  EXPECT_LT((o_l.vertices - o_r.vertices * M).cwiseAbs().maxCoeff(), 1e-14);
  EXPECT_LT((o_l.joints21 - o_r.joints21 * M).cwiseAbs().maxCoeff(), 1e-14);
  Eigen::Matrix4d M4 = Eigen::Matrix4d::Identity();
  M4(0, 0) = -1;
  for (int k = 0; k < kNumJoints; ++k)
    EXPECT_LT((o_l.transform(k) - M4 * o_r.transform(k) * M4).cwiseAbs().maxCoeff(), 1e-14) << "A_" << k;
  // Mirroring twice is the identity.
  EXPECT_EQ(mirror_hand_params(mirror_hand_params(p)).to_vector(), p.to_vector());
}

TEST(HandModel, ParameterVectorLayout) {
  std::mt19937 rng(1);
  const HandParams p = random_params(rng);
  const auto v = p.to_vector();
  EXPECT_EQ(v.segment<3>(kPhiOffset), p.global_orient);
  EXPECT_EQ(v.segment<kNumPose>(kThetaOffset), p.pose);
  EXPECT_EQ(v.segment<kNumShape>(kBetaOffset), p.shape);
  EXPECT_EQ(v.segment<3>(kGammaOffset), p.transl);
  EXPECT_EQ(HandParams::from_vector(v).to_vector(), v);
}

TEST(HandModel, RejectsNonFiniteParametersAndEmptyModel) {
  const HandModel m(random_hand_data(12, 2));
  HandParams p;
  p.pose(7) = std::nan("");
  EXPECT_NE(error_of([&] { m.forward(p); }).find("NaN"), std::string::npos);
  EXPECT_NE(error_of([] { HandModel().forward(HandParams{}); }).find("empty"), std::string::npos);
}

TEST(HandModel, ValidationNamesTheField) {
  auto broken = [](auto edit) {
    HandModelData d = random_hand_data(12, 3);
    edit(d);
    return error_of([&] { HandModel m(std::move(d), "my model"); });
  };
  std::string e = broken([](HandModelData& d) { d.weights(4, 2) += 0.5; });
  EXPECT_NE(e.find("my model"), std::string::npos) << e;
  EXPECT_NE(e.find("weights row 4"), std::string::npos) << e;
  e = broken([](HandModelData& d) { d.faces(2, 1) = 12; });
  EXPECT_NE(e.find("faces[2][1] = 12"), std::string::npos) << e;
  e = broken([](HandModelData& d) { d.parents[3] = 1; });
  EXPECT_NE(e.find("parents"), std::string::npos) << e;
  e = broken([](HandModelData& d) { d.posedirs.conservativeResize(d.posedirs.rows(), 134); });
  EXPECT_NE(e.find("posedirs is 36x134, expected 36x135"), std::string::npos) << e;
  e = broken([](HandModelData& d) { d.shapedirs(5, 5) = INFINITY; });
  EXPECT_NE(e.find("shapedirs contains NaN or Inf"), std::string::npos) << e;
  e = broken([](HandModelData& d) { d.fingertip_ids[4] = -1; });
  EXPECT_NE(e.find("fingertip_ids[4]"), std::string::npos) << e;
}

TEST(HandModelIo, SaveLoadRoundTrip) {
  TempDir dir("hand_roundtrip");
  HandModelData d = random_hand_data(20, 7);
  d.name = "roundtrip";
  d.side = HandSide::kLeft;
  const HandModel m(d);
  m.save(dir.path() / "f64", true);
  m.save(dir.path() / "f32");
  const HandModel a = HandModel::load(dir.path() / "f64");
  EXPECT_EQ(a.data().name, "roundtrip");
  EXPECT_FALSE(a.is_right());
  EXPECT_EQ(a.data().v_template, d.v_template);
  EXPECT_EQ(a.data().posedirs, d.posedirs);
  EXPECT_EQ(a.data().faces, d.faces);
  EXPECT_EQ(a.data().fingertip_ids, d.fingertip_ids);
  const HandModel b = HandModel::load(dir.path() / "f32");
  EXPECT_LT((b.data().shapedirs - d.shapedirs).cwiseAbs().maxCoeff(), 1e-8);
  EXPECT_LT((b.data().hands_mean - d.hands_mean).cwiseAbs().maxCoeff(), 1e-7);
  const auto arr = handsplat::io::read_npy(dir.path() / "f32" / "shapedirs.npy");
  EXPECT_EQ(arr.shape, (std::vector<int64_t>{20, 3, 10}));
  EXPECT_EQ(arr.dtype, handsplat::io::NpyDtype::kFloat32);
}

TEST(HandModelIo, LoadErrorsNameTheFile) {
  TempDir dir("hand_errors");
  const HandModel m(random_hand_data(20, 8));
  auto fresh = [&](const std::string& name) {
    const fs::path p = dir.path() / name;
    m.save(p);
    return p;
  };
  std::string e = error_of([&] { HandModel::load(dir.path() / "nowhere"); });
  EXPECT_NE(e.find("nowhere/model.json"), std::string::npos) << e;

  fs::path p = fresh("missing");
  fs::remove(p / "shapedirs.npy");
  e = error_of([&] { HandModel::load(p); });
  EXPECT_NE(e.find("shapedirs.npy"), std::string::npos) << e;

  p = fresh("shape");
  const std::vector<double> w(19 * 16, 1.0 / 16);
  handsplat::io::write_npy(p / "weights.npy", {19, 16}, std::span<const double>(w));
  e = error_of([&] { HandModel::load(p); });
  EXPECT_NE(e.find("weights.npy"), std::string::npos) << e;
  EXPECT_NE(e.find("shape (19, 16) expected (20, 16)"), std::string::npos) << e;

  p = fresh("faces_dtype");
  const std::vector<double> f(18 * 3, 0.0);
  handsplat::io::write_npy(p / "faces.npy", {18, 3}, std::span<const double>(f));
  e = error_of([&] { HandModel::load(p); });
  EXPECT_NE(e.find("faces.npy"), std::string::npos) << e;
  EXPECT_NE(e.find("integer"), std::string::npos) << e;

  auto edit_json = [&](const std::string& name, const std::string& from, const std::string& to) {
    const fs::path q = fresh(name);
    std::ifstream in(q / "model.json");
    std::string s((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const size_t at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    s.replace(at, from.size(), to);
    std::ofstream(q / "model.json") << s;
    return error_of([&] { HandModel::load(q); });
  };
  e = edit_json("side", "\"side\": \"right\"", "\"side\": \"up\"");
  EXPECT_NE(e.find("model.json: field 'side': found \"up\""), std::string::npos) << e;
  e = edit_json("nv", "\"num_vertices\": 20", "\"num_vertices\": 21");
  EXPECT_NE(e.find("v_template.npy: v_template: shape (20, 3) expected (21, 3)"), std::string::npos) << e;
  e = edit_json("tips", "\"fingertip_ids\": [", "\"fingertip_ids\": [99, ");
  EXPECT_NE(e.find("fingertip_ids"), std::string::npos) << e;
  e = edit_json("syntax", "{", "{{");
  EXPECT_NE(e.find("model.json: invalid JSON"), std::string::npos) << e;
  e = edit_json("escape", "\"weights.npy\"", "\"../weights.npy\"");
  EXPECT_NE(e.find("files.weights"), std::string::npos) << e;
}

}  // namespace
