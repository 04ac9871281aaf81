// Loads the media plugins (include/handsplat/io/plugins.hpp) with dlopen, once per process and module.
// Partners: host/plugins/image_codecs.cpp, host/plugins/video_writer.cpp, host/plugins/CMakeLists.txt.
#include "handsplat/io/plugins.hpp"

#include <dlfcn.h>
#include <fmt/format.h>

#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <set>
#include <stdexcept>

namespace handsplat::io::plugin {
namespace {

namespace fs = std::filesystem;

std::mutex& loaded_mutex() {
  static std::mutex m;
  return m;
}

std::set<std::string>& loaded_modules() {
  static std::set<std::string> s;
  return s;
}

std::vector<fs::path> search_dirs() {
  std::vector<fs::path> dirs;
  if (const char* env = std::getenv("HANDSPLAT_PLUGIN_DIR"); env != nullptr && *env != '\0') dirs.emplace_back(env);
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) dirs.push_back(exe.parent_path());
#ifdef HANDSPLAT_PLUGIN_BUILD_DIR
  dirs.emplace_back(HANDSPLAT_PLUGIN_BUILD_DIR);  // tests run from their own folders of the build
#endif
  return dirs;
}

// Never unloaded: the tables point into the module, and OpenCV's backends keep threads and static state.
const void* load(const std::string& module, const char* symbol) {
  std::string tried;
  for (const fs::path& dir : search_dirs()) {
    const fs::path file = dir / fmt::format("lib{}.so", module);
    std::error_code ec;
    if (!fs::exists(file, ec)) {
      tried += fmt::format("{}{} (absent)", tried.empty() ? "" : ", ", file.string());
      continue;
    }
    void* handle = dlopen(file.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (handle == nullptr) {
      tried += fmt::format("{}{} ({})", tried.empty() ? "" : ", ", file.string(), dlerror());
      continue;
    }
    using Entry = const void* (*)();
    auto entry = reinterpret_cast<Entry>(dlsym(handle, symbol));
    if (entry == nullptr) {
      tried += fmt::format("{}{} (no {})", tried.empty() ? "" : ", ", file.string(), symbol);
      continue;
    }
    const void* table = entry();
    if (*static_cast<const int*>(table) != kAbi) {
      tried += fmt::format("{}{} (plugin interface {}, expected {}: a module of another build)",
                           tried.empty() ? "" : ", ", file.string(), *static_cast<const int*>(table), kAbi);
      continue;
    }
    std::lock_guard lock(loaded_mutex());
    loaded_modules().insert(module);
    return table;
  }
  throw std::runtime_error(
      fmt::format("cannot load the media plugin {}: tried {}; it is built with handsplat and "
                  "belongs beside the executable, or in $HANDSPLAT_PLUGIN_DIR",
                  module, tried));
}

}  // namespace

const ImageCodecs& image_codecs() {
  static const auto* table = static_cast<const ImageCodecs*>(load("handsplat_image_codecs", "handsplat_image_codecs"));
  return *table;
}

const VideoWriter& video_writer() {
  static const auto* table = static_cast<const VideoWriter*>(load("handsplat_video", "handsplat_video_writer"));
  return *table;
}

bool loaded(const std::string& module) {
  std::lock_guard lock(loaded_mutex());
  return loaded_modules().count(module) != 0;
}

}  // namespace handsplat::io::plugin
