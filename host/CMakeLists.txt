# One static library per layer, each depending only on those below it (see ../shared STYLE):
#   cl (runtime) < ref (plain C++ references) < io < models < ops (kernel wrappers) < eval < train < batch, view < cli;
#   selftest sits on ops and ref alone.
# An area folder joins the build by holding a CMakeLists.txt that defines handsplat_<area> and calls
# handsplat_register_library(); `handsplat` aggregates them all.
function(handsplat_register_library target)
  target_include_directories(${target} PUBLIC "${PROJECT_SOURCE_DIR}/include")
  target_link_libraries(${target} PRIVATE handsplat_warnings)
  set_property(GLOBAL APPEND PROPERTY HANDSPLAT_LIBRARIES ${target})
endfunction()

foreach(area IN ITEMS cl vgg ref io models ops eval train selftest batch view)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt")
    add_subdirectory(${area})
  endif()
endforeach()

get_property(libs GLOBAL PROPERTY HANDSPLAT_LIBRARIES)
add_library(handsplat INTERFACE)
target_link_libraries(handsplat INTERFACE ${libs})

add_subdirectory(cli)
