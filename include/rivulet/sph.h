// rivulet SPH: the kernels of Müller et al. 2003 and the density and force sums.
#pragma once

#include <numbers>

#include "rivulet/model.h"
#include "rivulet/neighborhood.h"

namespace rivulet {

/// Smoothing kernels with support radius h (m); W in 1/m^3.
struct Kernels {
  float h, h2;
  float poly6_c, spiky_c, visc_c;
  explicit Kernels(float support) : h(support), h2(support * support) {
    const float pi = std::numbers::pi_v<float>;
    const float h3 = h2 * h, h6 = h3 * h3, h9 = h6 * h3;
    poly6_c = 315.0f / (64.0f * pi * h9);
    spiky_c = -45.0f / (pi * h6);
    visc_c = 45.0f / (pi * h6);
  }
  /// poly6 W(r) for squared distance r2 (1/m^3).
  float poly6(float r2) const {
    if (r2 >= h2) return 0.0f;
    const float d = h2 - r2;
    return poly6_c * d * d * d;
  }
  /// Magnitude factor of the spiky gradient: grad W(r_vec) = spiky_grad(r) * r_vec / r,
  /// negative (points from the neighbour to the particle when scaled by -1) (1/m^4).
  float spiky_grad(float r) const {
    if (r >= h) return 0.0f;
    const float d = h - r;
    return spiky_c * d * d;
  }
  /// Laplacian of the viscosity kernel (1/m^5).
  float visc_lap(float r) const { return r >= h ? 0.0f : visc_c * (h - r); }
};


/// rho_i = sum_j m_j W_poly6(|x_i - x_j|), self included (kg/m^3); p = k (rho - rho0),
/// over the neighbourhood's points (in its form's order: bins need the particles in
/// their bin order).
void compute_density(const SphSettings& s, KinematicView kin, const float* mass, const Neighborhood& hood,
                     PassScratch& scratch, float* density, float* pressure);

/// Acceleration (m/s^2): pressure (spiky gradient), viscosity (viscosity Laplacian),
/// gravity and wind drag, each divided by the particle's density as in Müller et al.
void compute_accelerations(const SphSettings& s, KinematicView kin, const float* mass, const float* density,
                           const float* pressure, const Neighborhood& hood, PassScratch& scratch, float* ax,
                           float* ay, float* az);

}  // namespace rivulet
