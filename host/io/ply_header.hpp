// The PLY 1.0 header, read once for both PLY readers: 3DGS Gaussians (gaussian_ply.cpp) and triangle
// meshes (mesh_io.cpp). What each needs of the elements (a vertex element of scalars, a face list) each
// checks itself; this names the file and the header line of everything the format itself rules out.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <istream>
#include <string>
#include <string_view>
#include <vector>

namespace handsplat::io::ply {

enum class Format { kAscii, kBinaryLittle, kBinaryBig };

// PLY 1.0's scalar types, in the order of their names' table (char, uchar, ..., double).
enum class Type { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };
int type_bytes(Type t);
bool is_float(Type t);

struct Property {
  std::string name;
  Type type = Type::kFloat32;  // of the value, or of a list's entries
  bool is_list = false;
  Type count_type = Type::kUint8;  // of a list's length
};

struct Element {
  std::string name;
  uint64_t count = 0;
  std::vector<Property> properties;
};

struct Header {
  Format format = Format::kBinaryLittle;
  std::vector<Element> elements;
  size_t body_offset = 0;  // bytes from the start of the file to the first byte after end_header's newline
  size_t lines = 0;        // header lines, end_header included (ASCII bodies count their lines on from here)
};

// Reads up to and including the end_header line from `in`, which stands at the start of the file;
// throws std::runtime_error "<path>: <what>" for a file that is not a PLY, a truncated or oversized
// header, another format or version, a malformed line or an unknown keyword or type.
Header read_header(std::istream& in, const std::filesystem::path& path);

// The words of a header or ASCII body line, split at spaces and tabs.
std::vector<std::string_view> split_words(std::string_view line);

}  // namespace handsplat::io::ply
