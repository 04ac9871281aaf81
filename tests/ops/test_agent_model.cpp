// The device Agent (include/handsplat/ops/agent/agent.hpp) end to end on a tiny hand agent (20 Gaussians,
// C = 2, R = 4, hidden widths 3): its outputs against the composed double references, and its gradients
// (planes, every weight and bias, μ, and through the folded dL/dA_k the per-joint rotation and translation)
// against the references' own vjps chained the same way, which are in turn checked against central finite
// differences of the composed references. Plus an object agent (K = 1) placement.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <random>
#include <string>

#include "handsplat/models/pose_transforms.hpp"
#include "handsplat/ops/agent/agent.hpp"
#include "handsplat/ref/agent/agent_ref.hpp"
#include "support/cl_fixture.hpp"
#include "support/finite_diff.hpp"
#include "support/random_data.hpp"

namespace handsplat::test {
namespace {

using Vec = std::vector<double>;

double dotd(const Vec& a, const Vec& b) { return dot(a, b); }

struct Tiny {
  int n = 20, K = 16, R = 4, C = 2;
  models::AgentInit init;
  ops::AgentConfig cfg;
  std::vector<Eigen::Vector3d> phi, gamma;
  Vec vm, vq, vc, vs;  // loss weights
};

Tiny make_tiny(unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1, 1), pos(0, 1);
  Tiny t;
  t.cfg.resolution = t.R;
  t.cfg.channels = t.C;
  t.cfg.appearance = {3};
  t.cfg.deformation = {3};
  t.cfg.lbs_temperature = 0.7f;
  auto& g = t.init;
  g.count = t.n;
  g.joints = t.K;
  for (int i = 0; i < t.n; ++i) {
    for (int c = 0; c < 3; ++c) g.means.push_back(0.1f * u(rng));
    for (int c = 0; c < 4; ++c) g.quats.push_back(u(rng));
    for (int c = 0; c < 3; ++c) g.scales.push_back(0.01f);
    float s = 0;
    std::vector<float> w(t.K);
    for (auto& x : w) s += x = pos(rng) + 0.05f;
    for (auto& x : w) g.weights.push_back(x / s);
  }
  g.lo = {-0.1f, -0.1f, -0.1f};
  g.hi = {0.1f, 0.1f, 0.1f};
  for (int k = 0; k < t.K; ++k) {
    t.phi.push_back(Eigen::Vector3d::Random() * 1.5);
    t.gamma.push_back(Eigen::Vector3d::Random() * 0.2);
  }
  std::uniform_real_distribution<double> ud(-1, 1);
  for (int i = 0; i < t.n * 3; ++i) t.vm.push_back(ud(rng));
  for (int i = 0; i < t.n * 4; ++i) t.vq.push_back(ud(rng));
  for (int i = 0; i < t.n * 3; ++i) t.vc.push_back(ud(rng));
  for (int i = 0; i < t.n * 3; ++i) t.vs.push_back(100 * ud(rng));  // scales are ~0.01
  return t;
}

Vec transforms_of(const std::vector<Eigen::Vector3d>& phi, const std::vector<Eigen::Vector3d>& gamma) {
  Vec A;
  for (size_t k = 0; k < phi.size(); ++k) {
    const auto a = models::rigid_transform(phi[k], gamma[k], 1.0);
    A.insert(A.end(), a.begin(), a.end());
  }
  return A;
}

// Everything the reference loss depends on, in double.
struct Params {
  Vec planes, mu;
  std::vector<Vec> W, b;  // appearance layers then deformation layers
  std::vector<Eigen::Vector3d> phi, gamma;
};

Vec mlp(const Vec& x, int n, const std::vector<int>& dims, const Params& p, size_t first) {
  Vec h = x;
  for (size_t l = 0; l + 1 < dims.size(); ++l)
    h = ref::dense_forward(h, n, dims[l], dims[l + 1], p.W[first + l], p.b[first + l], l + 2 < dims.size());
  return h;
}

struct RefOut {
  Vec means, quats, colors, scales;
};

ref::TriplaneShape agent_box(const Tiny& t) {
  ref::TriplaneShape s;
  s.resolution = t.R;
  s.channels = t.C;
  for (int a = 0; a < 3; ++a) {  // the Agent's box: init box grown by box_margin (in float, as it does)
    const float ext = std::max(t.init.hi[a] - t.init.lo[a], 1e-3f);
    s.lo[a] = t.init.lo[a] - t.cfg.box_margin * ext;
    s.hi[a] = t.init.hi[a] + t.cfg.box_margin * ext;
  }
  return s;
}

Vec lbs_prior(const Tiny& t) {
  Vec prior(t.n * t.K);
  for (size_t i = 0; i < prior.size(); ++i)
    prior[i] = static_cast<double>(t.cfg.lbs_temperature * std::log(std::max(t.init.weights[i], 0.f) + 1e-6f));
  return prior;
}

RefOut reference(const Tiny& t, const Params& p) {
  const ref::TriplaneShape s = agent_box(t);
  const int F = 3 * t.C;
  const auto feats = ref::triplane_sample(s, p.planes, p.mu);
  const auto craw = mlp(feats, t.n, {F, 3, 3}, p, 0);
  const auto draw = mlp(feats, t.n, {F, 3, t.K}, p, 2);
  const Vec prior = lbs_prior(t);
  const auto w = ref::softmax_forward(t.n, t.K, draw, prior, t.cfg.lbs_temperature);
  const Vec A = transforms_of(p.phi, p.gamma);
  Vec x = p.mu, q(t.init.quats.begin(), t.init.quats.end()), sc(t.init.scales.begin(), t.init.scales.end());
  if (t.cfg.learn_geometry) {  // raw = (δq, δs, δx): q0 + δq, s0 exp(δs), μ + δx
    const auto graw = mlp(feats, t.n, {F, 3, 10}, p, 4);
    for (int g = 0; g < t.n; ++g) {
      for (int c = 0; c < 4; ++c) q[g * 4 + c] += graw[g * 10 + c];
      for (int c = 0; c < 3; ++c) {
        sc[g * 3 + c] *= std::exp(graw[g * 10 + 4 + c]);
        x[g * 3 + c] += graw[g * 10 + 7 + c];
      }
    }
  }
  const auto o = ref::pose_forward(t.K, A, models::joint_quats(t.K, A), 1.0, x, q, sc, w);
  return {o.means, o.quats, ref::sigmoid_forward(craw), o.scales};
}

// dL/d(every field of Params) for L = vm·means + vq·quats + vc·colors + vs·scales, by the references'
// vjps run back through reference(): what the device Agent's backward pass computes, in double.
Params reference_grads(const Tiny& t, const Params& p) {
  const ref::TriplaneShape s = agent_box(t);
  const int F = 3 * t.C, n = t.n;
  Params g;
  g.W.resize(p.W.size());
  g.b.resize(p.b.size());
  const auto feats = ref::triplane_sample(s, p.planes, p.mu);
  Vec v_feats(feats.size(), 0.0);
  // One MLP: forward keeping each layer's input, then dense_vjp from the last layer down.
  auto mlp_vjp = [&](const std::vector<int>& dims, size_t first, const auto& out_grad) {
    std::vector<Vec> in{feats};
    for (size_t l = 0; l + 1 < dims.size(); ++l)
      in.push_back(
          ref::dense_forward(in[l], n, dims[l], dims[l + 1], p.W[first + l], p.b[first + l], l + 2 < dims.size()));
    Vec v_y = out_grad(in.back());
    for (size_t l = dims.size() - 1; l-- > 0;) {
      Vec v_x;
      ref::dense_vjp(in[l], n, dims[l], dims[l + 1], p.W[first + l], p.b[first + l], l + 2 < dims.size(), v_y, v_x,
                     g.W[first + l], g.b[first + l]);
      v_y = std::move(v_x);
    }
    for (size_t i = 0; i < v_feats.size(); ++i) v_feats[i] += v_y[i];
  };
  mlp_vjp({F, 3, 3}, 0, [&](const Vec& craw) {
    Vec v;
    ref::sigmoid_vjp(craw, t.vc, v);
    return v;
  });
  const Vec A = transforms_of(p.phi, p.gamma), Q = models::joint_quats(t.K, A);
  Vec x = p.mu, q(t.init.quats.begin(), t.init.quats.end()), sc(t.init.scales.begin(), t.init.scales.end());
  if (t.cfg.learn_geometry) {
    const Vec graw = mlp(feats, n, {F, 3, 10}, p, 4);
    for (int i = 0; i < n; ++i) {
      for (int c = 0; c < 4; ++c) q[i * 4 + c] += graw[i * 10 + c];
      for (int c = 0; c < 3; ++c) {
        sc[i * 3 + c] *= std::exp(graw[i * 10 + 4 + c]);
        x[i * 3 + c] += graw[i * 10 + 7 + c];
      }
    }
  }
  const Vec prior = lbs_prior(t);
  const Vec draw = mlp(feats, n, {F, 3, t.K}, p, 2);
  const Vec w = ref::softmax_forward(n, t.K, draw, prior, t.cfg.lbs_temperature);
  const ref::PoseGrads pg = ref::pose_vjp(t.K, A, Q, 1.0, x, q, sc, w, t.vm, t.vq, t.vs);
  mlp_vjp({F, 3, t.K}, 2, [&](const Vec&) {
    Vec v;
    ref::softmax_vjp(n, t.K, draw, prior, t.cfg.lbs_temperature, pg.w, v);
    return v;
  });
  if (t.cfg.learn_geometry)  // raw = (δq, δs, δx): q0 + δq, s0 exp(δs), μ + δx
    mlp_vjp({F, 3, 10}, 4, [&](const Vec&) {
      Vec v(static_cast<size_t>(n) * 10);
      for (int i = 0; i < n; ++i) {
        for (int c = 0; c < 4; ++c) v[i * 10 + c] = pg.q[i * 4 + c];
        for (int c = 0; c < 3; ++c) {
          v[i * 10 + 4 + c] = pg.scales[i * 3 + c] * sc[i * 3 + c];
          v[i * 10 + 7 + c] = pg.x[i * 3 + c];
        }
      }
      return v;
    });
  g.mu = pg.x;  // x = μ (+ δx): the posed centre's gradient, plus the triplane's below
  ref::triplane_sample_vjp(s, p.planes, p.mu, v_feats, g.planes, g.mu);
  Vec vA = pg.A;
  models::fold_quat_grads(t.K, A, Q, pg.Q, vA);
  for (int k = 0; k < t.K; ++k) {
    std::array<double, 12> vAk{};
    std::copy(vA.begin() + 12 * k, vA.begin() + 12 * (k + 1), vAk.begin());
    Eigen::Vector3d vphi, vgamma;
    models::rigid_transform_vjp(p.phi[k], 1.0, vAk, vphi, vgamma);
    g.phi.push_back(vphi);
    g.gamma.push_back(vgamma);
  }
  return g;
}

// Float kernels against the double references' vjps, |got − want| <= atol + rtol·|want|: each entry
// passes through the triplane, two dense layers, a head and the posing in float and sums the terms of
// up to 20 Gaussians; the largest error measured is 1.4e-6·(1 + |want|) (entries up to ~15), so 1e-5
// leaves a factor of seven.
constexpr double kKernelVsRefAtol = 1e-5;
constexpr double kKernelVsRefRtol = 1e-5;
// The references' vjps against central differences of the composed double reference, step 1e-6:
// truncation ~h²·L''' and rounding ~1e-16·|L|/h for L of order 10² stay near 1e-9 (2.4e-9 measured).
constexpr double kRefVsFdAtol = 1e-7;
constexpr double kRefVsFdRtol = 1e-7;

class AgentModel : public ClTest {};

void run_tiny(ocl::Context& ctx_, ocl::Queue& queue_, bool geometry) {
  Tiny t = make_tiny(3);
  t.cfg.learn_geometry = geometry;
  t.cfg.geometry = {3};
  ops::Agent agent(ctx_, queue_, t.init, t.cfg);
  ASSERT_EQ(agent.appearance.size(), 2u);
  ASSERT_EQ(agent.deformation.size(), 2u);
  // Random values everywhere (the constructor zeroes the last layers).
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(-0.8f, 0.8f);
  Params p;
  auto randomise = [&](ocl::DeviceBuffer<float>& b) {
    std::vector<float> v(b.size());
    for (auto& x : v) x = u(rng);
    b.write(queue_, v);
    return Vec(v.begin(), v.end());
  };
  p.planes = randomise(agent.planes);
  for (auto* layers : {&agent.appearance, &agent.deformation, &agent.geometry})
    for (auto& L : *layers) {
      p.W.push_back(randomise(L.W));
      p.b.push_back(randomise(L.b));
    }
  const auto mu = agent.means.read(queue_);
  p.mu.assign(mu.begin(), mu.end());
  p.phi = t.phi;
  p.gamma = t.gamma;

  ops::DeviceGaussians out;
  agent.forward(queue_, transforms_of(t.phi, t.gamma), out);
  const auto want = reference(t, p);
  const auto got_m = out.means.read(queue_), got_q = out.quats.read(queue_), got_c = out.colors.read(queue_);
  for (size_t i = 0; i < want.means.size(); ++i) EXPECT_NEAR(got_m[i], want.means[i], 1e-5) << "means " << i;
  for (size_t i = 0; i < want.quats.size(); ++i) EXPECT_NEAR(got_q[i], want.quats[i], 1e-5) << "quats " << i;
  for (size_t i = 0; i < want.colors.size(); ++i) EXPECT_NEAR(got_c[i], want.colors[i], 1e-5) << "colors " << i;
  EXPECT_EQ(out.opacities.read(queue_), std::vector<float>(t.n, 1.f));

  ops::DeviceGaussianGrads v;
  const std::vector<float> vm(t.vm.begin(), t.vm.end()), vq(t.vq.begin(), t.vq.end()), vc(t.vc.begin(), t.vc.end());
  v.means = ocl::DeviceBuffer<float>(ctx_, queue_, std::span<const float>(vm));
  v.quats = ocl::DeviceBuffer<float>(ctx_, queue_, std::span<const float>(vq));
  v.colors = ocl::DeviceBuffer<float>(ctx_, queue_, std::span<const float>(vc));
  const std::vector<float> vs(t.vs.begin(), t.vs.end());
  v.scales = ocl::DeviceBuffer<float>(ctx_, queue_, std::span<const float>(vs));
  ops::AgentGrads g;
  agent.backward(queue_, v, g);

  auto loss = [&](const Params& pp) {
    const auto o = reference(t, pp);
    return dotd(t.vm, o.means) + dotd(t.vq, o.quats) + dotd(t.vc, o.colors) + dotd(t.vs, o.scales);
  };
  const Params want_grad = reference_grads(t, p);
  auto fd_of = [&](double& x) { return central_difference([&] { return loss(p); }, x, 1e-6); };
  // The kernels' gradient against the references' vjps, and those against central differences.
  auto compare = [&](double got, double ref_grad, double& x, const std::string& what) {
    EXPECT_TRUE(std::isfinite(got)) << what;
    EXPECT_NEAR(got, ref_grad, kKernelVsRefAtol + kKernelVsRefRtol * std::abs(ref_grad))
        << what << " kernel vs reference";
    const double fd = fd_of(x);
    EXPECT_NEAR(ref_grad, fd, kRefVsFdAtol + kRefVsFdRtol * std::abs(fd)) << what << " reference vs differences";
  };
  auto check = [&](Vec& field, const Vec& ref_grad, const std::vector<float>& grad, const std::string& what) {
    ASSERT_EQ(field.size(), grad.size()) << what;
    ASSERT_EQ(ref_grad.size(), grad.size()) << what;
    for (size_t i = 0; i < field.size(); ++i)
      compare(grad[i], ref_grad[i], field[i], what + "[" + std::to_string(i) + "]");
  };
  check(p.planes, want_grad.planes, g.planes.read(queue_), "planes");
  check(p.mu, want_grad.mu, g.means.read(queue_), "means");
  for (size_t l = 0; l < 2; ++l) {
    check(p.W[l], want_grad.W[l], g.appearance[l].W.read(queue_), "appearance W" + std::to_string(l));
    check(p.b[l], want_grad.b[l], g.appearance[l].b.read(queue_), "appearance b" + std::to_string(l));
    check(p.W[2 + l], want_grad.W[2 + l], g.deformation[l].W.read(queue_), "deformation W" + std::to_string(l));
    check(p.b[2 + l], want_grad.b[2 + l], g.deformation[l].b.read(queue_), "deformation b" + std::to_string(l));
    if (geometry) {
      check(p.W[4 + l], want_grad.W[4 + l], g.geometry[l].W.read(queue_), "geometry W" + std::to_string(l));
      check(p.b[4 + l], want_grad.b[4 + l], g.geometry[l].b.read(queue_), "geometry b" + std::to_string(l));
    }
  }
  // Joint transforms: chain the folded dL/dA_k through each rigid A_k(φ_k, γ_k).
  for (int k = 0; k < t.K; ++k) {
    std::array<double, 12> vA{};
    std::copy(g.transforms.begin() + 12 * k, g.transforms.begin() + 12 * (k + 1), vA.begin());
    Eigen::Vector3d vphi, vgamma;
    models::rigid_transform_vjp(p.phi[k], 1.0, vA, vphi, vgamma);
    for (int c = 0; c < 3; ++c) {
      const std::string joint = " joint " + std::to_string(k) + "[" + std::to_string(c) + "]";
      compare(vphi[c], want_grad.phi[k][c], p.phi[k][c], "phi" + joint);
      compare(vgamma[c], want_grad.gamma[k][c], p.gamma[k][c], "gamma" + joint);
    }
  }
}

TEST_F(AgentModel, TinyHandMatchesReferenceAndFiniteDifferences) { run_tiny(ctx_, queue_, false); }
TEST_F(AgentModel, TinyHandWithGeometryHeadMatchesFiniteDifferences) { run_tiny(ctx_, queue_, true); }

TEST_F(AgentModel, ObjectAgentIsRigidlyPlacedAndStartsGrey) {
  Tiny t = make_tiny(4);
  t.init.joints = 0;
  t.init.weights.clear();
  ops::Agent agent(ctx_, queue_, t.init, t.cfg);
  EXPECT_EQ(agent.joints(), 1);
  const Eigen::Vector3d phi(0.3, -0.2, 1.1), gamma(0.1, 0.2, 0.6);
  const auto a = models::rigid_transform(phi, gamma, 1.5);
  ops::DeviceGaussians out;
  agent.forward(queue_, Vec(a.begin(), a.end()), out);
  const auto m = out.means.read(queue_), c = out.colors.read(queue_), s = out.scales.read(queue_);
  const Eigen::Matrix3d R = models::rodrigues_d(phi);
  for (int i = 0; i < t.n; ++i) {
    const Eigen::Vector3d x(t.init.means[i * 3], t.init.means[i * 3 + 1], t.init.means[i * 3 + 2]);
    const Eigen::Vector3d want = 1.5 * R * x + gamma;
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(m[i * 3 + k], want[k], 1e-6);
    for (int k = 0; k < 3; ++k) EXPECT_FLOAT_EQ(c[i * 3 + k], 0.5f);  // zero last layer: sigmoid(0)
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(s[i * 3 + k], 1.5f * t.init.scales[i * 3 + k], 1e-7);
  }
  EXPECT_THROW(agent.forward(queue_, Vec(24, 0.0), out), std::invalid_argument);
}

}  // namespace
}  // namespace handsplat::test
