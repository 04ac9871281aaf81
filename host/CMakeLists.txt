# One static library per layer; each links only the layers below it, and sees only their headers
# (handsplat_layer_headers, cmake/area_library.cmake), so an include across the order fails to compile.
# From the bottom (host/README.md and STYLE.md, "Layers", say the same):
#   handsplat_kernels (embedded .cl) < cl (OpenCL runtime)
#   raster_types, vgg (plain data: camera, Gaussians, the LPIPS network's weights)
#   ref (double-precision references): tests, benchmarks and selftest only, never production code
#   io < models < ops (kernel wrappers, on cl and models) ; eval (on models)
#   train (on ops and eval) < batch, view < cli ; selftest (on ops and ref) < cli
# An area folder joins the build by holding a CMakeLists.txt that defines handsplat_<area> (usually
# through handsplat_area_library); `handsplat` aggregates them all for the executable.
function(handsplat_register_library target)
  target_link_libraries(${target} PRIVATE handsplat_warnings)
  handsplat_layer_headers(${target} PUBLIC ${ARGN})
  set_property(GLOBAL APPEND PROPERTY HANDSPLAT_LIBRARIES ${target})
endfunction()

# Camera and Gaussians (include/handsplat/raster/) and the render contract the kernels share
# (include/handsplat/render_contract.h): header-only, every layer from ref up uses them.
add_library(handsplat_raster_types INTERFACE)
target_link_libraries(handsplat_raster_types INTERFACE Eigen3::Eigen)
handsplat_layer_headers(handsplat_raster_types INTERFACE raster render_contract.h)

add_subdirectory(plugins)  # modules loaded at run time, not libraries to link
foreach(area IN ITEMS cl vgg ref io models ops eval train selftest batch view)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt")
    add_subdirectory(${area})
  endif()
endforeach()

get_property(libs GLOBAL PROPERTY HANDSPLAT_LIBRARIES)
add_library(handsplat INTERFACE)
target_link_libraries(handsplat INTERFACE ${libs})

add_subdirectory(cli)
