# Agents, losses, optimiser, scheduler and the two-stage trainer.
handsplat_area_library(train DEPS handsplat_ops handsplat_models handsplat_eval handsplat_io)
