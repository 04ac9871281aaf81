// Driver defects and the versions they affect; see include/handsplat/cl/driver_quirks.hpp.
#include "handsplat/cl/driver_quirks.hpp"

#include <regex>

namespace handsplat::ocl {

std::optional<std::pair<int, int>> pocl_version(const std::string& platform_version) {
  // "OpenCL 3.0 PoCL 3.1+debian  Linux, None+Asserts, ..."
  static const std::regex re(R"(\bPoCL (\d+)\.(\d+))");
  std::smatch m;
  if (!std::regex_search(platform_version, m, re)) return std::nullopt;
  return std::make_pair(std::stoi(m[1].str()), std::stoi(m[2].str()));
}

bool pocl_shares_kernel_binaries_unsafely(const DeviceInfo& info) {
  const auto v = pocl_version(info.platform_version);
  // The cache belongs to PoCL's CPU drivers (pthread, basic); its GPU drivers load no host binaries.
  return v && v->first < 7 && info.type.find("CPU") != std::string::npos;
}

int max_threads_launching_one_kernel(const DeviceInfo& info) {
  return pocl_shares_kernel_binaries_unsafely(info) ? 2 : 0;
}

}  // namespace handsplat::ocl
