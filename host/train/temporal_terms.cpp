// temporal_terms: L1 terms against the neighbouring frame, with their subgradients.
// Partners: include/handsplat/train/temporal_terms.hpp.
#include "handsplat/train/temporal_terms.hpp"

#include <fmt/format.h>

#include <cmath>
#include <stdexcept>

namespace handsplat::train {

namespace {
double sign(double x) { return x > 0 ? 1.0 : (x < 0 ? -1.0 : 0.0); }
}  // namespace

int temporal_neighbour(int t, int frames) {
  if (frames < 2 || t < 0 || t >= frames)
    throw std::invalid_argument(
        fmt::format("temporal_neighbour: frame {} of {}, expected 0 <= t < frames and frames >= 2", t, frames));
  return t > 0 ? t - 1 : t + 1;
}

TemporalValue temporal_terms(const std::vector<double>& track, int frames, int t, const Joints21& joints_t,
                             const models::HandJacobians& jac, const std::vector<Joints21>& initial_joints,
                             const TemporalWeights& w, std::vector<double>& grad) {
  constexpr int P = models::kNumParams;
  const size_t want = static_cast<size_t>(frames) * P;
  if (track.size() != want || grad.size() != want)
    throw std::invalid_argument(fmt::format("temporal_terms: track {} and grad {} values, expected frames*61 = {}",
                                            track.size(), grad.size(), want));
  if (w.joints > 0 && initial_joints.size() != static_cast<size_t>(frames))
    throw std::invalid_argument(
        fmt::format("temporal_terms: {} initial joint sets for {} frames", initial_joints.size(), frames));
  const int n = temporal_neighbour(t, frames);
  const double* rt = track.data() + static_cast<size_t>(t) * P;
  const double* rn = track.data() + static_cast<size_t>(n) * P;
  double* gt = grad.data() + static_cast<size_t>(t) * P;
  double* gn = grad.data() + static_cast<size_t>(n) * P;
  TemporalValue v;
  if (w.joints > 0) {
    Joints21 g = Joints21::Zero();
    for (int j = 0; j < models::kNumJoints21; ++j)
      for (int c = 0; c < 3; ++c) {
        const double d = joints_t(j, c) - initial_joints[n](j, c);
        v.joints += w.joints * std::abs(d) / 3.0;
        g(j, c) = w.joints * sign(d) / 3.0;
      }
    const auto gp = jac.vjp(g, Eigen::Matrix<double, models::kNumJoints, 12, Eigen::RowMajor>::Zero());
    for (int i = 0; i < P; ++i) gt[i] += gp[i];
  }
  auto pair_term = [&](int offset, int count, double weight, double scale) {
    double value = 0;
    for (int i = offset; i < offset + count; ++i) {
      const double d = rt[i] - rn[i];
      value += weight * scale * std::abs(d);
      gt[i] += weight * scale * sign(d);
      gn[i] -= weight * scale * sign(d);
    }
    return value;
  };
  if (w.global_orient > 0) v.global_orient = pair_term(models::kPhiOffset, 3, w.global_orient, 1.0);
  if (w.pose > 0) v.pose = pair_term(models::kThetaOffset, models::kNumPose, w.pose, 1.0 / 3.0);
  return v;
}

}  // namespace handsplat::train
