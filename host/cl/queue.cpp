// Queue and Kernel; see include/handsplat/cl/queue.hpp.
#include "handsplat/cl/queue.hpp"

#include <fmt/format.h>

#include "handsplat/cl/profiler.hpp"

namespace handsplat::ocl {

Kernel::Kernel(const cl::Program& program, const std::string& name) : name_(name) {
  guarded([&] { kernel_ = cl::Kernel(program, name.c_str()); });
}

Queue::Queue(const cl::Context& context, const cl::Device& device, Profiler* profiler) : profiler_(profiler) {
  guarded([&] { queue_ = cl::CommandQueue(context, device, CL_QUEUE_PROFILING_ENABLE); });
}

void Queue::launch(Kernel& kernel, const cl::NDRange& global, const cl::NDRange& local) {
  const size_t dims = global.dimensions();
  for (size_t d = 0; d < dims; ++d)
    if (global.get()[d] == 0) return;
  if (local.dimensions() != 0) {
    if (local.dimensions() != dims)
      throw ClError(fmt::format("launch({})", kernel.name()), CL_INVALID_WORK_DIMENSION,
                    "local range has a different number of dimensions than the global range");
    for (size_t d = 0; d < dims; ++d)
      if (local.get()[d] == 0 || global.get()[d] % local.get()[d] != 0)
        throw ClError(fmt::format("launch({})", kernel.name()), CL_INVALID_WORK_GROUP_SIZE,
                      fmt::format("global size {} in dimension {} is not a multiple of the work-group size {}",
                                  global.get()[d], d, local.get()[d]));
  }
  cl::Event event;
  try {
    queue_.enqueueNDRangeKernel(kernel.get(), cl::NullRange, global, local, nullptr, profiler_ ? &event : nullptr);
  } catch (const cl::Error& e) {
    throw ClError(fmt::format("clEnqueueNDRangeKernel({})", kernel.name()), e.err());
  }
  if (profiler_) profiler_->record(kernel.name(), event);
}

void Queue::finish() {
  guarded([&] { queue_.finish(); });
}
void Queue::flush() {
  guarded([&] { queue_.flush(); });
}

}  // namespace handsplat::ocl
