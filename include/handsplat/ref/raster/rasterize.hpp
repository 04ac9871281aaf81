// Double-precision brute-force reference of the whole render contract (every visible Gaussian at
// every pixel, no tiles) and its exact gradient. Partners: project_gaussians.hpp,
// kernels/raster/rasterize*.cl, tests/ref/test_raster_reference*.cpp.
#pragma once

#include <vector>

#include "handsplat/ref/raster/project_gaussians.hpp"

namespace handsplat::ref {

struct RenderOptions {
  bool record_contributors = false;  // fill RenderRef::contributors
  // Composite each 16x16 block of pixels over only the Gaussians whose box meets it. The box is
  // conservative (contract step 4), so the image is the same; it makes the single-threaded
  // reference fast enough to time against the kernels in bench/bench_raster.cpp.
  bool binned = false;
};

struct RenderRef {
  int width = 0, height = 0, channels = 0;
  std::vector<double> color;    // [H*W*C], index (j*W + i)*C + c; C + T·background
  std::vector<double> alpha;    // [H*W], 1 − T
  std::vector<double> depth;    // [H*W], Σ p.z·α·T (not normalised)
  std::vector<int> count;       // [H*W], Gaussians composited (α >= 1/255, before the stop)
  std::vector<double> final_t;  // [H*W], T after the last composited Gaussian
  // [H*W] when asked: the composited Gaussian indices, front to back.
  std::vector<std::vector<int>> contributors;
};

// `background` has output_channels entries.
RenderRef render_reference(const raster::Camera& camera, const GaussiansD& g, const std::vector<double>& background,
                           const RenderOptions& options = {});

// Per-Gaussian gradients w.r.t. the projected quantities (step 5-7 of the contract only).
// dL_dcolor [H*W*C], dL_dalpha [H*W] and dL_ddepth [H*W]; any may be empty, meaning zero.
std::vector<ProjectedGradsRef> rasterize_backward_reference(const raster::Camera& camera, const GaussiansD& g,
                                                            const std::vector<ProjectedRef>& projected,
                                                            const std::vector<double>& background,
                                                            const std::vector<double>& dL_dcolor,
                                                            const std::vector<double>& dL_dalpha,
                                                            const std::vector<double>& dL_ddepth);

// The full gradient: rasterize_backward_reference then project_backward_reference.
GradsRef backward_reference(const raster::Camera& camera, const GaussiansD& g, const std::vector<double>& background,
                            const std::vector<double>& dL_dcolor, const std::vector<double>& dL_dalpha,
                            const std::vector<double>& dL_ddepth);

// Σ wc·color + Σ wa·alpha + Σ wd·depth (empty weights mean 0): the scalar loss whose gradient is
// backward_reference(…, wc, wa, wd); what the finite-difference tests differentiate.
double loss_weighted(const RenderRef& r, const std::vector<double>& wc, const std::vector<double>& wa,
                     const std::vector<double>& wd);

}  // namespace handsplat::ref
