# Evaluation as HOLD does it: Chamfer, F-scores, ICP alignment, CD_h, MPJPE.
handsplat_area_library(eval DEPS handsplat_models handsplat_io Eigen3::Eigen fmt::fmt)
