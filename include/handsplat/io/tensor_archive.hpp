// Checkpoint container: named float32/float64/int64 tensors plus one JSON metadata object in one binary file,
// written atomically and validated completely on read, so a resumed run never starts from a torn checkpoint.
// Partners: host/io/tensor_archive.cpp, tests/io/test_tensor_archive.cpp; used by the trainer's checkpoints.
//
// File layout (version 1, all integers little-endian):
//   "HSPLATCK"                 8 bytes of magic
//   uint32 version             = 1
//   uint64 header_length       bytes of JSON that follow
//   header JSON                {"meta": <any>, "tensors": [{"name", "dtype", "count", "offset"}, ...]}
//                              dtype is "float32" | "float64" | "int64"; offset counts from the payload start;
//                              tensors are listed by name and packed back to back, so offset is the running sum
//   payload                    each tensor's raw little-endian elements, in the header's order
//   uint64 checksum            FNV-1a 64 over every byte before it (magic, version, header and payload)
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <variant>
#include <vector>

namespace handsplat::io {

// Named tensors (float32, float64, int64) plus one JSON metadata object, in one binary file. Tensors are flat;
// shapes, if the trainer needs them, live in the metadata.
class TensorArchive {
 public:
  static constexpr size_t npos = size_t(-1);

  // Stores (moves) the values under `name`, replacing any tensor of that name whatever its dtype.
  void put(const std::string& name, std::vector<float> values);
  void put(const std::string& name, std::vector<double> values);
  void put(const std::string& name, std::vector<int64_t> values);
  void set_meta(nlohmann::json meta);  // free-form metadata (config, iteration, stage); default: {}
  const nlohmann::json& meta() const;
  bool has(const std::string& name) const;
  // Throw std::runtime_error naming `source`, the tensor name, and what was expected (missing tensor, wrong
  // dtype, or a size different from `expected_size` when expected_size != npos).
  const std::vector<float>& floats(const std::string& name, size_t expected_size = npos) const;
  const std::vector<double>& doubles(const std::string& name, size_t expected_size = npos) const;
  const std::vector<int64_t>& ints(const std::string& name, size_t expected_size = npos) const;
  std::vector<std::string> names() const;  // sorted

  std::string source;  // file it was read from (for messages); empty for an archive built in memory

  // The index of each alternative is the tensor's dtype; the std::map keeps names sorted, which fixes the
  // file's tensor order and so makes equal archives give byte-identical files.
  using Tensor = std::variant<std::vector<float>, std::vector<double>, std::vector<int64_t>>;
  const std::map<std::string, Tensor>& tensors() const { return tensors_; }

 private:
  template <class T>
  const std::vector<T>& get(const std::string& name, size_t expected_size) const;

  std::map<std::string, Tensor> tensors_;
  nlohmann::json meta_ = nlohmann::json::object();
};

// "float32", "float64" or "int64": the dtype code written in the header and used in messages.
const char* tensor_dtype_name(const TensorArchive::Tensor& tensor);

// Written atomically through io::write_atomically (a reader sees the old file or the new one, never a mix),
// streaming each tensor to disk rather than assembling the file in memory.
void write_tensor_archive(const std::filesystem::path& path, const TensorArchive& archive);

// Validates everything before trusting it: magic, format version, header length, the header JSON's structure,
// every tensor's dtype code and byte count against the file size, packing (no gaps, overlaps or trailing
// bytes) and the checksum. Any problem throws std::runtime_error "<path>: <what was wrong>", e.g.
// "checkpoint.bin: truncated: tensor 'means' needs 1200 bytes at offset 88, file has 100". Non-finite floats
// are stored bit-exact; whether they are acceptable is the trainer's decision. Sets the result's `source`.
TensorArchive read_tensor_archive(const std::filesystem::path& path);

}  // namespace handsplat::io
