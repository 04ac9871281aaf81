// Lookup of embedded kernel files and include inlining; see include/handsplat/cl/kernel_source.hpp.
#include "handsplat/cl/kernel_source.hpp"

#include <fmt/format.h>

#include <regex>
#include <set>
#include <stdexcept>

namespace handsplat::embedded {
struct EmbeddedFile {
  std::string_view path;
  std::string_view text;
};
extern const EmbeddedFile kFiles[];
extern const std::size_t kFileCount;
}  // namespace handsplat::embedded

namespace handsplat::ocl {
namespace {

const embedded::EmbeddedFile* find_file(std::string_view path) {
  for (std::size_t i = 0; i < embedded::kFileCount; ++i)
    if (embedded::kFiles[i].path == path) return &embedded::kFiles[i];
  return nullptr;
}

std::string dirname(std::string_view path) {
  const auto slash = path.rfind('/');
  return slash == std::string_view::npos ? std::string() : std::string(path.substr(0, slash + 1));
}

// Each included file is emitted once (a built-in include guard), like #pragma once.
void expand(std::string_view file, std::string_view text, std::set<std::string>& seen, std::string& out, int depth) {
  if (depth > 16) throw std::runtime_error(fmt::format("kernels/{}: includes nested deeper than 16", file));
  static const std::regex kInclude(R"(^\s*#\s*include\s*"([^"]+)\"\s*$)");
  out += fmt::format("#line 1 \"{}\"\n", file);
  size_t line_no = 0, pos = 0;
  while (pos <= text.size()) {
    size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    const std::string line(text.substr(pos, end - pos));
    ++line_no;
    std::smatch m;
    if (std::regex_match(line, m, kInclude)) {
      std::string target = m[1].str();
      const embedded::EmbeddedFile* inc = find_file(dirname(file) + target);
      if (!inc) inc = find_file(target);
      if (!inc)
        throw std::runtime_error(
            fmt::format("kernels/{}:{}: included file \"{}\" is not in kernels/", file, line_no, target));
      if (seen.insert(std::string(inc->path)).second) expand(inc->path, inc->text, seen, out, depth + 1);
      out += fmt::format("#line {} \"{}\"\n", line_no + 1, file);
    } else {
      out += line;
      out += '\n';
    }
    if (end == text.size()) break;
    pos = end + 1;
  }
}

}  // namespace

std::string inline_includes(std::string_view file, std::string_view text) {
  std::set<std::string> seen{std::string(file)};
  std::string out;
  expand(file, text, seen, out, 0);
  return out;
}

std::string kernel_source(std::string_view file) {
  const auto* f = find_file(file);
  if (!f) throw std::runtime_error(fmt::format("no embedded kernel file kernels/{}", file));
  return inline_includes(f->path, f->text);
}

std::vector<std::string> kernel_files() {
  std::vector<std::string> out;
  for (std::size_t i = 0; i < embedded::kFileCount; ++i) out.emplace_back(embedded::kFiles[i].path);
  return out;
}

}  // namespace handsplat::ocl
