// Surface contact term (include/handsplat/ops/loss/surface_contact_loss.hpp) with its analytic
// gradient. Partners: host/ops/loss/penetration_loss.cpp (the same posing of the signed distance).
#include "handsplat/ops/loss/surface_contact_loss.hpp"

#include <fmt/format.h>

#include <cmath>
#include <limits>
#include <stdexcept>

namespace handsplat::ops {

SurfaceContactResult surface_contact_loss(const SdfGrid& sdf, const PenetrationInput& in,
                                          const SurfaceContactOptions& options) {
  if (!(options.reach > 0) || !std::isfinite(options.reach))
    throw std::invalid_argument(
        fmt::format("surface_contact_loss: reach is {}, expected finite and > 0", options.reach));
  if (sdf.empty()) throw std::invalid_argument("surface_contact_loss: the signed-distance grid is empty");
  if (!(options.weight >= 0) || !std::isfinite(options.weight))
    throw std::invalid_argument(
        fmt::format("surface_contact_loss: weight is {}, expected finite and >= 0", options.weight));
  if (!in.rotation.allFinite() || !in.translation.allFinite())
    throw std::invalid_argument("surface_contact_loss: the object's rotation or translation is not finite");
  if (!(in.scale > 0) || !std::isfinite(in.scale))
    throw std::invalid_argument(fmt::format("surface_contact_loss: scale is {}, expected finite and > 0", in.scale));
  if (in.points.size() % 3 != 0)
    throw std::invalid_argument(
        fmt::format("surface_contact_loss: points has {} floats, expected n*3", in.points.size()));
  const size_t n = in.points.size() / 3;
  SurfaceContactResult r;
  r.points.assign(in.points.size(), 0.0);
  r.nearest = std::numeric_limits<double>::infinity();
  const Eigen::Matrix3d to_canonical = in.rotation.transpose() / in.scale;
  SdfSample best;
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d x(in.points[i * 3], in.points[i * 3 + 1], in.points[i * 3 + 2]);
    if (!x.allFinite())
      throw std::invalid_argument(
          fmt::format("surface_contact_loss: points[{}] = ({}, {}, {}) is not finite", i, x[0], x[1], x[2]));
    const SdfSample s = sdf.sample(to_canonical * (x - in.translation));
    const double d = in.scale * s.distance;
    if (d < r.nearest) r.nearest = d, r.nearest_index = static_cast<int>(i), best = s;
  }
  if (r.nearest_index < 0 || !(r.nearest > 0) || !(r.nearest < options.reach)) return r;
  const double d = r.nearest;
  r.value = options.weight * d * d;
  // ∇_x d_world = R ∇d_c (penetration_loss.hpp); d(d²)/dx = 2 d ∇_x d.
  const Eigen::Vector3d g = 2.0 * options.weight * d * (in.rotation * best.gradient);
  for (int c = 0; c < 3; ++c) r.points[static_cast<size_t>(r.nearest_index) * 3 + c] = g[c];
  return r;
}

}  // namespace handsplat::ops
