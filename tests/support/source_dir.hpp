// The repository root for tests that read bundled data (CTest sets HANDSPLAT_SOURCE_DIR), and a
// temporary folder removed at the end of a test.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <string>

namespace handsplat::test {

inline std::filesystem::path source_dir() {
  const char* s = std::getenv("HANDSPLAT_SOURCE_DIR");
  return s ? std::filesystem::path(s) : std::filesystem::current_path();
}

class TempDir {
 public:
  explicit TempDir(const std::string& tag)
      : path_(std::filesystem::temp_directory_path() / ("handsplat-" + tag + "-" + std::to_string(::getpid()))) {
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

}  // namespace handsplat::test
