// Depth-order term (include/handsplat/ops/loss/depth_order_loss.hpp): one pass over the points keeps
// each cell's nearest candidate, a second sums the cells. Partners: tests/ops/test_loss_depth_order.cpp
// (a brute-force reference and finite differences).
#include "handsplat/ops/loss/depth_order_loss.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace handsplat::ops {

namespace {

void check(const raster::Camera& cam, const DepthOrderInput& in, const DepthOrderOptions& o) {
  auto bad = [](const std::string& what) { throw std::invalid_argument("depth_order_loss: " + what); };
  if (cam.width <= 0 || cam.height <= 0 || !(cam.fx > 0) || !(cam.fy > 0) || !std::isfinite(cam.fx) ||
      !std::isfinite(cam.fy) || !std::isfinite(cam.cx) || !std::isfinite(cam.cy) || !cam.world_to_camera.allFinite())
    bad(
        fmt::format("camera is {}x{} with fx {} fy {} cx {} cy {}, expected a positive size, finite positive focal "
                    "lengths and a finite pose",
                    cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy));
  if (!(o.weight >= 0) || !std::isfinite(o.weight))
    bad(fmt::format("weight is {}, expected finite and >= 0", o.weight));
  if (!(o.margin >= 0) || !std::isfinite(o.margin))
    bad(fmt::format("margin is {}, expected finite and >= 0", o.margin));
  if (o.cell < 1) bad(fmt::format("cell is {}, expected >= 1", o.cell));
  if (!(o.keep > 0 && o.keep <= 1)) bad(fmt::format("keep is {}, expected in (0, 1]", o.keep));
  const size_t pixels = static_cast<size_t>(cam.width) * cam.height;
  if (in.mask.size() != pixels)
    bad(fmt::format("mask has {} values, expected H*W = {}*{} = {}", in.mask.size(), cam.height, cam.width, pixels));
  if (in.object_depth.size() != pixels)
    bad(fmt::format("object_depth has {} values, expected H*W = {}*{} = {}", in.object_depth.size(), cam.height,
                    cam.width, pixels));
  for (size_t p = 0; p < pixels; ++p) {
    if (in.mask[p] > 1) bad(fmt::format("mask[{}] is {}, expected 0 or 1", p, int(in.mask[p])));
    if (!(in.object_depth[p] >= 0))
      bad(fmt::format("object_depth[{}] is {}, expected >= 0 or +inf", p, in.object_depth[p]));
  }
  if (in.points.size() % 3 != 0) bad(fmt::format("points has {} floats, expected n*3", in.points.size()));
  for (size_t i = 0; i * 3 < in.points.size(); ++i)
    for (int c = 0; c < 3; ++c)
      if (!std::isfinite(in.points[i * 3 + c]))
        bad(fmt::format("points[{}] = ({}, {}, {}) is not finite", i, in.points[i * 3], in.points[i * 3 + 1],
                        in.points[i * 3 + 2]));
}

}  // namespace

DepthOrderResult depth_order_loss(const raster::Camera& cam, const DepthOrderInput& in, const DepthOrderOptions& o) {
  check(cam, in, o);
  const size_t n = in.points.size() / 3;
  DepthOrderResult r;
  r.points.assign(in.points.size(), 0.0);
  const int cw = (cam.width + o.cell - 1) / o.cell, ch = (cam.height + o.cell - 1) / o.cell;
  struct Best {
    double z = std::numeric_limits<double>::infinity();
    double gap = 0;  // g at the candidate's pixel: z − Z_o + m (behind: Z_o − z + m)
    size_t index = 0;
  };
  std::vector<Best> best(static_cast<size_t>(cw) * ch);
  const Eigen::Matrix3d R = cam.rotation();
  const Eigen::Vector3d t = cam.translation();
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d x = R * Eigen::Vector3d(in.points[i * 3], in.points[i * 3 + 1], in.points[i * 3 + 2]) + t;
    if (!(x.z() > cam.near)) continue;
    const double u = cam.fx * x.x() / x.z() + cam.cx, v = cam.fy * x.y() / x.z() + cam.cy;
    if (!(u >= 0 && v >= 0 && u < cam.width && v < cam.height)) continue;
    const int px = static_cast<int>(u), py = static_cast<int>(v);
    const size_t p = static_cast<size_t>(py) * cam.width + px;
    if (!in.mask[p] || !std::isfinite(in.object_depth[p])) continue;
    Best& b = best[static_cast<size_t>(py / o.cell) * cw + px / o.cell];
    const double ahead = x.z() - in.object_depth[p];  // > 0: the hand's point is behind the object's surface
    if (x.z() < b.z) b = {x.z(), (o.behind ? -ahead : ahead) + o.margin, i};
  }
  std::vector<const Best*> cells;
  for (const Best& b : best)
    if (std::isfinite(b.z)) cells.push_back(&b);
  r.cells = static_cast<int>(cells.size());
  if (r.cells == 0) return r;
  for (const Best* b : cells)
    if (b->gap > 0) ++r.out_of_order, r.max_shortfall = std::max(r.max_shortfall, b->gap);
  // The ⌈keep·|C|⌉ cells most in order (stable: in cell order among equal gaps).
  const size_t kept = std::max<size_t>(1, static_cast<size_t>(std::ceil(o.keep * r.cells - 1e-9)));
  std::stable_sort(cells.begin(), cells.end(), [](const Best* x, const Best* y) { return x->gap < y->gap; });
  cells.resize(kept);
  r.kept = static_cast<int>(kept);
  const double scale = o.weight / static_cast<double>(kept);
  for (const Best* b : cells) {
    if (!(b->gap > 0)) continue;
    r.value += scale * b->gap * b->gap;
    // d/dx_world = Rᵀ (0, 0, dL/dz), dg/dz = ±1.
    const Eigen::Vector3d g = R.transpose().col(2) * ((o.behind ? -2.0 : 2.0) * scale * b->gap);
    for (int c = 0; c < 3; ++c) r.points[b->index * 3 + c] += g[c];
  }
  return r;
}

}  // namespace handsplat::ops
