// The joint stage. Γ enters a hand's posed centres as a pure shift (A_k = T(Γ) G_k [I, −J_k] and the
// skinning weights sum to 1), so dL/dΓ_t is the sum of the rasterizer's centre gradients over that
// hand's Gaussians: no decoder backward is needed unless Φ moves too. The penetration term (hands'
// centres inside the object's initial mesh, ops/loss/penetration_loss.hpp) adds its dL/dμ to the same
// sums, and so does the depth-order term (a hand's visible surface in front of the object where the
// masks show it over the object, ops/loss/depth_order_loss.hpp). The contact in depth
// (ops/loss/ray_contact_loss.hpp) is applied as its proximal step after Adam's, exactly along each
// hand's viewing ray. Partners: joint_stage.hpp.
#include "handsplat/train/joint_stage.hpp"

#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <map>
#include <optional>

#include "handsplat/io/tensor_archive.hpp"
#include "handsplat/ops/loss/contact_loss.hpp"
#include "handsplat/ops/loss/penetration_loss.hpp"
#include "handsplat/ops/loss/ray_contact_loss.hpp"
#include "handsplat/ops/loss/sdf_grid.hpp"
#include "handsplat/ops/loss/surface_contact_loss.hpp"
#include "handsplat/ops/optim/adam.hpp"
#include "handsplat/train/checkpoint_key.hpp"
#include "handsplat/train/depth_order.hpp"
#include "handsplat/train/frame_optimizer.hpp"
#include "handsplat/train/image_terms.hpp"
#include "handsplat/train/op_options.hpp"
#include "handsplat/train/scene.hpp"

namespace handsplat::train {

namespace {

constexpr int kStageJoint = 2;
constexpr int kPhi = models::kPhiOffset, kGamma = models::kGammaOffset;

// One optimised 3-vector per frame of one hand (Γ or Φ), with its dense Adam state.
struct FrameVectors {
  AgentModel* hand = nullptr;
  int column = 0;  // kGamma or kPhi
  std::string name;
  HostAdamState adam;
  HostAdamState shared_adam;  // the sequence-wide offset's (joint.lr_transl_shared)
  std::vector<double> grad;

  std::vector<double> values() const {
    std::vector<double> v;
    for (int t = 0; t < hand->track.frames; ++t)
      for (int c = 0; c < 3; ++c) v.push_back(hand->track.row(t)[column + c]);
    return v;
  }
  void set(const std::vector<double>& v) {
    for (int t = 0; t < hand->track.frames; ++t)
      for (int c = 0; c < 3; ++c) hand->track.row(t)[column + c] = v[static_cast<size_t>(t) * 3 + c];
  }
};

Eigen::Vector3d track_vec(const AgentModel& a, int t, int column) {
  const double* r = a.track.row(t);
  return {r[column], r[column + 1], r[column + 2]};
}

class JointJob {
 public:
  JointJob(ocl::Context& ctx, ocl::Queue& q, const std::vector<AgentModel*>& agents, const RunShared& shared)
      : ctx_(ctx),
        q_(q),
        agents_(agents),
        shared_(shared),
        cfg_(*shared.config),
        scene_(ctx, raster_options(*shared.config)),
        images_(ctx, q, joint_comparison(*shared.config), shared.lpips),
        transl_schedule_(cfg_.joint.lr_transl,
                         cfg_.joint.lr_transl_final > 0 ? cfg_.joint.lr_transl_final : cfg_.joint.lr_transl,
                         std::max(cfg_.joint.iterations, 1)) {
    for (size_t i = 0; i < agents.size(); ++i) {
      if (agents[i]->is_hand()) {
        hands_.push_back(i);
        vectors_.push_back({agents[i], kGamma, agents[i]->name() + "/transl", {}, {}, {}});
        if (cfg_.joint.learn_global_orient)
          vectors_.push_back({agents[i], kPhi, agents[i]->name() + "/global_orient", {}, {}, {}});
      } else {
        object_ = static_cast<int>(i);
      }
    }
    const size_t T3 = static_cast<size_t>(shared.sequence->num_frames()) * 3;
    for (auto& v : vectors_) {
      v.adam.m.assign(T3, 0.0);
      v.adam.v.assign(T3, 0.0);
      v.shared_adam.m.assign(3, 0.0);
      v.shared_adam.v.assign(3, 0.0);
    }
    if (object_ >= 0) object_canonical_ = agents[object_]->canonical_gaussians(q).means;
    if (object_ >= 0 && (cfg_.joint.penetration_weight > 0 || surface_contact() || ray_contact()) && !hands_.empty())
      build_sdf();
    const auto& obj = shared.sequence->initial.object;
    depth_order_ = object_ >= 0 && !hands_.empty() &&
                   (cfg_.joint.depth_order_weight > 0 || cfg_.joint.depth_order_behind_weight > 0) && obj &&
                   obj->mesh.num_faces() > 0;
  }

  StageResult run(const std::filesystem::path& checkpoint, bool resume) {
    int it = 0;
    std::optional<io::TensorArchive> saved;
    if (resume && std::filesystem::exists(checkpoint)) saved = io::read_tensor_archive(checkpoint);
    const bool done = saved && saved->meta().value("done", false);
    // The cache holds the poses at stage 1's Γ in every run, resumed or not, so the shifted centres
    // (and the result) are the same bits; it is built before the checkpoint's Γ is loaded.
    if (!done && cfg_.joint.iterations > 0) build_pose_cache();
    if (saved) {
      it = load(*saved, checkpoint);
      shared_.progress->message(fmt::format("[joint] resumed from {} at iteration {}{}", checkpoint.string(), it,
                                            done ? " (stage already complete)" : ""));
      if (done) return {"joint", cfg_.joint.iterations};
    }
    return run_stage_loop(
        shared_, "joint", it, cfg_.joint.iterations, q_.profiler(), [&](int i) { return step(i); },
        [&](int next, bool done_now) { save(checkpoint, next, done_now); }, checkpoint);
  }

 private:
  ops::LossReport step(int it) {
    const auto& seq = *shared_.sequence;
    const int H = seq.intrinsics.height, W = seq.intrinsics.width, T = seq.num_frames();
    for (auto& v : vectors_) v.grad.assign(static_cast<size_t>(T) * 3, 0.0);
    ray_moves_.clear();
    ImageTermValues image_sum;
    double penetration = 0, surface = 0, ray = 0, depth_order = 0;
    const int B = cfg_.joint.batch_frames < 0 ? T : cfg_.joint.batch_frames;
    std::vector<int> batch;
    // [slot][agent]: the hand's nearest centre is at least contact_reach off the object's surface in
    // that slot's frame ("surface_or_wrist" pulls those wrists instead).
    std::vector<std::vector<bool>> beyond_reach;
    for (int slot = 0; slot < B; ++slot) {
      // Every frame once in order (full batch), or B sampled frames.
      const int t = cfg_.joint.batch_frames < 0 ? slot : sample_frame(cfg_.seed, kStageJoint, 0, it, slot, T);
      batch.push_back(t);
      const auto background = images_.background(cfg_.seed, kStageJoint, 0, it, slot);
      shared_.targets->upload(ctx_, q_, t, std::nullopt, targets_,
                              images_.comparison().released() ? background.data() : nullptr);
      std::vector<models::HandJacobians> jacs;
      const float* posed_means = nullptr;  // [N, 3] this frame's posed centres, for the penetration term
      if (!cache_.empty()) {
        set_cached_pose(t);
        posed_means = posed_.means.data();
        scene_.render(q_, seq.intrinsics.camera(), frame_, background);
      } else {
        scene_.forward(q_, agents_, t, seq.intrinsics.camera(), frame_,
                       cfg_.joint.learn_global_orient ? &jacs : nullptr, background);
        if (sdf_) {
          posed_download_ = scene_.combined().means.read(q_);
          posed_means = posed_download_.data();
        }
      }
      // dL_penetration/dμ of each hand's rows (empty when the term is off).
      std::vector<std::vector<double>> v_pen(agents_.size());
      if (sdf_) penetration += sdf_terms_frame(t, posed_means, v_pen, surface, ray, beyond_reach);
      // dL_depth_order/dΓ of each hand (zero when the term is off).
      std::vector<Eigen::Vector3d> v_order(agents_.size(), Eigen::Vector3d::Zero());
      if (depth_order_) depth_order += depth_order_frame(t, v_order);
      for (auto& v : vectors_)
        if (v.column == kGamma)
          for (int c = 0; c < 3; ++c) v.grad[static_cast<size_t>(t) * 3 + c] += v_order[index_of(v.hand)][c];
      v_color_.resize(ctx_, static_cast<size_t>(3) * H * W);
      v_color_.fill(q_, 0.f);
      if (images_.has_silhouette()) {
        v_alpha_.resize(ctx_, static_cast<size_t>(H) * W);
        v_alpha_.fill(q_, 0.f);
      }
      const auto windows = images_.lpips_windows(targets_, cfg_.seed, kStageJoint, 0, it, slot, H, W);
      image_sum += images_.evaluate(q_, frame_, targets_, background, windows, H, W, v_color_, v_alpha_);
      scene_.backward(q_, frame_, v_color_, images_.has_silhouette() ? &v_alpha_ : nullptr);
      if (cfg_.joint.learn_global_orient) {
        for (size_t h : hands_) {
          scene_.split_grads(q_, h, part_grads_);
          if (!v_pen[h].empty()) {
            // Through the decoders with the image gradients: Φ moves the centres too.
            std::vector<float> gm = part_grads_.means.read(q_);
            for (size_t r = 0; r < gm.size(); ++r) gm[r] += static_cast<float>(v_pen[h][r]);
            part_grads_.means.write(q_, std::span<const float>(gm));
          }
          agents_[h]->net.backward(q_, part_grads_, agents_[h]->grads);
          const auto g = agents_[h]->frame_gradient(t, agents_[h]->grads.transforms, &jacs[h]);
          for (auto& v : vectors_)
            if (v.hand == agents_[h])
              for (int c = 0; c < 3; ++c) v.grad[static_cast<size_t>(t) * 3 + c] += g[v.column + c];
        }
      } else {
        // Γ shifts every posed centre of its hand: the gradient is the sum of the centre gradients.
        const std::vector<float> gm = scene_.grads().means.read(q_);
        for (auto& v : vectors_) {
          const size_t i = index_of(v.hand);
          Eigen::Vector3d s = Eigen::Vector3d::Zero();
          for (size_t g = scene_.offsets()[i]; g < scene_.offsets()[i + 1]; ++g)
            for (int c = 0; c < 3; ++c) s[c] += gm[g * 3 + c];
          for (size_t r = 0; r < v_pen[i].size(); ++r) s[static_cast<int>(r % 3)] += v_pen[i][r];
          for (int c = 0; c < 3; ++c) v.grad[static_cast<size_t>(t) * 3 + c] += s[c];
        }
      }
    }
    ops::LossReport report;
    report.iteration = it;
    images_.report(image_sum, 1.0 / B, report);
    if (object_ >= 0 && cfg_.joint.contact_weight > 0)
      report.add("contact", surface + (wrist_contact() ? contact(batch, beyond_reach) : 0.0), 1.0);
    // Unweighted: the mean over the batch's frames of Σ relu(−d)² (m²), weight λ; each frame's gradient
    // goes into its own Γ, as the image terms' do.
    if (sdf_ && cfg_.joint.penetration_weight > 0)
      report.add("penetration", penetration / B, cfg_.joint.penetration_weight);
    // Weighted (λ included), mean over the batch's frames.
    if (depth_order_) report.add("depth_order", depth_order / B, 1.0);
    if (sdf_ && ray_contact()) report.add("ray_contact", ray / B, 1.0);
    report.check_finite();
    for (auto& v : vectors_)
      for (size_t i = 0; i < v.grad.size(); ++i)
        if (!std::isfinite(v.grad[i]))
          throw std::runtime_error(
              fmt::format("joint: gradient of {} (frame {}) is not finite at iteration {}", v.name, i / 3, it));
    for (auto& v : vectors_) {
      std::vector<double> values = v.values();
      const double lr = v.column != kGamma ? cfg_.joint.lr_global_orient : transl_rate(it);
      dense_adam_step(values, v.grad, v.adam, lr);
      if (v.column == kGamma && cfg_.joint.lr_transl_shared > 0) {
        // One offset of every frame's Γ, stepped on the sum of the batch's gradients: a regressor's error
        // is mostly a bias, and the frames that show where the hand belongs then move the frames that
        // show little (on the rate's schedule, scaled).
        std::vector<double> offset(3, 0.0), g(3, 0.0);
        for (size_t i = 0; i < v.grad.size(); ++i) g[i % 3] += v.grad[i];
        dense_adam_step(offset, g, v.shared_adam, cfg_.joint.lr_transl_shared * lr / cfg_.joint.lr_transl);
        for (size_t i = 0; i < values.size(); ++i) values[i] += offset[i % 3];
      }
      v.set(values);
    }
    // The contact in depth as its proximal step, after Adam's step on the other terms: the minimiser of
    // λ‖Γ − Γ*‖² + ‖Γ − Γ_now‖² / (2τ), a fraction 2λτ / (1 + 2λτ) of the way to the target, exactly
    // along its ray. As a gradient through Adam, which scales each coordinate on its own, a pull along
    // a ray moved hands as far sideways as in depth.
    const double tau = transl_rate(it);
    const double fraction = 2 * cfg_.joint.ray_contact_weight * tau / (1 + 2 * cfg_.joint.ray_contact_weight * tau);
    for (const auto& [t, h, shift] : ray_moves_)
      for (int c = 0; c < 3; ++c) agents_[h]->track.row(t)[kGamma + c] += fraction * shift[c];
    return report;
  }

  // With only Γ moving, a frame's posed Gaussians change by a shift of each hand's rows: pose every frame
  // once (the decoders are frozen) and shift the cached centres, instead of re-running the decoders for
  // every render. Skipped when Φ moves too, or when the cache would pass kMaxCacheBytes.
  static constexpr size_t kMaxCacheBytes = size_t(1) << 30;
  // The contact in depth samples f every 4 mm before bisecting (bench_loss BM_RayContactOneHand).
  static constexpr double kRayContactStep = 0.004;
  void build_pose_cache() {
    if (cfg_.joint.learn_global_orient) return;
    size_t n = 0;
    for (auto* a : agents_) n += a->size();
    const size_t T = static_cast<size_t>(shared_.sequence->num_frames());
    if (T * n * 14 * sizeof(float) > kMaxCacheBytes) return;
    for (size_t t = 0; t < T; ++t) {
      scene_.pose(q_, agents_, static_cast<int>(t));
      cache_.push_back(scene_.combined().download(q_));
      std::vector<Eigen::Vector3d> ref;
      for (auto* a : agents_)
        ref.push_back(a->is_hand() ? track_vec(*a, static_cast<int>(t), kGamma) : Eigen::Vector3d::Zero());
      cache_gamma_.push_back(ref);
    }
  }
  void set_cached_pose(int t) {
    posed_ = cache_[t];
    raster::Gaussians& g = posed_;
    const auto& off = scene_.offsets();
    for (size_t i = 0; i < agents_.size(); ++i) {
      if (!agents_[i]->is_hand()) continue;
      const Eigen::Vector3d d = track_vec(*agents_[i], t, kGamma) - cache_gamma_[t][i];
      for (size_t r = off[i]; r < off[i + 1]; ++r)
        for (int c = 0; c < 3; ++c) g.means[r * 3 + c] += static_cast<float>(d[c]);
    }
    scene_.set_combined(q_, g);
  }

  // The signed distance of the object's initial mesh (the one its Gaussians started on, in the object
  // frame before scale), built once per job.
  void build_sdf() {
    const auto& obj = shared_.sequence->initial.object;
    if (!obj || obj->mesh.num_faces() == 0) return;
    const auto t0 = std::chrono::steady_clock::now();
    sdf_.emplace(obj->mesh.vertices, obj->mesh.faces, ops::SdfGridOptions{cfg_.joint.penetration_grid, 2});
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    shared_.progress->message(fmt::format(
        "[joint] penetration: signed distance of the object's initial mesh ({} faces) on {}x{}x{} nodes, {:.2f} mm "
        "apart, built in {:.0f} ms",
        obj->mesh.num_faces(), sdf_->nodes()[0], sdf_->nodes()[1], sdf_->nodes()[2], sdf_->spacing() * 1e3, ms));
  }

  // The hand model posed by hand's current parameters in frame t.
  static models::HandOutput posed_hand(const AgentModel& hand, int t) {
    return hand.spec().hand->forward(models::HandParams::from_vector(
        Eigen::Map<const Eigen::Matrix<double, models::kNumParams, 1>>(hand.track.row(t))));
  }
  // Γ's rate at iteration it: constant, or on its log-linear schedule.
  double transl_rate(int it) const {
    return cfg_.joint.lr_transl_final > 0 ? transl_schedule_(it) : cfg_.joint.lr_transl;
  }

  bool surface_contact() const { return cfg_.joint.contact == "surface" || cfg_.joint.contact == "surface_or_wrist"; }
  bool ray_contact() const { return cfg_.joint.ray_contact_weight > 0; }
  // The contact in depth chooses the hand-frames the wrist pull reaches ("surface_or_wrist" keeps its own
  // choice).
  bool ray_exclusive() const {
    return ray_contact() && cfg_.joint.ray_contact_exclusive && cfg_.joint.contact != "surface_or_wrist";
  }
  // The eq. 8 / wrist-to-box-centre term runs ("surface_or_wrist": only for hands beyond the reach).
  bool wrist_contact() const { return cfg_.joint.contact != "surface"; }

  // The depth of the object's initial mesh (the one its Gaussians started on) as it is posed in frame t.
  // The object does not move in this stage, so the maps are kept while they fit kMaxDepthCacheBytes,
  // and redrawn (milliseconds) past it.
  static constexpr size_t kMaxDepthCacheBytes = size_t(256) << 20;
  const std::vector<float>& object_depth(int t) {
    auto it = object_depth_.find(t);
    if (it != object_depth_.end()) return it->second;
    const auto& seq = *shared_.sequence;
    auto depth = posed_mesh_depth(seq.intrinsics.camera(), seq.initial.object->mesh, agents_[object_]->transforms(t));
    if ((object_depth_.size() + 1) * depth.size() * sizeof(float) > kMaxDepthCacheBytes) object_depth_.clear();
    return object_depth_.emplace(t, std::move(depth)).first->second;
  }

  // The weighted depth-order term of every hand in frame t at the hands' current parameters; adds its
  // dL/dΓ to `gamma` (one 3-vector per agent).
  double depth_order_frame(int t, std::vector<Eigen::Vector3d>& gamma) {
    const auto& seq = *shared_.sequence;
    const auto& depth = object_depth(t);
    const auto& masks = seq.frames[t].masks;
    // Where the frame shows the object and neither hand: a hand surface there is behind the object.
    cv::Mat occluded;
    if (cfg_.joint.depth_order_behind_weight > 0) {
      const cv::Mat& object_mask = masks[static_cast<size_t>(agents_[object_]->spec().which)];
      if (!object_mask.empty()) {
        occluded = object_mask.clone();
        for (size_t h : hands_) {
          const cv::Mat& m = masks[static_cast<size_t>(agents_[h]->spec().which)];
          if (!m.empty()) occluded.setTo(0, m);
        }
      }
    }
    const ops::DepthOrderOptions front{cfg_.joint.depth_order_weight, cfg_.joint.depth_order_margin, 1,
                                       cfg_.joint.depth_order_keep};
    const ops::DepthOrderOptions back{cfg_.joint.depth_order_behind_weight, cfg_.joint.depth_order_margin, 1,
                                      cfg_.joint.depth_order_keep, true};
    double sum = 0;
    for (size_t h : hands_) {
      const cv::Mat& mask = masks[static_cast<size_t>(agents_[h]->spec().which)];
      if (mask.empty()) continue;
      const AgentModel& hand = *agents_[h];
      const auto r = hand_depth_order(seq.intrinsics.camera(), posed_hand(hand, t).vertices,
                                      hand.spec().hand->data().faces, mask, depth, front, occluded, back);
      sum += r.loss.value + r.behind.value;
      gamma[h] += r.v_transl;
    }
    return sum;
  }

  // The terms on the object's signed distance in frame t: returns the λ-free Σ relu(−d)² of every hand's
  // posed centres; adds the weighted surface contact (joint.contact "surface", "surface_or_wrist") to
  // `surface`; v_pen[i] receives the d/dμ of both, weights included, for hand i's rows. Adds the
  // weighted contact in depth (joint.ray_contact_weight) to `ray` and its target to ray_moves_.
  // Appends to `beyond_reach` whether each agent is a hand whose nearest centre is at least the reach off.
  double sdf_terms_frame(int t, const float* means, std::vector<std::vector<double>>& v_pen, double& surface,
                         double& ray, std::vector<std::vector<bool>>& beyond_reach) {
    const AgentModel& obj = *agents_[object_];
    const auto A = obj.transforms(t);  // [s R | Γ_o], row-major 3x4
    ops::PenetrationInput in;
    in.scale = obj.spec().object_scale;
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) in.rotation(r, c) = A[4 * r + c] / in.scale;
      in.translation[r] = A[4 * r + 3];
    }
    const auto& off = scene_.offsets();
    double sum = 0;
    auto& far = beyond_reach.emplace_back(agents_.size(), false);
    for (size_t h : hands_) {
      in.points.assign(means + off[h] * 3, means + off[h + 1] * 3);
      v_pen[h].assign(in.points.size(), 0.0);
      if (cfg_.joint.penetration_weight > 0) {
        auto r = ops::penetration_loss(*sdf_, in, {cfg_.joint.penetration_weight});
        sum += r.value / cfg_.joint.penetration_weight;
        v_pen[h] = std::move(r.points);
      }
      if (surface_contact() && cfg_.joint.contact_weight > 0) {
        const auto r = ops::surface_contact_loss(*sdf_, in, {cfg_.joint.contact_weight, cfg_.joint.contact_reach});
        surface += r.value;
        far[h] = !(r.nearest < cfg_.joint.contact_reach);
        for (size_t k = 0; k < r.points.size(); ++k) v_pen[h][k] += r.points[k];
      }
      if (ray_contact()) {
        // The hand model's posed mesh, not the Gaussians: stage 1's free centres let some of a misplaced
        // hand's splats wander over the object's pixels, at any depth, and one of them would decide.
        const auto vertices = posed_hand(*agents_[h], t).vertices;
        ops::PenetrationInput sub = in;
        sub.points.resize(static_cast<size_t>(vertices.rows()) * 3);
        for (Eigen::Index i = 0; i < vertices.rows(); ++i)
          for (int c = 0; c < 3; ++c) sub.points[static_cast<size_t>(i) * 3 + c] = static_cast<float>(vertices(i, c));
        ops::RayContactOptions ro{cfg_.joint.ray_contact_weight, cfg_.joint.ray_contact_reach,
                                  cfg_.joint.ray_contact_span, kRayContactStep};
        ro.hold = cfg_.joint.ray_contact_hold;
        // Along the hand's viewing ray (through its vertices' mean), where its place in the image holds.
        const Eigen::Vector3d mean = vertices.colwise().mean().transpose();
        const Eigen::Vector3d u = (mean - shared_.sequence->intrinsics.camera().centre()).normalized();
        const auto r = ops::ray_contact_loss(*sdf_, sub, u, ro);
        ray += r.value;
        if (r.active) ray_moves_.push_back({t, h, r.shift * r.ray});
        if (ray_exclusive()) far[h] = !r.active;
      }
    }
    return sum;
  }

  // L_contact over the frames of the batch (weighted value, λ8 included); its gradient goes into their Γ.
  // Eq. 8 sums over every frame; taking the same frames as the image terms keeps each frame's balance
  // between the two whatever the batch size (with every contact gradient but few image gradients per
  // step, the contact term wins and drags the hands into the object). With "surface_or_wrist" a hand's
  // summand in a slot counts only where beyond_reach[slot] marks it (the surface term has the others).
  double contact(const std::vector<int>& frames, const std::vector<std::vector<bool>>& beyond_reach) {
    const int T = static_cast<int>(frames.size());
    const AgentModel& obj = *agents_[object_];
    ops::ContactInput in;
    ops::ContactOptions opt;
    opt.weight = cfg_.joint.contact_weight;
    AgentModel* side[2] = {find(io::Agent::kLeft), find(io::Agent::kRight)};
    const bool box = cfg_.joint.contact != "translation";
    // Without the object's mesh there is no surface term, so every wrist is pulled.
    const bool only_beyond = (cfg_.joint.contact == "surface_or_wrist" || ray_exclusive()) && !beyond_reach.empty();
    opt.variant = box ? ops::ContactVariant::kWristToBoxCentre : ops::ContactVariant::kTranslation;
    for (size_t slot = 0; slot < frames.size(); ++slot) {
      const int t = frames[slot];
      if (only_beyond)
        for (int s = 0; s < 2; ++s)
          (s == 0 ? in.left_scale : in.right_scale)
              .push_back(side[s] && beyond_reach.at(slot)[index_of(side[s])] ? 1.0 : 0.0);
      const Eigen::Vector3d ot = track_vec(obj, t, 3);
      if (!box) {
        in.object_transl.push_back(ot);
        // An absent hand sits on the object: zero distance, zero gradient.
        in.left_transl.push_back(side[0] ? track_vec(*side[0], t, kGamma) : ot);
        in.right_transl.push_back(side[1] ? track_vec(*side[1], t, kGamma) : ot);
        continue;
      }
      const auto A = obj.transforms(t);
      std::vector<float> pts(object_canonical_.size());
      Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e30), hi = -lo;
      for (size_t g = 0; g * 3 < pts.size(); ++g) {
        for (int r = 0; r < 3; ++r) {
          double x = A[4 * r + 3];
          for (int c = 0; c < 3; ++c) x += A[4 * r + c] * object_canonical_[g * 3 + c];
          pts[g * 3 + r] = static_cast<float>(x);
          lo[r] = std::min(lo[r], static_cast<double>(pts[g * 3 + r]));
          hi[r] = std::max(hi[r], static_cast<double>(pts[g * 3 + r]));
        }
      }
      const Eigen::Vector3d centre = 0.5 * (lo + hi);
      in.object_points.push_back(std::move(pts));
      for (int s = 0; s < 2; ++s) {
        Eigen::Vector3d wrist = centre;
        if (side[s]) wrist = posed_hand(*side[s], t).joints21.row(0).transpose();
        (s == 0 ? in.left_wrist : in.right_wrist).push_back(wrist);
      }
    }
    const auto r = ops::contact_loss(in, opt);
    for (auto& v : vectors_) {
      if (v.column != kGamma) continue;  // the wrist does not move with Φ (it rotates about J_0)
      const bool left = v.hand == side[0];
      const auto& g = box ? (left ? r.left_wrist : r.right_wrist) : (left ? r.left_transl : r.right_transl);
      for (int i = 0; i < T; ++i)
        for (int c = 0; c < 3; ++c) v.grad[static_cast<size_t>(frames[i]) * 3 + c] += g[i][c];
    }
    return r.value;
  }

  AgentModel* find(io::Agent which) const {
    for (auto* a : agents_)
      if (a->spec().which == which) return a;
    return nullptr;
  }
  size_t index_of(const AgentModel* a) const {
    for (size_t i = 0; i < agents_.size(); ++i)
      if (agents_[i] == a) return i;
    throw std::logic_error("joint stage: unknown agent");
  }

  void save(const std::filesystem::path& path, int next_iteration, bool done) {
    io::TensorArchive a;
    for (auto* agent : agents_) a.put(agent->name() + "/track", agent->track.values);
    for (auto& v : vectors_) {
      a.put("adam/" + v.name + "/m", v.adam.m);
      a.put("adam/" + v.name + "/v", v.adam.v);
      a.put("adam/" + v.name + "/steps", std::vector<int64_t>{v.adam.step});
      a.put("adam/" + v.name + "/shared/m", v.shared_adam.m);
      a.put("adam/" + v.name + "/shared/v", v.shared_adam.v);
      a.put("adam/" + v.name + "/shared/steps", std::vector<int64_t>{v.shared_adam.step});
    }
    a.set_meta({{"stage", "joint"},
                {"agent", "all"},
                {"iteration", next_iteration},
                {"done", done},
                {"config", resume_key(cfg_)}});
    io::write_tensor_archive(path, a);
  }

  int load(const io::TensorArchive& a, const std::filesystem::path& path) {
    check_resume_key(a, path, resume_key(cfg_), "joint", "all");
    for (auto* agent : agents_) agent->track.values = a.doubles(agent->name() + "/track", agent->track.values.size());
    for (auto& v : vectors_) {
      v.adam.m = a.doubles("adam/" + v.name + "/m", v.adam.m.size());
      v.adam.v = a.doubles("adam/" + v.name + "/v", v.adam.v.size());
      v.adam.step = static_cast<int>(a.ints("adam/" + v.name + "/steps", 1)[0]);
      v.shared_adam.m = a.doubles("adam/" + v.name + "/shared/m", v.shared_adam.m.size());
      v.shared_adam.v = a.doubles("adam/" + v.name + "/shared/v", v.shared_adam.v.size());
      v.shared_adam.step = static_cast<int>(a.ints("adam/" + v.name + "/shared/steps", 1)[0]);
    }
    return a.meta().value("iteration", 0);
  }

  ocl::Context& ctx_;
  ocl::Queue& q_;
  std::vector<AgentModel*> agents_;
  const RunShared& shared_;
  const TrainConfig& cfg_;
  SceneRenderer scene_;
  ImageTerms images_;
  ops::LogLinearSchedule transl_schedule_;
  std::vector<size_t> hands_;
  int object_ = -1;
  std::vector<float> object_canonical_;
  std::vector<FrameVectors> vectors_;
  std::vector<raster::Gaussians> cache_;
  raster::Gaussians posed_;            // the cached pose of the frame being rendered, shifted
  std::vector<float> posed_download_;  // the posed centres read back when there is no cache
  struct RayMove {
    int frame;
    size_t agent;
    Eigen::Vector3d shift;  // t* u: to the contact target
  };
  std::vector<RayMove> ray_moves_;                  // this step's targets of the contact in depth
  std::optional<ops::SdfGrid> sdf_;                 // the object's signed distance, when the penetration term is on
  bool depth_order_ = false;                        // the depth-order term is on and there is an object mesh
  std::map<int, std::vector<float>> object_depth_;  // frame -> [H, W] object mesh depth, +inf where none
  std::vector<std::vector<Eigen::Vector3d>> cache_gamma_;
  DeviceTargets targets_;
  ops::RasterFrame frame_;
  ops::DeviceGaussianGrads part_grads_;
  ocl::DeviceBuffer<float> v_color_, v_alpha_;
};

}  // namespace

StageResult run_joint_stage(ocl::Context& ctx, ocl::Queue& q, const std::vector<AgentModel*>& agents,
                            const RunShared& shared, const std::filesystem::path& checkpoint, bool resume) {
  JointJob job(ctx, q, agents, shared);
  return job.run(checkpoint, resume);
}

}  // namespace handsplat::train
