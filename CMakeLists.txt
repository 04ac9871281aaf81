# handsplat: two hands and an object from monocular video as 3D Gaussian splats, on any OpenCL device.
cmake_minimum_required(VERSION 3.25)
project(handsplat VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(HANDSPLAT_BUILD_TESTS "Build the test suite" ON)
option(HANDSPLAT_BUILD_BENCH "Build the benchmarks" ON)
option(HANDSPLAT_WERROR "Treat warnings in project code as errors" OFF)

# Every dependency comes from a Debian 12 package (see tools/setup.sh); nothing is fetched.
find_package(OpenCL REQUIRED)
find_package(OpenCLHeaders REQUIRED)
find_package(OpenCLHeadersCpp REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
include(cmake/find_opencv_modules.cmake)
find_package(OpenEXR REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)
find_package(Threads REQUIRED)

# Warnings apply to project targets only; imported targets are SYSTEM includes.
add_library(handsplat_warnings INTERFACE)
target_compile_options(handsplat_warnings INTERFACE -Wall -Wextra -Wpedantic $<$<BOOL:${HANDSPLAT_WERROR}>:-Werror>)

include(cmake/embed_kernels.cmake)
include(cmake/area_library.cmake)

add_subdirectory(kernels)
add_subdirectory(host)

if(HANDSPLAT_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(HANDSPLAT_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
