// Tests of eval/prediction.hpp: a tiny sequence with ground truth and a prediction folder equal to the
// truth scores CD_h 0, MPJPE 0, CD 0 and F10 100 %; the initial estimate scores worse; frame subsets,
// invalid hands, the JSON round trip and every reported input error.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

#include "handsplat/eval/prediction.hpp"
#include "handsplat/io/gaussian_ply.hpp"
#include "support/error_of.hpp"
#include "support/temp_dir.hpp"

namespace handsplat::eval {
namespace {

using handsplat::test::error_of;

namespace fs = std::filesystem;
using nlohmann::json;

constexpr int kW = 16, kH = 12, kT = 4;

// A fresh subfolder of this process's temporary folder, which is removed at exit.
fs::path fresh_dir(const std::string& name) {
  static const handsplat::test::TempDir root("test-prediction");
  const fs::path d = root.path() / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

fs::path models_dir() {
  const char* src = std::getenv("HANDSPLAT_SOURCE_DIR");
  return fs::path(src ? src : ".") / "data" / "models";
}

// A closed lat-long surface, lopsided so alignment has a unique answer (metres, about 6 x 4 x 3 cm).
io::TriMesh lumpy_mesh() {
  constexpr int kRings = 12, kSegments = 20;
  io::TriMesh m;
  m.vertices.resize(2 + (kRings - 1) * kSegments, 3);
  m.vertices.row(0) << 0, 0, 0.015;
  m.vertices.row(1) << 0, 0, -0.015;
  for (int r = 1; r < kRings; ++r)
    for (int s = 0; s < kSegments; ++s) {
      const double th = M_PI * r / kRings, ph = 2 * M_PI * s / kSegments;
      const double x = std::sin(th) * std::cos(ph), y = std::sin(th) * std::sin(ph), z = std::cos(th);
      const double bump = 1 + 0.25 * std::exp(-((x - 0.7) * (x - 0.7) + (y - 0.7) * (y - 0.7)) / 0.1);
      m.vertices.row(2 + (r - 1) * kSegments + s) << 0.03 * bump * x * (1 + 0.2 * x), 0.02 * bump * y, 0.015 * z;
    }
  auto ring = [&](int r, int s) { return 2 + (r - 1) * kSegments + (s % kSegments); };
  std::vector<std::array<int, 3>> f;
  for (int s = 0; s < kSegments; ++s) {
    f.push_back({0, ring(1, s), ring(1, s + 1)});
    f.push_back({1, ring(kRings - 1, s + 1), ring(kRings - 1, s)});
    for (int r = 1; r + 1 < kRings; ++r) {
      f.push_back({ring(r, s), ring(r + 1, s), ring(r + 1, s + 1)});
      f.push_back({ring(r, s), ring(r + 1, s + 1), ring(r, s + 1)});
    }
  }
  m.faces.resize(static_cast<Eigen::Index>(f.size()), 3);
  for (size_t i = 0; i < f.size(); ++i) m.faces.row(static_cast<Eigen::Index>(i)) << f[i][0], f[i][1], f[i][2];
  return m;
}

io::HandTrack hand(double seed, double x) {
  io::HandTrack h;
  for (int t = 0; t < kT; ++t) {
    h.global_orient.push_back(Eigen::Vector3d(0.1 * t, seed, -0.2));
    h.transl.push_back(Eigen::Vector3d(x, 0.01 * t, 0.45));
    Eigen::Matrix<double, 45, 1> th;
    for (int k = 0; k < 45; ++k) th[k] = 0.02 * std::sin(k + seed + t);
    h.hand_pose.push_back(th);
    Eigen::Matrix<double, 10, 1> b;
    for (int k = 0; k < 10; ++k) b[k] = 0.1 * std::cos(k * seed);
    h.betas.push_back(b);
  }
  return h;
}

io::ObjectTrack object_track(double wobble) {
  io::ObjectTrack o;
  o.mesh = lumpy_mesh();
  o.scale = 1.2;
  for (int t = 0; t < kT; ++t) {
    o.rotation.push_back(Eigen::Vector3d(0.2, 0.1 * t + wobble, -0.3));
    o.translation.push_back(Eigen::Vector3d(0.01 * t, -0.02, 0.5 + wobble));
  }
  return o;
}

// kT frames, both hands and the object; the initial estimate is the truth perturbed.
io::Sequence make_sequence(bool with_gt = true) {
  io::Sequence s;
  s.name = "eval_unit";
  s.intrinsics = {20.0, 22.0, 8.0, 6.0, kW, kH};
  s.agents = {io::Agent::kRight, io::Agent::kLeft, io::Agent::kObject};
  for (int t = 0; t < kT; ++t) {
    io::SequenceFrame f;
    f.image = cv::Mat(kH, kW, CV_8UC3, cv::Scalar(40 * t, 100, 200));
    for (io::Agent a : s.agents) {
      cv::Mat m = cv::Mat::zeros(kH, kW, CV_8UC1);
      m(cv::Rect(4 * static_cast<int>(a), 2 * t % kH, 4, 4)).setTo(1);
      f.masks[static_cast<size_t>(a)] = m;
    }
    s.frames.push_back(f);
  }
  s.initial.right = hand(0.35, 0.03);
  s.initial.left = hand(-0.25, -0.04);
  s.initial.object = object_track(0.05);
  if (with_gt) {
    io::SequenceState gt;
    gt.right = hand(0.3, 0.02);
    gt.left = hand(-0.3, -0.03);
    gt.object = object_track(0.0);
    s.ground_truth = gt;
  }
  return s;
}

// The object Gaussians' PLY with the given canonical centres (other properties plausible constants).
void write_object_ply(const fs::path& file, const io::Points3& centres) {
  raster::Gaussians g;
  g.color_mode = raster::ColorMode::sh(0);
  g.resize(static_cast<size_t>(centres.rows()));
  for (size_t i = 0; i < g.size(); ++i) {
    for (int c = 0; c < 3; ++c) {
      g.means[3 * i + c] = static_cast<float>(centres(static_cast<Eigen::Index>(i), c));
      g.scales[3 * i + c] = 0.002f;
      g.colors[3 * i + c] = 0.1f;
    }
    g.quats[4 * i] = 1.0f;
    g.quats[4 * i + 1] = g.quats[4 * i + 2] = g.quats[4 * i + 3] = 0.0f;
    g.opacities[i] = 0.9f;
  }
  io::write_gaussian_ply(file, io::deactivate(g));
}

// A prediction folder holding exactly `state` at the given frames.
Prediction prediction_of(const io::SequenceState& state, const fs::path& dir, const std::vector<int>& frames) {
  Prediction p;
  p.dir = dir;
  p.frames = frames;
  p.object_file = "object.ply";
  p.object.scale = state.object->scale;
  for (int t : frames) {
    p.object.rotation.push_back(state.object->rotation[static_cast<size_t>(t)]);
    p.object.translation.push_back(state.object->translation[static_cast<size_t>(t)]);
  }
  for (const bool right : {true, false}) {
    const auto& h = right ? state.right : state.left;
    if (!h) continue;
    PredictedHand ph;
    ph.track.flat_hand_mean = h->flat_hand_mean;
    for (int t : frames) {
      const auto k = static_cast<size_t>(t);
      ph.track.global_orient.push_back(h->global_orient[k]);
      ph.track.transl.push_back(h->transl[k]);
      ph.track.hand_pose.push_back(h->hand_pose[k]);
      ph.track.betas.push_back(h->betas[k]);
    }
    ph.valid.assign(frames.size(), true);
    (right ? p.right : p.left) = ph;
  }
  write_object_ply(dir / p.object_file, state.object->mesh.vertices);
  write_prediction_json(dir, p);
  return p;
}

json read_json(const fs::path& p) {
  std::ifstream in(p);
  return json::parse(in);
}
void write_json(const fs::path& p, const json& j) {
  std::ofstream out(p, std::ios::trunc);
  out << j.dump(1);
}

// Sequence and prediction folders shared by the tests below (written once per process).
struct Folders {
  fs::path seq, pred;
  io::Sequence truth;
};
const Folders& folders() {
  static const Folders f = [] {
    Folders out;
    out.seq = fresh_dir("seq");
    out.pred = fresh_dir("pred");
    out.truth = make_sequence();
    io::write_sequence(out.seq, out.truth);
    prediction_of(*out.truth.ground_truth, out.pred, {0, 1, 2, 3});
    return out;
  }();
  return f;
}

TEST(Prediction, EqualToTruthScoresPerfectly) {
  const Evaluation ev = evaluate_prediction_folder(folders().pred, folders().seq, models_dir());
  ASSERT_TRUE(ev.cd_h && ev.cd_h_right && ev.cd_h_left && ev.mpjpe && ev.cd && ev.f10);
  EXPECT_LT(*ev.cd_h, 1e-12);
  EXPECT_LT(*ev.cd_h_right, 1e-12);
  EXPECT_LT(*ev.cd_h_left, 1e-12);
  EXPECT_LT(*ev.mpjpe, 1e-9);
  EXPECT_LT(*ev.cd, 1e-10);
  EXPECT_NEAR(*ev.f10, 100.0, 1e-4);
  ASSERT_EQ(ev.frames.size(), static_cast<size_t>(kT));
  EXPECT_EQ(ev.frames[3].frame, 3);
  EXPECT_TRUE(ev.warnings.empty());
}

TEST(Prediction, ReadBackMatchesWhatWasWritten) {
  const Prediction p = read_prediction(folders().pred);
  const io::SequenceState& gt = *folders().truth.ground_truth;
  EXPECT_EQ(p.frames, (std::vector<int>{0, 1, 2, 3}));
  EXPECT_TRUE(p.frames_listed);
  EXPECT_EQ(p.object_file, "object.ply");
  EXPECT_EQ(p.object.mesh.vertices.rows(), gt.object->mesh.vertices.rows());
  EXPECT_LT((p.object.mesh.vertices - gt.object->mesh.vertices).cwiseAbs().maxCoeff(), 1e-8);  // float32 on disk
  EXPECT_DOUBLE_EQ(p.object.scale, 1.2);
  ASSERT_TRUE(p.right && p.left);
  EXPECT_EQ(p.left->track.hand_pose[2], gt.left->hand_pose[2]);
  EXPECT_EQ(p.right->track.transl[1], gt.right->transl[1]);
  // At most kMaxObjectPoints (here 50) centres are kept.
  EXPECT_EQ(read_prediction(folders().pred, 50).object.mesh.vertices.rows(), 50);
}

TEST(Prediction, InitialEstimateScoresWorseThanTruth) {
  const Evaluation ev = evaluate_initial_estimate(folders().seq, models_dir());
  ASSERT_TRUE(ev.cd_h && ev.mpjpe && ev.cd);
  // The initial estimate is the truth with fixed offsets (make_sequence): Φ turned by 0.05 rad about y,
  // Γ moved 1 cm along x, other β, and the object 0.05 rad and 5 cm off. A 0.05 rad turn moves joints
  // 2-10 cm from the wrist by 1-5 mm and β changes the bones: 5.79 mm measured; the object seen from
  // the moved, turned wrists gives CD_h 27.4 cm². Both are double-precision host computations on fixed
  // inputs, so they move only with the evaluation itself; 1 % leaves room for summation order.
  EXPECT_NEAR(*ev.cd_h, 27.3751, 0.01 * 27.3751);
  EXPECT_NEAR(*ev.mpjpe, 5.79421, 0.01 * 5.79421);
  // The initial object is the same mesh, re-posed: its shape still matches after alignment.
  EXPECT_LT(*ev.cd, 1e-8);
  EXPECT_EQ(ev.frames.size(), static_cast<size_t>(kT));
}

TEST(Prediction, FrameSubsetAndInvalidHand) {
  const fs::path dir = fresh_dir("subset");
  Prediction p = prediction_of(*folders().truth.ground_truth, dir, {1, 3});
  p.left->valid = {true, false};
  write_prediction_json(dir, p);
  const Evaluation ev = evaluate_prediction_folder(dir, folders().seq, models_dir());
  ASSERT_EQ(ev.frames.size(), 2u);
  EXPECT_EQ(ev.frames[0].frame, 1);
  EXPECT_EQ(ev.frames[1].frame, 3);
  EXPECT_FALSE(ev.frames[1].cd_h_left);
  EXPECT_TRUE(ev.frames[1].cd_h_right);
  ASSERT_EQ(ev.warnings.size(), 1u);
  EXPECT_EQ(ev.warnings[0], "left hand: missing from the prediction in 1 of 2 frames (scored as absent)");
}

TEST(Prediction, HandsOnlyTruthScoresMpjpe) {
  const fs::path seq = fresh_dir("hands_only");
  io::Sequence s = make_sequence();
  s.ground_truth->object.reset();
  io::write_sequence(seq, s);
  const Evaluation ev = evaluate_prediction_folder(folders().pred, seq, models_dir());
  ASSERT_TRUE(ev.mpjpe);
  EXPECT_LT(*ev.mpjpe, 1e-9);
  EXPECT_FALSE(ev.cd_h);
  EXPECT_FALSE(ev.cd);
}

TEST(Prediction, EvaluationJsonIsWrittenAtomically) {
  const fs::path out = fresh_dir("json") / "eval.json";
  write_evaluation_json(out, evaluate_prediction_folder(folders().pred, folders().seq, models_dir()));
  const json j = read_json(out);
  EXPECT_EQ(j.size(), 9u);
  EXPECT_EQ(j["frames"].size(), static_cast<size_t>(kT));
  EXPECT_LT(j["cd_h"].get<double>(), 1e-12);
  for (const auto& e : fs::directory_iterator(out.parent_path()))
    EXPECT_EQ(e.path().filename(), "eval.json") << "left behind: " << e.path();
}

TEST(Prediction, FileErrorsNameFileAndField) {
  const fs::path dir = fresh_dir("errors");
  const fs::path file = dir / kPredictionFile;
  EXPECT_EQ(error_of([&] { read_prediction(dir); }), file.string() + ": cannot open, expected a JSON file");
  prediction_of(*folders().truth.ground_truth, dir, {0, 1, 2, 3});
  const json good = read_json(file);
  auto broken = [&](auto&& edit) {
    json j = good;
    edit(j);
    write_json(file, j);
    return error_of([&] { read_prediction(dir); });
  };
  EXPECT_EQ(broken([](json& j) { j["format"] = "nope"; }),
            file.string() + ": field 'format': found \"nope\", expected \"handsplat-prediction\"");
  EXPECT_EQ(broken([](json& j) { j["version"] = 7; }), file.string() + ": field 'version': found 7, expected 1");
  EXPECT_EQ(broken([](json& j) { j["right"]["hand_pose"].erase(1); }),
            file.string() +
                ": field 'right.hand_pose': found a list with 3 entries, expected [4][45] numbers (one per frame)");
  EXPECT_EQ(broken([](json& j) { j["left"]["transl"][2][1] = "x"; }),
            file.string() + ": field 'left.transl[2][1]': found \"x\", expected a number");
  EXPECT_EQ(broken([](json& j) {
              j["frames"] = {0, 1, 1, 2};
            }),
            file.string() + ": field 'frames[2]': found 1 again, expected each frame once");
  EXPECT_EQ(broken([](json& j) { j["object"]["scale"] = -1; }),
            file.string() + ": field 'object.scale': found -1, expected a number > 0");
  EXPECT_EQ(broken([](json& j) { j["left"]["valid"] = {true}; }),
            file.string() + ": field 'left.valid': found [true], expected 4 booleans (one per frame)");
  EXPECT_EQ(broken([](json& j) { j["object"].erase("gaussians"); }),
            file.string() +
                ": field 'object.gaussians': missing or not a file name, expected the object Gaussians' PLY (e.g. "
                "\"object.ply\")");
  // An empty object scene.
  write_json(file, good);
  write_object_ply(dir / "object.ply", io::Points3(0, 3));
  EXPECT_NE(error_of([&] { read_prediction(dir); }).find("object.ply: has 0 Gaussians"), std::string::npos);
}

TEST(Prediction, FolderErrorsAreClear) {
  const fs::path dir = fresh_dir("folder_errors");
  const fs::path file = dir / kPredictionFile;
  prediction_of(*folders().truth.ground_truth, dir, {0, 1, 2, 3});
  json j = read_json(file);
  j["frames"] = {0, 9};
  for (const char* k : {"rotation", "translation"}) j["object"][k] = {j["object"][k][0], j["object"][k][1]};
  for (const char* side : {"right", "left"}) j.erase(side);
  write_json(file, j);
  EXPECT_EQ(error_of([&] { evaluate_prediction_folder(dir, folders().seq, models_dir()); }),
            fmt::format("{}: field 'frames[1]': found 9, expected a frame index in [0, 4) of {}", file.string(),
                        folders().seq.string()));
  j.erase("frames");
  write_json(file, j);
  EXPECT_EQ(error_of([&] { evaluate_prediction_folder(dir, folders().seq, models_dir()); }),
            fmt::format("{}: has 2 frames (object.rotation) and the sequence {} has 4, expected equal counts or a "
                        "\"frames\" list",
                        file.string(), folders().seq.string()));
  const std::string no_model = error_of([&] { evaluate_prediction_folder(folders().pred, folders().seq, dir); });
  EXPECT_NE(no_model.find("hand model \"procedural\" (right hand): " + (dir / "procedural_right").string() +
                          " is not a folder"),
            std::string::npos)
      << no_model;
  const fs::path no_gt = fresh_dir("no_gt");
  io::write_sequence(no_gt, make_sequence(false));
  EXPECT_EQ(error_of([&] { evaluate_initial_estimate(no_gt, models_dir()); }),
            (no_gt / "sequence.json").string() +
                ": field 'ground_truth': missing, expected a ground-truth file to evaluate against");
}

}  // namespace
}  // namespace handsplat::eval
