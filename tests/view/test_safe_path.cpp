// resolve_inside (host/view/safe_path.cpp): files inside the root are found, whatever leaves it is
// refused before or after resolving links, and what is not a regular file inside is missing.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "handsplat/view/safe_path.hpp"
#include "support/temp_dir.hpp"

namespace handsplat::view {
namespace {

namespace fs = std::filesystem;

class SafePathTest : public ::testing::Test {
 protected:
  void SetUp() override {
    fs::create_directories(root_ / "renders");
    fs::create_directories(tmp_.path() / "out2");
    for (const fs::path& p : {root_ / "summary.json", root_ / "renders" / "000001.png", tmp_.path() / "secret.txt",
                              tmp_.path() / "out2" / "x.txt"})
      std::ofstream(p) << "x";
  }
  test::TempDir tmp_ = test::TempDir::for_current_test("safe-path");
  const fs::path root_ = tmp_.path() / "out";
};

TEST_F(SafePathTest, FindsFilesInside) {
  const auto r = resolve_inside(root_, "renders/000001.png");
  EXPECT_EQ(r.check, PathCheck::kFile);
  EXPECT_EQ(r.file, fs::canonical(root_ / "renders" / "000001.png"));
  // Empty and "." segments (a leading or doubled slash) stay inside.
  EXPECT_EQ(resolve_inside(root_, "/summary.json").check, PathCheck::kFile);
  EXPECT_EQ(resolve_inside(root_, "./renders//000001.png").check, PathCheck::kFile);
}

TEST_F(SafePathTest, RefusesDotDotEvenWhenItWouldLandInside) {
  EXPECT_EQ(resolve_inside(root_, "../secret.txt").check, PathCheck::kOutside);
  EXPECT_EQ(resolve_inside(root_, "renders/../../secret.txt").check, PathCheck::kOutside);
  EXPECT_EQ(resolve_inside(root_, "renders/../summary.json").check, PathCheck::kOutside);
  EXPECT_EQ(resolve_inside(root_, "..").check, PathCheck::kOutside);
}

TEST_F(SafePathTest, RefusesBackslashesAndNul) {
  EXPECT_EQ(resolve_inside(root_, "..\\secret.txt").check, PathCheck::kOutside);
  EXPECT_EQ(resolve_inside(root_, std::string("summary.json\0.png", 17)).check, PathCheck::kOutside);
}

TEST_F(SafePathTest, RefusesLinksThatPointOutside) {
  fs::create_symlink(tmp_.path() / "secret.txt", root_ / "link.txt");
  fs::create_directory_symlink(tmp_.path() / "out2", root_ / "linked_dir");
  EXPECT_EQ(resolve_inside(root_, "link.txt").check, PathCheck::kOutside);
  EXPECT_EQ(resolve_inside(root_, "linked_dir/x.txt").check, PathCheck::kOutside);
  // A link that stays inside is followed.
  fs::create_symlink(root_ / "summary.json", root_ / "alias.json");
  EXPECT_EQ(resolve_inside(root_, "alias.json").check, PathCheck::kFile);
}

TEST_F(SafePathTest, ASiblingWithTheRootAsPrefixIsOutside) {
  // "/tmp/.../out2" starts with the characters of "/tmp/.../out" but is not inside it.
  fs::create_directory_symlink(tmp_.path() / "out2", root_ / "sibling");
  EXPECT_EQ(resolve_inside(root_, "sibling/x.txt").check, PathCheck::kOutside);
}

TEST_F(SafePathTest, FoldersAndAbsentFilesAreMissing) {
  EXPECT_EQ(resolve_inside(root_, "renders").check, PathCheck::kMissing);
  EXPECT_EQ(resolve_inside(root_, "").check, PathCheck::kMissing);
  EXPECT_EQ(resolve_inside(root_, "nothing.json").check, PathCheck::kMissing);
  EXPECT_EQ(resolve_inside(tmp_.path() / "absent_root", "summary.json").check, PathCheck::kMissing);
}

}  // namespace
}  // namespace handsplat::view
