// The trainer's configuration (include/handsplat/train/config.hpp): profiles, JSON round trip, and
// that every bad field is named in the error.
#include <gtest/gtest.h>

#include "handsplat/train/checkpoint_key.hpp"
#include "handsplat/train/config.hpp"
#include "support/error_of.hpp"

namespace handsplat::test {
namespace {

using train::config_from_json;
using train::profile_config;

// The message config_from_json(j) throws.
std::string config_error(const nlohmann::json& j) {
  return error_of([&] { config_from_json(j, "cfg.json"); });
}

// That config_from_json refuses j with a message naming `field` and the file (an accepted j's
// "(no exception)" names neither).
void refused(const nlohmann::json& j, const std::string& field) {
  const std::string e = config_error(j);
  EXPECT_NE(e.find(field), std::string::npos) << j.dump() << ": " << e;
  EXPECT_NE(e.find("cfg.json"), std::string::npos) << j.dump() << ": " << e;
}

TEST(TrainConfig, PaperProfileHasThePapersValues) {
  const auto c = profile_config("paper");
  EXPECT_EQ(c.single.iterations, 45000);
  EXPECT_DOUBLE_EQ(c.single.lr_means_init, 1.6e-4);
  EXPECT_DOUBLE_EQ(c.single.lr_means_final, 1.6e-6);
  EXPECT_DOUBLE_EQ(c.single.lr_network, 1e-4);
  EXPECT_DOUBLE_EQ(c.single.weights.ssim, 0.2);
  EXPECT_DOUBLE_EQ(c.single.weights.vgg, 1.0);
  EXPECT_DOUBLE_EQ(c.single.weights.lbs, 1000.0);
  EXPECT_DOUBLE_EQ(c.single.weights.color, 0.1);
  EXPECT_DOUBLE_EQ(c.single.weights.scale, 100.0);
  EXPECT_DOUBLE_EQ(c.joint.contact_weight, 1.0);
  EXPECT_EQ(c.joint.contact, "translation");
  EXPECT_EQ(c.agents.hand_gaussians, 50000);
  EXPECT_EQ(c.agents.triplane_resolution, 256);
  EXPECT_EQ(c.agents.triplane_channels, 32);
  // Where the paper is silent, the released code's practice.
  EXPECT_EQ(c.single.background, "random");
  EXPECT_EQ(c.single.loss_normalization, "mask");
  EXPECT_EQ(c.joint.background, "random");
  EXPECT_EQ(c.joint.loss_normalization, "mask");
  // The object's densification on the released code's schedule.
  EXPECT_TRUE(c.agents.object_explicit);
  EXPECT_EQ(c.single.densify.every, 600);
  EXPECT_EQ(c.single.densify.from, 3000);
  EXPECT_EQ(c.single.densify.until, 15000);
  EXPECT_DOUBLE_EQ(c.single.densify.grad_threshold, 2e-4);
  EXPECT_EQ(c.single.densify.max_gaussians, 200000);
}

TEST(TrainConfig, ReleasedProfileHasTheReleaseScriptsValues) {
  const auto c = profile_config("released");
  EXPECT_EQ(c.single.iterations, 15000);
  EXPECT_DOUBLE_EQ(c.single.lr_means_init, 3.2e-4);
  EXPECT_DOUBLE_EQ(c.single.lr_means_final, 3.2e-6);
  EXPECT_DOUBLE_EQ(c.single.lr_planes, 1e-3);
  EXPECT_DOUBLE_EQ(c.single.lr_network, 1e-3);
  EXPECT_DOUBLE_EQ(c.single.lr_deformation, 1e-4);
  EXPECT_DOUBLE_EQ(c.single.lr_frame, 1e-4);
  EXPECT_EQ(c.single.lbs_target_every, 1);
  EXPECT_TRUE(c.agents.object_learn_geometry);
  EXPECT_EQ(c.joint.iterations, 30000);
  EXPECT_DOUBLE_EQ(c.joint.lr_transl, 2e-3);
  EXPECT_DOUBLE_EQ(c.joint.lr_transl_final, 2e-5);
  EXPECT_TRUE(c.joint.learn_global_orient);
}

TEST(TrainConfig, RefusesBadIssue12ValuesByName) {
  refused({{"single", {{"background", "white"}}}}, "single.background");
  refused({{"single", {{"loss_normalization", "pixels"}}}}, "single.loss_normalization");
  refused({{"single", {{"lbs_target_every", -1}}}}, "single.lbs_target_every");
  refused({{"single", {{"frame_params_from", -3}}}}, "single.frame_params_from");
  refused({{"single", {{"lr_planes", 0.0}}}}, "single.lr_planes");
  refused({{"single", {{"weights", {{"silhouette", -1.0}}}}}}, "single.weights.silhouette");
  refused({{"single", {{"weights", {{"smooth_pose", "a"}}}}}}, "single.weights.smooth_pose");
  refused({{"joint", {{"penetration_weight", -2.0}}}}, "joint.penetration_weight");
  refused({{"joint", {{"penetration_grid", 4}}}}, "joint.penetration_grid");
  refused({{"joint", {{"depth_order_weight", -1.0}}}}, "joint.depth_order_weight");
  refused({{"joint", {{"depth_order_margin", "1cm"}}}}, "joint.depth_order_margin");
  refused({{"joint", {{"depth_order_keep", 0.0}}}}, "joint.depth_order_keep");
  refused({{"single", {{"frame_optimizer", "sgd"}}}}, "single.frame_optimizer");
  refused({{"single", {{"occlusion_band", -1}}}}, "single.occlusion_band");
  refused({{"single", {{"occlusion_band", 65}}}}, "single.occlusion_band");
  refused({{"single", {{"occlusion_band", 1.5}}}}, "single.occlusion_band");
  refused({{"single", {{"occlusion_band_object", -2}}}}, "single.occlusion_band_object");
  refused({{"single", {{"occlusion_tolerance", -0.01}}}}, "single.occlusion_tolerance");
  refused({{"joint", {{"background", "grey"}}}}, "joint.background");
  refused({{"joint", {{"loss_normalization", "area"}}}}, "joint.loss_normalization");
  refused({{"joint", {{"lr_transl_final", -1e-5}}}}, "joint.lr_transl_final");
  refused({{"joint", {{"weights", {{"silhouette", -0.5}}}}}}, "joint.weights.silhouette");
  refused({{"output", {{"diagnostic_frames", -1}}}}, "output.diagnostic_frames");
  refused({{"agents", {{"object_learn_geometry", 1}}}}, "agents.object_learn_geometry");
}

TEST(TrainConfig, RefusesBadDensifyValuesByName) {
  const nlohmann::json on = {{"object_explicit", true}};
  auto densify = [&](const nlohmann::json& d) {
    return nlohmann::json{{"profile", "fast"}, {"agents", on}, {"single", {{"densify", d}}}};
  };
  refused(densify({{"every", -1}}), "single.densify.every");
  refused(densify({{"every", 1.5}}), "single.densify.every");
  refused(densify({{"from", -1}}), "single.densify.from");
  refused(densify({{"every", 50}, {"from", 300}, {"until", 100}}), "single.densify.until");
  refused(densify({{"grad_threshold", 0.0}}), "single.densify.grad_threshold");
  refused(densify({{"grad_threshold", "big"}}), "single.densify.grad_threshold");
  refused(densify({{"percent_dense", -0.01}}), "single.densify.percent_dense");
  refused(densify({{"min_opacity", 1.0}}), "single.densify.min_opacity");
  refused(densify({{"min_opacity", -0.1}}), "single.densify.min_opacity");
  refused(densify({{"max_gaussians", 0}}), "single.densify.max_gaussians");
  refused(densify({{"every", 50}, {"until", 500}, {"max_gaussians", 100}}), "single.densify.max_gaussians");
  refused(densify({{"bogus", 1}}), "single.densify.bogus");
  refused({{"profile", "fast"}, {"single", {{"densify", {{"every", 50}, {"until", 500}}}}}}, "agents.object_explicit");
  refused({{"agents", {{"object_explicit", true}, {"object_learn_geometry", true}}}}, "agents.object_explicit");
  refused({{"agents", {{"object_explicit", "yes"}}}}, "agents.object_explicit");
  refused({{"single", {{"lr_opacity", 0.0}}}}, "single.lr_opacity");
  refused({{"single", {{"lr_rotation", -1e-3}}}}, "single.lr_rotation");
  refused({{"single", {{"lr_log_scale", 0.0}}}}, "single.lr_log_scale");
  // Accepted: the switch with a schedule inside the stage.
  EXPECT_NO_THROW(config_from_json(densify({{"every", 50}, {"from", 100}, {"until", 400}}), "cfg.json"));
}

TEST(TrainConfig, RoundTripsEveryProfile) {
  for (const auto& name : train::profile_names()) {
    const auto c = profile_config(name);
    const auto j = train::to_json(c);
    const auto back = config_from_json(j, name);
    EXPECT_EQ(train::to_json(back), j) << name;
  }
}

TEST(TrainConfig, FastGraspIsFastWithTheGraspJointStage) {
  auto grasp = profile_config("fast_grasp");
  EXPECT_EQ(grasp.joint.contact, "surface_or_wrist");
  EXPECT_DOUBLE_EQ(grasp.joint.contact_reach, 0.08);
  EXPECT_DOUBLE_EQ(grasp.joint.depth_order_keep, 0.9);
  EXPECT_DOUBLE_EQ(grasp.joint.lr_transl_final, 1e-4);
  EXPECT_DOUBLE_EQ(grasp.joint.depth_order_behind_weight, 100.0);
  // Everything else is fast's: put those four back and the two are the same.
  const auto fast = profile_config("fast");
  grasp.profile = fast.profile;
  grasp.joint.contact = fast.joint.contact;
  grasp.joint.contact_reach = fast.joint.contact_reach;
  grasp.joint.depth_order_keep = fast.joint.depth_order_keep;
  grasp.joint.lr_transl_final = fast.joint.lr_transl_final;
  EXPECT_EQ(train::to_json(grasp), train::to_json(fast));
}

TEST(TrainConfig, FileOverridesItsBaseProfile) {
  const auto c =
      config_from_json({{"profile", "fast"}, {"single", {{"iterations", 7}, {"weights", {{"ssim", 0.5}}}}}}, "f");
  EXPECT_EQ(c.profile, "fast");
  EXPECT_EQ(c.single.iterations, 7);
  EXPECT_DOUBLE_EQ(c.single.weights.ssim, 0.5);
  EXPECT_EQ(c.agents.hand_gaussians, profile_config("fast").agents.hand_gaussians);
}

TEST(TrainConfig, ErrorsNameTheFileAndTheField) {
  EXPECT_NE(config_error({{"single", {{"iterationz", 3}}}}).find("cfg.json: unknown field 'single.iterationz'"),
            std::string::npos);
  EXPECT_NE(config_error({{"single", {{"iterations", "many"}}}}).find("'single.iterations'"), std::string::npos);
  EXPECT_NE(config_error({{"single", {{"iterations", "many"}}}}).find("expected an integer"), std::string::npos);
  EXPECT_NE(config_error({{"agents", {{"hand_gaussians", 0}}}}).find("'agents.hand_gaussians' is 0, expected > 0"),
            std::string::npos);
  EXPECT_NE(config_error({{"joint", {{"contact", "glue"}}}}).find("'joint.contact'"), std::string::npos);
  EXPECT_NE(config_error({{"joint", {{"contact_reach", 0.0}}}}).find("'joint.contact_reach' is 0, expected > 0"),
            std::string::npos);
  EXPECT_NE(config_error({{"single", {{"lr_frame_shared", -1e-3}}}})
                .find("'single.lr_frame_shared' is -0.001, expected >= 0"),
            std::string::npos);
  EXPECT_NE(config_error({{"single", {{"lr_frame_shared_final", "x"}}}}).find("'single.lr_frame_shared_final'"),
            std::string::npos);
  EXPECT_NE(
      config_error({{"single", {{"frame_shared_from", -5}}}}).find("'single.frame_shared_from' is -5, expected >= 0"),
      std::string::npos);
  EXPECT_NE(config_error({{"agents", {{"hand_inset", -1}}}}).find("'agents.hand_inset' is -1, expected >= 0"),
            std::string::npos);
  EXPECT_NE(config_error({{"single", {{"frame_shared_prior", -0.1}}}})
                .find("'single.frame_shared_prior' is -0.1, expected >= 0"),
            std::string::npos);
  EXPECT_NE(
      config_error({{"single", {{"hand_centres_rate", -1}}}}).find("'single.hand_centres_rate' is -1, expected >= 0"),
      std::string::npos);
  EXPECT_EQ(config_from_json({{"joint", {{"contact", "surface"}}}}, "f").joint.contact, "surface");
  EXPECT_EQ(config_from_json({{"joint", {{"contact", "surface_or_wrist"}}}}, "f").joint.contact, "surface_or_wrist");
  EXPECT_NE(
      config_error({{"joint", {{"ray_contact_weight", -2}}}}).find("'joint.ray_contact_weight' is -2, expected >= 0"),
      std::string::npos);
  EXPECT_NE(config_error({{"joint", {{"ray_contact_reach", 0}}}}).find("'joint.ray_contact_reach' is 0, expected > 0"),
            std::string::npos);
  EXPECT_NE(config_error({{"joint", {{"ray_contact_span", 2.5}}}})
                .find("'joint.ray_contact_span' is 2.5, expected at most 1 m"),
            std::string::npos);
  EXPECT_NE(config_error({{"joint", {{"ray_contact_exclusive", 3}}}}).find("'joint.ray_contact_exclusive'"),
            std::string::npos);
  EXPECT_NE(config_error({{"joint", {{"lr_transl_shared", -1e-3}}}})
                .find("'joint.lr_transl_shared' is -0.001, expected >= 0"),
            std::string::npos);
  EXPECT_NE(config_error({{"joint", {{"depth_order_behind_weight", -1}}}})
                .find("'joint.depth_order_behind_weight' is -1, expected >= 0"),
            std::string::npos);
  EXPECT_NE(config_error({{"profile", "slow"}}).find("unknown profile 'slow'"), std::string::npos);
  EXPECT_NE(config_error({{"single", {{"weights", {{"ssim", -1.0}}}}}}).find("'single.weights.ssim'"),
            std::string::npos);
  EXPECT_NE(config_error({{"agents", {{"appearance", {64, 0}}}}}).find("'agents.appearance' has width 0"),
            std::string::npos);
  EXPECT_NE(config_error(nlohmann::json::array()).find("expected a JSON object"), std::string::npos);
  // Stage 2 has no L_render: its weights block has no colour term.
  EXPECT_NE(config_error({{"joint", {{"weights", {{"color", 1.0}}}}}}).find("unknown field 'joint.weights.color'"),
            std::string::npos);
}

TEST(TrainConfig, ResumeKeyIgnoresOnlyWhatDoesNotChangeTheResult) {
  auto a = profile_config("fast");
  auto b = a;
  b.log_every = 1;
  b.checkpoint_every = 3;
  b.parallel = !a.parallel;
  b.output.video = false;
  EXPECT_EQ(train::resume_key(a), train::resume_key(b));
  b.single.lr_frame *= 2;
  EXPECT_NE(train::resume_key(a), train::resume_key(b));
}

}  // namespace
}  // namespace handsplat::test
