// Conversion of raster::Gaussians to double and the input checks shared by the rasterizer
// references (project_gaussians.cpp, rasterize.cpp).
#include "handsplat/ref/raster/gaussians_d.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

namespace handsplat::ref {

namespace {

[[noreturn]] void fail(const std::string& what) { throw std::runtime_error("GaussiansD: " + what); }

void check_field(const char* name, const std::vector<double>& f, size_t n, size_t per) {
  if (f.size() != n * per) {
    std::ostringstream os;
    os << "field '" << name << "' has " << f.size() << " values, expected n*" << per << " = " << n * per
       << " (n = " << n << " opacities)";
    fail(os.str());
  }
  for (size_t i = 0; i < f.size(); ++i) {
    if (!std::isfinite(f[i])) {
      std::ostringstream os;
      os << "field '" << name << "'[" << i << "] is " << f[i] << ", expected a finite value";
      fail(os.str());
    }
  }
}

std::vector<double> widen(const std::vector<float>& v) { return {v.begin(), v.end()}; }

}  // namespace

void GaussiansD::resize(size_t n) {
  means.resize(n * 3);
  quats.resize(n * 4);
  scales.resize(n * 3);
  opacities.resize(n);
  colors.resize(n * static_cast<size_t>(color_mode.floats_per_gaussian()));
}

GaussiansD to_double(const raster::Gaussians& g) {
  GaussiansD d;
  d.color_mode = g.color_mode;
  d.means = widen(g.means);
  d.quats = widen(g.quats);
  d.scales = widen(g.scales);
  d.opacities = widen(g.opacities);
  d.colors = widen(g.colors);
  return d;
}

void validate(const GaussiansD& g) {
  const raster::ColorMode& m = g.color_mode;
  if (m.kind == raster::ColorKind::kSh) {
    if (m.sh_degree < 0 || m.sh_degree > 3)
      fail("field 'color_mode.sh_degree' is " + std::to_string(m.sh_degree) + ", expected 0..3");
    if (m.channels != 3) fail("field 'color_mode.channels' is " + std::to_string(m.channels) + ", expected 3 for SH");
  } else if (m.channels < 1) {
    fail("field 'color_mode.channels' is " + std::to_string(m.channels) + ", expected >= 1");
  }
  const size_t n = g.size();
  check_field("opacities", g.opacities, n, 1);
  check_field("means", g.means, n, 3);
  check_field("quats", g.quats, n, 4);
  check_field("scales", g.scales, n, 3);
  check_field("colors", g.colors, n, static_cast<size_t>(m.floats_per_gaussian()));
  for (size_t i = 0; i < n; ++i) {
    const double* q = &g.quats[4 * i];
    if (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3] == 0.0)
      fail("field 'quats' of Gaussian " + std::to_string(i) + " is (0, 0, 0, 0), expected a non-zero quaternion");
  }
}

void validate(const raster::Camera& c) {
  auto bad = [](const std::string& field, double v, const char* expected) {
    std::ostringstream os;
    os << "Camera: field '" << field << "' is " << v << ", expected " << expected;
    throw std::runtime_error(os.str());
  };
  if (c.width < 1) bad("width", c.width, ">= 1");
  if (c.height < 1) bad("height", c.height, ">= 1");
  if (!(std::isfinite(c.fx) && c.fx > 0)) bad("fx", c.fx, "a finite value > 0");
  if (!(std::isfinite(c.fy) && c.fy > 0)) bad("fy", c.fy, "a finite value > 0");
  if (!std::isfinite(c.cx)) bad("cx", c.cx, "a finite value");
  if (!std::isfinite(c.cy)) bad("cy", c.cy, "a finite value");
  if (!(std::isfinite(c.near) && c.near > 0)) bad("near", c.near, "a finite value > 0");
  for (int r = 0; r < 4; ++r)
    for (int k = 0; k < 4; ++k)
      if (!std::isfinite(c.world_to_camera(r, k)))
        bad("world_to_camera(" + std::to_string(r) + "," + std::to_string(k) + ")", c.world_to_camera(r, k),
            "a finite value");
}

}  // namespace handsplat::ref
