// The .npy reader/writer: files laid out byte for byte as numpy writes them (v1 and v2 headers, C and
// Fortran order), round trips of every dtype, and each malformed input rejected with the file named.
// Partners: host/io/npy.cpp, include/handsplat/io/npy.hpp.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <functional>

#include "handsplat/io/npy.hpp"
#include "support/error_of.hpp"
#include "support/temp_dir.hpp"

namespace {

using handsplat::test::error_of;

using namespace handsplat::io;
namespace fs = std::filesystem;

// What numpy.save writes: magic, version, little-endian header length, the dict padded with spaces to a
// 64-byte boundary ending in '\n', then the raw elements.
std::vector<unsigned char> numpy_file(const std::string& dict, const void* data, size_t nbytes, int version = 1) {
  const size_t prefix = version == 1 ? 10 : 12;
  std::string header = dict;
  const size_t total = (prefix + header.size() + 1 + 63) / 64 * 64;
  header.append(total - prefix - header.size() - 1, ' ');
  header += '\n';
  std::vector<unsigned char> out = {0x93, 'N', 'U', 'M', 'P', 'Y', static_cast<unsigned char>(version), 0};
  const size_t n = header.size();
  out.push_back(n & 0xff);
  out.push_back((n >> 8) & 0xff);
  if (version != 1) {
    out.push_back((n >> 16) & 0xff);
    out.push_back((n >> 24) & 0xff);
  }
  out.insert(out.end(), header.begin(), header.end());
  const auto* p = static_cast<const unsigned char*>(data);
  out.insert(out.end(), p, p + nbytes);
  return out;
}

TEST(Npy, ParsesWhatNumpyWrites) {
  const float f[6] = {0, 1, 2, 3, 4, 5};
  const auto bytes = numpy_file("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }", f, sizeof f);
  EXPECT_EQ(bytes.size(), 152u) << "numpy's own file for np.arange(6, dtype='<f4').reshape(2, 3) is 152 bytes";
  const NpyArray a = parse_npy(bytes, "a.npy");
  EXPECT_EQ(a.shape, (std::vector<int64_t>{2, 3}));
  EXPECT_EQ(a.dtype, NpyDtype::kFloat32);
  EXPECT_EQ(a.shape_string(), "(2, 3)");
  EXPECT_EQ(a.to_double(), (std::vector<double>{0, 1, 2, 3, 4, 5}));
  // Same bytes from our encoder.
  EXPECT_EQ(encode_npy({2, 3}, NpyDtype::kFloat32, {reinterpret_cast<const unsigned char*>(f), sizeof f}), bytes);
}

TEST(Npy, FortranOrderIsTransposedToCOrder) {
  // np.asfortranarray(np.arange(6).reshape(2, 3)) stores column by column: 0 3 1 4 2 5.
  const int64_t v[6] = {0, 3, 1, 4, 2, 5};
  const auto bytes = numpy_file("{'descr': '<i8', 'fortran_order': True, 'shape': (2, 3), }", v, sizeof v);
  EXPECT_EQ(parse_npy(bytes, "f.npy").to_int64(), (std::vector<int64_t>{0, 1, 2, 3, 4, 5}));
  // Rank 3: element (i, j, k) of shape (2, 3, 4) is stored at i + 2j + 6k.
  std::vector<int32_t> f3(24), want(24);
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 4; ++k) {
        f3[i + 2 * j + 6 * k] = 100 * i + 10 * j + k;
        want[12 * i + 4 * j + k] = 100 * i + 10 * j + k;
      }
  const auto b3 = numpy_file("{'descr': '<i4', 'fortran_order': True, 'shape': (2, 3, 4), }", f3.data(), 96);
  EXPECT_EQ(parse_npy(b3, "f3.npy").to_int32(), want);
}

TEST(Npy, VersionTwoHeaderScalarsAndEmptyArrays) {
  const double x = 2.5;
  const auto v2 = numpy_file("{'descr': '<f8', 'fortran_order': False, 'shape': (), }", &x, 8, 2);
  const NpyArray s = parse_npy(v2, "s.npy");
  EXPECT_TRUE(s.shape.empty());
  EXPECT_EQ(s.size(), 1);
  EXPECT_EQ(s.shape_string(), "()");
  EXPECT_EQ(s.to_double(), std::vector<double>{2.5});
  const auto empty = numpy_file("{'descr': '<f4', 'fortran_order': False, 'shape': (0, 3), }", nullptr, 0);
  const NpyArray e = parse_npy(empty, "e.npy");
  EXPECT_EQ(e.size(), 0);
  EXPECT_TRUE(e.to_double().empty());
  const auto one = numpy_file("{'descr': '|u1', 'fortran_order': False, 'shape': (1,), }", "\x07", 1);
  EXPECT_EQ(parse_npy(one, "o.npy").shape_string(), "(1,)");
  EXPECT_EQ(parse_npy(one, "o.npy").to_int64(), std::vector<int64_t>{7});
}

TEST(Npy, RoundTripsEveryDtype) {
  const handsplat::test::TempDir dir = handsplat::test::TempDir::for_current_test("npy");
  const std::vector<double> d = {1.5, -2.25, 1e300, 0, 3, 4};
  write_npy(dir.path() / "d.npy", {3, 2}, std::span<const double>(d));
  EXPECT_EQ(read_npy(dir.path() / "d.npy").to_double(), d);
  const std::string e = error_of([&] { write_npy(dir.path() / "g.npy", {6}, std::span<const double>(d.data(), 5)); });
  EXPECT_NE(e.find("shape has 6 elements but 5 values"), std::string::npos) << e;
  write_npy(dir.path() / "f.npy", {2}, std::span<const double>(d.data(), 2), NpyDtype::kFloat32);
  const NpyArray f = read_npy(dir.path() / "f.npy");
  EXPECT_EQ(f.dtype, NpyDtype::kFloat32);
  EXPECT_EQ(f.to_float(), (std::vector<float>{1.5f, -2.25f}));
  const std::vector<int32_t> i32 = {-1, 2147483647, 0};
  write_npy(dir.path() / "i.npy", {1, 3}, std::span<const int32_t>(i32));
  EXPECT_EQ(read_npy(dir.path() / "i.npy").to_int32(), i32);
  const std::vector<int64_t> i64 = {int64_t(1) << 40, -5};
  write_npy(dir.path() / "l.npy", {2}, std::span<const int64_t>(i64));
  const NpyArray l = read_npy(dir.path() / "l.npy");
  EXPECT_EQ(l.to_int64(), i64);
  EXPECT_NE(error_of([&] { l.to_int32(); }).find("does not fit in int32"), std::string::npos);
  const std::vector<uint8_t> u8 = {0, 255, 1};
  write_npy(dir.path() / "u.npy", {3, 1, 1}, std::span<const uint8_t>(u8));
  EXPECT_EQ(read_npy(dir.path() / "u.npy").shape, (std::vector<int64_t>{3, 1, 1}));
  EXPECT_EQ(read_npy(dir.path() / "u.npy").to_int64(), (std::vector<int64_t>{0, 255, 1}));
  // Atomic writes leave no temporary files behind.
  for (const auto& entry : fs::directory_iterator(dir.path()))
    EXPECT_EQ(entry.path().extension(), ".npy") << entry.path();
}

TEST(Npy, LargeHeaderUsesVersionTwo) {
  std::vector<int64_t> shape(30000, 1);  // "1, " x 30000 > 65535 header bytes
  const std::vector<uint8_t> one = {9};
  const auto bytes = encode_npy(shape, NpyDtype::kUint8, one);
  EXPECT_EQ(bytes[6], 2);
  const NpyArray a = parse_npy(bytes, "big.npy");
  EXPECT_EQ(a.shape.size(), 30000u);
  EXPECT_EQ(a.to_int64(), std::vector<int64_t>{9});
}

TEST(Npy, RejectsMalformedInputNamingTheFile) {
  const float f[2] = {1, 2};
  auto err = [&](const std::vector<unsigned char>& b) { return error_of([&] { parse_npy(b, "bad.npy"); }); };
  auto with = [&](const std::string& dict, size_t n = 8) { return numpy_file(dict, f, n); };
  struct Case {
    std::vector<unsigned char> bytes;
    std::string want;
  };
  const std::vector<Case> cases = {
      {{'P', 'K', 3, 4, 0, 0, 0, 0, 0, 0, 0}, "not a .npy file"},
      {with("{'descr': '>f4', 'fortran_order': False, 'shape': (2,), }"), "big-endian"},
      {with("{'descr': '|O', 'fortran_order': False, 'shape': (2,), }"), "object arrays"},
      {with("{'descr': '<c8', 'fortran_order': False, 'shape': (1,), }"), "unsupported dtype '<c8'"},
      {with("{'descr': [('a', '<f4')], 'fortran_order': False, 'shape': (2,), }"), "structured"},
      {with("{'descr': '<f4', 'fortran_order': False, 'shape': (3,), }"), "truncated data"},
      {with("{'descr': '<f4', 'fortran_order': False, 'shape': (1,), }"), "trailing bytes"},
      {with("{'descr': '<f4', 'shape': (2,), }"), "lacks one of"},
      {with("{'descr': '<f4', 'fortran_order': maybe, 'shape': (2,), }"), "fortran_order"},
      {with("{'descr': '<f4', 'fortran_order': False, 'shape': (-2,), }"), "shape entry"},
      {with("{'descr': '<f4', 'fortran_order': False, 'shape': (2,), 'extra': 1}"), "unexpected key 'extra'"},
  };
  for (const auto& c : cases) {
    const std::string e = err(c.bytes);
    EXPECT_NE(e.find("bad.npy: "), std::string::npos) << e;
    EXPECT_NE(e.find(c.want), std::string::npos) << "want '" << c.want << "' in: " << e;
  }
  auto truncated = with("{'descr': '<f4', 'fortran_order': False, 'shape': (2,), }");
  truncated.resize(30);
  EXPECT_NE(err(truncated).find("truncated .npy header"), std::string::npos) << err(truncated);
  auto v9 = with("{'descr': '<f4', 'fortran_order': False, 'shape': (2,), }");
  v9[6] = 9;
  EXPECT_NE(err(v9).find("format version 9.0"), std::string::npos);
  const std::string missing = error_of([] { read_npy("/nonexistent/dir/x.npy"); });
  EXPECT_NE(missing.find("/nonexistent/dir/x.npy: cannot open"), std::string::npos) << missing;
}

TEST(Npy, ConversionsCheckValuesAndShapes) {
  const float f[3] = {1, NAN, INFINITY};
  const NpyArray a =
      parse_npy(numpy_file("{'descr': '<f4', 'fortran_order': False, 'shape': (3,), }", f, 12), "nan.npy");
  const std::string e = error_of([&] { a.to_double(); });
  EXPECT_NE(e.find("nan.npy: element 1 of (3,) is nan"), std::string::npos) << e;
  EXPECT_EQ(a.to_double(true).size(), 3u);
  EXPECT_NE(error_of([&] { a.to_int64(); }).find("expected an integer dtype"), std::string::npos);
  EXPECT_NO_THROW(a.require_shape({3}));
  EXPECT_NO_THROW(a.require_shape({-1}));
  const std::string s = error_of([&] { a.require_shape({4, -1}, "weights"); });
  EXPECT_NE(s.find("nan.npy: weights: shape (3,) expected (4, any)"), std::string::npos) << s;
}

}  // namespace
