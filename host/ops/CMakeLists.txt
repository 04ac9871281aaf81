# Host wrappers of the OpenCL kernels, one per operation.
handsplat_area_library(ops DEPS handsplat_cl handsplat_models handsplat_raster_types handsplat_vgg Eigen3::Eigen fmt::fmt)
