// L_contact, both variants, with analytic gradients (see include/handsplat/ops/loss/contact_loss.hpp).
// Partners: tests/ops/test_loss_contact.cpp.
#include "handsplat/ops/loss/contact_loss.hpp"

#include <fmt/format.h>

#include <cmath>
#include <stdexcept>

namespace handsplat::ops {
namespace {

void need_frames(const char* field, size_t got, size_t frames) {
  if (got != frames)
    throw std::invalid_argument(fmt::format("contact_loss: {} has {} frames, expected {}", field, got, frames));
}

// The multiplier of side's summand in frame t (side 0 = left); the fields were checked by check_scales.
double scale_of(const ContactInput& in, int side, size_t t) {
  const auto& s = side == 0 ? in.left_scale : in.right_scale;
  return s.empty() ? 1.0 : s[t];
}

void check_scales(const ContactInput& in, size_t frames) {
  for (int side = 0; side < 2; ++side) {
    const char* field = side == 0 ? "left_scale" : "right_scale";
    const auto& s = side == 0 ? in.left_scale : in.right_scale;
    if (s.empty()) continue;
    need_frames(field, s.size(), frames);
    for (size_t t = 0; t < s.size(); ++t)
      if (!(s[t] >= 0) || !std::isfinite(s[t]))
        throw std::invalid_argument(
            fmt::format("contact_loss: {}[{}] is {}, expected finite and >= 0", field, t, s[t]));
  }
}

ContactResult translation_variant(const ContactInput& in, double w0) {
  const size_t T = in.object_transl.size();
  need_frames("left_transl", in.left_transl.size(), T);
  need_frames("right_transl", in.right_transl.size(), T);
  check_scales(in, T);
  ContactResult r;
  r.object_transl.assign(T, Eigen::Vector3d::Zero());
  r.left_transl.assign(T, Eigen::Vector3d::Zero());
  r.right_transl.assign(T, Eigen::Vector3d::Zero());
  for (size_t t = 0; t < T; ++t) {
    for (int side = 0; side < 2; ++side) {
      const double w = w0 * scale_of(in, side, t);
      const Eigen::Vector3d d = in.object_transl[t] - (side == 0 ? in.left_transl[t] : in.right_transl[t]);
      const double n = d.norm();
      r.value += w * n;
      if (n == 0.0) continue;  // subgradient 0 at coincidence
      const Eigen::Vector3d g = w * d / n;
      r.object_transl[t] += g;
      (side == 0 ? r.left_transl[t] : r.right_transl[t]) -= g;
    }
  }
  return r;
}

ContactResult box_variant(const ContactInput& in, double w0) {
  const size_t T = in.object_points.size();
  need_frames("left_wrist", in.left_wrist.size(), T);
  need_frames("right_wrist", in.right_wrist.size(), T);
  check_scales(in, T);
  ContactResult r;
  r.left_wrist.assign(T, Eigen::Vector3d::Zero());
  r.right_wrist.assign(T, Eigen::Vector3d::Zero());
  r.box_centre.assign(T, Eigen::Vector3d::Zero());
  r.object_points.resize(T);
  for (size_t t = 0; t < T; ++t) {
    const auto& pts = in.object_points[t];
    if (pts.empty() || pts.size() % 3 != 0)
      throw std::invalid_argument(
          fmt::format("contact_loss: object_points[{}] has {} floats, expected n*3 with n >= 1", t, pts.size()));
    const size_t n = pts.size() / 3;
    int lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
    for (size_t i = 1; i < n; ++i)
      for (int a = 0; a < 3; ++a) {
        if (pts[i * 3 + a] < pts[lo[a] * 3 + a]) lo[a] = static_cast<int>(i);
        if (pts[i * 3 + a] > pts[hi[a] * 3 + a]) hi[a] = static_cast<int>(i);
      }
    Eigen::Vector3d c;
    for (int a = 0; a < 3; ++a) c[a] = 0.5 * (double(pts[lo[a] * 3 + a]) + double(pts[hi[a] * 3 + a]));
    Eigen::Vector3d gc = Eigen::Vector3d::Zero();
    for (int side = 0; side < 2; ++side) {
      const double w = w0 * scale_of(in, side, t);
      const Eigen::Vector3d d = (side == 0 ? in.left_wrist[t] : in.right_wrist[t]) - c;
      r.value += w * d.squaredNorm();
      (side == 0 ? r.left_wrist[t] : r.right_wrist[t]) = 2.0 * w * d;
      gc -= 2.0 * w * d;
    }
    r.box_centre[t] = gc;
    auto& gp = r.object_points[t];
    gp.assign(pts.size(), 0.f);
    for (int a = 0; a < 3; ++a) {
      gp[lo[a] * 3 + a] += static_cast<float>(0.5 * gc[a]);
      gp[hi[a] * 3 + a] += static_cast<float>(0.5 * gc[a]);
    }
  }
  return r;
}

}  // namespace

ContactResult contact_loss(const ContactInput& input, const ContactOptions& options) {
  return options.variant == ContactVariant::kTranslation ? translation_variant(input, options.weight)
                                                         : box_variant(input, options.weight);
}

}  // namespace handsplat::ops
