// resolve_inside: segments are checked before the filesystem is touched (a `..` is refused even where
// it would land back inside), then the canonical path, links resolved, must start with the canonical
// root, component by component (so /out/a2 is not inside /out/a). Partners: include/handsplat/view/safe_path.hpp.
#include "handsplat/view/safe_path.hpp"

#include <algorithm>
#include <system_error>

namespace handsplat::view {

namespace fs = std::filesystem;

ResolvedPath resolve_inside(const fs::path& root, std::string_view relative) {
  if (relative.find('\\') != std::string_view::npos || relative.find('\0') != std::string_view::npos)
    return {PathCheck::kOutside, {}};
  fs::path joined = root;
  size_t start = 0;
  while (start <= relative.size()) {
    const size_t end = std::min(relative.find('/', start), relative.size());
    const std::string_view segment = relative.substr(start, end - start);
    start = end + 1;
    if (segment.empty() || segment == ".") continue;
    if (segment == "..") return {PathCheck::kOutside, {}};
    joined /= fs::path(std::string(segment));
  }
  std::error_code ec;
  const fs::path real_root = fs::canonical(root, ec);
  if (ec) return {PathCheck::kMissing, {}};
  const fs::path real = fs::canonical(joined, ec);
  if (ec) return {PathCheck::kMissing, {}};
  const auto [r, f] = std::mismatch(real_root.begin(), real_root.end(), real.begin(), real.end());
  if (r != real_root.end()) return {PathCheck::kOutside, {}};
  if (!fs::is_regular_file(real, ec)) return {PathCheck::kMissing, {}};
  return {PathCheck::kFile, real};
}

}  // namespace handsplat::view
