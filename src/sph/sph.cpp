#include "rivulet/sph.h"

#include "neighbors/walk.h"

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
  float* vo = detail::pass_scratch(2 * n);
  float* pv = vo + n;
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

using detail::Float8;
using detail::kLanes;
using detail::lanes_of;
using detail::splat;

void compute_density(const SphSettings& s, KinematicView kin, const float* mass, const NeighborBins& nb,
                     float* density, float* pressure) {
  const Kernels w(s.h);
  const float h2 = w.h2;
  auto finish = [&](size_t i, float sum) {
    const float rho = w.poly6_c * sum;
    density[i] = rho;
    float p = s.stiffness * (rho - s.rest_density);
    if (s.clamp_negative_pressure) p = std::max(p, 0.0f);
    pressure[i] = p;
  };
  // Sum of m_j (h^2 - r^2)^3 over the candidates, the point itself among them (r = 0:
  // its own m_i h^6); candidates beyond h contribute zero.
  auto term = [&](float dx, float dy, float dz, float m) {
    const float d = std::max(h2 - (dx * dx + dy * dy + dz * dz), 0.0f);
    return m * (d * d * d);
  };
  detail::walk_bins(
      nb,
      [&](size_t c, uint32_t g, uint32_t count) {
        const Float8 xi = lanes_of(kin.x, g, count), yi = lanes_of(kin.y, g, count), zi = lanes_of(kin.z, g, count);
        Float8 acc = splat(0.0f);
        detail::for_candidates(nb, c, [&](uint32_t j) {
          const Float8 dx = kin.x[j] - xi, dy = kin.y[j] - yi, dz = kin.z[j] - zi;
          const Float8 r2 = dx * dx + dy * dy + dz * dz;
          const Float8 d = h2 - r2 > 0.0f ? h2 - r2 : splat(0.0f);
          acc += mass[j] * (d * d * d);
        });
        float sum[kLanes];
        for (uint32_t l = 0; l < kLanes; ++l) sum[l] = acc[l];
        detail::for_partners(nb, c, g, count, [&](uint32_t l, uint32_t j) {
          const size_t i = g + l;
          sum[l] += term(kin.x[j] - kin.x[i], kin.y[j] - kin.y[i], kin.z[j] - kin.z[i], mass[j]);
        });
        for (uint32_t l = 0; l < count; ++l) finish(g + l, sum[l]);
      },
      [&](size_t i, const uint32_t* row, const uint32_t* stop) {
        float sum = mass[i] * (h2 * h2 * h2);
        for (; row != stop; ++row) {
          const uint32_t j = *row;
          sum += term(kin.x[j] - kin.x[i], kin.y[j] - kin.y[i], kin.z[j] - kin.z[i], mass[j]);
        }
        finish(i, sum);
      });
}

void compute_accelerations(const SphSettings& s, KinematicView kin, const float* mass, const float* density,
                           const float* pressure, const NeighborBins& nb, float* ax, float* ay, float* az) {
  const Kernels w(s.h);
  const size_t n = nb.n;
  float* vo = detail::pass_scratch(2 * n);
  float* pv = vo + n;
#pragma omp parallel for schedule(static, loop_chunk(n))
  for (size_t j = 0; j < n; ++j) {
    vo[j] = mass[j] / density[j];
    pv[j] = 0.5f * vo[j] * pressure[j];
  }
  const float h = w.h, h2 = w.h2, spiky_c = w.spiky_c, visc = s.viscosity * w.visc_c;
  auto finish = [&](size_t i, float fx, float fy, float fz) {
    const float inv_rho = 1.0f / density[i];
    ax[i] = fx * inv_rho + s.gravity.x + s.wind_drag * (s.wind.x - kin.vx[i]);
    ay[i] = fy * inv_rho + s.gravity.y + s.wind_drag * (s.wind.y - kin.vy[i]);
    az[i] = fz * inv_rho + s.gravity.z + s.wind_drag * (s.wind.z - kin.vz[i]);
  };
  // The pair term of the rows' pass, for one pair (i, j): r_vec = x_i - x_j.
  auto pair = [&](size_t i, uint32_t j, float& fx, float& fy, float& fz) {
    const float rx = kin.x[i] - kin.x[j], ry = kin.y[i] - kin.y[j], rz = kin.z[i] - kin.z[j];
    const float r = std::sqrt(std::min(rx * rx + ry * ry + rz * rz, h2));
    const float d = h - r;
    const float inv_r = r > 1e-9f ? 1.0f / r : 0.0f;
    const float fp = -(vo[j] * (0.5f * pressure[i]) + pv[j]) * spiky_c * d * d * inv_r;
    const float fv = visc * vo[j] * d;
    fx += fp * rx + fv * (kin.vx[j] - kin.vx[i]);
    fy += fp * ry + fv * (kin.vy[j] - kin.vy[i]);
    fz += fp * rz + fv * (kin.vz[j] - kin.vz[i]);
  };
  detail::walk_bins(
      nb,
      [&](size_t c, uint32_t g, uint32_t count) {
        const Float8 xi = lanes_of(kin.x, g, count), yi = lanes_of(kin.y, g, count), zi = lanes_of(kin.z, g, count);
        const Float8 vxi = lanes_of(kin.vx, g, count), vyi = lanes_of(kin.vy, g, count),
                     vzi = lanes_of(kin.vz, g, count);
        const Float8 half_pi = 0.5f * lanes_of(pressure, g, count);
        Float8 fx = splat(0.0f), fy = fx, fz = fx;
        // The point itself is a candidate: r = 0 and v_j = v_i, so its terms are zero.
        detail::for_candidates(nb, c, [&](uint32_t j) {
          const Float8 rx = xi - kin.x[j], ry = yi - kin.y[j], rz = zi - kin.z[j];
          const Float8 q = rx * rx + ry * ry + rz * rz;
          const Float8 r = detail::sqrt8(q < h2 ? q : splat(h2));
          const Float8 d = h - r;
          const Float8 inv_r = r > 1e-9f ? 1.0f / r : splat(0.0f);
          const Float8 fp = -(vo[j] * half_pi + pv[j]) * spiky_c * d * d * inv_r;
          const Float8 fv = (visc * vo[j]) * d;
          fx += fp * rx + fv * (kin.vx[j] - vxi);
          fy += fp * ry + fv * (kin.vy[j] - vyi);
          fz += fp * rz + fv * (kin.vz[j] - vzi);
        });
        float sx[kLanes], sy[kLanes], sz[kLanes];
        for (uint32_t l = 0; l < kLanes; ++l) {
          sx[l] = fx[l];
          sy[l] = fy[l];
          sz[l] = fz[l];
        }
        detail::for_partners(nb, c, g, count, [&](uint32_t l, uint32_t j) { pair(g + l, j, sx[l], sy[l], sz[l]); });
        for (uint32_t l = 0; l < count; ++l) finish(g + l, sx[l], sy[l], sz[l]);
      },
      [&](size_t i, const uint32_t* row, const uint32_t* stop) {
        float fx = 0, fy = 0, fz = 0;
        for (; row != stop; ++row) pair(i, *row, fx, fy, fz);
        finish(i, fx, fy, fz);
      });
}

}  // namespace rivulet
