// OutputScene: rebuilds the run's agents from what the folder records (config.json for every size and
// seed, run.json for the inputs) the way host/train/reconstruct.cpp built them, then loads each stage's
// checkpoints on first request. Posing is AgentModel::transforms + the agent's network, the calls
// SceneRenderer::pose makes in training. Partners: include/handsplat/view/output_scene.hpp.
#include "handsplat/view/output_scene.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <fstream>
#include <opencv2/imgproc.hpp>

#include "handsplat/io/image_codec.hpp"
#include "handsplat/io/tensor_archive.hpp"
#include "handsplat/ops/raster/rasterizer.hpp"
#include "handsplat/train/op_options.hpp"
#include "handsplat/train/outputs.hpp"

namespace handsplat::view {

namespace fs = std::filesystem;
using nlohmann::json;

struct OutputScene::Stage {
  std::vector<std::unique_ptr<train::AgentModel>> agents;  // specs_ order
};

namespace {

json read_json(const fs::path& file, const std::string& what) {
  std::ifstream in(file);
  if (!in)
    throw std::runtime_error(
        fmt::format("{}: cannot open, expected the {} that handsplat reconstruct writes", file.string(), what));
  try {
    return json::parse(in);
  } catch (const json::exception& e) {
    throw std::runtime_error(fmt::format("{}: invalid JSON: {}", file.string(), e.what()));
  }
}

std::string string_field(const json& j, const fs::path& file, const char* field) {
  if (!j.is_object() || !j.contains(field) || !j[field].is_string())
    throw std::runtime_error(
        fmt::format("{}: field '{}' is missing or not a string, expected a folder path", file.string(), field));
  return j[field].get<std::string>();
}

// A checkpoint counts once its stage finished (meta "done"): an interrupted stage is not shown.
bool finished(const fs::path& file) {
  if (!fs::exists(file)) return false;
  return io::read_tensor_archive(file).meta().value("done", false);
}

std::string encode_png(const cv::Mat& rgb_or_grey, const std::string& what) {
  cv::Mat bgr;
  if (rgb_or_grey.channels() == 3)
    cv::cvtColor(rgb_or_grey, bgr, cv::COLOR_RGB2BGR);
  else
    bgr = rgb_or_grey;
  std::vector<uchar> bytes;
  if (!io::imencode(".png", bgr, bytes)) throw std::runtime_error(fmt::format("{}: PNG encoding failed", what));
  return {bytes.begin(), bytes.end()};
}

}  // namespace

OutputScene::OutputScene(const fs::path& out_dir, const std::string& device) : dir_(out_dir) {
  if (!fs::is_directory(out_dir))
    throw std::runtime_error(
        fmt::format("{}: not a folder, expected the output folder of handsplat reconstruct", out_dir.string()));
  config_ = train::load_config(out_dir / "config.json");
  const fs::path run_file = out_dir / "run.json";
  const json run = read_json(run_file, "run record (run.json)");
  const fs::path sequence_dir = string_field(run, run_file, "sequence");
  const fs::path models_dir = string_field(run, run_file, "models");

  io::SequenceLoadOptions lo;
  lo.first = config_.first_frame;
  lo.count = config_.frame_count;
  lo.stride = config_.frame_stride;
  lo.downscale = config_.downscale;
  lo.load_ground_truth = false;
  try {
    sequence_ = io::load_sequence(sequence_dir, lo);
  } catch (const std::exception& e) {
    throw std::runtime_error(fmt::format("{}: the sequence of this run ('sequence' in {}) does not load: {}",
                                         out_dir.string(), run_file.string(), e.what()));
  }
  std::vector<int> frames;
  for (const auto& f : sequence_.frames) frames.push_back(f.source_index);
  if (run.contains("frames") && run["frames"] != json(frames))
    throw std::runtime_error(
        fmt::format("{}: field 'frames' is {}, but {} with config.json's frame options now gives {}", run_file.string(),
                    run["frames"].dump(), sequence_dir.string(), json(frames).dump()));
  hand_models_ = train::hand_models_for(sequence_, models_dir);
  specs_ = train::build_specs(sequence_, hand_models_, config_);

  stages_.push_back("initial");
  bool single = true;
  for (const auto& s : specs_)
    single = single && finished(out_dir / "checkpoints" / fmt::format("single_{}.bin", s.name()));
  if (single) stages_.push_back("single");
  if (single && finished(out_dir / "checkpoints" / "joint.bin")) stages_.push_back("joint");

  ocl::ContextOptions copt;
  copt.device = device;
  ctx_ = std::make_unique<ocl::Context>(copt);
  queue_ = std::make_unique<ocl::Queue>(ctx_->make_queue());
}

OutputScene::~OutputScene() = default;

std::string OutputScene::device_name() const {
  return fmt::format("{} {} ({})", ctx_->info().id(), ctx_->info().name, ctx_->info().platform_name);
}

json OutputScene::describe() const {
  const raster::Camera cam = sequence_.intrinsics.camera();
  json frames = json::array();
  for (int t = 0; t < num_frames(); ++t) frames.push_back(sequence_.frames[static_cast<size_t>(t)].source_index);
  json agents = json::array();
  for (const auto& s : specs_) agents.push_back(s.name());
  std::vector<double> w2c;  // row-major
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) w2c.push_back(cam.world_to_camera(r, c));
  // The orbit pivot: the mean of the initial object (else hand) translations, the side view's centre.
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  int n = 0;
  if (sequence_.initial.object) {
    for (const auto& x : sequence_.initial.object->translation) centre += x, ++n;
  } else {
    for (const auto* h : {&sequence_.initial.right, &sequence_.initial.left})
      if (*h)
        for (const auto& x : (*h)->transl) centre += x, ++n;
  }
  centre = n ? Eigen::Vector3d(centre / n) : Eigen::Vector3d(0, 0, 0.5);
  return {{"folder", dir_.string()},
          {"sequence", sequence_.name},
          {"frames", frames},
          {"fps", config_.output.fps},
          {"camera",
           {{"width", cam.width},
            {"height", cam.height},
            {"fx", cam.fx},
            {"fy", cam.fy},
            {"cx", cam.cx},
            {"cy", cam.cy},
            {"near", cam.near},
            {"world_to_camera", w2c}}},
          {"centre", {centre.x(), centre.y(), centre.z()}},
          {"agents", agents},
          {"stages", stages_},
          {"device", device_name()}};
}

void OutputScene::check_frame(int t) const {
  if (t < 0 || t >= num_frames())
    throw NotFound(
        fmt::format("frame {} is out of range: this output has {} frames, 0..{}", t, num_frames(), num_frames() - 1));
}

size_t OutputScene::agent_index(const std::string& agent) const {
  std::string names;
  for (size_t i = 0; i < specs_.size(); ++i) {
    if (specs_[i].name() == agent) return i;
    names += (names.empty() ? "" : ", ") + specs_[i].name();
  }
  throw NotFound(fmt::format("no agent '{}': this output has {}", agent, names));
}

OutputScene::Stage& OutputScene::stage(const std::string& name) {
  if (std::find(stages_.begin(), stages_.end(), name) == stages_.end())
    throw NotFound(fmt::format("no stage '{}': this output has {}", name, fmt::join(stages_, ", ")));
  auto& slot = loaded_[name];
  if (slot) return *slot;
  auto s = std::make_unique<Stage>();
  for (const auto& spec : specs_) s->agents.push_back(std::make_unique<train::AgentModel>(*ctx_, *queue_, spec));
  if (name != "initial")
    for (auto& a : s->agents)
      a->load(*queue_, io::read_tensor_archive(dir_ / "checkpoints" / fmt::format("single_{}.bin", a->name())));
  if (name == "joint") {
    // Stage 2 trains the tracks only; the decoders stay those of stage 1.
    const io::TensorArchive joint = io::read_tensor_archive(dir_ / "checkpoints" / "joint.bin");
    for (auto& a : s->agents) a->track.values = joint.doubles(a->name() + "/track", a->track.values.size());
  }
  slot = std::move(s);
  return *slot;
}

raster::Gaussians OutputScene::posed_gaussians(const std::string& stage_name, int t, const std::string& agent) {
  check_frame(t);
  const size_t i = agent_index(agent);
  std::lock_guard lock(mutex_);
  train::AgentModel& a = *stage(stage_name).agents[i];
  ops::DeviceGaussians posed;
  a.net.forward(*queue_, a.transforms(t), posed);
  raster::Gaussians g = posed.download(*queue_);
  g.color_mode = raster::ColorMode::features(3);
  return g;
}

io::TriMesh OutputScene::posed_mesh(const std::string& stage_name, int t, const std::string& agent) {
  check_frame(t);
  const size_t i = agent_index(agent);
  std::lock_guard lock(mutex_);
  return train::posed_mesh(*stage(stage_name).agents[i], sequence_, t);
}

std::string OutputScene::input_png(int t) const {
  check_frame(t);
  const auto& f = sequence_.frames[static_cast<size_t>(t)];
  return encode_png(f.image, f.image_file.string());
}

std::string OutputScene::mask_png(int t) const {
  check_frame(t);
  const auto& f = sequence_.frames[static_cast<size_t>(t)];
  cv::Mat mask = cv::Mat::zeros(f.image.rows, f.image.cols, CV_8UC1);
  for (const auto& m : f.masks)
    if (!m.empty()) mask.setTo(255, m);
  return encode_png(mask, f.image_file.string() + " masks");
}

}  // namespace handsplat::view
