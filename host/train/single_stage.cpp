// The stage-1 job: one agent, its own queue and losses, Adam per device tensor (centres on the
// log-linear schedule) and a dense host Adam over its per-frame track, as PyTorch would step a
// [T, P] parameter whose unsampled rows get zero gradient. Partners: include/handsplat/train/single_stage.hpp.
#include "handsplat/train/single_stage.hpp"

#include <fmt/format.h>

#include <array>
#include <cmath>
#include <memory>
#include <optional>

#include "handsplat/io/tensor_archive.hpp"
#include "handsplat/ops/loss/gaussian_reg.hpp"
#include "handsplat/ops/loss/lbs_loss.hpp"
#include "handsplat/ops/optim/adam.hpp"
#include "handsplat/train/checkpoint_key.hpp"
#include "handsplat/train/densify.hpp"
#include "handsplat/train/frame_optimizer.hpp"
#include "handsplat/train/image_terms.hpp"
#include "handsplat/train/occlusion_band.hpp"
#include "handsplat/train/op_options.hpp"
#include "handsplat/train/temporal_terms.hpp"

namespace handsplat::train {

namespace {

constexpr int kStageSingle = 1;

class SingleJob {
 public:
  SingleJob(ocl::Context& ctx, const AgentSpec& spec, const RunShared& shared)
      : ctx_(ctx),
        shared_(shared),
        cfg_(*shared.config),
        q_(ctx.make_queue(&profiler_)),
        model_(ctx, q_, spec),
        raster_(ctx, raster_options(cfg_)),
        images_(ctx, q_, single_comparison(cfg_), shared.lpips),
        lbs_(ctx),
        reg_(ctx),
        sum_(ctx),
        means_rate_(spec.is_hand() ? cfg_.single.hand_centres_rate : 1.0),
        schedule_(cfg_.single.lr_means_init, cfg_.single.lr_means_final, std::max(cfg_.single.iterations, 1)),
        frame_schedule_(cfg_.single.lr_frame,
                        cfg_.single.lr_frame_final > 0 ? cfg_.single.lr_frame_final : cfg_.single.lr_frame,
                        std::max(cfg_.single.iterations, 1)) {
    tensors_ = model_.tensors();
    for (const auto& t : tensors_) {
      const float lr = static_cast<float>(t.is_means           ? cfg_.single.lr_means_init * means_rate_
                                          : t.name == "planes" ? cfg_.single.lr_planes
                                          : t.name.rfind("deformation.", 0) == 0 ? cfg_.single.lr_deformation
                                                                                 : cfg_.single.lr_network);
      adams_.push_back(std::make_unique<ops::Adam>(ctx, std::vector<ops::ParamGroup>{{t.name, 0, t.param->size(), lr}},
                                                   t.param->size()));
    }
    set_explicit_rates(tensors_, adams_, cfg_.single);
    if (!spec.is_hand() && cfg_.single.densify.every > 0)
      densify_.emplace(cfg_.single.densify, cfg_.seed, densify_extent(spec), model_.size());
    track_adam_.m.assign(model_.track.values.size(), 0.0);
    track_adam_.v.assign(model_.track.values.size(), 0.0);
    if (const double lr = cfg_.single.lr_frame_shared; lr > 0) {
      shared_schedule_.emplace(lr, cfg_.single.lr_frame_shared_final > 0 ? cfg_.single.lr_frame_shared_final : lr,
                               std::max(cfg_.single.iterations, 1));
      shared_adam_.m.assign(static_cast<size_t>(model_.track.width), 0.0);
      shared_adam_.v.assign(static_cast<size_t>(model_.track.width), 0.0);
      // The prior holds a hand's articulation and shape, which the frames constrain least; Φ and Γ
      // move the whole hand, so every frame sees them.
      if (spec.is_hand() && cfg_.single.frame_shared_prior > 0)
        for (int c = 0; c < models::kNumPose + models::kNumShape; ++c)
          prior_columns_.push_back(c < models::kNumPose ? models::kThetaOffset + c
                                                        : models::kBetaOffset + c - models::kNumPose);
    }
    if (spec.is_hand() && model_.net.decodes_lbs()) {
      if (spec.lbs_targets.size() != model_.size() * models::kNumJoints)
        throw std::invalid_argument(fmt::format("{}: {} LBS target floats, expected n*16 = {}", spec.name(),
                                                spec.lbs_targets.size(), model_.size() * models::kNumJoints));
      lbs_targets_ = ocl::DeviceBuffer<float>(ctx, q_, std::span<const float>(spec.lbs_targets));
    }
    series_ = "single/" + spec.name();
    temporal_ = {cfg_.single.weights.smooth_joints, cfg_.single.weights.smooth_global_orient,
                 cfg_.single.weights.smooth_pose};
    if (spec.is_hand() && temporal_.joints > 0)
      for (int f = 0; f < spec.initial.frames; ++f) {
        const auto p = models::HandParams::from_vector(
            Eigen::Map<const Eigen::Matrix<double, models::kNumParams, 1>>(spec.initial.row(f)));
        initial_joints_.push_back(spec.hand->forward(p).joints21);
      }
    if (!lbs_targets_.empty()) lbs_every_ = cfg_.single.lbs_target_every;
  }

  StageResult run(const std::filesystem::path& checkpoint, bool resume) {
    int it = 0;
    if (resume && std::filesystem::exists(checkpoint)) {
      bool done = false;
      it = load(checkpoint, done);
      shared_.progress->message(fmt::format("[{}] resumed from {} at iteration {}{}", series_, checkpoint.string(), it,
                                            done ? " (stage already complete)" : ""));
      if (done) return {series_, cfg_.single.iterations};
    }
    return run_stage_loop(
        shared_, series_, it, cfg_.single.iterations, &profiler_, [&](int i) { return step(i); },
        [&](int next, bool done) { save(checkpoint, next, done); }, checkpoint);
  }

 private:
  ops::LossReport step(int it) {
    const auto& seq = *shared_.sequence;
    const auto& w = cfg_.single.weights;
    const int H = seq.intrinsics.height, W = seq.intrinsics.width;
    const size_t P = static_cast<size_t>(H) * W;
    const int t = sample_frame(cfg_.seed, kStageSingle, static_cast<int>(model_.spec().which), it, 0, seq.num_frames());
    const auto background = images_.background(cfg_.seed, kStageSingle, static_cast<int>(model_.spec().which), it, 0);
    std::optional<cv::Mat> exposed;
    if (shared_.occlusion && shared_.occlusion->enabled(model_.spec().which))
      exposed = shared_.occlusion->exposed(t, model_.spec().which, model_.track.row(t));
    shared_.targets->upload(ctx_, q_, t, model_.spec().which, targets_,
                            images_.comparison().released() ? background.data() : nullptr,
                            exposed ? &*exposed : nullptr);
    if (lbs_every_ > 0 && it % lbs_every_ == 0 && it > 0) refresh_lbs_targets();
    models::HandJacobians jac;
    const auto A = model_.transforms(t, model_.is_hand() ? &jac : nullptr);
    model_.net.forward(q_, A, gauss_);
    raster_.forward(q_, gauss_, seq.intrinsics.camera(), background, frame_);

    ops::LossReport report;
    report.iteration = it;
    v_color_.resize(ctx_, 3 * P);
    v_color_.fill(q_, 0.f);
    if (images_.has_silhouette()) {
      v_alpha_.resize(ctx_, P);
      v_alpha_.fill(q_, 0.f);
    }
    const auto windows =
        images_.lpips_windows(targets_, cfg_.seed, kStageSingle, static_cast<int>(model_.spec().which), it, 0, H, W);
    images_.report(images_.evaluate(q_, frame_, targets_, background, windows, H, W, v_color_, v_alpha_), 1.0, report);
    const ocl::DeviceBuffer<float>* v_alpha = images_.has_silhouette() ? &v_alpha_ : nullptr;
    raster_.backward(q_, gauss_, frame_, v_color_, v_alpha, nullptr, ggrads_);
    if (densify_) densify_->accumulate(q_, frame_, model_.size(), it);
    const size_t n = model_.size();
    report.add("color", reg_.color_loss(q_, gauss_.colors, n, 3, static_cast<float>(w.color), ggrads_.colors), w.color);
    report.add("scale", reg_.scale_loss(q_, gauss_.scales, n, static_cast<float>(w.scale), ggrads_.scales), w.scale);
    const ocl::DeviceBuffer<float>* v_lbs = nullptr;
    if (!lbs_targets_.empty()) {
      v_lbs_.resize(ctx_, n * models::kNumJoints);
      v_lbs_.fill(q_, 0.f);
      report.add(
          "lbs",
          lbs_.forward_backward(q_, model_.net.lbs_weights(), lbs_targets_, n, static_cast<float>(w.lbs), v_lbs_),
          w.lbs);
      v_lbs = &v_lbs_;
    }
    model_.net.backward(q_, ggrads_, model_.grads, v_lbs);

    // Every check before anything moves, so a bad value leaves the whole state as it was.
    report.check_finite();
    for (const auto& tensor : tensors_)
      if (!std::isfinite(sum_.sum_squares(q_, *tensor.grad, 0, tensor.grad->size())))
        throw std::runtime_error(
            fmt::format("{}: gradient of '{}' is not finite (or its squared norm overflows) at iteration {}", series_,
                        tensor.name, it));
    std::vector<double> g_track(model_.track.values.size(), 0.0);
    if (cfg_.single.learn_frame_params) {
      const auto g = model_.frame_gradient(t, model_.grads.transforms, model_.is_hand() ? &jac : nullptr);
      for (size_t i = 0; i < g.size(); ++i) g_track[static_cast<size_t>(t) * model_.track.width + i] = g[i];
      if (model_.is_hand() && temporal_.any() && seq.num_frames() >= 2) {
        const auto p = models::HandParams::from_vector(
            Eigen::Map<const Eigen::Matrix<double, models::kNumParams, 1>>(model_.track.row(t)));
        const auto out = model_.spec().hand->forward(p);
        const auto v = temporal_terms(model_.track.values, model_.track.frames, t, out.joints21, jac, initial_joints_,
                                      temporal_, g_track);
        if (temporal_.joints > 0) report.add("smooth_joints", v.joints, 1.0);
        if (temporal_.global_orient > 0) report.add("smooth_orient", v.global_orient, 1.0);
        if (temporal_.pose > 0) report.add("smooth_pose", v.pose, 1.0);
        report.check_finite();
      }
      for (size_t i = 0; i < g_track.size(); ++i)
        if (!std::isfinite(g_track[i]))
          throw std::runtime_error(fmt::format("{}: gradient of frame {}'s parameter {} is not finite at iteration {}",
                                               series_, i / model_.track.width, i % model_.track.width, it));
    }

    for (size_t i = 0; i < tensors_.size(); ++i) {
      if (tensors_[i].is_means) {
        if (means_rate_ == 0) continue;  // centres held on the mesh: no step, and no Adam state to move
        adams_[i]->set_lr(tensors_[i].name, static_cast<float>(schedule_(it) * means_rate_));
      }
      adams_[i]->step(q_, *tensors_[i].param, *tensors_[i].grad, it);
    }
    if (cfg_.single.learn_frame_params && it >= cfg_.single.frame_params_from) {
      const double lr = cfg_.single.lr_frame_final > 0 ? frame_schedule_(it) : cfg_.single.lr_frame;
      if (cfg_.single.frame_optimizer == "lazy")
        lazy_row_adam_step(model_.track.values, g_track, model_.track.width, track_adam_, row_steps_, lr);
      else
        dense_adam_step(model_.track.values, g_track, track_adam_, lr);
      if (shared_schedule_ && it >= cfg_.single.frame_shared_from) {
        std::vector<double> prior_grad(static_cast<size_t>(model_.track.width), 0.0);
        if (!prior_columns_.empty())
          report.add("shared_prior",
                     shared_offset_prior(model_.track.values, model_.spec().initial.values, model_.track.width,
                                         prior_columns_, cfg_.single.frame_shared_prior, prior_grad),
                     1.0);
        shared_offset_adam_step(model_.track.values, g_track, model_.track.width, shared_adam_, (*shared_schedule_)(it),
                                &prior_grad);
      }
    }
    if (densify_ && densify_->due(it)) {
      const auto plan = densify_->run(ctx_, q_, model_, tensors_, adams_, it);
      shared_.progress->message(
          fmt::format("[{}] densified after iteration {}: {} cloned, {} split, {} pruned, {} Gaussians", series_, it,
                      plan.cloned, plan.split, plan.pruned, plan.size()));
    }
    return report;
  }

  void save(const std::filesystem::path& path, int next_iteration, bool done) {
    io::TensorArchive a;
    model_.save(q_, a);
    const std::string p = model_.name() + "/";
    for (size_t i = 0; i < tensors_.size(); ++i) {
      a.put(p + "adam/" + tensors_[i].name + "/m", adams_[i]->first_moment().read(q_));
      a.put(p + "adam/" + tensors_[i].name + "/v", adams_[i]->second_moment().read(q_));
      a.put(p + "adam/" + tensors_[i].name + "/steps", std::vector<int64_t>{adams_[i]->steps()});
    }
    a.put(p + "track_adam/m", track_adam_.m);
    a.put(p + "track_adam/v", track_adam_.v);
    a.put(p + "track_adam/steps", std::vector<int64_t>{track_adam_.step});
    if (cfg_.single.frame_optimizer == "lazy") {
      std::vector<int64_t> rows(static_cast<size_t>(model_.track.frames), 0);
      std::copy(row_steps_.begin(), row_steps_.end(), rows.begin());
      a.put(p + "track_adam/row_steps", rows);
    }
    if (densify_) densify_->save(a, p);
    if (cfg_.single.lr_frame_shared > 0) {
      a.put(p + "shared_adam/m", shared_adam_.m);
      a.put(p + "shared_adam/v", shared_adam_.v);
      a.put(p + "shared_adam/steps", std::vector<int64_t>{shared_adam_.step});
    }
    a.set_meta({{"stage", "single"},
                {"agent", model_.name()},
                {"iteration", next_iteration},
                {"done", done},
                {"config", single_stage_key(cfg_)}});
    io::write_tensor_archive(path, a);
  }

  int load(const std::filesystem::path& path, bool& done) {
    const io::TensorArchive a = io::read_tensor_archive(path);
    check_resume_key(a, path, single_stage_key(cfg_), "single", model_.name());
    model_.load(q_, a);
    resize_adams(ctx_, tensors_, adams_);  // the checkpoint's Gaussian count may differ (densification)
    const std::string p = model_.name() + "/";
    if (densify_) densify_->load(a, p, model_.size());
    for (size_t i = 0; i < tensors_.size(); ++i) {
      const size_t n = tensors_[i].param->size();
      adams_[i]->restore(q_, a.floats(p + "adam/" + tensors_[i].name + "/m", n),
                         a.floats(p + "adam/" + tensors_[i].name + "/v", n),
                         static_cast<int>(a.ints(p + "adam/" + tensors_[i].name + "/steps", 1)[0]));
    }
    track_adam_.m = a.doubles(p + "track_adam/m", track_adam_.m.size());
    track_adam_.v = a.doubles(p + "track_adam/v", track_adam_.v.size());
    track_adam_.step = static_cast<int>(a.ints(p + "track_adam/steps", 1)[0]);
    if (cfg_.single.frame_optimizer == "lazy") {
      const auto rows = a.ints(p + "track_adam/row_steps", static_cast<size_t>(model_.track.frames));
      row_steps_.assign(rows.begin(), rows.end());
    }
    if (cfg_.single.lr_frame_shared > 0) {
      shared_adam_.m = a.doubles(p + "shared_adam/m", shared_adam_.m.size());
      shared_adam_.v = a.doubles(p + "shared_adam/v", shared_adam_.v.size());
      shared_adam_.step = static_cast<int>(a.ints(p + "shared_adam/steps", 1)[0]);
    }
    done = a.meta().value("done", false);
    return a.meta().value("iteration", 0);
  }

  ocl::Context& ctx_;
  const RunShared& shared_;
  const TrainConfig& cfg_;
  ocl::Profiler profiler_;
  ocl::Queue q_;
  AgentModel model_;
  ops::Rasterizer raster_;
  ImageTerms images_;
  ops::LbsLoss lbs_;
  ops::GaussianReg reg_;
  ops::DeviceSum sum_;
  double means_rate_;  // single.hand_centres_rate for a hand, 1 for the object
  ops::LogLinearSchedule schedule_, frame_schedule_;
  std::optional<ops::LogLinearSchedule> shared_schedule_;  // set when single.lr_frame_shared > 0
  std::optional<Densifier> densify_;                       // the object with single.densify.every > 0
  std::vector<NamedTensor> tensors_;
  std::vector<std::unique_ptr<ops::Adam>> adams_;
  HostAdamState track_adam_;
  HostAdamState shared_adam_;       // single.lr_frame_shared: the sequence-wide correction, [width]
  std::vector<int> prior_columns_;  // track columns under single.frame_shared_prior (θ and β of a hand)
  std::vector<int> row_steps_;      // single.frame_optimizer "lazy": steps taken by each frame's row
  // The released code's L_LBS targets at the current canonical centres (single.lbs_target_every).
  void refresh_lbs_targets() {
    const auto targets =
        ops::lbs_targets(model_.spec().hand->data(), model_.net.means.read(q_), ops::released_lbs_target_options());
    lbs_targets_.write(q_, targets);
  }

  ocl::DeviceBuffer<float> lbs_targets_, v_color_, v_lbs_, v_alpha_;
  TemporalWeights temporal_;
  std::vector<Joints21> initial_joints_;
  int lbs_every_ = 0;
  DeviceTargets targets_;
  ops::DeviceGaussians gauss_;
  ops::DeviceGaussianGrads ggrads_;
  ops::RasterFrame frame_;
  std::string series_;
};

}  // namespace

StageResult run_single_stage(ocl::Context& ctx, const AgentSpec& spec, const RunShared& shared,
                             const std::filesystem::path& checkpoint, bool resume) {
  SingleJob job(ctx, spec, shared);
  return job.run(checkpoint, resume);
}

}  // namespace handsplat::train
