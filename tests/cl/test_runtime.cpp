// Runtime round trip: axpy against a CPU loop at ragged sizes, empty launches, size validation,
// profiling, the device-choice rule, and and the driver-defect rules.
#include <gtest/gtest.h>

#include <cstdlib>
#include <random>

#include "handsplat/cl/buffer.hpp"
#include "handsplat/cl/device.hpp"
#include "handsplat/cl/driver_quirks.hpp"
#include "support/cl_fixture.hpp"

namespace handsplat::test {
namespace {

class Runtime : public ClTest {};

constexpr size_t kWorkGroup = 64;

void run_axpy(ocl::Context& ctx, ocl::Queue& q, size_t n, float a, std::vector<float>& x, std::vector<float>& y) {
  ocl::Kernel k(ctx.program("util/axpy.cl"), "axpy");
  ocl::DeviceBuffer<float> dx(ctx, q, x), dy(ctx, q, y);
  k.args(static_cast<cl_uint>(n), a, dx.get(), dy.get());
  q.launch(k, cl::NDRange(ocl::round_up((n + 15) / 16, kWorkGroup)), cl::NDRange(kWorkGroup));
  y = dy.read(q);
}

TEST_F(Runtime, AxpyMatchesCpuAtRaggedSizes) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  for (size_t n : {size_t{0}, size_t{1}, size_t{15}, size_t{16}, size_t{17}, kWorkGroup * 16 - 1, kWorkGroup * 16 + 1,
                   size_t{100003}}) {
    std::vector<float> x(n), y(n);
    for (auto& v : x) v = u(rng);
    for (auto& v : y) v = u(rng);
    const float a = 0.37f;
    std::vector<float> want(n);
    for (size_t i = 0; i < n; ++i) want[i] = a * x[i] + y[i];
    run_axpy(ctx_, queue_, n, a, x, y);
    ASSERT_EQ(y.size(), n);
    for (size_t i = 0; i < n; ++i) ASSERT_NEAR(y[i], want[i], 1e-6f) << "n=" << n << " i=" << i;
  }
}

TEST_F(Runtime, ZeroSizeLaunchIsANoOp) {
  ocl::Kernel k(ctx_.program("util/axpy.cl"), "axpy");
  ocl::DeviceBuffer<float> empty(ctx_, 0);
  EXPECT_EQ(empty.size(), 0u);
  k.args(cl_uint{0}, 1.f, empty.get(), empty.get());
  EXPECT_NO_THROW(queue_.launch(k, cl::NDRange(0), cl::NDRange(kWorkGroup)));
  EXPECT_TRUE(empty.read(queue_).empty());
}

TEST_F(Runtime, GlobalSizeMustDivideByWorkGroup) {
  ocl::Kernel k(ctx_.program("util/axpy.cl"), "axpy");
  ocl::DeviceBuffer<float> b(ctx_, 100);
  k.args(cl_uint{100}, 1.f, b.get(), b.get());
  try {
    queue_.launch(k, cl::NDRange(100), cl::NDRange(kWorkGroup));
    FAIL() << "expected ClError";
  } catch (const ocl::ClError& e) {
    EXPECT_EQ(e.code(), CL_INVALID_WORK_GROUP_SIZE);
    EXPECT_NE(std::string(e.what()).find("axpy"), std::string::npos) << e.what();
  }
}

TEST_F(Runtime, WorkGroupBeyondTheKernelLimitNamesKernelNeedAndLimit) {
  ocl::Kernel k(ctx_.program("util/axpy.cl"), "axpy");
  const size_t limit = k.limits().work_group_size;
  ASSERT_GT(limit, 0u);
  ocl::DeviceBuffer<float> b(ctx_, 16);
  k.args(cl_uint{0}, 1.f, b.get(), b.get());
  try {
    queue_.launch(k, cl::NDRange(limit * 2), cl::NDRange(limit * 2));
    FAIL() << "expected ClError";
  } catch (const ocl::ClError& e) {
    const std::string msg = e.what();
    EXPECT_EQ(e.code(), CL_INVALID_WORK_GROUP_SIZE);
    EXPECT_NE(msg.find("launch(axpy)"), std::string::npos) << msg;
    EXPECT_NE(msg.find(std::to_string(limit * 2) + " work-items"), std::string::npos) << msg;
    EXPECT_NE(msg.find("at most " + std::to_string(limit)), std::string::npos) << msg;
  }
}

TEST_F(Runtime, LocalMemoryBeyondTheDeviceNamesKernelNeedAndLimit) {
  // A kernel that declares more local memory than the device has: some drivers refuse to build it,
  // the others must be stopped at launch with the need and the limit (not a bare CL_OUT_OF_RESOURCES).
  const cl_ulong device_bytes = ctx_.info().local_mem_bytes;
  const std::string src =
      "__kernel void too_local(__global float* out) {\n"
      "  __local float big[LOCAL_FLOATS];\n"
      "  big[get_local_id(0)] = 1.f;\n"
      "  barrier(CLK_LOCAL_MEM_FENCE);\n"
      "  out[get_global_id(0)] = big[LOCAL_FLOATS - 1 - get_local_id(0)];\n"
      "}\n";
  cl::Program program;
  try {
    program =
        ctx_.program_from_source("too_local.cl", src, "-DLOCAL_FLOATS=" + std::to_string(device_bytes / 4 + 1024));
  } catch (const ocl::BuildError&) {
    GTEST_SKIP() << "this driver refuses to build a kernel beyond its local memory";
  }
  ocl::Kernel k(program, "too_local");
  ocl::DeviceBuffer<float> out(ctx_, 1);
  k.args(out.get());
  try {
    queue_.launch(k, cl::NDRange(1), cl::NDRange(1));
    queue_.finish();
    FAIL() << "expected ClError";
  } catch (const ocl::ClError& e) {
    const std::string msg = e.what();
    EXPECT_EQ(e.code(), CL_OUT_OF_RESOURCES) << msg;
    EXPECT_NE(msg.find("launch(too_local)"), std::string::npos) << msg;
    EXPECT_NE(msg.find("the device has " + std::to_string(device_bytes)), std::string::npos) << msg;
  }
}

TEST_F(Runtime, WriteBeyondSizeIsRejected) {
  ocl::DeviceBuffer<float> b(ctx_, 4);
  std::vector<float> five(5, 1.f);
  EXPECT_THROW(b.write(queue_, five), std::length_error);
}

TEST_F(Runtime, ProfilerTimesLaunchesByName) {
  ocl::Profiler profiler;
  queue_.set_profiler(&profiler);
  std::vector<float> x(4096, 1.f), y(4096, 2.f);
  for (int i = 0; i < 3; ++i) run_axpy(ctx_, queue_, x.size(), 1.f, x, y);
  queue_.set_profiler(nullptr);
  const auto timings = profiler.collect();
  ASSERT_EQ(timings.size(), 1u);
  EXPECT_EQ(timings[0].name, "axpy");
  EXPECT_EQ(timings[0].count, 3u);
  EXPECT_GT(timings[0].total_ms, 0.0);
  EXPECT_NE(profiler.report().find("axpy"), std::string::npos);
}

TEST(DeviceChoice, ByIndexByNameAndDefault) {
  const auto devices = ocl::list_devices();
  ASSERT_FALSE(devices.empty());
  const auto& first = devices.front().info;
  EXPECT_EQ(ocl::select_device(first.id()).info.name, first.name);
  std::string upper = first.name.substr(0, 6);
  for (auto& c : upper) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  EXPECT_EQ(ocl::select_device(upper).info.name, first.name);
  EXPECT_NO_THROW(ocl::select_device(""));
  EXPECT_FALSE(ocl::describe_devices(devices).empty());
}

TEST(DeviceChoice, UnknownChoiceListsTheDevices) {
  const auto devices = ocl::list_devices();
  ASSERT_FALSE(devices.empty());
  for (const std::string spec : {"no-such-device-xyz", "9:9"}) {
    try {
      ocl::select_device(spec);
      FAIL() << "expected an error for " << spec;
    } catch (const std::runtime_error& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find(spec), std::string::npos) << msg;
      EXPECT_NE(msg.find(devices.front().info.name), std::string::npos) << msg;
    }
  }
}

TEST(DeviceChoice, EnvironmentVariableIsHonoured) {
  ::setenv("HANDSPLAT_DEVICE", "no-such-device-xyz", 1);
  EXPECT_THROW(ocl::select_device(""), std::runtime_error);
  ::setenv("HANDSPLAT_DEVICE", "0:0", 1);
  EXPECT_NO_THROW(ocl::select_device(""));
  ::unsetenv("HANDSPLAT_DEVICE");
}

TEST(DriverQuirks, PoclVersionsBeforeSevenShareKernelBinariesUnsafely) {
  EXPECT_EQ(ocl::pocl_version("OpenCL 3.0 PoCL 3.1+debian  Linux, None+Asserts, RELOC, LLVM 15.0.6"),
            std::make_pair(3, 1));
  EXPECT_EQ(ocl::pocl_version("OpenCL 3.0 PoCL 7.0  Linux"), std::make_pair(7, 0));
  EXPECT_EQ(ocl::pocl_version("OpenCL 1.1 Mesa 22.3.6"), std::nullopt);
  ocl::DeviceInfo info;
  info.type = "CPU";
  info.platform_version = "OpenCL 3.0 PoCL 3.1+debian  Linux";
  EXPECT_TRUE(ocl::pocl_shares_kernel_binaries_unsafely(info));
  EXPECT_EQ(ocl::max_threads_launching_one_kernel(info), 2);
  info.platform_version = "OpenCL 3.0 PoCL 7.1  Linux";
  EXPECT_FALSE(ocl::pocl_shares_kernel_binaries_unsafely(info));
  info.platform_version = "OpenCL 3.0 PoCL 6.0  Linux";
  info.type = "GPU";
  EXPECT_FALSE(ocl::pocl_shares_kernel_binaries_unsafely(info));
  info.platform_version = "OpenCL 1.1 Mesa 22.3.6";
  info.type = "GPU";
  EXPECT_EQ(ocl::max_threads_launching_one_kernel(info), 0);
}

}  // namespace
}  // namespace handsplat::test
