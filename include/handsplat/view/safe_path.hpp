// Maps the path of a request onto a file under one folder and nowhere else: what keeps `handsplat view`
// from serving a byte outside the output folder and the page's assets, whatever the request says.
// Partners: host/view/safe_path.cpp, host/view/server.cpp, tests/view/test_safe_path.cpp.
#pragma once

#include <filesystem>
#include <string_view>

namespace handsplat::view {

enum class PathCheck {
  kFile,     // a regular file inside root: `file` is its canonical path
  kOutside,  // the request leaves root: a `..` segment, a backslash or NUL, or a symbolic link out of it
  kMissing,  // inside root but no such regular file (absent, or a folder)
};

struct ResolvedPath {
  PathCheck check = PathCheck::kMissing;
  std::filesystem::path file;
};

// `relative` is a URL path already percent-decoded, '/'-separated; empty and "." segments are skipped,
// so a leading '/' stays inside root. Symbolic links are followed and the target must lie inside root.
ResolvedPath resolve_inside(const std::filesystem::path& root, std::string_view relative);

}  // namespace handsplat::view
