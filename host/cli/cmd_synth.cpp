// `handsplat synth`: writes a synthetic two-hands-and-object sequence with ground truth and a noisy
// initial estimate (models/synth/generator.hpp) in the sequence format of docs/sequence_format.md.
#include <fmt/format.h>

#include <filesystem>
#include <regex>
#include <stdexcept>
#include <system_error>

#include "commands.hpp"
#include "handsplat/io/sequence.hpp"
#include "handsplat/models/hand_model.hpp"
#include "handsplat/models/object_shapes.hpp"
#include "handsplat/models/synth/generator.hpp"

namespace handsplat::cli {

namespace {

struct SynthArgs {
  std::string out;
  int frames = 48;
  std::string size = "256x256";
  std::string object = "box";
  std::string object_mesh;
  unsigned long long seed = 0;
  double noise = 1.0;
  std::string models;
  int supersample = 2;
  std::string frame_format = "jpg";
  std::string shading = "lambert";
};

std::filesystem::path exe_dir() {
  std::error_code ec;
  const auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::filesystem::path() : exe.parent_path();
}

}  // namespace

void register_synth(CLI::App& app, GlobalOptions& /*global*/, Action& action) {
  auto args = std::make_shared<SynthArgs>();
  auto* cmd = app.add_subcommand("synth", "Generate a synthetic bimanual hand-object sequence with ground truth");
  cmd->add_option("--out", args->out, "Output sequence folder")->required();
  cmd->add_option("--frames", args->frames, "Number of frames")->check(CLI::Range(1, 100000));
  cmd->add_option("--size", args->size, "Image size WxH");
  std::string names;
  for (const auto& n : models::builtin_object_names()) names += (names.empty() ? "" : ", ") + n;
  cmd->add_option("--object", args->object, "Built-in object: " + names);
  cmd->add_option("--object-mesh", args->object_mesh, "Object mesh file (OBJ or PLY), instead of --object")
      ->check(CLI::ExistingFile);
  cmd->add_option("--seed", args->seed, "Random seed (same seed, same files)");
  cmd->add_option("--noise", args->noise, "Noise level of the initial estimate (0 = exact, 1 = default)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--models", args->models,
                  "Folder holding procedural_right/ and procedural_left/ (default: data/models)");
  cmd->add_option("--supersample", args->supersample, "Anti-aliasing factor of the mesh rasterizer")
      ->check(CLI::Range(1, 8));
  cmd->add_option("--shading", args->shading,
                  "lambert (lit, default) or flat (the albedo alone: view-independent colours fit exactly)")
      ->check(CLI::IsMember({"lambert", "flat"}));
  cmd->add_option("--frame-format", args->frame_format, "Frame images: jpg (default) or png (lossless)")
      ->check(CLI::IsMember({"jpg", "png"}));
  cmd->callback([args, &action] {
    action = [args] {
      models::synth::SynthOptions opt;
      static const std::regex size_re(R"((\d+)x(\d+))");
      std::smatch m;
      if (!std::regex_match(args->size, m, size_re))
        throw std::runtime_error(fmt::format("--size '{}': expected WxH, e.g. 256x256", args->size));
      opt.width = std::stoi(m[1].str());
      opt.height = std::stoi(m[2].str());
      opt.frames = args->frames;
      opt.object = args->object;
      opt.object_mesh = args->object_mesh;
      opt.seed = args->seed;
      opt.noise = args->noise;
      opt.supersample = args->supersample;
      opt.shading = models::synth::parse_shading(args->shading);
      // Source tree this binary was built from: host/cli/cmd_synth.cpp -> repository root.
      const auto source_root = std::filesystem::path(__FILE__).parent_path().parent_path().parent_path();
      const auto dir = models::synth::find_models_dir(args->models, exe_dir(), source_root);
      const auto right = models::HandModel::load(dir / "procedural_right");
      const auto left = models::HandModel::load(dir / "procedural_left");
      const auto out = models::synth::generate_synthetic(opt, right, left);
      io::SequenceWriteOptions wo;
      wo.png_frames = args->frame_format == "png";
      io::write_sequence(args->out, out.sequence, wo);
      fmt::print("wrote {} ({} frames, {}x{}, object {}, seed {}, noise {}, shading {})\n", args->out, opt.frames,
                 opt.width, opt.height, opt.object_mesh.empty() ? opt.object : opt.object_mesh.string(), opt.seed,
                 opt.noise, args->shading);
      return 0;
    };
  });
}

}  // namespace handsplat::cli
