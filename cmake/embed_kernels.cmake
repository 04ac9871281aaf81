# Embeds kernels/**/*.cl and *.clh into the library as byte arrays, and (where clang is present)
# syntax-checks every .cl file as OpenCL C 1.2 so a typo fails the build rather than a test.
# INCLUDE_DIR and HEADERS name host headers the kernels include too (include/handsplat/render_contract.h):
# embedded under their path relative to INCLUDE_DIR, which is how a kernel's #include names them.
find_program(HANDSPLAT_CLANG NAMES clang clang-15 clang-14)

function(handsplat_embed_kernels target kernel_dir)
  cmake_parse_arguments(E "" "INCLUDE_DIR" "HEADERS" ${ARGN})
  file(GLOB_RECURSE sources CONFIGURE_DEPENDS RELATIVE "${kernel_dir}" "${kernel_dir}/*.cl" "${kernel_dir}/*.clh")
  list(SORT sources)
  set(absolute "")
  foreach(src IN LISTS sources)
    list(APPEND absolute "${kernel_dir}/${src}")
  endforeach()
  set(include_flags "")
  foreach(h IN LISTS E_HEADERS)
    list(APPEND absolute "${E_INCLUDE_DIR}/${h}")
  endforeach()
  if(E_HEADERS)
    set(include_flags -I "${E_INCLUDE_DIR}")
  endif()
  set(out "${CMAKE_CURRENT_BINARY_DIR}/embedded_kernels.cpp")
  add_custom_command(
    OUTPUT "${out}"
    COMMAND ${CMAKE_COMMAND} -DKERNEL_DIR=${kernel_dir} "-DSOURCES=${sources}" -DHEADER_DIR=${E_INCLUDE_DIR}
            "-DHEADERS=${E_HEADERS}" -DOUT=${out}
            -P "${PROJECT_SOURCE_DIR}/cmake/embed_kernels_script.cmake"
    DEPENDS ${absolute} "${PROJECT_SOURCE_DIR}/cmake/embed_kernels_script.cmake"
    COMMENT "Embedding OpenCL kernels"
    VERBATIM)
  set(stamps "")
  file(MAKE_DIRECTORY "${CMAKE_CURRENT_BINARY_DIR}/syntax")
  if(HANDSPLAT_CLANG)
    foreach(src IN LISTS sources)
      if(src MATCHES "\\.cl$")
        string(MAKE_C_IDENTIFIER "${src}" id)
        set(stamp "${CMAKE_CURRENT_BINARY_DIR}/syntax/${id}.ok")
        add_custom_command(
          OUTPUT "${stamp}"
          COMMAND ${HANDSPLAT_CLANG} -x cl -cl-std=CL1.2 -Xclang -finclude-default-header -fsyntax-only
                  -Werror=implicit-function-declaration -I "${kernel_dir}" ${include_flags} "${kernel_dir}/${src}"
          COMMAND ${CMAKE_COMMAND} -E touch "${stamp}"
          DEPENDS ${absolute}
          COMMENT "Syntax-checking kernels/${src}"
          VERBATIM)
        list(APPEND stamps "${stamp}")
      endif()
    endforeach()
  endif()
  add_custom_target(${target}_syntax DEPENDS ${stamps})
  add_library(${target} STATIC "${out}")
  add_dependencies(${target} ${target}_syntax)
  target_link_libraries(${target} PRIVATE handsplat_warnings)
endfunction()
