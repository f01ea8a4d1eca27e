#include "rivulet/sph.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace rivulet {

void compute_density(const SphSettings& s, KinematicView kin, const float* mass,
                     const NeighborList& nl, float* density, float* pressure, size_t n) {
  const Kernels w(s.h);
  const float w0 = w.poly6(0.0f);
  const float h2 = w.h2;
#pragma omp parallel for schedule(static, loop_chunk(n))
  for (size_t i = 0; i < n; ++i) {
    const float xi = kin.x[i], yi = kin.y[i], zi = kin.z[i];
    // Sum of m_j (h^2 - r^2)^3 over the pairs inside the support (branch-free:
    // listed pairs beyond h, from the list's skin, contribute zero).
    float sum = 0;
    for (const uint32_t *e = nl.begin(i), *stop = nl.end(i); e != stop; ++e) {
      const uint32_t j = *e;
      const float dx = kin.x[j] - xi, dy = kin.y[j] - yi, dz = kin.z[j] - zi;
      const float d = std::max(h2 - (dx * dx + dy * dy + dz * dz), 0.0f);
      sum += mass[j] * (d * d * d);
    }
    const float rho = mass[i] * w0 + w.poly6_c * sum;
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
  // Per particle once: volume m_j / rho_j and half pressure volume m_j p_j / (2 rho_j).
  thread_local std::vector<float> vol, pvol;
  vol.resize(n);
  pvol.resize(n);
  float* vo = vol.data();
  float* pv = pvol.data();
#pragma omp parallel for schedule(static, loop_chunk(n))
  for (size_t j = 0; j < n; ++j) {
    vo[j] = mass[j] / density[j];
    pv[j] = 0.5f * vo[j] * pressure[j];
  }
  const float h = w.h, h2 = w.h2, spiky_c = w.spiky_c, visc = s.viscosity * w.visc_c;
#pragma omp parallel for schedule(static, loop_chunk(n))
  for (size_t i = 0; i < n; ++i) {
    const float xi = kin.x[i], yi = kin.y[i], zi = kin.z[i];
    const float vxi = kin.vx[i], vyi = kin.vy[i], vzi = kin.vz[i];
    const float half_pi = 0.5f * pressure[i];
    float fx = 0, fy = 0, fz = 0;
    for (const uint32_t *e = nl.begin(i), *stop = nl.end(i); e != stop; ++e) {
      const uint32_t j = *e;
      // r_vec = x_i - x_j; grad W points along r_vec scaled by spiky_grad(r) < 0.
      const float rx = xi - kin.x[j], ry = yi - kin.y[j], rz = zi - kin.z[j];
      const float r2 = std::min(rx * rx + ry * ry + rz * rz, h2);
      const float r = std::sqrt(r2);
      const float d = h - r;  // 0 outside the support: both kernels vanish there
      const float inv_r = r > 1e-9f ? 1.0f / r : 0.0f;
      // Pressure: f_i = -sum_j m_j (p_i + p_j) / (2 rho_j) grad W_spiky(r_ij).
      const float fp = -(vo[j] * half_pi + pv[j]) * spiky_c * d * d * inv_r;
      // Viscosity: f_i = mu sum_j m_j (v_j - v_i) / rho_j lap W_visc(r_ij).
      const float fv = visc * vo[j] * d;
      fx += fp * rx + fv * (kin.vx[j] - vxi);
      fy += fp * ry + fv * (kin.vy[j] - vyi);
      fz += fp * rz + fv * (kin.vz[j] - vzi);
    }
    const float inv_rho = 1.0f / density[i];
    ax[i] = fx * inv_rho + s.gravity.x + s.wind_drag * (s.wind.x - vxi);
    ay[i] = fy * inv_rho + s.gravity.y + s.wind_drag * (s.wind.y - vyi);
    az[i] = fz * inv_rho + s.gravity.z + s.wind_drag * (s.wind.z - vzi);
  }
}

}  // namespace rivulet
