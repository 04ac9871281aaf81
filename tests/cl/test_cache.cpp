// The on-disk program binary cache: a second context loads instead of compiling, options are part
// of the key, corrupt entries (bad checksum, or bytes the driver rejects) are discarded and rebuilt,
// and an entry another device or driver wrote never reaches this driver.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <optional>

#include "handsplat/cl/binary_cache.hpp"
#include "handsplat/cl/buffer.hpp"
#include "handsplat/cl/context.hpp"
#include "support/temp_dir.hpp"

namespace handsplat::test {
namespace {

namespace fs = std::filesystem;

class Cache : public ::testing::Test {
 protected:
  void SetUp() override {
    tmp_.emplace(test::TempDir::for_current_test("cache"));
    dir_ = tmp_->path();
    fs::remove(dir_);  // the cache creates its folder itself
    options_.cache_dir = dir_;
  }

  std::vector<fs::path> entries() const {
    std::vector<fs::path> out;
    if (fs::exists(dir_))
      for (const auto& e : fs::directory_iterator(dir_)) out.push_back(e.path());
    return out;
  }
  // Builds axpy in a fresh context and checks the kernel still computes.
  ocl::ProgramStats build_and_run(const std::string& options = {}) {
    ocl::Context ctx(options_);
    auto q = ctx.make_queue();
    ocl::Kernel k(ctx.program("util/axpy.cl", options), "axpy");
    std::vector<float> x(16, 2.f), y(16, 1.f);
    ocl::DeviceBuffer<float> dx(ctx, q, x), dy(ctx, q, y);
    k.args(cl_uint{16}, 3.f, dx.get(), dy.get());
    q.launch(k, cl::NDRange(8), cl::NDRange(8));
    EXPECT_FLOAT_EQ(dy.read(q)[15], 7.f);
    return ctx.stats();
  }

  std::optional<test::TempDir> tmp_;  // removed with the fixture
  fs::path dir_;
  ocl::ContextOptions options_;
};

TEST_F(Cache, SecondContextLoadsFromDisk) {
  const auto first = build_and_run();
  EXPECT_EQ(first.built_from_source, 1u);
  ASSERT_EQ(entries().size(), 1u);
  const auto second = build_and_run();
  EXPECT_EQ(second.loaded_from_disk, 1u);
  EXPECT_EQ(second.built_from_source, 0u);
}

TEST_F(Cache, OptionsArePartOfTheKey) {
  build_and_run();
  const auto other = build_and_run("-DHANDSPLAT_WG=32");
  EXPECT_EQ(other.built_from_source, 1u);
  EXPECT_EQ(entries().size(), 2u);
}

TEST_F(Cache, TruncatedEntryIsDiscardedAndRebuilt) {
  build_and_run();
  const auto entry = entries().at(0);
  fs::resize_file(entry, fs::file_size(entry) / 2);
  const auto stats = build_and_run();
  EXPECT_EQ(stats.built_from_source, 1u);
  EXPECT_EQ(stats.loaded_from_disk, 0u);
  EXPECT_EQ(build_and_run().loaded_from_disk, 1u);  // rewritten whole
}

// The identity Context records in its entries (host/cl/context.cpp).
std::string identity_of(const ocl::DeviceInfo& i) {
  return ocl::BinaryCache::identity(i.name, i.driver_version, i.platform_name + " " + i.platform_version);
}

TEST_F(Cache, EntryTheDriverRejectsIsDiscarded) {
  if (!ocl::driver_rejects_bad_binaries(ocl::Context(options_).info()))
    GTEST_SKIP() << "this driver aborts on a binary it cannot read instead of returning an error";
  build_and_run();
  const auto entry = entries().at(0);
  const std::string key = entry.stem().string();
  // A well-formed entry of this device (valid checksum) whose payload is not a program binary.
  ocl::BinaryCache cache(dir_);
  cache.store(key, identity_of(ocl::Context(options_).info()), std::vector<unsigned char>(256, 0xAB));
  const auto stats = build_and_run();
  EXPECT_EQ(stats.discarded_corrupt, 1u);
  EXPECT_EQ(stats.built_from_source, 1u);
  EXPECT_EQ(build_and_run().loaded_from_disk, 1u);
}

TEST_F(Cache, EntryAnotherDeviceWroteNeverReachesTheDriver) {
  build_and_run();
  const auto entry = entries().at(0);
  const std::string key = entry.stem().string();
  // Intact, under this key, but written by another driver: its bytes (not a binary this driver
  // reads; rusticl would abort on them) must be dropped before clCreateProgramWithBinary.
  const auto info = ocl::Context(options_).info();
  ocl::BinaryCache cache(dir_);
  cache.store(key, ocl::BinaryCache::identity(info.name, info.driver_version + "-other", info.platform_name),
              std::vector<unsigned char>(256, 0xAB));
  const auto stats = build_and_run();
  EXPECT_EQ(stats.discarded_foreign, 1u);
  EXPECT_EQ(stats.discarded_corrupt, 0u);
  EXPECT_EQ(stats.built_from_source, 1u);
  EXPECT_EQ(build_and_run().loaded_from_disk, 1u);
}

TEST(CacheEntry, IdentityMustMatchToLoad) {
  const test::TempDir tmp = test::TempDir::for_current_test("cache-entry");
  ocl::BinaryCache cache(tmp.path());
  const std::vector<unsigned char> bytes = {1, 2, 3, 4};
  const auto mine = ocl::BinaryCache::identity("dev", "1.0", "plat");
  cache.store("k", mine, bytes);
  EXPECT_EQ(cache.load("k", mine).value(), bytes);
  bool foreign = false;
  EXPECT_FALSE(cache.load("k", ocl::BinaryCache::identity("dev", "1.1", "plat"), &foreign).has_value());
  EXPECT_TRUE(foreign);
  EXPECT_FALSE(fs::exists(cache.path_of("k")));  // discarded
}

TEST_F(Cache, DisabledByEnvironment) {
  ::setenv("HANDSPLAT_CACHE", "off", 1);
  EXPECT_FALSE(ocl::default_cache_dir().has_value());
  ::unsetenv("HANDSPLAT_CACHE");
  ::setenv("XDG_CACHE_HOME", "/tmp/xdg-test", 1);
  EXPECT_EQ(ocl::default_cache_dir().value(), fs::path("/tmp/xdg-test/handsplat"));
  ::unsetenv("XDG_CACHE_HOME");
}

TEST(CacheKey, DependsOnEveryPart) {
  const auto k = ocl::BinaryCache::make_key("dev", "drv", "plat", "-O", "src");
  EXPECT_EQ(k.size(), 32u);
  EXPECT_NE(k, ocl::BinaryCache::make_key("dev2", "drv", "plat", "-O", "src"));
  EXPECT_NE(k, ocl::BinaryCache::make_key("dev", "drv", "plat", "-O", "src2"));
  EXPECT_NE(k, ocl::BinaryCache::make_key("dev", "drv", "plat", "-O2", "src"));
  EXPECT_NE(ocl::BinaryCache::make_key("ab", "c", "", "", ""), ocl::BinaryCache::make_key("a", "bc", "", "", ""));
}

}  // namespace
}  // namespace handsplat::test
