// Synthetic sequence generator (include/handsplat/models/synth/generator.hpp): script the motion,
// render every frame with the mesh rasterizer (skin-toned hands, a textured object, a soft background;
// lit, or flat: the albedo alone),
// cut masks from the ID buffer, corrupt the truth into the initial estimate. Deterministic for a seed.
#include "handsplat/models/synth/generator.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <random>
#include <stdexcept>

#include "handsplat/io/mesh_io.hpp"
#include "handsplat/models/object_model.hpp"
#include "handsplat/models/object_shapes.hpp"
#include "handsplat/models/synth/mesh_raster.hpp"
#include "handsplat/models/synth/motion_script.hpp"
#include "handsplat/models/synth/noise_model.hpp"

namespace handsplat::models::synth {

namespace fs = std::filesystem;

namespace {

constexpr int kIdRight = static_cast<int>(io::Agent::kRight) + 1;
constexpr int kIdLeft = static_cast<int>(io::Agent::kLeft) + 1;
constexpr int kIdObject = static_cast<int>(io::Agent::kObject) + 1;

io::TriMesh load_object(const SynthOptions& opt) {
  if (opt.object_mesh.empty()) return make_builtin_object(opt.object);
  io::TriMesh m = io::read_mesh(opt.object_mesh);
  const Eigen::Vector3d lo = m.vertices.colwise().minCoeff(), hi = m.vertices.colwise().maxCoeff();
  m.vertices.rowwise() -= (0.5 * (lo + hi)).transpose();
  const double extent = (hi - lo).maxCoeff();
  if (extent < 0.05 || extent > 0.30) m.vertices *= 0.16 / extent;
  if (!m.has_colors()) {
    m.colors.resize(m.vertices.rows(), 3);
    m.colors.rowwise() = Eigen::RowVector3d(0.72, 0.36, 0.42);
  }
  return m;
}

// Skin: one tone per person, a little low-frequency variation, lighter palms.
io::Points3 skin_colours(const HandModel& model, const Eigen::Vector3d& tone) {
  HandParams rest;
  if (!model.flat_hand_mean()) rest.pose = -model.data().hands_mean;  // full pose zero
  const HandOutput o = model.forward(rest);
  io::TriMesh tm;
  tm.vertices = o.vertices;
  tm.faces = model.data().faces;
  const io::Points3 n = mesh_vertex_normals(tm);
  io::Points3 c(o.vertices.rows(), 3);
  for (Eigen::Index i = 0; i < c.rows(); ++i) {
    const Eigen::Vector3d p = o.vertices.row(i).transpose();
    double k = 1.0 + 0.05 * std::sin(90 * p.x()) * std::sin(70 * p.z() + 1.0) + 0.03 * std::sin(150 * p.y());
    if (n(i, 1) < -0.5) k *= 1.08;  // the palm side of the procedural and MANO layouts is -y
    c.row(i) = (tone * k).cwiseMin(1.0).transpose();
  }
  return c;
}

// Checker plus a band in the object frame: texture the estimate can latch on to.
Eigen::Vector3d object_texture(const Eigen::Vector3d& p, const Eigen::Vector3d& albedo) {
  const double cell = 0.025;
  const int parity = (static_cast<int>(std::floor(p.x() / cell)) + static_cast<int>(std::floor(p.y() / cell)) +
                      static_cast<int>(std::floor(p.z() / cell))) &
                     1;
  Eigen::Vector3d c = albedo * (parity ? 1.0 : 0.72);
  if (std::abs(p.y() - 0.01) < 0.008) c = Eigen::Vector3d(0.92, 0.90, 0.85);  // a light label band
  return c;
}

}  // namespace

SynthOutput generate_synthetic(const SynthOptions& opt, const HandModel& right, const HandModel& left) {
  if (opt.frames < 1 || opt.width < 16 || opt.height < 16 || opt.supersample < 1 || !(opt.focal > 0))
    throw std::runtime_error(
        fmt::format("synth: {} frames of {}x{} (supersample {}, focal {}): expected >= 1 frame "
                    "of at least 16x16",
                    opt.frames, opt.width, opt.height, opt.supersample, opt.focal));
  if (!right.is_right() || left.is_right())
    throw std::runtime_error("synth: expected a right-hand and a left-hand model");
  if (!(opt.noise >= 0)) throw std::runtime_error(fmt::format("synth: noise level {} must be >= 0", opt.noise));
  const io::TriMesh object = load_object(opt);
  const io::TriMesh coarse = coarsen_mesh(object, 9, 3);

  MotionOptions mo;
  mo.frames = opt.frames;
  mo.seed = opt.seed;
  const std::vector<MotionFrame> motion = script_motion(object, right, left, mo);

  std::mt19937_64 rng(opt.seed + 99);
  const Eigen::Vector3d tones[] = {{0.88, 0.68, 0.56}, {0.78, 0.57, 0.44}, {0.60, 0.42, 0.31}, {0.93, 0.76, 0.66}};
  const Eigen::Vector3d tone = tones[rng() % 4];
  const io::Points3 skin_r = skin_colours(right, tone);
  const io::Points3 skin_l = skin_colours(left, tone);

  SynthOutput out;
  io::Sequence& seq = out.sequence;
  seq.name =
      fmt::format("synth_{}_seed{}", opt.object_mesh.empty() ? opt.object : opt.object_mesh.stem().string(), opt.seed);
  // Only a non-default shading is recorded, so lambert sequences stay byte-identical to earlier ones.
  if (opt.shading != ShadingModel::kLambert) {
    seq.name += std::string("_") + shading_name(opt.shading);
    seq.generator["shading"] = shading_name(opt.shading);
  }
  const std::string model_name = right.data().name;
  seq.hand_model = model_name.substr(0, model_name.find('_'));
  seq.intrinsics = {
      opt.focal * opt.width, opt.focal * opt.width, opt.width / 2.0, opt.height / 2.0, opt.width, opt.height};
  seq.agents = {io::Agent::kRight, io::Agent::kLeft, io::Agent::kObject};

  io::SequenceState gt;
  gt.right.emplace();
  gt.left.emplace();
  gt.right->flat_hand_mean = right.flat_hand_mean();
  gt.left->flat_hand_mean = left.flat_hand_mean();
  gt.object.emplace();
  gt.object->mesh = object;
  gt.object->scale = 1.0;

  const int k = opt.supersample;
  raster::Camera cam = seq.intrinsics.camera();
  cam.width *= k;
  cam.height *= k;
  cam.fx *= k;
  cam.fy *= k;
  cam.cx *= k;
  cam.cy *= k;
  const ObjectModel object_model(object, 1.0, "synthetic object");

  for (int t = 0; t < opt.frames; ++t) {
    const MotionFrame& mf = motion[static_cast<size_t>(t)];
    const HandOutput hr = right.forward(mf.right.params);
    const HandOutput hl = left.forward(mf.left.params);
    for (auto [track, frame, output] : {std::tuple{&*gt.right, &mf.right, &hr}, std::tuple{&*gt.left, &mf.left, &hl}}) {
      track->global_orient.push_back(frame->params.global_orient);
      track->transl.push_back(frame->params.transl);
      track->hand_pose.push_back(frame->params.pose);
      track->betas.push_back(frame->params.shape);
      track->vertices.push_back(output->vertices);
    }
    gt.object->rotation.push_back(mf.object.rotation);
    gt.object->translation.push_back(mf.object.translation);

    std::vector<RasterMesh> meshes(3);
    meshes[0].vertices = hr.vertices;
    meshes[0].faces = right.data().faces;
    meshes[0].colors = skin_r;
    meshes[0].id = kIdRight;
    meshes[1].vertices = hl.vertices;
    meshes[1].faces = left.data().faces;
    meshes[1].colors = skin_l;
    meshes[1].id = kIdLeft;
    meshes[2].vertices = object_model.posed_vertices(mf.object);
    meshes[2].faces = object.faces;
    meshes[2].colors = object.colors;
    meshes[2].tex_coords = object.vertices;
    meshes[2].texture = object_texture;
    meshes[2].id = kIdObject;
    // Background: a soft vertical gradient, filled in at the supersampled resolution so that edge
    // pixels blend with it as a camera would.
    Shading shading;
    shading.model = opt.shading;
    MeshImage hi = render_meshes(cam, meshes, shading);
    for (int y = 0; y < hi.height; ++y) {
      const double v = (y + 0.5) / hi.height;
      const Eigen::Vector3d bg = (1 - v) * Eigen::Vector3d(0.42, 0.45, 0.50) + v * Eigen::Vector3d(0.27, 0.26, 0.27);
      for (int x = 0; x < hi.width; ++x) {
        const size_t pix = static_cast<size_t>(y) * hi.width + x;
        if (hi.id[pix] != 0) continue;
        for (int c = 0; c < 3; ++c) hi.rgb[pix * 3 + static_cast<size_t>(c)] = static_cast<float>(bg[c]);
      }
    }
    const MeshImage img = downsample(hi, k);

    io::SequenceFrame fr;
    fr.source_index = t;
    fr.image = img.to_rgb8();
    cv::Mat ids(opt.height, opt.width, CV_32SC1);
    for (int y = 0; y < opt.height; ++y) {
      auto* irow = ids.ptr<int>(y);
      for (int x = 0; x < opt.width; ++x) irow[x] = img.id_at(x, y);
    }
    for (io::Agent a : seq.agents) fr.masks[static_cast<size_t>(a)] = img.mask(static_cast<int>(a) + 1);
    seq.frames.push_back(std::move(fr));
    out.ids.push_back(ids);
  }

  NoiseOptions no;
  no.level = opt.noise;
  no.seed = opt.seed;
  seq.initial = corrupt_estimate(gt, coarse, right, left, no);
  seq.ground_truth = std::move(gt);
  return out;
}

const char* shading_name(ShadingModel shading) { return shading == ShadingModel::kFlat ? "flat" : "lambert"; }

ShadingModel parse_shading(const std::string& name) {
  if (name == "lambert") return ShadingModel::kLambert;
  if (name == "flat") return ShadingModel::kFlat;
  throw std::runtime_error(fmt::format("shading '{}': expected \"lambert\" or \"flat\"", name));
}

fs::path find_models_dir(const fs::path& explicit_dir, const fs::path& exe_dir, const fs::path& source_hint) {
  auto ok = [](const fs::path& d) {
    return fs::is_directory(d / "procedural_right") && fs::is_directory(d / "procedural_left");
  };
  if (!explicit_dir.empty()) {
    if (!ok(explicit_dir))
      throw std::runtime_error(
          fmt::format("{}: expected a folder holding procedural_right/ and procedural_left/", explicit_dir.string()));
    return explicit_dir;
  }
  std::vector<fs::path> tried;
  if (const char* env = std::getenv("HANDSPLAT_MODELS_DIR")) tried.emplace_back(env);
  if (const char* src = std::getenv("HANDSPLAT_SOURCE_DIR")) tried.push_back(fs::path(src) / "data" / "models");
  if (!exe_dir.empty()) {
    fs::path d = exe_dir;
    for (int up = 0; up <= 3; ++up, d = d.parent_path()) tried.push_back(d / "data" / "models");
  }
  if (!source_hint.empty()) tried.push_back(source_hint / "data" / "models");
  for (const auto& d : tried)
    if (ok(d)) return d;
  std::string list;
  for (const auto& d : tried) list += "\n  " + d.string();
  throw std::runtime_error(
      "cannot find the hand models (procedural_right/, procedural_left/); pass --models DIR or set "
      "HANDSPLAT_MODELS_DIR. Tried:" +
      list);
}

}  // namespace handsplat::models::synth
