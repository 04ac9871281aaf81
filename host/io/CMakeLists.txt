# File formats: PLY, EXR, PNG, camera JSON, .npy, meshes, sequences.
handsplat_area_library(io DEPS handsplat_raster_types handsplat_vgg Eigen3::Eigen handsplat_opencv OpenEXR::OpenEXR nlohmann_json::nlohmann_json fmt::fmt)
