handsplat_embed_kernels(handsplat_kernels "${CMAKE_CURRENT_SOURCE_DIR}" INCLUDE_DIR "${PROJECT_SOURCE_DIR}/include"
                        HEADERS handsplat/render_contract.h handsplat/ops/raster/composite_layout.h)
