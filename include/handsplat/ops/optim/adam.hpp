// Adam on the device over parameter groups that are ranges of one flat float buffer, each with its
// own learning rate; PyTorch's bias-corrected update, betas (0.9, 0.999), eps 1e-15. Before any
// parameter moves, every group's gradient (and optionally every loss term) is checked for NaN/Inf;
// a bad one stops the step with a message naming it and the iteration. Plus the centres'
// log-linear learning-rate schedule (1.6e-4 → 1.6e-6 over the stage).
// Partners: kernels/optim/adam.cl, host/ref/optim/adam.cpp (reference), tests/ops/test_optim_adam.cpp.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "handsplat/cl/buffer.hpp"
#include "handsplat/ops/loss/loss_report.hpp"

namespace handsplat::ops {

struct ParamGroup {
  std::string name;   // e.g. "means", "triplane", "mlp", "frame_params"
  size_t offset = 0;  // first float in the flat buffer
  size_t count = 0;   // floats in the group
  float lr = 1e-4f;
};

struct AdamOptions {
  float beta1 = 0.9f;
  float beta2 = 0.999f;
  float eps = 1e-15f;
};

// lr(step) = exp((1 − t) ln lr_init + t ln lr_final), t = clamp(step / max_steps, 0, 1): lr_init at
// step 0, lr_final from max_steps on (the exponential decay of 3DGS's position learning rate).
class LogLinearSchedule {
 public:
  LogLinearSchedule(double lr_init = 1.6e-4, double lr_final = 1.6e-6, int max_steps = 45000);
  double operator()(int step) const;
  int max_steps() const { return max_steps_; }

 private:
  double lr_init_, lr_final_;
  int max_steps_;
};

class Adam {
 public:
  // Groups must be non-empty ranges inside [0, total) that do not overlap (each is checked).
  Adam(ocl::Context& ctx, std::vector<ParamGroup> groups, size_t total, const AdamOptions& options = {});

  const std::vector<ParamGroup>& groups() const { return groups_; }
  void set_lr(std::string_view group, float lr);  // throws std::invalid_argument for an unknown name
  float lr(std::string_view group) const;
  int steps() const { return steps_; }  // successful steps so far (t of the bias correction)

  // One step over every group. First checks report (when given) and every group's gradient for
  // NaN/Inf; on a bad value throws std::runtime_error naming the term or group and `iteration`,
  // with parameters, moments and the step count untouched. params, grads: [total].
  void step(ocl::Queue& q, ocl::DeviceBuffer<float>& params, const ocl::DeviceBuffer<float>& grads, int iteration,
            const LossReport* report = nullptr);

  void reset(ocl::Queue& q);  // zero moments and step count
  // Puts back moments and step count saved from first_moment(), second_moment() and steps() (a
  // checkpoint); throws std::invalid_argument when a size differs from the total.
  void restore(ocl::Queue& q, const std::vector<float>& m, const std::vector<float>& v, int steps);
  const ocl::DeviceBuffer<float>& first_moment() const { return m_; }
  const ocl::DeviceBuffer<float>& second_moment() const { return v_; }

 private:
  const ParamGroup& group(std::string_view name) const;

  std::vector<ParamGroup> groups_;
  size_t total_;  // floats over all groups
  AdamOptions options_;
  int steps_ = 0;
  ocl::Kernel step_, check_;
  ocl::DeviceBuffer<float> m_, v_;   // [total_] first and second moments, one per parameter
  ocl::DeviceBuffer<cl_int> flags_;  // [groups] set by the check kernel when a group's gradient is not finite
};

}  // namespace handsplat::ops
