# The media plugins (include/handsplat/io/plugins.hpp): modules loaded with dlopen, written next to the `handsplat`
# executable, where host/io/plugins.cpp looks for them. --as-needed keeps each to the OpenCV module it calls
# (handsplat_opencv names all four).
foreach(plugin IN ITEMS image_codecs video)
  set(target handsplat_${plugin})
  if(plugin STREQUAL "video")
    add_library(${target} MODULE video_writer.cpp)
  else()
    add_library(${target} MODULE ${plugin}.cpp)
  endif()
  handsplat_layer_headers(${target} PRIVATE io)  # the plugin interface, io/plugins.hpp, and nothing else
  target_link_libraries(${target} PRIVATE handsplat_opencv handsplat_warnings)
  target_link_options(${target} PRIVATE LINKER:--as-needed)
  set_target_properties(${target} PROPERTIES CXX_VISIBILITY_PRESET hidden LIBRARY_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}")
endforeach()
