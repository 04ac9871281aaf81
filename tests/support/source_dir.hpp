// The repository root for tests that read bundled data (CTest sets HANDSPLAT_SOURCE_DIR).
#pragma once

#include <cstdlib>
#include <filesystem>

namespace handsplat::test {

inline std::filesystem::path source_dir() {
  const char* s = std::getenv("HANDSPLAT_SOURCE_DIR");
  return s ? std::filesystem::path(s) : std::filesystem::current_path();
}

}  // namespace handsplat::test
