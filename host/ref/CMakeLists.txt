# Plain C++ references of every kernel (double precision, Eigen only, no OpenCL).
handsplat_area_library(ref DEPS handsplat_vgg Eigen3::Eigen)
