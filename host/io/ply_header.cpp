// The PLY header shared by the Gaussian and mesh readers (ply_header.hpp).
#include "ply_header.hpp"

#include <fmt/format.h>

#include <charconv>
#include <iterator>
#include <stdexcept>

namespace handsplat::io::ply {
namespace {

namespace fs = std::filesystem;

// A header past this size is not a PLY header worth reading (the 3DGS reference writes ~1.5 KB); stops
// a binary file that happens to start with "ply" from being scanned to the end.
constexpr size_t kMaxHeaderBytes = 1 << 20;

struct TypeName {
  const char* name;
  const char* alias;
  Type type;
  int bytes;
};
// PLY 1.0 scalar types and their sized aliases (as written by plyfile and others).
constexpr TypeName kTypes[] = {
    {"char", "int8", Type::kInt8, 1},        {"uchar", "uint8", Type::kUint8, 1},
    {"short", "int16", Type::kInt16, 2},     {"ushort", "uint16", Type::kUint16, 2},
    {"int", "int32", Type::kInt32, 4},       {"uint", "uint32", Type::kUint32, 4},
    {"float", "float32", Type::kFloat32, 4}, {"double", "float64", Type::kFloat64, 8},
};

bool find_type(std::string_view name, Type& out) {
  for (const auto& t : kTypes) {
    if (name == t.name || name == t.alias) {
      out = t.type;
      return true;
    }
  }
  return false;
}

std::runtime_error error(const fs::path& path, const std::string& what) {
  return std::runtime_error(fmt::format("{}: {}", path.string(), what));
}

}  // namespace

int type_bytes(Type t) { return kTypes[static_cast<int>(t)].bytes; }
bool is_float(Type t) { return t == Type::kFloat32 || t == Type::kFloat64; }

std::vector<std::string_view> split_words(std::string_view line) {
  std::vector<std::string_view> words;
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    size_t j = i;
    while (j < line.size() && line[j] != ' ' && line[j] != '\t') ++j;
    if (j > i) words.push_back(line.substr(i, j - i));
    i = j;
  }
  return words;
}

Header read_header(std::istream& in, const fs::path& path) {
  Header h;
  std::string line;
  size_t consumed = 0;
  bool first = true, have_format = false, ended = false;
  int line_no = 0;
  while (true) {
    line.clear();
    bool got_newline = false;
    for (int c; (c = in.get()) != EOF;) {
      ++consumed;
      if (c == '\n') {
        got_newline = true;
        break;
      }
      line.push_back(static_cast<char>(c));
      if (consumed > kMaxHeaderBytes) break;
      // A binary file must not be scanned for a newline to its end just to say it is not a PLY.
      if (first && line.size() >= 64) break;
    }
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (first) {
      if (line != "ply" || !got_newline) {
        std::string shown = line.substr(0, 16);
        for (char& ch : shown) {
          if (static_cast<unsigned char>(ch) < 32 || static_cast<unsigned char>(ch) > 126) ch = '?';
        }
        throw error(path, fmt::format("not a PLY file: first line is '{}', expected 'ply'", shown));
      }
      first = false;
      continue;
    }
    if (consumed > kMaxHeaderBytes) {
      throw error(path, fmt::format("truncated header: no 'end_header' within the first {} bytes", kMaxHeaderBytes));
    }
    if (!got_newline && line != "end_header") {
      throw error(path, fmt::format("truncated header: no 'end_header' before the file ends at header line {} ('{}')",
                                    line_no, line.substr(0, 60)));
    }
    const auto words = split_words(line);
    if (words.empty()) continue;
    const std::string_view key = words[0];
    if (key == "end_header") {
      ended = true;
      break;
    }
    if (key == "comment" || key == "obj_info") continue;
    if (key == "format") {
      if (words.size() != 3)
        throw error(path, fmt::format("header line {}: malformed format line '{}'", line_no, line));
      if (words[1] == "ascii") {
        h.format = Format::kAscii;
      } else if (words[1] == "binary_little_endian") {
        h.format = Format::kBinaryLittle;
      } else if (words[1] == "binary_big_endian") {
        h.format = Format::kBinaryBig;
      } else {
        throw error(path,
                    fmt::format("unsupported format '{}', expected binary_little_endian, binary_big_endian or ascii",
                                words[1]));
      }
      if (words[2] != "1.0") {
        throw error(path, fmt::format("unsupported format version '{}', expected 1.0", words[2]));
      }
      have_format = true;
      continue;
    }
    if (key == "element") {
      if (words.size() != 3)
        throw error(path, fmt::format("header line {}: malformed element line '{}'", line_no, line));
      Element e;
      e.name = std::string(words[1]);
      const auto [p, ec] = std::from_chars(words[2].data(), words[2].data() + words[2].size(), e.count);
      if (ec != std::errc() || p != words[2].data() + words[2].size()) {
        throw error(path, fmt::format("element '{}': count '{}' is not a non-negative integer", e.name, words[2]));
      }
      h.elements.push_back(std::move(e));
      continue;
    }
    if (key == "property") {
      if (h.elements.empty()) throw error(path, fmt::format("header line {}: property before any element", line_no));
      Property prop;
      if (words.size() == 5 && words[1] == "list") {
        prop.is_list = true;
        prop.name = std::string(words[4]);
        if (!find_type(words[2], prop.count_type) || !find_type(words[3], prop.type)) {
          throw error(path, fmt::format("property '{}': unknown list types '{} {}'", prop.name, words[2], words[3]));
        }
      } else if (words.size() == 3) {
        prop.name = std::string(words[2]);
        if (!find_type(words[1], prop.type)) {
          throw error(path, fmt::format("property '{}': unknown type '{}'", prop.name, words[1]));
        }
      } else {
        throw error(path, fmt::format("header line {}: malformed property line '{}'", line_no, line));
      }
      h.elements.back().properties.push_back(std::move(prop));
      continue;
    }
    throw error(path, fmt::format("header line {}: unknown keyword '{}'", line_no, key));
  }
  if (!ended) throw error(path, "truncated header: no 'end_header'");
  if (!have_format) throw error(path, "header has no 'format' line");
  h.body_offset = consumed;
  h.lines = static_cast<size_t>(line_no);
  return h;
}

}  // namespace handsplat::io::ply
