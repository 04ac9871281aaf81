// Penetration term (include/handsplat/ops/loss/penetration_loss.hpp) with its analytic gradient.
// Partners: host/ops/loss/sdf_grid.cpp, tests/ops/test_loss_penetration.cpp.
#include "handsplat/ops/loss/penetration_loss.hpp"

#include <fmt/format.h>

#include <cmath>
#include <stdexcept>

namespace handsplat::ops {

PenetrationResult penetration_loss(const SdfGrid& sdf, const PenetrationInput& in, const PenetrationOptions& options) {
  if (sdf.empty()) throw std::invalid_argument("penetration_loss: the signed-distance grid is empty");
  if (in.points.size() % 3 != 0)
    throw std::invalid_argument(fmt::format("penetration_loss: points has {} floats, expected n*3", in.points.size()));
  if (!in.rotation.allFinite() || !in.translation.allFinite())
    throw std::invalid_argument("penetration_loss: the object's rotation or translation is not finite");
  if (!(in.scale > 0) || !std::isfinite(in.scale))
    throw std::invalid_argument(fmt::format("penetration_loss: scale is {}, expected finite and > 0", in.scale));
  if (!(options.weight >= 0) || !std::isfinite(options.weight))
    throw std::invalid_argument(
        fmt::format("penetration_loss: weight is {}, expected finite and >= 0", options.weight));
  const size_t n = in.points.size() / 3;
  for (size_t i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c)
      if (!std::isfinite(in.points[i * 3 + c]))
        throw std::invalid_argument(fmt::format("penetration_loss: points[{}] = ({}, {}, {}) is not finite", i,
                                                in.points[i * 3], in.points[i * 3 + 1], in.points[i * 3 + 2]));
  PenetrationResult r;
  r.points.assign(in.points.size(), 0.0);
  const Eigen::Matrix3d to_canonical = in.rotation.transpose() / in.scale;
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d x(in.points[i * 3], in.points[i * 3 + 1], in.points[i * 3 + 2]);
    const SdfSample s = sdf.sample(to_canonical * (x - in.translation));
    const double d = in.scale * s.distance;
    if (!(d < 0)) continue;
    ++r.inside;
    r.max_depth = std::max(r.max_depth, -d);
    r.value += options.weight * d * d;
    // d_world = s · d_c(Rᵀ(x − Γ)/s)  ⇒  ∇_x d_world = s · (Rᵀ/s)ᵀ ∇d_c = R ∇d_c;  d(d²)/dx = 2 d ∇_x d.
    const Eigen::Vector3d g = 2.0 * options.weight * d * (in.rotation * s.gradient);
    for (int c = 0; c < 3; ++c) r.points[i * 3 + c] = g[c];
  }
  return r;
}

}  // namespace handsplat::ops
