// Tests for the 3DGS PLY reader/writer, activation and stored_gradients (host/io/gaussian_ply.cpp):
// bit-exact round trips, hand-written files in every accepted encoding, the channel-major f_rest mapping
// on a hand-made example, the chain rule against central differences, every validation error, and the
// bundled sample scene (data/scenes/).
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "handsplat/io/camera_json.hpp"
#include "handsplat/io/gaussian_ply.hpp"
#include "support/temp_dir.hpp"

namespace handsplat::io {
namespace {

namespace fs = std::filesystem;

class GaussianPlyTest : public ::testing::Test {
 protected:
  void SetUp() override {
    tmp_.emplace(handsplat::test::TempDir::for_current_test("ply"));
    dir_ = tmp_->path();
  }

  fs::path file(const std::string& name) const { return dir_ / name; }

  static void write_bytes(const fs::path& p, const std::string& bytes) {
    std::ofstream out(p, std::ios::binary);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  }

  // Reads `bytes` as a PLY and returns the error message (fails the test if it does not throw).
  std::string read_error(const std::string& bytes, const std::string& name = "bad.ply") {
    write_bytes(file(name), bytes);
    try {
      read_gaussian_ply(file(name));
    } catch (const std::runtime_error& e) {
      return e.what();
    }
    ADD_FAILURE() << "reading " << name << " did not throw";
    return "";
  }

  std::optional<handsplat::test::TempDir> tmp_;  // removed with the fixture
  fs::path dir_;
};

// Reference 3DGS property order for SH degree `degree`.
std::vector<std::string> reference_properties(int degree) {
  std::vector<std::string> p = {"x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2"};
  const int rest = 3 * ((degree + 1) * (degree + 1) - 1);
  for (int k = 0; k < rest; ++k) p.push_back("f_rest_" + std::to_string(k));
  for (const char* s : {"opacity", "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"}) p.push_back(s);
  return p;
}

GaussianPly random_ply(int degree, size_t n, unsigned seed, std::vector<std::string> props = {}) {
  GaussianPly ply;
  ply.properties = props.empty() ? reference_properties(degree) : std::move(props);
  ply.count = n;
  std::mt19937 rng(seed);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  ply.values.resize(n * ply.properties.size());
  for (float& v : ply.values) v = normal(rng);
  return ply;
}

std::string header(size_t n, const std::vector<std::string>& props, const std::string& format = "binary_little_endian",
                   const std::string& type = "float") {
  std::string h = "ply\nformat " + format + " 1.0\nelement vertex " + std::to_string(n) + "\n";
  for (const auto& p : props) h += "property " + type + " " + p + "\n";
  return h + "end_header\n";
}

std::string float_bytes(const std::vector<float>& v) {
  return std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(float));
}

std::string double_bytes(const std::vector<float>& v, bool big_endian = false) {
  std::string out;
  for (float f : v) {
    const double d = f;
    char b[8];
    std::memcpy(b, &d, 8);
    if (big_endian) std::reverse(b, b + 8);
    out.append(b, 8);
  }
  return out;
}

void expect_contains(const std::string& msg, const std::vector<std::string>& parts) {
  for (const auto& part : parts) EXPECT_NE(msg.find(part), std::string::npos) << "'" << part << "' not in: " << msg;
}

void expect_bit_equal(const GaussianPly& a, const GaussianPly& b) {
  ASSERT_EQ(a.properties, b.properties);
  ASSERT_EQ(a.count, b.count);
  ASSERT_EQ(a.values.size(), b.values.size());
  for (size_t i = 0; i < a.values.size(); ++i) {
    ASSERT_EQ(std::bit_cast<uint32_t>(a.values[i]), std::bit_cast<uint32_t>(b.values[i]))
        << "values[" << i << "]: " << a.values[i] << " vs " << b.values[i];
  }
}

TEST_F(GaussianPlyTest, RoundTripIsBitExactForEveryDegree) {
  for (int degree = 0; degree <= 3; ++degree) {
    GaussianPly ply = random_ply(degree, 37, 1 + degree);
    // Values that a careless text or double path would not keep.
    ply.values[0] = -0.0f;
    ply.values[1] = std::numeric_limits<float>::denorm_min();
    ply.values[2] = std::numeric_limits<float>::max();
    ply.values[3] = 0.1f;
    const fs::path p = file("round_" + std::to_string(degree) + ".ply");
    write_gaussian_ply(p, ply);
    const GaussianPly back = read_gaussian_ply(p);
    expect_bit_equal(ply, back);
    EXPECT_EQ(sh_degree_of(back), degree);
    EXPECT_EQ(back.source, p.string());
    EXPECT_EQ(fs::file_size(p), header(37, ply.properties).size() + 37 * ply.properties.size() * 4);
  }
}

TEST_F(GaussianPlyTest, WriterOutputMatchesTheReferenceHeaderByteForByte) {
  const GaussianPly ply = random_ply(0, 2, 7);
  write_gaussian_ply(file("a.ply"), ply);
  std::ifstream in(file("a.ply"), std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(bytes, header(2, ply.properties) + float_bytes(ply.values));
}

TEST_F(GaussianPlyTest, WriteIsAtomicAndReplacesAnExistingFile) {
  write_gaussian_ply(file("s.ply"), random_ply(1, 5, 1));
  const GaussianPly second = random_ply(1, 3, 2);
  write_gaussian_ply(file("s.ply"), second);
  expect_bit_equal(read_gaussian_ply(file("s.ply")), second);
  size_t entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir_)) ++entries;
  EXPECT_EQ(entries, 1u) << "a temporary file was left behind";

  // A failed write leaves nothing behind and names the file.
  GaussianPly bad = second;
  bad.values[4] = std::nanf("");
  try {
    write_gaussian_ply(file("n.ply"), bad);
    FAIL() << "NaN was written";
  } catch (const std::runtime_error& e) {
    expect_contains(e.what(), {"n.ply", "property 'ny'", "vertex 0"});
  }
  EXPECT_FALSE(fs::exists(file("n.ply")));
  try {
    write_gaussian_ply(file("no_such_dir") / "x.ply", second);
    FAIL() << "wrote into a missing folder";
  } catch (const std::runtime_error& e) {
    expect_contains(e.what(), {"x.ply"});
  }
}

TEST_F(GaussianPlyTest, WriterRejectsInconsistentTables) {
  GaussianPly ply = random_ply(0, 4, 3);
  ply.values.pop_back();
  try {
    write_gaussian_ply(file("w.ply"), ply);
    FAIL();
  } catch (const std::runtime_error& e) {
    expect_contains(e.what(), {"w.ply", "67", "4 * 17 = 68"});
  }
  ply = random_ply(0, 1, 3);
  ply.properties[3] = "x";
  try {
    write_gaussian_ply(file("w.ply"), ply);
    FAIL();
  } catch (const std::runtime_error& e) {
    expect_contains(e.what(), {"w.ply", "'x' appears twice"});
  }
  ply.properties[3] = "has space";
  EXPECT_THROW(write_gaussian_ply(file("w.ply"), ply), std::runtime_error);
  EXPECT_FALSE(fs::exists(file("w.ply")));
}

TEST_F(GaussianPlyTest, EmptySceneIsValid) {
  GaussianPly ply = random_ply(3, 0, 1);
  write_gaussian_ply(file("empty.ply"), ply);
  const GaussianPly back = read_gaussian_ply(file("empty.ply"));
  EXPECT_EQ(back.count, 0u);
  EXPECT_TRUE(back.values.empty());
  const raster::Gaussians g = activate(back);
  EXPECT_EQ(g.size(), 0u);
  EXPECT_EQ(g.color_mode.sh_degree, 3);
  EXPECT_TRUE(g.colors.empty());
  const GaussianPly grads = stored_gradients(back, g, raster::GaussianGrads{});
  EXPECT_EQ(grads.count, 0u);
  EXPECT_EQ(grads.properties, back.properties);
}

TEST_F(GaussianPlyTest, OneGaussianHandExampleActivatesAndMapsFRestChannelMajor) {
  // Degree 1: K = 4 coefficients, f_rest has 3 * (K-1) = 9 entries; f_rest_{c*3 + k} is coefficient k+1
  // of channel c. Values 100 + j make every slot identifiable.
  GaussianPly ply;
  ply.properties = reference_properties(1);
  ply.count = 1;
  ply.values = {1.5f,
                -2.0f,
                3.25f,  // x y z
                9.0f,
                9.0f,
                9.0f,  // nx ny nz (ignored)
                0.1f,
                0.2f,
                0.3f,  // f_dc_0..2
                100,
                101,
                102,
                103,
                104,
                105,
                106,
                107,
                108,                                // f_rest_0..8
                static_cast<float>(std::log(3.0)),  // opacity logit: sigmoid = 0.75
                static_cast<float>(std::log(2.0)),
                0.0f,
                static_cast<float>(std::log(0.5)),  // scales 2, 1, 0.5
                0.5f,
                -1.0f,
                2.0f,
                3.0f};  // rot, kept raw (not normalised)
  const raster::Gaussians g = activate(ply);
  ASSERT_EQ(g.size(), 1u);
  EXPECT_EQ(g.color_mode.kind, raster::ColorKind::kSh);
  EXPECT_EQ(g.color_mode.sh_degree, 1);
  EXPECT_EQ(g.means, (std::vector<float>{1.5f, -2.0f, 3.25f}));
  EXPECT_EQ(g.quats, (std::vector<float>{0.5f, -1.0f, 2.0f, 3.0f}));
  EXPECT_NEAR(g.opacities[0], 0.75f, 1e-7);
  EXPECT_NEAR(g.scales[0], 2.0f, 1e-6);
  EXPECT_EQ(g.scales[1], 1.0f);
  EXPECT_NEAR(g.scales[2], 0.5f, 1e-7);
  // colors[coeff][channel]
  const std::vector<float> want = {0.1f, 0.2f, 0.3f,  // coeff 0 = f_dc (R, G, B)
                                   100,  103,  106,   // coeff 1: R=f_rest_0, G=f_rest_3, B=f_rest_6
                                   101,  104,  107,   // coeff 2
                                   102,  105,  108};  // coeff 3
  EXPECT_EQ(g.colors, want);

  // deactivate is the inverse, in the reference order with zero normals.
  const GaussianPly back = deactivate(g);
  ASSERT_EQ(back.properties, ply.properties);
  for (size_t p = 0; p < ply.properties.size(); ++p) {
    const float expected = (p >= 3 && p < 6) ? 0.0f : ply.values[p];
    EXPECT_NEAR(back.values[p], expected, 1e-6) << ply.properties[p];
  }
}

TEST_F(GaussianPlyTest, ActivationOfExtremeLogits) {
  GaussianPly ply = random_ply(0, 2, 5);
  const int o = ply.index_of("opacity");
  ply.values[o] = -200.0f;  // exp(200) overflows float but not double: opacity 0, not NaN
  ply.values[17 + o] = 200.0f;
  const raster::Gaussians g = activate(ply);
  EXPECT_GE(g.opacities[0], 0.0f);
  EXPECT_LT(g.opacities[0], 1e-30f);
  EXPECT_EQ(g.opacities[1], 1.0f);
}

TEST_F(GaussianPlyTest, PropertiesInAnyOrderGiveTheSameGaussians) {
  const GaussianPly ref = random_ply(2, 11, 9);
  // Reverse the columns and add extra properties (with another type) the reader must skip.
  GaussianPly shuffled;
  shuffled.count = ref.count;
  shuffled.properties.assign(ref.properties.rbegin(), ref.properties.rend());
  shuffled.properties.insert(shuffled.properties.begin() + 5, "confidence");
  const size_t np = shuffled.properties.size();
  shuffled.values.resize(ref.count * np);
  for (size_t i = 0; i < ref.count; ++i) {
    for (size_t p = 0; p < np; ++p) {
      const int src = ref.index_of(shuffled.properties[p]);
      shuffled.values[i * np + p] = src < 0 ? 42.0f : ref.at(i, src);
    }
  }
  write_gaussian_ply(file("shuffled.ply"), shuffled);
  const raster::Gaussians a = activate(ref);
  const raster::Gaussians b = activate(read_gaussian_ply(file("shuffled.ply")));
  EXPECT_EQ(a.means, b.means);
  EXPECT_EQ(a.quats, b.quats);
  EXPECT_EQ(a.scales, b.scales);
  EXPECT_EQ(a.opacities, b.opacities);
  EXPECT_EQ(a.colors, b.colors);
}

TEST_F(GaussianPlyTest, ReadsDoubleAsciiBigEndianAndIntegerProperties) {
  const GaussianPly ref = random_ply(1, 3, 4);
  const auto& props = ref.properties;

  write_bytes(file("d.ply"), header(3, props, "binary_little_endian", "double") + double_bytes(ref.values));
  expect_bit_equal(read_gaussian_ply(file("d.ply")), ref);  // float -> double -> float is exact

  write_bytes(file("be.ply"), header(3, props, "binary_big_endian", "float64") + double_bytes(ref.values, true));
  expect_bit_equal(read_gaussian_ply(file("be.ply")), ref);

  std::string ascii = header(3, props, "ascii");
  for (size_t i = 0; i < 3; ++i) {
    for (size_t p = 0; p < props.size(); ++p) {
      char buf[64];
      std::snprintf(buf, sizeof buf, "%.9g ", static_cast<double>(ref.at(i, p)));  // 9 digits round-trip a float
      ascii += buf;
    }
    ascii += "\r\n";
  }
  write_bytes(file("a.ply"), ascii);
  expect_bit_equal(read_gaussian_ply(file("a.ply")), ref);

  // Extra uchar colour and a short, a comment and an element after vertex (ignored).
  std::string h = "ply\r\nformat binary_little_endian 1.0\r\ncomment made by hand\r\nelement vertex 1\r\n";
  for (const auto& p : props) h += "property float " + p + "\r\n";
  h += "property uchar red\r\nproperty int16 label\r\nelement face 2\r\nproperty list uchar int vertex_indices\r\n"
       "end_header\r\n";
  std::vector<float> row(ref.values.begin(), ref.values.begin() + static_cast<long>(props.size()));
  std::string body = float_bytes(row);
  body += static_cast<char>(200);
  const int16_t label = -3;
  body.append(reinterpret_cast<const char*>(&label), 2);
  body += "face data that is never read";
  write_bytes(file("u.ply"), h + body);
  const GaussianPly u = read_gaussian_ply(file("u.ply"));
  ASSERT_EQ(u.count, 1u);
  EXPECT_EQ(u.at(0, u.index_of("red")), 200.0f);
  EXPECT_EQ(u.at(0, u.index_of("label")), -3.0f);
  EXPECT_EQ(u.at(0, u.index_of("opacity")), ref.at(0, ref.index_of("opacity")));
}

TEST_F(GaussianPlyTest, ShDegreeFromFRestCount) {
  for (int degree = 0; degree <= 3; ++degree) EXPECT_EQ(sh_degree_of(random_ply(degree, 1, 1)), degree);
  std::vector<std::string> props = reference_properties(1);
  props.push_back("f_rest_9");  // 10 entries
  const GaussianPly ten = random_ply(1, 2, 1, props);
  const std::string msg = read_error(header(2, ten.properties) + float_bytes(ten.values), "ten.ply");
  expect_contains(msg, {"ten.ply", "10 f_rest_*", "0, 9, 24 or 45"});
}

TEST_F(GaussianPlyTest, GapInFRestIsNamed) {
  std::vector<std::string> props = reference_properties(1);
  for (auto& p : props) {
    if (p == "f_rest_4") p = "f_rest_9";
  }
  const GaussianPly ply = random_ply(1, 1, 1, props);
  expect_contains(read_error(header(1, props) + float_bytes(ply.values), "gap.ply"), {"gap.ply", "'f_rest_4'"});
}

TEST_F(GaussianPlyTest, EveryMissingRequiredPropertyIsNamed) {
  const std::vector<std::string> required = {"x",       "y",       "z",       "f_dc_0", "f_dc_1", "f_dc_2", "opacity",
                                             "scale_0", "scale_1", "scale_2", "rot_0",  "rot_1",  "rot_2",  "rot_3"};
  for (const std::string& name : required) {
    std::vector<std::string> props = reference_properties(0);
    props.erase(std::find(props.begin(), props.end(), name));
    const GaussianPly ply = random_ply(0, 2, 1, props);
    expect_contains(read_error(header(2, props) + float_bytes(ply.values), "miss.ply"),
                    {"miss.ply", "missing required property '" + name + "'"});
  }
  // Normals are not required.
  std::vector<std::string> props = reference_properties(0);
  props.erase(props.begin() + 3, props.begin() + 6);
  const GaussianPly ply = random_ply(0, 2, 1, props);
  write_bytes(file("nonormals.ply"), header(2, props) + float_bytes(ply.values));
  EXPECT_EQ(read_gaussian_ply(file("nonormals.ply")).count, 2u);
}

TEST_F(GaussianPlyTest, NonFiniteValuesNameThePropertyAndVertex) {
  const float bad[] = {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity(),
                       -std::numeric_limits<float>::infinity()};
  for (float v : bad) {
    GaussianPly ply = random_ply(1, 6, 2);
    ply.values[3 * ply.properties.size() + ply.index_of("scale_1")] = v;
    expect_contains(read_error(header(6, ply.properties) + float_bytes(ply.values), "nan.ply"),
                    {"nan.ply", "property 'scale_1' of vertex 3", "finite"});
  }
  // A double too large for float is non-finite after conversion.
  GaussianPly ply = random_ply(0, 2, 2);
  std::string body = double_bytes(ply.values);
  const double huge = 1e300;
  std::memcpy(&body[(17 + 2) * 8], &huge, 8);  // vertex 1, property z
  expect_contains(read_error(header(2, ply.properties, "binary_little_endian", "double") + body, "huge.ply"),
                  {"huge.ply", "property 'z' of vertex 1"});
}

TEST_F(GaussianPlyTest, MalformedFilesGiveClearErrors) {
  const GaussianPly ply = random_ply(0, 10, 3);
  const std::string good_header = header(10, ply.properties);
  const std::string body = float_bytes(ply.values);

  expect_contains(read_error("hello world\n", "text.ply"), {"text.ply", "not a PLY", "'hello world'"});
  expect_contains(read_error(std::string("\x89PNG\r\n\x1a\n\0\0", 10), "png.ply"), {"png.ply", "not a PLY"});
  expect_contains(read_error("", "zero.ply"), {"zero.ply", "not a PLY"});
  expect_contains(read_error(good_header.substr(0, 60), "trunc.ply"), {"trunc.ply", "truncated header"});
  expect_contains(read_error("ply\nformat binary_little_endian 1.0\nelement vertex 1\n", "noend.ply"),
                  {"noend.ply", "truncated header"});
  expect_contains(read_error(header(10, ply.properties, "binary_middle_endian") + body, "fmt.ply"),
                  {"fmt.ply", "unsupported format 'binary_middle_endian'"});
  std::string v2 = good_header;
  v2.replace(v2.find("1.0"), 3, "2.0");
  expect_contains(read_error(v2 + body, "ver.ply"), {"ver.ply", "version '2.0'"});
  expect_contains(read_error("ply\nelement vertex 0\nproperty float x\nend_header\n", "nofmt.ply"),
                  {"nofmt.ply", "no 'format'"});

  // Short body: 10 vertices of 17 floats = 680 bytes expected, 679 given.
  expect_contains(read_error(good_header + body.substr(0, body.size() - 1), "short.ply"),
                  {"short.ply", "too short", "679 bytes", "10 vertices x 68 bytes"});
  // A huge vertex count must not allocate; it fails on the size check.
  std::string big = good_header;
  big.replace(big.find("vertex 10"), 9, "vertex 99999999999999");
  expect_contains(read_error(big + body, "big.ply"), {"big.ply", "too short"});
  std::string neg = good_header;
  neg.replace(neg.find("vertex 10"), 9, "vertex -1");
  expect_contains(read_error(neg + body, "neg.ply"), {"neg.ply", "element 'vertex'", "'-1'"});

  std::string dup = good_header;
  dup.replace(dup.find("property float y\n"), 17, "property float x\n");
  expect_contains(read_error(dup + body, "dup.ply"), {"dup.ply", "'x' appears twice"});
  std::string list = good_header;
  list.replace(list.find("property float nx\n"), 18, "property list uchar float nx\n");
  expect_contains(read_error(list + body, "list.ply"), {"list.ply", "'nx'", "list"});
  std::string type = good_header;
  type.replace(type.find("property float nx\n"), 18, "property half nx\n");
  expect_contains(read_error(type + body, "type.ply"), {"type.ply", "'nx'", "unknown type 'half'"});
  expect_contains(read_error("ply\nformat ascii 1.0\nelement face 3\nproperty float x\nend_header\n", "novert.ply"),
                  {"novert.ply", "no 'element vertex'"});
  std::string face_first = good_header;
  face_first.replace(face_first.find("element vertex"), 0, "element face 2\nproperty int a\n");
  expect_contains(read_error(face_first + body, "face.ply"), {"face.ply", "'face'", "before 'vertex'"});
  std::string bogus = good_header;
  bogus.replace(bogus.find("end_header"), 0, "frobnicate 3\n");
  expect_contains(read_error(bogus + body, "kw.ply"), {"kw.ply", "unknown keyword 'frobnicate'"});

  // ASCII: a non-number and a missing line.
  std::string ascii = header(2, ply.properties, "ascii");
  std::string line;
  for (size_t p = 0; p < ply.properties.size(); ++p) line += "0.5 ";
  expect_contains(read_error(ascii + line + "\n", "a1.ply"), {"a1.ply", "ends at vertex 1", "2 vertices"});
  std::string bad_line = line;
  bad_line.replace(0, 3, "abc");
  expect_contains(read_error(ascii + line + "\n" + bad_line + "\n", "a2.ply"),
                  {"a2.ply", "property 'x' of vertex 1", "'abc'"});
  expect_contains(read_error(ascii + line + "\n0.5 0.5\n", "a3.ply"), {"a3.ply", "vertex 1", "2 values", "17"});

  try {
    read_gaussian_ply(file("does_not_exist.ply"));
    FAIL();
  } catch (const std::runtime_error& e) {
    expect_contains(e.what(), {"does_not_exist.ply", "cannot open"});
  }
}

TEST_F(GaussianPlyTest, ActivateRejectsScaleOverflow) {
  GaussianPly ply = random_ply(0, 3, 3);
  ply.source = "scene.ply";
  ply.values[2 * 17 + ply.index_of("scale_2")] = 100.0f;
  try {
    activate(ply);
    FAIL();
  } catch (const std::runtime_error& e) {
    expect_contains(e.what(), {"scene.ply", "'scale_2' of vertex 2", "overflows"});
  }
  ply.properties[ply.index_of("rot_3")] = "rot_9";
  try {
    activate(ply);
    FAIL();
  } catch (const std::runtime_error& e) {
    expect_contains(e.what(), {"scene.ply", "'rot_3'"});
  }
}

// L = Σ w · activated (linear in the activated fields, so dL/d activated = w exactly); the stored
// gradient must match central differences of L(activate(stored)) for every stored property.
TEST_F(GaussianPlyTest, StoredGradientsMatchFiniteDifferences) {
  for (int degree : {0, 1, 3}) {
    std::vector<std::string> props = reference_properties(degree);
    std::reverse(props.begin(), props.end());  // order must be preserved, whatever it is
    props.push_back("extra");
    GaussianPly scene = random_ply(degree, 4, 10 + degree, props);
    scene.source = "fd.ply";
    const raster::Gaussians g = activate(scene);
    std::mt19937 rng(99 + degree);
    std::uniform_real_distribution<float> u(-1.0f, 1.0f);
    raster::GaussianGrads w;
    auto fill = [&](std::vector<float>& v, size_t n) {
      v.resize(n);
      for (float& x : v) x = u(rng);
    };
    fill(w.means, g.means.size());
    fill(w.quats, g.quats.size());
    fill(w.scales, g.scales.size());
    fill(w.opacities, g.opacities.size());
    fill(w.colors, g.colors.size());
    auto loss = [&](const GaussianPly& s) {
      const raster::Gaussians a = activate(s);
      double l = 0;
      auto dot = [&](const std::vector<float>& x, const std::vector<float>& y) {
        for (size_t i = 0; i < x.size(); ++i) l += static_cast<double>(x[i]) * y[i];
      };
      dot(a.means, w.means);
      dot(a.quats, w.quats);
      dot(a.scales, w.scales);
      dot(a.opacities, w.opacities);
      dot(a.colors, w.colors);
      return l;
    };
    const GaussianPly grad = stored_gradients(scene, g, w);
    ASSERT_EQ(grad.properties, scene.properties);
    ASSERT_EQ(grad.count, scene.count);
    ASSERT_EQ(grad.values.size(), scene.values.size());
    // h = 1/64 is exact in float near values of order 1; the O(h²) error of sigmoid/exp is ~1e-4 relative.
    constexpr float kStep = 1.0f / 64.0f;
    constexpr double kAtol = 1e-4, kRtol = 2e-3;  // float rounding of exp(l) up to ~20, divided by 2h
    for (size_t j = 0; j < scene.values.size(); ++j) {
      GaussianPly plus = scene, minus = scene;
      plus.values[j] += kStep;
      minus.values[j] -= kStep;
      const double h = static_cast<double>(plus.values[j]) - minus.values[j];
      const double fd = (loss(plus) - loss(minus)) / h;
      const double got = grad.values[j];
      const std::string& name = scene.properties[j % props.size()];
      ASSERT_TRUE(std::isfinite(got));
      EXPECT_LE(std::abs(got - fd), kAtol + kRtol * std::abs(fd))
          << "degree " << degree << " vertex " << j / props.size() << " property " << name << ": got " << got
          << " want " << fd;
      if (name == "nx" || name == "ny" || name == "nz" || name == "extra") {
        EXPECT_EQ(got, 0.0f) << name;
      }
    }
  }
}

TEST_F(GaussianPlyTest, StoredGradientsHandComputedChainRule) {
  GaussianPly scene = random_ply(0, 1, 1);
  scene.values[scene.index_of("opacity")] = 0.0f;                               // o = 0.5, do/dx = 0.25
  scene.values[scene.index_of("scale_1")] = static_cast<float>(std::log(4.0));  // s = 4
  const raster::Gaussians g = activate(scene);
  raster::GaussianGrads v;
  v.means = {1, 2, 3};
  v.quats = {4, 5, 6, 7};
  v.scales = {0, 0.5f, 0};
  v.opacities = {2};
  v.colors = {8, 9, 10};
  const GaussianPly d = stored_gradients(scene, g, v);
  auto at = [&](const char* name) { return d.values[d.index_of(name)]; };
  EXPECT_EQ(at("x"), 1);
  EXPECT_EQ(at("z"), 3);
  EXPECT_EQ(at("rot_0"), 4);
  EXPECT_EQ(at("rot_3"), 7);
  EXPECT_FLOAT_EQ(at("opacity"), 0.5f);  // 2 * 0.25
  EXPECT_FLOAT_EQ(at("scale_1"), 2.0f);  // 0.5 * 4
  EXPECT_EQ(at("f_dc_0"), 8);
  EXPECT_EQ(at("f_dc_2"), 10);
  EXPECT_EQ(at("nx"), 0);
  // Round trip of the gradient PLY itself (what --grad-out writes).
  write_gaussian_ply(file("grad.ply"), d);
  expect_bit_equal(read_gaussian_ply(file("grad.ply")), d);
}

TEST_F(GaussianPlyTest, StoredGradientsRejectMismatchedSizes) {
  const GaussianPly scene = random_ply(1, 3, 1);
  const raster::Gaussians g = activate(scene);
  raster::GaussianGrads v;
  v.means.resize(9);
  v.quats.resize(12);
  v.scales.resize(9);
  v.opacities.resize(3);
  v.colors.resize(36);
  EXPECT_NO_THROW(stored_gradients(scene, g, v));
  raster::GaussianGrads short_colors = v;
  short_colors.colors.resize(9);
  try {
    stored_gradients(scene, g, short_colors);
    FAIL();
  } catch (const std::runtime_error& e) {
    expect_contains(e.what(), {"grads.colors", "9 floats", "expected 36"});
  }
  raster::Gaussians wrong_degree = activate(random_ply(0, 3, 1));
  EXPECT_THROW(stored_gradients(scene, wrong_degree, v), std::runtime_error);
  raster::GaussianGrads short_quats = v;
  short_quats.quats.resize(11);
  try {
    stored_gradients(scene, g, short_quats);
    FAIL();
  } catch (const std::runtime_error& e) {
    expect_contains(e.what(), {"grads.quats", "11", "expected 12"});
  }
}

TEST_F(GaussianPlyTest, DeactivateRoundTripAndErrors) {
  const GaussianPly scene = random_ply(2, 20, 5);
  const raster::Gaussians g = activate(scene);
  const raster::Gaussians back = activate(deactivate(g));
  ASSERT_EQ(back.size(), g.size());
  EXPECT_EQ(back.means, g.means);
  EXPECT_EQ(back.colors, g.colors);
  for (size_t i = 0; i < g.size(); ++i) {
    EXPECT_NEAR(back.opacities[i], g.opacities[i], 1e-6);
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(back.scales[i * 3 + k], g.scales[i * 3 + k], 1e-6 * g.scales[i * 3 + k]);
  }
  raster::Gaussians bad = g;
  bad.opacities[7] = 1.0f;
  try {
    deactivate(bad);
    FAIL();
  } catch (const std::runtime_error& e) {
    expect_contains(e.what(), {"opacities[7]", "(0, 1)"});
  }
  bad = g;
  bad.color_mode = raster::ColorMode::features(3);
  EXPECT_THROW(deactivate(bad), std::runtime_error);
}

// The bundled demo scene (tools/make_sample_scene.py) must load, be SH degree 1 and sit in front of its camera.
TEST(SampleScene, LoadsAndIsVisibleFromItsCamera) {
  const char* root = std::getenv("HANDSPLAT_SOURCE_DIR");
  ASSERT_NE(root, nullptr) << "HANDSPLAT_SOURCE_DIR is set by CTest";
  const fs::path scenes = fs::path(root) / "data" / "scenes";
  const GaussianPly ply = read_gaussian_ply(scenes / "sample.ply");
  EXPECT_EQ(ply.properties, reference_properties(1));
  EXPECT_GE(ply.count, 15000u);
  EXPECT_LE(ply.count, 25000u);
  EXPECT_LT(fs::file_size(scenes / "sample.ply"), 2000000u);  // "< 2 MB", commit-sized
  EXPECT_EQ(sh_degree_of(ply), 1);
  const raster::Gaussians g = activate(ply);
  const raster::Camera cam = read_camera_json(scenes / "sample_camera.json");
  EXPECT_TRUE((cam.width == 320 && cam.height == 240) || (cam.width == 256 && cam.height == 256));
  size_t inside = 0;
  for (size_t i = 0; i < g.size(); ++i) {
    ASSERT_GT(g.opacities[i], 0.0f);
    ASSERT_LT(g.opacities[i], 1.0f);
    const Eigen::Vector4d pw(g.means[i * 3], g.means[i * 3 + 1], g.means[i * 3 + 2], 1.0);
    const Eigen::Vector4d pc = cam.world_to_camera * pw;
    if (pc.z() <= cam.near) continue;
    const double u = cam.fx * pc.x() / pc.z() + cam.cx, v = cam.fy * pc.y() / pc.z() + cam.cy;
    if (u >= 0 && u < cam.width && v >= 0 && v < cam.height) ++inside;
  }
  EXPECT_GT(inside, g.size() * 95 / 100) << "most of the sample scene should be in view";
}

}  // namespace
}  // namespace handsplat::io
