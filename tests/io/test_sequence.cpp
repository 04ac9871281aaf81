// Sequence folder I/O (host/io/sequence.cpp, host/io/sequence_write.cpp): a written sequence loads back
// unchanged; each kind of broken folder gives an error naming the file and field; all problems are
// reported at once; sub-sampling, downscaling, HOLD label maps and one-hand sequences.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "handsplat/io/sequence.hpp"
#include "support/temp_dir.hpp"

namespace fs = std::filesystem;
namespace io = handsplat::io;
using nlohmann::json;

namespace {

constexpr int kW = 16, kH = 12, kT = 4;

// A fresh subfolder of this process's temporary folder, which is removed at exit.
fs::path fresh_dir(const std::string& name) {
  static const handsplat::test::TempDir root("test-sequence");
  const fs::path d = root.path() / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

io::TriMesh tetra() {
  io::TriMesh m;
  m.vertices.resize(4, 3);
  m.vertices << 0, 0, 0, 0.1, 0, 0, 0, 0.1, 0, 0, 0, 0.1;
  m.faces.resize(4, 3);
  m.faces << 0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3;
  return m;
}

io::HandTrack hand(double seed, int frames = kT) {
  io::HandTrack h;
  for (int t = 0; t < frames; ++t) {
    h.global_orient.push_back(Eigen::Vector3d(0.1 * t, seed, -0.2));
    h.transl.push_back(Eigen::Vector3d(seed * 0.01, 0.02 * t, 0.5));
    Eigen::Matrix<double, 45, 1> th;
    for (int k = 0; k < 45; ++k) th[k] = 0.01 * k - 0.001 * t + seed;
    h.hand_pose.push_back(th);
    Eigen::Matrix<double, 10, 1> b;
    for (int k = 0; k < 10; ++k) b[k] = 0.1 * k * seed;
    h.betas.push_back(b);
  }
  return h;
}

// A valid sequence of kT frames (16x12) with all three agents; masks are quadrant patterns.
io::Sequence make_sequence(bool with_left = true) {
  io::Sequence s;
  s.name = "unit";
  s.intrinsics = {20.0, 22.0, 8.0, 6.0, kW, kH};
  s.agents = {io::Agent::kRight};
  if (with_left) s.agents.push_back(io::Agent::kLeft);
  s.agents.push_back(io::Agent::kObject);
  for (int t = 0; t < kT; ++t) {
    io::SequenceFrame f;
    f.image = cv::Mat(kH, kW, CV_8UC3, cv::Scalar(40 * t, 100, 200));
    for (io::Agent a : s.agents) {
      cv::Mat m = cv::Mat::zeros(kH, kW, CV_8UC1);
      const int i = static_cast<int>(a);
      m(cv::Rect(4 * i, 2 * t % kH, 4, 4)).setTo(1);
      f.masks[static_cast<size_t>(a)] = m;
    }
    s.frames.push_back(f);
  }
  s.initial.right = hand(0.3);
  if (with_left) s.initial.left = hand(-0.3);
  s.initial.object.emplace();
  s.initial.object->mesh = tetra();
  s.initial.object->scale = 1.5;
  for (int t = 0; t < kT; ++t) {
    s.initial.object->rotation.push_back(Eigen::Vector3d(0, 0.1 * t, 0));
    s.initial.object->translation.push_back(Eigen::Vector3d(0, 0, 0.4 + 0.01 * t));
  }
  io::SequenceState gt;
  gt.right = hand(0.25);
  for (int t = 0; t < kT; ++t) {
    io::Points3 v(5, 3);
    v.setConstant(0.125 * t);
    gt.right->vertices.push_back(v);
  }
  gt.object = s.initial.object;
  s.ground_truth = gt;
  return s;
}

json read_json(const fs::path& p) {
  std::ifstream in(p);
  return json::parse(in);
}
void write_text(const fs::path& p, const std::string& s) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out << s;
}
void write_json(const fs::path& p, const json& j) { write_text(p, j.dump(1)); }

std::string load_error(const fs::path& dir, const io::SequenceLoadOptions& opt = {}) {
  try {
    io::load_sequence(dir, opt);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

// The error lists `file` and `text` on the same line.
::testing::AssertionResult names(const std::string& msg, const fs::path& file, const std::string& text) {
  std::istringstream ss(msg);
  for (std::string line; std::getline(ss, line);) {
    if (line.find(file.string()) != std::string::npos && line.find(text) != std::string::npos)
      return ::testing::AssertionSuccess();
  }
  return ::testing::AssertionFailure() << "no line names " << file << " with '" << text << "' in:\n" << msg;
}

}  // namespace

TEST(Sequence, RoundTrip) {
  const auto dir = fresh_dir("roundtrip");
  const io::Sequence s = make_sequence();
  io::SequenceWriteOptions wo;
  wo.png_frames = true;  // lossless, so pixels compare exactly
  io::write_sequence(dir, s, wo);
  const io::Sequence r = io::load_sequence(dir);
  EXPECT_EQ(r.name, "unit");
  EXPECT_EQ(r.hand_model, "procedural");
  ASSERT_EQ(r.num_frames(), kT);
  ASSERT_EQ(r.agents.size(), 3u);
  EXPECT_DOUBLE_EQ(r.intrinsics.fy, 22.0);
  EXPECT_EQ(r.intrinsics.width, kW);
  for (int t = 0; t < kT; ++t) {
    EXPECT_EQ(r.frames[t].source_index, t);
    EXPECT_EQ(cv::norm(r.frames[t].image, s.frames[t].image, cv::NORM_INF), 0.0) << "frame " << t;
    for (io::Agent a : s.agents) {
      const auto i = static_cast<size_t>(a);
      EXPECT_EQ(cv::norm(r.frames[t].masks[i], s.frames[t].masks[i], cv::NORM_INF), 0.0) << io::agent_name(a);
    }
    EXPECT_EQ(r.initial.left->hand_pose[t], s.initial.left->hand_pose[t]);  // shortest round-trip doubles
    EXPECT_EQ(r.initial.right->betas[t], s.initial.right->betas[t]);
    EXPECT_EQ(r.initial.object->translation[t], s.initial.object->translation[t]);
  }
  EXPECT_DOUBLE_EQ(r.initial.object->scale, 1.5);
  EXPECT_EQ(r.initial.object->mesh.num_faces(), 4);
  ASSERT_TRUE(r.ground_truth.has_value());
  ASSERT_TRUE(r.ground_truth->right.has_value());
  EXPECT_FALSE(r.ground_truth->left.has_value());
  ASSERT_EQ(r.ground_truth->right->vertices.size(), static_cast<size_t>(kT));
  EXPECT_EQ(r.ground_truth->right->vertices[3](4, 2), 0.375);
  // Posed object vertices: R(0, 0.3, 0) (1.5 v) + t, checked at the vertex (0.1, 0, 0).
  const io::Points3 p = r.initial.object->posed_vertices(3);
  EXPECT_NEAR(p(1, 0), 0.15 * std::cos(0.3), 1e-7);  // the mesh went through float32 PLY
  EXPECT_NEAR(p(1, 2), 0.43 - 0.15 * std::sin(0.3), 1e-7);
}

TEST(Sequence, JpegFramesAndOneHandSequence) {
  const auto dir = fresh_dir("onehand");
  io::Sequence s = make_sequence(false);
  s.ground_truth.reset();
  io::write_sequence(dir, s);
  EXPECT_TRUE(fs::exists(dir / "images" / "000000.jpg"));
  EXPECT_FALSE(fs::exists(dir / "gt.json"));
  const io::Sequence r = io::load_sequence(dir);
  EXPECT_FALSE(r.has(io::Agent::kLeft));
  EXPECT_TRUE(r.frames[0].masks[static_cast<size_t>(io::Agent::kLeft)].empty());
  EXPECT_FALSE(r.initial.left.has_value());
  EXPECT_FALSE(r.ground_truth.has_value());
  EXPECT_LE(cv::norm(r.frames[1].image, s.frames[1].image, cv::NORM_INF), 8.0);  // JPEG of a flat colour
}

TEST(Sequence, SubsamplingAndDownscaling) {
  const auto dir = fresh_dir("subsample");
  io::write_sequence(dir, make_sequence());
  io::SequenceLoadOptions opt;
  opt.first = 1;
  opt.stride = 2;
  opt.downscale = 2;
  const io::Sequence r = io::load_sequence(dir, opt);
  ASSERT_EQ(r.num_frames(), 2);
  EXPECT_EQ(r.frames[0].source_index, 1);
  EXPECT_EQ(r.frames[1].source_index, 3);
  EXPECT_EQ(r.initial.right->global_orient[1], hand(0.3).global_orient[3]);
  EXPECT_EQ(r.ground_truth->right->vertices.size(), 2u);
  // 16x12 -> 8x6: every pixel-space quantity halves (pixel edges at integers).
  EXPECT_EQ(r.intrinsics.width, 8);
  EXPECT_EQ(r.intrinsics.height, 6);
  EXPECT_DOUBLE_EQ(r.intrinsics.fx, 10.0);
  EXPECT_DOUBLE_EQ(r.intrinsics.fy, 11.0);
  EXPECT_DOUBLE_EQ(r.intrinsics.cx, 4.0);
  EXPECT_DOUBLE_EQ(r.intrinsics.cy, 3.0);
  const cv::Mat& m = r.frames[0].masks[0];  // right, frame 1: a 4x4 square at (0, 2) -> 2x2 at (0, 1)
  ASSERT_EQ(m.cols, 8);
  ASSERT_EQ(m.rows, 6);
  EXPECT_EQ(cv::countNonZero(m), 4);
  EXPECT_EQ(m.at<uint8_t>(1, 0), 1);
  EXPECT_EQ(m.at<uint8_t>(2, 1), 1);
  EXPECT_EQ(r.frames[0].image.cols, 8);
  opt = {};
  opt.count = 3;
  EXPECT_EQ(io::load_sequence(dir, opt).num_frames(), 3);
  opt.stride = 0;
  EXPECT_NE(load_error(dir, opt).find("stride: is 0, expected >= 1"), std::string::npos);
}

TEST(Sequence, MissingFileIsNamed) {
  const auto dir = fresh_dir("missing");
  io::write_sequence(dir, make_sequence());
  fs::remove(dir / "masks" / "left" / "000002.png");
  fs::remove(dir / "meshes" / "object_initial.ply");
  const std::string msg = load_error(dir);
  EXPECT_TRUE(names(msg, dir / "masks/left/000002.png", "is missing (named by frames[2].masks.left"));
  EXPECT_TRUE(names(msg, dir / "meshes/object_initial.ply", "is missing (named by object.mesh in initial.json)"));
  EXPECT_NE(msg.find("has 2 problems"), std::string::npos) << msg;
  const auto empty = fresh_dir("empty");
  EXPECT_TRUE(names(load_error(empty), empty / "sequence.json", "file is missing"));
}

TEST(Sequence, FrameCountMismatchIsNamed) {
  const auto dir = fresh_dir("count");
  io::write_sequence(dir, make_sequence());
  json j = read_json(dir / "initial.json");
  j["right"]["hand_pose"].erase(j["right"]["hand_pose"].size() - 1);
  j["object"]["translation"].push_back({0, 0, 1});
  write_json(dir / "initial.json", j);
  json g = read_json(dir / "gt.json");
  g["right"]["betas"] = json::array({json::array({1, 2, 3})});
  write_json(dir / "gt.json", g);
  const std::string msg = load_error(dir);
  EXPECT_TRUE(names(msg, dir / "initial.json", "right.hand_pose: has 3 frames, expected 4"));
  EXPECT_TRUE(names(msg, dir / "initial.json", "object.translation: has 5 frames, expected 4"));
  EXPECT_TRUE(names(msg, dir / "gt.json", "right.betas: has 1 frames, expected 4"));
  // ground truth can be skipped entirely
  io::SequenceLoadOptions opt;
  opt.load_ground_truth = false;
  const std::string msg2 = load_error(dir, opt);
  EXPECT_EQ(msg2.find("gt.json"), std::string::npos) << msg2;
}

TEST(Sequence, NonBinaryMaskIsNamed) {
  const auto dir = fresh_dir("nonbinary");
  io::write_sequence(dir, make_sequence());
  cv::Mat m(kH, kW, CV_8UC1, cv::Scalar(0));
  m.at<uint8_t>(3, 3) = 128;
  m.at<uint8_t>(4, 4) = 255;
  cv::imwrite((dir / "masks/object/000001.png").string(), m);
  cv::Mat colour(kH, kW, CV_8UC3, cv::Scalar(255, 0, 0));
  cv::imwrite((dir / "masks/right/000000.png").string(), colour);
  const std::string msg = load_error(dir);
  EXPECT_TRUE(names(msg, dir / "masks/object/000001.png", "is not binary: has values 128, expected only 0 and 255"));
  EXPECT_TRUE(names(msg, dir / "masks/right/000000.png", "3 channels that differ"));
}

TEST(Sequence, NanParameterIsNamed) {
  const auto dir = fresh_dir("nan");
  io::write_sequence(dir, make_sequence());
  // Python's json writes NaN as a bare token; nlohmann writes null.
  json j = read_json(dir / "initial.json");
  j["right"]["global_orient"][2][1] = "__NAN__";
  j["left"]["transl"][0][2] = nullptr;
  j["object"]["scale"] = -2.0;
  std::string text = j.dump();
  text.replace(text.find("\"__NAN__\""), 9, "NaN");
  write_text(dir / "initial.json", text);
  const std::string msg = load_error(dir);
  EXPECT_TRUE(names(msg, dir / "initial.json", "right.global_orient[2][1]: is null (NaN or Inf when written)"));
  EXPECT_TRUE(names(msg, dir / "initial.json", "left.transl[0][2]: is null"));
  EXPECT_TRUE(names(msg, dir / "initial.json", "object.scale: is -2, expected a positive number"));
  json s = read_json(dir / "sequence.json");
  s["intrinsics"]["fx"] = "wide";
  write_json(dir / "sequence.json", s);
  EXPECT_TRUE(names(load_error(dir), dir / "sequence.json", "intrinsics.fx: is a string, expected a finite number"));
  write_text(dir / "sequence.json", "{\"frames\": [");
  EXPECT_TRUE(names(load_error(dir), dir / "sequence.json", "is not valid JSON"));
}

TEST(Sequence, SizeMismatchIsNamed) {
  const auto dir = fresh_dir("size");
  io::write_sequence(dir, make_sequence());
  cv::imwrite((dir / "images/000003.jpg").string(), cv::Mat(kH, kW + 4, CV_8UC3, cv::Scalar(1, 2, 3)));
  cv::imwrite((dir / "masks/left/000001.png").string(), cv::Mat(kH - 2, kW, CV_8UC1, cv::Scalar(0)));
  write_text(dir / "images/000002.jpg", "not a jpeg");
  const std::string msg = load_error(dir);
  EXPECT_TRUE(names(msg, dir / "images/000003.jpg", "size: is 20x12, expected 16x12"));
  EXPECT_TRUE(names(msg, dir / "masks/left/000001.png", "size: is 16x10, expected 16x12"));
  EXPECT_TRUE(names(msg, dir / "images/000002.jpg", "cannot be decoded"));
  // Decoding is limited to the selected frames, existence is checked for all.
  io::SequenceLoadOptions opt;
  opt.count = 1;
  EXPECT_NO_THROW(io::load_sequence(dir, opt));
  opt.load_images = false;
  opt.count = -1;
  EXPECT_NO_THROW(io::load_sequence(dir, opt));
}

TEST(Sequence, EveryProblemIsReportedAtOnce) {
  const auto dir = fresh_dir("many");
  io::write_sequence(dir, make_sequence());
  fs::remove(dir / "images/000000.jpg");
  json s = read_json(dir / "sequence.json");
  s["agents"].push_back("tail");
  s["intrinsics"]["height"] = 0;
  write_json(dir / "sequence.json", s);
  json j = read_json(dir / "initial.json");
  j.erase("left");
  write_json(dir / "initial.json", j);
  const std::string msg = load_error(dir);
  EXPECT_TRUE(names(msg, dir / "images/000000.jpg", "is missing"));
  EXPECT_TRUE(names(msg, dir / "sequence.json", "agents[3]: is \"tail\""));
  EXPECT_TRUE(names(msg, dir / "sequence.json", "intrinsics.height: is 0"));
  EXPECT_TRUE(names(msg, dir / "initial.json", "left: is missing"));
  EXPECT_NE(msg.find("has 4 problems"), std::string::npos) << msg;
}

TEST(Sequence, HoldLabelMap) {
  const auto dir = fresh_dir("labels");
  io::write_sequence(dir, make_sequence());
  json s = read_json(dir / "sequence.json");
  s["masks"] = "label_map";
  fs::create_directories(dir / "labels");
  for (int t = 0; t < kT; ++t) {
    cv::Mat lab(kH, kW, CV_8UC1, cv::Scalar(0));
    lab(cv::Rect(0, 0, 3, 3)).setTo(150);
    lab(cv::Rect(5, 5, 2, 2)).setTo(250);
    lab(cv::Rect(10, 0, 4, 1)).setTo(50);
    if (t == 2) lab.at<uint8_t>(11, 15) = 100;
    const std::string rel = "labels/" + std::to_string(t) + ".png";
    cv::imwrite((dir / rel).string(), lab);
    s["frames"][t].erase("masks");
    s["frames"][t]["label"] = rel;
  }
  write_json(dir / "sequence.json", s);
  const std::string msg = load_error(dir);
  EXPECT_TRUE(names(msg, dir / "labels/2.png", "has label values 100, expected only 0, 50 (object)"));
  EXPECT_NE(msg.find("has 1 problem:"), std::string::npos) << msg;
  io::SequenceLoadOptions opt;
  opt.count = 2;
  const io::Sequence r = io::load_sequence(dir, opt);
  EXPECT_EQ(cv::countNonZero(r.frames[1].masks[0]), 9);  // right: 150
  EXPECT_EQ(cv::countNonZero(r.frames[1].masks[1]), 4);  // left: 250
  EXPECT_EQ(cv::countNonZero(r.frames[1].masks[2]), 4);  // object: 50
  EXPECT_EQ(r.frames[1].masks[0].at<uint8_t>(2, 2), 1);
}
