// CPU z-buffer triangle rasterizer for ground-truth frames, independent of the Gaussian rasterizer:
// perspective-correct barycentrics, vertex colours with an optional procedural texture, Lambert +
// ambient shading (or the albedo alone), and an ID buffer (agent id per pixel) from which the masks come. OpenCV camera
// axes, pixel (i, j) centred at (i + 0.5, j + 0.5). Partners: host/models/synth/mesh_raster.cpp,
// tests/models/test_mesh_raster.cpp, the generator (models/synth/generator.hpp).
#pragma once

#include <Eigen/Core>
#include <functional>
#include <opencv2/core.hpp>
#include <vector>

#include "handsplat/io/mesh_io.hpp"
#include "handsplat/raster/camera.hpp"

namespace handsplat::models::synth {

// Albedo from the interpolated texture coordinate and vertex colour (e.g. stripes in the object frame).
using ProceduralTexture = std::function<Eigen::Vector3d(const Eigen::Vector3d& tex, const Eigen::Vector3d& albedo)>;

struct RasterMesh {
  io::Points3 vertices;       // [V, 3] world frame
  io::Faces3 faces;           // [F, 3]
  io::Points3 colors;         // [V, 3] albedo in [0, 1]; 0 rows = uniform grey 0.7
  io::Points3 tex_coords;     // [V, 3] handed to `texture`, interpolated perspective-correctly; optional
  ProceduralTexture texture;  // optional
  int id = 1;                 // written into the ID buffer; must be > 0 (0 is background)
};

// kLambert: albedo · (ambient + diffuse · max(0, n·l)). kFlat: the albedo alone, no light term, so that
// view-independent colours can fit the frames exactly (the diagnostic sequences of tests/train/test_fit_exact.cpp).
enum class ShadingModel { kLambert, kFlat };

struct Shading {
  ShadingModel model = ShadingModel::kLambert;
  Eigen::Vector3d light_direction = Eigen::Vector3d(-0.3, -0.5, -1.0);  // towards the light, camera frame
  double ambient = 0.35;
  double diffuse = 0.65;
  Eigen::Vector3d background = Eigen::Vector3d::Zero();
};

struct MeshImage {
  int width = 0, height = 0;
  std::vector<float> rgb;    // [H, W, 3] in [0, 1] (shaded, clamped)
  std::vector<float> depth;  // [H, W] camera-space z of the visible surface, +inf where empty
  std::vector<int> id;       // [H, W] RasterMesh::id of the visible surface, 0 where empty

  float r(int x, int y, int c) const { return rgb[(static_cast<size_t>(y) * width + x) * 3 + c]; }
  float z(int x, int y) const { return depth[static_cast<size_t>(y) * width + x]; }
  int id_at(int x, int y) const { return id[static_cast<size_t>(y) * width + x]; }
  cv::Mat to_rgb8() const;          // CV_8UC3, RGB order
  cv::Mat mask(int mesh_id) const;  // CV_8UC1, 1 where id == mesh_id
};

// Renders the meshes into one image. Triangles are two-sided (normals face the camera for shading).
// A triangle with any vertex at z < camera.near is skipped (no clipping); a pixel centre on an edge
// shared by two triangles is covered by exactly one of them (top-left style rule). Depth ties keep the
// mesh drawn first.
MeshImage render_meshes(const raster::Camera& camera, const std::vector<RasterMesh>& meshes,
                        const Shading& shading = {});

// Box-filters an image rendered at `factor` times the resolution (intrinsics scaled by factor): RGB is
// averaged, each output pixel takes the id covering most of its sub-pixels (ties: the nearest), depth is
// that id's nearest sample. Used to anti-alias ground-truth frames while keeping masks exclusive.
MeshImage downsample(const MeshImage& image, int factor);

}  // namespace handsplat::models::synth
