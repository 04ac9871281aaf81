// The trainer's configuration: every loss weight, learning rate, iteration count and size of both
// stages, as one JSON file. Two built-in profiles: `paper` (the seed paper's values: 45K iterations,
// ~50k Gaussians per hand, triplane 256²x32) and `fast` (the bundled sample on a 2-core CPU in minutes).
// A file may name a base profile and override any subset of fields; unknown keys are errors.
// Partners: host/train/config.cpp, tests/train/test_config.cpp, docs/training.md.
#pragma once

#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace handsplat::train {

// λ of each term (seed paper eq. 4, 5, 7); the mask weights are the released code's.
struct LossWeights {
  double ssim = 0.2;              // λ1, 1 − masked SSIM
  double vgg = 1.0;               // λ2, LPIPS-VGG (needs the converted weights, docs/lpips.md)
  double lbs = 1000.0;            // λ3, hands only
  double mask_in = 1.3;           // λ4, in-mask L1
  double mask_background = 10.0;  // λ5, colour outside every agent's mask
  double color = 0.1;             // λ6, stage 1 only
  double scale = 100.0;           // λ7, stage 1 only
  // Explicit alpha silhouette (docs/training.md): mean (1 − α) inside the agent's mask plus mean α outside
  // every agent's mask, each over its own area. 0 = off (the paper has no such term).
  double silhouette = 0.0;
  // Temporal terms of the released code (bigs/losses/loss.py j3d_smt_reg, rot_smt_reg, pose_smt_reg),
  // stage 1, hands only: L1 of the frame's 21 joints against the neighbouring frame's joints of the
  // initial estimate (mean over xyz, sum over joints), of Φ and of θ against the neighbour's current
  // values. 0 = off (the release scripts leave them off).
  double smooth_joints = 0.0;
  double smooth_global_orient = 0.0;
  double smooth_pose = 0.0;
};

// Where L_basic's LPIPS compares the images (train/lpips_patches.hpp). The released code scores it on
// `patches` square windows of `patch_size` pixels (bigs/utils/sampler.py, cfg obj.loss: 4 of 128), each
// centred on a pixel of the mask with probability `in_mask` for the whole draw (its ratio_mask 0.9),
// anywhere in the frame otherwise, and averages over the windows. 0 patches = the whole frame.
inline constexpr int kMaxLpipsPatches = 64;  // the draws of one comparison use 1 + 2 x this hash slots

struct LpipsPatchConfig {
  int patches = 0;
  int patch_size = 128;
  double in_mask = 0.9;
};

struct AgentsConfig {
  int hand_gaussians = 50000;
  int object_gaussians = 20000;
  // In-plane standard deviation of an initial Gaussian / mean incident edge length. At 1 the splats of
  // neighbouring vertices overlap (alpha ~0.85 midway); at 0.5 they leave visible holes between them.
  double init_scale_factor = 1.0;
  // A hand's initial centres sit this many in-plane σ inside its mesh, along the vertex normals. On the
  // mesh itself the splats' α = ½ contour lies ~1 px outside the mesh's silhouette (the tails of the
  // splats near the contour add up), and the image terms pull an exact hand ~5 mm deeper to shrink it;
  // at 1 the contour is the mesh's. Off in every profile: it lowered CD_h but raised MPJPE on the
  // sequences measured (docs/training.md, "The splats' silhouette"). 0 = on the mesh (the paper).
  double hand_inset = 0.0;
  int triplane_resolution = 256;
  int triplane_channels = 32;
  std::vector<int> appearance = {64, 64};
  std::vector<int> deformation = {128, 128};
  std::vector<int> geometry = {128, 128};
  bool learn_geometry = false;  // paper mode: decode rotation, scale and offset too
  // The object alone decodes rotation, scale and offset (the released code learns the object's
  // geometry and keeps the hands' fixed); learn_geometry true turns it on for every agent.
  bool object_learn_geometry = false;
  // The object's rotation, one log scale (all three axes) and opacity are learned per Gaussian
  // (3DGS's parameters; ops::AgentConfig::explicit_gaussians), which single.densify needs. Not with
  // learn_geometry or object_learn_geometry.
  bool object_explicit = false;
  bool learn_lbs = true;
  double lbs_temperature = 1.0;
  double opacity = 1.0;  // constant opacity of every Gaussian (the released code's hands)
};

// 3DGS densification of the object in stage 1 (train/densify.hpp). The released code (On-JungWoan/BIGS,
// cfg_files/arctic.yaml obj.*): every 600 iterations from 3000 until 15000 of the object's 30K,
// threshold 2e-4, cap 2e5.
struct DensifyConfig {
  int every = 0;                 // iterations between passes; 0 = off
  int from = 0;                  // a pass runs after iteration it when from < it + 1 <= until
  int until = 0;                 // and (it + 1) % every == 0; gradients are accumulated until then
  double grad_threshold = 2e-4;  // mean view-space gradient norm (NDC units, as 3DGS) that selects
  double percent_dense = 0.01;   // clone at largest scale <= this x the object's half box diagonal, else split
  double min_opacity = 0.005;    // prune below (0 = never)
  int max_gaussians = 200000;    // cap on the object's count
};

struct SingleStageConfig {
  int iterations = 45000;
  double lr_means_init = 1.6e-4;  // log-linear decay over the stage (3DGS)
  double lr_means_final = 1.6e-6;
  // Multiplies the hands' centre rate (both ends of the schedule; the object keeps lr_means_*). Free
  // hand centres fit a misplaced hand by moving its splats instead of its pose: a hand drawn 13 % too
  // large shrinks its canonical splats while Γ stays too near. 0 = the hands' centres stay on the mesh.
  double hand_centres_rate = 1.0;
  double lr_network = 1e-4;      // the appearance (and geometry) decoder weights
  double lr_planes = 1e-4;       // the triplane planes (the released code's "vembed")
  double lr_deformation = 1e-4;  // the LBS decoder weights (hands)
  // agents.object_explicit: the rates of the object's rotations, log scales and opacity logits (the
  // released code's per-Gaussian rates, cfg_files/arctic.yaml obj.lr rotation, scaling, opacity).
  double lr_rotation = 1e-3;
  double lr_log_scale = 5e-3;
  double lr_opacity = 5e-2;
  DensifyConfig densify;
  double lr_frame = 1e-4;  // per-frame Φ, θ, β, Γ of hands and Φ, Γ of the object
  // When > 0, the per-frame rate decays log-linearly from lr_frame to this over the stage (large
  // corrections early, a still pose at the end); 0 = constant.
  double lr_frame_final = 0.0;
  bool learn_frame_params = true;
  // "dense": Adam over the whole [T, P] track every step, unsampled rows with zero gradient (as
  // PyTorch steps the released code's per-frame tensors); "lazy": only the rows with a gradient step,
  // each with its own bias correction (SparseAdam), so a frame moves ~lr per visit.
  std::string frame_optimizer = "dense";
  // Rate of the sequence-wide correction shared by every frame's parameters (train/frame_optimizer.hpp),
  // stepped each iteration from the sampled frame's gradient; it decays log-linearly to
  // lr_frame_shared_final when that is > 0. 0 = off (the paper and the released code have none).
  double lr_frame_shared = 0.0;
  double lr_frame_shared_final = 0.0;
  // Iteration from which the shared correction steps (its Adam's first steps are ~lr whatever the
  // gradient, so it waits for the appearance to be learned; the frames' own rows need not).
  int frame_shared_from = 0;
  // Weight w of the prior (w/2)·‖d̄‖² on a hand's θ and β, d̄ the mean over the frames of the track's
  // deviation from the initial estimate, acting on the shared correction (train/frame_optimizer.hpp
  // shared_offset_prior). 0 = off.
  double frame_shared_prior = 0.0;
  // Iteration from which the per-frame parameters move: before it only the Gaussians and the network
  // learn, so a pose is not pulled by an appearance that has not been learned yet. 0 = from the start.
  int frame_params_from = 0;
  // "black": render over black and compare with the frame masked to black (the paper's wording).
  // "random": the released code's practice, a new uniform random colour each iteration behind both
  // the render and the masked frame, so the mask terms see coverage (alpha), not colour.
  std::string background = "black";
  // "image": every term is a mean over the whole image (C·H·W). "mask": the released code's, the
  // in-mask L1 divided by the mask's area, the background term by the background's area and SSIM of
  // the composited images scaled by the mask's share of the image.
  std::string loss_normalization = "image";
  LpipsPatchConfig lpips;  // single.lpips.*: where the LPIPS term compares (the whole frame by default)
  // Iterations between recomputations of the hands' L_LBS targets at the current centres (K = 6
  // nearest model vertices, kept where exp(−L1/0.02) > 0.9, the released code); 0 = frozen at
  // initialisation.
  int lbs_target_every = 0;
  // Each agent is rendered alone, so other agents' pixels are ignored and splats can spread over them.
  // Within this many pixels of a hand's mask, another agent's pixel is background for the hand unless
  // the hand's posed mesh lies behind the one seen there (train/occlusion_band.hpp). 0 = off (the
  // released code ignores them). occlusion_band_object is the same for the object, whose initial mesh
  // is a coarser estimate than a hand model's.
  int occlusion_band = 0;
  int occlusion_band_object = 0;
  double occlusion_tolerance = 0.0;  // metres: "behind" is deeper than the other mesh minus this
  LossWeights weights;
};

struct JointStageConfig {
  int iterations = 5000;
  int batch_frames = 1;     // frames rendered per iteration (gradients summed); -1: every frame
  double lr_transl = 1e-4;  // hands' Γ
  // When > 0, Γ's rate decays log-linearly from lr_transl to this over the stage (the release
  // scripts: 2e-3 -> 2e-5); 0 = constant.
  double lr_transl_final = 0.0;
  // When > 0, each hand's Γ also has one offset shared by every frame, stepped at this rate (on the
  // same schedule) by the sum of the batch's Γ gradients; 0 = off.
  double lr_transl_shared = 0.0;
  bool learn_global_orient = false;  // the released code also moves the hands' Φ
  double lr_global_orient = 1e-4;
  // "translation" (eq. 8), "wrist_to_box_centre" (released code) or "surface": the hand's nearest
  // Gaussian centre pulled onto the object's surface when it is off it by less than contact_reach, and
  // let go at contact (ops/loss/surface_contact_loss.hpp; pair it with penetration_weight), or
  // "surface_or_wrist": per frame and hand, "surface" within the reach and the wrist-to-box-centre pull
  // beyond it (a hand far off the object has no surface term to bring it back).
  std::string contact = "translation";
  double contact_weight = 1.0;  // λ8
  double contact_reach = 0.03;  // m, "surface" and "surface_or_wrist"
  // Contact in depth, beside the term above: a hand off the object's mesh is moved along its viewing
  // ray alone to where it would touch it (the nearer root), or, beside it, to the middle of its closest
  // approach when that is within ray_contact_reach; one inside by less than ray_contact_hold is pushed
  // back out, one deeper let go (ops/loss/ray_contact_loss.hpp). λ t*², applied as its proximal step
  // after Adam's (a fraction 2λτ / (1 + 2λτ) of the way, τ Γ's rate). 0 = off: no profile takes it
  // (docs/training.md, "Contact in depth").
  double ray_contact_weight = 0.0;
  double ray_contact_reach = 0.08;  // m
  double ray_contact_span = 0.15;   // m searched each way along the ray (at most 1)
  double ray_contact_hold = 0.005;  // m: a hand inside the mesh by less is pushed back out to its surface
  // The eq. 8 / wrist-to-box-centre pull then acts only on the hands, per frame, that the contact in
  // depth lets go of (inside the object past the hold, or beyond the reach); "surface_or_wrist" keeps
  // its own choice.
  bool ray_contact_exclusive = true;
  // Penetration: λ Σ over the hands' posed Gaussian centres inside the object of the squared depth
  // below its surface (signed distance of the object's mesh, sampled on a grid), mean over the batch's
  // frames. Keeps eq. 8 from pulling correct hands into the object. 0 = off.
  double penetration_weight = 0.0;
  int penetration_grid = 64;  // cells of the signed-distance grid along the object's longest side
  // Depth order: where a frame's mask shows a hand over the object's surface, the hand mesh's visible
  // surface must lie depth_order_margin in front of the object's mesh; λ times the mean over those
  // pixels of the squared shortfall, mean over the batch's frames (ops/loss/depth_order_loss.hpp). A
  // hand behind the object is hidden, so the image terms cannot bring it back. 0 = off.
  double depth_order_weight = 0.0;
  double depth_order_margin = 0.0;  // m
  // Share of those pixels, most in front first, the mean runs over: below 1 the hand is judged as a
  // whole, so fingertips that a wrong pose curls behind the object do not push it off the object.
  double depth_order_keep = 1.0;
  // The reverse order: where the frame shows the object (its mask, no hand's) over pixels a hand mesh's
  // surface covers, that surface must lie depth_order_margin behind the object's, with this λ and the
  // same keep. A hand drawn in front of an object that hides it in the frame covers the object in the
  // joint render; this says which way it must go. 0 = off.
  double depth_order_behind_weight = 0.0;
  // How the render of every agent is compared with the frame inside the union of their masks, as
  // single.background and single.loss_normalization do for one agent (train/image_terms.hpp).
  std::string background = "black";
  std::string loss_normalization = "image";
  LpipsPatchConfig lpips;  // joint.lpips.*: windows inside the union of the masks
  LossWeights weights;
};

struct OutputConfig {
  bool renders = true;              // PNG of every frame, input camera and side view
  bool video = true;                // the same as two videos
  bool exr = true;                  // R, G, B, A, Z per frame
  bool meshes = true;               // posed hand meshes and object mesh per frame
  double side_view_degrees = 90.0;  // orbit of the side camera about the vertical axis
  double fps = 15.0;
  // Side-by-side diagnostic PNGs (frame | render | masks | |difference|) of this many evenly spaced
  // frames after each stage, under diagnostics/<stage>/; 0 = none.
  int diagnostic_frames = 4;
};

struct TrainConfig {
  std::string profile = "paper";  // the base the file started from
  uint64_t seed = 1;
  // Frames of the sequence used (io::SequenceLoadOptions).
  int first_frame = 0;
  int frame_count = -1;
  int frame_stride = 1;
  int downscale = 1;
  AgentsConfig agents;
  SingleStageConfig single;
  JointStageConfig joint;
  int tile_height = 16;
  bool deterministic = false;  // fixed-order gradient sums: bit-identical runs
  bool parallel = true;        // stage-1 jobs run concurrently (one queue and thread per agent)
  bool fission = false;        // split the device into sub-devices, one per job (when supported)
  int log_every = 10;          // iterations between progress lines and curve points
  int checkpoint_every = 500;  // iterations between checkpoints (and one at the end of each stage)
  OutputConfig output;
};

// The built-in profiles: "paper", "released", "fast", "fast_grasp". Throws std::invalid_argument listing them for
// another name.
TrainConfig profile_config(const std::string& name);
std::vector<std::string> profile_names();

// Every field, nested as the file stores it.
nlohmann::json to_json(const TrainConfig& config);
// Starts from j["profile"] (default "paper") and applies every other field. Throws std::runtime_error
// naming `source` and the dotted field for an unknown key, a wrong type or a value out of range.
TrainConfig config_from_json(const nlohmann::json& j, const std::string& source);
TrainConfig load_config(const std::filesystem::path& path);
// Range checks (positive sizes and counts, finite non-negative weights, known contact variant).
void validate(const TrainConfig& config, const std::string& source);

}  // namespace handsplat::train
