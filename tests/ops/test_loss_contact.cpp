// L_contact (host/ops/loss/contact_loss.cpp), both variants: value by hand, gradients against
// central finite differences, zero value and zero gradient at coincidence, a few gradient steps
// pulling the hands' translations to the object's, and the per-frame hand scales.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>

#include "handsplat/ops/loss/contact_loss.hpp"
#include "support/finite_diff.hpp"

namespace handsplat::ops {
namespace {

Eigen::Vector3d rnd(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-0.2, 0.2);
  return {u(rng), u(rng), u(rng)};
}

ContactInput translations(int frames, unsigned seed) {
  std::mt19937 rng(seed);
  ContactInput in;
  for (int t = 0; t < frames; ++t) {
    in.object_transl.push_back(rnd(rng));
    in.left_transl.push_back(rnd(rng));
    in.right_transl.push_back(rnd(rng));
  }
  return in;
}

// Random wrists and `points` random object Gaussians per frame.
ContactInput wrists_and_boxes(int frames, int points, unsigned seed) {
  std::mt19937 rng(seed);
  ContactInput in;
  for (int t = 0; t < frames; ++t) {
    in.left_wrist.push_back(rnd(rng));
    in.right_wrist.push_back(rnd(rng));
    std::vector<float> pts;
    for (int i = 0; i < points; ++i) {
      const auto p = rnd(rng);
      pts.insert(pts.end(), {float(p[0]), float(p[1]), float(p[2])});
    }
    in.object_points.push_back(pts);
  }
  return in;
}

TEST(LossContact, TranslationValueByHand) {
  ContactInput in;
  in.object_transl = {{0, 0, 0}};
  in.left_transl = {{3, 4, 0}};
  in.right_transl = {{0, 0, 1}};
  const auto r = contact_loss(in, {ContactVariant::kTranslation, 2.0});
  EXPECT_DOUBLE_EQ(r.value, 2.0 * (5 + 1));
  EXPECT_NEAR((r.left_transl[0] - Eigen::Vector3d(1.2, 1.6, 0)).norm(), 0, 1e-15);  // λ (Γ_l − Γ_o)/|Γ_l − Γ_o|
  EXPECT_NEAR((r.object_transl[0] - Eigen::Vector3d(-1.2, -1.6, -2)).norm(), 0, 1e-15);
}

TEST(LossContact, TranslationGradientMatchesFiniteDifferences) {
  auto in = translations(3, 1);
  const auto r = contact_loss(in);
  const double h = 1e-6;
  for (auto field : {&ContactInput::object_transl, &ContactInput::left_transl, &ContactInput::right_transl}) {
    const auto& grad = field == &ContactInput::object_transl ? r.object_transl
                       : field == &ContactInput::left_transl ? r.left_transl
                                                             : r.right_transl;
    for (size_t t = 0; t < 3; ++t)
      for (int a = 0; a < 3; ++a) {
        const double fd = test::central_difference([&] { return contact_loss(in).value; }, (in.*field)[t][a], h);
        EXPECT_NEAR(grad[t][a], fd, 1e-7) << "frame " << t << " axis " << a;
      }
  }
}

TEST(LossContact, ZeroWithZeroGradientWhenTranslationsCoincide) {
  ContactInput in;
  in.object_transl = in.left_transl = in.right_transl = {{0.1, -0.2, 0.5}, {0, 0, 0}};
  const auto r = contact_loss(in);
  EXPECT_EQ(r.value, 0.0);
  for (const auto* g : {&r.object_transl, &r.left_transl, &r.right_transl})
    for (const auto& v : *g) {
      EXPECT_TRUE(v.allFinite());
      EXPECT_EQ(v.norm(), 0.0);
    }
}

TEST(LossContact, GradientStepsPullHandsToTheObject) {
  auto in = translations(4, 2);
  double last = contact_loss(in).value;
  const double first = last;
  for (int it = 0; it < 20; ++it) {
    const auto r = contact_loss(in);
    for (size_t t = 0; t < 4; ++t) {  // only the hands move (the joint stage's optimised Γ_x)
      in.left_transl[t] -= 0.01 * r.left_transl[t];
      in.right_transl[t] -= 0.01 * r.right_transl[t];
    }
    const double now = contact_loss(in).value;
    EXPECT_LT(now, last) << "iteration " << it;
    last = now;
  }
  EXPECT_LT(last, 0.5 * first);  // each of the 8 hand-frame pairs closes by 0.01 per step until it oscillates at 0
}

TEST(LossContact, WristToBoxCentreValueAndGradients) {
  ContactInput in = wrists_and_boxes(2, 9, 3);
  const ContactOptions opt{ContactVariant::kWristToBoxCentre, 1.0};
  const auto r = contact_loss(in, opt);
  // Value by the definition.
  double want = 0;
  for (int t = 0; t < 2; ++t) {
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e9), hi = -lo;
    for (int i = 0; i < 9; ++i)
      for (int a = 0; a < 3; ++a) {
        lo[a] = std::min(lo[a], double(in.object_points[t][i * 3 + a]));
        hi[a] = std::max(hi[a], double(in.object_points[t][i * 3 + a]));
      }
    const Eigen::Vector3d c = 0.5 * (lo + hi);
    want += (in.left_wrist[t] - c).squaredNorm() + (in.right_wrist[t] - c).squaredNorm();
  }
  EXPECT_NEAR(r.value, want, 1e-12);
  const double h = 1e-6;
  for (int t = 0; t < 2; ++t)
    for (int a = 0; a < 3; ++a)
      EXPECT_NEAR(r.left_wrist[t][a],
                  test::central_difference([&] { return contact_loss(in, opt).value; }, in.left_wrist[t][a], h), 1e-7);
  // Point gradients: finite differences in float positions (step 1e-3). The loss is quadratic in the
  // box centre, which is linear in the extreme points while the step leaves the same point extreme,
  // so the difference is exact but for rounding (the float steps are divided out exactly): 7e-9
  // measured. kPointFd = 1e-7 keeps that margin; a wrong factor in the chain is off by O(0.1).
  constexpr double kPointFd = 1e-7;
  for (int t = 0; t < 2; ++t)
    for (int i = 0; i < 27; ++i) {
      auto p = in, m = in;
      p.object_points[t][i] += 1e-3f;
      m.object_points[t][i] -= 1e-3f;
      const double fd = (contact_loss(p, opt).value - contact_loss(m, opt).value) /
                        (double(p.object_points[t][i]) - double(m.object_points[t][i]));
      EXPECT_NEAR(r.object_points[t][i], fd, kPointFd) << "frame " << t << " entry " << i;
    }
}

// The per-frame hand multipliers ("surface_or_wrist" sets 0 where the surface term has the hand):
// each summand scales alone, a 0 removes the hand's value and gradient in that frame, and the
// gradients with scales match finite differences in both variants.
TEST(LossContact, HandScalesWeighEachSummand) {
  for (const auto variant : {ContactVariant::kTranslation, ContactVariant::kWristToBoxCentre}) {
    SCOPED_TRACE(variant == ContactVariant::kTranslation ? "translation" : "wrist_to_box_centre");
    const bool box = variant == ContactVariant::kWristToBoxCentre;
    ContactInput in = box ? wrists_and_boxes(3, 5, 5) : translations(3, 5);
    const ContactOptions opt{variant, 2.0};
    // Value per (frame, hand) with the others scaled to 0.
    double per[3][2];
    for (int t = 0; t < 3; ++t)
      for (int s = 0; s < 2; ++s) {
        auto one = in;
        one.left_scale.assign(3, 0.0);
        one.right_scale.assign(3, 0.0);
        (s == 0 ? one.left_scale : one.right_scale)[t] = 1.0;
        per[t][s] = contact_loss(one, opt).value;
        EXPECT_GT(per[t][s], 0.0);
      }
    EXPECT_NEAR(contact_loss(in, opt).value, per[0][0] + per[0][1] + per[1][0] + per[1][1] + per[2][0] + per[2][1],
                1e-12);
    in.left_scale = {0.0, 0.5, 1.0};
    in.right_scale = {1.0, 0.0, 3.0};
    const auto r = contact_loss(in, opt);
    EXPECT_NEAR(r.value, 0.5 * per[1][0] + per[2][0] + per[0][1] + 3.0 * per[2][1], 1e-12);
    const auto& left = box ? r.left_wrist : r.left_transl;
    const auto& right = box ? r.right_wrist : r.right_transl;
    EXPECT_EQ(left[0].norm(), 0.0);  // scale 0: no pull in that frame
    EXPECT_EQ(right[1].norm(), 0.0);
    auto& lx = box ? in.left_wrist : in.left_transl;
    auto& rx = box ? in.right_wrist : in.right_transl;
    const double h = 1e-6;
    for (int t = 0; t < 3; ++t)
      for (int a = 0; a < 3; ++a) {
        const auto f = [&] { return contact_loss(in, opt).value; };
        EXPECT_NEAR(left[t][a], test::central_difference(f, lx[t][a], h), 1e-7) << "left, frame " << t;
        EXPECT_NEAR(right[t][a], test::central_difference(f, rx[t][a], h), 1e-7) << "right, frame " << t;
      }
  }
}

TEST(LossContact, RejectsBadHandScales) {
  auto in = translations(2, 6);
  const auto error = [&] {
    try {
      contact_loss(in);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  in.left_scale = {1.0};
  EXPECT_EQ(error(), "contact_loss: left_scale has 1 frames, expected 2");
  in.left_scale = {1.0, -0.5};
  EXPECT_EQ(error(), "contact_loss: left_scale[1] is -0.5, expected finite and >= 0");
  in.left_scale.clear();
  in.right_scale = {std::nan(""), 1.0};
  EXPECT_EQ(error(), "contact_loss: right_scale[0] is nan, expected finite and >= 0");
}

TEST(LossContact, RejectsMismatchedFrames) {
  auto in = translations(3, 4);
  in.right_transl.pop_back();
  try {
    contact_loss(in);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "contact_loss: right_transl has 2 frames, expected 3");
  }
}

}  // namespace
}  // namespace handsplat::ops
