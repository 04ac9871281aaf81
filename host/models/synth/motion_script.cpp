// The scripted bimanual motion (include/handsplat/models/synth/motion_script.hpp): the object follows a
// smooth path once held; the right hand holds it first and lets go, the left takes over, so contacts
// change, hands enter and leave contact and occlude each other. Grasps put the palm on the surface and
// curl each finger until it touches (a signed-distance search), so holds look plausible for any mesh.
#include "handsplat/models/synth/motion_script.hpp"

#include <fmt/format.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <stdexcept>

namespace handsplat::models::synth {

namespace {

constexpr double kPi = std::numbers::pi;

double smoothstep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3 - 2 * x);
}

Eigen::Matrix3d rot(const Eigen::Vector3d& axis_angle) { return rodrigues(axis_angle); }

}  // namespace

// ---- SurfaceDistance ----

SurfaceDistance::SurfaceDistance(const io::TriMesh& mesh, double spacing) : mesh_(mesh) {
  io::validate_mesh(mesh, "SurfaceDistance mesh");
  const io::Points3 vn = mesh_vertex_normals(mesh);
  for (Eigen::Index i = 0; i < mesh.vertices.rows(); ++i) {
    points_.push_back(mesh.vertices.row(i).transpose());
    normals_.push_back(vn.row(i).transpose());
  }
  // Interior samples on a barycentric lattice for triangles larger than spacing².
  for (Eigen::Index f = 0; f < mesh.faces.rows(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.row(mesh.faces(f, 0)), b = mesh.vertices.row(mesh.faces(f, 1)),
                          c = mesh.vertices.row(mesh.faces(f, 2));
    const Eigen::Vector3d cr = (b - a).cross(c - a);
    const double len = std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()});
    const int n = static_cast<int>(std::ceil(len / spacing));
    if (n < 2 || cr.norm() < 1e-14) continue;
    const Eigen::Vector3d fn = cr.normalized();
    for (int i = 1; i < n; ++i) {
      for (int j = 1; i + j < n; ++j) {
        points_.push_back(a + (b - a) * (static_cast<double>(i) / n) + (c - a) * (static_cast<double>(j) / n));
        normals_.push_back(fn);
      }
    }
  }
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (const auto& p : points_) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  origin_ = lo.array() - cell_;
  dims_ = (((hi - lo).array() + 2 * cell_) / cell_).ceil().cast<int>().cwiseMax(1);
  cells_.resize(static_cast<size_t>(dims_.prod()));
  for (size_t i = 0; i < points_.size(); ++i) {
    const Eigen::Vector3i c =
        ((points_[i] - origin_) / cell_).array().floor().cast<int>().cwiseMax(0).cwiseMin(dims_.array() - 1);
    cells_[static_cast<size_t>((c.z() * dims_.y() + c.y()) * dims_.x() + c.x())].push_back(static_cast<int>(i));
  }
}

double SurfaceDistance::operator()(const Eigen::Vector3d& p, double max_range) const {
  const Eigen::Vector3d q = (p - origin_) / cell_;
  const Eigen::Vector3i c = q.array().floor().cast<int>();
  const int rings = static_cast<int>(std::ceil(max_range / cell_)) + 1;
  double best = std::numeric_limits<double>::infinity();
  int best_id = -1;
  for (int k = 0; k <= rings; ++k) {
    for (int z = c.z() - k; z <= c.z() + k; ++z) {
      if (z < 0 || z >= dims_.z()) continue;
      for (int y = c.y() - k; y <= c.y() + k; ++y) {
        if (y < 0 || y >= dims_.y()) continue;
        for (int x = c.x() - k; x <= c.x() + k; ++x) {
          if (x < 0 || x >= dims_.x()) continue;
          if (std::max({std::abs(x - c.x()), std::abs(y - c.y()), std::abs(z - c.z())}) != k) continue;  // shell only
          for (int id : cells_[static_cast<size_t>((z * dims_.y() + y) * dims_.x() + x)]) {
            const double d = (points_[static_cast<size_t>(id)] - p).squaredNorm();
            if (d < best) {
              best = d;
              best_id = id;
            }
          }
        }
      }
    }
    // Every point in shells beyond k is at least k cells away.
    if (best_id >= 0 && std::sqrt(best) <= k * cell_) break;
  }
  if (best_id < 0 || std::sqrt(best) > max_range) return max_range;
  const double d = std::sqrt(best);
  const double side = (p - points_[static_cast<size_t>(best_id)]).dot(normals_[static_cast<size_t>(best_id)]);
  return side >= 0 ? d : -d;
}

bool SurfaceDistance::ray_cast(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, Eigen::Vector3d& point,
                               Eigen::Vector3d& normal) const {
  double best = -1;
  for (Eigen::Index f = 0; f < mesh_.faces.rows(); ++f) {
    const Eigen::Vector3d a = mesh_.vertices.row(mesh_.faces(f, 0)), b = mesh_.vertices.row(mesh_.faces(f, 1)),
                          c = mesh_.vertices.row(mesh_.faces(f, 2));
    // Möller–Trumbore.
    const Eigen::Vector3d e1 = b - a, e2 = c - a, pv = dir.cross(e2);
    const double det = e1.dot(pv);
    if (std::abs(det) < 1e-18) continue;
    const Eigen::Vector3d tv = origin - a;
    const double u = tv.dot(pv) / det;
    if (u < 0 || u > 1) continue;
    const Eigen::Vector3d qv = tv.cross(e1);
    const double v = dir.dot(qv) / det;
    if (v < 0 || u + v > 1) continue;
    const double s = e2.dot(qv) / det;
    if (s > best) {
      best = s;
      point = origin + s * dir;
      normal = e1.cross(e2).normalized();
    }
  }
  if (best <= 0) return false;
  if (normal.dot(dir) < 0) normal = -normal;  // the farthest hit leaves the surface: outward along dir
  return true;
}

namespace {

// Joints of each finger in MANO order and the finger's curl profile (radians at curl 1).
struct FingerDef {
  std::array<int, 3> joints;
  std::array<double, 3> angles;
};
constexpr std::array<FingerDef, 5> kFingers = {{
    {{1, 2, 3}, {1.15, 1.45, 0.95}},     // index
    {{4, 5, 6}, {1.15, 1.45, 0.95}},     // middle
    {{7, 8, 9}, {1.15, 1.45, 0.95}},     // pinky
    {{10, 11, 12}, {1.15, 1.45, 0.95}},  // ring
    {{13, 14, 15}, {0.45, 0.75, 0.9}},   // thumb
}};

// The geometry of a hand at rest (full pose zero) that placing and curling need.
struct HandFrameGeometry {
  Eigen::Vector3d wrist;       // J_0
  Eigen::Vector3d palm_point;  // on the palm surface, below the palm centre
  Eigen::Matrix3d frame;       // columns: finger direction, palm normal (out of the palm), side
  std::array<Eigen::Vector3d, 5> curl_axes;
  std::array<std::vector<int>, 5> finger_vertices;
  std::vector<int> palm_vertices;
};

HandParams params_for(const HandModel& model, const Eigen::Matrix<double, 10, 1>& beta, const Eigen::Matrix3d& R,
                      const Eigen::Vector3d& gamma, const Eigen::Matrix<double, 45, 1>& full_theta) {
  HandParams p;
  p.shape = beta;
  p.global_orient = rotation_to_axis_angle(R);
  p.transl = gamma;
  p.pose = model.flat_hand_mean() ? full_theta : Eigen::Matrix<double, 45, 1>(full_theta - model.data().hands_mean);
  return p;
}

HandFrameGeometry hand_geometry(const HandModel& model, const Eigen::Matrix<double, 10, 1>& beta) {
  HandFrameGeometry g;
  const HandOutput rest = model.forward(params_for(model, beta, Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero(),
                                                   Eigen::Matrix<double, 45, 1>::Zero()));
  HandParams meanp;
  meanp.shape = beta;
  if (model.flat_hand_mean()) meanp.pose = model.data().hands_mean;
  const HandOutput mean = model.forward(meanp);
  g.wrist = rest.rest_joints.row(0).transpose();
  const auto J = [&](int j) { return Eigen::Vector3d(rest.joints21.row(j).transpose()); };
  const Eigen::Vector3d knuckles = (J(1) + J(4) + J(7) + J(10)) / 4;
  const Eigen::Vector3d f = (knuckles - J(0)).normalized();
  // The palm normal is where the fingers curl to in the (bent) mean pose.
  Eigen::Vector3d curl = Eigen::Vector3d::Zero();
  for (int tip = 17; tip <= 20; ++tip) curl += Eigen::Vector3d(mean.joints21.row(tip).transpose()) - J(tip);
  Eigen::Vector3d n = (curl - curl.dot(f) * f).normalized();
  const Eigen::Vector3d side = f.cross(n);
  g.frame.col(0) = f;
  g.frame.col(1) = n;
  g.frame.col(2) = side;
  const Eigen::Vector3d centre = (J(0) + J(1) + J(4) + J(7) + J(10)) / 5;
  // Palm vertices: skinned mostly by the wrist.
  const auto& W = model.data().weights;
  double best = -std::numeric_limits<double>::infinity();
  for (int v = 0; v < model.num_vertices(); ++v) {
    Eigen::Index arg;
    W.row(v).maxCoeff(&arg);
    const Eigen::Vector3d x = rest.vertices.row(v).transpose();
    if (arg == 0) g.palm_vertices.push_back(v);
    for (int fi = 0; fi < 5; ++fi) {
      if (std::find(kFingers[static_cast<size_t>(fi)].joints.begin(), kFingers[static_cast<size_t>(fi)].joints.end(),
                    static_cast<int>(arg)) != kFingers[static_cast<size_t>(fi)].joints.end())
        g.finger_vertices[static_cast<size_t>(fi)].push_back(v);
    }
    const Eigen::Vector3d d = x - centre;
    if ((d - d.dot(n) * n).norm() < 0.012 && d.dot(n) > best) best = d.dot(n);
  }
  g.palm_point = centre + best * n;
  for (int fi = 0; fi < 4; ++fi) g.curl_axes[static_cast<size_t>(fi)] = f.cross(n).normalized();
  const Eigen::Vector3d thumb_dir = (J(16) - J(13)).normalized();
  g.curl_axes[4] = thumb_dir.cross(n).normalized();
  return g;
}

Eigen::Matrix<double, 45, 1> finger_pose(const HandFrameGeometry& g, const std::array<double, 5>& curl) {
  Eigen::Matrix<double, 45, 1> th = Eigen::Matrix<double, 45, 1>::Zero();
  for (size_t fi = 0; fi < 5; ++fi) {
    for (size_t k = 0; k < 3; ++k) {
      const int j = kFingers[fi].joints[k];
      th.segment<3>(3 * (j - 1)) = g.curl_axes[fi] * (kFingers[fi].angles[k] * curl[fi]);
    }
  }
  return th;
}

// A hold in the object frame.
struct Grasp {
  Eigen::Matrix3d R;      // hand rotation (object frame)
  Eigen::Vector3d wrist;  // world position of J_0 in the object frame (= J_0 + Γ)
  std::array<double, 5> curl{};
  Eigen::Vector3d normal;  // outward surface normal at the contact
};

constexpr std::array<double, 5> kOpenCurl = {0.12, 0.12, 0.15, 0.13, 0.08};

Grasp make_grasp(const HandModel& model, const Eigen::Matrix<double, 10, 1>& beta, const HandFrameGeometry& g,
                 const SurfaceDistance& sdf, const Eigen::Vector3d& centre, const Eigen::Vector3d& direction,
                 const Eigen::Vector3d& finger_tangent) {
  Eigen::Vector3d c, n;
  if (!sdf.ray_cast(centre, direction.normalized(), c, n))
    throw std::runtime_error("synthetic motion: no surface found along a grasp direction (is the mesh closed?)");
  Eigen::Vector3d t = finger_tangent - finger_tangent.dot(n) * n;
  if (t.norm() < 1e-6) t = n.unitOrthogonal();
  t.normalize();
  Eigen::Matrix3d target;
  target.col(0) = t;
  target.col(1) = -n;
  target.col(2) = t.cross(-n);
  Grasp gr;
  gr.normal = n;
  gr.R = target * g.frame.transpose();
  const double gap = 0.001;
  gr.wrist = c + gap * n - gr.R * (g.palm_point - g.wrist);
  // Push the hand out until the palm does not sink in (convex spots touch at a point, concave ones not).
  for (int it = 0; it < 10; ++it) {
    const HandParams p = params_for(model, beta, gr.R, gr.wrist - g.wrist, finger_pose(g, kOpenCurl));
    const HandOutput o = model.forward(p);
    double worst = 0;
    for (int v : g.palm_vertices) worst = std::min(worst, sdf(o.vertices.row(v).transpose()));
    if (worst > -0.001) break;
    gr.wrist += (-worst) * n;
  }
  // Curl the fingers together; each stops at its first touch.
  std::array<double, 5> curl = kOpenCurl;
  std::array<bool, 5> done{};
  const auto finger_depth = [&](const std::array<double, 5>& c, size_t fi) {
    const HandOutput o = model.forward(params_for(model, beta, gr.R, gr.wrist - g.wrist, finger_pose(g, c)));
    double worst = std::numeric_limits<double>::infinity();
    for (int v : g.finger_vertices[fi]) worst = std::min(worst, sdf(o.vertices.row(v).transpose()));
    return worst;
  };
  // A digit already inside at the open pose (the thumb sticks out palm-wards) opens further until it
  // rests on the surface: the thumb may swing far, fingers may hyperextend a little.
  for (size_t fi = 0; fi < 5; ++fi) {
    const double lowest = fi == 4 ? -1.2 : -0.3;
    if (finger_depth(curl, fi) >= 0.0015) continue;
    while (curl[fi] > lowest && finger_depth(curl, fi) < 0.0015) curl[fi] -= 0.05;
    done[fi] = true;
  }
  for (double c_try = 0.1; c_try <= 1.0 + 1e-9; c_try += 0.04) {
    std::array<double, 5> trial = curl;
    for (size_t fi = 0; fi < 5; ++fi)
      if (!done[fi]) trial[fi] = std::max(curl[fi], c_try);
    const HandOutput o = model.forward(params_for(model, beta, gr.R, gr.wrist - g.wrist, finger_pose(g, trial)));
    bool all = true;
    for (size_t fi = 0; fi < 5; ++fi) {
      if (done[fi]) continue;
      double worst = std::numeric_limits<double>::infinity();
      for (int v : g.finger_vertices[fi]) worst = std::min(worst, sdf(o.vertices.row(v).transpose()));
      if (worst < 0.0015) {
        done[fi] = true;
        curl[fi] = worst < -0.003 ? curl[fi] : trial[fi];  // deep at once: keep the last free curl
      } else {
        curl[fi] = trial[fi];
        all = false;
      }
    }
    if (all) break;
  }
  gr.curl = curl;
  return gr;
}

struct WorldPose {
  Eigen::Quaterniond q;
  Eigen::Vector3d wrist;
  std::array<double, 5> curl{};
};

WorldPose to_world(const Grasp& g, const RigidPose& obj) {
  const Eigen::Matrix3d Ro = rot(obj.rotation);
  WorldPose w;
  w.q = Eigen::Quaterniond(Ro * g.R);
  w.wrist = Ro * g.wrist + obj.translation;
  w.curl = g.curl;
  return w;
}

WorldPose blend(const WorldPose& a, const WorldPose& b, double alpha, double curl_alpha) {
  WorldPose w;
  w.q = a.q.slerp(alpha, b.q);
  w.wrist = (1 - alpha) * a.wrist + alpha * b.wrist;
  for (size_t i = 0; i < 5; ++i) w.curl[i] = (1 - curl_alpha) * a.curl[i] + curl_alpha * b.curl[i];
  return w;
}

// Away from the object: backed off along the contact normal, raised a little, fingers open.
WorldPose backed_off(const WorldPose& hold, const Eigen::Vector3d& world_normal, double distance) {
  WorldPose w = hold;
  w.wrist += distance * world_normal + Eigen::Vector3d(0, -0.015, 0);
  w.q = Eigen::Quaterniond(Eigen::AngleAxisd(0.25, world_normal.unitOrthogonal())) * hold.q;
  w.curl = kOpenCurl;
  return w;
}

}  // namespace

std::vector<MotionFrame> script_motion(const io::TriMesh& object, const HandModel& right, const HandModel& left,
                                       const MotionOptions& opt) {
  if (opt.frames < 1) throw std::runtime_error(fmt::format("synthetic motion: {} frames, expected >= 1", opt.frames));
  std::mt19937_64 rng(opt.seed * 0x9E3779B97F4A7C15ull + 12345);
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::Matrix<double, 10, 1> beta_r, beta_l;
  for (int k = 0; k < 10; ++k) beta_r[k] = std::clamp(0.7 * normal(rng), -1.8, 1.8);
  for (int k = 0; k < 10; ++k) beta_l[k] = std::clamp(beta_r[k] + 0.15 * normal(rng), -1.8, 1.8);  // same person
  const double ph1 = 0.6 * uni(rng), ph2 = 0.6 * uni(rng), amp = 1.0 + 0.2 * uni(rng), yaw0 = 0.3 * uni(rng);

  const SurfaceDistance sdf(object);
  const Eigen::Vector3d centre = object.vertices.colwise().mean().transpose();

  // Object pose over normalised time s; it moves only once held (s >= 0.15).
  const Eigen::Matrix3d base = Eigen::AngleAxisd(yaw0 + 0.35, Eigen::Vector3d::UnitY()).toRotationMatrix() *
                               Eigen::AngleAxisd(kPi - 0.45, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Eigen::Vector3d base_t(0.0, 0.015, opt.object_distance);
  auto object_pose = [&](double s) {
    const double w = smoothstep((s - 0.15) / 0.85);
    const double yaw = amp * 0.85 * std::sin(2 * kPi * 0.55 * w + ph1) - amp * 0.85 * std::sin(ph1);
    const double pitch = 0.35 * std::sin(2 * kPi * 0.8 * w + ph2) - 0.35 * std::sin(ph2);
    const double roll = 0.25 * std::sin(kPi * w);
    const Eigen::Matrix3d R = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitY()).toRotationMatrix() *
                              Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitX()).toRotationMatrix() *
                              Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()).toRotationMatrix() * base;
    RigidPose p;
    p.rotation = rotation_to_axis_angle(R);
    p.translation = base_t + Eigen::Vector3d(0.045 * amp * std::sin(2 * kPi * 0.7 * w), -0.05 * std::sin(kPi * w),
                                             0.04 * std::sin(2 * kPi * 0.5 * w));
    // R (c) + t: keep the mesh centre on the path, whatever the canonical origin.
    p.translation -= R * centre;
    return p;
  };

  // Grasp spots, chosen in camera directions at s = 0 and expressed in the object frame.
  const Eigen::Matrix3d R0t = rot(object_pose(0).rotation).transpose();
  const HandFrameGeometry geo_r = hand_geometry(right, beta_r);
  const HandFrameGeometry geo_l = hand_geometry(left, beta_l);
  const Grasp grasp_r =
      make_grasp(right, beta_r, geo_r, sdf, centre, R0t * Eigen::Vector3d(1.0, 0.05 + 0.1 * uni(rng), 0.15),
                 R0t * Eigen::Vector3d(0.0, 0.25, -1.0));
  const Grasp grasp_l =
      make_grasp(left, beta_l, geo_l, sdf, centre, R0t * Eigen::Vector3d(-0.55, -0.45 + 0.1 * uni(rng), -0.7),
                 R0t * Eigen::Vector3d(0.35, 1.0, 0.2));

  struct Timeline {
    double approach, hold, release, gone;  // phase starts in s; release >= 1 means held to the end
  };
  const Timeline tr = {0.0, 0.12, 0.70, 0.84};
  const Timeline tl = {0.25, 0.38, 2.0, 2.0};

  auto hand_at = [&](double s, const Grasp& grasp, const Timeline& tl_, const HandModel& model,
                     const HandFrameGeometry& geo, const Eigen::Matrix<double, 10, 1>& beta) {
    const RigidPose obj = object_pose(s);
    HandFrame hf;
    WorldPose pose;
    const WorldPose hold_now = to_world(grasp, obj);
    if (s < tl_.hold) {
      const RigidPose obj_c = object_pose(tl_.hold);
      const WorldPose hold_c = to_world(grasp, obj_c);
      const WorldPose start = backed_off(hold_c, rot(obj_c.rotation) * grasp.normal, 0.08);
      const double a = smoothstep((s - tl_.approach) / (tl_.hold - tl_.approach));
      pose = blend(start, hold_now, a, smoothstep((a - 0.45) / 0.55));
      hf.phase = s < tl_.approach ? HandPhase::kFree : HandPhase::kApproach;
      hf.contact = 0;
    } else if (s < tl_.release) {
      pose = hold_now;
      hf.phase = HandPhase::kHold;
      hf.contact = 1;
    } else {
      const RigidPose obj_r = object_pose(tl_.release);
      const WorldPose hold_r = to_world(grasp, obj_r);
      const WorldPose end = backed_off(hold_r, rot(obj_r.rotation) * grasp.normal, 0.09);
      const double a = smoothstep((s - tl_.release) / (tl_.gone - tl_.release));
      pose = blend(hold_r, end, a, smoothstep(a / 0.5));
      hf.phase = s < tl_.gone ? HandPhase::kRelease : HandPhase::kFree;
      hf.contact = 0;
    }
    hf.params = params_for(model, beta, pose.q.toRotationMatrix(), pose.wrist - geo.wrist, finger_pose(geo, pose.curl));
    return hf;
  };

  std::vector<MotionFrame> frames(static_cast<size_t>(opt.frames));
  for (int t = 0; t < opt.frames; ++t) {
    const double s = opt.frames == 1 ? 0.5 : static_cast<double>(t) / (opt.frames - 1);
    MotionFrame& f = frames[static_cast<size_t>(t)];
    f.object = object_pose(s);
    f.right = hand_at(s, grasp_r, tr, right, geo_r, beta_r);
    f.left = hand_at(s, grasp_l, tl, left, geo_l, beta_l);
  }
  return frames;
}

}  // namespace handsplat::models::synth
