# Many sequences as one batch: the manifest, the runner (resume, skip, record failures) and the report.
handsplat_area_library(batch DEPS handsplat_train handsplat_eval handsplat_io)
