// A typed device buffer that knows its element count. OpenCL forbids zero-byte buffers, so an empty
// DeviceBuffer still owns one element but reports size() == 0; kernels must honour the count.
#pragma once

#include <fmt/format.h>

#include <mutex>
#include <span>
#include <stdexcept>
#include <utility>
#include <vector>

#include "handsplat/cl/context.hpp"
#include "handsplat/cl/error.hpp"
#include "handsplat/cl/queue.hpp"

namespace handsplat::ocl {

// Oclgrind 21.10 hands a new buffer the id of a released one and keeps the released one's size in
// its uninitialized-value shadow, so bytes past that size read as uninitialized however they are
// written (release a 16-element buffer, allocate 64, fill them all by a kernel, read them: 1000
// reports). On Oclgrind, DeviceBuffer therefore parks what it would release here until the process
// ends (never freed: releasing after the simulator's own teardown crashes); it runs small cases only.
inline void keep_until_exit(const cl::Buffer& b) {
  static auto* kept = new std::vector<cl::Buffer>;
  static auto* mutex = new std::mutex;
  std::lock_guard lock(*mutex);
  kept->push_back(b);
}

template <class T>
class DeviceBuffer {
 public:
  DeviceBuffer() = default;
  DeviceBuffer(const DeviceBuffer&) = default;
  DeviceBuffer(DeviceBuffer&& o) noexcept
      : buffer_(std::move(o.buffer_)), size_(o.size_), capacity_(o.capacity_), keep_released_(o.keep_released_) {
    o.buffer_ = cl::Buffer();
  }
  DeviceBuffer& operator=(DeviceBuffer o) noexcept {  // copy-and-swap; the old handle leaves with o
    std::swap(buffer_, o.buffer_);
    std::swap(size_, o.size_);
    std::swap(capacity_, o.capacity_);
    std::swap(keep_released_, o.keep_released_);
    return *this;
  }
  ~DeviceBuffer() { park(); }
  DeviceBuffer(const Context& ctx, size_t count, cl_mem_flags flags = CL_MEM_READ_WRITE) {
    allocate(ctx, count, flags);
  }
  // A buffer of host.size() elements holding host ([count] copied in, blocking).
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

  // host ([k] elements) into elements [offset, offset + k), blocking; throws std::length_error past size().
  void write(Queue& q, std::span<const T> host, size_t offset = 0) {
    if (offset + host.size() > size_)
      throw std::length_error(
          fmt::format("DeviceBuffer::write of {} elements at {} into a buffer of {}", host.size(), offset, size_));
    if (host.empty()) return;
    guarded([&] {
      q.get().enqueueWriteBuffer(buffer_, CL_TRUE, offset * sizeof(T), host.size() * sizeof(T), host.data());
    });
  }
  std::vector<T> read(Queue& q) const {  // [size()], blocking
    std::vector<T> out(size_);
    if (size_) guarded([&] { q.get().enqueueReadBuffer(buffer_, CL_TRUE, 0, bytes(), out.data()); });
    return out;
  }
  void fill(Queue& q, T value) {
    if (!size_) return;
    if (q.fills_from_host()) {
      write(q, std::vector<T>(size_, value));
      return;
    }
    guarded([&] { q.get().enqueueFillBuffer(buffer_, value, 0, bytes()); });
  }

 private:
  void allocate(const Context& ctx, size_t count, cl_mem_flags flags) {
    park();
    keep_released_ = ctx.info().platform_name == "Oclgrind";
    guarded([&] { buffer_ = cl::Buffer(ctx.get(), flags, std::max<size_t>(count, 1) * sizeof(T)); });
    size_ = count;
    capacity_ = std::max<size_t>(count, 1);
  }
  void park() noexcept {
    if (keep_released_ && buffer_()) {
      try {
        keep_until_exit(buffer_);
      } catch (...) {  // out of memory: let the handle go
      }
    }
  }
  cl::Buffer buffer_;  // [capacity_] elements of T (at least one: OpenCL has no empty buffers)
  size_t size_ = 0;    // elements in use, <= capacity_
  size_t capacity_ = 0;
  bool keep_released_ = false;
};

}  // namespace handsplat::ocl
