// The device image windows (kernels/loss/image_patch.cl) against the double reference: windows narrower,
// as wide as and wider than one float16 run, at every edge of images whose width is not a multiple of
// 16, one pixel, the whole image; the vjp adds into an existing gradient, overlapping windows add up;
// windows that leave the image are refused by name.
#include <gtest/gtest.h>

#include <vector>

#include "handsplat/ops/loss/image_patch.hpp"
#include "handsplat/ref/loss/losses.hpp"
#include "handsplat/ref/random_inputs.hpp"
#include "support/cl_fixture.hpp"

namespace handsplat::test {
namespace {

using ref::uniform;
std::vector<double> to_d(const std::vector<float>& v) { return {v.begin(), v.end()}; }

class ImagePatchTest : public ClTest {
 protected:
  // Crop and add at (x0, y0) with window `size`; exact copies and float sums of two values, so equal bits.
  void compare(int C, int H, int W, int x0, int y0, int size, unsigned seed) {
    const size_t N = static_cast<size_t>(C) * H * W, S = static_cast<size_t>(C) * size * size;
    const auto image = uniform(N, seed), g0 = uniform(N, seed + 1), v = uniform(S, seed + 2);
    ocl::DeviceBuffer<float> d_image(ctx_, queue_, image), d_grad(ctx_, queue_, g0), d_v(ctx_, queue_, v), d_patch;
    ops::ImagePatch op(ctx_);
    const ops::PatchWindow w{x0, y0, size};
    op.crop(queue_, d_image, C, H, W, w, d_patch);
    const auto got = d_patch.read(queue_);
    const auto want = ref::image_patch(to_d(image), C, H, W, x0, y0, size);
    ASSERT_EQ(got.size(), want.size());
    for (size_t i = 0; i < got.size(); ++i)
      ASSERT_EQ(got[i], static_cast<float>(want[i]))
          << "patch[" << i << "] " << W << "x" << H << " at " << x0 << "," << y0 << " size " << size;
    op.add(queue_, d_v, C, H, W, w, d_grad);
    const auto grad = d_grad.read(queue_);
    std::vector<double> want_grad(N, 0.0);
    ref::image_patch_add(to_d(v), C, H, W, x0, y0, size, want_grad);
    for (size_t i = 0; i < N; ++i)
      ASSERT_EQ(grad[i], g0[i] + static_cast<float>(want_grad[i]))
          << "grad[" << i << "] " << W << "x" << H << " at " << x0 << "," << y0 << " size " << size;
  }
};

TEST_F(ImagePatchTest, WindowsOfEverySizeAtEveryEdge) {
  const int H = 29, W = 37;  // neither a multiple of 16
  unsigned seed = 1;
  for (int size : {1, 5, 16, 17, 29})
    for (auto [x0, y0] :
         {std::pair{0, 0}, {W - size, 0}, {0, H - size}, {W - size, H - size}, {(W - size) / 2, (H - size) / 2}})
      compare(3, H, W, x0, y0, size, seed += 3);
}

TEST_F(ImagePatchTest, OnePixelImageAndTheWholeImage) {
  compare(3, 1, 1, 0, 0, 1, 100);
  compare(3, 32, 32, 0, 0, 32, 110);
  compare(1, 20, 20, 2, 1, 18, 120);  // one channel
}

TEST_F(ImagePatchTest, OverlappingWindowsAddUp) {
  const int C = 3, H = 40, W = 41, S = 20;
  const size_t N = static_cast<size_t>(C) * H * W, NS = static_cast<size_t>(C) * S * S;
  const auto a = uniform(NS, 7), b = uniform(NS, 8);
  ocl::DeviceBuffer<float> d_grad(ctx_, queue_, std::vector<float>(N, 0.f)), d_a(ctx_, queue_, a), d_b(ctx_, queue_, b);
  ops::ImagePatch op(ctx_);
  op.add(queue_, d_a, C, H, W, {3, 4, S}, d_grad);
  op.add(queue_, d_b, C, H, W, {13, 10, S}, d_grad);
  std::vector<double> want(N, 0.0);
  ref::image_patch_add(to_d(a), C, H, W, 3, 4, S, want);
  ref::image_patch_add(to_d(b), C, H, W, 13, 10, S, want);
  const auto got = d_grad.read(queue_);
  for (size_t i = 0; i < N; ++i) ASSERT_FLOAT_EQ(got[i], static_cast<float>(want[i])) << "grad[" << i << "]";
}

TEST_F(ImagePatchTest, WindowsOutsideTheImageAreRefused) {
  const int C = 3, H = 10, W = 12;
  ocl::DeviceBuffer<float> image(ctx_, queue_, std::vector<float>(C * H * W, 0.f)), patch;
  ops::ImagePatch op(ctx_);
  for (ops::PatchWindow w : {ops::PatchWindow{-1, 0, 4}, {0, -1, 4}, {9, 0, 4}, {0, 7, 4}, {0, 0, 0}, {0, 0, 13}}) {
    try {
      op.crop(queue_, image, C, H, W, w, patch);
      FAIL() << "window at " << w.x0 << "," << w.y0 << " size " << w.size << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("inside the 12x10 image"), std::string::npos) << e.what();
    }
  }
  ocl::DeviceBuffer<float> small(ctx_, queue_, std::vector<float>(C * 3 * 3, 0.f));
  EXPECT_THROW(op.add(queue_, small, C, H, W, {0, 0, 4}, image), std::invalid_argument);   // v_patch of 3x3
  EXPECT_THROW(op.crop(queue_, small, C, H, W, {0, 0, 2}, patch), std::invalid_argument);  // image of 3x3
}

}  // namespace
}  // namespace handsplat::test
