// TrainConfig <-> JSON through one list of fields (visit_fields), so the writer, the reader and the
// unknown-key check can never disagree about a name. Partners: include/handsplat/train/config.hpp.
#include "handsplat/train/config.hpp"

#include <fmt/format.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <set>
#include <stdexcept>
#include <tuple>

namespace handsplat::train {

namespace {

template <class V>
void visit_weights(V& v, const std::string& prefix, LossWeights& w, bool stage1) {
  v(prefix + "ssim", w.ssim);
  v(prefix + "vgg", w.vgg);
  if (stage1) v(prefix + "lbs", w.lbs);
  v(prefix + "mask_in", w.mask_in);
  v(prefix + "mask_background", w.mask_background);
  v(prefix + "silhouette", w.silhouette);
  if (stage1) {
    v(prefix + "color", w.color);
    v(prefix + "scale", w.scale);
    v(prefix + "smooth_joints", w.smooth_joints);
    v(prefix + "smooth_global_orient", w.smooth_global_orient);
    v(prefix + "smooth_pose", w.smooth_pose);
  }
}

template <class V>
void visit_lpips(V& v, const std::string& prefix, LpipsPatchConfig& p) {
  v(prefix + "patches", p.patches);
  v(prefix + "patch_size", p.patch_size);
  v(prefix + "in_mask", p.in_mask);
}

template <class V>
void visit_fields(V& v, TrainConfig& c) {
  v("profile", c.profile);
  v("seed", c.seed);
  v("frames.first", c.first_frame);
  v("frames.count", c.frame_count);
  v("frames.stride", c.frame_stride);
  v("frames.downscale", c.downscale);
  v("agents.hand_gaussians", c.agents.hand_gaussians);
  v("agents.object_gaussians", c.agents.object_gaussians);
  v("agents.init_scale_factor", c.agents.init_scale_factor);
  v("agents.hand_inset", c.agents.hand_inset);
  v("agents.triplane_resolution", c.agents.triplane_resolution);
  v("agents.triplane_channels", c.agents.triplane_channels);
  v("agents.appearance", c.agents.appearance);
  v("agents.deformation", c.agents.deformation);
  v("agents.geometry", c.agents.geometry);
  v("agents.learn_geometry", c.agents.learn_geometry);
  v("agents.object_learn_geometry", c.agents.object_learn_geometry);
  v("agents.object_explicit", c.agents.object_explicit);
  v("agents.learn_lbs", c.agents.learn_lbs);
  v("agents.lbs_temperature", c.agents.lbs_temperature);
  v("agents.opacity", c.agents.opacity);
  v("single.iterations", c.single.iterations);
  v("single.lr_means_init", c.single.lr_means_init);
  v("single.lr_means_final", c.single.lr_means_final);
  v("single.hand_centres_rate", c.single.hand_centres_rate);
  v("single.lr_network", c.single.lr_network);
  v("single.lr_planes", c.single.lr_planes);
  v("single.lr_deformation", c.single.lr_deformation);
  v("single.lr_rotation", c.single.lr_rotation);
  v("single.lr_log_scale", c.single.lr_log_scale);
  v("single.lr_opacity", c.single.lr_opacity);
  v("single.densify.every", c.single.densify.every);
  v("single.densify.from", c.single.densify.from);
  v("single.densify.until", c.single.densify.until);
  v("single.densify.grad_threshold", c.single.densify.grad_threshold);
  v("single.densify.percent_dense", c.single.densify.percent_dense);
  v("single.densify.min_opacity", c.single.densify.min_opacity);
  v("single.densify.max_gaussians", c.single.densify.max_gaussians);
  v("single.lr_frame", c.single.lr_frame);
  v("single.lr_frame_final", c.single.lr_frame_final);
  v("single.learn_frame_params", c.single.learn_frame_params);
  v("single.frame_params_from", c.single.frame_params_from);
  v("single.frame_optimizer", c.single.frame_optimizer);
  v("single.lr_frame_shared", c.single.lr_frame_shared);
  v("single.lr_frame_shared_final", c.single.lr_frame_shared_final);
  v("single.frame_shared_from", c.single.frame_shared_from);
  v("single.frame_shared_prior", c.single.frame_shared_prior);
  v("single.background", c.single.background);
  v("single.loss_normalization", c.single.loss_normalization);
  visit_lpips(v, "single.lpips.", c.single.lpips);
  v("single.lbs_target_every", c.single.lbs_target_every);
  v("single.occlusion_band", c.single.occlusion_band);
  v("single.occlusion_band_object", c.single.occlusion_band_object);
  v("single.occlusion_tolerance", c.single.occlusion_tolerance);
  visit_weights(v, "single.weights.", c.single.weights, true);
  v("joint.iterations", c.joint.iterations);
  v("joint.batch_frames", c.joint.batch_frames);
  v("joint.lr_transl", c.joint.lr_transl);
  v("joint.lr_transl_final", c.joint.lr_transl_final);
  v("joint.lr_transl_shared", c.joint.lr_transl_shared);
  v("joint.learn_global_orient", c.joint.learn_global_orient);
  v("joint.lr_global_orient", c.joint.lr_global_orient);
  v("joint.contact", c.joint.contact);
  v("joint.contact_weight", c.joint.contact_weight);
  v("joint.contact_reach", c.joint.contact_reach);
  v("joint.ray_contact_weight", c.joint.ray_contact_weight);
  v("joint.ray_contact_reach", c.joint.ray_contact_reach);
  v("joint.ray_contact_span", c.joint.ray_contact_span);
  v("joint.ray_contact_hold", c.joint.ray_contact_hold);
  v("joint.ray_contact_exclusive", c.joint.ray_contact_exclusive);
  v("joint.penetration_weight", c.joint.penetration_weight);
  v("joint.penetration_grid", c.joint.penetration_grid);
  v("joint.depth_order_weight", c.joint.depth_order_weight);
  v("joint.depth_order_margin", c.joint.depth_order_margin);
  v("joint.depth_order_keep", c.joint.depth_order_keep);
  v("joint.depth_order_behind_weight", c.joint.depth_order_behind_weight);
  v("joint.background", c.joint.background);
  v("joint.loss_normalization", c.joint.loss_normalization);
  visit_lpips(v, "joint.lpips.", c.joint.lpips);
  visit_weights(v, "joint.weights.", c.joint.weights, false);
  v("raster.tile_height", c.tile_height);
  v("raster.deterministic", c.deterministic);
  v("schedule.parallel", c.parallel);
  v("schedule.fission", c.fission);
  v("schedule.log_every", c.log_every);
  v("schedule.checkpoint_every", c.checkpoint_every);
  v("output.renders", c.output.renders);
  v("output.video", c.output.video);
  v("output.exr", c.output.exr);
  v("output.meshes", c.output.meshes);
  v("output.side_view_degrees", c.output.side_view_degrees);
  v("output.fps", c.output.fps);
  v("output.diagnostic_frames", c.output.diagnostic_frames);
}

nlohmann::json::json_pointer pointer_of(const std::string& dotted) {
  std::string p;
  size_t start = 0;
  while (start <= dotted.size()) {
    const size_t dot = dotted.find('.', start);
    p.push_back('/');  // (appending "/" + substr trips GCC 12's -Wrestrict false positive)
    p.append(dotted, start, dot == std::string::npos ? std::string::npos : dot - start);
    if (dot == std::string::npos) break;
    start = dot + 1;
  }
  return nlohmann::json::json_pointer(p);
}

struct Writer {
  nlohmann::json j = nlohmann::json::object();
  template <class T>
  void operator()(const std::string& path, const T& value) {
    j[pointer_of(path)] = value;
  }
};

const char* type_name(const nlohmann::json& v) { return v.type_name(); }

struct Reader {
  const nlohmann::json& j;
  const std::string& source;
  std::set<std::string> known;

  template <class T>
  void operator()(const std::string& path, T& value) {
    known.insert(path);
    const auto ptr = pointer_of(path);
    if (!j.contains(ptr)) return;
    const auto& v = j.at(ptr);
    auto fail = [&](const char* expected) {
      throw std::runtime_error(
          fmt::format("{}: field '{}' is {} ({}), expected {}", source, path, v.dump(), type_name(v), expected));
    };
    if constexpr (std::is_same_v<T, bool>) {
      if (!v.is_boolean()) fail("true or false");
      value = v.get<bool>();
    } else if constexpr (std::is_same_v<T, std::string>) {
      if (!v.is_string()) fail("a string");
      value = v.get<std::string>();
    } else if constexpr (std::is_same_v<T, std::vector<int>>) {
      if (!v.is_array()) fail("an array of integers");
      value.clear();
      for (const auto& e : v) {
        if (!e.is_number_integer()) fail("an array of integers");
        value.push_back(e.get<int>());
      }
    } else if constexpr (std::is_integral_v<T>) {
      if (!v.is_number_integer()) fail("an integer");
      if constexpr (std::is_unsigned_v<T>) {
        if (!v.is_number_unsigned()) fail("a non-negative integer");
      } else {
        // A value the field cannot hold must not wrap around silently.
        const bool fits = v.is_number_unsigned()
                              ? v.get<uint64_t>() <= static_cast<uint64_t>(std::numeric_limits<T>::max())
                              : v.get<int64_t>() >= std::numeric_limits<T>::min() &&
                                    v.get<int64_t>() <= std::numeric_limits<T>::max();
        if (!fits)
          fail(fmt::format("an integer in [{}, {}]", std::numeric_limits<T>::min(), std::numeric_limits<T>::max())
                   .c_str());
      }
      value = v.get<T>();
    } else {
      if (!v.is_number()) fail("a number");
      value = v.get<T>();
    }
  }

  // Every leaf of j must be a known field (or lie under one, for arrays).
  void check_unknown(const nlohmann::json& node, const std::string& prefix) const {
    for (auto it = node.begin(); it != node.end(); ++it) {
      const std::string path = prefix.empty() ? it.key() : prefix + "." + it.key();
      if (known.count(path)) continue;
      bool is_parent = false;
      for (const auto& k : known)
        if (k.rfind(path + ".", 0) == 0) is_parent = true;
      if (!is_parent || !it->is_object()) {
        std::string near;
        for (const auto& k : known)
          if (k.rfind(prefix.empty() ? "" : prefix + ".", 0) == 0) near += (near.empty() ? "" : ", ") + k;
        throw std::runtime_error(
            fmt::format("{}: unknown field '{}' (fields here: {})", source, path, near.empty() ? "none" : near));
      }
      check_unknown(*it, path);
    }
  }
};

// The seed paper's values; where it is silent, the released code's practice (docs/training.md): the random
// background behind render and target, and the mask terms over their own areas.
TrainConfig paper_profile() {
  TrainConfig c;
  c.profile = "paper";
  c.single.background = "random";
  c.single.loss_normalization = "mask";
  // The joint stage compares its images the same way (the released code has one loss for both).
  c.joint.background = "random";
  c.joint.loss_normalization = "mask";
  // Penetration term off, by measurement (docs/training.md): with eq. 8 it kept exact hands
  // out of the object and cut eq. 8's harm by half or more, but against an object estimate that
  // is itself centimetres off it held floating hands off the object (bundled sample, CD_h after stage 2
  // 12.6 -> 42.5 cm²), the paper's own case.
  c.joint.penetration_weight = 0.0;
  // The object's 3DGS densification on the released code's schedule (cfg_files/arctic.yaml obj.*:
  // every 600 iterations after 3000 until 15000, threshold 2e-4, prune below 0.005, cap 2e5), on
  // explicit per-Gaussian rotation, scale and opacity (docs/training.md, "Explicit Gaussians and
  // densification").
  c.agents.object_explicit = true;
  c.single.densify.every = 600;
  c.single.densify.from = 3000;
  c.single.densify.until = 15000;
  c.single.densify.grad_threshold = 2e-4;
  c.single.densify.percent_dense = 0.01;
  c.single.densify.min_opacity = 0.005;
  c.single.densify.max_gaussians = 200000;
  // LPIPS on four 128-pixel windows inside the mask (cfg obj.loss num_patches, patch_size; the sampler's
  // ratio_mask 0.9), in both stages, as the released code's one loss does.
  for (LpipsPatchConfig* p : {&c.single.lpips, &c.joint.lpips}) *p = {4, 128, 0.9};
  return c;
}

// The authors' release scripts (On-JungWoan/BIGS scripts/release/fit_hand.sh, fit_obj.sh,
// joint_train.sh with cfg_files/arctic.yaml) where they differ from the paper: 15K stage-1 steps (the
// hands' script; the object's runs 30K), centres 1.6e-4 x smpl_spatial 2 = 3.2e-4 -> 3.2e-6, triplane
// and appearance 1e-3, deformation and per-frame parameters 1e-4, L_LBS targets recomputed every step,
// the object's geometry learned; joint stage 30K single-frame steps moving Γ (2e-3 -> 2e-5, the scripts'
// 1e-3 x smpl_spatial 2) and Φ (1e-4) under the wrist-to-box-centre term.
TrainConfig released_profile() {
  TrainConfig c = paper_profile();
  c.profile = "released";
  // The object's geometry decoded as the release does; densification here needs the explicit
  // parameters, which the decoder replaces, so it is off (docs/training.md).
  c.agents.object_learn_geometry = true;
  c.agents.object_explicit = false;
  c.single.densify.every = 0;
  c.single.iterations = 15000;
  c.single.lr_means_init = 3.2e-4;
  c.single.lr_means_final = 3.2e-6;
  c.single.lr_network = 1e-3;
  c.single.lr_planes = 1e-3;
  c.single.lr_deformation = 1e-4;
  c.single.lr_frame = 1e-4;
  c.single.lbs_target_every = 1;
  c.joint.iterations = 30000;
  c.joint.batch_frames = 1;
  c.joint.lr_transl = 2e-3;
  c.joint.lr_transl_final = 2e-5;
  c.joint.learn_global_orient = true;
  c.joint.lr_global_orient = 1e-4;
  c.joint.contact = "wrist_to_box_centre";
  return c;
}

// Sized so the bundled sample (48 frames, 256²) trains on 2 CPU cores in a few minutes and the joint
// stage still shows its effect: fewer Gaussians, a coarse triplane, higher learning rates to make up
// for ~75x fewer iterations, and small frame batches in the cheap joint stage.
TrainConfig fast_profile() {
  TrainConfig c;
  c.profile = "fast";
  c.agents.hand_gaussians = 4096;
  // With the occlusion band below, 4x the object's Gaussians sharpened its checker (exact flat box:
  // 25.6 -> 26.4 dB inside its mask; without the band 22.1 -> 22.5, so the hands' fringe was the
  // limit first). docs/training.md, "The occlusion band".
  c.agents.object_gaussians = 16384;
  c.agents.triplane_resolution = 64;
  c.agents.triplane_channels = 16;
  // No densification of the object (the paper profile's, single.densify): measured with 4x the object's
  // Gaussians as the cap, its PSNR moved by −0.3 to +0.03 dB on two sequences and its job took 3-3.5x
  // as long (docs/training.md, "Explicit Gaussians and densification").
  c.agents.object_explicit = false;
  c.single.densify.every = 0;
  c.single.iterations = 600;
  c.single.lr_means_init = 1.6e-4;
  c.single.lr_means_final = 1.6e-5;
  c.single.lr_network = 1e-3;
  c.single.lr_planes = 1e-3;
  c.single.lr_deformation = 1e-3;
  // Chosen by measurement (docs/training.md, "Fitting the frames"). The per-frame rate stays at the
  // paper's 1e-4: each frame is sampled once in 48 steps, and Adam's normalised steps on such sparse
  // gradients move a row ~60x its rate per visit, so 1e-3 shook exact poses off the truth (box seed
  // 5 flat, exact: MPJPE 0 -> 1.85 mm, PSNR 20/19 dB; at 1e-4 0.26 mm, 26/27 dB). The released code's
  // random background and per-area normalisation made the mask terms see coverage (hands 11/13 ->
  // 20/19 dB), and the alpha silhouette term added 2-3 dB more.
  c.single.lr_frame = 1e-4;
  // A sequence-wide correction on top (train/frame_optimizer.hpp): at 1e-4 a frame's own row moves
  // ~1 mrad in its ~12 visits, far too little for a regressor's bias, while the shared offset steps
  // every iteration. Measured (docs/training.md, "A sequence-wide correction"): it waits 50 iterations
  // for the appearance (from the start its first steps followed a grey render and moved exact poses
  // 1.5 mm). At 1e-3 the bundled sample's MPJPE falls 17 % in stage 1 (the dense rows alone: 1.5 %);
  // 3e-3 corrects 25-35 % on every noisy sequence, and since the occlusion band below keeps exact
  // poses closer it keeps the lit exact box at 1.49 mm after both stages (without the band 1.81) and
  // train.fit_exact's short run at 0.91 mm (docs/training.md, "The occlusion band").
  c.single.lr_frame_shared = 3e-3;
  c.single.lr_frame_shared_final = 1e-4;
  c.single.frame_shared_from = 50;
  // Adam steps the shared correction ~3e-3 a step whatever its gradient's size, so a hand's columns the
  // frames barely see followed any small consistent pull: the lit exact cylinder's left thumb (θ 36-44,
  // self-occluded in most frames) curled 0.1 rad and its MPJPE reached 2.14 mm. The prior on θ and β
  // holds such columns (thumb 0.015 rad, MPJPE 1.65 mm) and leaves the sample's correction as it was
  // (MPJPE −25.0 %, CD_h −42 % after stage 1); at 1 the cylinder kept 1.45 mm but the sample only −22 %
  // (docs/training.md, "A prior on the shared correction").
  c.single.frame_shared_prior = 0.1;
  c.single.background = "random";
  c.single.loss_normalization = "mask";
  c.single.weights.silhouette = 1.0;
  // A hand rendered alone spread its splats a pixel over the object it lies on (the object's first
  // ring of pixels around the hands was 76-79 % of the way to the hand's colour); the band makes those
  // pixels background where the hand's mesh is not behind the object, and the object's band does the
  // same for the object's edge over the hands. Exact flat box: the object 22.1 -> 25.6 dB; PSNR up
  // after both stages on every sequence measured, noisy MPJPE +1-2 %.
  c.single.occlusion_band = 2;
  c.single.occlusion_band_object = 2;
  // 720 steps of 4 frames cost what 60 steps over all 48 do, and the extra steps lowered CD_h further
  // (bundled sample 15.0 -> 8.3 cm², bottle seed 7 16.9 -> 18.2: 31.9 -> 26.5 cm² summed).
  c.joint.iterations = 720;
  c.joint.batch_frames = 4;
  c.joint.lr_transl = 1e-3;
  // Chosen by measurement on two synthetic sequences (docs/training.md): eq. 8 pulls every Γ onto the
  // object's and made the one whose hands sink into the object worse (CD_h initial 19.2, joint 31.4
  // cm²); the released code's squared wrist-to-box-centre term lowered CD_h on both (47.7 -> 16.7,
  // 19.2 -> 16.9).
  c.joint.contact = "wrist_to_box_centre";
  // Penetration term off: with this contact term it raised CD_h on all three measured sequences
  // (docs/training.md: sample 9.1 -> 44.5, bottle seed 7 16.9 -> 26.5, exact box 0.93 -> 1.12 cm²).
  c.joint.penetration_weight = 0.0;
  // The joint stage compares images as stage 1 does (random background, per-area terms, silhouette):
  // with the old black, image-mean terms the contact term dragged the hands off their masks and PSNR
  // fell in stage 2 on every sequence. Against those firmer image terms λ8 = 5 (λ8 = 3: sample 13.0
  // cm², bottle 12.5; λ8 = 5 without the silhouette: 6.9, 17.5) lowered the summed CD_h of four
  // sequences most (bundled sample 47.7 -> 7.0, exact lit box 0.67 -> 0.66, bottle seed 7 19.2 ->
  // 14.3, noisy flat box 14.0 -> 2.8 cm²; docs/training.md, "The joint stage's image terms").
  c.joint.background = "random";
  c.joint.loss_normalization = "mask";
  c.joint.weights.silhouette = 1.0;
  c.joint.contact_weight = 5.0;
  // Depth order: a hand that stage 1 left behind the object is hidden, and no image term can bring it
  // back. λ 100 over the 75 % of each hand's overlap most in front (docs/training.md, "Depth order"):
  // bundled sample CD_h 4.95 -> 3.35 cm², bottle seed 7 13.41 -> 13.35; over every pixel (keep 1)
  // the sample reached 2.91 but the bottle 16.2, its right hand pushed off by fingertips that stage
  // 1's finger pose curls behind the bottle.
  c.joint.depth_order_weight = 100.0;
  c.joint.depth_order_keep = 0.75;
  // And behind where the frame shows the object over a hand's surface, the two orders sharing one
  // mean over their cells (docs/training.md, "Depth order behind"): CD_h after stage 2, bottle seed 7
  // 12.33 -> 9.13 cm², noisy flat box 2.34 -> 2.31, bundled sample 3.61 -> 4.18, exact lit box and
  // cylinder within 0.03.
  c.joint.depth_order_behind_weight = 100.0;
  // With LPIPS weights installed: four windows of 64 pixels, a quarter of a 256² frame's pixels, where the
  // released code's 128 would cost what the whole frame does (docs/training.md, "LPIPS on windows").
  for (LpipsPatchConfig* p : {&c.single.lpips, &c.joint.lpips}) *p = {4, 64, 0.9};
  c.log_every = 10;
  c.checkpoint_every = 200;
  return c;
}

// `fast` for sequences in which the hands hold the object in most frames (docs/training.md, "Depth order
// behind"): per frame and hand the surface term within 8 cm of the object and the wrist pull beyond,
// depth order over 90 % of the cells, Γ's rate decaying to 1e-4. CD_h after stage 2 against `fast`:
// bottle seed 7 3.56 (−81 %) against 9.13, noisy flat box 2.65 (−81 %) against 2.31, bundled sample
// 17.41 (−64 %) against 4.18: its right hand, left 8 cm behind the box beside it, is held on the box's
// back face, where only the wrist pull brings it forward.
TrainConfig fast_grasp_profile() {
  TrainConfig c = fast_profile();
  c.profile = "fast_grasp";
  c.joint.contact = "surface_or_wrist";
  c.joint.contact_reach = 0.08;
  c.joint.depth_order_keep = 0.9;
  c.joint.lr_transl_final = 1e-4;
  return c;
}

}  // namespace

std::vector<std::string> profile_names() { return {"paper", "released", "fast", "fast_grasp"}; }

TrainConfig profile_config(const std::string& name) {
  if (name == "paper") return paper_profile();
  if (name == "released") return released_profile();
  if (name == "fast") return fast_profile();
  if (name == "fast_grasp") return fast_grasp_profile();
  throw std::invalid_argument(fmt::format("unknown profile '{}' (profiles: paper, released, fast, fast_grasp)", name));
}

nlohmann::json to_json(const TrainConfig& config) {
  Writer w;
  TrainConfig copy = config;
  visit_fields(w, copy);
  return w.j;
}

TrainConfig config_from_json(const nlohmann::json& j, const std::string& source) {
  if (!j.is_object())
    throw std::runtime_error(fmt::format("{}: expected a JSON object, found {}", source, j.type_name()));
  std::string base = "paper";
  if (j.contains("profile")) {
    if (!j["profile"].is_string())
      throw std::runtime_error(
          fmt::format("{}: field 'profile' must be a string (profiles: paper, released, fast, fast_grasp)", source));
    base = j["profile"].get<std::string>();
  }
  TrainConfig c;
  try {
    c = profile_config(base);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(fmt::format("{}: field 'profile': {}", source, e.what()));
  }
  Reader r{j, source, {}};
  visit_fields(r, c);
  r.check_unknown(j, "");
  validate(c, source);
  return c;
}

TrainConfig load_config(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(fmt::format("{}: cannot open the configuration file", path.string()));
  nlohmann::json j;
  try {
    in >> j;
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(fmt::format("{}: not valid JSON: {}", path.string(), e.what()));
  }
  return config_from_json(j, path.string());
}

void validate(const TrainConfig& c, const std::string& source) {
  std::vector<std::string> bad;
  auto positive = [&](const char* name, double v) {
    if (!(v > 0) || !std::isfinite(v)) bad.push_back(fmt::format("'{}' is {}, expected > 0", name, v));
  };
  auto non_negative = [&](const char* name, double v) {
    if (!(v >= 0) || !std::isfinite(v)) bad.push_back(fmt::format("'{}' is {}, expected >= 0", name, v));
  };
  auto widths = [&](const char* name, const std::vector<int>& w) {
    for (int x : w)
      if (x < 1 || x > 4096) bad.push_back(fmt::format("'{}' has width {}, expected 1..4096", name, x));
  };
  positive("agents.hand_gaussians", c.agents.hand_gaussians);
  positive("agents.object_gaussians", c.agents.object_gaussians);
  if (c.agents.triplane_resolution < 2)
    bad.push_back(fmt::format("'agents.triplane_resolution' is {}, expected >= 2", c.agents.triplane_resolution));
  positive("agents.triplane_channels", c.agents.triplane_channels);
  widths("agents.appearance", c.agents.appearance);
  widths("agents.deformation", c.agents.deformation);
  widths("agents.geometry", c.agents.geometry);
  positive("agents.lbs_temperature", c.agents.lbs_temperature);
  if (!(c.agents.opacity > 0 && c.agents.opacity <= 1))
    bad.push_back(fmt::format("'agents.opacity' is {}, expected in (0, 1]", c.agents.opacity));
  non_negative("single.iterations", c.single.iterations);
  non_negative("joint.iterations", c.joint.iterations);
  if (c.joint.batch_frames == 0 || c.joint.batch_frames < -1)
    bad.push_back(fmt::format("'joint.batch_frames' is {}, expected -1 (every frame) or >= 1", c.joint.batch_frames));
  positive("agents.init_scale_factor", c.agents.init_scale_factor);
  non_negative("agents.hand_inset", c.agents.hand_inset);
  for (auto [name, v] : {std::pair{"single.lr_means_init", c.single.lr_means_init},
                         {"single.lr_means_final", c.single.lr_means_final},
                         {"single.lr_network", c.single.lr_network},
                         {"single.lr_planes", c.single.lr_planes},
                         {"single.lr_deformation", c.single.lr_deformation},
                         {"single.lr_rotation", c.single.lr_rotation},
                         {"single.lr_log_scale", c.single.lr_log_scale},
                         {"single.lr_opacity", c.single.lr_opacity},
                         {"single.lr_frame", c.single.lr_frame},
                         {"joint.lr_transl", c.joint.lr_transl},
                         {"joint.lr_global_orient", c.joint.lr_global_orient}})
    positive(name, v);
  for (auto [prefix, w] : {std::pair{"single.weights", &c.single.weights}, {"joint.weights", &c.joint.weights}}) {
    for (auto [name, v] : {std::pair{"ssim", w->ssim},
                           {"vgg", w->vgg},
                           {"lbs", w->lbs},
                           {"mask_in", w->mask_in},
                           {"mask_background", w->mask_background},
                           {"color", w->color},
                           {"scale", w->scale},
                           {"silhouette", w->silhouette},
                           {"smooth_joints", w->smooth_joints},
                           {"smooth_global_orient", w->smooth_global_orient},
                           {"smooth_pose", w->smooth_pose}})
      non_negative(fmt::format("{}.{}", prefix, name).c_str(), v);
  }
  non_negative("joint.contact_weight", c.joint.contact_weight);
  non_negative("joint.penetration_weight", c.joint.penetration_weight);
  non_negative("joint.depth_order_weight", c.joint.depth_order_weight);
  non_negative("joint.depth_order_behind_weight", c.joint.depth_order_behind_weight);
  non_negative("joint.depth_order_margin", c.joint.depth_order_margin);
  if (!(c.joint.depth_order_keep > 0 && c.joint.depth_order_keep <= 1))
    bad.push_back(fmt::format("'joint.depth_order_keep' is {}, expected in (0, 1]", c.joint.depth_order_keep));
  if (c.joint.penetration_grid < 8 || c.joint.penetration_grid > 512)
    bad.push_back(fmt::format("'joint.penetration_grid' is {}, expected 8..512", c.joint.penetration_grid));
  for (auto [stage, background, norm] : {std::tuple{"single", &c.single.background, &c.single.loss_normalization},
                                         {"joint", &c.joint.background, &c.joint.loss_normalization}}) {
    if (*background != "black" && *background != "random")
      bad.push_back(fmt::format("'{}.background' is \"{}\", expected \"black\" or \"random\"", stage, *background));
    if (*norm != "image" && *norm != "mask")
      bad.push_back(fmt::format("'{}.loss_normalization' is \"{}\", expected \"image\" or \"mask\"", stage, *norm));
  }
  for (auto [stage, p] : {std::pair{"single", &c.single.lpips}, {"joint", &c.joint.lpips}}) {
    if (p->patches < 0 || p->patches > kMaxLpipsPatches)
      bad.push_back(fmt::format("'{}.lpips.patches' is {}, expected 0 (the whole frame) to {}", stage, p->patches,
                                kMaxLpipsPatches));
    if (p->patch_size < 16)
      bad.push_back(fmt::format("'{}.lpips.patch_size' is {}, expected >= 16 pixels (VGG's fifth block needs 16)",
                                stage, p->patch_size));
    if (!(p->in_mask >= 0 && p->in_mask <= 1))
      bad.push_back(fmt::format("'{}.lpips.in_mask' is {}, expected in [0, 1]", stage, p->in_mask));
  }
  {
    const auto& d = c.single.densify;
    non_negative("single.densify.every", d.every);
    non_negative("single.densify.from", d.from);
    if (d.until < d.from)
      bad.push_back(fmt::format("'single.densify.until' is {}, expected >= single.densify.from ({})", d.until, d.from));
    positive("single.densify.grad_threshold", d.grad_threshold);
    positive("single.densify.percent_dense", d.percent_dense);
    if (!(d.min_opacity >= 0 && d.min_opacity < 1))
      bad.push_back(fmt::format("'single.densify.min_opacity' is {}, expected in [0, 1)", d.min_opacity));
    if (d.max_gaussians < 1)
      bad.push_back(fmt::format("'single.densify.max_gaussians' is {}, expected >= 1", d.max_gaussians));
    else if (d.every > 0 && d.max_gaussians < c.agents.object_gaussians)
      bad.push_back(fmt::format("'single.densify.max_gaussians' is {}, expected >= agents.object_gaussians ({})",
                                d.max_gaussians, c.agents.object_gaussians));
    if (d.every > 0 && !c.agents.object_explicit)
      bad.push_back("'single.densify.every' is > 0, which needs 'agents.object_explicit' true");
    if (c.agents.object_explicit && (c.agents.learn_geometry || c.agents.object_learn_geometry))
      bad.push_back(
          "'agents.object_explicit' is true with 'agents.learn_geometry' or 'agents.object_learn_geometry': the "
          "object learns its geometry either explicitly or through the decoder, not both");
  }
  non_negative("single.lbs_target_every", c.single.lbs_target_every);
  non_negative("single.frame_params_from", c.single.frame_params_from);
  non_negative("single.lr_frame_final", c.single.lr_frame_final);
  non_negative("single.lr_frame_shared", c.single.lr_frame_shared);
  non_negative("single.lr_frame_shared_final", c.single.lr_frame_shared_final);
  non_negative("single.frame_shared_from", c.single.frame_shared_from);
  non_negative("single.frame_shared_prior", c.single.frame_shared_prior);
  non_negative("single.hand_centres_rate", c.single.hand_centres_rate);
  for (auto [name, band] : {std::pair{"single.occlusion_band", c.single.occlusion_band},
                            {"single.occlusion_band_object", c.single.occlusion_band_object}})
    if (band < 0 || band > 64) bad.push_back(fmt::format("'{}' is {}, expected 0..64 pixels", name, band));
  non_negative("single.occlusion_tolerance", c.single.occlusion_tolerance);
  non_negative("joint.lr_transl_final", c.joint.lr_transl_final);
  non_negative("joint.lr_transl_shared", c.joint.lr_transl_shared);
  if (c.single.frame_optimizer != "dense" && c.single.frame_optimizer != "lazy")
    bad.push_back(
        fmt::format("'single.frame_optimizer' is \"{}\", expected \"dense\" or \"lazy\"", c.single.frame_optimizer));

  positive("joint.contact_reach", c.joint.contact_reach);
  non_negative("joint.ray_contact_weight", c.joint.ray_contact_weight);
  positive("joint.ray_contact_reach", c.joint.ray_contact_reach);
  positive("joint.ray_contact_span", c.joint.ray_contact_span);
  non_negative("joint.ray_contact_hold", c.joint.ray_contact_hold);
  if (c.joint.ray_contact_span > 1.0)
    bad.push_back(fmt::format("'joint.ray_contact_span' is {}, expected at most 1 m", c.joint.ray_contact_span));
  if (c.joint.contact != "translation" && c.joint.contact != "wrist_to_box_centre" && c.joint.contact != "surface" &&
      c.joint.contact != "surface_or_wrist")
    bad.push_back(
        fmt::format("'joint.contact' is \"{}\", expected \"translation\", \"wrist_to_box_centre\", \"surface\" or "
                    "\"surface_or_wrist\"",
                    c.joint.contact));
  if (c.first_frame < 0) bad.push_back(fmt::format("'frames.first' is {}, expected >= 0", c.first_frame));
  if (c.frame_count == 0 || c.frame_count < -1)
    bad.push_back(fmt::format("'frames.count' is {}, expected -1 (all) or >= 1", c.frame_count));
  positive("frames.stride", c.frame_stride);
  positive("frames.downscale", c.downscale);
  if (c.tile_height < 1 || c.tile_height > 64)
    bad.push_back(fmt::format("'raster.tile_height' is {}, expected 1..64", c.tile_height));
  positive("schedule.log_every", c.log_every);
  positive("schedule.checkpoint_every", c.checkpoint_every);
  positive("output.fps", c.output.fps);
  if (c.output.diagnostic_frames < 0)
    bad.push_back(fmt::format("'output.diagnostic_frames' is {}, expected >= 0", c.output.diagnostic_frames));
  if (!std::isfinite(c.output.side_view_degrees)) bad.push_back("'output.side_view_degrees' must be finite");
  if (bad.empty()) return;
  std::string msg = fmt::format("{}: invalid configuration:", source);
  for (const auto& b : bad) msg += "\n  " + b;
  throw std::runtime_error(msg);
}

}  // namespace handsplat::train
