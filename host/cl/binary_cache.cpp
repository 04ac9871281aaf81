// Program binary cache on disk; see include/handsplat/cl/binary_cache.hpp.
#include "handsplat/cl/binary_cache.hpp"

#include <fmt/format.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <fstream>
#include <system_error>

namespace handsplat::ocl {
namespace {
// Version 2 adds the identity of the device that built the entry, stored before the payload.
constexpr char kMagic[8] = {'H', 'S', 'P', 'L', 'B', 'I', 'N', '2'};
struct Header {
  char magic[8];
  std::uint64_t identity_size;
  std::uint64_t size;
  std::uint64_t checksum;  // of identity and payload
};

std::uint64_t checksum_of(std::string_view identity, const std::vector<unsigned char>& data) {
  return fnv1a64(std::string_view(reinterpret_cast<const char*>(data.data()), data.size()), fnv1a64(identity));
}
}  // namespace

std::uint64_t fnv1a64(std::string_view data, std::uint64_t h) {
  for (unsigned char c : data) {
    h ^= c;
    h *= 0x100000001b3ull;
  }
  return h;
}

bool driver_rejects_bad_binaries(const DeviceInfo& device) { return device.platform_name != "rusticl"; }

std::optional<std::filesystem::path> default_cache_dir() {
  if (const char* v = std::getenv("HANDSPLAT_CACHE"); v && (std::string_view(v) == "off" || std::string_view(v) == "0"))
    return std::nullopt;
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x) return std::filesystem::path(x) / "handsplat";
  if (const char* h = std::getenv("HOME"); h && *h) return std::filesystem::path(h) / ".cache" / "handsplat";
  return std::nullopt;
}

std::string BinaryCache::make_key(std::string_view device, std::string_view driver, std::string_view platform,
                                  std::string_view options, std::string_view source) {
  // Separators keep ("ab","c") and ("a","bc") apart; two seeds give 128 bits against collisions.
  std::string all;
  for (auto part : {device, driver, platform, options, source}) {
    all += part;
    all += '\x1f';
  }
  return fmt::format("{:016x}{:016x}", fnv1a64(all), fnv1a64(all, 0x84222325cbf29ce4ull));
}

std::string BinaryCache::identity(std::string_view device, std::string_view driver, std::string_view platform) {
  return fmt::format("{}\x1f{}\x1f{}", device, driver, platform);
}

std::optional<std::vector<unsigned char>> BinaryCache::load(const std::string& key, std::string_view identity,
                                                            bool* foreign) const {
  if (foreign) *foreign = false;
  const auto path = path_of(key);
  std::ifstream in(path, std::ios::binary);
  if (!in) return std::nullopt;
  Header h{};
  std::string stored_identity;
  std::vector<unsigned char> data;
  bool ok = static_cast<bool>(in.read(reinterpret_cast<char*>(&h), sizeof h)) &&
            std::memcmp(h.magic, kMagic, sizeof kMagic) == 0 && h.identity_size < 4096 && h.size > 0 &&
            h.size < (1ull << 31);
  if (ok) {
    stored_identity.resize(h.identity_size);
    data.resize(h.size);
    ok = static_cast<bool>(in.read(stored_identity.data(), static_cast<std::streamsize>(h.identity_size))) &&
         static_cast<bool>(in.read(reinterpret_cast<char*>(data.data()), static_cast<std::streamsize>(h.size))) &&
         in.peek() == std::char_traits<char>::eof() && checksum_of(stored_identity, data) == h.checksum;
  }
  // An intact entry another device or driver wrote (a copied cache folder, a key collision) never
  // reaches clCreateProgramWithBinary: some drivers abort on a binary they cannot read.
  if (ok && stored_identity != identity) {
    ok = false;
    if (foreign) *foreign = true;
  }
  if (!ok) {
    remove(key);
    return std::nullopt;
  }
  return data;
}

void BinaryCache::store(const std::string& key, std::string_view identity,
                        const std::vector<unsigned char>& binary) const {
  if (binary.empty()) return;
  std::error_code ec;
  std::filesystem::create_directories(dir_, ec);
  if (ec) return;
  const auto final_path = path_of(key);
  const auto tmp = final_path.string() + fmt::format(".tmp{}", static_cast<long>(::getpid()));
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return;
    Header h{};
    std::memcpy(h.magic, kMagic, sizeof kMagic);
    h.identity_size = identity.size();
    h.size = binary.size();
    h.checksum = checksum_of(identity, binary);
    out.write(reinterpret_cast<const char*>(&h), sizeof h);
    out.write(identity.data(), static_cast<std::streamsize>(identity.size()));
    out.write(reinterpret_cast<const char*>(binary.data()), static_cast<std::streamsize>(binary.size()));
    if (!out.flush()) {
      std::filesystem::remove(tmp, ec);
      return;
    }
  }
  std::filesystem::rename(tmp, final_path, ec);
  if (ec) std::filesystem::remove(tmp, ec);
}

void BinaryCache::remove(const std::string& key) const {
  std::error_code ec;
  std::filesystem::remove(path_of(key), ec);
}

}  // namespace handsplat::ocl
