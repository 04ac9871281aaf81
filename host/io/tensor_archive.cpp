// Checkpoint container I/O: streams tensors through io::write_atomically on write; on read, validates the
// whole layout against the file size before reading any payload, then checks the FNV-1a checksum.
// Partners: include/handsplat/io/tensor_archive.hpp (format), tests/io/test_tensor_archive.cpp.
#include "handsplat/io/tensor_archive.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <bit>
#include <fstream>
#include <limits>
#include <set>
#include <stdexcept>
#include <string_view>
#include <type_traits>
#include <utility>

#include "handsplat/io/atomic_file.hpp"

namespace handsplat::io {
namespace {

namespace fs = std::filesystem;

// Payload bytes are the host's own; a big-endian host would need byte swaps that nothing here does.
static_assert(std::endian::native == std::endian::little, "tensor archive I/O assumes a little-endian host");

constexpr std::string_view kMagic = "HSPLATCK";
constexpr uint32_t kVersion = 1;
constexpr uint64_t kPreambleSize = 8 + 4 + 8;  // magic, version, header length
// Indexed like TensorArchive::Tensor's alternatives.
constexpr std::array<const char*, 3> kDtypeNames = {"float32", "float64", "int64"};
constexpr std::array<uint64_t, 3> kElementSizes = {4, 8, 8};

[[noreturn]] void fail(const std::string& source, const std::string& what) {
  throw std::runtime_error(fmt::format("{}: {}", source, what));
}

// FNV-1a 64 (http://www.isthe.com/chongo/tech/comp/fnv/): no dependency, and any single flipped byte changes
// it; it guards against torn or bit-rotted files, not against deliberate tampering.
class Fnv1a {
 public:
  void update(const void* data, size_t n) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (size_t i = 0; i < n; ++i) hash_ = (hash_ ^ p[i]) * 0x100000001b3ull;
  }
  uint64_t value() const { return hash_; }

 private:
  uint64_t hash_ = 0xcbf29ce484222325ull;
};

template <class T>
const char* dtype_name_of() {
  if constexpr (std::is_same_v<T, float>) return kDtypeNames[0];
  if constexpr (std::is_same_v<T, double>) return kDtypeNames[1];
  if constexpr (std::is_same_v<T, int64_t>) return kDtypeNames[2];
}

std::string listing(const std::map<std::string, TensorArchive::Tensor>& tensors) {
  // Enough names to spot a typo or a renamed tensor without flooding the message.
  constexpr size_t kMaxListed = 16;
  if (tensors.empty()) return "no tensors";
  std::string out;
  size_t listed = 0;
  for (const auto& entry : tensors) {
    if (listed == kMaxListed) return out + fmt::format(", ... ({} more)", tensors.size() - listed);
    out += (listed++ ? ", '" : "'") + entry.first + "'";
  }
  return out;
}

// Sequential reader that knows the file size, so every read is checked first and a short file is reported
// as "truncated" with what was wanted where, rather than as a generic read failure.
class Reader {
 public:
  Reader(const fs::path& path, uint64_t file_size)
      : path_(path.string()), in_(path, std::ios::binary), size_(file_size) {
    if (!in_) fail(path_, "cannot open for reading");
  }

  uint64_t pos() const { return pos_; }
  uint64_t size() const { return size_; }
  const std::string& path() const { return path_; }
  uint64_t checksum() const { return hash_.value(); }

  // Throws unless `n` more bytes are in the file at the current position (plus `at`, for a look-ahead).
  void require(uint64_t n, const std::string& what, uint64_t at = 0) const {
    const uint64_t where = pos_ + at;
    if (where > size_ || n > size_ - where) {
      fail(path_, fmt::format("truncated: {} needs {} bytes at offset {}, file has {}", what, n, where, size_));
    }
  }
  void read(void* dst, uint64_t n, bool hashed = true) {
    if (n == 0) return;
    in_.read(static_cast<char*>(dst), static_cast<std::streamsize>(n));
    if (!in_) fail(path_, fmt::format("read of {} bytes at offset {} failed (file changed while reading?)", n, pos_));
    if (hashed) hash_.update(dst, n);
    pos_ += n;
  }
  template <class T>
  T read_scalar(const std::string& what) {
    require(sizeof(T), what);
    T v;
    read(&v, sizeof(T));
    return v;
  }

 private:
  std::string path_;
  std::ifstream in_;
  uint64_t size_;
  uint64_t pos_ = 0;
  Fnv1a hash_;
};

// One row of the header's tensor table, checked.
struct Entry {
  std::string name;
  size_t dtype;
  uint64_t count;
  uint64_t bytes;
};

void read_magic(Reader& r) {
  std::string found(std::min<uint64_t>(kMagic.size(), r.size()), '\0');
  r.read(found.data(), found.size());
  // A proper prefix of the magic is a cut-off archive; anything else is some other file.
  if (std::string_view(found) != kMagic.substr(0, found.size())) {
    fail(r.path(), fmt::format("not a handsplat tensor archive: bad magic {:?}, expected {:?}", found, kMagic));
  }
  if (found.size() < kMagic.size()) {
    fail(r.path(), fmt::format("truncated: magic needs {} bytes at offset 0, file has {}", kMagic.size(), r.size()));
  }
}

nlohmann::json read_header(Reader& r) {
  const uint32_t version = r.read_scalar<uint32_t>("format version");
  if (version != kVersion) {
    fail(r.path(), fmt::format("unsupported format version {} (this build reads version {}{})", version, kVersion,
                               version > kVersion ? "; written by a newer handsplat?" : ""));
  }
  const uint64_t length = r.read_scalar<uint64_t>("header length");
  r.require(length, "header");
  std::string text(length, '\0');
  r.read(text.data(), length);
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    fail(r.path(), fmt::format("malformed header JSON at offset {}: {}", kPreambleSize, e.what()));
  }
}

// Checks the table's structure and packing and that every tensor, the checksum and nothing else fit in the
// file, all before any payload is read, so a bad multi-gigabyte checkpoint fails at once.
std::vector<Entry> check_table(const nlohmann::json& header, const Reader& r) {
  const auto bad = [&](const std::string& what) { fail(r.path(), "header: " + what); };
  if (!header.is_object()) bad(fmt::format("expected a JSON object, found {}", header.type_name()));
  if (!header.contains("meta")) bad("'meta' is missing");
  if (!header.contains("tensors") || !header["tensors"].is_array()) bad("'tensors' is missing or not an array");

  std::vector<Entry> entries;
  std::set<std::string> seen;
  uint64_t offset = 0;  // from the payload start; tensors are packed, so this is where the next one must be
  for (const nlohmann::json& t : header["tensors"]) {
    const std::string label = fmt::format("tensor #{}", entries.size());
    if (!t.is_object() || !t.contains("name") || !t["name"].is_string()) bad(label + " has no string 'name'");
    Entry e{t["name"].get<std::string>(), 0, 0, 0};
    const std::string tensor = fmt::format("tensor '{}'", e.name);
    if (!seen.insert(e.name).second) bad(fmt::format("duplicate {}", tensor));
    const std::string code = t.contains("dtype") && t["dtype"].is_string() ? t["dtype"].get<std::string>() : "";
    while (e.dtype < kDtypeNames.size() && code != kDtypeNames[e.dtype]) ++e.dtype;
    if (e.dtype == kDtypeNames.size()) {
      bad(fmt::format("{} has dtype code {}, expected \"float32\", \"float64\" or \"int64\"", tensor,
                      t.contains("dtype") ? t["dtype"].dump() : "(missing)"));
    }
    for (const char* key : {"count", "offset"}) {
      if (!t.contains(key) || !t[key].is_number_unsigned()) bad(fmt::format("{} has no unsigned '{}'", tensor, key));
    }
    e.count = t["count"].get<uint64_t>();
    if (e.count > std::numeric_limits<uint64_t>::max() / kElementSizes[e.dtype]) {
      bad(fmt::format("{} count {} is impossibly large", tensor, e.count));
    }
    e.bytes = e.count * kElementSizes[e.dtype];
    if (const uint64_t at = t["offset"].get<uint64_t>(); at != offset) {
      bad(fmt::format("{} offset {} expected {} (tensors are packed in header order)", tensor, at, offset));
    }
    r.require(e.bytes, tensor, offset);
    offset += e.bytes;
    entries.push_back(std::move(e));
  }
  r.require(sizeof(uint64_t), "checksum", offset);
  if (const uint64_t end = r.pos() + offset + sizeof(uint64_t); end != r.size()) {
    fail(r.path(), fmt::format("{} unexpected bytes after the checksum at offset {}", r.size() - end, end));
  }
  return entries;
}

template <class T>
std::vector<T> read_values(Reader& r, uint64_t count) {
  std::vector<T> values(count);
  r.read(values.data(), count * sizeof(T));
  return values;
}

}  // namespace

void TensorArchive::put(const std::string& name, std::vector<float> values) { tensors_[name] = std::move(values); }
void TensorArchive::put(const std::string& name, std::vector<double> values) { tensors_[name] = std::move(values); }
void TensorArchive::put(const std::string& name, std::vector<int64_t> values) { tensors_[name] = std::move(values); }
void TensorArchive::set_meta(nlohmann::json meta) { meta_ = std::move(meta); }
const nlohmann::json& TensorArchive::meta() const { return meta_; }
bool TensorArchive::has(const std::string& name) const { return tensors_.count(name) != 0; }

std::vector<std::string> TensorArchive::names() const {
  std::vector<std::string> out;
  out.reserve(tensors_.size());
  for (const auto& entry : tensors_) out.push_back(entry.first);
  return out;
}

template <class T>
const std::vector<T>& TensorArchive::get(const std::string& name, size_t expected_size) const {
  const std::string where = source.empty() ? "<in-memory archive>" : source;
  const std::string wanted =
      expected_size == npos ? dtype_name_of<T>() : fmt::format("{}[{}]", dtype_name_of<T>(), expected_size);
  const auto it = tensors_.find(name);
  if (it == tensors_.end()) {
    fail(where, fmt::format("missing tensor '{}' (expected {}); the archive has {}", name, wanted, listing(tensors_)));
  }
  const auto* values = std::get_if<std::vector<T>>(&it->second);
  if (values == nullptr) {
    fail(where, fmt::format("tensor '{}' is {}, expected {}", name, tensor_dtype_name(it->second), wanted));
  }
  if (expected_size != npos && values->size() != expected_size) {
    fail(where, fmt::format("tensor '{}' has {} values, expected {}", name, values->size(), expected_size));
  }
  return *values;
}

const std::vector<float>& TensorArchive::floats(const std::string& name, size_t expected_size) const {
  return get<float>(name, expected_size);
}
const std::vector<double>& TensorArchive::doubles(const std::string& name, size_t expected_size) const {
  return get<double>(name, expected_size);
}
const std::vector<int64_t>& TensorArchive::ints(const std::string& name, size_t expected_size) const {
  return get<int64_t>(name, expected_size);
}

const char* tensor_dtype_name(const TensorArchive::Tensor& tensor) { return kDtypeNames[tensor.index()]; }

void write_tensor_archive(const fs::path& path, const TensorArchive& archive) {
  nlohmann::json table = nlohmann::json::array();
  uint64_t offset = 0;
  for (const auto& [name, tensor] : archive.tensors()) {
    const uint64_t count = std::visit([](const auto& v) { return static_cast<uint64_t>(v.size()); }, tensor);
    nlohmann::json entry;
    entry["name"] = name;
    entry["dtype"] = tensor_dtype_name(tensor);
    entry["count"] = count;
    entry["offset"] = offset;
    table.push_back(std::move(entry));
    offset += count * kElementSizes[tensor.index()];
  }
  nlohmann::json header;
  header["meta"] = archive.meta();
  header["tensors"] = std::move(table);
  // Serialised before the file is touched, so metadata that cannot be JSON (invalid UTF-8) leaves the old
  // checkpoint in place.
  std::string text;
  try {
    text = header.dump();
  } catch (const nlohmann::json::exception& e) {
    fail(path.string(), fmt::format("metadata cannot be written as JSON: {}", e.what()));
  }

  write_atomically(path, [&](const fs::path& tmp) {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) fail(path.string(), fmt::format("cannot open temporary file {} for writing", tmp.string()));
    Fnv1a hash;
    const auto emit = [&](const void* data, uint64_t n) {
      if (n == 0) return;
      hash.update(data, n);
      out.write(static_cast<const char*>(data), static_cast<std::streamsize>(n));
    };
    const uint64_t length = text.size();
    emit(kMagic.data(), kMagic.size());
    emit(&kVersion, sizeof kVersion);
    emit(&length, sizeof length);
    emit(text.data(), length);
    for (const auto& entry : archive.tensors()) {
      std::visit([&](const auto& v) { emit(v.data(), v.size() * sizeof(v[0])); }, entry.second);
    }
    const uint64_t sum = hash.value();
    out.write(reinterpret_cast<const char*>(&sum), sizeof sum);
    out.close();
    if (!out) fail(path.string(), "write failed (disk full?)");
  });
}

TensorArchive read_tensor_archive(const fs::path& path) {
  std::error_code ec;
  const uint64_t file_size = fs::file_size(path, ec);
  if (ec) fail(path.string(), fmt::format("cannot read: {}", ec.message()));
  Reader r(path, file_size);
  read_magic(r);
  const nlohmann::json header = read_header(r);
  const std::vector<Entry> entries = check_table(header, r);

  TensorArchive archive;
  archive.source = path.string();
  archive.set_meta(header["meta"]);
  for (const Entry& e : entries) {
    switch (e.dtype) {
      case 0:
        archive.put(e.name, read_values<float>(r, e.count));
        break;
      case 1:
        archive.put(e.name, read_values<double>(r, e.count));
        break;
      default:
        archive.put(e.name, read_values<int64_t>(r, e.count));
        break;
    }
  }
  const uint64_t computed = r.checksum();
  uint64_t stored = 0;
  r.read(&stored, sizeof stored, /*hashed=*/false);
  if (stored != computed) {
    fail(r.path(),
         fmt::format("checksum mismatch: file says {:#018x}, contents give {:#018x} (corrupt file)", stored, computed));
  }
  return archive;
}

}  // namespace handsplat::io
