// The reconstruction's files. Renders reuse SceneRenderer, so what is written is exactly what the joint
// stage optimised; one rendering pass per stage gives its PSNR (union and per agent) and diagnostics.
// Partners: include/handsplat/train/outputs.hpp, host/train/diagnostics.cpp.
#include "handsplat/train/outputs.hpp"

#include <fmt/format.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

#include "handsplat/io/atomic_file.hpp"
#include "handsplat/io/exr_image.hpp"
#include "handsplat/io/gaussian_ply.hpp"
#include "handsplat/io/mesh_io.hpp"
#include "handsplat/io/png_image.hpp"
#include "handsplat/io/video.hpp"
#include "handsplat/train/diagnostics.hpp"
#include "handsplat/train/op_options.hpp"
#include "handsplat/train/scene.hpp"
#include "handsplat/train/targets.hpp"

namespace handsplat::train {

namespace fs = std::filesystem;

namespace {

constexpr float kShC0 = 0.28209479177387814f;

std::vector<float> interleave(const std::vector<float>& planar, int channels, size_t pixels) {
  std::vector<float> out(planar.size());
  for (size_t p = 0; p < pixels; ++p)
    for (int c = 0; c < channels; ++c) out[p * channels + c] = planar[c * pixels + p];
  return out;
}

cv::Mat to_rgb8(const std::vector<float>& planar, int w, int h) {
  cv::Mat m(h, w, CV_8UC3);
  const size_t P = static_cast<size_t>(w) * h;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) {
        const float v = planar[c * P + static_cast<size_t>(y) * w + x];
        m.at<cv::Vec3b>(y, x)[c] =
            static_cast<uint8_t>(std::lround(std::clamp(std::isfinite(v) ? v : 0.f, 0.f, 1.f) * 255.f));
      }
  return m;
}

nlohmann::json vec(const double* v, int n) { return std::vector<double>(v, v + n); }

}  // namespace

void write_canonical_ply(const fs::path& path, const raster::Gaussians& canonical) {
  raster::Gaussians g = canonical;
  g.color_mode = raster::ColorMode::sh(0);
  for (auto& c : g.colors) c = (c - 0.5f) / kShC0;
  for (auto& o : g.opacities) o = std::clamp(o, 1e-4f, 1.f - 1e-4f);
  for (auto& s : g.scales) s = std::max(s, 1e-8f);
  io::write_gaussian_ply(path, io::deactivate(g));
}

PredictionTracks tracks_of(const io::Sequence& sequence, const std::vector<AgentModel*>& agents,
                           const std::vector<float>& object_points) {
  PredictionTracks p;
  for (auto* a : agents) {
    switch (a->spec().which) {
      case io::Agent::kRight:
        p.right = to_hand_track(a->track, *sequence.initial.right);
        break;
      case io::Agent::kLeft:
        p.left = to_hand_track(a->track, *sequence.initial.left);
        break;
      case io::Agent::kObject:
        p.object = to_object_track(a->track, *sequence.initial.object);
        break;
    }
  }
  p.object_points = object_points;
  return p;
}

void write_prediction_folder(const fs::path& dir, const io::Sequence& sequence, const PredictionTracks& tracks) {
  if (!tracks.object) throw std::runtime_error("write_prediction_folder: the prediction format needs an object");
  fs::create_directories(dir);
  eval::Prediction p;
  p.dir = dir;
  p.hand_model = sequence.hand_model;
  for (const auto& f : sequence.frames) p.frames.push_back(f.source_index);
  p.frames_listed = true;
  const size_t T = sequence.frames.size();
  if (tracks.right) p.right = eval::PredictedHand{*tracks.right, std::vector<bool>(T, true)};
  if (tracks.left) p.left = eval::PredictedHand{*tracks.left, std::vector<bool>(T, true)};
  p.object = *tracks.object;
  p.object_file = "object.ply";
  // The points as tiny grey Gaussians: only x, y, z matter to the evaluation.
  raster::Gaussians g;
  g.color_mode = raster::ColorMode::sh(0);
  g.resize(tracks.object_points.size() / 3);
  g.means = tracks.object_points;
  for (size_t i = 0; i < g.size(); ++i) {
    g.quats[i * 4] = 1.f;
    for (int c = 0; c < 3; ++c) g.scales[i * 3 + c] = 1e-3f;
    g.opacities[i] = 0.5f;
  }
  io::write_gaussian_ply(dir / p.object_file, io::deactivate(g));
  eval::write_prediction_json(dir, p);
}

io::TriMesh posed_mesh(const AgentModel& agent, const io::Sequence& seq, int t) {
  if (t < 0 || t >= agent.track.frames)
    throw std::out_of_range(
        fmt::format("posed_mesh: frame {} of {}, expected 0..{}", t, agent.name(), agent.track.frames - 1));
  if (agent.is_hand()) {
    const auto p = models::HandParams::from_vector(
        Eigen::Map<const Eigen::Matrix<double, models::kNumParams, 1>>(agent.track.row(t)));
    const auto& model = *agent.spec().hand;
    io::TriMesh m;
    m.vertices = model.forward(p).vertices;
    m.faces = model.data().faces;
    return m;
  }
  const double* r = agent.track.row(t);
  io::ObjectTrack pose;
  pose.mesh = seq.initial.object->mesh;
  pose.scale = agent.spec().object_scale;
  pose.rotation.emplace_back(r[0], r[1], r[2]);
  pose.translation.emplace_back(r[3], r[4], r[5]);
  io::TriMesh m = pose.mesh;
  m.vertices = pose.posed_vertices(0);
  return m;
}

raster::Camera side_camera(const raster::Camera& input, const Eigen::Vector3d& centre, double degrees) {
  raster::Camera cam = input;
  const Eigen::Matrix3d R = Eigen::AngleAxisd(degrees * M_PI / 180.0, Eigen::Vector3d::UnitY()).toRotationMatrix();
  Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
  M.topLeftCorner<3, 3>() = R;
  M.topRightCorner<3, 1>() = centre - R * centre;
  cam.world_to_camera = M * input.world_to_camera;
  return cam;
}

namespace {

// The object's mean position when there is one (the side view is about hands touching it), else the
// hands' mean translation.
Eigen::Vector3d scene_centre(const io::Sequence& seq, const std::vector<AgentModel*>& agents) {
  Eigen::Vector3d hands = Eigen::Vector3d::Zero(), object = Eigen::Vector3d::Zero();
  int nh = 0, no = 0;
  for (auto* a : agents) {
    const int col = a->is_hand() ? models::kGammaOffset : 3;
    for (int t = 0; t < seq.num_frames(); ++t) {
      const Eigen::Vector3d x(a->track.row(t)[col], a->track.row(t)[col + 1], a->track.row(t)[col + 2]);
      if (a->is_hand()) {
        hands += x;
        ++nh;
      } else {
        object += x;
        ++no;
      }
    }
  }
  if (no) return object / no;
  return nh ? Eigen::Vector3d(hands / nh) : Eigen::Vector3d(0, 0, 0.5);
}

// Accumulates the union and per-agent PSNR of one pass and hands the sampled frames to the diagnostics.
class PsnrPass {
 public:
  PsnrPass(const io::Sequence& seq, DiagnosticWriter* diagnostics)
      : seq_(seq), targets_(seq), diagnostics_(diagnostics) {}

  void add(int t, const std::vector<float>& render) {
    targets_.host_planes(t, std::nullopt, gt_, mask_, union_);
    const auto p = masked_psnr(render, gt_, union_);
    if (p && std::isfinite(*p)) {
      union_sum_ += *p;
      ++union_n_;
    }
    // gt_ is the frame inside the union, which holds every agent's mask: the same target serves all.
    const auto& f = seq_.frames[static_cast<size_t>(t)];
    for (io::Agent a : seq_.agents) {
      const cv::Mat& m = f.masks[static_cast<size_t>(a)];
      own_.resize(union_.size());
      for (int y = 0; y < m.rows; ++y) {
        const auto* row = m.ptr<uint8_t>(y);
        for (int x = 0; x < m.cols; ++x) own_[static_cast<size_t>(y) * m.cols + x] = row[x] ? 1.f : 0.f;
      }
      if (const auto pa = masked_psnr(render, gt_, own_); pa && std::isfinite(*pa)) {
        agent_sum_[static_cast<size_t>(a)] += *pa;
        ++agent_n_[static_cast<size_t>(a)];
      }
    }
    if (diagnostics_ && diagnostics_->wants(t)) diagnostics_->add(t, render, p);
  }

  SequencePsnr finish() {
    if (diagnostics_) diagnostics_->finish();
    SequencePsnr r;
    r.masked = union_n_ ? union_sum_ / union_n_ : 0.0;
    for (size_t a = 0; a < r.agent.size(); ++a)
      if (agent_n_[a]) r.agent[a] = agent_sum_[a] / agent_n_[a];
    return r;
  }

 private:
  const io::Sequence& seq_;
  TargetImages targets_;
  DiagnosticWriter* diagnostics_;
  std::vector<float> gt_, mask_, union_, own_;
  double union_sum_ = 0;
  int union_n_ = 0;
  std::array<double, io::kNumAgents> agent_sum_{};
  std::array<int, io::kNumAgents> agent_n_{};
};

}  // namespace

nlohmann::json agent_psnr_json(const io::Sequence& seq, const SequencePsnr& psnr) {
  nlohmann::json j = nlohmann::json::object();
  for (io::Agent a : seq.agents) {
    const auto& v = psnr.agent[static_cast<size_t>(a)];
    j[io::agent_name(a)] = v ? nlohmann::json(*v) : nlohmann::json();
  }
  return j;
}

std::string format_psnr(const io::Sequence& seq, const SequencePsnr& psnr) {
  std::string s = fmt::format("union {:.2f} dB", psnr.masked);
  for (io::Agent a : seq.agents) {
    const auto& v = psnr.agent[static_cast<size_t>(a)];
    s += fmt::format(", {} {}", io::agent_name(a), v ? fmt::format("{:.2f} dB", *v) : std::string("n/a"));
  }
  return s;
}

SequencePsnr masked_psnr_of_sequence(ocl::Context& ctx, ocl::Queue& q, const io::Sequence& seq,
                                     const std::vector<AgentModel*>& agents, const TrainConfig& config,
                                     const fs::path& diagnostics_dir, const std::string& stage) {
  SceneRenderer scene(ctx, raster_options(config));
  std::optional<DiagnosticWriter> diagnostics;
  if (!diagnostics_dir.empty()) diagnostics.emplace(diagnostics_dir, stage, seq, config.output.diagnostic_frames);
  PsnrPass pass(seq, diagnostics ? &*diagnostics : nullptr);
  ops::RasterFrame frame;
  for (int t = 0; t < seq.num_frames(); ++t) {
    scene.forward(q, agents, t, seq.intrinsics.camera(), frame);
    pass.add(t, frame.color.read(q));
  }
  return pass.finish();
}

SequencePsnr write_frame_outputs(ocl::Context& ctx, ocl::Queue& q, const fs::path& out, const io::Sequence& seq,
                                 const std::vector<AgentModel*>& agents, const TrainConfig& config,
                                 std::vector<std::string>& warnings, const std::string& diagnostics_stage) {
  const auto& oc = config.output;
  SceneRenderer scene(ctx, raster_options(config));
  DiagnosticWriter diagnostics(out, diagnostics_stage, seq, oc.diagnostic_frames);
  PsnrPass pass(seq, &diagnostics);
  const raster::Camera cam = seq.intrinsics.camera();
  const raster::Camera side = side_camera(cam, scene_centre(seq, agents), oc.side_view_degrees);
  const int W = cam.width, H = cam.height;
  const size_t P = static_cast<size_t>(W) * H;
  if (oc.renders) {
    fs::create_directories(out / "renders" / "input");
    fs::create_directories(out / "renders" / "side");
  }
  if (oc.exr) fs::create_directories(out / "exr");
  if (oc.meshes) fs::create_directories(out / "meshes");
  std::vector<cv::Mat> input_frames, side_frames;
  ops::RasterFrame frame;
  nlohmann::json params = nlohmann::json::array();
  for (int t = 0; t < seq.num_frames(); ++t) {
    const std::string stem = fmt::format("{:06d}", seq.frames[t].source_index);
    scene.forward(q, agents, t, cam, frame);
    const auto img = ops::Rasterizer::download(q, frame);
    pass.add(t, img.color);
    if (oc.renders || oc.video) {
      const auto rgb = interleave(img.color, 3, P);
      if (oc.renders) io::write_png(out / "renders" / "input" / (stem + ".png"), W, H, 3, rgb.data());
      if (oc.video) input_frames.push_back(to_rgb8(img.color, W, H));
    }
    if (oc.exr) {
      const size_t Pp = P;
      io::write_exr(out / "exr" / (stem + ".exr"), W, H,
                    {{"R", img.color.data()},
                     {"G", img.color.data() + Pp},
                     {"B", img.color.data() + 2 * Pp},
                     {"A", img.alpha.data()},
                     {"Z", img.depth.data()}});
    }
    if (oc.renders || oc.video) {
      scene.forward(q, agents, t, side, frame);
      const auto simg = ops::Rasterizer::download(q, frame);
      if (oc.renders) {
        const auto rgb = interleave(simg.color, 3, P);
        io::write_png(out / "renders" / "side" / (stem + ".png"), W, H, 3, rgb.data());
      }
      if (oc.video) side_frames.push_back(to_rgb8(simg.color, W, H));
    }
    nlohmann::json jf = {{"frame", t}, {"source_index", seq.frames[t].source_index}};
    for (auto* a : agents) {
      const double* r = a->track.row(t);
      if (a->is_hand()) {
        jf[a->name()] = {{"global_orient", vec(r + models::kPhiOffset, 3)},
                         {"hand_pose", vec(r + models::kThetaOffset, models::kNumPose)},
                         {"betas", vec(r + models::kBetaOffset, models::kNumShape)},
                         {"transl", vec(r + models::kGammaOffset, 3)}};
        if (oc.meshes)
          io::write_ply_mesh(out / "meshes" / fmt::format("{}_{}.ply", stem, a->name()), posed_mesh(*a, seq, t));
      } else {
        jf["object"] = {{"rotation", vec(r, 3)}, {"translation", vec(r + 3, 3)}, {"scale", a->spec().object_scale}};
        if (oc.meshes) io::write_ply_mesh(out / "meshes" / fmt::format("{}_object.ply", stem), posed_mesh(*a, seq, t));
      }
    }
    params.push_back(jf);
  }
  io::write_file_atomically(out / "params.json", nlohmann::json{{"frames", params}}.dump(1) + "\n");
  if (oc.video) {
    for (auto [name, frames] : {std::pair{"input", &input_frames}, {"side", &side_frames}}) {
      std::string why;
      if (!io::write_video(out / "renders" / fmt::format("{}.avi", name), *frames, oc.fps, &why))
        warnings.push_back(fmt::format("video renders/{}.avi not written: {}", name, why));
    }
  }
  return pass.finish();
}

}  // namespace handsplat::train
