// Platform and device discovery, and the device-choice rule shared by the CLI, tests and benches:
// "P:D" by index, else a case-insensitive substring of the device name, else prefer a GPU, then a CPU.
// Partners: host/cl/device.cpp, host/cli/cmd_devices.cpp.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "handsplat/cl/opencl.hpp"

namespace handsplat::ocl {

struct DeviceInfo {
  int platform_index = 0;
  int device_index = 0;
  std::string platform_name;
  std::string platform_version;
  std::string name;
  std::string vendor;
  std::string driver_version;
  std::string device_version;
  std::string opencl_c_version;
  std::string type;  // "GPU", "CPU", "ACCELERATOR", ...
  cl_uint compute_units = 0;
  cl_uint max_clock_mhz = 0;
  cl_ulong global_mem_bytes = 0;
  cl_ulong local_mem_bytes = 0;
  cl_ulong max_alloc_bytes = 0;
  size_t max_work_group_size = 0;
  cl_uint preferred_float_vector_width = 0;
  cl_uint max_sub_devices = 0;
  std::vector<std::string> extensions;  // CL_DEVICE_EXTENSIONS, one name per entry

  bool has_extension(const std::string& ext) const;
  // Float atomics that the rasterizer can use for gradient accumulation instead of CAS loops.
  bool has_float_atomics() const { return has_extension("cl_ext_float_atomics"); }
  std::string id() const;  // "P:D"
};

struct DeviceHandle {
  cl::Platform platform;
  cl::Device device;
  DeviceInfo info;
};

// Every device of every platform, platform by platform in index order; empty (not an error) when no
// ICD is installed.
std::vector<DeviceHandle> list_devices();

// spec empty: HANDSPLAT_DEVICE if set, else the default rule. Throws std::runtime_error listing the
// devices that exist when the spec matches none.
DeviceHandle select_device(const std::string& spec = {});

// `parts` sub-devices of equal compute units by device fission (CL_DEVICE_PARTITION_EQUALLY), with
// their own DeviceInfo; empty when the device cannot be split that way (the caller shares it instead).
std::vector<DeviceHandle> split_device(const DeviceHandle& parent, int parts);

// Human-readable table of devices and the capabilities the engine cares about.
std::string describe_devices(const std::vector<DeviceHandle>& devices);

// Extensions the engine looks for, in the order `handsplat devices` reports them.
const std::vector<std::string>& extensions_of_interest();

}  // namespace handsplat::ocl
