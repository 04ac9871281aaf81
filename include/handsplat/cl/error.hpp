// OpenCL failures as exceptions whose message reads "<call>: <CL_SYMBOLIC_NAME> (<code>)", plus the
// build log for program builds. Partners: host/cl/error.cpp (names), every host wrapper (callers).
#pragma once

#include <stdexcept>
#include <string>
#include <string_view>

#include "handsplat/cl/opencl.hpp"

namespace handsplat::ocl {

// Symbolic name of an OpenCL error code ("CL_OUT_OF_RESOURCES"), or "CL_UNKNOWN_ERROR".
std::string_view error_name(cl_int code);

class ClError : public std::runtime_error {
 public:
  ClError(std::string call, cl_int code, std::string detail = {});
  const std::string& call() const noexcept { return call_; }
  cl_int code() const noexcept { return code_; }

 private:
  std::string call_;
  cl_int code_;
};

// A program that failed to compile; what() carries the kernel file name and the full build log.
class BuildError : public ClError {
 public:
  BuildError(std::string file, cl_int code, std::string log);
  const std::string& log() const noexcept { return log_; }

 private:
  std::string log_;
};

// Throws ClError when code != CL_SUCCESS.
inline void check(cl_int code, const char* call) {
  if (code != CL_SUCCESS) throw ClError(call, code);
}

// Converts the bindings' cl::Error (which carries only the call) into a ClError with the name.
[[noreturn]] void rethrow(const cl::Error& e);

// Runs f, turning any cl::Error it raises into ClError. Every public runtime entry point uses it.
template <class F>
decltype(auto) guarded(F&& f) {
  try {
    return f();
  } catch (const cl::Error& e) {
    rethrow(e);
  }
}

}  // namespace handsplat::ocl
