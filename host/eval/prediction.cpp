// The prediction folder (prediction.json + object Gaussians PLY), hand models by name, per-frame geometry
// of predictions and sequence states, and the two folder-level evaluations behind `handsplat evaluate`.
// Partners: include/handsplat/eval/prediction.hpp, tests/eval/test_prediction.cpp, docs/evaluation.md.
#include "handsplat/eval/prediction.hpp"

#include <fmt/format.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <stdexcept>

#include "handsplat/io/atomic_file.hpp"
#include "handsplat/io/gaussian_ply.hpp"

namespace handsplat::eval {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// Errors of one JSON file: "<file>: field '<field>': <what>".
struct JsonSource {
  fs::path file;

  [[noreturn]] void fail(const std::string& field, const std::string& what) const {
    throw std::runtime_error(fmt::format("{}: field '{}': {}", file.string(), field, what));
  }

  std::string shown(const json& v) const {
    std::string s = v.dump();
    return s.size() > 60 ? s.substr(0, 57) + "..." : s;
  }

  double number(const json& v, const std::string& field) const {
    if (!v.is_number()) fail(field, fmt::format("found {}, expected a number", shown(v)));
    const double x = v.get<double>();
    if (!std::isfinite(x)) fail(field, fmt::format("found {}, expected a finite number", x));
    return x;
  }

  template <int N>
  Eigen::Matrix<double, N, 1> vector(const json& v, const std::string& field) const {
    if (!v.is_array() || v.size() != N)
      fail(field, fmt::format("found {}, expected a list of {} numbers", shown(v), N));
    Eigen::Matrix<double, N, 1> out;
    for (int i = 0; i < N; ++i) out[i] = number(v[static_cast<size_t>(i)], fmt::format("{}[{}]", field, i));
    return out;
  }

  // [T][N]; with single_ok a plain [N] is repeated for every frame (betas).
  template <int N>
  std::vector<Eigen::Matrix<double, N, 1>> track(const json& parent, const std::string& prefix, const char* key,
                                                 size_t frames, bool single_ok = false) const {
    const std::string field = prefix + "." + key;
    if (!parent.contains(key)) fail(field, fmt::format("missing, expected [{}][{}] numbers", frames, N));
    const json& v = parent[key];
    if (single_ok && v.is_array() && v.size() == static_cast<size_t>(N) && !v.empty() && v[0].is_number())
      return std::vector<Eigen::Matrix<double, N, 1>>(frames, vector<N>(v, field));
    if (!v.is_array() || v.size() != frames)
      fail(field, fmt::format("found {} with {} entries, expected [{}][{}] numbers (one per frame)",
                              v.is_array() ? "a list" : v.type_name(), v.is_array() ? v.size() : 0, frames, N));
    std::vector<Eigen::Matrix<double, N, 1>> out;
    for (size_t t = 0; t < frames; ++t) out.push_back(vector<N>(v[t], fmt::format("{}[{}]", field, t)));
    return out;
  }
};

json parse_json_file(const fs::path& file) {
  std::ifstream in(file);
  if (!in) throw std::runtime_error(fmt::format("{}: cannot open, expected a JSON file", file.string()));
  try {
    return json::parse(in);
  } catch (const json::exception& e) {
    throw std::runtime_error(fmt::format("{}: invalid JSON: {}", file.string(), e.what()));
  }
}

PredictedHand read_hand(const JsonSource& src, const json& j, const std::string& side, size_t frames) {
  if (!j.is_object()) src.fail(side, fmt::format("found {}, expected an object of hand parameters", src.shown(j)));
  PredictedHand h;
  if (j.contains("flat_hand_mean")) {
    if (!j["flat_hand_mean"].is_boolean())
      src.fail(side + ".flat_hand_mean",
               fmt::format("found {}, expected true or false", src.shown(j["flat_hand_mean"])));
    h.track.flat_hand_mean = j["flat_hand_mean"].get<bool>();
  }
  h.track.global_orient = src.track<3>(j, side, "global_orient", frames);
  h.track.transl = src.track<3>(j, side, "transl", frames);
  h.track.hand_pose = src.track<45>(j, side, "hand_pose", frames);
  h.track.betas = src.track<10>(j, side, "betas", frames, true);
  h.valid.assign(frames, true);
  if (j.contains("valid")) {
    const json& v = j["valid"];
    if (!v.is_array() || v.size() != frames)
      src.fail(side + ".valid", fmt::format("found {}, expected {} booleans (one per frame)", src.shown(v), frames));
    for (size_t t = 0; t < frames; ++t) {
      if (!v[t].is_boolean())
        src.fail(fmt::format("{}.valid[{}]", side, t),
                 fmt::format("found {}, expected true or false", src.shown(v[t])));
      h.valid[t] = v[t].get<bool>();
    }
  }
  return h;
}

json hand_to_json(const PredictedHand& h) {
  json j;
  j["flat_hand_mean"] = h.track.flat_hand_mean;
  auto rows = [](const auto& v) {
    json a = json::array();
    for (const auto& x : v) a.push_back(std::vector<double>(x.data(), x.data() + x.size()));
    return a;
  };
  j["global_orient"] = rows(h.track.global_orient);
  j["transl"] = rows(h.track.transl);
  j["hand_pose"] = rows(h.track.hand_pose);
  j["betas"] = rows(h.track.betas);
  j["valid"] = h.valid;
  return j;
}

// A copy of the model set to the track's hands_mean convention (forward reads it from the model).
models::HandModel configured(const models::HandModel& model, const io::HandTrack& track) {
  models::HandModel m = model;
  m.set_flat_hand_mean(track.flat_hand_mean);
  return m;
}

Joints21 joints_of(const models::HandModel& m, const io::HandTrack& track, size_t t) {
  models::HandParams p;
  p.global_orient = track.global_orient[t];
  p.pose = track.hand_pose[t];
  p.shape = track.betas[t];
  p.transl = track.transl[t];
  return m.forward(p).joints21;
}

void check_track(const io::HandTrack& h, size_t t, const std::string& what) {
  if (t >= h.global_orient.size() || t >= h.transl.size() || t >= h.hand_pose.size() || t >= h.betas.size())
    throw std::runtime_error(fmt::format("{}: frame {} is past the end of the hand parameters ({} frames)", what, t,
                                         h.global_orient.size()));
}

const models::HandModel& model_for(const HandModels& m, bool right, const std::string& what) {
  const auto& opt = right ? m.right : m.left;
  if (!opt)
    throw std::runtime_error(fmt::format("{}: has a {} hand but no {} hand model was loaded", what,
                                         right ? "right" : "left", right ? "right" : "left"));
  return *opt;
}

}  // namespace

Prediction read_prediction(const fs::path& dir, size_t max_object_points, uint64_t seed) {
  const JsonSource src{dir / kPredictionFile};
  const json j = parse_json_file(src.file);
  if (!j.is_object()) src.fail("", fmt::format("found {}, expected a JSON object", src.shown(j)));
  if (!j.contains("format") || j["format"] != kPredictionFormat)
    src.fail("format", fmt::format("found {}, expected \"{}\"",
                                   j.contains("format") ? src.shown(j["format"]) : "nothing", kPredictionFormat));
  if (!j.contains("version") || j["version"] != kPredictionVersion)
    src.fail("version", fmt::format("found {}, expected {}",
                                    j.contains("version") ? src.shown(j["version"]) : "nothing", kPredictionVersion));
  Prediction p;
  p.dir = dir;
  if (j.contains("hand_model")) {
    if (!j["hand_model"].is_string())
      src.fail("hand_model", fmt::format("found {}, expected a model name such as \"procedural\" or \"mano\"",
                                         src.shown(j["hand_model"])));
    p.hand_model = j["hand_model"].get<std::string>();
  }
  if (!j.contains("object") || !j["object"].is_object())
    src.fail("object", "missing or not an object, expected {gaussians, scale, rotation, translation}");
  const json& jo = j["object"];

  // The frame count comes from the frames list when there is one, else from the object's poses.
  if (j.contains("frames")) {
    const json& f = j["frames"];
    if (!f.is_array() || f.empty())
      src.fail("frames", fmt::format("found {}, expected a non-empty list of sequence frame indices", src.shown(f)));
    std::set<int> seen;
    for (size_t t = 0; t < f.size(); ++t) {
      const std::string field = fmt::format("frames[{}]", t);
      if (!f[t].is_number_integer() || f[t].get<int64_t>() < 0 || f[t].get<int64_t>() > INT32_MAX)
        src.fail(field, fmt::format("found {}, expected a frame index >= 0", src.shown(f[t])));
      const int id = f[t].get<int>();
      if (!seen.insert(id).second) src.fail(field, fmt::format("found {} again, expected each frame once", id));
      p.frames.push_back(id);
    }
    p.frames_listed = true;
  } else {
    if (!jo.contains("rotation") || !jo["rotation"].is_array() || jo["rotation"].empty())
      src.fail("object.rotation", "missing or empty, expected [T][3] axis-angle rotations");
    for (size_t t = 0; t < jo["rotation"].size(); ++t) p.frames.push_back(static_cast<int>(t));
  }
  const size_t frames = p.frames.size();

  if (!jo.contains("gaussians") || !jo["gaussians"].is_string() || jo["gaussians"].get<std::string>().empty())
    src.fail("object.gaussians",
             "missing or not a file name, expected the object Gaussians' PLY (e.g. \"object.ply\")");
  p.object_file = jo["gaussians"].get<std::string>();
  p.object.mesh_file = dir / p.object_file;
  p.object.scale = 1.0;
  if (jo.contains("scale")) {
    p.object.scale = src.number(jo["scale"], "object.scale");
    if (!(p.object.scale > 0)) src.fail("object.scale", fmt::format("found {}, expected a number > 0", p.object.scale));
  }
  for (const auto& r : src.track<3>(jo, "object", "rotation", frames)) p.object.rotation.push_back(r);
  for (const auto& t : src.track<3>(jo, "object", "translation", frames)) p.object.translation.push_back(t);

  for (const char* side : {"right", "left"})
    if (j.contains(side)) (side[0] == 'r' ? p.right : p.left) = read_hand(src, j[side], side, frames);

  const io::GaussianPly ply = io::read_gaussian_ply(p.object.mesh_file);
  if (ply.count == 0)
    throw std::runtime_error(fmt::format("{}: has 0 Gaussians (named by object.gaussians in {}), expected at least 1",
                                         p.object.mesh_file.string(), src.file.string()));
  const int ix = ply.index_of("x"), iy = ply.index_of("y"), iz = ply.index_of("z");
  PointSet centres(static_cast<Eigen::Index>(ply.count), 3);
  for (size_t i = 0; i < ply.count; ++i)
    centres.row(static_cast<Eigen::Index>(i)) << ply.at(i, static_cast<size_t>(ix)), ply.at(i, static_cast<size_t>(iy)),
        ply.at(i, static_cast<size_t>(iz));
  p.object.mesh.vertices = sample_points(centres, max_object_points, seed);
  return p;
}

void write_prediction_json(const fs::path& dir, const Prediction& p) {
  const size_t frames = p.frames.size();
  auto check = [&](size_t n, const std::string& field) {
    if (n != frames)
      throw std::runtime_error(
          fmt::format("write_prediction_json: {} has {} frames, expected {} (frames)", field, n, frames));
  };
  if (frames == 0) throw std::runtime_error("write_prediction_json: frames is empty, expected at least 1 frame");
  if (p.object_file.empty())
    throw std::runtime_error("write_prediction_json: object_file is empty, expected the PLY name");
  check(p.object.rotation.size(), "object.rotation");
  check(p.object.translation.size(), "object.translation");
  json j;
  j["format"] = kPredictionFormat;
  j["version"] = kPredictionVersion;
  if (!p.hand_model.empty()) j["hand_model"] = p.hand_model;
  j["frames"] = p.frames;
  json jo;
  jo["gaussians"] = p.object_file;
  jo["scale"] = p.object.scale;
  jo["rotation"] = json::array();
  jo["translation"] = json::array();
  for (size_t t = 0; t < frames; ++t) {
    const auto& r = p.object.rotation[t];
    const auto& x = p.object.translation[t];
    jo["rotation"].push_back({r.x(), r.y(), r.z()});
    jo["translation"].push_back({x.x(), x.y(), x.z()});
  }
  j["object"] = jo;
  for (const auto* side : {"right", "left"}) {
    const auto& h = side[0] == 'r' ? p.right : p.left;
    if (!h) continue;
    check(h->track.global_orient.size(), std::string(side) + ".global_orient");
    check(h->track.transl.size(), std::string(side) + ".transl");
    check(h->track.hand_pose.size(), std::string(side) + ".hand_pose");
    check(h->track.betas.size(), std::string(side) + ".betas");
    check(h->valid.size(), std::string(side) + ".valid");
    j[side] = hand_to_json(*h);
  }
  io::write_file_atomically(dir / kPredictionFile, j.dump(1) + "\n");
}

HandModels load_hand_models(const fs::path& models_dir, const std::string& name, bool right, bool left) {
  HandModels m;
  for (const bool is_right : {true, false}) {
    if (!(is_right ? right : left)) continue;
    const fs::path dir = models_dir / fmt::format("{}_{}", name, is_right ? "right" : "left");
    if (!fs::is_directory(dir))
      throw std::runtime_error(fmt::format(
          "hand model \"{}\" ({} hand): {} is not a folder, expected a hand model folder there (set --models or "
          "HANDSPLAT_MODELS to the folder holding {}_right and {}_left)",
          name, is_right ? "right" : "left", dir.string(), name, name));
    models::HandModel model = models::HandModel::load(dir);
    if (model.is_right() != is_right)
      throw std::runtime_error(fmt::format("{}: is a {} hand model, expected a {} one", dir.string(),
                                           model.is_right() ? "right" : "left", is_right ? "right" : "left"));
    (is_right ? m.right : m.left) = std::move(model);
  }
  return m;
}

Joints21 hand_joints(const models::HandModel& model, const io::HandTrack& track, int t) {
  if (t < 0) throw std::runtime_error(fmt::format("hand_joints: frame {}, expected >= 0", t));
  check_track(track, static_cast<size_t>(t), "hand_joints");
  if (model.flat_hand_mean() == track.flat_hand_mean) return joints_of(model, track, static_cast<size_t>(t));
  return joints_of(configured(model, track), track, static_cast<size_t>(t));
}

std::vector<FrameGeometry> state_geometry(const io::SequenceState& state, const HandModels& models,
                                          const std::vector<int>& frames, const std::string& what) {
  std::optional<models::HandModel> right, left;
  if (state.right) right = configured(model_for(models, true, what), *state.right);
  if (state.left) left = configured(model_for(models, false, what), *state.left);
  std::vector<FrameGeometry> out;
  for (const int t : frames) {
    if (t < 0) throw std::runtime_error(fmt::format("{}: frame {} is out of range, expected >= 0", what, t));
    const auto k = static_cast<size_t>(t);
    FrameGeometry f;
    f.frame_id = t;
    f.has_object = state.object.has_value();
    if (state.object) {
      if (t >= state.object->num_frames())
        throw std::runtime_error(
            fmt::format("{}: frame {} is out of range, the object has {} frames", what, t, state.object->num_frames()));
      f.object = state.object->posed_vertices(t);
    }
    if (state.right) {
      check_track(*state.right, k, what + " right hand");
      f.right = joints_of(*right, *state.right, k);
    }
    if (state.left) {
      check_track(*state.left, k, what + " left hand");
      f.left = joints_of(*left, *state.left, k);
    }
    out.push_back(std::move(f));
  }
  return out;
}

std::vector<FrameGeometry> prediction_geometry(const Prediction& p, const HandModels& models) {
  const std::string what = (p.dir / kPredictionFile).string();
  std::optional<models::HandModel> right, left;
  if (p.right) right = configured(model_for(models, true, what), p.right->track);
  if (p.left) left = configured(model_for(models, false, what), p.left->track);
  std::vector<FrameGeometry> out;
  for (size_t k = 0; k < p.frames.size(); ++k) {
    FrameGeometry f;
    f.frame_id = p.frames[k];
    f.object = p.object.posed_vertices(static_cast<int>(k));
    if (p.right && p.right->valid.at(k)) f.right = joints_of(*right, p.right->track, k);
    if (p.left && p.left->valid.at(k)) f.left = joints_of(*left, p.left->track, k);
    out.push_back(std::move(f));
  }
  return out;
}

namespace {

io::Sequence load_for_evaluation(const fs::path& seq_dir) {
  io::SequenceLoadOptions opt;
  opt.load_images = false;
  opt.load_ground_truth = true;
  io::Sequence seq = io::load_sequence(seq_dir, opt);
  if (!seq.ground_truth)
    throw std::runtime_error(
        fmt::format("{}: field 'ground_truth': missing, expected a ground-truth file to evaluate "
                    "against",
                    (seq_dir / "sequence.json").string()));
  return seq;
}

}  // namespace

Evaluation evaluate_prediction_folder(const fs::path& pred_dir, const fs::path& seq_dir, const fs::path& models_dir,
                                      const EvalOptions& options) {
  const io::Sequence seq = load_for_evaluation(seq_dir);
  const Prediction pred = read_prediction(pred_dir);
  const std::string pred_file = (pred_dir / kPredictionFile).string();
  if (!pred.frames_listed && pred.num_frames() != seq.num_frames())
    throw std::runtime_error(fmt::format(
        "{}: has {} frames (object.rotation) and the sequence {} has {}, expected equal counts or a \"frames\" list",
        pred_file, pred.num_frames(), seq_dir.string(), seq.num_frames()));
  for (size_t k = 0; k < pred.frames.size(); ++k)
    if (pred.frames[k] >= seq.num_frames())
      throw std::runtime_error(fmt::format("{}: field 'frames[{}]': found {}, expected a frame index in [0, {}) of {}",
                                           pred_file, k, pred.frames[k], seq.num_frames(), seq_dir.string()));
  const io::SequenceState& gt = *seq.ground_truth;
  const std::string pred_model = pred.hand_model.empty() ? seq.hand_model : pred.hand_model;
  const HandModels gt_models = load_hand_models(models_dir, seq.hand_model, gt.right.has_value(), gt.left.has_value());
  const HandModels pred_models =
      load_hand_models(models_dir, pred_model, pred.right.has_value(), pred.left.has_value());
  return evaluate(prediction_geometry(pred, pred_models), state_geometry(gt, gt_models, pred.frames, "ground truth"),
                  options);
}

Evaluation evaluate_initial_estimate(const fs::path& seq_dir, const fs::path& models_dir, const EvalOptions& options) {
  const io::Sequence seq = load_for_evaluation(seq_dir);
  const io::SequenceState& gt = *seq.ground_truth;
  const HandModels m =
      load_hand_models(models_dir, seq.hand_model, gt.right || seq.initial.right, gt.left || seq.initial.left);
  std::vector<int> frames(static_cast<size_t>(seq.num_frames()));
  for (size_t t = 0; t < frames.size(); ++t) frames[t] = static_cast<int>(t);
  return evaluate(state_geometry(seq.initial, m, frames, "initial estimate"),
                  state_geometry(gt, m, frames, "ground truth"), options);
}

void write_evaluation_json(const fs::path& path, const Evaluation& evaluation) {
  io::write_file_atomically(path, to_json(evaluation).dump(2) + "\n");
}

}  // namespace handsplat::eval
