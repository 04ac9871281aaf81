// The synthetic sequence generator behind `handsplat synth`: two hands grasp and move an object
// (models/synth/motion_script.hpp), frames are rendered with the CPU mesh rasterizer
// (models/synth/mesh_raster.hpp), masks come from its ID buffer, the initial estimate from the noise
// model (models/synth/noise_model.hpp). Partners: host/models/synth/generator.cpp, host/cli/cmd_synth.cpp,
// tests/models/test_synth.cpp; the bundled sample data/sample/ was made with it.
#pragma once

#include <filesystem>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "handsplat/io/sequence.hpp"
#include "handsplat/models/hand_model.hpp"
#include "handsplat/models/synth/mesh_raster.hpp"

namespace handsplat::models::synth {

struct SynthOptions {
  int frames = 48;
  int width = 256, height = 256;
  std::string object = "box";         // built-in shape (models/object_shapes.hpp) ...
  std::filesystem::path object_mesh;  // ... or a mesh file (OBJ / PLY), which wins when set
  unsigned long long seed = 0;
  double noise = 1.0;   // NoiseOptions::level
  int supersample = 2;  // render at k x resolution, box-filter down (anti-aliasing)
  double focal = 1.35;  // fx = fy = focal * width
  // kLambert (default): lit frames. kFlat: each pixel is the surface albedo alone, so view-independent
  // colours fit the frames exactly; recorded in sequence.json ("generator": {"shading": "flat"}) and
  // in the name (suffix "_flat"). Geometry, masks and the initial estimate do not depend on it.
  ShadingModel shading = ShadingModel::kLambert;
};

// "lambert" / "flat", and back; parse_shading throws naming the value and the accepted ones.
const char* shading_name(ShadingModel shading);
ShadingModel parse_shading(const std::string& name);

struct SynthOutput {
  io::Sequence sequence;     // frames, masks, initial estimate, ground truth (with vertices)
  std::vector<cv::Mat> ids;  // per frame CV_32SC1: 0 background, Agent index + 1 elsewhere
};

// Deterministic for (options, models). A mesh file is centred on its bounding box and, if its largest
// extent is outside [0.05, 0.30] m (other units, or not hand-held), scaled to 0.16 m.
SynthOutput generate_synthetic(const SynthOptions& options, const HandModel& right, const HandModel& left);

// The folder holding procedural_right/ and procedural_left/: `explicit_dir` if given (must exist), else
// $HANDSPLAT_MODELS_DIR, else data/models under $HANDSPLAT_SOURCE_DIR, beside or above `exe_dir`
// (up to three levels), or under `source_hint` (the source tree the binary was built from).
std::filesystem::path find_models_dir(const std::filesystem::path& explicit_dir, const std::filesystem::path& exe_dir,
                                      const std::filesystem::path& source_hint);

}  // namespace handsplat::models::synth
