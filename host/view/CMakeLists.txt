# `handsplat view`'s server: an output folder reopened for the browser, the formats the page reads, and
# the HTTP routes (cpp-httplib from Debian's libcpp-httplib-dev). The page itself lives in viewer/.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
handsplat_area_library(view DEPS handsplat_train handsplat_io PkgConfig::HTTPLIB)
target_compile_definitions(handsplat_view PRIVATE HANDSPLAT_VIEWER_SOURCE_DIR="${PROJECT_SOURCE_DIR}/viewer")
