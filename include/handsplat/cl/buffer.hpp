// A typed device buffer that knows its element count. OpenCL forbids zero-byte buffers, so an empty
// DeviceBuffer still owns one element but reports size() == 0; kernels must honour the count.
#pragma once

#include <fmt/format.h>

#include <span>
#include <stdexcept>
#include <vector>

#include "handsplat/cl/context.hpp"
#include "handsplat/cl/error.hpp"
#include "handsplat/cl/queue.hpp"

namespace handsplat::ocl {

template <class T>
class DeviceBuffer {
 public:
  DeviceBuffer() = default;
  DeviceBuffer(const Context& ctx, size_t count, cl_mem_flags flags = CL_MEM_READ_WRITE) { allocate(ctx, count, flags); }
  DeviceBuffer(const Context& ctx, Queue& q, std::span<const T> host, cl_mem_flags flags = CL_MEM_READ_WRITE) {
    allocate(ctx, host.size(), flags);
    write(q, host);
  }

  // Reallocates only when count exceeds the capacity; contents are undefined afterwards.
  void resize(const Context& ctx, size_t count, cl_mem_flags flags = CL_MEM_READ_WRITE) {
    if (count > capacity_ || !buffer_()) {
      allocate(ctx, count, flags);
    } else {
      size_ = count;
    }
  }

  size_t size() const { return size_; }
  size_t bytes() const { return size_ * sizeof(T); }
  bool empty() const { return size_ == 0; }
  const cl::Buffer& get() const { return buffer_; }
  operator const cl::Buffer&() const { return buffer_; }  // so a DeviceBuffer can be a kernel argument

  void write(Queue& q, std::span<const T> host, size_t offset = 0) {
    if (offset + host.size() > size_)
      throw std::length_error(fmt::format("DeviceBuffer::write of {} elements at {} into a buffer of {}", host.size(), offset, size_));
    if (host.empty()) return;
    guarded([&] { q.get().enqueueWriteBuffer(buffer_, CL_TRUE, offset * sizeof(T), host.size() * sizeof(T), host.data()); });
  }
  std::vector<T> read(Queue& q) const {
    std::vector<T> out(size_);
    if (size_) guarded([&] { q.get().enqueueReadBuffer(buffer_, CL_TRUE, 0, bytes(), out.data()); });
    return out;
  }
  void fill(Queue& q, T value) {
    if (size_) guarded([&] { q.get().enqueueFillBuffer(buffer_, value, 0, bytes()); });
  }

 private:
  void allocate(const Context& ctx, size_t count, cl_mem_flags flags) {
    guarded([&] { buffer_ = cl::Buffer(ctx.get(), flags, std::max<size_t>(count, 1) * sizeof(T)); });
    size_ = count;
    capacity_ = std::max<size_t>(count, 1);
  }
  cl::Buffer buffer_;
  size_t size_ = 0;
  size_t capacity_ = 0;
};

}  // namespace handsplat::ocl
