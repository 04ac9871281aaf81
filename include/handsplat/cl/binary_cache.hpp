// On-disk cache of compiled program binaries so a second start skips the OpenCL C compiler.
// Key: device name, driver and platform version, build options and the inlined source (FNV-1a 64).
// Entries carry a magic, a length and a checksum; a corrupt entry is discarded and rebuilt.
// Location: $XDG_CACHE_HOME/handsplat or ~/.cache/handsplat; HANDSPLAT_CACHE=off disables it.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace handsplat::ocl {

std::uint64_t fnv1a64(std::string_view data, std::uint64_t seed = 0xcbf29ce484222325ull);

// The cache folder the environment asks for, or nullopt when HANDSPLAT_CACHE=off or no home exists.
std::optional<std::filesystem::path> default_cache_dir();

class BinaryCache {
 public:
  explicit BinaryCache(std::filesystem::path dir) : dir_(std::move(dir)) {}

  static std::string make_key(std::string_view device, std::string_view driver, std::string_view platform,
                              std::string_view options, std::string_view source);

  // nullopt when absent or corrupt (a corrupt file is deleted).
  std::optional<std::vector<unsigned char>> load(const std::string& key) const;
  // Atomic: written to a temporary file, then renamed. Failures are silent (a cache is optional).
  void store(const std::string& key, const std::vector<unsigned char>& binary) const;
  void remove(const std::string& key) const;
  std::filesystem::path path_of(const std::string& key) const { return dir_ / (key + ".clbin"); }
  const std::filesystem::path& dir() const { return dir_; }

 private:
  std::filesystem::path dir_;
};

}  // namespace handsplat::ocl
