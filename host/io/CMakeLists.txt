# File formats: PLY, EXR, PNG, camera JSON, .npy, meshes, sequences. PNG is written through libpng; decoding images
# and writing videos go through the media plugins (../plugins/), so nothing here needs imgcodecs or videoio at run time.
find_package(PNG REQUIRED)
handsplat_area_library(io DEPS handsplat_raster_types handsplat_vgg Eigen3::Eigen handsplat_opencv OpenEXR::OpenEXR nlohmann_json::nlohmann_json fmt::fmt PNG::PNG ${CMAKE_DL_LIBS})
target_compile_definitions(handsplat_io PRIVATE HANDSPLAT_PLUGIN_BUILD_DIR="${PROJECT_BINARY_DIR}")
add_dependencies(handsplat_io handsplat_image_codecs handsplat_video)
