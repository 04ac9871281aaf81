// The stage-1 occlusion band (train/occlusion_band.hpp): which of another agent's pixels become
// background for an agent rendered alone. First on hand-made masks and depths where every pixel's
// answer is written out, then on an exact synthetic box sequence, where the answer is known from the
// meshes the frames were drawn from, and through TargetImages into the union the mask terms use.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "handsplat/io/sequence.hpp"
#include "handsplat/io/tensor_archive.hpp"
#include "handsplat/train/occlusion_band.hpp"
#include "handsplat/train/op_options.hpp"
#include "handsplat/train/reconstruct.hpp"
#include "handsplat/train/scene.hpp"
#include "handsplat/train/targets.hpp"
#include "support/cl_fixture.hpp"
#include "support/synthetic.hpp"
#include "support/temp_dir.hpp"

namespace handsplat::test {
namespace {

using train::exposed_band;
using train::OcclusionBandOptions;

constexpr int kH = 8, kW = 10;
constexpr float kInf = INFINITY;

// Own mask: columns 2-3 of rows 2-5. The other agent: columns 4-8 of every row, its surface at z = 2.
// The own mesh reaches one column past its mask (column 4) in rows 2-5: in front (z = 1) in rows 2-3,
// behind (z = 3) in rows 4-5.
struct Scene {
  cv::Mat own = cv::Mat::zeros(kH, kW, CV_8UC1), other = cv::Mat::zeros(kH, kW, CV_8UC1);
  std::vector<float> own_depth = std::vector<float>(kH * kW, kInf), other_depth = std::vector<float>(kH * kW, kInf);
  Scene() {
    for (int y = 0; y < kH; ++y)
      for (int x = 0; x < kW; ++x) {
        const int p = y * kW + x;
        if (y >= 2 && y <= 5 && x >= 2 && x <= 3) own.at<uint8_t>(y, x) = 1;
        if (x >= 4 && x <= 8) {
          other.at<uint8_t>(y, x) = 1;
          other_depth[p] = 2.f;
        }
        if (y >= 2 && y <= 5 && x >= 2 && x <= 4) own_depth[p] = (x == 4 && y >= 4) ? 3.f : 1.f;
      }
  }
};

TEST(OcclusionBand, EveryPixelAsWrittenOut) {
  const Scene s;
  const cv::Mat e = exposed_band(s.own, s.other, s.own_depth, s.other_depth, {2, 0.0});
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      // Chebyshev distance 2 from columns 2-3 reaches column 5, and every row is within 2 of rows 2-5.
      bool want = x >= 4 && x <= 5;
      if (x == 4 && y >= 4 && y <= 5) want = false;  // the own mesh is behind the other agent: may be hidden
      EXPECT_EQ(e.at<uint8_t>(y, x), want ? 1 : 0) << "pixel (" << x << ", " << y << ")";
    }
}

TEST(OcclusionBand, BandZeroIsOffAndOneIsTheFirstRing) {
  const Scene s;
  EXPECT_EQ(cv::countNonZero(exposed_band(s.own, s.other, s.own_depth, s.other_depth, {0, 0.0})), 0);
  const cv::Mat e = exposed_band(s.own, s.other, s.own_depth, s.other_depth, {1, 0.0});
  // Column 4, rows 1-6, less the two rows where the own mesh is behind.
  EXPECT_EQ(cv::countNonZero(e), 4);
  for (int y : {1, 2, 3, 6}) EXPECT_EQ(e.at<uint8_t>(y, 4), 1) << y;
}

TEST(OcclusionBand, ToleranceCountsNearSurfacesAsBehind) {
  Scene s;
  for (int y = 2; y <= 3; ++y) s.own_depth[y * kW + 4] = 1.9f;  // 0.1 in front of the other surface
  EXPECT_EQ(exposed_band(s.own, s.other, s.own_depth, s.other_depth, {1, 0.05}).at<uint8_t>(2, 4), 1);
  EXPECT_EQ(exposed_band(s.own, s.other, s.own_depth, s.other_depth, {1, 0.2}).at<uint8_t>(2, 4), 0);
}

TEST(OcclusionBand, OwnSurfaceWhereTheOtherMeshHasNoneMayBeHidden) {
  Scene s;
  for (auto& z : s.other_depth) z = kInf;  // the other agent's mesh misses its own mask (a bad estimate)
  const cv::Mat e = exposed_band(s.own, s.other, s.own_depth, s.other_depth, {1, 0.0});
  for (int y = 2; y <= 5; ++y) EXPECT_EQ(e.at<uint8_t>(y, 4), 0) << y;
  EXPECT_EQ(e.at<uint8_t>(1, 4), 1);  // no surface of its own either: not there
}

TEST(OcclusionBand, EmptyMasksGiveNothing) {
  const cv::Mat none = cv::Mat::zeros(kH, kW, CV_8UC1);
  const Scene s;
  EXPECT_EQ(cv::countNonZero(exposed_band(none, s.other, s.own_depth, s.other_depth, {3, 0.0})), 0);
  EXPECT_EQ(cv::countNonZero(exposed_band(s.own, none, s.own_depth, s.other_depth, {3, 0.0})), 0);
  const cv::Mat empty(0, 0, CV_8UC1);
  EXPECT_EQ(exposed_band(empty, empty, {}, {}, {3, 0.0}).total(), 0u);
}

TEST(OcclusionBand, RefusesBadInput) {
  const Scene s;
  EXPECT_THROW(exposed_band(s.own, s.other, s.own_depth, s.other_depth, {-1, 0.0}), std::invalid_argument);
  EXPECT_THROW(exposed_band(s.own, s.other, s.own_depth, s.other_depth, {1, NAN}), std::invalid_argument);
  EXPECT_THROW(exposed_band(s.own, s.other, s.own_depth, s.other_depth, {1, -0.1}), std::invalid_argument);
  const std::vector<float> short_depth(kH * kW - 1, 1.f);
  EXPECT_THROW(exposed_band(s.own, s.other, short_depth, s.other_depth, {1, 0.0}), std::invalid_argument);
  cv::Mat wrong_type;
  s.other.convertTo(wrong_type, CV_32F);
  EXPECT_THROW(exposed_band(s.own, wrong_type, s.own_depth, s.other_depth, {1, 0.0}), std::invalid_argument);
  EXPECT_THROW(exposed_band(s.own, cv::Mat::zeros(kH, kW + 1, CV_8UC1), s.own_depth, s.other_depth, {1, 0.0}),
               std::invalid_argument);
}

// On an exact box sequence the band follows the meshes the frames were drawn from: every exposed
// pixel of a hand shows the object or the other hand, lies next to the hand's mask, and is a pixel the
// hand's mesh does not cover behind the surface seen there; TargetImages takes exactly those pixels
// out of the hand's union, so its background grows by their count.
TEST(OcclusionBand, ExactSequenceThroughTheTargets) {
  TempDir dir("occlusion_band");
  write_synthetic_sequence(dir.path() / "seq", exact_box_options(4));
  const io::Sequence seq = io::load_sequence(dir.path() / "seq");
  std::vector<train::AgentSpec> specs;
  for (io::Agent a : seq.agents) {
    train::AgentSpec s;
    s.which = a;
    if (a != io::Agent::kObject) {
      s.hand = &procedural_hand(a);
      s.initial = train::hand_track_values(*seq.initial.hand(a));
    } else {
      s.object_scale = seq.initial.object->scale;
      s.initial = train::object_track_values(*seq.initial.object);
    }
    specs.push_back(std::move(s));
  }
  const int band = 2;
  const train::OcclusionBands bands(seq, specs, {band, 0.0}, {band, 0.0});
  const train::TargetImages targets(seq);
  int exposed_total = 0;
  for (int t = 0; t < seq.num_frames(); ++t)
    for (const auto& s : specs) {
      const cv::Mat e = bands.exposed(t, s.which, s.initial.row(t));
      const cv::Mat& own = seq.frames[t].masks[static_cast<int>(s.which)];
      cv::Mat near;
      cv::dilate(own, near, cv::Mat::ones(2 * band + 1, 2 * band + 1, CV_8U));
      const auto own_depth = bands.agent_depth(s, s.initial.row(t));
      for (int y = 0; y < e.rows; ++y)
        for (int x = 0; x < e.cols; ++x) {
          if (!e.at<uint8_t>(y, x)) continue;
          bool other = false;
          float other_z = kInf;
          for (const auto& o : specs) {
            if (o.which == s.which) continue;
            other |= seq.frames[t].masks[static_cast<int>(o.which)].at<uint8_t>(y, x) != 0;
            other_z = std::min(other_z, bands.agent_depth(o, o.initial.row(t))[y * e.cols + x]);
          }
          ASSERT_TRUE(other && !own.at<uint8_t>(y, x) && near.at<uint8_t>(y, x)) << s.name() << " " << x << "," << y;
          const float z = own_depth[y * e.cols + x];
          // Not behind the surface seen there (nor a surface where the others' meshes have none).
          ASSERT_FALSE(std::isfinite(z) && (!std::isfinite(other_z) || z > other_z))
              << s.name() << " pixel " << x << "," << y;
        }
      std::vector<float> gt, mask, u0, u1;
      targets.host_planes(t, s.which, gt, mask, u0);
      targets.host_planes(t, s.which, gt, mask, u1, &e);
      double removed = 0;
      for (size_t p = 0; p < u0.size(); ++p) {
        EXPECT_EQ(u1[p], e.data[p] ? 0.f : u0[p]);
        removed += u0[p] - u1[p];
      }
      EXPECT_EQ(removed, cv::countNonZero(e));
      exposed_total += cv::countNonZero(e);
    }
  // The box is held: fingers lie on it in every frame, so some of its pixels border a hand in front.
  EXPECT_GT(exposed_total, 4 * seq.num_frames());

  // Without the object's mesh its depth cannot be judged: its own band is refused by name (reconstruct
  // turns it off with a warning), while the hands' band goes on, nothing in front of them there.
  io::Sequence no_mesh = seq;
  no_mesh.initial.object->mesh = {};
  try {
    train::OcclusionBands refused(no_mesh, specs, {band, 0.0}, {band, 0.0});
    ADD_FAILURE() << "an object band without an object mesh was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("single.occlusion_band_object"), std::string::npos) << e.what();
  }
  const train::OcclusionBands hands_only(no_mesh, specs, {band, 0.0}, {0, 0.0});
  EXPECT_FALSE(hands_only.enabled(io::Agent::kObject));
  EXPECT_TRUE(hands_only.enabled(io::Agent::kRight));
  EXPECT_NO_THROW(hands_only.exposed(0, io::Agent::kRight, specs[0].initial.row(0)));
}

// End to end: a short stage 1 on an exact flat box, run with the band and without. Rendered alone
// afterwards, each hand must cover the exposed pixels (where the meshes say it is not, beside its
// mask) clearly less with the band; without it nothing told the hand those pixels were not its own.
class OcclusionBandTraining : public ClTest {};

TEST_F(OcclusionBandTraining, HandsStopSpreadingOverTheObject) {
  TempDir dir("occlusion_band_training");
  write_synthetic_sequence(dir.path() / "seq", exact_box_options(4, models::synth::ShadingModel::kFlat));
  const io::Sequence seq = io::load_sequence(dir.path() / "seq");
  auto c = tiny_train_config(1024);
  c.single.iterations = 120;
  c.single.learn_frame_params = false;  // the poses stay exact: what changes is the splats
  c.joint.iterations = 0;
  c.single.occlusion_band_object = 0;  // the hands' band is the only difference between the two runs
  const int band = 2;
  const auto hand_models = train::hand_models_for(seq, source_dir() / "data" / "models");
  const auto specs = train::build_specs(seq, hand_models, c);
  const train::OcclusionBands bands(seq, specs, {band, 0.0}, {band, 0.0});
  // Mean α of a hand rendered alone over its exposed pixels, over every frame, after stage 1 with `b`.
  auto alpha_over_exposed = [&](int b, const train::AgentSpec& spec) {
    c.single.occlusion_band = b;
    train::ReconstructOptions o;
    o.sequence_dir = dir.path() / "seq";
    o.models_dir = source_dir() / "data" / "models";
    o.out_dir = dir.path() / fmt::format("band{}", b);
    o.config = c;
    o.quiet = true;
    o.write_outputs = false;
    o.evaluate = false;
    o.resume = std::filesystem::exists(o.out_dir / "run.json");  // the second hand reuses the first's run
    train::reconstruct(o);
    train::AgentModel model(ctx_, queue_, spec);
    model.load(queue_, io::read_tensor_archive(o.out_dir / "checkpoints" / ("single_" + spec.name() + ".bin")));
    train::SceneRenderer scene(ctx_, train::raster_options(c));
    ops::RasterFrame frame;
    double sum = 0;
    int count = 0;
    for (int t = 0; t < seq.num_frames(); ++t) {
      scene.forward(queue_, {&model}, t, seq.intrinsics.camera(), frame);
      const auto alpha = frame.alpha.read(queue_);
      const cv::Mat e = bands.exposed(t, spec.which, spec.initial.row(t));
      for (size_t p = 0; p < alpha.size(); ++p)
        if (e.data[p]) {
          sum += alpha[p];
          ++count;
        }
    }
    return std::pair{sum / std::max(count, 1), count};
  };
  for (const auto& spec : specs) {
    if (!spec.is_hand()) continue;
    const auto [off, n] = alpha_over_exposed(0, spec);
    const auto [on, n_on] = alpha_over_exposed(band, spec);
    std::printf("%s: %d exposed pixels, mean alpha there %.3f without the band, %.3f with it\n", spec.name().c_str(), n,
                off, on);
    ASSERT_GT(n, 10) << spec.name();
    // Measured 0.49 -> 0.34 (right) and 0.59 -> 0.30 (left): with 1024 splats of this size a hand's
    // edge cannot be sharper than about a pixel, so α does not go to 0 next to the mask; without the
    // band (or with it ignored) the two runs are bit for bit the same.
    EXPECT_LT(on, 0.8 * off) << spec.name();
  }
}

}  // namespace
}  // namespace handsplat::test
