// Contact along the viewing ray (include/handsplat/ops/loss/ray_contact_loss.hpp): a sampled search of
// f(t) for its roots and its lowest stretch, each end then bisected. Partners:
// host/ops/loss/surface_contact_loss.cpp (the same posing of the signed distance).
#include "handsplat/ops/loss/ray_contact_loss.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace handsplat::ops {

namespace {

constexpr int kBisections = 28;  // a bracket of 4 mm ends below 2e-11 m

void check(const SdfGrid& sdf, const PenetrationInput& in, const Eigen::Vector3d& direction,
           const RayContactOptions& o) {
  const auto positive = [](const char* name, double v) {
    if (!(v > 0) || !std::isfinite(v))
      throw std::invalid_argument(fmt::format("ray_contact_loss: {} is {}, expected finite and > 0", name, v));
  };
  positive("reach", o.reach);
  positive("span", o.span);
  positive("step", o.step);
  positive("plateau", o.plateau);
  if (!(o.hold >= 0) || !std::isfinite(o.hold))
    throw std::invalid_argument(fmt::format("ray_contact_loss: hold is {}, expected finite and >= 0", o.hold));
  if (o.span / o.step > 1000)
    throw std::invalid_argument(fmt::format(
        "ray_contact_loss: span {} m is {:.0f} steps of {} m, expected at most 1000", o.span, o.span / o.step, o.step));
  if (!(o.weight >= 0) || !std::isfinite(o.weight))
    throw std::invalid_argument(fmt::format("ray_contact_loss: weight is {}, expected finite and >= 0", o.weight));
  if (sdf.empty()) throw std::invalid_argument("ray_contact_loss: the signed-distance grid is empty");
  if (!in.rotation.allFinite() || !in.translation.allFinite())
    throw std::invalid_argument("ray_contact_loss: the object's rotation or translation is not finite");
  if (!(in.scale > 0) || !std::isfinite(in.scale))
    throw std::invalid_argument(fmt::format("ray_contact_loss: scale is {}, expected finite and > 0", in.scale));
  if (in.points.size() % 3 != 0 || in.points.empty())
    throw std::invalid_argument(
        fmt::format("ray_contact_loss: points has {} floats, expected n*3 with n >= 1", in.points.size()));
  if (!direction.allFinite() || std::abs(direction.norm() - 1.0) > 1e-9)
    throw std::invalid_argument(fmt::format("ray_contact_loss: direction ({}, {}, {}) is not a unit vector",
                                            direction[0], direction[1], direction[2]));
}

// f(t) in world metres for points already mapped to the object's canonical frame (y_i) and the ray
// mapped there too (w = Rᵀu / s): d_world(x_i + t u) = s d_c(y_i + t w).
class RayDistance {
 public:
  RayDistance(const SdfGrid& sdf, std::vector<Eigen::Vector3d> canonical, const Eigen::Vector3d& w, double scale)
      : sdf_(sdf), y_(std::move(canonical)), w_(w), s_(scale) {}
  double operator()(double t) const {
    double best = std::numeric_limits<double>::infinity();
    for (const auto& y : y_) best = std::min(best, sdf_.sample(y + t * w_).distance);
    return s_ * best;
  }

 private:
  const SdfGrid& sdf_;
  std::vector<Eigen::Vector3d> y_;
  Eigen::Vector3d w_;
  double s_;
};

// The t in [a, b] where f crosses `level`, given that f(a) - level and f(b) - level differ in sign.
double bisect(const RayDistance& f, double a, double b, double level) {
  const bool a_below = f(a) <= level;
  for (int i = 0; i < kBisections; ++i) {
    const double m = 0.5 * (a + b);
    ((f(m) <= level) == a_below ? a : b) = m;
  }
  return 0.5 * (a + b);
}

// Golden-section refinement of a sampled minimum inside [a, b].
double refine_minimum(const RayDistance& f, double a, double b) {
  const double g = 0.5 * (std::sqrt(5.0) - 1.0);
  double c = b - g * (b - a), d = a + g * (b - a), fc = f(c), fd = f(d);
  for (int i = 0; i < kBisections; ++i) {
    if (fc <= fd) {
      b = d, d = c, fd = fc;
      c = b - g * (b - a), fc = f(c);
    } else {
      a = c, c = d, fc = fd;
      d = a + g * (b - a), fd = f(d);
    }
  }
  return std::min({fc, fd, f(0.5 * (a + b))});
}

}  // namespace

RayContactResult ray_contact_loss(const SdfGrid& sdf, const PenetrationInput& in, const Eigen::Vector3d& direction,
                                  const RayContactOptions& o) {
  check(sdf, in, direction, o);
  const size_t n = in.points.size() / 3;
  std::vector<Eigen::Vector3d> x(n);
  for (size_t i = 0; i < n; ++i) {
    x[i] = Eigen::Vector3d(in.points[i * 3], in.points[i * 3 + 1], in.points[i * 3 + 2]);
    if (!x[i].allFinite())
      throw std::invalid_argument(
          fmt::format("ray_contact_loss: points[{}] = ({}, {}, {}) is not finite", i, x[i][0], x[i][1], x[i][2]));
  }
  RayContactResult r;
  r.ray = direction;
  const Eigen::Matrix3d to_canonical = in.rotation.transpose() / in.scale;
  for (auto& p : x) p = to_canonical * (p - in.translation);
  const RayDistance f(sdf, std::move(x), to_canonical * r.ray, in.scale);

  const int half = static_cast<int>(std::ceil(o.span / o.step - 1e-9));
  const auto h0 = static_cast<size_t>(half);
  std::vector<double> t(2 * h0 + 1), v(t.size(), std::numeric_limits<double>::infinity());
  for (size_t k = 0; k < t.size(); ++k) t[k] = (static_cast<int>(k) - half) * o.step;
  v[h0] = r.gap = f(0.0);
  r.closest = r.gap;
  if (r.gap <= -o.hold) return r;  // inside deeper than the hold: a grasp into a coarse mesh, let go
  // Outwards from t = 0, a step on each side at a time, up to the first step with a sample on the other
  // side of the surface (inside for a hand off it, outside for one within the hold) on either side: a
  // root beyond it could not be nearer; both sides of that step are bisected.
  const bool off = r.gap > 0;
  int root_step[2] = {0, 0};  // [+t side, −t side]: steps out to the first sample across, 0 = none
  for (int k = 1; k <= half && !root_step[0] && !root_step[1]; ++k)
    for (int side = 0; side < 2; ++side) {
      const size_t i = side == 0 ? h0 + k : h0 - k;
      v[i] = f(t[i]);
      r.closest = std::min(r.closest, v[i]);
      if ((v[i] <= 0) == off) root_step[side] = k;
    }
  if (root_step[0] || root_step[1]) {
    double best = std::numeric_limits<double>::infinity();
    for (int side = 0; side < 2; ++side) {
      if (!root_step[side]) continue;
      const size_t inside = side == 0 ? h0 + root_step[side] : h0 - root_step[side];
      const size_t outside = side == 0 ? inside - 1 : inside + 1;
      const double root = bisect(f, t[outside], t[inside], 0.0);
      if (std::abs(root) < std::abs(best)) best = root;
    }
    r.active = r.touches = true;
    r.shift = best;
  } else if (!off) {
    return r;  // within the hold but no way out within the span
  } else {
    const size_t lowest = static_cast<size_t>(std::min_element(v.begin(), v.end()) - v.begin());
    const double lo = lowest > 0 ? t[lowest - 1] : t[lowest], hi = lowest + 1 < t.size() ? t[lowest + 1] : t[lowest];
    r.closest = std::min(r.closest, refine_minimum(f, lo, hi));
    if (!(r.closest < o.reach)) return r;
    // The stretch around the lowest sample where f stays within `plateau` of the minimum; its ends are
    // bisected (an end at the search's edge stays there).
    const double level = r.closest + o.plateau;
    size_t a = lowest, b = lowest;
    while (a > 0 && v[a - 1] <= level) --a;
    while (b + 1 < t.size() && v[b + 1] <= level) ++b;
    const double start = a > 0 ? bisect(f, t[a - 1], t[a], level) : t[a];
    const double end = b + 1 < t.size() ? bisect(f, t[b], t[b + 1], level) : t[b];
    r.active = true;
    r.shift = 0.5 * (start + end);
  }
  r.value = o.weight * r.shift * r.shift;
  r.transl = -2.0 * o.weight * r.shift * r.ray;
  return r;
}

}  // namespace handsplat::ops
