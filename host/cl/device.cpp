// Device discovery and choice; see include/handsplat/cl/device.hpp for the rule.
#include "handsplat/cl/device.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <sstream>
#include <stdexcept>

#include "handsplat/cl/error.hpp"

namespace handsplat::ocl {
namespace {

std::string trim(std::string s) {
  while (!s.empty() && (s.back() == '\0' || std::isspace(static_cast<unsigned char>(s.back())))) s.pop_back();
  size_t b = 0;
  while (b < s.size() && std::isspace(static_cast<unsigned char>(s[b]))) ++b;
  return s.substr(b);
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

std::string type_name(cl_device_type t) {
  if (t & CL_DEVICE_TYPE_GPU) return "GPU";
  if (t & CL_DEVICE_TYPE_CPU) return "CPU";
  if (t & CL_DEVICE_TYPE_ACCELERATOR) return "ACCELERATOR";
  return "OTHER";
}

DeviceInfo query(const cl::Platform& p, const cl::Device& d, int pi, int di) {
  DeviceInfo info;
  info.platform_index = pi;
  info.device_index = di;
  info.platform_name = trim(p.getInfo<CL_PLATFORM_NAME>());
  info.platform_version = trim(p.getInfo<CL_PLATFORM_VERSION>());
  info.name = trim(d.getInfo<CL_DEVICE_NAME>());
  info.vendor = trim(d.getInfo<CL_DEVICE_VENDOR>());
  info.driver_version = trim(d.getInfo<CL_DRIVER_VERSION>());
  info.device_version = trim(d.getInfo<CL_DEVICE_VERSION>());
  info.opencl_c_version = trim(d.getInfo<CL_DEVICE_OPENCL_C_VERSION>());
  info.type = type_name(d.getInfo<CL_DEVICE_TYPE>());
  info.compute_units = d.getInfo<CL_DEVICE_MAX_COMPUTE_UNITS>();
  info.max_clock_mhz = d.getInfo<CL_DEVICE_MAX_CLOCK_FREQUENCY>();
  info.global_mem_bytes = d.getInfo<CL_DEVICE_GLOBAL_MEM_SIZE>();
  info.local_mem_bytes = d.getInfo<CL_DEVICE_LOCAL_MEM_SIZE>();
  info.max_alloc_bytes = d.getInfo<CL_DEVICE_MAX_MEM_ALLOC_SIZE>();
  info.max_work_group_size = d.getInfo<CL_DEVICE_MAX_WORK_GROUP_SIZE>();
  info.preferred_float_vector_width = d.getInfo<CL_DEVICE_PREFERRED_VECTOR_WIDTH_FLOAT>();
  info.max_sub_devices = d.getInfo<CL_DEVICE_PARTITION_MAX_SUB_DEVICES>();
  std::istringstream ext(d.getInfo<CL_DEVICE_EXTENSIONS>());
  for (std::string e; ext >> e;) info.extensions.push_back(e);
  return info;
}

std::string format_mib(cl_ulong bytes) { return fmt::format("{:.0f} MiB", static_cast<double>(bytes) / (1 << 20)); }

std::string list_for_error(const std::vector<DeviceHandle>& devices) {
  if (devices.empty()) return "  (no OpenCL device found: is an ICD such as pocl-opencl-icd installed?)\n";
  std::string s;
  for (const auto& d : devices)
    s += fmt::format("  {}  {} [{}] ({})\n", d.info.id(), d.info.name, d.info.type, d.info.platform_name);
  return s;
}

}  // namespace

bool DeviceInfo::has_extension(const std::string& ext) const {
  return std::find(extensions.begin(), extensions.end(), ext) != extensions.end();
}

std::string DeviceInfo::id() const { return fmt::format("{}:{}", platform_index, device_index); }

const std::vector<std::string>& extensions_of_interest() {
  static const std::vector<std::string> kExtensions = {"cl_ext_float_atomics",
                                                       "cl_khr_global_int32_base_atomics",
                                                       "cl_khr_local_int32_base_atomics",
                                                       "cl_khr_int64_base_atomics",
                                                       "cl_khr_fp64",
                                                       "cl_khr_fp16",
                                                       "cl_khr_subgroups",
                                                       "cl_intel_subgroups",
                                                       "cl_khr_subgroup_shuffle",
                                                       "cl_khr_work_group_uniform_arithmetic"};
  return kExtensions;
}

std::vector<DeviceHandle> list_devices() {
  std::vector<DeviceHandle> out;
  std::vector<cl::Platform> platforms;
  // clGetPlatformIDs returns CL_PLATFORM_NOT_FOUND_KHR when no ICD exists: that is "no devices".
  try {
    cl::Platform::get(&platforms);
  } catch (const cl::Error&) {
    return out;
  }
  for (size_t pi = 0; pi < platforms.size(); ++pi) {
    std::vector<cl::Device> devices;
    try {
      platforms[pi].getDevices(CL_DEVICE_TYPE_ALL, &devices);
    } catch (const cl::Error&) {
      continue;  // a platform with no devices reports CL_DEVICE_NOT_FOUND
    }
    for (size_t di = 0; di < devices.size(); ++di) {
      guarded([&] {
        out.push_back({platforms[pi], devices[di],
                       query(platforms[pi], devices[di], static_cast<int>(pi), static_cast<int>(di))});
      });
    }
  }
  return out;
}

DeviceHandle select_device(const std::string& spec_in) {
  std::string spec = spec_in;
  std::string source = "--device";
  if (spec.empty()) {
    if (const char* env = std::getenv("HANDSPLAT_DEVICE"); env && *env) {
      spec = env;
      source = "HANDSPLAT_DEVICE";
    }
  }
  auto devices = list_devices();
  if (devices.empty()) throw std::runtime_error("no OpenCL device found:\n" + list_for_error(devices));
  if (spec.empty()) {
    for (const char* want : {"GPU", "CPU"})
      for (const auto& d : devices)
        if (d.info.type == want) return d;
    return devices.front();
  }
  int pi = -1, di = -1;
  char tail = 0;
  if (std::sscanf(spec.c_str(), "%d:%d%c", &pi, &di, &tail) == 2) {
    for (const auto& d : devices)
      if (d.info.platform_index == pi && d.info.device_index == di) return d;
  } else {
    const std::string needle = lower(spec);
    for (const auto& d : devices)
      if (lower(d.info.name).find(needle) != std::string::npos) return d;
    for (const auto& d : devices)
      if (lower(d.info.platform_name).find(needle) != std::string::npos) return d;
  }
  throw std::runtime_error(fmt::format("{} '{}' matches no OpenCL device; expected P:D or part of a name among:\n{}",
                                       source, spec, list_for_error(devices)));
}

std::string describe_devices(const std::vector<DeviceHandle>& devices) {
  if (devices.empty()) return list_for_error(devices);
  std::string s;
  int last_platform = -1;
  for (const auto& d : devices) {
    const auto& i = d.info;
    if (i.platform_index != last_platform) {
      s += fmt::format("Platform {}: {} ({})\n", i.platform_index, i.platform_name, i.platform_version);
      last_platform = i.platform_index;
    }
    s += fmt::format("  Device {}: {}\n", i.id(), i.name);
    s += fmt::format("    type                {}\n", i.type);
    s += fmt::format("    vendor / driver     {} / {}\n", i.vendor, i.driver_version);
    s += fmt::format("    version             {}; {}\n", i.device_version, i.opencl_c_version);
    s += fmt::format("    compute units       {} @ {} MHz\n", i.compute_units, i.max_clock_mhz);
    s += fmt::format("    global memory       {} (max allocation {})\n", format_mib(i.global_mem_bytes),
                     format_mib(i.max_alloc_bytes));
    s += fmt::format("    local memory        {} KiB\n", i.local_mem_bytes / 1024);
    s += fmt::format("    max work-group size {}\n", i.max_work_group_size);
    s += fmt::format("    float vector width  {} (preferred)\n", i.preferred_float_vector_width);
    s += fmt::format("    sub-devices         {} (device fission)\n", i.max_sub_devices);
    s += "    extensions         ";
    for (const auto& e : extensions_of_interest()) s += fmt::format(" {}{}", i.has_extension(e) ? "+" : "-", e);
    s += "\n";
  }
  return s;
}

}  // namespace handsplat::ocl

namespace handsplat::ocl {

std::vector<DeviceHandle> split_device(const DeviceHandle& parent, int parts) {
  std::vector<DeviceHandle> out;
  if (parts < 2 || parent.info.max_sub_devices < static_cast<cl_uint>(parts) ||
      parent.info.compute_units < static_cast<cl_uint>(parts))
    return out;
  const cl_device_partition_property props[] = {
      CL_DEVICE_PARTITION_EQUALLY, static_cast<cl_device_partition_property>(parent.info.compute_units / parts), 0};
  std::vector<cl::Device> subs;
  try {
    cl::Device device = parent.device;
    device.createSubDevices(props, &subs);
  } catch (const cl::Error&) {
    return out;  // the driver cannot partition this device: the caller shares it instead
  }
  for (size_t i = 0; i < subs.size() && static_cast<int>(i) < parts; ++i) {
    DeviceInfo info = query(parent.platform, subs[i], parent.info.platform_index, parent.info.device_index);
    out.push_back({parent.platform, subs[i], std::move(info)});
  }
  return out;
}

}  // namespace handsplat::ocl
