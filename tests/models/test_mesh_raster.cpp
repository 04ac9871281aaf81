// Mesh rasterizer (host/models/synth/mesh_raster.cpp) against hand-computed images: the coverage,
// depth and colours of a single triangle, perspective-correct interpolation checked by an independent
// ray-triangle intersection, shared edges covered once, occlusion in the ID buffer, Lambert shading.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <limits>

#include "handsplat/models/synth/mesh_raster.hpp"

namespace synth = handsplat::models::synth;
using handsplat::io::Faces3;
using handsplat::io::Points3;

namespace {

// 8x8 image, fx = fy = 4, principal point at the centre: pixel (u, v) at depth z is the camera point
// ((u - 4) z / 4, (v - 4) z / 4, z).
handsplat::raster::Camera camera8() {
  handsplat::raster::Camera c;
  c.width = 8;
  c.height = 8;
  c.fx = c.fy = 4;
  c.cx = c.cy = 4;
  return c;
}

Eigen::RowVector3d unproject(double u, double v, double z) { return {(u - 4) * z / 4, (v - 4) * z / 4, z}; }

synth::RasterMesh triangle(const Eigen::RowVector3d& a, const Eigen::RowVector3d& b, const Eigen::RowVector3d& c,
                           int id = 1) {
  synth::RasterMesh m;
  m.vertices.resize(3, 3);
  m.vertices << a, b, c;
  m.faces.resize(1, 3);
  m.faces << 0, 1, 2;
  m.colors.resize(3, 3);
  m.colors << 1, 0, 0, 0, 1, 0, 0, 0, 1;
  m.id = id;
  return m;
}

synth::Shading flat() {
  synth::Shading s;
  s.ambient = 1;
  s.diffuse = 0;
  return s;
}

}  // namespace

TEST(MeshRaster, SingleTriangleCoverageDepthAndColour) {
  // Projected corners (0.8, 0.8), (7.0, 0.8), (0.8, 7.0) at depth 2: pixel (i, j) is covered iff its centre
  // satisfies i + 0.5 >= 0.8, j + 0.5 >= 0.8 and (i + 0.5) + (j + 0.5) <= 7.8, i.e. i >= 1, j >= 1, i + j <= 6.
  const auto m = triangle(unproject(0.8, 0.8, 2), unproject(7.0, 0.8, 2), unproject(0.8, 7.0, 2), 5);
  const synth::MeshImage img = synth::render_meshes(camera8(), {m}, flat());
  int covered = 0;
  for (int j = 0; j < 8; ++j) {
    for (int i = 0; i < 8; ++i) {
      const bool want = i >= 1 && j >= 1 && i + j <= 6;
      EXPECT_EQ(img.id_at(i, j), want ? 5 : 0) << "pixel (" << i << ", " << j << ")";
      covered += img.id_at(i, j) != 0;
      if (!want) {
        EXPECT_TRUE(std::isinf(img.z(i, j)));
        continue;
      }
      EXPECT_NEAR(img.z(i, j), 2.0, 1e-6);
      // Constant depth: barycentrics are affine in the image, l1 = (u - 0.8) / 6.2, l2 = (v - 0.8) / 6.2.
      const double l1 = (i + 0.5 - 0.8) / 6.2, l2 = (j + 0.5 - 0.8) / 6.2, l0 = 1 - l1 - l2;
      EXPECT_NEAR(img.r(i, j, 0), l0, 1e-6);
      EXPECT_NEAR(img.r(i, j, 1), l1, 1e-6);
      EXPECT_NEAR(img.r(i, j, 2), l2, 1e-6);
    }
  }
  EXPECT_EQ(covered, 15);
  // Winding does not matter (two-sided), and the mask is the ID buffer.
  auto flipped = m;
  flipped.faces << 0, 2, 1;
  const synth::MeshImage img2 = synth::render_meshes(camera8(), {flipped}, flat());
  EXPECT_EQ(img2.id, img.id);
  const cv::Mat mask = img.mask(5);
  EXPECT_EQ(cv::countNonZero(mask), 15);
  EXPECT_EQ(mask.at<uint8_t>(1, 1), 1);  // (row j = 1, column i = 1)
  EXPECT_EQ(mask.at<uint8_t>(6, 1), 0);
  // to_rgb8 rounds the colour at pixel (1, 1).
  const cv::Mat rgb = img.to_rgb8();
  EXPECT_EQ(rgb.at<cv::Vec3b>(1, 1)[1], static_cast<uint8_t>(std::lround(0.7 / 6.2 * 255)));
}

TEST(MeshRaster, PerspectiveCorrectAgainstRayIntersection) {
  // A triangle receding in depth: attributes must follow 3D barycentrics, not screen-space ones.
  const Eigen::RowVector3d A = unproject(0.5, 0.5, 1.0), B = unproject(7.6, 1.0, 4.0), C = unproject(1.0, 7.6, 2.5);
  const auto m = triangle(A, B, C);
  const synth::MeshImage img = synth::render_meshes(camera8(), {m}, flat());
  int checked = 0;
  for (int j = 0; j < 8; ++j) {
    for (int i = 0; i < 8; ++i) {
      // Independent: intersect the pixel's ray d = ((u - cx) / fx, (v - cy) / fy, 1) with the plane of ABC,
      // A + s (B - A) + t (C - A) = λ d.
      const Eigen::Vector3d d((i + 0.5 - 4) / 4, (j + 0.5 - 4) / 4, 1);
      Eigen::Matrix3d M;
      M.col(0) = (B - A).transpose();
      M.col(1) = (C - A).transpose();
      M.col(2) = -d;
      const Eigen::Vector3d x = M.colPivHouseholderQr().solve(-A.transpose());
      const double s = x[0], t = x[1], lambda = x[2];
      const double b0 = 1 - s - t;
      const double margin = std::min({b0, s, t});
      if (std::abs(margin) < 1e-6) continue;  // on an edge: the tie rule decides
      ASSERT_EQ(img.id_at(i, j) != 0, margin > 0) << "pixel (" << i << ", " << j << ")";
      if (margin < 0) continue;
      EXPECT_NEAR(img.z(i, j), lambda, 1e-5) << "pixel (" << i << ", " << j << ")";  // d has z = 1
      EXPECT_NEAR(img.r(i, j, 0), b0, 1e-5);
      EXPECT_NEAR(img.r(i, j, 1), s, 1e-5);
      EXPECT_NEAR(img.r(i, j, 2), t, 1e-5);
      ++checked;
    }
  }
  EXPECT_GT(checked, 15);
}

TEST(MeshRaster, SharedEdgeThroughPixelCentresIsCoveredOnce) {
  // Square (1, 1)-(7, 7) split along the diagonal, which passes through the centres (k + 0.5, k + 0.5).
  const auto p = [](double u, double v) { return unproject(u, v, 3.0); };
  const auto upper = triangle(p(1, 1), p(7, 1), p(7, 7), 1);
  const auto lower = triangle(p(1, 1), p(7, 7), p(1, 7), 2);
  const auto a = synth::render_meshes(camera8(), {upper});
  const auto b = synth::render_meshes(camera8(), {lower});
  const auto both = synth::render_meshes(camera8(), {upper, lower});
  for (int j = 0; j < 8; ++j) {
    for (int i = 0; i < 8; ++i) {
      const bool in_square = i >= 1 && i <= 6 && j >= 1 && j <= 6;
      const int count = (a.id_at(i, j) != 0) + (b.id_at(i, j) != 0);
      EXPECT_EQ(count, in_square ? 1 : 0) << "pixel (" << i << ", " << j << ")";
      EXPECT_EQ(both.id_at(i, j) != 0, in_square);
    }
  }
}

TEST(MeshRaster, NearerSurfaceWinsInEitherOrder) {
  const auto far = triangle(unproject(0, 0, 3), unproject(8, 0, 3), unproject(0, 8, 3), 1);
  const auto near = triangle(unproject(2, 2, 1), unproject(8, 2, 1), unproject(2, 8, 1), 2);
  for (const auto& order : {std::vector<synth::RasterMesh>{far, near}, std::vector<synth::RasterMesh>{near, far}}) {
    const auto img = synth::render_meshes(camera8(), order, flat());
    EXPECT_EQ(img.id_at(1, 1), 1);  // centre (1.5, 1.5): only the far one
    EXPECT_NEAR(img.z(1, 1), 3.0, 1e-6);
    EXPECT_EQ(img.id_at(3, 3), 2);  // centre (3.5, 3.5): both, the near one wins
    EXPECT_NEAR(img.z(3, 3), 1.0, 1e-6);
    EXPECT_EQ(img.id_at(6, 2), 2);  // centre (6.5, 2.5): only the near one
    EXPECT_EQ(img.id_at(7, 7), 0);
    int nonzero = 0;
    for (int id : img.id) nonzero += id != 0;
    EXPECT_EQ(cv::countNonZero(img.mask(1)) + cv::countNonZero(img.mask(2)), nonzero);
  }
}

TEST(MeshRaster, LambertShadingAndTexture) {
  auto m = triangle(unproject(0, 0, 2), unproject(8, 0, 2), unproject(0, 8, 2));
  m.colors.setConstant(0.5);
  synth::Shading s;
  s.ambient = 0.2;
  s.diffuse = 0.6;
  s.light_direction = Eigen::Vector3d(0, 0, -1);  // towards the camera: n·l = 1 for the facing plane
  auto img = synth::render_meshes(camera8(), {m}, s);
  EXPECT_NEAR(img.r(2, 2, 0), 0.5 * (0.2 + 0.6), 1e-6);
  s.light_direction = Eigen::Vector3d(0, std::sin(M_PI / 3), -std::cos(M_PI / 3));  // 60 degrees off
  img = synth::render_meshes(camera8(), {m}, s);
  EXPECT_NEAR(img.r(2, 2, 1), 0.5 * (0.2 + 0.6 * 0.5), 1e-6);
  s.light_direction = Eigen::Vector3d(0, 0, 1);  // from behind: ambient only
  img = synth::render_meshes(camera8(), {m}, s);
  EXPECT_NEAR(img.r(2, 2, 2), 0.5 * 0.2, 1e-6);
  // A texture sees the interpolated texture coordinate (here the camera point).
  m.tex_coords = m.vertices;
  m.texture = [](const Eigen::Vector3d& p, const Eigen::Vector3d&) { return Eigen::Vector3d(p.x() < 0 ? 1 : 0, 0, 0); };
  img = synth::render_meshes(camera8(), {m}, flat());
  EXPECT_EQ(img.r(1, 3, 0), 1.0f);  // u = 1.5 < cx
  EXPECT_EQ(img.r(4, 1, 0), 0.0f);  // u = 4.5 > cx
}

TEST(MeshRaster, NearPlaneSkipsAndBadInputThrows) {
  auto m = triangle(unproject(0, 0, 2), unproject(8, 0, 2), unproject(0, 8, 2));
  m.vertices(2, 2) = 0.001;  // behind the near plane (0.01)
  EXPECT_EQ(cv::countNonZero(synth::render_meshes(camera8(), {m}).mask(1)), 0);
  auto bad = triangle(unproject(0, 0, 2), unproject(8, 0, 2), unproject(0, 8, 2), 0);
  EXPECT_THROW(synth::render_meshes(camera8(), {bad}), std::runtime_error);
  bad.id = 1;
  bad.faces << 0, 1, 3;
  EXPECT_THROW(synth::render_meshes(camera8(), {bad}), std::runtime_error);
}

TEST(MeshRaster, DownsampleKeepsMasksExclusive) {
  // 4x4 rendered image: left column pair id 1 at depth 1, right pair id 2; downsample 2 -> 2x2.
  synth::MeshImage in;
  in.width = in.height = 4;
  in.rgb.assign(48, 0.0f);
  in.depth.assign(16, std::numeric_limits<float>::infinity());
  in.id.assign(16, 0);
  for (int y = 0; y < 4; ++y) {
    for (int x = 0; x < 4; ++x) {
      const size_t p = static_cast<size_t>(y * 4 + x);
      if (x < 3) {
        in.id[p] = 1;
        in.depth[p] = 1;
        in.rgb[p * 3] = 1;
      }
    }
  }
  in.id[3] = 2;  // pixel (3, 0): one sub-pixel of id 2, one of id 1, two of background in block (1, 0)
  in.depth[3] = 0.5f;
  const auto out = synth::downsample(in, 2);
  ASSERT_EQ(out.width, 2);
  EXPECT_EQ(out.id_at(0, 0), 1);
  EXPECT_FLOAT_EQ(out.r(0, 0, 0), 1.0f);
  // Block (1, 0): id1 x2 (x = 2), background x1, id 2 x1 -> id 1.
  EXPECT_EQ(out.id_at(1, 0), 1);
  EXPECT_FLOAT_EQ(out.r(1, 0, 0), 0.5f);
  EXPECT_THROW(synth::downsample(in, 3), std::runtime_error);
}
