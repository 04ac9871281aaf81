// Real spherical harmonics of degree 0..3 with the constants and sign conventions of 3D Gaussian
// Splatting, plus their gradient; used by project_gaussians (colour from SH at the view direction).
#pragma once

#include <array>

namespace handsplat::ref {

inline constexpr double kShC0 = 0.28209479177387814;
inline constexpr double kShC1 = 0.4886025119029199;
inline constexpr std::array<double, 5> kShC2 = {1.0925484305920792, -1.0925484305920792, 0.31539156525252005,
                                                -1.0925484305920792, 0.5462742152960396};
inline constexpr std::array<double, 7> kShC3 = {-0.5900435899266435, 2.890611442640554,   -0.4570457994644658,
                                                0.3731763325901154,  -0.4570457994644658, 1.445305721320277,
                                                -0.5900435899266435};

// Basis values Y_k(d) for k < (degree+1)², d = (x, y, z) a unit direction; entries beyond are 0.
std::array<double, 16> sh_basis(int degree, const std::array<double, 3>& d);
// ∂Y_k/∂(x, y, z) of the same polynomials with x, y, z treated as independent (the caller projects
// onto the sphere's tangent plane when d is a normalised vector).
std::array<std::array<double, 3>, 16> sh_basis_grad(int degree, const std::array<double, 3>& d);

}  // namespace handsplat::ref
