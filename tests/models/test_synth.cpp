// Synthetic generator (host/models/synth/*.cpp): identical files for a seed, masks against the posed
// ground-truth meshes projected by the test itself (and equal to the generator's ID buffer), ground-truth vertices
// equal to the hand model's output, hands touching the object while they hold it, and an initial estimate that is
// clearly worse than the truth by default and exact at noise 0.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>

#include "handsplat/io/sequence.hpp"
#include "handsplat/models/object_model.hpp"
#include "handsplat/models/synth/generator.hpp"
#include "handsplat/models/synth/mesh_raster.hpp"
#include "handsplat/models/synth/motion_script.hpp"
#include "support/temp_dir.hpp"

namespace fs = std::filesystem;
namespace io = handsplat::io;
namespace models = handsplat::models;
namespace synth = handsplat::models::synth;
namespace raster = handsplat::raster;

namespace {

fs::path models_dir() {
  const char* src = std::getenv("HANDSPLAT_SOURCE_DIR");
  return fs::path(src ? src : ".") / "data" / "models";
}

const models::HandModel& right_model() {
  static const models::HandModel m = models::HandModel::load(models_dir() / "procedural_right");
  return m;
}
const models::HandModel& left_model() {
  static const models::HandModel m = models::HandModel::load(models_dir() / "procedural_left");
  return m;
}

synth::SynthOptions small(int frames = 8) {
  synth::SynthOptions o;
  o.frames = frames;
  o.width = 64;
  o.height = 48;
  o.seed = 7;
  return o;
}

std::string read_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// A fresh subfolder of this process's temporary folder, which is removed at exit.
fs::path fresh(const std::string& name) {
  static const handsplat::test::TempDir root("test-synth");
  const fs::path d = root.path() / name;
  fs::remove_all(d);
  return d;
}

// Mean per-vertex distance between two hands' vertices over all frames.
double mean_vertex_error(const models::HandModel& model, const io::HandTrack& a, const io::HandTrack& b) {
  double sum = 0;
  int n = 0;
  for (int t = 0; t < a.num_frames(); ++t) {
    models::HandParams pa, pb;
    const auto ts = static_cast<size_t>(t);
    pa.global_orient = a.global_orient[ts], pa.pose = a.hand_pose[ts], pa.shape = a.betas[ts], pa.transl = a.transl[ts];
    pb.global_orient = b.global_orient[ts], pb.pose = b.hand_pose[ts], pb.shape = b.betas[ts], pb.transl = b.transl[ts];
    const auto va = model.forward(pa).vertices, vb = model.forward(pb).vertices;
    sum += (va - vb).rowwise().norm().sum();
    n += static_cast<int>(va.rows());
  }
  return sum / n;
}

}  // namespace

TEST(Synth, SameSeedSameFiles) {
  const auto a = fresh("a"), b = fresh("b"), c = fresh("c");
  auto opt = small(6);
  io::write_sequence(a, synth::generate_synthetic(opt, right_model(), left_model()).sequence);
  io::write_sequence(b, synth::generate_synthetic(opt, right_model(), left_model()).sequence);
  opt.seed = 8;
  io::write_sequence(c, synth::generate_synthetic(opt, right_model(), left_model()).sequence);
  int files = 0, differ_c = 0;
  for (const auto& e : fs::recursive_directory_iterator(a)) {
    if (!e.is_regular_file()) continue;
    const auto rel = fs::relative(e.path(), a);
    ASSERT_TRUE(fs::exists(b / rel)) << rel;
    EXPECT_EQ(read_bytes(e.path()), read_bytes(b / rel)) << "differs between two runs: " << rel;
    if (fs::exists(c / rel) && read_bytes(e.path()) != read_bytes(c / rel)) ++differ_c;
    ++files;
  }
  EXPECT_GE(files, 6 * 4 + 6);  // frames, three masks each, json, meshes, vertices
  EXPECT_GT(differ_c, files / 2) << "another seed should change most files";
  // What was written loads back cleanly, ground truth included.
  const io::Sequence s = io::load_sequence(a);
  EXPECT_EQ(s.num_frames(), 6);
  ASSERT_TRUE(s.ground_truth.has_value());
  EXPECT_EQ(s.ground_truth->right->vertices.size(), 6u);
  EXPECT_LT(s.initial.object->mesh.num_vertices(), s.ground_truth->object->mesh.num_vertices() / 3);
}

// Pixels whose centre lies inside a triangle of the mesh projected by the pinhole camera, without
// depth: the silhouette, computed here with nothing of the generator's rasterizer. `margin` (pixels)
// moves every edge outward (> 0) or inward (< 0), so that centres within it of an edge, where the
// rasterizer's tie rule decides, can be left out of a check.
cv::Mat silhouette(const raster::Camera& cam, const io::Points3& vertices, const io::Faces3& faces, double margin) {
  cv::Mat out(cam.height, cam.width, CV_8UC1, cv::Scalar(0));
  std::vector<Eigen::Vector2d> px(static_cast<size_t>(vertices.rows()));
  std::vector<bool> front(px.size());
  for (Eigen::Index v = 0; v < vertices.rows(); ++v) {
    const Eigen::Vector4d x = cam.world_to_camera * Eigen::Vector4d(vertices(v, 0), vertices(v, 1), vertices(v, 2), 1);
    front[static_cast<size_t>(v)] = x.z() > cam.near;
    px[static_cast<size_t>(v)] = {cam.fx * x.x() / x.z() + cam.cx, cam.fy * x.y() / x.z() + cam.cy};
  }
  for (Eigen::Index f = 0; f < faces.rows(); ++f) {
    const auto i = static_cast<size_t>(faces(f, 0)), j = static_cast<size_t>(faces(f, 1)),
               k = static_cast<size_t>(faces(f, 2));
    if (!front[i] || !front[j] || !front[k]) continue;
    const Eigen::Vector2d p[3] = {px[i], px[j], px[k]};
    const double area = (p[1] - p[0]).x() * (p[2] - p[0]).y() - (p[1] - p[0]).y() * (p[2] - p[0]).x();
    if (std::abs(area) < 1e-12) continue;
    const double sign = area > 0 ? 1.0 : -1.0;  // either winding: the silhouette ignores facing
    const int x0 = std::max(0, static_cast<int>(std::floor(std::min({p[0].x(), p[1].x(), p[2].x()}) - 1)));
    const int x1 = std::min(cam.width - 1, static_cast<int>(std::ceil(std::max({p[0].x(), p[1].x(), p[2].x()}) + 1)));
    const int y0 = std::max(0, static_cast<int>(std::floor(std::min({p[0].y(), p[1].y(), p[2].y()}) - 1)));
    const int y1 = std::min(cam.height - 1, static_cast<int>(std::ceil(std::max({p[0].y(), p[1].y(), p[2].y()}) + 1)));
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const Eigen::Vector2d q(x + 0.5, y + 0.5);
        bool inside = true;
        for (int e = 0; e < 3 && inside; ++e) {
          const Eigen::Vector2d a = p[e], d = p[(e + 1) % 3] - p[e];
          const double dist = sign * (d.x() * (q - a).y() - d.y() * (q - a).x()) / d.norm();  // > 0 inside
          inside = dist >= -margin;
        }
        if (inside) out.at<uint8_t>(y, x) = 1;
      }
  }
  return out;
}

// The masks against the posed ground-truth meshes projected here (silhouette() above, not the
// generator's rasterizer nor its ID buffer): every mask pixel lies on its agent's silhouette, every
// pixel well inside an agent's silhouette and off every other agent's is in its mask, masks are
// exclusive, a hand's mask loses the pixels another agent hides, and each agent is seen.
TEST(Synth, MasksCoverTheProjectedGroundTruthMeshes) {
  auto opt = small();
  opt.supersample = 1;  // masks sampled at pixel centres, like silhouette()
  const auto out = synth::generate_synthetic(opt, right_model(), left_model());
  const io::Sequence& s = out.sequence;
  const auto& gt = *s.ground_truth;
  const raster::Camera cam = s.intrinsics.camera();
  // Centres within a hundredth of a pixel of an edge are the rasterizer's tie rule's to decide.
  constexpr double kEdge = 0.01;
  std::array<int, 3> visible_frames{};
  int occluded_hand_pixels = 0;
  for (int t = 0; t < s.num_frames(); ++t) {
    const auto ts = static_cast<size_t>(t);
    const io::Points3 verts[3] = {gt.right->vertices[ts], gt.left->vertices[ts], gt.object->posed_vertices(t)};
    const io::Faces3 faces[3] = {right_model().data().faces, left_model().data().faces, gt.object->mesh.faces};
    std::array<cv::Mat, 3> loose, strict;
    for (int a = 0; a < 3; ++a) {
      loose[static_cast<size_t>(a)] = silhouette(cam, verts[a], faces[a], kEdge);
      strict[static_cast<size_t>(a)] = silhouette(cam, verts[a], faces[a], -kEdge);
    }
    for (int a = 0; a < 3; ++a) {
      const auto as = static_cast<size_t>(a);
      const cv::Mat m = s.frames[ts].masks[as] > 0;
      ASSERT_EQ(s.frames[ts].masks[as].type(), CV_8UC1);
      EXPECT_EQ(cv::countNonZero(m & (loose[as] == 0)), 0) << "frame " << t << " agent " << a << ": mask off its mesh";
      cv::Mat others = cv::Mat::zeros(m.size(), CV_8UC1);
      for (int b = 0; b < 3; ++b)
        if (b != a) others |= loose[static_cast<size_t>(b)];
      const cv::Mat alone = (strict[as] > 0) & (others == 0);
      EXPECT_EQ(cv::countNonZero(alone & ~m), 0) << "frame " << t << " agent " << a << ": unoccluded pixel missing";
      visible_frames[as] += cv::countNonZero(m) > 20;
    }
    // Occlusion: pixels of the right hand's silhouette that another agent hides are not in its mask.
    occluded_hand_pixels += cv::countNonZero(strict[0]) - cv::countNonZero(s.frames[ts].masks[0]);
    const cv::Mat sum = s.frames[ts].masks[0] + s.frames[ts].masks[1] + s.frames[ts].masks[2];
    EXPECT_EQ(cv::countNonZero(sum > 1), 0) << "frame " << t << ": masks overlap";
  }
  for (int a = 0; a < 3; ++a) EXPECT_GE(visible_frames[static_cast<size_t>(a)], s.num_frames() / 2) << "agent " << a;
  EXPECT_GT(occluded_hand_pixels, 0);
}

// The masks are the generator's ID buffer: what it writes and what it keeps agree.
TEST(Synth, MasksAreTheGeneratorsIdBuffer) {
  auto opt = small(3);
  opt.supersample = 1;
  const auto out = synth::generate_synthetic(opt, right_model(), left_model());
  for (int t = 0; t < out.sequence.num_frames(); ++t)
    for (int a = 0; a < 3; ++a) {
      const cv::Mat& m = out.sequence.frames[static_cast<size_t>(t)].masks[static_cast<size_t>(a)];
      const cv::Mat from_ids = (out.ids[static_cast<size_t>(t)] == a + 1) / 255;
      EXPECT_EQ(cv::countNonZero(m != from_ids), 0) << "frame " << t << " agent " << a;
    }
}

TEST(Synth, GroundTruthIsConsistentAndHandsTouchWhileHolding) {
  const auto out = synth::generate_synthetic(small(12), right_model(), left_model());
  const auto& gt = *out.sequence.ground_truth;
  const synth::SurfaceDistance sdf(gt.object->mesh);
  double near_hold = 0, deepest = 0;
  int holds = 0;
  for (int t = 0; t < 12; ++t) {
    const auto ts = static_cast<size_t>(t);
    models::HandParams p;
    p.global_orient = gt.right->global_orient[ts];
    p.pose = gt.right->hand_pose[ts];
    p.shape = gt.right->betas[ts];
    p.transl = gt.right->transl[ts];
    EXPECT_LT((right_model().forward(p).vertices - gt.right->vertices[ts]).cwiseAbs().maxCoeff(), 1e-12);
    // Distance of each hand to the object surface, in the object frame.
    const Eigen::Matrix3d R = models::rodrigues(gt.object->rotation[ts]);
    const double s = static_cast<double>(t) / 11;
    for (int side = 0; side < 2; ++side) {
      const bool holding = side == 0 ? (s > 0.13 && s < 0.69) : (s > 0.39);
      if (!holding) continue;
      const io::Points3& v = side == 0 ? gt.right->vertices[ts] : gt.left->vertices[ts];
      double closest = 1;
      for (int i = 0; i < v.rows(); ++i) {
        const Eigen::Vector3d q = R.transpose() * (v.row(i).transpose() - gt.object->translation[ts]);
        const double d = sdf(q);
        closest = std::min(closest, d);
      }
      near_hold = std::max(near_hold, closest);
      deepest = std::min(deepest, closest);
      ++holds;
    }
  }
  EXPECT_GT(holds, 8);
  EXPECT_LT(near_hold, 0.004) << "a holding hand is off the surface";
  EXPECT_GT(deepest, -0.008) << "a holding hand sinks into the object";
}

TEST(Synth, InitialEstimateIsWorseByDefaultAndExactAtZeroNoise) {
  auto opt = small(6);
  const auto noisy = synth::generate_synthetic(opt, right_model(), left_model()).sequence;
  opt.noise = 0;
  const auto exact = synth::generate_synthetic(opt, right_model(), left_model()).sequence;
  for (const auto* s : {&noisy, &exact}) {
    const double er = mean_vertex_error(right_model(), *s->initial.right, *s->ground_truth->right);
    const double el = mean_vertex_error(left_model(), *s->initial.left, *s->ground_truth->left);
    if (s == &noisy) {
      EXPECT_GT(er, 0.01) << "right hand initial error (m)";
      EXPECT_GT(el, 0.01) << "left hand initial error (m)";
      EXPECT_LT(er, 0.15);
    } else {
      EXPECT_LT(er, 1e-12);
      EXPECT_LT(el, 1e-12);
    }
  }
  // Hand-object relative translation changes (what CD_h measures); not only a common shift.
  const auto rel = [](const io::SequenceState& st, int t) {
    return (st.right->transl[static_cast<size_t>(t)] - st.object->translation[static_cast<size_t>(t)]).eval();
  };
  double rel_err = 0;
  for (int t = 0; t < 6; ++t) rel_err += (rel(noisy.initial, t) - rel(*noisy.ground_truth, t)).norm() / 6;
  EXPECT_GT(rel_err, 0.005);
  EXPECT_LT(noisy.initial.object->mesh.num_vertices(), noisy.ground_truth->object->mesh.num_vertices());
}

TEST(Synth, AnyMeshCanBePassedAndBadOptionsThrow) {
  const auto dir = fresh("mesh");
  fs::create_directories(dir);
  // A tetrahedron in millimetres: rescaled to hand-held size.
  io::TriMesh m;
  m.vertices.resize(4, 3);
  m.vertices << 0, 0, 0, 120, 0, 0, 0, 120, 0, 0, 0, 120;
  m.faces.resize(4, 3);
  m.faces << 0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3;
  io::write_mesh(dir / "tet.obj", m);
  auto opt = small(3);
  opt.object_mesh = dir / "tet.obj";
  const auto out = synth::generate_synthetic(opt, right_model(), left_model());
  const io::TriMesh& obj = out.sequence.ground_truth->object->mesh;
  const Eigen::Vector3d ext = obj.vertices.colwise().maxCoeff() - obj.vertices.colwise().minCoeff();
  EXPECT_NEAR(ext.maxCoeff(), 0.16, 1e-9);
  opt = small(3);
  opt.object = "teapot";
  EXPECT_THROW(synth::generate_synthetic(opt, right_model(), left_model()), std::runtime_error);
  opt = small(0);
  EXPECT_THROW(synth::generate_synthetic(opt, right_model(), left_model()), std::runtime_error);
  EXPECT_THROW(synth::generate_synthetic(small(), left_model(), right_model()), std::runtime_error);
  EXPECT_THROW(synth::find_models_dir(dir, "", ""), std::runtime_error);
  EXPECT_EQ(synth::find_models_dir(models_dir(), "", ""), models_dir());
}

TEST(Synth, FlatShadingRendersTheAlbedoAlone) {
  // The rasterizer: a tilted, uniformly coloured quad in front of another; flat pixels are each
  // surface's colour exactly wherever the ID buffer says that surface, Lambert ones are darker.
  handsplat::raster::Camera cam;
  cam.width = 32, cam.height = 24, cam.fx = cam.fy = 40, cam.cx = 16, cam.cy = 12;
  std::vector<synth::RasterMesh> meshes(2);
  const Eigen::Vector3d colour[2] = {{0.8, 0.3, 0.1}, {0.2, 0.6, 0.9}};
  for (int k = 0; k < 2; ++k) {
    auto& m = meshes[static_cast<size_t>(k)];
    const double z = 1.0 + 0.5 * k, tilt = 0.4 * (k + 1);
    m.vertices.resize(4, 3);
    m.vertices << -0.4, -0.3, z - tilt * 0.4, 0.1 + 0.3 * k, -0.3, z + tilt * 0.1, 0.1 + 0.3 * k, 0.3, z + tilt * 0.1,
        -0.4, 0.3, z - tilt * 0.4;
    m.faces.resize(2, 3);
    m.faces << 0, 1, 2, 0, 2, 3;
    m.colors.resize(4, 3);
    m.colors.rowwise() = colour[k].transpose();
    m.id = k + 1;
  }
  synth::Shading flat;
  flat.model = synth::ShadingModel::kFlat;
  const auto f = synth::render_meshes(cam, meshes, flat);
  const auto l = synth::render_meshes(cam, meshes);
  int covered[2] = {0, 0}, darker = 0;
  for (int y = 0; y < cam.height; ++y)
    for (int x = 0; x < cam.width; ++x) {
      const int id = f.id_at(x, y);
      ASSERT_EQ(id, l.id_at(x, y)) << "shading changed the geometry at " << x << "," << y;
      for (int c = 0; c < 3; ++c) {
        const float want = id ? static_cast<float>(colour[id - 1][c]) : 0.f;
        ASSERT_EQ(f.r(x, y, c), want) << "pixel " << x << "," << y << " channel " << c << " id " << id;
        if (id) ASSERT_LE(l.r(x, y, c), f.r(x, y, c) + 1e-6f);
      }
      if (id) {
        ++covered[id - 1];
        darker += l.r(x, y, 0) < f.r(x, y, 0) - 1e-3f;
      }
    }
  EXPECT_GT(covered[0], 20);
  EXPECT_GT(covered[1], 20);
  EXPECT_GT(darker, (covered[0] + covered[1]) / 2) << "Lambert should shade most pixels below their albedo";
}

TEST(Synth, FlatSequenceDiffersOnlyInItsFramesAndRecordsItsShading) {
  auto opt = small(4);
  opt.supersample = 1;  // each pixel one surface sample, so flat pixels are albedos exactly
  const auto lit = synth::generate_synthetic(opt, right_model(), left_model());
  opt.shading = synth::ShadingModel::kFlat;
  const auto flat = synth::generate_synthetic(opt, right_model(), left_model());
  EXPECT_TRUE(lit.sequence.generator.empty()) << "lambert must write what it wrote before --shading existed";
  EXPECT_EQ(flat.sequence.generator.at("shading"), "flat");
  EXPECT_EQ(flat.sequence.name, lit.sequence.name + "_flat");
  EXPECT_EQ(synth::parse_shading("flat"), synth::ShadingModel::kFlat);
  EXPECT_THROW(synth::parse_shading("phong"), std::runtime_error);
  // The object's albedos: its base colour, the darker checker cells and the label band (generator.cpp).
  const Eigen::Vector3d base = flat.sequence.ground_truth->object->mesh.colors.row(0).transpose();
  auto rgb8 = [](const Eigen::Vector3d& v) {
    cv::Vec3b b;
    for (int c = 0; c < 3; ++c)
      b[c] = static_cast<uint8_t>(std::lround(std::clamp(static_cast<float>(v[c]), 0.f, 1.f) * 255.0f));
    return b;
  };
  const cv::Vec3b albedos[3] = {rgb8(base), rgb8(base * 0.72), rgb8(Eigen::Vector3d(0.92, 0.90, 0.85))};
  int image_diff = 0, object_px = 0, hand_px = 0;
  for (int t = 0; t < 4; ++t) {
    const auto ts = static_cast<size_t>(t);
    const cv::Mat& a = lit.sequence.frames[ts].image;
    const cv::Mat& b = flat.sequence.frames[ts].image;
    ASSERT_EQ(cv::countNonZero(lit.ids[ts] != flat.ids[ts]), 0) << "frame " << t << ": the ID buffer changed";
    for (int k = 0; k < 3; ++k)
      ASSERT_EQ(cv::countNonZero(lit.sequence.frames[ts].masks[k] != flat.sequence.frames[ts].masks[k]), 0);
    for (int y = 0; y < a.rows; ++y)
      for (int x = 0; x < a.cols; ++x) {
        const int id = flat.ids[ts].at<int>(y, x);
        const cv::Vec3b pa = a.at<cv::Vec3b>(y, x), pb = b.at<cv::Vec3b>(y, x);
        image_diff += pa != pb;
        if (id == 0) {
          ASSERT_EQ(pa, pb) << "background pixel " << x << "," << y;
        } else if (id == 3) {
          ++object_px;
          EXPECT_TRUE(pb == albedos[0] || pb == albedos[1] || pb == albedos[2])
              << "frame " << t << " object pixel " << x << "," << y << " is " << pb << ", not an albedo";
        } else {
          // Hands: Lambert is the flat albedo times one shade factor in [ambient, ambient + diffuse]
          // for all three channels (up to 8-bit rounding).
          ++hand_px;
          int c_max = 0;
          for (int c = 1; c < 3; ++c)
            if (pb[c] > pb[c_max]) c_max = c;
          ASSERT_GT(pb[c_max], 60);
          const double shade = static_cast<double>(pa[c_max]) / pb[c_max];
          EXPECT_GE(shade, 0.35 - 0.02);
          EXPECT_LE(shade, 1.0 + 0.02);
          for (int c = 0; c < 3; ++c) EXPECT_NEAR(pa[c], shade * pb[c], 1.6) << "hand pixel " << x << "," << y;
        }
      }
  }
  EXPECT_GT(image_diff, 100) << "flat frames should differ from lit ones";
  EXPECT_GT(object_px, 50);
  EXPECT_GT(hand_px, 50);
  // Everything but the frames and the recorded shading is the lit sequence's.
  const auto dl = fresh("lit"), df = fresh("flat");
  io::write_sequence(dl, lit.sequence);
  io::write_sequence(df, flat.sequence);
  for (const char* f : {"initial.json", "gt.json", "masks/right/000002.png", "masks/object/000003.png"})
    EXPECT_EQ(read_bytes(dl / f), read_bytes(df / f)) << f;
  EXPECT_NE(read_bytes(dl / "images/000001.jpg"), read_bytes(df / "images/000001.jpg"));
  EXPECT_EQ(read_bytes(dl / "sequence.json").find("generator"), std::string::npos);
  const io::Sequence back = io::load_sequence(df);
  EXPECT_EQ(back.generator.at("shading"), "flat");
  EXPECT_EQ(back.name, flat.sequence.name);
}
