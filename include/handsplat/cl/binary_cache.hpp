// On-disk cache of compiled program binaries so a second start skips the OpenCL C compiler.
// Key: device name, driver version, platform name and version, build options and the inlined source
// (FNV-1a 64). Entries carry a magic, the identity of the device that wrote them (device, driver,
// platform), a length and a checksum; load() hands back only an intact entry whose identity
// matches, so a foreign or corrupt binary never reaches the driver; it is discarded and rebuilt.
// Location: $XDG_CACHE_HOME/handsplat or ~/.cache/handsplat; HANDSPLAT_CACHE=off disables it.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "handsplat/cl/device.hpp"

namespace handsplat::ocl {

std::uint64_t fnv1a64(std::string_view data, std::uint64_t seed = 0xcbf29ce484222325ull);

// The cache folder the environment asks for, or nullopt when HANDSPLAT_CACHE=off or no home exists.
std::optional<std::filesystem::path> default_cache_dir();

// false for drivers that abort the process on a program binary they cannot read instead of
// returning CL_INVALID_BINARY (Mesa rusticl up to at least 22.3 panics in program.rs). The cache
// serves them too: the identity check keeps foreign entries away and the checksum corrupt ones,
// which leaves only a deliberately forged entry; tests that feed a driver bad bytes skip them.
bool driver_rejects_bad_binaries(const DeviceInfo& device);

class BinaryCache {
 public:
  explicit BinaryCache(std::filesystem::path dir) : dir_(std::move(dir)) {}

  static std::string make_key(std::string_view device, std::string_view driver, std::string_view platform,
                              std::string_view options, std::string_view source);

  // The identity an entry records: which device, driver and platform built it.
  static std::string identity(std::string_view device, std::string_view driver, std::string_view platform);

  // The program binary's bytes; nullopt when absent, corrupt, or written for another identity (*foreign
  // set); such a file is deleted.
  std::optional<std::vector<unsigned char>> load(const std::string& key, std::string_view identity,
                                                 bool* foreign = nullptr) const;
  // binary: the program binary's bytes (CL_PROGRAM_BINARIES of one device). Atomic: written to a
  // temporary file, then renamed. Failures are silent (a cache is optional).
  void store(const std::string& key, std::string_view identity, const std::vector<unsigned char>& binary) const;
  void remove(const std::string& key) const;
  std::filesystem::path path_of(const std::string& key) const { return dir_ / (key + ".clbin"); }
  const std::filesystem::path& dir() const { return dir_; }

 private:
  std::filesystem::path dir_;
};

}  // namespace handsplat::ocl
