/* The layout of what the compositing kernels keep per Gaussian: the backward pass's per-pair partials
   and the local memory of both passes. Read by the kernels (embedded with them and included as
   "handsplat/ops/raster/composite_layout.h": raster_defs.clh, composite_common.clh, which checks each
   kernel's __local objects against it at build time) and by the host wrapper that sizes the partial
   buffers and the batch that fits the device's local memory (host/ops/raster/rasterizer.cpp). Plain
   C preprocessor only, like render_contract.h. Sizes count 4-byte words (float, int, uint). */
#ifndef HANDSPLAT_COMPOSITE_LAYOUT_H
#define HANDSPLAT_COMPOSITE_LAYOUT_H

/* Per-pair gradient partials, written by rasterize_backward and summed per Gaussian by
   sum_gaussian_partials, offsets of each value: */
#define HANDSPLAT_PARTIAL_U 0       /* dL/du */
#define HANDSPLAT_PARTIAL_V 1       /* dL/dv */
#define HANDSPLAT_PARTIAL_CONIC 2   /* [3] dL/dconic (00, 01, 11) */
#define HANDSPLAT_PARTIAL_OPACITY 5 /* dL/dopacity */
#define HANDSPLAT_PARTIAL_DEPTH 6   /* dL/ddepth */
#define HANDSPLAT_PARTIAL_COLOR 7   /* [channels] dL/dcolour, the last field */
#define HANDSPLAT_PARTIALS(channels) (HANDSPLAT_PARTIAL_COLOR + (channels))

#if HANDSPLAT_PARTIAL_V != HANDSPLAT_PARTIAL_U + 1 || HANDSPLAT_PARTIAL_CONIC != HANDSPLAT_PARTIAL_V + 1 || \
    HANDSPLAT_PARTIAL_OPACITY != HANDSPLAT_PARTIAL_CONIC + 3 ||                                             \
    HANDSPLAT_PARTIAL_DEPTH != HANDSPLAT_PARTIAL_OPACITY + 1 || HANDSPLAT_PARTIAL_COLOR != HANDSPLAT_PARTIAL_DEPTH + 1
#error "composite_layout.h: the partials' fields overlap or leave a gap"
#endif

/* What rasterize_backward stages in local memory per (Gaussian of the batch, work-item) and sums over
   the tile's work-items into the partials: dL/dcolour, dL/dopacity, dL/ddepth and the moments
   S_m = Σ dL/dpower·dx^m (m = 0, 1, 2) over the work-item's pixels (raster_defs.clh says why). */
#define HANDSPLAT_STAGE_COLOR 0 /* [channels] */
#define HANDSPLAT_STAGE_OPACITY(channels) (channels)
#define HANDSPLAT_STAGE_DEPTH(channels) ((channels) + 1)
#define HANDSPLAT_STAGE_S0(channels) ((channels) + 2)
#define HANDSPLAT_STAGE_S1(channels) ((channels) + 3)
#define HANDSPLAT_STAGE_S2(channels) ((channels) + 4)
#define HANDSPLAT_STAGED(channels) ((channels) + 5)

/* The Batch of kernels/raster/composite_common.clh, per staged Gaussian: 10 floats (u, v, conic ×3,
   opacity, depth, box half-height, the row skip's two slice constants), `channels` colours, 2
   uints (emission and Gaussian index) and a mask of one bit per row of a tile of `rows` rows. */
#define HANDSPLAT_ROW_MASK_WORDS(rows) (((rows) + 31) / 32)
#define HANDSPLAT_BATCH_WORDS(channels, rows) (12 + (channels) + HANDSPLAT_ROW_MASK_WORDS(rows))

/* rasterize_forward's local memory: the batch and the busy flags, one per work-item where a work-item
   is a whole row (items_x == 1, the lanes shape), else two used in turn (the pixel shape). */
#define HANDSPLAT_FORWARD_LOCAL_WORDS(batch, items_x, items, channels) \
  ((batch)*HANDSPLAT_BATCH_WORDS(channels, (items) / (items_x)) + ((items_x) == 1 ? (items) : 2))

/* rasterize_backward's local memory: the batch, the staged values per (Gaussian of the batch,
   work-item) and each work-item's list count. */
#define HANDSPLAT_BACKWARD_LOCAL_WORDS(batch, items_x, items, channels)                                          \
  ((batch)*HANDSPLAT_BATCH_WORDS(channels, (items) / (items_x)) + (batch) * (items)*HANDSPLAT_STAGED(channels) + \
   (items))

#endif
