// Host side of the device Adam: validates the groups, runs the finite check over every group's
// gradient (one blocking read of the flags) before launching any update, and keeps the step count
// for the bias correction. Partners: kernels/optim/adam.cl, include/handsplat/ops/optim/adam.hpp.
#include "handsplat/ops/optim/adam.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace handsplat::ops {
namespace {
constexpr size_t kGroup = 64;
}

LogLinearSchedule::LogLinearSchedule(double lr_init, double lr_final, int max_steps)
    : lr_init_(lr_init), lr_final_(lr_final), max_steps_(max_steps) {
  if (!(lr_init > 0) || !(lr_final > 0) || !std::isfinite(lr_init) || !std::isfinite(lr_final))
    throw std::invalid_argument(
        fmt::format("LogLinearSchedule: learning rates {} and {}, expected finite values > 0", lr_init, lr_final));
  if (max_steps < 1)
    throw std::invalid_argument(fmt::format("LogLinearSchedule: max_steps is {}, expected >= 1", max_steps));
}

double LogLinearSchedule::operator()(int step) const {
  const double t = std::clamp(static_cast<double>(step) / max_steps_, 0.0, 1.0);
  if (t == 0.0) return lr_init_;
  if (t == 1.0) return lr_final_;
  return std::exp((1.0 - t) * std::log(lr_init_) + t * std::log(lr_final_));
}

Adam::Adam(ocl::Context& ctx, std::vector<ParamGroup> groups, size_t total, const AdamOptions& options)
    : groups_(std::move(groups)), total_(total), options_(options) {
  if (groups_.empty()) throw std::invalid_argument("Adam: no parameter groups");
  if (total > 0xffffffffu) throw std::invalid_argument(fmt::format("Adam: {} parameters exceed 2^32", total));
  std::vector<const ParamGroup*> sorted;
  for (const auto& g : groups_) {
    if (g.count == 0 || g.offset + g.count > total)
      throw std::invalid_argument(
          fmt::format("Adam: group '{}' covers [{}, {}), expected a non-empty range inside [0, {})", g.name, g.offset,
                      g.offset + g.count, total));
    if (!(g.lr >= 0) || !std::isfinite(g.lr))
      throw std::invalid_argument(
          fmt::format("Adam: group '{}' learning rate is {}, expected a finite value >= 0", g.name, g.lr));
    sorted.push_back(&g);
  }
  std::sort(sorted.begin(), sorted.end(), [](auto* a, auto* b) { return a->offset < b->offset; });
  for (size_t i = 1; i < sorted.size(); ++i)
    if (sorted[i]->offset < sorted[i - 1]->offset + sorted[i - 1]->count)
      throw std::invalid_argument(
          fmt::format("Adam: groups '{}' and '{}' overlap", sorted[i - 1]->name, sorted[i]->name));
  if (!(options.beta1 >= 0 && options.beta1 < 1) || !(options.beta2 >= 0 && options.beta2 < 1) || !(options.eps >= 0))
    throw std::invalid_argument(fmt::format("AdamOptions: betas ({}, {}) eps {}, expected betas in [0, 1) and eps >= 0",
                                            options.beta1, options.beta2, options.eps));
  const auto program = ctx.program("optim/adam.cl");
  step_ = ocl::Kernel(program, "adam_step");
  check_ = ocl::Kernel(program, "check_finite");
  m_.resize(ctx, total);
  v_.resize(ctx, total);
  flags_.resize(ctx, groups_.size());
  auto q = ctx.make_queue();
  reset(q);
  q.finish();
}

const ParamGroup& Adam::group(std::string_view name) const {
  for (const auto& g : groups_)
    if (g.name == name) return g;
  throw std::invalid_argument(fmt::format("Adam: no parameter group named '{}'", name));
}

void Adam::set_lr(std::string_view name, float lr) {
  if (!(lr >= 0) || !std::isfinite(lr))
    throw std::invalid_argument(
        fmt::format("Adam::set_lr: group '{}' learning rate {}, expected a finite value >= 0", name, lr));
  for (auto& g : groups_)
    if (g.name == name) {
      g.lr = lr;
      return;
    }
  group(name);  // throws, naming the unknown group
}

float Adam::lr(std::string_view name) const { return group(name).lr; }

void Adam::reset(ocl::Queue& q) {
  m_.fill(q, 0.f);
  v_.fill(q, 0.f);
  steps_ = 0;
}

void Adam::restore(ocl::Queue& q, const std::vector<float>& m, const std::vector<float>& v, int steps) {
  if (m.size() != total_ || v.size() != total_ || steps < 0)
    throw std::invalid_argument(
        fmt::format("Adam::restore: moments of {} and {} floats and step {}, expected {} floats and step >= 0",
                    m.size(), v.size(), steps, total_));
  m_.write(q, m);
  v_.write(q, v);
  steps_ = steps;
}

void Adam::step(ocl::Queue& q, ocl::DeviceBuffer<float>& params, const ocl::DeviceBuffer<float>& grads, int iteration,
                const LossReport* report) {
  if (params.size() != total_ || grads.size() != total_)
    throw std::invalid_argument(
        fmt::format("Adam::step: params has {} and grads {} floats, expected {}", params.size(), grads.size(), total_));
  if (report) {
    LossReport r = *report;
    r.iteration = iteration;
    r.check_finite();
  }
  flags_.fill(q, 0);
  for (size_t i = 0; i < groups_.size(); ++i) {
    const auto& g = groups_[i];
    check_.args(static_cast<cl_uint>(g.offset), static_cast<cl_uint>(g.count), grads.get(), flags_.get(),
                static_cast<cl_uint>(i));
    q.launch(check_, cl::NDRange(ocl::round_up((g.count + 15) / 16, kGroup)), cl::NDRange(kGroup));
  }
  const auto flags = flags_.read(q);
  for (size_t i = 0; i < groups_.size(); ++i)
    if (flags[i])
      throw std::runtime_error(
          fmt::format("Adam: parameter group '{}' has a non-finite gradient (NaN or Inf) at iteration "
                      "{}; step skipped, parameters unchanged",
                      groups_[i].name, iteration));
  const int t = steps_ + 1;
  const double bc1 = 1.0 - std::pow(static_cast<double>(options_.beta1), t);
  const double bc2 = 1.0 - std::pow(static_cast<double>(options_.beta2), t);
  for (const auto& g : groups_) {
    step_.args(static_cast<cl_uint>(g.offset), static_cast<cl_uint>(g.count), static_cast<float>(g.lr / bc1),
               static_cast<float>(1.0 / std::sqrt(bc2)), options_.beta1, options_.beta2, options_.eps, params.get(),
               grads.get(), m_.get(), v_.get());
    q.launch(step_, cl::NDRange(ocl::round_up((g.count + 15) / 16, kGroup)), cl::NDRange(kGroup));
  }
  steps_ = t;
}

}  // namespace handsplat::ops
