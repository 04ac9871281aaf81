// Skipping a test because something it needs is not installed (a Python module, an encoder): a skip
// on a developer's machine, a failure under CI=true, where tools/setup.sh has installed everything
// and a skip would hide a broken set-up. The batch, tools and view tests written in Python and Node
// follow the same rule with exit code 77.
#pragma once

#include <gtest/gtest.h>

#include <cstdlib>
#include <string>

namespace handsplat::test {

inline bool ci() {
  const char* v = std::getenv("CI");
  return v && std::string(v) == "true";
}

}  // namespace handsplat::test

// HANDSPLAT_SKIP_MISSING_TOOL("no /usr/bin/python3"): a statement inside a TEST body that ends it.
#define HANDSPLAT_SKIP_MISSING_TOOL(why)                                                     \
  do {                                                                                       \
    if (::handsplat::test::ci()) {                                                           \
      GTEST_FAIL() << why << " (CI=true: a missing tool fails, tools/setup.sh installs it)"; \
    } else {                                                                                 \
      GTEST_SKIP() << why;                                                                   \
    }                                                                                        \
  } while (0)
