// The trainer's chain rules: AgentModel::frame_gradient (dL/dA_k of a frame back to the frame's
// Φ θ β Γ for a hand, Φ Γ for the object) against central differences of AgentModel::transforms,
// and the joint stage's shortcut dL/dΓ = Σ dL/dμ over the hand's Gaussians against the full
// decoder backward and against finite differences of the rendered loss.
#include <gtest/gtest.h>

#include <random>

#include "handsplat/models/agent_init.hpp"
#include "handsplat/train/agent_model.hpp"
#include "handsplat/train/scene.hpp"
#include "support/cl_fixture.hpp"
#include "support/finite_diff.hpp"
#include "support/source_dir.hpp"

namespace handsplat::test {
namespace {

ops::AgentConfig tiny_net() {
  ops::AgentConfig c;
  c.resolution = 8;
  c.channels = 4;
  c.appearance = {8};
  c.deformation = {8};
  c.opacity = 0.5f;  // below the renderer's 0.99 clamp, so the rendered loss is smooth in Γ
  return c;
}

const models::HandModel& right_hand() {
  static const models::HandModel m = models::HandModel::load(source_dir() / "data" / "models" / "procedural_right");
  return m;
}

train::AgentSpec hand_spec(int count, unsigned seed) {
  train::AgentSpec s;
  s.which = io::Agent::kRight;
  s.hand = &right_hand();
  models::AgentInitOptions o;
  o.target_count = count;
  s.init = models::init_hand_agent(right_hand().data(), o);
  s.config = tiny_net();
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0, 0.3);
  s.initial = {1, models::kNumParams, std::vector<double>(models::kNumParams)};
  for (auto& v : s.initial.values) v = n(rng);
  for (int c = 0; c < 3; ++c) s.initial.values[models::kGammaOffset + c] = c == 2 ? 0.45 : 0.0;
  return s;
}

train::AgentSpec object_spec(int count) {
  train::AgentSpec s;
  s.which = io::Agent::kObject;
  models::AttributedMesh box;
  box.vertices.resize(8, 3);
  for (int v = 0; v < 8; ++v)
    for (int c = 0; c < 3; ++c) box.vertices(v, c) = ((v >> c) & 1) ? 0.03 : -0.03;
  box.faces.resize(12, 3);
  const int f[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                        {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  for (int i = 0; i < 12; ++i)
    for (int c = 0; c < 3; ++c) box.faces(i, c) = f[i][c];
  models::AgentInitOptions o;
  o.target_count = count;
  s.init = models::init_agent(box, o);
  s.config = tiny_net();
  s.object_scale = 1.3;
  s.initial = {1, train::kObjectParams, {0.3, -0.2, 0.5, 0.05, 0.0, 0.5}};
  return s;
}

// Σ V·A(params) and its gradient by central differences of AgentModel::transforms.
void check_frame_gradient(train::AgentModel& m, double tol) {
  std::mt19937 rng(5);
  std::normal_distribution<double> n;
  const size_t K12 = static_cast<size_t>(m.net.joints()) * 12;
  std::vector<double> V(K12);
  for (auto& v : V) v = n(rng);
  models::HandJacobians jac;
  m.transforms(0, &jac);
  const auto g = m.frame_gradient(0, V, m.is_hand() ? &jac : nullptr);
  ASSERT_EQ(g.size(), static_cast<size_t>(m.track.width));
  auto loss = [&] {
    const auto A = m.transforms(0);
    double s = 0;
    for (size_t i = 0; i < K12; ++i) s += V[i] * A[i];
    return s;
  };
  for (int i = 0; i < m.track.width; ++i) {
    const double fd = central_difference(loss, m.track.values[i], 1e-6);
    EXPECT_NEAR(g[i], fd, tol * (1 + std::abs(fd))) << m.name() << " parameter " << i;
  }
}

class FrameGradients : public ClTest {};

TEST_F(FrameGradients, HandChainMatchesFiniteDifferences) {
  const auto spec = hand_spec(64, 3);
  train::AgentModel m(ctx_, queue_, spec);
  check_frame_gradient(m, 1e-6);
}

TEST_F(FrameGradients, ObjectChainMatchesFiniteDifferences) {
  const auto spec = object_spec(64);
  train::AgentModel m(ctx_, queue_, spec);
  check_frame_gradient(m, 1e-6);
}

TEST_F(FrameGradients, TranslationShortcutEqualsTheFullBackward) {
  const auto hs = hand_spec(400, 7);
  const auto os = object_spec(300);
  train::AgentModel hand(ctx_, queue_, hs), object(ctx_, queue_, os);
  std::vector<train::AgentModel*> agents = {&hand, &object};
  raster::Camera cam;
  cam.width = 96;
  cam.height = 80;
  cam.fx = cam.fy = 240;  // splats of a few pixels: FD of the render is not dominated by cut-offs
  cam.cx = 48;
  cam.cy = 40;
  train::SceneRenderer scene(ctx_, {});
  ops::RasterFrame frame;
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> u(-1, 1);
  std::vector<float> v(3 * 96 * 80);
  for (auto& x : v) x = u(rng);
  ocl::DeviceBuffer<float> v_color(ctx_, queue_, std::span<const float>(v));
  auto loss = [&] {
    scene.forward(queue_, agents, 0, cam, frame);
    const auto c = frame.color.read(queue_);
    double s = 0;
    for (size_t i = 0; i < c.size(); ++i) s += static_cast<double>(v[i]) * c[i];
    return s;
  };
  std::vector<models::HandJacobians> jacs;
  scene.forward(queue_, agents, 0, cam, frame, &jacs);
  scene.backward(queue_, frame, v_color);
  const auto gm = scene.grads().means.read(queue_);
  Eigen::Vector3d shortcut = Eigen::Vector3d::Zero();
  for (size_t g = scene.offsets()[0]; g < scene.offsets()[1]; ++g)
    for (int c = 0; c < 3; ++c) shortcut[c] += gm[g * 3 + c];
  ops::DeviceGaussianGrads part;
  scene.split_grads(queue_, 0, part);
  hand.net.backward(queue_, part, hand.grads);
  const auto full = hand.frame_gradient(0, hand.grads.transforms, &jacs[0]);
  ASSERT_GT(shortcut.norm(), 1e-3) << "the hand should be on screen";
  for (int c = 0; c < 3; ++c)
    EXPECT_NEAR(shortcut[c], full[models::kGammaOffset + c], 1e-4 * shortcut.norm()) << "axis " << c;
  // And both against the rendered loss (float renders: a loose bound).
  for (int c = 0; c < 3; ++c)
    EXPECT_NEAR(shortcut[c], central_difference(loss, hand.track.values[models::kGammaOffset + c], 2e-4),
                0.05 * shortcut.norm())
        << "axis " << c;
}

}  // namespace
}  // namespace handsplat::test
