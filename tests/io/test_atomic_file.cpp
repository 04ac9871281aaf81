// Tests for the shared atomic writer (host/io/atomic_file.cpp): success, replacement of an existing file,
// no temporary left behind after a failure inside the writer or a failed rename, messages naming the target,
// and the temporary name keeping the target's folder and extension.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "handsplat/io/atomic_file.hpp"
#include "support/temp_dir.hpp"

namespace handsplat::io {
namespace {

namespace fs = std::filesystem;

class AtomicFileTest : public ::testing::Test {
 protected:
  std::vector<std::string> entries() const { return tmp_.entries(); }
  static std::string read(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  }

  test::TempDir tmp_ = test::TempDir::for_current_test("atomic");
  const fs::path& dir_ = tmp_.path();
};

TEST_F(AtomicFileTest, WritesBytesVerbatimAndLeavesOnlyTheTarget) {
  const fs::path p = dir_ / "out.bin";
  const std::string bytes("a\0b\r\n\xff", 6);  // NUL, CRLF and a high byte survive binary mode
  write_file_atomically(p, bytes);
  EXPECT_EQ(read(p), bytes);
  EXPECT_EQ(entries(), std::vector<std::string>{"out.bin"});
}

TEST_F(AtomicFileTest, EmptyContentGivesAnEmptyFile) {
  const fs::path p = dir_ / "empty.txt";
  write_file_atomically(p, "");
  ASSERT_TRUE(fs::exists(p));
  EXPECT_EQ(fs::file_size(p), 0u);
  EXPECT_EQ(entries().size(), 1u);
}

TEST_F(AtomicFileTest, ReplacesAnExistingFile) {
  const fs::path p = dir_ / "data.json";
  write_file_atomically(p, "a much longer first version\n");
  write_file_atomically(p, "v2\n");
  EXPECT_EQ(read(p), "v2\n");  // replaced, not overwritten in place (no tail of the longer version)
  EXPECT_EQ(entries(), std::vector<std::string>{"data.json"});
}

TEST_F(AtomicFileTest, WriterSeesAHiddenTemporaryBesideTheTargetWithItsExtension) {
  const fs::path p = dir_ / "image.exr";
  fs::path seen;
  write_atomically(p, [&](const fs::path& tmp) {
    seen = tmp;
    EXPECT_FALSE(fs::exists(p)) << "the target must not exist before the rename";
    std::ofstream(tmp) << "x";
  });
  EXPECT_EQ(seen.parent_path(), dir_);
  EXPECT_EQ(seen.extension(), ".exr");
  const std::string name = seen.filename().string();
  EXPECT_EQ(name.rfind(".image.exr.tmp", 0), 0u) << name;
  EXPECT_NE(name.find(std::to_string(::getpid())), std::string::npos) << name;
  EXPECT_FALSE(fs::exists(seen));
  EXPECT_EQ(read(p), "x");
}

TEST_F(AtomicFileTest, TemporaryNamesAreFreshAndKeepNoOrOddExtensions) {
  std::set<std::string> names;
  for (int i = 0; i < 5; ++i) names.insert(temp_path_beside(dir_ / "a.tar.gz").filename().string());
  EXPECT_EQ(names.size(), 5u);
  EXPECT_EQ(temp_path_beside(dir_ / "a.tar.gz").extension(), ".gz");
  // Without an extension nothing is appended after the counter (the name's ".tmp<pid>_<n>" is then what
  // filesystem::extension reports, which no writer sniffs).
  const std::string bare = temp_path_beside(dir_ / "noext").filename().string();
  const std::string prefix = ".noext.tmp" + std::to_string(::getpid()) + "_";
  ASSERT_EQ(bare.rfind(prefix, 0), 0u) << bare;
  EXPECT_EQ(bare.substr(prefix.size()).find_first_not_of("0123456789"), std::string::npos) << bare;
  // A bare file name stays relative, so it lands in the working folder like the target.
  EXPECT_EQ(temp_path_beside("plain.txt").parent_path(), fs::path());
}

TEST_F(AtomicFileTest, FailureInsideWriterLeavesNothingAndNamesTheFile) {
  const fs::path p = dir_ / "frame.png";
  try {
    write_atomically(p, [](const fs::path& tmp) {
      std::ofstream(tmp) << "partial";
      throw std::runtime_error("encoder exploded");
    });
    FAIL() << "expected an exception";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(p.string()), std::string::npos) << what;
    EXPECT_NE(what.find("encoder exploded"), std::string::npos) << what;
    EXPECT_EQ(what.find(p.string()), what.rfind(p.string())) << "the path is named once: " << what;
  }
  EXPECT_TRUE(entries().empty());
}

TEST_F(AtomicFileTest, FailureKeepsTheOldFileIntact) {
  const fs::path p = dir_ / "keep.txt";
  write_file_atomically(p, "old");
  EXPECT_THROW(write_atomically(p,
                                [&](const fs::path& tmp) {
                                  std::ofstream(tmp) << "new but broken";
                                  throw std::runtime_error(p.string() + ": already named");
                                }),
               std::runtime_error);
  EXPECT_EQ(read(p), "old");
  EXPECT_EQ(entries(), std::vector<std::string>{"keep.txt"});
}

TEST_F(AtomicFileTest, MessageThatNamesTheFileIsPassedThroughUnchanged) {
  const fs::path p = dir_ / "m.npy";
  try {
    write_atomically(p, [&](const fs::path&) { throw std::runtime_error(p.string() + ": field 'x' is bad"); });
    FAIL() << "expected an exception";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()), p.string() + ": field 'x' is bad");
  }
}

TEST_F(AtomicFileTest, NonStandardExceptionIsRethrownAndTemporaryRemoved) {
  const fs::path p = dir_ / "odd.bin";
  EXPECT_THROW(write_atomically(p,
                                [](const fs::path& tmp) {
                                  std::ofstream(tmp) << "x";
                                  throw 42;
                                }),
               int);
  EXPECT_TRUE(entries().empty());
}

TEST_F(AtomicFileTest, FailedRenameRemovesTemporaryAndNamesTheFile) {
  // A non-empty folder at the target path makes the rename fail after the writer succeeded.
  const fs::path p = dir_ / "blocked";
  fs::create_directories(p / "inside");
  try {
    write_file_atomically(p, "bytes");
    FAIL() << "expected an exception";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(p.string()), std::string::npos) << what;
    EXPECT_NE(what.find("cannot move temporary file into place"), std::string::npos) << what;
  }
  EXPECT_EQ(entries(), std::vector<std::string>{"blocked"});
  EXPECT_TRUE(fs::is_directory(p / "inside"));
}

TEST_F(AtomicFileTest, MissingFolderFailsWithAMessageNamingTheFile) {
  const fs::path p = dir_ / "no_such_folder" / "x.txt";
  try {
    write_file_atomically(p, "bytes");
    FAIL() << "expected an exception";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind(p.string(), 0), 0u) << what;
    EXPECT_NE(what.find("cannot open temporary file"), std::string::npos) << what;
  }
  EXPECT_TRUE(entries().empty());
}

}  // namespace
}  // namespace handsplat::io
