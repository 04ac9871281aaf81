# Hand model (MANO-compatible layer), objects, procedural assets, synthetic sequences.
handsplat_area_library(models DEPS handsplat_io Eigen3::Eigen fmt::fmt)
