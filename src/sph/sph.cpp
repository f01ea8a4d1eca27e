#include "rivulet/sph.h"

#include <algorithm>
#include <cmath>

namespace rivulet {

void compute_density(const SphSettings& s, KinematicView kin, const float* mass,
                     const NeighborList& nl, float* density, float* pressure, size_t n) {
  const Kernels w(s.h);
  const float w0 = w.poly6(0.0f);
#pragma omp parallel for schedule(static)
  for (size_t i = 0; i < n; ++i) {
    const float xi = kin.x[i], yi = kin.y[i], zi = kin.z[i];
    float rho = mass[i] * w0;
    for (uint32_t e = nl.start[i]; e < nl.start[i + 1]; ++e) {
      const uint32_t j = nl.index[e];
      const float dx = kin.x[j] - xi, dy = kin.y[j] - yi, dz = kin.z[j] - zi;
      rho += mass[j] * w.poly6(dx * dx + dy * dy + dz * dz);
    }
    density[i] = rho;
    float p = s.stiffness * (rho - s.rest_density);
    if (s.clamp_negative_pressure) p = std::max(p, 0.0f);
    pressure[i] = p;
  }
}

void compute_accelerations(const SphSettings& s, KinematicView kin, const float* mass,
                           const float* density, const float* pressure, const NeighborList& nl,
                           float* ax, float* ay, float* az, size_t n) {
  const Kernels w(s.h);
#pragma omp parallel for schedule(static)
  for (size_t i = 0; i < n; ++i) {
    const float xi = kin.x[i], yi = kin.y[i], zi = kin.z[i];
    const float vxi = kin.vx[i], vyi = kin.vy[i], vzi = kin.vz[i];
    const float pi = pressure[i];
    float fx = 0, fy = 0, fz = 0;
    for (uint32_t e = nl.start[i]; e < nl.start[i + 1]; ++e) {
      const uint32_t j = nl.index[e];
      // r_vec = x_i - x_j; grad W points along r_vec scaled by spiky_grad(r) < 0.
      const float rx = xi - kin.x[j], ry = yi - kin.y[j], rz = zi - kin.z[j];
      const float r2 = rx * rx + ry * ry + rz * rz;
      if (r2 >= w.h2) continue;
      const float r = std::sqrt(r2);
      const float mj_rhoj = mass[j] / density[j];
      // Pressure: f_i = -sum_j m_j (p_i + p_j) / (2 rho_j) grad W_spiky(r_ij).
      if (r > 1e-9f) {
        const float fp = -mj_rhoj * 0.5f * (pi + pressure[j]) * w.spiky_grad(r) / r;
        fx += fp * rx;
        fy += fp * ry;
        fz += fp * rz;
      }
      // Viscosity: f_i = mu sum_j m_j (v_j - v_i) / rho_j lap W_visc(r_ij).
      const float fv = s.viscosity * mj_rhoj * w.visc_lap(r);
      fx += fv * (kin.vx[j] - vxi);
      fy += fv * (kin.vy[j] - vyi);
      fz += fv * (kin.vz[j] - vzi);
    }
    const float inv_rho = 1.0f / density[i];
    ax[i] = fx * inv_rho + s.gravity.x + s.wind_drag * (s.wind.x - vxi);
    ay[i] = fy * inv_rho + s.gravity.y + s.wind_drag * (s.wind.y - vyi);
    az[i] = fz * inv_rho + s.gravity.z + s.wind_drag * (s.wind.z - vzi);
  }
}

}  // namespace rivulet
