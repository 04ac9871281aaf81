# handsplat_layer_headers(<target> <PUBLIC|INTERFACE|PRIVATE> <area>...): <target> sees the public headers
# of its own areas, include/handsplat/<area>/ (or a single header directly in include/handsplat/, named
# with its extension), and nothing else of include/: each is linked into a folder of the build tree that
# belongs to <target> alone. A target reaches another layer's headers
# only by linking that layer, so an include the layering does not allow fails the build
# ("handsplat/train/...: No such file") instead of passing unnoticed.
function(handsplat_layer_headers target scope)
  set(dir "${PROJECT_BINARY_DIR}/layer_include/${target}")
  file(MAKE_DIRECTORY "${dir}/handsplat")
  foreach(area IN LISTS ARGN)
    set(link "${dir}/handsplat/${area}")
    if(NOT IS_SYMLINK "${link}")
      file(REMOVE_RECURSE "${link}")
      file(CREATE_LINK "${PROJECT_SOURCE_DIR}/include/handsplat/${area}" "${link}" SYMBOLIC)
    endif()
  endforeach()
  target_include_directories(${target} ${scope} "${dir}")
endfunction()

# handsplat_area_library(<area> DEPS ...): a static library handsplat_<area> from every .cpp under
# host/<area>/ (recursively), so adding a file needs no CMake edit, with the headers of
# include/handsplat/<area>/. DEPS are the layers below it that its headers and sources include (and
# the external libraries), all PUBLIC: a header of this layer may include theirs.
function(handsplat_area_library area)
  cmake_parse_arguments(A "" "" "DEPS" ${ARGN})
  file(GLOB_RECURSE sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
  set(target handsplat_${area})
  add_library(${target} STATIC ${sources})
  target_link_libraries(${target} PUBLIC ${A_DEPS})
  handsplat_register_library(${target} ${area})
endfunction()
