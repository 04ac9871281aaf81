// NumPy .npy reader and writer (format versions 1.0, 2.0 and 3.0 on read; 1.0 on write, 2.0 when the
// header needs it): little-endian float32/float64/int32/int64/uint8/bool, C or Fortran order on read.
// Implemented in host/io/npy.cpp; used by the hand model (models/hand_model.hpp) and the sequence I/O.
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace handsplat::io {

enum class NpyDtype { kFloat32, kFloat64, kInt32, kInt64, kUint8, kBool };

const char* npy_dtype_name(NpyDtype dtype);  // "float32", ...

// An array as read from disk. Data are always held in C (row-major) order: a Fortran-order file is
// transposed on read. Converters check that the values fit the requested type.
struct NpyArray {
  std::filesystem::path path;  // where it came from (for messages)
  std::vector<int64_t> shape;  // empty = scalar (one element)
  NpyDtype dtype = NpyDtype::kFloat64;
  std::vector<unsigned char> bytes;  // raw little-endian elements, C order

  int64_t size() const;              // product of shape (1 for a scalar)
  std::string shape_string() const;  // "(778, 3)"

  // Every element as double; throws if any is NaN/Inf and allow_nonfinite is false.
  std::vector<double> to_double(bool allow_nonfinite = false) const;
  std::vector<float> to_float(bool allow_nonfinite = false) const;
  // Integer types only (bool and uint8 included); float arrays throw (naming the file).
  std::vector<int64_t> to_int64() const;
  // Like to_int64 but throws if a value does not fit in int32.
  std::vector<int32_t> to_int32() const;

  // Throws "<file>: shape (a, b) expected (c, d)" unless shape matches; -1 in `expected` matches any
  // extent. `field` (e.g. "shapedirs") is put in the message when given.
  void require_shape(const std::vector<int64_t>& expected, const std::string& field = "") const;
};

// Throws std::runtime_error naming the file on any malformed, truncated, big-endian or unsupported
// input (object arrays, pickles, structured dtypes).
NpyArray read_npy(const std::filesystem::path& path);
NpyArray parse_npy(std::span<const unsigned char> file_bytes, const std::filesystem::path& name_for_errors);

// Writes atomically (temp file in the same folder, then rename). shape's product must equal
// data.size(). The double overload stores as `dtype` (kFloat64 or kFloat32).
void write_npy(const std::filesystem::path& path, const std::vector<int64_t>& shape, std::span<const double> data,
               NpyDtype dtype = NpyDtype::kFloat64);
void write_npy(const std::filesystem::path& path, const std::vector<int64_t>& shape, std::span<const float> data);
void write_npy(const std::filesystem::path& path, const std::vector<int64_t>& shape, std::span<const int32_t> data);
void write_npy(const std::filesystem::path& path, const std::vector<int64_t>& shape, std::span<const int64_t> data);
void write_npy(const std::filesystem::path& path, const std::vector<int64_t>& shape, std::span<const uint8_t> data);
// The bytes of a .npy file (what write_npy stores), for in-memory use and tests.
std::vector<unsigned char> encode_npy(const std::vector<int64_t>& shape, NpyDtype dtype,
                                      std::span<const unsigned char> raw_little_endian);

}  // namespace handsplat::io
