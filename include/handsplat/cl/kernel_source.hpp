// Kernel sources embedded at build time from kernels/ (cmake/embed_kernels.cmake), with their
// #include "..." lines inlined and #line markers kept so build logs name the real file and line.
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace handsplat::ocl {

// Paths relative to kernels/, e.g. "raster/rasterize_forward.cl". Throws if unknown.
std::string kernel_source(std::string_view file);
std::vector<std::string> kernel_files();  // every embedded path, in that form

// Inlines includes of `text` (named `file`) against the embedded files; exposed for tests.
std::string inline_includes(std::string_view file, std::string_view text);

}  // namespace handsplat::ocl
