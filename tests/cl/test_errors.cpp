// Error paths of the runtime: build logs with file names, symbolic error names, missing kernels.
#include <gtest/gtest.h>

#include "handsplat/cl/error.hpp"
#include "handsplat/cl/kernel_source.hpp"
#include "support/cl_fixture.hpp"

namespace handsplat::test {
namespace {

class Errors : public ClTest {};

TEST(ErrorNames, AreSymbolic) {
  EXPECT_EQ(ocl::error_name(CL_OUT_OF_RESOURCES), "CL_OUT_OF_RESOURCES");
  EXPECT_EQ(ocl::error_name(CL_INVALID_WORK_GROUP_SIZE), "CL_INVALID_WORK_GROUP_SIZE");
  EXPECT_EQ(ocl::error_name(-12345), "CL_UNKNOWN_ERROR");
  const ocl::ClError e("clFoo", CL_INVALID_VALUE);
  EXPECT_STREQ(e.what(), "clFoo: CL_INVALID_VALUE (-30)");
}

TEST_F(Errors, SyntaxErrorCarriesBuildLogAndFileName) {
  const std::string bad = "__kernel void broken(__global float* x) {\n  x[0] = 1.0f +;\n}\n";
  try {
    ctx_.program_from_source("test/broken_kernel.cl", bad);
    FAIL() << "expected BuildError";
  } catch (const ocl::BuildError& e) {
    const std::string msg = e.what();
    EXPECT_EQ(e.code(), CL_BUILD_PROGRAM_FAILURE);
    EXPECT_NE(msg.find("broken_kernel.cl"), std::string::npos) << msg;
    EXPECT_NE(msg.find("CL_BUILD_PROGRAM_FAILURE"), std::string::npos) << msg;
    EXPECT_NE(e.log().find("error"), std::string::npos) << e.log();
    // #line markers make the compiler report the real file and line.
    EXPECT_NE(e.log().find("broken_kernel.cl:2"), std::string::npos) << e.log();
  }
}

TEST_F(Errors, UnknownKernelNameIsNamed) {
  try {
    ocl::Kernel k(ctx_.program("util/axpy.cl"), "no_such_kernel");
    FAIL() << "expected ClError";
  } catch (const ocl::ClError& e) {
    EXPECT_EQ(e.code(), CL_INVALID_KERNEL_NAME);
    EXPECT_NE(std::string(e.what()).find("CL_INVALID_KERNEL_NAME"), std::string::npos);
  }
}

TEST(KernelSource, IncludesAreInlinedWithLineMarkers) {
  const auto src = ocl::kernel_source("util/axpy.cl");
  EXPECT_NE(src.find("#line 1 \"common/defs.clh\""), std::string::npos);
  EXPECT_NE(src.find("HANDSPLAT_COMMON_DEFS_CLH"), std::string::npos);
  EXPECT_EQ(src.find("#include"), std::string::npos);
  EXPECT_THROW(ocl::kernel_source("no/such.cl"), std::runtime_error);
  EXPECT_THROW(ocl::inline_includes("x.cl", "#include \"missing.clh\"\n"), std::runtime_error);
  const auto files = ocl::kernel_files();
  EXPECT_NE(std::find(files.begin(), files.end(), "util/axpy.cl"), files.end());
}

}  // namespace
}  // namespace handsplat::test
