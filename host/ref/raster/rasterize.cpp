// Brute-force double-precision reference of steps 5-7 of the render contract (every visible
// Gaussian at every pixel, no tiles) and its exact gradient. Partners: project_gaussians.cpp,
// kernels/raster/rasterize*.cl, tests/ref/test_raster_reference*.cpp.
#include "handsplat/ref/raster/rasterize.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "handsplat/render_contract.h"

namespace handsplat::ref {

namespace {

// The kernels compare against the same constants in float (include/handsplat/render_contract.h).
constexpr double kMinAlpha = HANDSPLAT_ALPHA_MIN;
constexpr double kMaxAlpha = HANDSPLAT_ALPHA_MAX;
constexpr double kMinTransmittance = HANDSPLAT_T_MIN;

struct Contribution {
  int id;
  double alpha;   // composited α
  double t;       // transmittance before this Gaussian
  double gauss;   // exp(power)
  double d0, d1;  // (u, v) − pixel centre
  bool capped;    // o·exp(power) > 0.99, so α = 0.99 and ∂α/∂(o, power) = 0
};

// Visible Gaussians by ascending p.z, ties by index.
std::vector<int> depth_order(const std::vector<ProjectedRef>& pr) {
  std::vector<int> order;
  for (size_t i = 0; i < pr.size(); ++i)
    if (pr[i].visible) order.push_back(static_cast<int>(i));
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return pr[a].depth < pr[b].depth; });
  return order;
}

// Step 6 at pixel (i, j); returns the final T.
double composite(const std::vector<ProjectedRef>& pr, const std::vector<double>& opacities,
                 const std::vector<int>& order, int i, int j, std::vector<Contribution>& list) {
  list.clear();
  const double cx = i + 0.5, cy = j + 0.5;
  double t = 1.0;
  for (int id : order) {
    const ProjectedRef& p = pr[id];
    const double d0 = p.u - cx, d1 = p.v - cy;
    const double power = -0.5 * (p.conic[0] * d0 * d0 + p.conic[2] * d1 * d1) - p.conic[1] * d0 * d1;
    if (power > 0) continue;
    const double g = std::exp(power);
    const double raw = opacities[id] * g;
    const double alpha = std::min(kMaxAlpha, raw);
    if (alpha < kMinAlpha) continue;
    const double next = t * (1 - alpha);
    if (next < kMinTransmittance) break;
    list.push_back({id, alpha, t, g, d0, d1, raw > kMaxAlpha});
    t = next;
  }
  return t;
}

void check_size(const char* name, const std::vector<double>& v, size_t want, bool may_be_empty) {
  if (v.size() == want || (may_be_empty && v.empty())) return;
  std::ostringstream os;
  os << "rasterize reference: " << name << " has " << v.size() << " values, expected " << want
     << (may_be_empty ? " or 0" : "");
  throw std::runtime_error(os.str());
}

}  // namespace

RenderRef render_reference(const raster::Camera& cam, const GaussiansD& g, const std::vector<double>& background,
                           const RenderOptions& options) {
  const std::vector<ProjectedRef> pr = project_reference(cam, g);  // validates
  const int nc = g.color_mode.output_channels();
  check_size("background", background, static_cast<size_t>(nc), false);
  const std::vector<int> order = depth_order(pr);
  RenderRef r;
  r.width = cam.width;
  r.height = cam.height;
  r.channels = nc;
  const size_t npix = static_cast<size_t>(cam.width) * cam.height;
  r.color.assign(npix * nc, 0.0);
  r.alpha.assign(npix, 0.0);
  r.depth.assign(npix, 0.0);
  r.count.assign(npix, 0);
  r.final_t.assign(npix, 1.0);
  if (options.record_contributors) r.contributors.assign(npix, {});
  std::vector<Contribution> list;
  constexpr int kBlock = 16;
  std::vector<std::vector<int>> block_orders;
  const int bx = (cam.width + kBlock - 1) / kBlock;
  if (options.binned) {
    block_orders.resize(static_cast<size_t>(bx) * ((cam.height + kBlock - 1) / kBlock));
    for (int id : order)  // in depth order, so every block list stays depth-sorted
      for (int y = pr[id].y_min / kBlock; y <= pr[id].y_max / kBlock; ++y)
        for (int x = pr[id].x_min / kBlock; x <= pr[id].x_max / kBlock; ++x) block_orders[y * bx + x].push_back(id);
  }
  for (int j = 0; j < cam.height; ++j) {
    for (int i = 0; i < cam.width; ++i) {
      const size_t pix = static_cast<size_t>(j) * cam.width + i;
      const std::vector<int>& candidates = options.binned ? block_orders[(j / kBlock) * bx + i / kBlock] : order;
      const double t = composite(pr, g.opacities, candidates, i, j, list);
      double* out = &r.color[pix * nc];
      double depth = 0;
      for (const Contribution& k : list) {
        const double w = k.alpha * k.t;
        for (int c = 0; c < nc; ++c) out[c] += pr[k.id].color[c] * w;
        depth += pr[k.id].depth * w;
        if (options.record_contributors) r.contributors[pix].push_back(k.id);
      }
      for (int c = 0; c < nc; ++c) out[c] += t * background[c];
      r.alpha[pix] = 1 - t;
      r.depth[pix] = depth;
      r.count[pix] = static_cast<int>(list.size());
      r.final_t[pix] = t;
    }
  }
  return r;
}

// Derivation, per pixel with composited Gaussians k = 1..K (front to back), T_k the transmittance
// before k and T_f = Π(1 − α_k):
//   RGB_c = Σ_k col_kc α_k T_k + T_f bg_c,   A = 1 − T_f,   D = Σ_k z_k α_k T_k.
// Since T_m (m > k) and T_f carry the factor (1 − α_k):
//   ∂RGB_c/∂α_k = col_kc T_k − S_c(k)/(1 − α_k), S_c(k) = Σ_{m>k} col_mc α_m T_m + T_f bg_c,
//   ∂A/∂α_k = T_f/(1 − α_k),   ∂D/∂α_k = z_k T_k − S_D(k)/(1 − α_k), S_D(k) = Σ_{m>k} z_m α_m T_m,
//   ∂RGB_c/∂col_kc = α_k T_k,  ∂D/∂z_k = α_k T_k;
// S_c and S_D are accumulated back to front. The skip and stop decisions are piecewise constant, so
// they contribute nothing (1 − α_k >= 0.01, no division hazard). Below the cap α = o·G,
// G = exp(power): ∂α/∂o = G, ∂α/∂power = α; at the cap both are 0. With d = (u, v) − centre:
//   ∂power/∂conic00 = −d0²/2, ∂power/∂conic11 = −d1²/2, ∂power/∂conic01 = −d0 d1,
//   ∂power/∂u = −(conic00 d0 + conic01 d1), ∂power/∂v = −(conic11 d1 + conic01 d0).
std::vector<ProjectedGradsRef> rasterize_backward_reference(const raster::Camera& cam, const GaussiansD& g,
                                                            const std::vector<ProjectedRef>& pr,
                                                            const std::vector<double>& background,
                                                            const std::vector<double>& dL_dcolor,
                                                            const std::vector<double>& dL_dalpha,
                                                            const std::vector<double>& dL_ddepth) {
  validate(cam);
  validate(g);
  const size_t n = g.size();
  if (pr.size() != n) {
    std::ostringstream os;
    os << "rasterize_backward_reference: projected has " << pr.size() << " entries, expected n = " << n;
    throw std::runtime_error(os.str());
  }
  const int nc = g.color_mode.output_channels();
  const size_t npix = static_cast<size_t>(cam.width) * cam.height;
  check_size("background", background, static_cast<size_t>(nc), false);
  check_size("dL_dcolor", dL_dcolor, npix * nc, true);
  check_size("dL_dalpha", dL_dalpha, npix, true);
  check_size("dL_ddepth", dL_ddepth, npix, true);

  std::vector<ProjectedGradsRef> v(n);
  for (auto& e : v) e.color.assign(nc, 0.0);
  const std::vector<int> order = depth_order(pr);
  std::vector<Contribution> list;
  std::vector<double> s_c(nc);
  for (int j = 0; j < cam.height; ++j) {
    for (int i = 0; i < cam.width; ++i) {
      const size_t pix = static_cast<size_t>(j) * cam.width + i;
      const double tf = composite(pr, g.opacities, order, i, j, list);
      const double* gc = dL_dcolor.empty() ? nullptr : &dL_dcolor[pix * nc];
      const double ga = dL_dalpha.empty() ? 0.0 : dL_dalpha[pix];
      const double gd = dL_ddepth.empty() ? 0.0 : dL_ddepth[pix];
      for (int c = 0; c < nc; ++c) s_c[c] = tf * background[c];
      double s_d = 0;
      for (auto it = list.rbegin(); it != list.rend(); ++it) {
        const Contribution& k = *it;
        const ProjectedRef& p = pr[k.id];
        ProjectedGradsRef& vk = v[k.id];
        const double w = k.alpha * k.t;
        const double inv = 1 / (1 - k.alpha);
        double v_alpha = ga * tf * inv + gd * (p.depth * k.t - s_d * inv);
        for (int c = 0; c < nc; ++c) {
          if (gc) {
            v_alpha += gc[c] * (p.color[c] * k.t - s_c[c] * inv);
            vk.color[c] += gc[c] * w;
          }
          s_c[c] += p.color[c] * w;
        }
        vk.depth += gd * w;
        s_d += p.depth * w;
        if (k.capped) continue;
        vk.opacity += v_alpha * k.gauss;
        const double v_power = v_alpha * k.alpha;
        vk.conic[0] += -0.5 * k.d0 * k.d0 * v_power;
        vk.conic[1] += -k.d0 * k.d1 * v_power;
        vk.conic[2] += -0.5 * k.d1 * k.d1 * v_power;
        vk.u += -(p.conic[0] * k.d0 + p.conic[1] * k.d1) * v_power;
        vk.v += -(p.conic[2] * k.d1 + p.conic[1] * k.d0) * v_power;
      }
    }
  }
  return v;
}

GradsRef backward_reference(const raster::Camera& cam, const GaussiansD& g, const std::vector<double>& background,
                            const std::vector<double>& dL_dcolor, const std::vector<double>& dL_dalpha,
                            const std::vector<double>& dL_ddepth) {
  const std::vector<ProjectedRef> pr = project_reference(cam, g);
  const auto v = rasterize_backward_reference(cam, g, pr, background, dL_dcolor, dL_dalpha, dL_ddepth);
  return project_backward_reference(cam, g, pr, v);
}

double loss_weighted(const RenderRef& r, const std::vector<double>& wc, const std::vector<double>& wa,
                     const std::vector<double>& wd) {
  check_size("color weights", wc, r.color.size(), true);
  check_size("alpha weights", wa, r.alpha.size(), true);
  check_size("depth weights", wd, r.depth.size(), true);
  double sum = 0;
  for (size_t k = 0; k < wc.size(); ++k) sum += wc[k] * r.color[k];
  for (size_t k = 0; k < wa.size(); ++k) sum += wa[k] * r.alpha[k];
  for (size_t k = 0; k < wd.size(); ++k) sum += wd[k] * r.depth[k];
  return sum;
}

}  // namespace handsplat::ref
