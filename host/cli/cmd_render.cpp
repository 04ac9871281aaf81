// `handsplat render`: renders a standard 3DGS PLY with the OpenCL rasterizer to EXR (R, G, B, A, Z)
// and optionally PNG; with --grad-weights/--grad-out, writes dL/d(every stored PLY property) for
// L = Σ W·RGB, so the rasterizer can be checked against any other implementation.
#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <sstream>

#include "commands.hpp"
#include "handsplat/cl/profiler.hpp"
#include "handsplat/io/camera_json.hpp"
#include "handsplat/io/exr_image.hpp"
#include "handsplat/io/gaussian_ply.hpp"
#include "handsplat/io/png_image.hpp"
#include "handsplat/ops/raster/rasterizer.hpp"

namespace handsplat::cli {
namespace {

struct RenderArgs {
  std::string scene, camera, out, png, background = "0,0,0", grad_weights, grad_out;
  int tile_height = 16;
  std::string shape = "auto";
  bool deterministic = false;
};

std::vector<float> parse_background(const std::string& text) {
  std::vector<float> out;
  std::stringstream ss(text);
  for (std::string item; std::getline(ss, item, ',');) {
    char* end = nullptr;
    const float v = std::strtof(item.c_str(), &end);
    if (item.empty() || *end != '\0' || !std::isfinite(v))
      throw std::runtime_error(fmt::format("--background: '{}' is not a number (expected R,G,B)", item));
    out.push_back(v);
  }
  if (out.size() != 3) throw std::runtime_error(fmt::format("--background: got {} values, expected R,G,B", out.size()));
  return out;
}

int run_render(const RenderArgs& a, const GlobalOptions& global) {
  if (a.grad_weights.empty() != a.grad_out.empty())
    throw std::runtime_error("--grad-weights and --grad-out go together");
  const auto background = parse_background(a.background);
  const auto camera = io::read_camera_json(a.camera);
  const auto ply = io::read_gaussian_ply(a.scene);
  const auto gaussians = io::activate(ply);
  std::vector<float> weights;  // read before any device work: bad input fails fast
  if (!a.grad_weights.empty()) weights = io::read_exr_rgb_weights(a.grad_weights, camera.width, camera.height);

  ocl::ContextOptions copt;
  copt.device = global.device;
  ocl::Context ctx(copt);
  ocl::Profiler profiler;
  auto q = ctx.make_queue(global.timing ? &profiler : nullptr);
  ops::RasterOptions ropt;
  ropt.color = gaussians.color_mode;
  ropt.tile_height = a.tile_height;
  ropt.shape = ops::parse_shape(a.shape, "--raster-shape");
  ropt.deterministic = a.deterministic;
  ops::Rasterizer rasterizer(ctx, ropt);
  ops::DeviceGaussians dg;
  dg.upload(ctx, q, gaussians);
  ops::RasterFrame frame;
  const auto t0 = std::chrono::steady_clock::now();
  rasterizer.forward(q, dg, camera, background, frame);
  const auto img = ops::Rasterizer::download(q, frame);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();

  const size_t P = static_cast<size_t>(img.width) * img.height;
  io::write_exr(a.out, img.width, img.height,
                {{"R", img.color.data()},
                 {"G", img.color.data() + P},
                 {"B", img.color.data() + 2 * P},
                 {"A", img.alpha.data()},
                 {"Z", img.depth.data()}});
  if (!a.png.empty()) {
    std::vector<float> rgb(P * 3);
    for (size_t p = 0; p < P; ++p)
      for (int c = 0; c < 3; ++c) rgb[p * 3 + c] = img.color[c * P + p];
    io::write_png(a.png, img.width, img.height, 3, rgb.data());
  }
  fmt::print("rendered {} Gaussians ({} tile pairs) at {}x{} on {} ({} shape) in {:.1f} ms -> {}\n", gaussians.size(),
             frame.pairs, img.width, img.height, ctx.info().name, ops::shape_name(rasterizer.options().shape), ms,
             a.out);

  if (!weights.empty()) {
    std::vector<float> planar(P * 3);
    for (size_t p = 0; p < P; ++p)
      for (int c = 0; c < 3; ++c) planar[c * P + p] = weights[p * 3 + c];
    ocl::DeviceBuffer<float> v_color(ctx, q, planar);
    ops::DeviceGaussianGrads grads;
    rasterizer.backward(q, dg, frame, v_color, nullptr, nullptr, grads);
    io::write_gaussian_ply(a.grad_out, io::stored_gradients(ply, gaussians, grads.download(q)));
    fmt::print("wrote dL/d(stored properties) -> {}\n", a.grad_out);
  }
  if (global.timing) fmt::print("{}", profiler.report());
  return 0;
}

}  // namespace

void register_render(CLI::App& app, GlobalOptions& global, Action& action) {
  auto args = std::make_shared<RenderArgs>();
  auto* cmd = app.add_subcommand("render", "Render a standard 3DGS PLY to EXR (R, G, B, A, Z) and PNG");
  cmd->add_option("scene", args->scene, "3DGS PLY (binary little-endian, as the reference implementation writes)")
      ->required();
  cmd->add_option("--camera", args->camera, "Camera JSON: width, height, fx, fy, cx, cy, world_to_camera, near?")
      ->required();
  cmd->add_option("--out", args->out, "Output EXR")->required();
  cmd->add_option("--png", args->png, "Also write an 8-bit PNG of the colour");
  cmd->add_option("--background", args->background, "Background colour R,G,B")->default_str("0,0,0");
  cmd->add_option("--grad-weights", args->grad_weights, "EXR with R, G, B weights W: L = Σ W·RGB");
  cmd->add_option("--grad-out", args->grad_out, "PLY of dL/d(every stored property)");
  cmd->add_option("--tile-height", args->tile_height, "Rows per tile (a tuning knob; the image does not depend on it)")
      ->check(CLI::Range(1, 64));
  cmd->add_option("--raster-shape", args->shape,
                  "Compositing kernels: lanes (float vectors per tile row, CPUs), pixel (a work-item per pixel, GPUs) "
                  "or auto (by device; HANDSPLAT_RASTER_SHAPE overrides)")
      ->default_str("auto");
  cmd->add_flag("--deterministic", args->deterministic,
                "Bit-identical gradients run to run (fixed-order sums instead of atomic adds)");
  cmd->add_option("--device", global.device, "OpenCL device: P:D or part of its name")->envname("HANDSPLAT_DEVICE");
  cmd->add_flag("--timing", global.timing, "Print device time per kernel (reconstruct's --profile is a configuration)");
  cmd->callback([args, &global, &action] { action = [args, &global] { return run_render(*args, global); }; });
}

}  // namespace handsplat::cli
