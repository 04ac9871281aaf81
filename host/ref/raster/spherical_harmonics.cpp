// Real SH basis of degree 0..3 (3DGS constants and signs) and its polynomial gradient, for the
// colour step of project_gaussians.cpp; the kernels' SH evaluation must match it term by term.
#include "handsplat/ref/raster/spherical_harmonics.hpp"

namespace handsplat::ref {

std::array<double, 16> sh_basis(int degree, const std::array<double, 3>& d) {
  std::array<double, 16> y{};
  const double x = d[0], yy_ = d[1], z = d[2];
  y[0] = kShC0;
  if (degree < 1) return y;
  y[1] = -kShC1 * yy_;
  y[2] = kShC1 * z;
  y[3] = -kShC1 * x;
  if (degree < 2) return y;
  const double xx = x * x, yy = yy_ * yy_, zz = z * z;
  const double xy = x * yy_, yz = yy_ * z, xz = x * z;
  y[4] = kShC2[0] * xy;
  y[5] = kShC2[1] * yz;
  y[6] = kShC2[2] * (2 * zz - xx - yy);
  y[7] = kShC2[3] * xz;
  y[8] = kShC2[4] * (xx - yy);
  if (degree < 3) return y;
  y[9] = kShC3[0] * yy_ * (3 * xx - yy);
  y[10] = kShC3[1] * xy * z;
  y[11] = kShC3[2] * yy_ * (4 * zz - xx - yy);
  y[12] = kShC3[3] * z * (2 * zz - 3 * xx - 3 * yy);
  y[13] = kShC3[4] * x * (4 * zz - xx - yy);
  y[14] = kShC3[5] * z * (xx - yy);
  y[15] = kShC3[6] * x * (xx - 3 * yy);
  return y;
}

// Term by term derivatives of the polynomials above.
std::array<std::array<double, 3>, 16> sh_basis_grad(int degree, const std::array<double, 3>& d) {
  std::array<std::array<double, 3>, 16> g{};
  const double x = d[0], y = d[1], z = d[2];
  if (degree < 1) return g;
  g[1] = {0, -kShC1, 0};
  g[2] = {0, 0, kShC1};
  g[3] = {-kShC1, 0, 0};
  if (degree < 2) return g;
  const double xx = x * x, yy = y * y, zz = z * z;
  g[4] = {kShC2[0] * y, kShC2[0] * x, 0};
  g[5] = {0, kShC2[1] * z, kShC2[1] * y};
  g[6] = {-2 * kShC2[2] * x, -2 * kShC2[2] * y, 4 * kShC2[2] * z};
  g[7] = {kShC2[3] * z, 0, kShC2[3] * x};
  g[8] = {2 * kShC2[4] * x, -2 * kShC2[4] * y, 0};
  if (degree < 3) return g;
  g[9] = {6 * kShC3[0] * x * y, kShC3[0] * (3 * xx - 3 * yy), 0};
  g[10] = {kShC3[1] * y * z, kShC3[1] * x * z, kShC3[1] * x * y};
  g[11] = {-2 * kShC3[2] * x * y, kShC3[2] * (4 * zz - xx - 3 * yy), 8 * kShC3[2] * y * z};
  g[12] = {-6 * kShC3[3] * x * z, -6 * kShC3[3] * y * z, kShC3[3] * (6 * zz - 3 * xx - 3 * yy)};
  g[13] = {kShC3[4] * (4 * zz - 3 * xx - yy), -2 * kShC3[4] * x * y, 8 * kShC3[4] * x * z};
  g[14] = {2 * kShC3[5] * x * z, -2 * kShC3[5] * y * z, kShC3[5] * (xx - yy)};
  g[15] = {kShC3[6] * (3 * xx - 3 * yy), -6 * kShC3[6] * x * y, 0};
  return g;
}

}  // namespace handsplat::ref
