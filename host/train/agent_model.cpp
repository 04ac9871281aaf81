// AgentModel: per-frame transforms and their chain rule (HandJacobians for hands, the rigid block's
// vjp for the object), the tensor list, checkpoints and the canonical export.
// Partners: include/handsplat/train/agent_model.hpp, include/handsplat/ops/agent/agent.hpp.
#include "handsplat/train/agent_model.hpp"

#include <fmt/format.h>

#include <stdexcept>

#include "handsplat/models/pose_transforms.hpp"

namespace handsplat::train {

FrameTrack hand_track_values(const io::HandTrack& track) {
  FrameTrack f{track.num_frames(), models::kNumParams, {}};
  f.values.reserve(static_cast<size_t>(f.frames) * f.width);
  for (int t = 0; t < f.frames; ++t) {
    models::HandParams p;
    p.global_orient = track.global_orient[t];
    p.pose = track.hand_pose[t];
    p.shape = track.betas[t];
    p.transl = track.transl[t];
    const auto v = p.to_vector();
    f.values.insert(f.values.end(), v.data(), v.data() + v.size());
  }
  return f;
}

FrameTrack object_track_values(const io::ObjectTrack& track) {
  FrameTrack f{track.num_frames(), kObjectParams, {}};
  for (int t = 0; t < f.frames; ++t) {
    for (int c = 0; c < 3; ++c) f.values.push_back(track.rotation[t][c]);
    for (int c = 0; c < 3; ++c) f.values.push_back(track.translation[t][c]);
  }
  return f;
}

io::HandTrack to_hand_track(const FrameTrack& values, const io::HandTrack& like) {
  io::HandTrack h;
  h.flat_hand_mean = like.flat_hand_mean;
  for (int t = 0; t < values.frames; ++t) {
    const auto p =
        models::HandParams::from_vector(Eigen::Map<const Eigen::Matrix<double, models::kNumParams, 1>>(values.row(t)));
    h.global_orient.push_back(p.global_orient);
    h.hand_pose.push_back(p.pose);
    h.betas.push_back(p.shape);
    h.transl.push_back(p.transl);
  }
  return h;
}

io::ObjectTrack to_object_track(const FrameTrack& values, const io::ObjectTrack& like) {
  io::ObjectTrack o;
  o.mesh_file = like.mesh_file;
  o.mesh = like.mesh;
  o.scale = like.scale;
  for (int t = 0; t < values.frames; ++t) {
    const double* r = values.row(t);
    o.rotation.emplace_back(r[0], r[1], r[2]);
    o.translation.emplace_back(r[3], r[4], r[5]);
  }
  return o;
}

AgentModel::AgentModel(ocl::Context& ctx, ocl::Queue& q, const AgentSpec& spec)
    : net(ctx, q, spec.init, spec.config), track(spec.initial), spec_(&spec) {
  const int want = spec.is_hand() ? models::kNumParams : kObjectParams;
  if (track.width != want || track.values.size() != static_cast<size_t>(track.frames) * want)
    throw std::invalid_argument(fmt::format("AgentModel {}: track of width {} and {} values, expected width {}",
                                            spec.name(), track.width, track.values.size(), want));
}

std::vector<double> AgentModel::transforms(int t, models::HandJacobians* jac) const {
  const double* r = track.row(t);
  if (!is_hand()) {
    const auto A = models::rigid_transform({r[0], r[1], r[2]}, {r[3], r[4], r[5]}, spec_->object_scale);
    return {A.begin(), A.end()};
  }
  const auto p = models::HandParams::from_vector(Eigen::Map<const Eigen::Matrix<double, models::kNumParams, 1>>(r));
  models::HandJacobians local;
  const auto out = spec_->hand->forward_with_jacobians(p, jac ? *jac : local);
  return {out.transforms.data(), out.transforms.data() + out.transforms.size()};
}

std::vector<double> AgentModel::frame_gradient(int t, const std::vector<double>& v_transforms,
                                               const models::HandJacobians* jac) const {
  const double* r = track.row(t);
  if (!is_hand()) {
    std::array<double, 12> vA{};
    std::copy(v_transforms.begin(), v_transforms.begin() + 12, vA.begin());
    Eigen::Vector3d v_phi, v_gamma;
    models::rigid_transform_vjp({r[0], r[1], r[2]}, spec_->object_scale, vA, v_phi, v_gamma);
    return {v_phi[0], v_phi[1], v_phi[2], v_gamma[0], v_gamma[1], v_gamma[2]};
  }
  if (!jac) throw std::logic_error("AgentModel::frame_gradient: a hand needs the Jacobians of transforms()");
  Eigen::Matrix<double, models::kNumJoints, 12, Eigen::RowMajor> vA;
  for (int i = 0; i < vA.size(); ++i) vA.data()[i] = v_transforms[i];
  const auto g = jac->vjp(Eigen::Matrix<double, models::kNumJoints21, 3, Eigen::RowMajor>::Zero(), vA);
  return {g.data(), g.data() + g.size()};
}

std::vector<std::pair<std::string, ocl::DeviceBuffer<float>*>> AgentModel::buffers() {
  // An explicit agent's rows (means among them) are saved and loaded as ops::GaussianRows.
  std::vector<std::pair<std::string, ocl::DeviceBuffer<float>*>> out = {{"planes", &net.planes}};
  if (!net.explicit_gaussians()) out.insert(out.begin(), {"means", &net.means});
  for (auto [prefix, layers] :
       {std::pair{"appearance", &net.appearance}, {"deformation", &net.deformation}, {"geometry", &net.geometry}})
    for (size_t l = 0; l < layers->size(); ++l) {
      out.emplace_back(fmt::format("{}.{}.W", prefix, l), &(*layers)[l].W);
      out.emplace_back(fmt::format("{}.{}.b", prefix, l), &(*layers)[l].b);
    }
  return out;
}

std::vector<NamedTensor> AgentModel::tensors() {
  std::vector<NamedTensor> out = {{"means", &net.means, &grads.means, true, 3},
                                  {"planes", &net.planes, &grads.planes, false}};
  if (net.explicit_gaussians()) {
    out.push_back({"rotations", &net.rotations(), &grads.quats, false, 4});
    out.push_back({"log_scales", &net.log_scales, &grads.log_scales, false, 1});
    out.push_back({"opacity_logits", &net.opacity_logits, &grads.opacity_logits, false, 1});
  }
  auto add = [&](const char* prefix, std::vector<ops::AgentLayer>& params, std::vector<ops::AgentLayer>& g) {
    g.resize(params.size());
    for (size_t l = 0; l < params.size(); ++l) {
      out.push_back({fmt::format("{}.{}.W", prefix, l), &params[l].W, &g[l].W, false});
      out.push_back({fmt::format("{}.{}.b", prefix, l), &params[l].b, &g[l].b, false});
    }
  };
  add("appearance", net.appearance, grads.appearance);
  add("deformation", net.deformation, grads.deformation);
  add("geometry", net.geometry, grads.geometry);
  return out;
}

void AgentModel::save(ocl::Queue& q, io::TensorArchive& archive) const {
  auto* self = const_cast<AgentModel*>(this);  // buffers() only hands out pointers; nothing is modified
  for (auto& [name, buf] : self->buffers()) archive.put(this->name() + "/" + name, buf->read(q));
  archive.put(name() + "/track", track.values);
  if (net.explicit_gaussians()) {
    const std::string p = name() + "/";
    auto r = net.gaussian_rows(q);
    archive.put(p + "count", std::vector<int64_t>{static_cast<int64_t>(r.count)});
    archive.put(p + "means", std::move(r.means));
    archive.put(p + "rotations", std::move(r.quats));
    archive.put(p + "base_scales", std::move(r.scales));
    archive.put(p + "log_scales", std::move(r.log_scales));
    archive.put(p + "opacity_logits", std::move(r.opacity_logits));
  }
}

void AgentModel::load(ocl::Queue& q, const io::TensorArchive& archive) {
  if (net.explicit_gaussians()) {
    const std::string p = name() + "/";
    const int64_t count = archive.ints(p + "count", 1)[0];
    if (count < 1) throw std::runtime_error(fmt::format("checkpoint: '{}count' is {}, expected >= 1", p, count));
    const size_t n = static_cast<size_t>(count);
    net.set_gaussians(q, {n, archive.floats(p + "means", n * 3), archive.floats(p + "rotations", n * 4),
                          archive.floats(p + "base_scales", n * 3), archive.floats(p + "log_scales", n),
                          archive.floats(p + "opacity_logits", n)});
  }
  for (auto& [name, buf] : buffers()) buf->write(q, archive.floats(this->name() + "/" + name, buf->size()));
  track.values = archive.doubles(name() + "/track", track.values.size());
}

raster::Gaussians AgentModel::canonical_gaussians(ocl::Queue& q) {
  const int K = net.joints();
  std::vector<double> identity;
  for (int k = 0; k < K; ++k) identity.insert(identity.end(), {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0});
  ops::DeviceGaussians g;
  net.forward(q, identity, g);
  return g.download(q);
}

}  // namespace handsplat::train
