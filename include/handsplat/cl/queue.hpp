// In-order command queue and kernel handle. Launches validate their sizes (global a multiple of
// local, as PoCL 3.1 requires), skip empty ranges, and are timed by name when a Profiler is set.
#pragma once

#include <string>
#include <utility>

#include "handsplat/cl/error.hpp"
#include "handsplat/cl/opencl.hpp"

namespace handsplat::ocl {

class Profiler;

// Smallest multiple of `multiple` that is >= n.
constexpr size_t round_up(size_t n, size_t multiple) { return multiple == 0 ? n : (n + multiple - 1) / multiple * multiple; }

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

 private:
  cl::Kernel kernel_;
  std::string name_;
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

 private:
  cl::CommandQueue queue_;
  Profiler* profiler_ = nullptr;
};

}  // namespace handsplat::ocl
