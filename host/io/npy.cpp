// NumPy .npy parsing and atomic writing (format spec: numpy.lib.format, "NEP 1"): magic, version,
// header length, a Python-literal dict {'descr', 'fortran_order', 'shape'}, then raw elements.
// Partners: include/handsplat/io/npy.hpp, tests/io/test_npy.cpp, host/models/hand_model_io.cpp.
#include "handsplat/io/npy.hpp"

#include <fmt/format.h>

#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <stdexcept>
#include <string_view>

#include "handsplat/io/atomic_file.hpp"

namespace handsplat::io {
namespace {

static_assert(std::endian::native == std::endian::little, "npy I/O assumes a little-endian host");

[[noreturn]] void fail(const std::filesystem::path& path, const std::string& what) {
  throw std::runtime_error(fmt::format("{}: {}", path.string(), what));
}

size_t element_size(NpyDtype d) {
  switch (d) {
    case NpyDtype::kFloat32:
      return 4;
    case NpyDtype::kFloat64:
      return 8;
    case NpyDtype::kInt32:
      return 4;
    case NpyDtype::kInt64:
      return 8;
    case NpyDtype::kUint8:
      return 1;
    case NpyDtype::kBool:
      return 1;
  }
  return 0;
}

const char* descr_of(NpyDtype d) {
  switch (d) {
    case NpyDtype::kFloat32:
      return "<f4";
    case NpyDtype::kFloat64:
      return "<f8";
    case NpyDtype::kInt32:
      return "<i4";
    case NpyDtype::kInt64:
      return "<i8";
    case NpyDtype::kUint8:
      return "|u1";
    case NpyDtype::kBool:
      return "|b1";
  }
  return "";
}

// Minimal reader for the header dict numpy writes: string keys, values that are strings, True/False or
// tuples of integers. Anything else (structured dtypes are lists) is rejected as unsupported.
struct HeaderParser {
  const std::string& s;
  const std::filesystem::path& path;
  size_t i = 0;

  void skip_ws() {
    while (i < s.size() && (s[i] == ' ' || s[i] == '\t' || s[i] == '\n' || s[i] == '\r')) ++i;
  }
  bool eat(char c) {
    skip_ws();
    if (i < s.size() && s[i] == c) {
      ++i;
      return true;
    }
    return false;
  }
  void expect(char c) {
    if (!eat(c)) fail(path, fmt::format("malformed npy header {:?}: expected '{}' at offset {}", s, c, i));
  }
  std::string string_literal() {
    skip_ws();
    if (i >= s.size() || (s[i] != '\'' && s[i] != '"'))
      fail(path, fmt::format("malformed npy header {:?}: expected a string at offset {}", s, i));
    const char q = s[i++];
    const size_t start = i;
    while (i < s.size() && s[i] != q) ++i;
    if (i >= s.size()) fail(path, fmt::format("malformed npy header {:?}: unterminated string", s));
    return s.substr(start, i++ - start);
  }
  bool boolean() {
    skip_ws();
    if (s.compare(i, 4, "True") == 0) {
      i += 4;
      return true;
    }
    if (s.compare(i, 5, "False") == 0) {
      i += 5;
      return false;
    }
    fail(path, fmt::format("malformed npy header {:?}: fortran_order is not True/False", s));
  }
  std::vector<int64_t> shape_tuple() {
    expect('(');
    std::vector<int64_t> shape;
    while (!eat(')')) {
      skip_ws();
      size_t start = i;
      while (i < s.size() && s[i] >= '0' && s[i] <= '9') ++i;
      if (start == i || i - start > 15)
        fail(path, fmt::format("malformed npy header {:?}: shape entry is not a non-negative integer", s));
      shape.push_back(std::stoll(s.substr(start, i - start)));
      skip_ws();
      if (i < s.size() && s[i] == 'L') ++i;  // Python 2 longs
      if (!eat(',')) {
        expect(')');
        break;
      }
    }
    return shape;
  }
};

NpyDtype parse_descr(const std::string& d, const std::filesystem::path& path) {
  if (d.size() == 3) {
    const char order = d[0];
    const std::string t = d.substr(1);
    const bool single_byte = t == "u1" || t == "b1" || t == "i1";
    if (order == '>' && !single_byte)
      fail(path, fmt::format("big-endian dtype '{}' is not supported (expected little-endian, e.g. '<f4')", d));
    if (order == '<' || order == '|' || order == '=') {
      if (t == "f4") return NpyDtype::kFloat32;
      if (t == "f8") return NpyDtype::kFloat64;
      if (t == "i4") return NpyDtype::kInt32;
      if (t == "i8") return NpyDtype::kInt64;
      if (t == "u1") return NpyDtype::kUint8;
      if (t == "b1") return NpyDtype::kBool;
    }
  }
  fail(path, fmt::format("unsupported dtype '{}' (expected one of <f4, <f8, <i4, <i8, |u1, |b1)", d));
}

template <class T>
T load_le(const unsigned char* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}

// Fortran order stores the first index fastest; permute to C order.
std::vector<unsigned char> fortran_to_c(const std::vector<unsigned char>& in, const std::vector<int64_t>& shape,
                                        size_t esize) {
  const size_t n = in.size() / esize;
  std::vector<unsigned char> out(in.size());
  const size_t rank = shape.size();
  std::vector<int64_t> idx(rank, 0);
  for (size_t f = 0; f < n; ++f) {
    // idx is the multi-index of Fortran element f; its C offset is row-major.
    size_t c = 0;
    for (size_t d = 0; d < rank; ++d) c = c * static_cast<size_t>(shape[d]) + static_cast<size_t>(idx[d]);
    std::memcpy(&out[c * esize], &in[f * esize], esize);
    for (size_t d = 0; d < rank; ++d) {
      if (++idx[d] < shape[d]) break;
      idx[d] = 0;
    }
  }
  return out;
}

void write_atomic(const std::filesystem::path& path, const std::vector<unsigned char>& bytes) {
  write_file_atomically(path, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
}

int64_t checked_product(const std::vector<int64_t>& shape, const std::filesystem::path& path) {
  int64_t n = 1;
  for (int64_t e : shape) {
    if (e < 0) fail(path, "negative extent in shape");
    if (e != 0 && n > std::numeric_limits<int64_t>::max() / 16 / e) fail(path, "shape is too large");
    n *= e;
  }
  return n;
}

template <class T>
void write_typed(const std::filesystem::path& path, const std::vector<int64_t>& shape, std::span<const T> data,
                 NpyDtype dtype) {
  const int64_t n = checked_product(shape, path);
  if (n != static_cast<int64_t>(data.size()))
    fail(path, fmt::format("write_npy: shape has {} elements but {} values were given", n, data.size()));
  const auto* raw = reinterpret_cast<const unsigned char*>(data.data());
  write_atomic(path, encode_npy(shape, dtype, std::span<const unsigned char>(raw, data.size() * sizeof(T))));
}

}  // namespace

const char* npy_dtype_name(NpyDtype dtype) {
  switch (dtype) {
    case NpyDtype::kFloat32:
      return "float32";
    case NpyDtype::kFloat64:
      return "float64";
    case NpyDtype::kInt32:
      return "int32";
    case NpyDtype::kInt64:
      return "int64";
    case NpyDtype::kUint8:
      return "uint8";
    case NpyDtype::kBool:
      return "bool";
  }
  return "?";
}

int64_t NpyArray::size() const {
  int64_t n = 1;
  for (int64_t e : shape) n *= e;
  return n;
}

std::string NpyArray::shape_string() const {
  std::string s = "(";
  for (size_t i = 0; i < shape.size(); ++i) s += fmt::format("{}{}", i ? ", " : "", shape[i]);
  if (shape.size() == 1) s += ",";
  return s + ")";
}

void NpyArray::require_shape(const std::vector<int64_t>& expected, const std::string& field) const {
  bool ok = expected.size() == shape.size();
  for (size_t i = 0; ok && i < expected.size(); ++i) ok = expected[i] < 0 || expected[i] == shape[i];
  if (ok) return;
  std::string want = "(";
  for (size_t i = 0; i < expected.size(); ++i)
    want += (i ? ", " : "") + (expected[i] < 0 ? std::string("any") : std::to_string(expected[i]));
  if (expected.size() == 1) want += ",";
  want += ")";
  fail(path, fmt::format("{}shape {} expected {}", field.empty() ? "" : field + ": ", shape_string(), want));
}

std::vector<double> NpyArray::to_double(bool allow_nonfinite) const {
  const int64_t n = size();
  std::vector<double> out(static_cast<size_t>(n));
  const unsigned char* p = bytes.data();
  for (int64_t i = 0; i < n; ++i) {
    double v = 0;
    switch (dtype) {
      case NpyDtype::kFloat32:
        v = load_le<float>(p + 4 * i);
        break;
      case NpyDtype::kFloat64:
        v = load_le<double>(p + 8 * i);
        break;
      case NpyDtype::kInt32:
        v = load_le<int32_t>(p + 4 * i);
        break;
      case NpyDtype::kInt64:
        v = static_cast<double>(load_le<int64_t>(p + 8 * i));
        break;
      case NpyDtype::kUint8:
        v = p[i];
        break;
      case NpyDtype::kBool:
        v = p[i] ? 1.0 : 0.0;
        break;
    }
    if (!allow_nonfinite && !std::isfinite(v))
      fail(path, fmt::format("element {} of {} is {} (expected finite values)", i, shape_string(), v));
    out[static_cast<size_t>(i)] = v;
  }
  return out;
}

std::vector<float> NpyArray::to_float(bool allow_nonfinite) const {
  const std::vector<double> d = to_double(allow_nonfinite);
  return std::vector<float>(d.begin(), d.end());
}

std::vector<int64_t> NpyArray::to_int64() const {
  const int64_t n = size();
  std::vector<int64_t> out(static_cast<size_t>(n));
  const unsigned char* p = bytes.data();
  for (int64_t i = 0; i < n; ++i) {
    switch (dtype) {
      case NpyDtype::kInt32:
        out[i] = load_le<int32_t>(p + 4 * i);
        break;
      case NpyDtype::kInt64:
        out[i] = load_le<int64_t>(p + 8 * i);
        break;
      case NpyDtype::kUint8:
        out[i] = p[i];
        break;
      case NpyDtype::kBool:
        out[i] = p[i] ? 1 : 0;
        break;
      default:
        fail(path,
             fmt::format("dtype {} expected an integer dtype (int32, int64, uint8, bool)", npy_dtype_name(dtype)));
    }
  }
  return out;
}

std::vector<int32_t> NpyArray::to_int32() const {
  const std::vector<int64_t> v = to_int64();
  std::vector<int32_t> out(v.size());
  for (size_t i = 0; i < v.size(); ++i) {
    if (v[i] < std::numeric_limits<int32_t>::min() || v[i] > std::numeric_limits<int32_t>::max())
      fail(path, fmt::format("element {} = {} does not fit in int32", i, v[i]));
    out[i] = static_cast<int32_t>(v[i]);
  }
  return out;
}

NpyArray parse_npy(std::span<const unsigned char> b, const std::filesystem::path& path) {
  static const unsigned char kMagic[6] = {0x93, 'N', 'U', 'M', 'P', 'Y'};
  if (b.size() < 10 || std::memcmp(b.data(), kMagic, 6) != 0) fail(path, "not a .npy file (missing \\x93NUMPY magic)");
  const int major = b[6];
  size_t header_len = 0, offset = 0;
  if (major == 1) {
    header_len = b[8] | (static_cast<size_t>(b[9]) << 8);
    offset = 10;
  } else if (major == 2 || major == 3) {
    if (b.size() < 12) fail(path, "truncated .npy header");
    header_len = b[8] | (static_cast<size_t>(b[9]) << 8) | (static_cast<size_t>(b[10]) << 16) |
                 (static_cast<size_t>(b[11]) << 24);
    offset = 12;
  } else {
    fail(path, fmt::format("unsupported .npy format version {}.{} (expected 1.0, 2.0 or 3.0)", major, b[7]));
  }
  if (b.size() < offset + header_len) fail(path, "truncated .npy header");
  const std::string header(reinterpret_cast<const char*>(b.data() + offset), header_len);

  HeaderParser hp{header, path};
  hp.expect('{');
  std::string descr;
  bool have_descr = false, have_order = false, have_shape = false, fortran = false;
  std::vector<int64_t> shape;
  while (!hp.eat('}')) {
    const std::string key = hp.string_literal();
    hp.expect(':');
    if (key == "descr") {
      hp.skip_ws();
      if (hp.i < header.size() && header[hp.i] == '[')
        fail(path, "structured dtypes are not supported (expected a plain numeric array)");
      descr = hp.string_literal();
      have_descr = true;
    } else if (key == "fortran_order") {
      fortran = hp.boolean();
      have_order = true;
    } else if (key == "shape") {
      shape = hp.shape_tuple();
      have_shape = true;
    } else {
      fail(path, fmt::format("unexpected key '{}' in npy header", key));
    }
    if (!hp.eat(',')) {
      hp.expect('}');
      break;
    }
  }
  if (!have_descr || !have_order || !have_shape)
    fail(path, fmt::format("npy header {:?} lacks one of 'descr', 'fortran_order', 'shape'", header));
  if (descr == "|O" || descr == "O")
    fail(path, "object arrays (pickles) are not supported (expected a plain numeric array)");

  NpyArray a;
  a.path = path;
  a.shape = shape;
  a.dtype = parse_descr(descr, path);
  const int64_t n = checked_product(shape, path);
  const size_t esize = element_size(a.dtype);
  const size_t nbytes = static_cast<size_t>(n) * esize;
  const size_t data_begin = offset + header_len;
  if (b.size() - data_begin < nbytes)
    fail(path, fmt::format("truncated data: shape {} of {} needs {} bytes, file has {}", a.shape_string(),
                           npy_dtype_name(a.dtype), nbytes, b.size() - data_begin));
  if (b.size() - data_begin > nbytes)
    fail(path,
         fmt::format("{} trailing bytes after the data of shape {}", b.size() - data_begin - nbytes, a.shape_string()));
  a.bytes.assign(b.begin() + static_cast<std::ptrdiff_t>(data_begin), b.end());
  if (fortran && shape.size() > 1) a.bytes = fortran_to_c(a.bytes, shape, esize);
  return a;
}

NpyArray read_npy(const std::filesystem::path& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) fail(path, "cannot open (file missing or unreadable)");
  std::vector<unsigned char> bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  if (f.bad()) fail(path, "read error");
  return parse_npy(bytes, path);
}

std::vector<unsigned char> encode_npy(const std::vector<int64_t>& shape, NpyDtype dtype,
                                      std::span<const unsigned char> raw) {
  std::string shape_s = "(";
  for (size_t i = 0; i < shape.size(); ++i) shape_s += fmt::format("{}{}", i ? ", " : "", shape[i]);
  if (shape.size() == 1) shape_s += ",";
  shape_s += ")";
  std::string header =
      fmt::format("{{'descr': '{}', 'fortran_order': False, 'shape': {}, }}", descr_of(dtype), shape_s);
  // Pad with spaces so the data starts on a 64-byte boundary, ending in '\n' (as numpy does).
  const bool v2 = header.size() + 1 + 10 > 65535;
  const size_t prefix = v2 ? 12 : 10;
  const size_t total = (prefix + header.size() + 1 + 63) / 64 * 64;
  header.append(total - prefix - header.size() - 1, ' ');
  header.push_back('\n');
  // Filled by offset (not by insert) so that GCC 12 does not see a phantom overflow in vector::insert.
  std::vector<unsigned char> out(prefix + header.size() + raw.size());
  static const unsigned char kMagic[6] = {0x93, 'N', 'U', 'M', 'P', 'Y'};
  std::memcpy(out.data(), kMagic, 6);
  out[6] = v2 ? 2 : 1;
  out[7] = 0;
  const size_t hl = header.size();
  for (size_t i = 0; i < prefix - 8; ++i) out[8 + i] = static_cast<unsigned char>((hl >> (8 * i)) & 0xff);
  std::memcpy(out.data() + prefix, header.data(), header.size());
  if (!raw.empty()) std::memcpy(out.data() + prefix + header.size(), raw.data(), raw.size());
  return out;
}

void write_npy(const std::filesystem::path& path, const std::vector<int64_t>& shape, std::span<const double> data,
               NpyDtype dtype) {
  if (dtype == NpyDtype::kFloat64) return write_typed(path, shape, data, dtype);
  if (dtype != NpyDtype::kFloat32)
    fail(path,
         fmt::format("write_npy: double data can be stored as float64 or float32, not {}", npy_dtype_name(dtype)));
  std::vector<float> f(data.begin(), data.end());
  write_typed(path, shape, std::span<const float>(f), NpyDtype::kFloat32);
}
void write_npy(const std::filesystem::path& path, const std::vector<int64_t>& shape, std::span<const float> data) {
  write_typed(path, shape, data, NpyDtype::kFloat32);
}
void write_npy(const std::filesystem::path& path, const std::vector<int64_t>& shape, std::span<const int32_t> data) {
  write_typed(path, shape, data, NpyDtype::kInt32);
}
void write_npy(const std::filesystem::path& path, const std::vector<int64_t>& shape, std::span<const int64_t> data) {
  write_typed(path, shape, data, NpyDtype::kInt64);
}
void write_npy(const std::filesystem::path& path, const std::vector<int64_t>& shape, std::span<const uint8_t> data) {
  write_typed(path, shape, data, NpyDtype::kUint8);
}

}  // namespace handsplat::io
