// End to end: a pickle shaped like the official MANO files (made by tests/models/test_convert_mano.py
// --make-fake), converted by tools/convert_mano.py, then read by the C++ loader (host/models/hand_model_io.cpp).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>

#include "handsplat/models/hand_model.hpp"
#include "models/hand_test_util.hpp"
#include "support/skip.hpp"
#include "support/temp_dir.hpp"

namespace {

namespace fs = std::filesystem;
using namespace handsplat::models;

TEST(ConvertMano, ConvertedFakeManoLoadsInCpp) {
  if (!fs::exists("/usr/bin/python3")) HANDSPLAT_SKIP_MISSING_TOOL("no /usr/bin/python3");
  const fs::path src = handsplat::test::source_dir();
  const handsplat::test::TempDir tmp = handsplat::test::TempDir::for_current_test("convert-mano");
  const fs::path& dir = tmp.path();
  const std::string py = "/usr/bin/python3 ";
  const std::string make = py + (src / "tests/models/test_convert_mano.py").string() + " --make-fake " + dir.string();
  ASSERT_EQ(std::system(make.c_str()), 0) << make;
  const std::string tool = py + (src / "tools/convert_mano.py").string() + " ";
  const std::string right = tool + (dir / "MANO_RIGHT.pkl").string() + " " + (dir / "right").string() + " > /dev/null";
  const std::string left = tool + (dir / "MANO_LEFT.pkl").string() + " " + (dir / "left").string() + " > /dev/null";
  const std::string fixed =
      tool + (dir / "MANO_LEFT.pkl").string() + " " + (dir / "fixed").string() + " --fix-left-shapedirs > /dev/null";
  ASSERT_EQ(std::system(right.c_str()), 0) << right;
  ASSERT_EQ(std::system(left.c_str()), 0) << left;
  ASSERT_EQ(std::system(fixed.c_str()), 0) << fixed;

  const HandModel r = HandModel::load(dir / "right");
  EXPECT_TRUE(r.is_right());
  EXPECT_EQ(r.num_vertices(), 778);
  EXPECT_EQ(r.num_faces(), 1538);
  EXPECT_FALSE(r.flat_hand_mean());
  EXPECT_EQ(r.data().fingertip_ids, (std::array<int, 5>{744, 320, 443, 554, 671}));
  const HandOutput out = r.forward(HandParams{});
  EXPECT_TRUE(out.vertices.allFinite());
  const HandModel l = HandModel::load(dir / "left"), lf = HandModel::load(dir / "fixed");
  EXPECT_FALSE(l.is_right());
  for (int v = 0; v < l.num_vertices(); ++v) {
    ASSERT_EQ(lf.data().shapedirs.row(3 * v), -l.data().shapedirs.row(3 * v)) << "vertex " << v;
    ASSERT_EQ(lf.data().shapedirs.row(3 * v + 1), l.data().shapedirs.row(3 * v + 1)) << "vertex " << v;
  }
}

}  // namespace
