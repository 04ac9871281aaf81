// The message a call throws, for tests of user-facing errors (STYLE.md: they name the file, the field,
// what was found and what was expected), or "(no exception)" when nothing is thrown, a marker that
// fails any comparison meant for a message.
#pragma once

#include <exception>
#include <string>

namespace handsplat::test {

template <typename F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(no exception)";
}

}  // namespace handsplat::test
