// TrainConfig -> ops options, and the agents of a sequence. Partners: include/handsplat/train/op_options.hpp.
#include "handsplat/train/op_options.hpp"

#include "handsplat/models/agent_init.hpp"
#include "handsplat/ops/loss/lbs_loss.hpp"

namespace handsplat::train {

ops::RasterOptions raster_options(const TrainConfig& c) {
  ops::RasterOptions o;
  o.tile_height = c.tile_height;
  o.deterministic = c.deterministic;
  return o;
}

ImageComparison single_comparison(const TrainConfig& c) {
  return {c.single.background, c.single.loss_normalization, c.single.weights, c.single.lpips};
}

ImageComparison joint_comparison(const TrainConfig& c) {
  return {c.joint.background, c.joint.loss_normalization, c.joint.weights, c.joint.lpips};
}

ops::AgentConfig agent_config(const AgentsConfig& a, uint64_t seed, int agent, bool hand) {
  ops::AgentConfig c;
  c.resolution = a.triplane_resolution;
  c.channels = a.triplane_channels;
  c.appearance = a.appearance;
  c.deformation = a.deformation;
  c.geometry = a.geometry;
  c.learn_geometry = a.learn_geometry || (!hand && a.object_learn_geometry);
  c.explicit_gaussians = !hand && a.object_explicit;
  c.learn_lbs = hand && a.learn_lbs;
  c.lbs_temperature = static_cast<float>(a.lbs_temperature);
  c.opacity = static_cast<float>(a.opacity);
  c.seed = static_cast<unsigned>(seed * 7919 + agent);
  return c;
}

eval::HandModels hand_models_for(const io::Sequence& seq, const std::filesystem::path& models_dir) {
  eval::HandModels m =
      eval::load_hand_models(models_dir, seq.hand_model, seq.has(io::Agent::kRight), seq.has(io::Agent::kLeft));
  if (m.right) m.right->set_flat_hand_mean(seq.initial.right->flat_hand_mean);
  if (m.left) m.left->set_flat_hand_mean(seq.initial.left->flat_hand_mean);
  return m;
}

std::vector<AgentSpec> build_specs(const io::Sequence& seq, const eval::HandModels& models, const TrainConfig& cfg) {
  std::vector<AgentSpec> specs;
  specs.reserve(seq.agents.size());
  for (io::Agent which : seq.agents) {
    AgentSpec s;
    s.which = which;
    models::AgentInitOptions init;
    init.scale_factor = cfg.agents.init_scale_factor;
    if (which == io::Agent::kObject) {
      const auto& obj = *seq.initial.object;
      init.target_count = cfg.agents.object_gaussians;
      models::AttributedMesh mesh;
      mesh.vertices = obj.mesh.vertices;
      mesh.faces = obj.mesh.faces;
      s.init = models::init_agent(mesh, init);
      s.object_scale = obj.scale;
      s.initial = object_track_values(obj);
    } else {
      const auto& model = which == io::Agent::kRight ? *models.right : *models.left;
      s.hand = &model;
      init.target_count = cfg.agents.hand_gaussians;
      init.inset = cfg.agents.hand_inset;
      s.init = models::init_hand_agent(model.data(), init);
      s.initial = hand_track_values(*seq.initial.hand(which));
      if (cfg.agents.learn_lbs) s.lbs_targets = ops::lbs_targets(model.data(), s.init.means);
    }
    s.config = agent_config(cfg.agents, cfg.seed, static_cast<int>(which), s.is_hand());
    specs.push_back(std::move(s));
  }
  return specs;
}

}  // namespace handsplat::train
