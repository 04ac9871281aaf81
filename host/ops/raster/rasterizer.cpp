// Host side of the tile rasterizer: sizes buffers, sequences the kernels of kernels/raster/ and
// kernels/sort/, and holds the one host synchronisation of a forward pass (reading the pair count
// to size the pair buffers, together with the non-finite-input counter).
#include "handsplat/ops/raster/rasterizer.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdlib>
#include <stdexcept>

#include "handsplat/ops/raster/composite_layout.h"
#include "handsplat/render_contract.h"

namespace handsplat::ops {
namespace {

constexpr size_t kGaussianGroup = 64;

// Work-items across a tile row: one per pixel in the GPU shape, one per row in the CPU shape.
int items_x(const RasterOptions& o) { return o.shape == RasterShape::kPixel ? o.tile_width : 1; }
int lanes(const RasterOptions& o) { return o.shape == RasterShape::kPixel ? 1 : o.tile_width; }

// Each program gets only the knobs it reads, so e.g. a new tile height does not recompile the
// projection backward; fewer distinct programs means fewer cold compiles.
std::string build_options(const RasterOptions& o, bool tiles, bool sh, bool batch) {
  std::string s = fmt::format("-DCHANNELS={}", o.color.output_channels());
  if (sh) s += fmt::format(" -DSH_DEGREE={}", o.color.kind == raster::ColorKind::kSh ? o.color.sh_degree : -1);
  if (tiles) s += fmt::format(" -DTILE_W={} -DTILE_H={}", o.tile_width, o.tile_height);
  if (batch) s += fmt::format(" -DBATCH={} -DLANES={}", o.batch, lanes(o));
  return s;
}

void check_options(const RasterOptions& o) {
  if (o.tile_width != 4 && o.tile_width != 8 && o.tile_width != 16)
    throw std::invalid_argument(fmt::format("RasterOptions.tile_width is {}, expected 4, 8 or 16", o.tile_width));
  if (o.tile_height < 1 || o.tile_height > 64)
    throw std::invalid_argument(fmt::format("RasterOptions.tile_height is {}, expected 1..64", o.tile_height));
  if (o.batch < 1 || o.batch > 256)
    throw std::invalid_argument(fmt::format("RasterOptions.batch is {}, expected 1..256", o.batch));
  if (o.color.kind == raster::ColorKind::kSh && (o.color.sh_degree < 0 || o.color.sh_degree > 3))
    throw std::invalid_argument(fmt::format("RasterOptions.color: SH degree {} not in 0..3", o.color.sh_degree));
  if (o.color.kind == raster::ColorKind::kFeatures && (o.color.channels < 1 || o.color.channels > 32))
    throw std::invalid_argument(fmt::format("RasterOptions.color: {} channels, expected 1..32", o.color.channels));
}

bool same_mode(const raster::ColorMode& a, const raster::ColorMode& b) {
  return a.kind == b.kind && a.floats_per_gaussian() == b.floats_per_gaussian() &&
         a.output_channels() == b.output_channels();
}

// Local memory the compositing kernels declare, in bytes, as composite_layout.h lays it out (each
// kernel's build checks its __local objects against the same macros).
size_t forward_local_bytes(size_t batch, size_t items_x, size_t items, size_t channels) {
  return 4 * HANDSPLAT_FORWARD_LOCAL_WORDS(batch, items_x, items, channels);
}
size_t backward_local_bytes(size_t batch, size_t items_x, size_t items, size_t channels) {
  return 4 * HANDSPLAT_BACKWARD_LOCAL_WORDS(batch, items_x, items, channels);
}

// Halves `batch` until `need(batch)` fits in the device's local memory; 0 when not even one does.
template <class Need>
int fitting_batch(int batch, cl_ulong limit, Need need) {
  while (batch > 1 && need(batch) > limit) batch /= 2;
  return need(batch) <= limit ? batch : 0;
}

int bits_for(size_t values) {  // bits needed to represent 0 .. values-1
  return values <= 1 ? 0 : static_cast<int>(std::bit_width(values - 1));
}

}  // namespace

const char* shape_name(RasterShape shape) {
  switch (shape) {
    case RasterShape::kLanes:
      return "lanes";
    case RasterShape::kPixel:
      return "pixel";
    default:
      return "auto";
  }
}

RasterShape parse_shape(const std::string& text, const std::string& what) {
  for (auto s : {RasterShape::kAuto, RasterShape::kLanes, RasterShape::kPixel})
    if (text == shape_name(s)) return s;
  throw std::invalid_argument(fmt::format("{} is '{}', expected auto, lanes or pixel", what, text));
}

RasterShape resolve_shape(RasterShape shape, const ocl::DeviceInfo& device) {
  if (shape != RasterShape::kAuto) return shape;
  if (const char* env = std::getenv("HANDSPLAT_RASTER_SHAPE"); env && *env) {
    const RasterShape s = parse_shape(env, "HANDSPLAT_RASTER_SHAPE");
    if (s != RasterShape::kAuto) return s;
  }
  // Scalar code on one work-item per pixel is what GPUs (and drivers that vectorise across
  // work-items, which report a preferred width of 1) run best; PoCL packs the CPU shape's float16
  // rows into its SIMD registers instead. Rusticl's llvmpipe reports 1 but runs the lanes shape
  // faster in both passes (4x forward+backward on the sample scene): the pixel shape's per-batch
  // sums over work-items in local memory are serial code it runs for the whole group
  // (docs/rasterizer.md).
  const bool gpu = device.type.find("GPU") != std::string::npos;
  const bool llvmpipe = device.name.find("llvmpipe") != std::string::npos;
  return gpu || (device.preferred_float_vector_width == 1 && !llvmpipe) ? RasterShape::kPixel : RasterShape::kLanes;
}

void validate_camera(const raster::Camera& c) {
  auto bad = [](const std::string& what) { throw std::invalid_argument("camera: " + what); };
  if (c.width < 1 || c.width > 16384) bad(fmt::format("width is {}, expected 1..16384", c.width));
  if (c.height < 1 || c.height > 16384) bad(fmt::format("height is {}, expected 1..16384", c.height));
  if (!(c.fx > 0) || !std::isfinite(c.fx)) bad(fmt::format("fx is {}, expected a finite value > 0", c.fx));
  if (!(c.fy > 0) || !std::isfinite(c.fy)) bad(fmt::format("fy is {}, expected a finite value > 0", c.fy));
  if (!std::isfinite(c.cx) || !std::isfinite(c.cy)) bad("cx/cy must be finite");
  if (!(c.near > 0) || !std::isfinite(c.near)) bad(fmt::format("near is {}, expected a finite value > 0", c.near));
  if (!c.world_to_camera.allFinite()) bad("world_to_camera has non-finite entries");
}

std::vector<float> camera_block(const raster::Camera& c) {
  std::vector<float> b(HANDSPLAT_CAM_FLOATS);
  const Eigen::Matrix3d R = c.rotation();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) b[HANDSPLAT_CAM_R + i * 3 + j] = static_cast<float>(R(i, j));
  const Eigen::Vector3d t = c.translation(), pos = c.centre();
  for (int i = 0; i < 3; ++i) {
    b[HANDSPLAT_CAM_T + i] = static_cast<float>(t[i]);
    b[HANDSPLAT_CAM_POS + i] = static_cast<float>(pos[i]);
  }
  b[HANDSPLAT_CAM_FX] = static_cast<float>(c.fx);
  b[HANDSPLAT_CAM_FY] = static_cast<float>(c.fy);
  b[HANDSPLAT_CAM_CX] = static_cast<float>(c.cx);
  b[HANDSPLAT_CAM_CY] = static_cast<float>(c.cy);
  b[HANDSPLAT_CAM_NEAR] = static_cast<float>(c.near);
  b[HANDSPLAT_CAM_LIM_X] = static_cast<float>(HANDSPLAT_FRUSTUM_CLAMP * c.width / (2.0 * c.fx));
  b[HANDSPLAT_CAM_LIM_Y] = static_cast<float>(HANDSPLAT_FRUSTUM_CLAMP * c.height / (2.0 * c.fy));
  return b;
}

void DeviceGaussians::upload(const ocl::Context& ctx, ocl::Queue& q, const raster::Gaussians& g) {
  const size_t n = g.size();
  const size_t cf = static_cast<size_t>(g.color_mode.floats_per_gaussian());
  auto need = [&](const std::vector<float>& v, size_t want, const char* name) {
    if (v.size() != want)
      throw std::invalid_argument(fmt::format("Gaussians.{} has {} floats, expected n*{} = {}", name, v.size(),
                                              want / std::max<size_t>(n, 1), want));
  };
  need(g.means, n * 3, "means");
  need(g.quats, n * 4, "quats");
  need(g.scales, n * 3, "scales");
  need(g.colors, n * cf, "colors");
  color_mode = g.color_mode;
  count = n;
  means.resize(ctx, n * 3);
  quats.resize(ctx, n * 4);
  scales.resize(ctx, n * 3);
  opacities.resize(ctx, n);
  colors.resize(ctx, n * cf);
  means.write(q, g.means);
  quats.write(q, g.quats);
  scales.write(q, g.scales);
  opacities.write(q, g.opacities);
  colors.write(q, g.colors);
}

raster::Gaussians DeviceGaussians::download(ocl::Queue& q) const {
  raster::Gaussians g;
  g.color_mode = color_mode;
  g.means = means.read(q);
  g.quats = quats.read(q);
  g.scales = scales.read(q);
  g.opacities = opacities.read(q);
  g.colors = colors.read(q);
  return g;
}

raster::GaussianGrads DeviceGaussianGrads::download(ocl::Queue& q) const {
  return {means.read(q), quats.read(q), scales.read(q), opacities.read(q), colors.read(q)};
}

ocl::Kernel Rasterizer::compositing_kernel(const std::string& name, RasterOptions& shape, const std::string& extra,
                                           bool backward) {
  const auto& info = ctx_.info();
  const int C = shape.color.output_channels();
  const size_t across = static_cast<size_t>(items_x(shape)), items = across * static_cast<size_t>(shape.tile_height);
  auto need = [&](int b) {
    return backward ? backward_local_bytes(b, across, items, C) : forward_local_bytes(b, across, items, C);
  };
  // The estimate picks the first batch to try; the driver's CL_KERNEL_LOCAL_MEM_SIZE, which may
  // add its own, has the last word.
  int batch = fitting_batch(shape.batch, info.local_mem_bytes, need);
  while (batch > 0) {
    shape.batch = batch;
    ocl::Kernel k(ctx_.program("raster/" + name + ".cl", build_options(shape, true, false, true) + extra), name);
    const auto& l = k.limits();
    if (items > l.work_group_size)
      throw std::runtime_error(fmt::format(
          "{}: a tile of {} rows in the {} shape needs a work-group of {} work-items; the device allows {} for this "
          "kernel (CL_KERNEL_WORK_GROUP_SIZE); choose a smaller tile height",
          name, shape.tile_height, shape_name(shape.shape), items, l.work_group_size));
    if (l.local_mem_bytes <= std::min(l.device_local_mem_bytes, info.local_mem_bytes)) return k;
    batch = batch > 1 ? batch / 2 : 0;
  }
  throw std::runtime_error(fmt::format(
      "{}: tiles of {} rows with {} channels need {} bytes of local memory even with a batch of 1 Gaussian; "
      "the device has {} (CL_DEVICE_LOCAL_MEM_SIZE); choose a smaller tile height",
      name, shape.tile_height, C, need(1), info.local_mem_bytes));
}

Rasterizer::Rasterizer(ocl::Context& ctx, const RasterOptions& options)
    : ctx_(ctx), options_(options), scan_(ctx), sort_(ctx) {
  check_options(options_);
  options_.shape = resolve_shape(options_.shape, ctx.info());
  // A device with smaller work-groups than a tile's work-items gets shorter tiles (the image does
  // not depend on the tile shape).
  while (static_cast<size_t>(items_x(options_) * options_.tile_height) > ctx.info().max_work_group_size &&
         options_.tile_height > 1)
    options_.tile_height /= 2;
  project_ = ocl::Kernel(ctx.program("raster/project_gaussians.cl", build_options(options_, true, true, false)),
                         "project_gaussians");
  gather_ = ocl::Kernel(ctx.program("raster/tile_binning.cl"), "gather_tile_counts");
  emit_ = ocl::Kernel(ctx.program("raster/tile_binning.cl"), "emit_tile_keys");
  ranges_ = ocl::Kernel(ctx.program("raster/tile_binning.cl"), "tile_ranges");
  forward_ = compositing_kernel("rasterize_forward", options_, "", false);
  backward_batch_ = options_.batch;
}

void Rasterizer::ensure_backward_kernels() {
  // Built on first use: forward-only users (rendering, evaluation) never compile them. The backward
  // pass stages a partial per (Gaussian, row, value) besides the batch, so on devices with little
  // local memory (32 KiB, the OpenCL 1.2 minimum) it walks the list in smaller batches than the
  // forward pass; the batching does not change the result.
  if (backward_.name().empty()) {
    const std::string accumulate = options_.deterministic ? "" : " -DATOMIC_ACCUMULATE";
    RasterOptions shape = options_;
    backward_ = compositing_kernel("rasterize_backward", shape, accumulate, true);
    backward_batch_ = shape.batch;
    sum_partials_ =
        ocl::Kernel(ctx_.program("raster/project_gaussians_backward.cl", build_options(options_, false, true, false)),
                    "sum_gaussian_partials");
    project_backward_ =
        ocl::Kernel(ctx_.program("raster/project_gaussians_backward.cl", build_options(options_, false, true, false)),
                    "project_gaussians_backward");
  }
}

void Rasterizer::forward(ocl::Queue& q, const DeviceGaussians& g, const raster::Camera& camera,
                         std::span<const float> background, RasterFrame& f) {
  validate_camera(camera);
  const int C = options_.color.output_channels();
  if (!same_mode(g.color_mode, options_.color))
    throw std::invalid_argument(
        "Rasterizer::forward: the Gaussians' colour mode differs from the one the rasterizer was built for");
  if (background.size() != static_cast<size_t>(C))
    throw std::invalid_argument(
        fmt::format("Rasterizer::forward: background has {} values, expected {}", background.size(), C));
  const size_t n = g.count;
  const int W = camera.width, H = camera.height;
  const size_t pixels = static_cast<size_t>(W) * static_cast<size_t>(H);
  f.width = W;
  f.height = H;
  f.channels = C;
  f.gaussians = n;
  f.tiles_x = (W + options_.tile_width - 1) / options_.tile_width;
  f.tiles_y = (H + options_.tile_height - 1) / options_.tile_height;
  const size_t tiles = static_cast<size_t>(f.tiles_x) * static_cast<size_t>(f.tiles_y);

  f.color.resize(ctx_, pixels * C);
  f.alpha.resize(ctx_, pixels);
  f.depth.resize(ctx_, pixels);
  f.final_T.resize(ctx_, pixels);
  f.final_count.resize(ctx_, pixels);
  f.camera.resize(ctx_, HANDSPLAT_CAM_FLOATS);
  f.camera.write(q, camera_block(camera));
  f.background.resize(ctx_, C);
  f.background.write(q, background);
  for (auto* b : {&f.xy, &f.radius}) b->resize(ctx_, n * 2);
  f.conic.resize(ctx_, n * 3);
  f.depths.resize(ctx_, n);
  f.rgb.resize(ctx_, n * C);
  f.tile_rect.resize(ctx_, n * 4);
  for (auto* b : {&f.tiles_touched, &f.depth_keys, &f.order, &f.scratch_a, &f.scratch_b, &f.counts_sorted, &f.offsets,
                  &f.gauss_offset})
    b->resize(ctx_, n);
  f.ranges.resize(ctx_, tiles * 2);
  f.total.resize(ctx_, 1);
  f.total.fill(q, 0u);

  const cl_uint nn = static_cast<cl_uint>(n);
  const cl::NDRange per_gaussian(ocl::round_up(n, kGaussianGroup)), group(kGaussianGroup);
  // 1. Projection, counting Gaussians with non-finite fields.
  f.bad_counter.resize(ctx_, 1);
  f.bad_counter.fill(q, 0u);
  project_.args(nn, W, H, f.camera.get(), g.means.get(), g.quats.get(), g.scales.get(), g.opacities.get(),
                g.colors.get(), f.xy.get(), f.conic.get(), f.depths.get(), f.radius.get(), f.rgb.get(),
                f.tile_rect.get(), f.tiles_touched.get(), f.depth_keys.get(), f.bad_counter.get());
  q.launch(project_, per_gaussian, group);
  {
    cl_uint bad_count = 0;
    ocl::guarded([&] { q.get().enqueueReadBuffer(f.bad_counter.get(), CL_FALSE, 0, sizeof(cl_uint), &bad_count); });
    // 2. Depth order: sort the depth keys with the identity permutation (ties keep index order).
    sort_.iota(q, f.order, n);
    sort_.sort(q, f.depth_keys, f.order, f.scratch_a, f.scratch_b, n, 32);
    q.finish();
    f.bad_inputs = bad_count;
  }
  if (f.bad_inputs > 0)
    throw std::runtime_error(
        fmt::format("rasterizer: {} of {} Gaussians have a NaN or infinite mean, rotation, scale, "
                    "opacity or colour (or a zero quaternion)",
                    f.bad_inputs, n));

  // 3. Pair offsets in depth order, then the pair count (the one host synchronisation).
  gather_.args(nn, f.order.get(), f.tiles_touched.get(), f.counts_sorted.get());
  q.launch(gather_, per_gaussian, group);
  if (n > 0) scan_.run(q, f.counts_sorted.get(), f.offsets.get(), n, f.total.get());
  cl_uint pairs = 0;
  ocl::guarded([&] { q.get().enqueueReadBuffer(f.total.get(), CL_TRUE, 0, sizeof(cl_uint), &pairs); });
  f.pairs = pairs;

  // 4. Emit (tile, emission index) pairs in depth order and sort them by tile, stably.
  for (auto* b : {&f.pair_keys, &f.pair_vals, &f.pair_gaussian, &f.pair_scratch_k, &f.pair_scratch_v})
    b->resize(ctx_, pairs);
  emit_.args(nn, static_cast<cl_uint>(f.tiles_x), f.order.get(), f.offsets.get(), f.tile_rect.get(), f.pair_keys.get(),
             f.pair_vals.get(), f.pair_gaussian.get(), f.gauss_offset.get());
  q.launch(emit_, per_gaussian, group);
  sort_.sort(q, f.pair_keys, f.pair_vals, f.pair_scratch_k, f.pair_scratch_v, pairs, bits_for(tiles));
  f.ranges.fill(q, 0u);
  ranges_.args(static_cast<cl_uint>(pairs), f.pair_keys.get(), f.ranges.get());
  q.launch(ranges_, cl::NDRange(ocl::round_up(pairs, kGaussianGroup)), group);

  // 5. Compositing: one work-group per tile, one work-item per tile row (CPU shape) or pixel (GPU shape).
  const size_t ix = static_cast<size_t>(items_x(options_));
  forward_.args(W, H, static_cast<cl_uint>(f.tiles_x), f.ranges.get(), f.pair_vals.get(), f.pair_gaussian.get(),
                f.xy.get(), f.conic.get(), g.opacities.get(), f.depths.get(), f.radius.get(), f.rgb.get(),
                f.background.get(), f.color.get(), f.alpha.get(), f.depth.get(), f.final_T.get(), f.final_count.get());
  q.launch(forward_, cl::NDRange(f.tiles_x * ix, static_cast<size_t>(f.tiles_y) * options_.tile_height),
           cl::NDRange(ix, options_.tile_height));
}

void Rasterizer::backward(ocl::Queue& q, const DeviceGaussians& g, RasterFrame& f,
                          const ocl::DeviceBuffer<float>& v_color, const ocl::DeviceBuffer<float>* v_alpha,
                          const ocl::DeviceBuffer<float>* v_depth, DeviceGaussianGrads& grads) {
  const size_t pixels = static_cast<size_t>(f.width) * static_cast<size_t>(f.height);
  if (f.gaussians != g.count)
    throw std::invalid_argument("Rasterizer::backward: the frame was rendered from other Gaussians");
  if (v_color.size() != pixels * f.channels)
    throw std::invalid_argument(fmt::format("Rasterizer::backward: v_color has {} floats, expected C*H*W = {}",
                                            v_color.size(), pixels * f.channels));
  if (v_alpha && v_alpha->size() != pixels)
    throw std::invalid_argument(
        fmt::format("Rasterizer::backward: v_alpha has {} floats, expected H*W = {}", v_alpha->size(), pixels));
  if (v_depth && v_depth->size() != pixels)
    throw std::invalid_argument(
        fmt::format("Rasterizer::backward: v_depth has {} floats, expected H*W = {}", v_depth->size(), pixels));
  ensure_backward_kernels();
  const size_t n = g.count;
  const int C = f.channels;
  const size_t partials_per_pair = HANDSPLAT_PARTIALS(static_cast<size_t>(C));
  f.summed.resize(ctx_, n * partials_per_pair);
  if (options_.deterministic) {
    f.partials.resize(ctx_, f.pairs * partials_per_pair);
  } else {
    f.summed.fill(q, 0.f);
  }
  grads.means.resize(ctx_, n * 3);
  grads.quats.resize(ctx_, n * 4);
  grads.scales.resize(ctx_, n * 3);
  grads.opacities.resize(ctx_, n);
  grads.colors.resize(ctx_, n * static_cast<size_t>(g.color_mode.floats_per_gaussian()));

  backward_.args(f.width, f.height, static_cast<cl_uint>(f.tiles_x), cl_int{v_alpha != nullptr},
                 cl_int{v_depth != nullptr}, f.ranges.get(), f.pair_vals.get(), f.pair_gaussian.get(), f.xy.get(),
                 f.conic.get(), g.opacities.get(), f.depths.get(), f.radius.get(), f.rgb.get(), f.background.get(),
                 f.final_T.get(), f.final_count.get(), v_color.get(), v_alpha ? v_alpha->get() : v_color.get(),
                 v_depth ? v_depth->get() : v_color.get(), options_.deterministic ? f.partials.get() : f.summed.get());
  const size_t ix = static_cast<size_t>(items_x(options_));
  q.launch(backward_, cl::NDRange(f.tiles_x * ix, static_cast<size_t>(f.tiles_y) * options_.tile_height),
           cl::NDRange(ix, options_.tile_height));
  if (options_.deterministic) {
    sum_partials_.args(static_cast<cl_uint>(n), f.tiles_touched.get(), f.gauss_offset.get(), f.partials.get(),
                       f.summed.get());
    q.launch(sum_partials_, cl::NDRange(ocl::round_up(n, kGaussianGroup)), cl::NDRange(kGaussianGroup));
  }
  project_backward_.args(static_cast<cl_uint>(n), f.camera.get(), g.means.get(), g.quats.get(), g.scales.get(),
                         g.colors.get(), f.conic.get(), f.tiles_touched.get(), f.summed.get(), grads.means.get(),
                         grads.quats.get(), grads.scales.get(), grads.opacities.get(), grads.colors.get());
  q.launch(project_backward_, cl::NDRange(ocl::round_up(n, kGaussianGroup)), cl::NDRange(kGaussianGroup));
}

HostImage Rasterizer::download(ocl::Queue& q, const RasterFrame& f) {
  HostImage img;
  img.width = f.width;
  img.height = f.height;
  img.channels = f.channels;
  img.color = f.color.read(q);
  img.alpha = f.alpha.read(q);
  img.depth = f.depth.read(q);
  img.count = f.final_count.read(q);
  return img;
}

}  // namespace handsplat::ops
