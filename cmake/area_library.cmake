# handsplat_area_library(<area> DEPS ...): a static library handsplat_<area> from every .cpp under
# host/<area>/ (recursively), so adding a file needs no CMake edit. Areas without sources yet are
# header-only INTERFACE libraries.
function(handsplat_area_library area)
  cmake_parse_arguments(A "" "" "DEPS" ${ARGN})
  file(GLOB_RECURSE sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
  set(target handsplat_${area})
  if(sources)
    add_library(${target} STATIC ${sources})
    target_link_libraries(${target} PUBLIC ${A_DEPS})
    handsplat_register_library(${target})
  else()
    add_library(${target} INTERFACE)
    target_include_directories(${target} INTERFACE "${PROJECT_SOURCE_DIR}/include")
    target_link_libraries(${target} INTERFACE ${A_DEPS})
  endif()
endfunction()
