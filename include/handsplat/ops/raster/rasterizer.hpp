// The differentiable tile rasterizer on the device: projection, depth sort, tile binning and
// tile sort, forward compositing, and their backward passes, following the render contract in
// docs/rasterizer.md exactly. One Rasterizer per host thread (kernel objects are not shareable).
// Partners: kernels/raster/*.cl, host/ref/raster/ (double-precision reference), tests/ops/test_raster_*.cpp,
// bench/bench_raster.cpp.
#pragma once

#include <span>
#include <string>
#include <vector>

#include "handsplat/cl/buffer.hpp"
#include "handsplat/cl/device.hpp"
#include "handsplat/ops/sort/radix_sort.hpp"
#include "handsplat/raster/camera.hpp"
#include "handsplat/raster/gaussians.hpp"

namespace handsplat::ops {

// How the compositing kernels map pixels to work-items (kernels/raster/raster_defs.clh).
enum class RasterShape {
  kAuto,   // HANDSPLAT_RASTER_SHAPE (lanes or pixel) if set, else kPixel on GPUs and on devices whose
           // preferred float vector width is 1, kLanes otherwise
  kLanes,  // CPU shape: one work-item per tile row, its pixels in the lanes of a float vector
  kPixel,  // GPU shape: one work-item per pixel (scalar), tile_width x tile_height work-groups
};
const char* shape_name(RasterShape shape);  // "auto", "lanes", "pixel"
// "auto", "lanes" or "pixel"; throws std::invalid_argument naming `what` and the choices otherwise.
RasterShape parse_shape(const std::string& text, const std::string& what);
// kAuto resolved for the device as above; other shapes unchanged.
RasterShape resolve_shape(RasterShape shape, const ocl::DeviceInfo& device);

struct RasterOptions {
  raster::ColorMode color = raster::ColorMode::features(3);
  RasterShape shape = RasterShape::kAuto;
  int tile_width = 16;   // pixels per tile row: 4, 8 or 16
  int tile_height = 16;  // rows per tile
  int batch = 64;        // Gaussians staged in local memory at a time
  // true: per-(Gaussian, tile) partials summed in a fixed order, gradients bit-identical run to
  // run. false: partials added with compare-and-swap atomics, no partials buffer (less memory);
  // equal up to float rounding.
  bool deterministic = false;
};

// Gaussians resident on the device (activated values, the layout of raster::Gaussians).
struct DeviceGaussians {
  raster::ColorMode color_mode;
  size_t count = 0;                    // n
  ocl::DeviceBuffer<float> means;      // [n, 3]
  ocl::DeviceBuffer<float> quats;      // [n, 4] (w, x, y, z)
  ocl::DeviceBuffer<float> scales;     // [n, 3]
  ocl::DeviceBuffer<float> opacities;  // [n]
  ocl::DeviceBuffer<float> colors;     // [n, color_mode.floats_per_gaussian()]

  void upload(const ocl::Context& ctx, ocl::Queue& q, const raster::Gaussians& g);
  raster::Gaussians download(ocl::Queue& q) const;
};

// dL/d each field of DeviceGaussians, in its shape ([n, 3], [n, 4], [n, 3], [n], [n, colour floats]).
struct DeviceGaussianGrads {
  ocl::DeviceBuffer<float> means, quats, scales, opacities, colors;
  raster::GaussianGrads download(ocl::Queue& q) const;
};

// One rendered frame: the outputs, and what the backward pass needs. Buffers grow and are reused
// across renders of the same object, so steady-state rendering allocates nothing.
struct RasterFrame {
  int width = 0, height = 0, channels = 0;
  ocl::DeviceBuffer<float> color;  // [C, H, W] planar
  ocl::DeviceBuffer<float> alpha;  // [H, W]
  ocl::DeviceBuffer<float> depth;  // [H, W]

  // Statistics of the last forward pass.
  size_t gaussians = 0;
  size_t bad_inputs = 0;  // Gaussians with non-finite fields (culled; forward throws when > 0)
  size_t pairs = 0;       // (tile, Gaussian) pairs after binning

  // State kept for backward: n Gaussians, tiles = tiles_x·tiles_y, pairs as above.
  int tiles_x = 0, tiles_y = 0;
  ocl::DeviceBuffer<float> final_T;                           // [H, W] final transmittance
  ocl::DeviceBuffer<cl_uint> final_count;                     // [H, W] list positions walked
  ocl::DeviceBuffer<float> xy;                                // [n, 2] projected centre (u, v), pixels
  ocl::DeviceBuffer<float> conic;                             // [n, 3] Σ₂⁻¹ (00, 01, 11)
  ocl::DeviceBuffer<float> depths;                            // [n] camera-space z
  ocl::DeviceBuffer<float> radius;                            // [n, 2] pixel box half-widths (x, y)
  ocl::DeviceBuffer<float> rgb;                               // [n, C] colour (SH evaluated)
  ocl::DeviceBuffer<float> background;                        // [C]
  ocl::DeviceBuffer<float> camera;                            // [HANDSPLAT_CAM_FLOATS] the camera block (camera_block)
  ocl::DeviceBuffer<cl_int> tile_rect;                        // [n, 4] tiles [x0, x1) x [y0, y1)
  ocl::DeviceBuffer<cl_uint> tiles_touched;                   // [n] tiles per Gaussian, 0 when culled
  ocl::DeviceBuffer<cl_uint> depth_keys, order;               // [n] sort keys by depth, Gaussians in depth order
  ocl::DeviceBuffer<cl_uint> scratch_a, scratch_b;            // [n] the depth sort's ping-pong buffers
  ocl::DeviceBuffer<cl_uint> counts_sorted, offsets;          // [n] tiles_touched in depth order, its exclusive scan
  ocl::DeviceBuffer<cl_uint> gauss_offset;                    // [n] first emission index of each Gaussian
  ocl::DeviceBuffer<cl_uint> pair_keys, pair_vals;            // [pairs] tile id, emission index (sorted by tile)
  ocl::DeviceBuffer<cl_uint> pair_gaussian;                   // [pairs] Gaussian of each emitted pair
  ocl::DeviceBuffer<cl_uint> pair_scratch_k, pair_scratch_v;  // [pairs] the tile sort's ping-pong buffers
  ocl::DeviceBuffer<cl_uint> ranges;                          // [tiles, 2] each tile's [begin, end) in pair_vals
  ocl::DeviceBuffer<cl_uint> total, bad_counter;              // [1] pair count, non-finite Gaussians
  ocl::DeviceBuffer<float> partials;                          // [pairs, HANDSPLAT_PARTIALS(C)], written by backward
  ocl::DeviceBuffer<float> summed;  // [n, HANDSPLAT_PARTIALS(C)] the partials summed per Gaussian
};

// Host copies of a frame's outputs, planar like the device buffers.
struct HostImage {
  int width = 0, height = 0, channels = 0;
  std::vector<float> color;    // [C, H, W]
  std::vector<float> alpha;    // [H, W]
  std::vector<float> depth;    // [H, W]
  std::vector<cl_uint> count;  // [H, W] list positions walked (≈ α evaluations)
};

class Rasterizer {
 public:
  Rasterizer(ocl::Context& ctx, const RasterOptions& options = {});

  // The shape in use: the options asked for, fitted to the device (shape resolved, tile no larger
  // than its work-groups, batch within its local memory; see docs/rasterizer.md, "Launch shapes").
  const RasterOptions& options() const { return options_; }
  // Gaussians per batch of the backward compositing pass (built on first backward(); until then
  // options().batch), which stages more per Gaussian than the forward pass and may need a smaller one.
  int backward_batch() const { return backward_batch_; }

  // Renders g from camera over background ([C], one value per channel). Throws std::invalid_argument
  // on a bad camera or mismatched colour mode, std::runtime_error when some Gaussian has a
  // non-finite field (the message says how many).
  void forward(ocl::Queue& q, const DeviceGaussians& g, const raster::Camera& camera, std::span<const float> background,
               RasterFrame& frame);

  // Gradients of L given dL/dcolor [C, H, W] and optionally dL/dalpha and dL/ddepth [H, W] (null:
  // zero), for the frame last rendered by forward() with the same Gaussians and camera.
  void backward(ocl::Queue& q, const DeviceGaussians& g, RasterFrame& frame, const ocl::DeviceBuffer<float>& v_color,
                const ocl::DeviceBuffer<float>* v_alpha, const ocl::DeviceBuffer<float>* v_depth,
                DeviceGaussianGrads& grads);

  static HostImage download(ocl::Queue& q, const RasterFrame& frame);

 private:
  void ensure_backward_kernels();
  // Builds kernels/raster/<name>.cl with the largest batch <= shape.batch whose local memory fits
  // the device (shape.batch is set to it); throws naming the kernel, the need and the limit when none fits.
  ocl::Kernel compositing_kernel(const std::string& name, RasterOptions& shape, const std::string& extra,
                                 bool backward);

  ocl::Context& ctx_;
  RasterOptions options_;
  int backward_batch_ = 0;
  ExclusiveScan scan_;
  RadixSort sort_;
  ocl::Kernel project_, gather_, emit_, ranges_, forward_, backward_, sum_partials_, project_backward_;
};

// The HANDSPLAT_CAM_FLOATS floats of the camera block, laid out as include/handsplat/render_contract.h
// says (read by kernels/common/camera.clh).
std::vector<float> camera_block(const raster::Camera& camera);
// Throws std::invalid_argument naming the field when the camera cannot be rendered.
void validate_camera(const raster::Camera& camera);

}  // namespace handsplat::ops
