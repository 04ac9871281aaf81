// Driver defects the host works around, each with the versions it affects and where it was fixed
// upstream, so a workaround can be dropped once no supported system ships the broken driver.
// Partners: host/cl/driver_quirks.cpp, host/train/scheduler.cpp (the one caller), host/README.md.
#pragma once

#include <optional>
#include <string>
#include <utility>

#include "handsplat/cl/device.hpp"

namespace handsplat::ocl {

// (major, minor) of the "PoCL X.Y" in a CL_PLATFORM_VERSION string; nullopt for other platforms.
std::optional<std::pair<int, int>> pocl_version(const std::string& platform_version);

// PoCL before 7.0, CPU devices: its cache of loaded kernel binaries (lib/CL/devices/common.c) picks
// an entry for a launch by kernel hash, local size, grid width, global offset and specialisation,
// but the release after the launch looks the entry up by hash and local size only. When several
// host threads launch the same kernel binary with different grid sizes at once (the scheduler's
// parallel jobs: one program per context, agents of different Gaussian counts), a release can hit
// an entry another launch holds; with three or more such threads one reaches zero early and the
// process aborts with `pocl_release_dlhandle_cache: Assertion found->ref_count > 0`. Two threads
// cannot take an entry below zero (each launch retains its entry twice in 3.1 and releases it once).
// Fixed upstream by pocl commit c9ac4c0c3 ("fix dlhandle cache", June 2024), first released in 7.0.
bool pocl_shares_kernel_binaries_unsafely(const DeviceInfo& info);

// How many host threads may launch the same kernel at the same time on this device: 2 where the
// PoCL defect above applies, else no limit (0).
int max_threads_launching_one_kernel(const DeviceInfo& info);

}  // namespace handsplat::ocl
