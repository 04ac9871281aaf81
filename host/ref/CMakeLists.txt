# Plain C++ references of every kernel (double precision, Eigen only, no OpenCL): the oracle of the
# tests, the benchmarks and `handsplat selftest`. No layer of the reconstruction links it.
handsplat_area_library(ref DEPS handsplat_raster_types handsplat_vgg Eigen3::Eigen)
