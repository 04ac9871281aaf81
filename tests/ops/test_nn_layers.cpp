// VGG layer kernels (kernels/nn/*.cl via ops/nn/layers.hpp) against the double reference
// (ref/nn/vgg.hpp), and the reference's own adjoint/finite-difference checks. Odd sizes, chunk
// boundaries (w around 16), channel counts off the register tile, one-pixel and empty outputs.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "handsplat/ops/nn/layers.hpp"
#include "handsplat/ref/nn/vgg.hpp"
#include "support/cl_fixture.hpp"
#include "support/random_data.hpp"

namespace handsplat {
namespace {

using ref::nn::ConvParams;

std::vector<double> random_vec(size_t n, uint32_t seed, double lo = -1.0, double hi = 1.0) {
  return test::uniform_vector<double>(seed, n, lo, hi);
}

ConvParams random_conv(int cin, int cout, uint32_t seed) {
  ref::nn::VggConfig c;
  c.blocks = {{cout}};
  ConvParams p;
  p.cin = cin;
  p.cout = cout;
  std::mt19937 rng(seed);
  std::normal_distribution<float> nd(0.f, 0.3f);
  p.weight.resize(static_cast<size_t>(cin) * cout * 9);
  for (auto& v : p.weight) v = nd(rng);
  p.bias.resize(cout);
  for (auto& v : p.bias) v = nd(rng);
  return p;
}

std::vector<float> to_f(const std::vector<double>& v) { return {v.begin(), v.end()}; }

// Elementwise |got - want| <= atol + rtol |want|, no NaN; reports the first few failures.
void expect_close(const std::vector<float>& got, const std::vector<double>& want, double atol, double rtol,
                  const char* name) {
  ASSERT_EQ(got.size(), want.size()) << name;
  int bad = 0;
  for (size_t i = 0; i < got.size() && bad < 5; ++i) {
    const double tol = atol + rtol * std::abs(want[i]);
    if (!std::isfinite(got[i]) || std::abs(got[i] - want[i]) > tol) {
      ADD_FAILURE() << name << "[" << i << "]: got " << got[i] << " want " << want[i] << " tol " << tol;
      ++bad;
    }
  }
}

// float accumulation over cin*9 products of O(1) terms.
constexpr double kConvAtol = 2e-5, kConvRtol = 1e-4;

class NnLayersTest : public test::ClTest {
 protected:
  ocl::DeviceBuffer<float> up(const std::vector<double>& v) {
    const auto f = to_f(v);
    return ocl::DeviceBuffer<float>(ctx_, queue_, std::span<const float>(f));
  }

  void check_conv(ops::nn::NnLayers& layers, int cin, int cout, int h, int w, bool relu, uint32_t seed) {
    SCOPED_TRACE(::testing::Message() << "cin " << cin << " cout " << cout << " " << w << "x" << h << " relu " << relu);
    const ConvParams p = random_conv(cin, cout, seed);
    const auto in = random_vec(static_cast<size_t>(cin) * h * w, seed + 1);
    const auto dconv = layers.upload_conv(queue_, p);
    auto din = up(in);
    ocl::DeviceBuffer<float> out;
    layers.conv3x3_forward(queue_, dconv, din, h, w, relu, out);
    const double scale = std::sqrt(cin * 9.0);
    expect_close(out.read(queue_), ref::nn::conv3x3_forward(in, h, w, p, relu), kConvAtol * scale, kConvRtol, "out");

    const auto g = random_vec(static_cast<size_t>(cout) * h * w, seed + 2);
    auto dg = up(g);
    ocl::DeviceBuffer<float> v_in;
    layers.conv3x3_backward_input(queue_, dconv, dg, h, w, v_in);
    expect_close(v_in.read(queue_), ref::nn::conv3x3_backward_input(g, h, w, p), kConvAtol * std::sqrt(cout * 9.0),
                 kConvRtol, "v_in");
  }
};

TEST_F(NnLayersTest, ConvMatchesReferenceAcrossShapes) {
  ops::nn::NnLayers layers(ctx_);
  check_conv(layers, 3, 8, 16, 16, true, 1);  // exactly one chunk, one channel group
  check_conv(layers, 3, 5, 11, 13, true, 2);  // odd sizes, cout off the tile
  check_conv(layers, 7, 9, 5, 17, false, 3);  // one full chunk plus a one-pixel chunk
  check_conv(layers, 4, 17, 3, 33, true, 4);  // three chunks, three channel groups
  check_conv(layers, 2, 3, 1, 1, true, 5);    // one pixel: only the centre tap
  check_conv(layers, 5, 4, 1, 15, false, 6);  // one row
  check_conv(layers, 6, 6, 31, 1, false, 7);  // one column
}

TEST_F(NnLayersTest, ConvTileVariantsAgree) {
  ops::nn::NnOptions o;
  o.conv_co = 8;  // the default is 16
  o.conv_local = 2;
  ops::nn::NnLayers layers(ctx_, o);
  check_conv(layers, 5, 20, 9, 35, true, 11);
  check_conv(layers, 16, 3, 4, 16, false, 12);
  check_conv(layers, 9, 12, 7, 6, true, 13);  // narrow: the flattened-plane kernel
}

TEST_F(NnLayersTest, ConvRejectsWrongSizes) {
  ops::nn::NnLayers layers(ctx_);
  const auto dconv = layers.upload_conv(queue_, random_conv(3, 4, 1));
  auto din = up(std::vector<double>(3 * 5 * 5 - 1));
  ocl::DeviceBuffer<float> out;
  try {
    layers.conv3x3_forward(queue_, dconv, din, 5, 5, true, out);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("conv3x3 input has 74 floats, expected 75"), std::string::npos) << e.what();
  }
  ref::nn::ConvParams bad = random_conv(3, 4, 1);
  bad.bias.pop_back();
  EXPECT_THROW(layers.upload_conv(queue_, bad), std::invalid_argument);
  ops::nn::NnOptions o;
  o.conv_co = 5;
  EXPECT_THROW(ops::nn::NnLayers(ctx_, o), std::invalid_argument);
}

TEST_F(NnLayersTest, ReluBackwardMasksByOutput) {
  ops::nn::NnLayers layers(ctx_);
  for (size_t n : {1u, 15u, 16u, 17u, 1000u}) {
    auto out = random_vec(n, 20 + n);
    for (size_t i = 0; i < n; i += 3) out[i] = 0.0;  // exact zeros (ReLU outputs) get no gradient
    auto g = random_vec(n, 40 + n);
    auto dout = up(out), dg = up(g);
    layers.relu_backward(queue_, dout, dg);
    ref::nn::relu_backward(out, g);
    expect_close(dg.read(queue_), g, 0.0, 1e-6, "relu v");
  }
}

TEST_F(NnLayersTest, MaxpoolForwardBackwardMatchReference) {
  ops::nn::NnLayers layers(ctx_);
  struct S {
    int c, h, w;
  };
  for (S s : {S{3, 8, 8}, S{2, 13, 11}, S{5, 7, 34}, S{1, 2, 2}, S{4, 3, 1}, S{2, 1, 5}}) {
    SCOPED_TRACE(::testing::Message() << s.c << "x" << s.h << "x" << s.w);
    auto in = random_vec(static_cast<size_t>(s.c) * s.h * s.w, 100 + s.h * s.w);
    for (auto& x : in) x = static_cast<float>(x);  // the device sees the same values, so the same ties
    in[0] = in[1];                                 // a tie: both kernel and reference pick the first
    auto din = up(in);
    ocl::DeviceBuffer<float> out, v_in;
    layers.maxpool_forward(queue_, din, s.c, s.h, s.w, out);
    const auto want = ref::nn::maxpool2x2_forward(in, s.c, s.h, s.w);
    ASSERT_EQ(out.size(), want.size());
    expect_close(out.read(queue_), want, 0.0, 1e-6, "pool out");
    const auto g = random_vec(want.size(), 200 + s.w);
    auto dg = up(g);
    // Poison the destination so a missed zero shows.
    v_in.resize(ctx_, in.size());
    v_in.fill(queue_, 7.f);
    layers.maxpool_backward(queue_, din, dg, s.c, s.h, s.w, v_in);
    expect_close(v_in.read(queue_), ref::nn::maxpool2x2_backward(in, g, s.c, s.h, s.w), 0.0, 1e-6, "pool v_in");
  }
}

}  // namespace
}  // namespace handsplat
