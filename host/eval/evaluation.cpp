// Sequence evaluation: per-frame CD_h and MPJPE, first-frame object CD / F5 / F10 after alignment,
// their JSON and a printable table. Partners: include/handsplat/eval/evaluation.hpp,
// tests/eval/test_evaluation.cpp, host/cli/cmd_evaluate.cpp.
#include "handsplat/eval/evaluation.hpp"

#include <fmt/format.h>

#include <array>
#include <cmath>
#include <stdexcept>

namespace handsplat::eval {

namespace {

constexpr double kCmPerMetre = 100.0;
constexpr double kMmPerMetre = 1000.0;

const char* side_of(bool is_pred) { return is_pred ? "prediction" : "truth"; }

void check_frame(const FrameGeometry& f, size_t t, bool is_pred) {
  if (f.has_object) check_points(f.object, fmt::format("{} frame {}: object", side_of(is_pred), t));
  for (const auto& [hand, name] : {std::pair{&f.right, "right"}, std::pair{&f.left, "left"}})
    if (*hand && !(*hand)->allFinite())
      throw std::runtime_error(
          fmt::format("{} frame {}: {} hand joints contain a non-finite value", side_of(is_pred), t, name));
}

// Mean over present values; nullopt when none.
struct Mean {
  double sum = 0;
  size_t n = 0;
  void add(const std::optional<double>& v) {
    if (v) sum += *v, ++n;
  }
  std::optional<double> get() const { return n ? std::optional<double>(sum / static_cast<double>(n)) : std::nullopt; }
};

double mpjpe_mm(const Joints21& pred, const Joints21& gt) {
  const Joints21 p = pred.rowwise() - pred.row(0);
  const Joints21 g = gt.rowwise() - gt.row(0);
  return (p - g).rowwise().norm().mean() * kMmPerMetre;
}

nlohmann::json value_or_null(const std::optional<double>& v) { return v ? nlohmann::json(*v) : nlohmann::json(); }

std::string cell(const std::optional<double>& v, int precision = 3) {
  return v ? fmt::format("{:.{}f}", *v, precision) : std::string("-");
}

}  // namespace

Evaluation evaluate(const std::vector<FrameGeometry>& pred, const std::vector<FrameGeometry>& gt,
                    const EvalOptions& options) {
  if (gt.empty()) throw std::runtime_error("evaluation: the truth has 0 frames, expected at least 1");
  if (pred.size() != gt.size())
    throw std::runtime_error(fmt::format(
        "evaluation: the prediction has {} frames and the truth {}, expected equal counts", pred.size(), gt.size()));
  if (options.cd_h_points == 0) throw std::runtime_error("evaluation: cd_h_points is 0, expected >= 1");
  for (size_t t = 0; t < gt.size(); ++t) {
    check_frame(pred[t], t, true);
    check_frame(gt[t], t, false);
  }

  Evaluation ev;
  Mean cd_h, cd_h_cm, mpjpe;
  size_t scored_hands = 0;
  std::array<Mean, 2> cd_h_hand;  // right, left
  std::array<size_t, 2> missing_in_pred{}, missing_in_gt{};
  size_t object_missing_pred = 0, object_missing_gt = 0;
  const std::array<const char*, 2> hand_names = {"right", "left"};
  for (size_t t = 0; t < gt.size(); ++t) {
    FrameScores fs;
    fs.frame = gt[t].frame_id >= 0 ? gt[t].frame_id : static_cast<int>(t);
    object_missing_pred += pred[t].has_object ? 0 : 1;
    object_missing_gt += gt[t].has_object ? 0 : 1;
    // Sampled once per frame and side; each hand then only shifts the prediction by the wrist difference.
    std::optional<NearestNeighbours> p_tree, g_tree;
    if (pred[t].has_object && gt[t].has_object) {
      p_tree.emplace(sample_points(pred[t].object, options.cd_h_points, options.seed) * kCmPerMetre,
                     "prediction object");
      g_tree.emplace(sample_points(gt[t].object, options.cd_h_points, options.seed) * kCmPerMetre, "truth object");
    }
    Mean frame_sq, frame_cm, frame_mpjpe;
    for (int h = 0; h < 2; ++h) {
      const auto& pj = h == 0 ? pred[t].right : pred[t].left;
      const auto& gj = h == 0 ? gt[t].right : gt[t].left;
      if (!pj || !gj) {
        if (gj) ++missing_in_pred[h];
        if (pj) ++missing_in_gt[h];
        continue;
      }
      const double mm = mpjpe_mm(*pj, *gj);
      (h == 0 ? fs.mpjpe_right : fs.mpjpe_left) = mm;
      frame_mpjpe.add(mm);
      ++scored_hands;
      if (!p_tree) continue;
      // (P − w_p) against (G − w_g) is (P + w_g − w_p) against G.
      const Eigen::Vector3d offset = (gj->row(0) - pj->row(0)).transpose() * kCmPerMetre;
      const ChamferDistances d = chamfer_distances(*p_tree, *g_tree, offset);
      const double sq = chamfer_squared(d);
      (h == 0 ? fs.cd_h_right : fs.cd_h_left) = sq;
      cd_h_hand[h].add(sq);
      frame_sq.add(sq);
      frame_cm.add(chamfer_plain(d));
    }
    fs.cd_h = frame_sq.get();
    fs.cd_h_cm = frame_cm.get();
    fs.mpjpe = frame_mpjpe.get();
    cd_h.add(fs.cd_h);
    cd_h_cm.add(fs.cd_h_cm);
    mpjpe.add(fs.mpjpe);
    ev.frames.push_back(fs);
  }
  ev.cd_h = cd_h.get();
  ev.cd_h_cm = cd_h_cm.get();
  ev.cd_h_right = cd_h_hand[0].get();
  ev.cd_h_left = cd_h_hand[1].get();
  ev.mpjpe = mpjpe.get();
  for (int h = 0; h < 2; ++h) {
    if (missing_in_pred[h])
      ev.warnings.push_back(fmt::format("{} hand: missing from the prediction in {} of {} frames (scored as absent)",
                                        hand_names[h], missing_in_pred[h], gt.size()));
    if (missing_in_gt[h])
      ev.warnings.push_back(fmt::format("{} hand: predicted but not in the truth in {} of {} frames (not scored)",
                                        hand_names[h], missing_in_gt[h], gt.size()));
  }
  if (object_missing_pred)
    ev.warnings.push_back(fmt::format("object: missing from the prediction in {} of {} frames (CD_h not scored there)",
                                      object_missing_pred, gt.size()));
  if (object_missing_gt)
    ev.warnings.push_back(fmt::format("object: not in the truth in {} of {} frames (CD_h not scored there)",
                                      object_missing_gt, gt.size()));
  if (scored_hands == 0)
    ev.warnings.push_back("no frame has a hand in both prediction and truth: CD_h and MPJPE are absent");

  // Object shape: first frame, bounding-box centred, prediction aligned onto the truth.
  if (!pred[0].has_object || !gt[0].has_object) {
    ev.warnings.push_back("the first frame lacks an object on one side: CD, F5 and F10 are absent");
    return ev;
  }
  const PointSet p0 = centre_bounding_box(pred[0].object * kCmPerMetre);
  const PointSet g0 = centre_bounding_box(gt[0].object * kCmPerMetre);
  const IcpResult icp = align_similarity(p0, g0, options.icp);
  const ChamferDistances d = chamfer_distances(icp.transform.apply(p0), g0);
  ev.cd = chamfer_squared(d);
  ev.f5 = 100.0 * f_score(d, 0.5);
  ev.f10 = 100.0 * f_score(d, 1.0);
  ev.object_alignment = icp.transform;
  return ev;
}

nlohmann::json to_json(const Evaluation& ev) {
  nlohmann::json frames = nlohmann::json::array();
  for (const FrameScores& f : ev.frames)
    frames.push_back({{"frame", f.frame},
                      {"cd_h", value_or_null(f.cd_h)},
                      {"cd_h_right", value_or_null(f.cd_h_right)},
                      {"cd_h_left", value_or_null(f.cd_h_left)},
                      {"cd_h_cm", value_or_null(f.cd_h_cm)},
                      {"mpjpe", value_or_null(f.mpjpe)},
                      {"mpjpe_right", value_or_null(f.mpjpe_right)},
                      {"mpjpe_left", value_or_null(f.mpjpe_left)}});
  return {{"cd_h", value_or_null(ev.cd_h)},
          {"cd_h_left", value_or_null(ev.cd_h_left)},
          {"cd_h_right", value_or_null(ev.cd_h_right)},
          {"cd_h_cm", value_or_null(ev.cd_h_cm)},
          {"cd", value_or_null(ev.cd)},
          {"f5", value_or_null(ev.f5)},
          {"f10", value_or_null(ev.f10)},
          {"mpjpe", value_or_null(ev.mpjpe)},
          {"frames", frames}};
}

std::string format_table(const Evaluation& ev, const std::string& title) {
  size_t scored = 0;
  for (const auto& f : ev.frames) scored += f.cd_h ? 1 : 0;
  std::string out;
  if (!title.empty()) out += title + "\n";
  auto row = [&out](const std::string& metric, const std::string& value, const char* unit, const std::string& note) {
    std::string line = fmt::format("  {:<12} {:>10}  {:<5} {}", metric, value, unit, note);
    line.erase(line.find_last_not_of(' ') + 1);
    out += line + "\n";
  };
  row("metric", "value", "unit", "");
  row("CD_h", cell(ev.cd_h), "cm^2", fmt::format("{} of {} frames scored", scored, ev.frames.size()));
  row("CD_h right", cell(ev.cd_h_right), "cm^2", "");
  row("CD_h left", cell(ev.cd_h_left), "cm^2", "");
  row("CD_h plain", cell(ev.cd_h_cm), "cm", "non-squared (HOLD's public ARCTIC script)");
  row("CD", cell(ev.cd), "cm^2",
      fmt::format("object, first frame, after similarity alignment (scale {:.4f})", ev.object_alignment.scale));
  row("F5", cell(ev.f5, 2), "%", "");
  row("F10", cell(ev.f10, 2), "%", "");
  row("MPJPE", cell(ev.mpjpe, 2), "mm", "root-relative, 21 joints");
  for (const auto& w : ev.warnings) out += "  warning: " + w + "\n";
  return out;
}

}  // namespace handsplat::eval
