add_library(handsplat_cl STATIC
  binary_cache.cpp
  context.cpp
  device.cpp
  driver_quirks.cpp
  error.cpp
  kernel_source.cpp
  profiler.cpp
  queue.cpp)
target_link_libraries(handsplat_cl PUBLIC OpenCL::OpenCL OpenCL::HeadersCpp fmt::fmt Threads::Threads
                                   PRIVATE handsplat_kernels)
handsplat_register_library(handsplat_cl cl)
