// The windows L_basic's LPIPS compares in one evaluation, drawn as the released code's PatchSampler
// does (On-JungWoan/BIGS bigs/utils/sampler.py): with probability in_mask for the whole draw, `patches`
// distinct pixels of the mask become the windows' centres; otherwise the windows lie anywhere in the
// frame. Two departures, both where the released sampler fails or cannot reach: a centre within half a
// window of the frame's edge moves the window inward (there it is never drawn), and a mask with fewer
// pixels than windows gives one window per pixel (there np.random.choice raises and the term is
// skipped). An empty mask gives no window: the term then compares nothing, as the released code skips
// it. Partners: host/train/lpips_patches.cpp, train/image_terms.hpp, tests/train/test_lpips_patches.cpp.
#pragma once

#include <functional>
#include <vector>

#include "handsplat/ops/loss/image_patch.hpp"
#include "handsplat/train/config.hpp"

namespace handsplat::train {

// unit(k) is the k-th uniform number in [0, 1) of this draw (k < 1 + 2·patches): k = 0 chooses inside the
// mask or anywhere, then one per centre or two per window. Windows are min(patch_size, H, W) wide.
// Throws std::invalid_argument when mask is not H·W values or the configuration is out of range.
std::vector<ops::PatchWindow> draw_lpips_patches(const std::vector<float>& mask, int height, int width,
                                                 const LpipsPatchConfig& config,
                                                 const std::function<double(int)>& unit);

}  // namespace handsplat::train
