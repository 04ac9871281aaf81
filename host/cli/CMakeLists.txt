# The `handsplat` executable: one file per subcommand, registered in main.cpp.
file(GLOB cli_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
add_executable(handsplat_cli ${cli_sources})
set_target_properties(handsplat_cli PROPERTIES OUTPUT_NAME handsplat RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}")
target_link_libraries(handsplat_cli PRIVATE handsplat CLI11::CLI11 handsplat_warnings)
# --as-needed: the libraries list OpenCV's imgcodecs and videoio (for the tests, which call them directly), but the
# program reaches them only through the media plugins, so they must not be mapped at every start (docs/startup.md).
target_link_options(handsplat_cli PRIVATE LINKER:--as-needed)
