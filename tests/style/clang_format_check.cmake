# style.clang_format: every tracked C++ and OpenCL source (git ls-files in SOURCE_DIR: *.cpp, *.hpp, *.h,
# *.cl, *.clh) as .clang-format lays it out, checked by `clang-format --dry-run -Werror`; fails naming
# each file that differs (`clang-format -i FILE` fixes it). Without git (a source archive) it globs.
# Arguments: -DSOURCE_DIR=... -DCLANG_FORMAT=...
cmake_policy(SET CMP0007 NEW)

if(NOT CLANG_FORMAT)
  message(FATAL_ERROR "CLANG_FORMAT is not set (tests/style/CMakeLists.txt finds it)")
endif()

find_program(GIT git)
set(files "")
if(GIT AND EXISTS "${SOURCE_DIR}/.git")
  execute_process(COMMAND ${GIT} ls-files -- "*.cpp" "*.hpp" "*.h" "*.cl" "*.clh"
                  WORKING_DIRECTORY "${SOURCE_DIR}" OUTPUT_VARIABLE listed RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "git ls-files failed in ${SOURCE_DIR}")
  endif()
  string(REPLACE "\n" ";" files "${listed}")
else()
  file(GLOB_RECURSE files RELATIVE "${SOURCE_DIR}" "${SOURCE_DIR}/host/*.[ch]pp" "${SOURCE_DIR}/include/*.h" "${SOURCE_DIR}/include/*.hpp"
       "${SOURCE_DIR}/tests/*.[ch]pp" "${SOURCE_DIR}/bench/*.[ch]pp" "${SOURCE_DIR}/kernels/*.cl"
       "${SOURCE_DIR}/kernels/*.clh")
endif()
list(FILTER files EXCLUDE REGEX "^$")
list(LENGTH files count)

# One clang-format run per batch of files keeps the command line short and the check to a few seconds.
set(bad "")
set(batch "")
set(index 0)
foreach(f IN LISTS files)
  list(APPEND batch "${f}")
  math(EXPR index "${index} + 1")
  list(LENGTH batch n)
  if(n EQUAL 64 OR index EQUAL count)
    execute_process(COMMAND ${CLANG_FORMAT} --dry-run -Werror --style=file ${batch}
                    WORKING_DIRECTORY "${SOURCE_DIR}" ERROR_VARIABLE err OUTPUT_QUIET RESULT_VARIABLE rc)
    if(NOT rc EQUAL 0)
      # Each difference is reported as "<file>:<line>:<col>: error: code should be clang-formatted".
      string(REGEX MATCHALL "[^\n:]+:[0-9]+:[0-9]+: error" hits "${err}")
      foreach(h IN LISTS hits)
        string(REGEX REPLACE ":[0-9]+:[0-9]+: error$" "" file "${h}")
        list(APPEND bad "${file}")
      endforeach()
      if(NOT hits)
        message(FATAL_ERROR "clang-format failed:\n${err}")
      endif()
    endif()
    set(batch "")
  endif()
endforeach()

list(REMOVE_DUPLICATES bad)
list(LENGTH bad nbad)
if(nbad GREATER 0)
  list(JOIN bad "\n  " shown)
  message(FATAL_ERROR "${nbad} of ${count} files differ from .clang-format (clang-format -i FILE fixes each):\n  ${shown}")
endif()
message("all ${count} files as .clang-format lays them out")
