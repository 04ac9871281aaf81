// The scripted bimanual motion of the synthetic generator: per frame the object pose and, per hand,
// whether it approaches, holds or leaves the object, its placement (palm on the surface, fingers curled
// until they touch) and its MANO parameters. Partners: host/models/synth/motion_script.cpp,
// models/synth/generator.hpp, tests/models/test_synth.cpp.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <vector>

#include "handsplat/io/mesh_io.hpp"
#include "handsplat/models/hand_model.hpp"
#include "handsplat/models/object_model.hpp"

namespace handsplat::models::synth {

// Approximate signed distance to a closed mesh (negative inside): the nearest of dense surface samples,
// signed by that sample's normal. Exact enough (< 1.5 mm) for placing fingers on the surface.
class SurfaceDistance {
 public:
  explicit SurfaceDistance(const io::TriMesh& mesh, double spacing = 0.002);
  // Distance of p (mesh frame); points farther than `max_range` report max_range.
  double operator()(const Eigen::Vector3d& p, double max_range = 0.03) const;
  // Farthest intersection of the ray origin + s·dir (s > 0) with the mesh: point and unit face normal.
  bool ray_cast(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, Eigen::Vector3d& point,
                Eigen::Vector3d& normal) const;

 private:
  io::TriMesh mesh_;
  std::vector<Eigen::Vector3d> points_, normals_;
  double cell_ = 0.005;
  Eigen::Vector3d origin_;
  Eigen::Vector3i dims_;
  std::vector<std::vector<int>> cells_;
};

enum class HandPhase { kFree, kApproach, kHold, kRelease };

struct HandFrame {
  HandParams params;  // camera frame, for the model's flat_hand_mean setting
  HandPhase phase = HandPhase::kFree;
  double contact = 0;  // 0 = free, 1 = in full contact (blend weight of the grasp)
};

struct MotionFrame {
  RigidPose object;
  HandFrame right, left;
};

struct MotionOptions {
  int frames = 48;
  double object_distance = 0.55;  // metres from the camera
  unsigned long long seed = 0;    // varies the path, grasp spots and hand shapes slightly
};

// The whole script for an object mesh (canonical frame, scale 1) and the two hand models (same β
// for all frames, drawn from the seed). Deterministic for the inputs.
std::vector<MotionFrame> script_motion(const io::TriMesh& object, const HandModel& right, const HandModel& left,
                                       const MotionOptions& options);

}  // namespace handsplat::models::synth
