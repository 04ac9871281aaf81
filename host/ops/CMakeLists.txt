# Host wrappers of the OpenCL kernels, one per operation.
handsplat_area_library(ops DEPS handsplat_cl handsplat_ref Eigen3::Eigen fmt::fmt)
