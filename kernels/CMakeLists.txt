handsplat_embed_kernels(handsplat_kernels "${CMAKE_CURRENT_SOURCE_DIR}")
