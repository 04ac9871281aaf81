// In-order command queue and kernel handle. Launches validate their sizes (global a multiple of
// local, as PoCL 3.1 requires; the work-group and the kernel's local memory within what the device
// allows for that kernel), skip empty ranges, and are timed by name when a Profiler is set.
#pragma once

#include <string>
#include <utility>

#include "handsplat/cl/error.hpp"
#include "handsplat/cl/opencl.hpp"

namespace handsplat::ocl {

class Profiler;

// Smallest multiple of `multiple` that is >= n.
constexpr size_t round_up(size_t n, size_t multiple) {
  return multiple == 0 ? n : (n + multiple - 1) / multiple * multiple;
}

// What the device allows one compiled kernel: CL_KERNEL_WORK_GROUP_SIZE, and its local memory
// (CL_KERNEL_LOCAL_MEM_SIZE: the __local arrays it declares) against CL_DEVICE_LOCAL_MEM_SIZE.
struct KernelLimits {
  size_t work_group_size = 0;
  cl_ulong local_mem_bytes = 0;
  cl_ulong device_local_mem_bytes = 0;
};

// One kernel object of a program. Not thread-safe (setArg mutates it): give each thread its own.
class Kernel {
 public:
  Kernel() = default;
  Kernel(const cl::Program& program, const std::string& name);

  template <class... Args>
  Kernel& args(Args&&... a) {
    guarded([&] {
      cl_uint i = 0;
      (kernel_.setArg(i++, std::forward<Args>(a)), ...);
    });
    return *this;
  }
  template <class T>
  Kernel& arg(cl_uint index, T&& value) {
    guarded([&] { kernel_.setArg(index, std::forward<T>(value)); });
    return *this;
  }
  const std::string& name() const { return name_; }
  cl::Kernel& get() { return kernel_; }

  // Queried from the driver on first use and kept.
  const KernelLimits& limits();
  // Throws ClError naming the kernel, what it needs and the limit when a work-group of `local`
  // work-items, or the kernel's local memory, exceeds what the device allows.
  void check_fits(size_t local);

 private:
  cl::Kernel kernel_;
  std::string name_;
  KernelLimits limits_;
  bool limits_known_ = false;
};

class Queue {
 public:
  Queue(const cl::Context& context, const cl::Device& device, Profiler* profiler);

  // Enqueues kernel over `global` work-items in groups of `local` (each dimension of global must be
  // a multiple of local). Any zero dimension makes the launch a no-op.
  void launch(Kernel& kernel, const cl::NDRange& global, const cl::NDRange& local);
  void finish();
  void flush();

  cl::CommandQueue& get() { return queue_; }
  Profiler* profiler() const { return profiler_; }
  void set_profiler(Profiler* p) { profiler_ = p; }

  // True on Oclgrind, whose uninitialized-value checker (21.10) does not see what
  // clEnqueueFillBuffer writes and reports every later read of it; DeviceBuffer::fill then writes
  // the value from the host instead, so the checker stays quiet only where memory really is written.
  bool fills_from_host() const { return fills_from_host_; }

 private:
  cl::CommandQueue queue_;
  Profiler* profiler_ = nullptr;
  bool fills_from_host_ = false;
};

}  // namespace handsplat::ocl
