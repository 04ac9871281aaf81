// Atomic file replacement shared by every writer: temporary file beside the target, rename into place,
// remove the temporary on failure. Partners: include/handsplat/io/atomic_file.hpp, tests/io/test_atomic_file.cpp.
#include "handsplat/io/atomic_file.hpp"

#include <fmt/format.h>
#include <unistd.h>

#include <atomic>
#include <exception>
#include <fstream>
#include <stdexcept>
#include <string>
#include <system_error>

namespace handsplat::io {

namespace fs = std::filesystem;

fs::path temp_path_beside(const fs::path& path) {
  // pid + counter keep concurrent writers (processes and threads) apart; the same folder keeps rename atomic
  // (no cross-device move); the leading dot hides leftovers from globbing readers.
  static std::atomic<unsigned> counter{0};
  return path.parent_path() / fmt::format(".{}.tmp{}_{}{}", path.filename().string(), static_cast<long>(::getpid()),
                                          counter++, path.extension().string());
}

void write_atomically(const fs::path& path, const std::function<void(const fs::path& tmp)>& write) {
  const fs::path tmp = temp_path_beside(path);
  const auto remove_tmp = [&tmp] {
    std::error_code ignored;
    fs::remove(tmp, ignored);
  };
  try {
    write(tmp);
    std::error_code ec;
    fs::rename(tmp, path, ec);
    if (ec) {
      throw std::runtime_error(
          fmt::format("{}: cannot move temporary file into place: {}", path.string(), ec.message()));
    }
  } catch (const std::exception& e) {
    remove_tmp();
    // Writers' own messages already name the file; only wrap those that do not, so nothing is said twice.
    if (std::string(e.what()).find(path.string()) != std::string::npos) throw;
    throw std::runtime_error(fmt::format("{}: {}", path.string(), e.what()));
  } catch (...) {
    remove_tmp();
    throw;
  }
}

void write_file_atomically(const fs::path& path, std::string_view bytes) {
  write_atomically(path, [&](const fs::path& tmp) {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) {
      throw std::runtime_error(
          fmt::format("{}: cannot open temporary file {} for writing", path.string(), tmp.string()));
    }
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.close();
    if (!out) throw std::runtime_error(fmt::format("{}: write failed (disk full?)", path.string()));
  });
}

}  // namespace handsplat::io
