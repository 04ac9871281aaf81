# The `handsplat` executable: one file per subcommand, registered in main.cpp.
file(GLOB cli_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
add_executable(handsplat_cli ${cli_sources})
set_target_properties(handsplat_cli PROPERTIES OUTPUT_NAME handsplat RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}")
target_link_libraries(handsplat_cli PRIVATE handsplat CLI11::CLI11 handsplat_warnings)
