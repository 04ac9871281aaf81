// Tests for the checkpoint container (host/io/tensor_archive.cpp): bit-exact round trips of every dtype and of
// the metadata, the documented message for each kind of damage (bad magic, future version, every truncation
// point, a flipped byte, a malformed header table) and for each accessor misuse, and atomic replacement.
#include <gtest/gtest.h>
#include <unistd.h>

#include <bit>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "handsplat/io/tensor_archive.hpp"
#include "support/error_of.hpp"
#include "support/temp_dir.hpp"

namespace handsplat::test {
namespace {

namespace fs = std::filesystem;
using io::TensorArchive;

constexpr uint64_t kHeaderStart = 20;  // magic (8) + version (4) + header length (8)

std::string read_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}
void write_bytes(const fs::path& p, const std::string& bytes) {
  std::ofstream(p, std::ios::binary | std::ios::trunc) << bytes;
}
template <class T>
T load(const std::string& bytes, size_t at) {
  T v;
  std::memcpy(&v, bytes.data() + at, sizeof v);
  return v;
}
template <class T>
void store(std::string& bytes, size_t at, T v) {
  std::memcpy(bytes.data() + at, &v, sizeof v);
}
uint64_t payload_start(const std::string& bytes) { return kHeaderStart + load<uint64_t>(bytes, 12); }

// Written from the format description in the header, independently of the implementation, so a test can build
// files whose checksum is right but whose table is wrong (the structural checks must catch those on their own).
uint64_t fnv1a(const std::string& bytes) {
  uint64_t h = 0xcbf29ce484222325ull;
  for (unsigned char c : bytes) h = (h ^ c) * 0x100000001b3ull;
  return h;
}
std::string compose(const std::string& header, const std::string& payload, uint32_t version = 1) {
  std::string out = "HSPLATCK" + std::string(12, '\0') + header + payload;
  store(out, 8, version);
  store(out, 12, static_cast<uint64_t>(header.size()));
  const uint64_t sum = fnv1a(out);
  out.append(reinterpret_cast<const char*>(&sum), sizeof sum);
  return out;
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

class TensorArchiveTest : public ::testing::Test {
 protected:
  void SetUp() override {
    tmp_.emplace(TempDir::for_current_test("tensor-archive"));
    dir_ = tmp_->path();
    path_ = dir_ / "checkpoint.bin";
  }

  std::vector<std::string> entries() const {
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(dir_)) names.push_back(e.path().filename().string());
    return names;
  }
  // A small checkpoint shaped like the trainer's: every dtype, an empty tensor of each, and metadata.
  static TensorArchive sample() {
    TensorArchive a;
    a.put("means", std::vector<float>{0.5f, -1.25f, 3.0f, 1e-7f, 2.5e8f, -0.0f});
    a.put("scales", std::vector<double>{0.1, -2.0 / 3.0, 1e300, 5e-324});
    a.put("ids", std::vector<int64_t>{0, -1, std::numeric_limits<int64_t>::max()});
    a.put("empty_f", std::vector<float>{});
    a.put("empty_d", std::vector<double>{});
    a.put("empty_i", std::vector<int64_t>{});
    a.set_meta({{"iteration", 1200}, {"stage", "refine"}, {"config", {{"lr", 1.6e-4}, {"sh_degree", 3}}}});
    return a;
  }
  std::string read_error() const {
    return error_of([&] { (void)io::read_tensor_archive(path_); });
  }

  std::optional<TempDir> tmp_;  // removed with the fixture
  fs::path dir_;
  fs::path path_;
};

TEST_F(TensorArchiveTest, RoundTripsAllDtypesIncludingEmptyTensors) {
  const TensorArchive want = sample();
  io::write_tensor_archive(path_, want);
  const TensorArchive got = io::read_tensor_archive(path_);
  EXPECT_EQ(got.source, path_.string());
  EXPECT_EQ(got.names(), (std::vector<std::string>{"empty_d", "empty_f", "empty_i", "ids", "means", "scales"}));
  EXPECT_EQ(got.floats("means", 6), want.floats("means"));
  EXPECT_EQ(got.doubles("scales", 4), want.doubles("scales"));
  EXPECT_EQ(got.ints("ids", 3), want.ints("ids"));
  EXPECT_TRUE(got.floats("empty_f", 0).empty());
  EXPECT_TRUE(got.doubles("empty_d", 0).empty());
  EXPECT_TRUE(got.ints("empty_i", 0).empty());
  EXPECT_TRUE(got.has("means"));
  EXPECT_FALSE(got.has("Means"));
  EXPECT_EQ(got.meta(), want.meta());
}

TEST_F(TensorArchiveTest, NonFiniteAndDenormalValuesComeBackBitExact) {
  // NaNs with payloads and signs, a signalling NaN, infinities, signed zero and denormals: a checkpoint must
  // restore exactly what the optimiser held, whatever the trainer later decides about non-finite values.
  const std::vector<uint32_t> float_bits = {0x7fc00000u, 0x7fc00123u, 0xffc00000u, 0x7f800001u,
                                            0x7f800000u, 0xff800000u, 0x80000000u, 0x00000001u,
                                            0x007fffffu, 0x00800000u, 0x7f7fffffu, 0xff7fffffu};
  const std::vector<uint64_t> double_bits = {0x7ff8000000000000ull, 0x7ff8000000abcdefull, 0xfff8000000000000ull,
                                             0x7ff0000000000001ull, 0x7ff0000000000000ull, 0xfff0000000000000ull,
                                             0x8000000000000000ull, 0x0000000000000001ull, 0x000fffffffffffffull,
                                             0x3fb999999999999aull};
  std::vector<float> floats;
  for (uint32_t b : float_bits) floats.push_back(std::bit_cast<float>(b));
  std::vector<double> doubles;
  for (uint64_t b : double_bits) doubles.push_back(std::bit_cast<double>(b));
  const std::vector<int64_t> ints = {std::numeric_limits<int64_t>::min(), std::numeric_limits<int64_t>::max(), -1};
  TensorArchive a;
  a.put("f", floats);
  a.put("d", doubles);
  a.put("i", ints);
  io::write_tensor_archive(path_, a);
  const TensorArchive got = io::read_tensor_archive(path_);
  const auto& f = got.floats("f", float_bits.size());
  for (size_t i = 0; i < f.size(); ++i) {
    EXPECT_EQ(std::bit_cast<uint32_t>(f[i]), float_bits[i]) << "float index " << i;
  }
  const auto& d = got.doubles("d", double_bits.size());
  for (size_t i = 0; i < d.size(); ++i) {
    EXPECT_EQ(std::bit_cast<uint64_t>(d[i]), double_bits[i]) << "double index " << i;
  }
  EXPECT_EQ(got.ints("i"), ints);
}

TEST_F(TensorArchiveTest, MetadataRoundTripsExactly) {
  TensorArchive a;
  a.set_meta({{"iteration", int64_t{9007199254740993}},  // 2^53 + 1: must not pass through a double
              {"offset", -42},
              {"lr", 0.1},
              {"tiny", 4.9e-324},
              {"stage", "densify \u00e9\u6f22"},
              {"flags", {true, false, nullptr}},
              {"config", {{"schedule", {{"steps", {100, 200, 300}}, {"gamma", 0.5}}}}}});
  io::write_tensor_archive(path_, a);
  const TensorArchive got = io::read_tensor_archive(path_);
  EXPECT_EQ(got.meta(), a.meta());
  EXPECT_EQ(got.meta()["iteration"].get<int64_t>(), int64_t{9007199254740993});
  EXPECT_EQ(std::bit_cast<uint64_t>(got.meta()["lr"].get<double>()), std::bit_cast<uint64_t>(0.1));
  EXPECT_TRUE(got.names().empty());
}

TEST_F(TensorArchiveTest, DefaultMetadataIsAnEmptyObject) {
  io::write_tensor_archive(path_, TensorArchive{});
  const TensorArchive got = io::read_tensor_archive(path_);
  EXPECT_EQ(got.meta(), nlohmann::json::object());
  EXPECT_TRUE(got.names().empty());
}

TEST_F(TensorArchiveTest, EqualArchivesGiveIdenticalBytesWhateverThePutOrder) {
  TensorArchive a;
  a.put("b", std::vector<float>{1, 2});
  a.put("a", std::vector<int64_t>{3});
  TensorArchive b;
  b.put("a", std::vector<int64_t>{3});
  b.put("b", std::vector<float>{1, 2});
  io::write_tensor_archive(dir_ / "a.bin", a);
  io::write_tensor_archive(dir_ / "b.bin", b);
  EXPECT_EQ(read_bytes(dir_ / "a.bin"), read_bytes(dir_ / "b.bin"));
}

TEST_F(TensorArchiveTest, PutReplacesATensorWhateverItsDtype) {
  TensorArchive a;
  a.put("x", std::vector<float>{1, 2, 3});
  a.put("x", std::vector<int64_t>{7});
  EXPECT_EQ(a.names(), std::vector<std::string>{"x"});
  EXPECT_EQ(a.ints("x", 1), std::vector<int64_t>{7});
}

TEST_F(TensorArchiveTest, WrongMagicIsRejected) {
  io::write_tensor_archive(path_, sample());
  std::string bytes = read_bytes(path_);
  bytes[3] = 'X';
  write_bytes(path_, bytes);
  EXPECT_EQ(read_error(),
            path_.string() + ": not a handsplat tensor archive: bad magic \"HSPXATCK\", expected \"HSPLATCK\"");
  write_bytes(path_, "{}\n");  // some other file, even one shorter than the magic's 8 bytes
  EXPECT_TRUE(contains(read_error(), path_.string() + ": not a handsplat tensor archive: bad magic")) << read_error();
}

TEST_F(TensorArchiveTest, FutureVersionIsRejected) {
  io::write_tensor_archive(path_, sample());
  std::string bytes = read_bytes(path_);
  store(bytes, 8, uint32_t{2});
  write_bytes(path_, bytes);
  EXPECT_EQ(
      read_error(),
      path_.string() + ": unsupported format version 2 (this build reads version 1; written by a newer handsplat?)");
}

TEST_F(TensorArchiveTest, EveryTruncationSaysTruncated) {
  // A crash mid-copy or a full disk can cut a file anywhere; every prefix must say so rather than read garbage.
  io::write_tensor_archive(path_, sample());
  const std::string full = read_bytes(path_);
  for (size_t cut = 0; cut < full.size(); ++cut) {
    write_bytes(path_, full.substr(0, cut));
    const std::string what = read_error();
    ASSERT_EQ(what.rfind(path_.string() + ": truncated: ", 0), 0u) << "cut at " << cut << ": " << what;
  }
}

TEST_F(TensorArchiveTest, TruncationMessagesSayWhatIsMissingWhere) {
  io::write_tensor_archive(path_, sample());
  const std::string full = read_bytes(path_);
  const uint64_t payload = payload_start(full);
  const std::string file = path_.string();
  const auto cut_to = [&](uint64_t n) {
    write_bytes(path_, full.substr(0, n));
    return read_error();
  };
  EXPECT_EQ(cut_to(0), file + ": truncated: magic needs 8 bytes at offset 0, file has 0");
  EXPECT_EQ(cut_to(5), file + ": truncated: magic needs 8 bytes at offset 0, file has 5");
  EXPECT_EQ(cut_to(10), file + ": truncated: format version needs 4 bytes at offset 8, file has 10");
  EXPECT_EQ(cut_to(15), file + ": truncated: header length needs 8 bytes at offset 12, file has 15");
  const uint64_t header_length = payload - kHeaderStart;
  EXPECT_EQ(cut_to(kHeaderStart + 7),
            file + ": truncated: header needs " + std::to_string(header_length) + " bytes at offset 20, file has 27");
  // Sorted order puts the three empty tensors first, then 'ids' (3 x int64), 'means' (6 x float32).
  EXPECT_EQ(cut_to(payload + 3), file + ": truncated: tensor 'ids' needs 24 bytes at offset " +
                                     std::to_string(payload) + ", file has " + std::to_string(payload + 3));
  EXPECT_EQ(cut_to(payload + 30), file + ": truncated: tensor 'means' needs 24 bytes at offset " +
                                      std::to_string(payload + 24) + ", file has " + std::to_string(payload + 30));
  EXPECT_EQ(cut_to(full.size() - 8), file + ": truncated: checksum needs 8 bytes at offset " +
                                         std::to_string(full.size() - 8) + ", file has " +
                                         std::to_string(full.size() - 8));
}

TEST_F(TensorArchiveTest, FlippedBytesFailTheChecksum) {
  io::write_tensor_archive(path_, sample());
  const std::string full = read_bytes(path_);
  const uint64_t payload = payload_start(full);
  const std::string stage_at = "\"refine\"";
  const size_t in_meta = full.find(stage_at);
  ASSERT_NE(in_meta, std::string::npos);
  // A payload byte, a metadata letter that keeps the JSON valid, and the stored checksum itself.
  for (const size_t at : {size_t(payload + 1), in_meta + 2, full.size() - 1}) {
    std::string bytes = full;
    bytes[at] = static_cast<char>(bytes[at] ^ 0x10);
    write_bytes(path_, bytes);
    const std::string what = read_error();
    EXPECT_EQ(what.rfind(path_.string() + ": checksum mismatch: file says 0x", 0), 0u)
        << "flip at " << at << ": " << what;
    EXPECT_TRUE(contains(what, "(corrupt file)")) << what;
  }
}

TEST_F(TensorArchiveTest, MalformedHeaderTablesAreRejectedBeforeTheChecksum) {
  // Each file carries a correct checksum, so only the structural checks can catch these.
  const std::string file = path_.string();
  const std::string four_floats(16, '\0');
  const auto error_for = [&](const std::string& header, const std::string& payload) {
    write_bytes(path_, compose(header, payload));
    return read_error();
  };
  EXPECT_EQ(error_for(R"({"meta":{},"tensors":[{"name":"x","dtype":"float16","count":4,"offset":0}]})", four_floats),
            file + ": header: tensor 'x' has dtype code \"float16\", expected \"float32\", \"float64\" or \"int64\"");
  EXPECT_EQ(error_for(R"({"meta":{},"tensors":[{"name":"x","dtype":7,"count":4,"offset":0}]})", four_floats),
            file + ": header: tensor 'x' has dtype code 7, expected \"float32\", \"float64\" or \"int64\"");
  {
    const std::string header = R"({"meta":{},"tensors":[{"name":"x","dtype":"float32","count":1000,"offset":0}]})";
    const uint64_t start = kHeaderStart + header.size();
    EXPECT_EQ(error_for(header, four_floats), file + ": truncated: tensor 'x' needs 4000 bytes at offset " +
                                                  std::to_string(start) + ", file has " +
                                                  std::to_string(start + 16 + 8));
  }
  EXPECT_EQ(error_for(R"({"meta":{},"tensors":[{"name":"x","dtype":"int64","count":4611686018427387904,"offset":0}]})",
                      four_floats),
            file + ": header: tensor 'x' count 4611686018427387904 is impossibly large");
  EXPECT_EQ(error_for(R"({"meta":{},"tensors":[{"name":"x","dtype":"float32","count":2,"offset":0},)"
                      R"({"name":"y","dtype":"float32","count":2,"offset":4}]})",
                      four_floats),
            file + ": header: tensor 'y' offset 4 expected 8 (tensors are packed in header order)");
  EXPECT_EQ(error_for(R"({"meta":{},"tensors":[{"name":"x","dtype":"float32","count":2,"offset":0},)"
                      R"({"name":"x","dtype":"float32","count":2,"offset":8}]})",
                      four_floats),
            file + ": header: duplicate tensor 'x'");
  EXPECT_EQ(error_for(R"({"meta":{},"tensors":[{"name":"x","dtype":"float32","count":-4,"offset":0}]})", four_floats),
            file + ": header: tensor 'x' has no unsigned 'count'");
  EXPECT_EQ(error_for(R"({"meta":{},"tensors":[{"dtype":"float32","count":4,"offset":0}]})", four_floats),
            file + ": header: tensor #0 has no string 'name'");
  EXPECT_EQ(error_for(R"({"meta":{}})", ""), file + ": header: 'tensors' is missing or not an array");
  EXPECT_EQ(error_for(R"({"tensors":[]})", ""), file + ": header: 'meta' is missing");
  EXPECT_EQ(error_for(R"([1, 2])", ""), file + ": header: expected a JSON object, found array");
  EXPECT_TRUE(contains(error_for(R"({"meta":{},"tensors":[)", ""), file + ": malformed header JSON at offset 20: "))
      << error_for(R"({"meta":{},"tensors":[)", "");
  {
    // Two floats declared, four stored: the checksum is expected 8 bytes earlier than the file ends.
    const std::string header = R"({"meta":{},"tensors":[{"name":"x","dtype":"float32","count":2,"offset":0}]})";
    EXPECT_EQ(error_for(header, four_floats), file + ": 8 unexpected bytes after the checksum at offset " +
                                                  std::to_string(kHeaderStart + header.size() + 8 + 8));
  }
}

TEST_F(TensorArchiveTest, ImpossibleHeaderLengthIsReportedAsTruncation) {
  io::write_tensor_archive(path_, sample());
  std::string bytes = read_bytes(path_);
  store(bytes, 12, uint64_t{1} << 40);
  write_bytes(path_, bytes);
  EXPECT_EQ(read_error(), path_.string() + ": truncated: header needs 1099511627776 bytes at offset 20, file has " +
                              std::to_string(bytes.size()));
}

TEST_F(TensorArchiveTest, AccessorErrorsNameTheFileTheTensorAndTheExpectation) {
  io::write_tensor_archive(path_, sample());
  const TensorArchive a = io::read_tensor_archive(path_);
  const std::string file = path_.string();
  EXPECT_EQ(error_of([&] { (void)a.floats("opacity", 10); }),
            file +
                ": missing tensor 'opacity' (expected float32[10]); the archive has 'empty_d', 'empty_f', "
                "'empty_i', 'ids', 'means', 'scales'");
  EXPECT_EQ(error_of([&] { (void)a.ints("means"); }), file + ": tensor 'means' is float32, expected int64");
  EXPECT_EQ(error_of([&] { (void)a.doubles("ids", 3); }), file + ": tensor 'ids' is int64, expected float64[3]");
  EXPECT_EQ(error_of([&] { (void)a.floats("means", 9); }), file + ": tensor 'means' has 6 values, expected 9");
  EXPECT_EQ(error_of([&] { (void)a.doubles("empty_d", 1); }), file + ": tensor 'empty_d' has 0 values, expected 1");
  EXPECT_EQ(error_of([] { (void)TensorArchive{}.ints("step"); }),
            "<in-memory archive>: missing tensor 'step' (expected int64); the archive has no tensors");
}

TEST_F(TensorArchiveTest, OverwritingReplacesTheFileAndLeavesNoTemporaries) {
  TensorArchive big;
  big.put("means", std::vector<float>(10000, 1.0f));
  io::write_tensor_archive(path_, big);
  TensorArchive small;
  small.put("step", std::vector<int64_t>{5});
  io::write_tensor_archive(path_, small);
  const TensorArchive got = io::read_tensor_archive(path_);
  EXPECT_EQ(got.names(), std::vector<std::string>{"step"});
  EXPECT_EQ(got.ints("step", 1), std::vector<int64_t>{5});
  EXPECT_EQ(entries(), std::vector<std::string>{"checkpoint.bin"});
}

TEST_F(TensorArchiveTest, UnwritableMetadataKeepsTheOldFileAndLeavesNothingElse) {
  io::write_tensor_archive(path_, sample());
  const std::string before = read_bytes(path_);
  TensorArchive bad;
  bad.set_meta({{"stage", "\xff\xfe"}});  // not UTF-8, so it cannot be written as JSON
  const std::string what = error_of([&] { io::write_tensor_archive(path_, bad); });
  EXPECT_EQ(what.rfind(path_.string() + ": metadata cannot be written as JSON: ", 0), 0u) << what;
  EXPECT_EQ(read_bytes(path_), before);
  EXPECT_EQ(entries(), std::vector<std::string>{"checkpoint.bin"});
}

TEST_F(TensorArchiveTest, MissingFileOrFolderIsNamed) {
  const fs::path nowhere = dir_ / "no_such_folder" / "ckpt.bin";
  const std::string read_what = error_of([&] { (void)io::read_tensor_archive(nowhere); });
  EXPECT_EQ(read_what.rfind(nowhere.string() + ": cannot read: ", 0), 0u) << read_what;
  const std::string write_what = error_of([&] { io::write_tensor_archive(nowhere, sample()); });
  EXPECT_EQ(write_what.rfind(nowhere.string() + ": cannot open temporary file", 0), 0u) << write_what;
  EXPECT_TRUE(entries().empty());
}

}  // namespace
}  // namespace handsplat::test
