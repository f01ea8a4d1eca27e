#include "rivulet/sph.h"

#include "neighbors/walk.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace rivulet {

namespace {

// The density pass's parts shared by its rows and its bins.
struct DensityTerms {
  const SphSettings& s;
  Kernels w;
  KinematicView kin;
  const float* mass;
  float* density;
  float* pressure;
  // m_j (h^2 - r^2)^3 for the pair (i, j); zero beyond h.
  float term(size_t i, uint32_t j) const {
    const float dx = kin.x[j] - kin.x[i], dy = kin.y[j] - kin.y[i], dz = kin.z[j] - kin.z[i];
    const float d = std::max(w.h2 - (dx * dx + dy * dy + dz * dz), 0.0f);
    return mass[j] * (d * d * d);
  }
  void store(size_t i, float rho) const {
    density[i] = rho;
    float p = s.stiffness * (rho - s.rest_density);
    if (s.clamp_negative_pressure) p = std::max(p, 0.0f);
    pressure[i] = p;
  }
};

// The force pass's parts shared by its rows and its bins. vo and pv hold, per
// particle, its volume m_j / rho_j and half pressure volume m_j p_j / (2 rho_j),
// filled once per pass (in the pass scratch).
struct ForceTerms {
  const SphSettings& s;
  Kernels w;
  KinematicView kin;
  const float* density;
  const float* pressure;
  float* ax;
  float* ay;
  float* az;
  float* vo;
  float* pv;
  float visc;
  ForceTerms(const SphSettings& st, KinematicView k, const float* mass, const float* rho, const float* p, float* x,
             float* y, float* z, size_t n)
      : s(st), w(st.h), kin(k), density(rho), pressure(p), ax(x), ay(y), az(z), vo(detail::pass_scratch(2 * n)),
        pv(vo + n), visc(st.viscosity * w.visc_c) {
    float* v = vo;
    float* q = pv;
#pragma omp parallel for schedule(static, loop_chunk(n))
    for (size_t j = 0; j < n; ++j) {
      v[j] = mass[j] / rho[j];
      q[j] = 0.5f * v[j] * p[j];
    }
  }
  // Adds the terms of the pair (i, j): r_vec = x_i - x_j; grad W points along r_vec
  // scaled by spiky_grad(r) < 0.
  void pair(size_t i, uint32_t j, float& fx, float& fy, float& fz) const {
    const float rx = kin.x[i] - kin.x[j], ry = kin.y[i] - kin.y[j], rz = kin.z[i] - kin.z[j];
    const float r2 = std::min(rx * rx + ry * ry + rz * rz, w.h2);
    const float r = std::sqrt(r2);
    const float d = w.h - r;  // 0 outside the support: both kernels vanish there
    const float inv_r = r > 1e-9f ? 1.0f / r : 0.0f;
    // Pressure: f_i = -sum_j m_j (p_i + p_j) / (2 rho_j) grad W_spiky(r_ij).
    const float fp = -(vo[j] * (0.5f * pressure[i]) + pv[j]) * w.spiky_c * d * d * inv_r;
    // Viscosity: f_i = mu sum_j m_j (v_j - v_i) / rho_j lap W_visc(r_ij).
    const float fv = visc * vo[j] * d;
    fx += fp * rx + fv * (kin.vx[j] - kin.vx[i]);
    fy += fp * ry + fv * (kin.vy[j] - kin.vy[i]);
    fz += fp * rz + fv * (kin.vz[j] - kin.vz[i]);
  }
  void store(size_t i, float fx, float fy, float fz) const {
    const float inv_rho = 1.0f / density[i];
    ax[i] = fx * inv_rho + s.gravity.x + s.wind_drag * (s.wind.x - kin.vx[i]);
    ay[i] = fy * inv_rho + s.gravity.y + s.wind_drag * (s.wind.y - kin.vy[i]);
    az[i] = fz * inv_rho + s.gravity.z + s.wind_drag * (s.wind.z - kin.vz[i]);
  }
};

}  // namespace

void compute_density(const SphSettings& s, KinematicView kin, const float* mass, const NeighborList& nl,
                     float* density, float* pressure, size_t n) {
  const DensityTerms t{s, Kernels(s.h), kin, mass, density, pressure};
  const float w0 = t.w.poly6(0.0f);
#pragma omp parallel for schedule(static, loop_chunk(n))
  for (size_t i = 0; i < n; ++i) {
    // Sum over the row (branch-free: listed pairs beyond h, from the list's skin,
    // contribute zero).
    float sum = 0;
    for (const uint32_t *e = nl.begin(i), *stop = nl.end(i); e != stop; ++e) sum += t.term(i, *e);
    t.store(i, mass[i] * w0 + t.w.poly6_c * sum);
  }
}

void compute_accelerations(const SphSettings& s, KinematicView kin, const float* mass, const float* density,
                           const float* pressure, const NeighborList& nl, float* ax, float* ay, float* az,
                           size_t n) {
  const ForceTerms t(s, kin, mass, density, pressure, ax, ay, az, n);
#pragma omp parallel for schedule(static, loop_chunk(n))
  for (size_t i = 0; i < n; ++i) {
    float fx = 0, fy = 0, fz = 0;
    for (const uint32_t *e = nl.begin(i), *stop = nl.end(i); e != stop; ++e) t.pair(i, *e, fx, fy, fz);
    t.store(i, fx, fy, fz);
  }
}

using detail::Float16;
using detail::kLanes;
using detail::lanes_of;
using detail::pair_of;
using detail::twice;

void compute_density(const SphSettings& s, KinematicView kin, const float* mass, const NeighborBins& nb,
                     float* density, float* pressure) {
  const DensityTerms t{s, Kernels(s.h), kin, mass, density, pressure};
  const float h2 = t.w.h2;
  // Sum of m_j (h^2 - r^2)^3 over the candidates, the point itself among them (r = 0:
  // its own m_i h^6); candidates beyond h contribute zero.
  detail::walk_bins(
      nb,
      [&](size_t c, uint32_t g, uint32_t count) {
        const Float16 xi = twice(lanes_of(kin.x, g, count)), yi = twice(lanes_of(kin.y, g, count)),
                      zi = twice(lanes_of(kin.z, g, count));
        Float16 acc{};
        detail::for_near_pairs(nb, c, [&](uint32_t j0, uint32_t j1, auto both) {
          const Float16 dx = pair_of(kin.x, j0, j1) - xi, dy = pair_of(kin.y, j0, j1) - yi,
                        dz = pair_of(kin.z, j0, j1) - zi;
          const Float16 r2 = dx * dx + dy * dy + dz * dz;
          Float16 d = h2 - r2 > 0.0f ? h2 - r2 : Float16{};
          if constexpr (!decltype(both)::value) d = detail::low_half(d);
          acc += pair_of(mass, j0, j1) * (d * d * d);
        });
        float sum[kLanes];
        for (uint32_t l = 0; l < kLanes; ++l) sum[l] = detail::folded(acc, l);
        detail::for_partners(nb, c, g, count, [&](uint32_t l, uint32_t j) { sum[l] += t.term(g + l, j); });
        for (uint32_t l = 0; l < count; ++l) t.store(g + l, t.w.poly6_c * sum[l]);
      },
      [&](size_t i, const uint32_t* row, const uint32_t* stop) {
        float sum = mass[i] * (h2 * h2 * h2);
        for (; row != stop; ++row) sum += t.term(i, *row);
        t.store(i, t.w.poly6_c * sum);
      });
}

void compute_accelerations(const SphSettings& s, KinematicView kin, const float* mass, const float* density,
                           const float* pressure, const NeighborBins& nb, float* ax, float* ay, float* az) {
  const ForceTerms t(s, kin, mass, density, pressure, ax, ay, az, nb.n);
  const float h = t.w.h, h2 = t.w.h2, spiky_c = t.w.spiky_c, visc = t.visc;
  const float* vo = t.vo;
  const float* pv = t.pv;
  detail::walk_bins(
      nb,
      [&](size_t c, uint32_t g, uint32_t count) {
        const Float16 xi = twice(lanes_of(kin.x, g, count)), yi = twice(lanes_of(kin.y, g, count)),
                      zi = twice(lanes_of(kin.z, g, count));
        const Float16 vxi = twice(lanes_of(kin.vx, g, count)), vyi = twice(lanes_of(kin.vy, g, count)),
                      vzi = twice(lanes_of(kin.vz, g, count));
        const Float16 half_pi = 0.5f * twice(lanes_of(pressure, g, count));
        Float16 fx{}, fy{}, fz{};
        // The point itself is a candidate: r = 0 and v_j = v_i, so its terms are zero.
        detail::for_near_pairs(nb, c, [&](uint32_t j0, uint32_t j1, auto both) {
          const Float16 rx = xi - pair_of(kin.x, j0, j1), ry = yi - pair_of(kin.y, j0, j1),
                        rz = zi - pair_of(kin.z, j0, j1);
          const Float16 q = rx * rx + ry * ry + rz * rz;
          const Float16 r = detail::sqrt16(q < h2 ? q : h2 + Float16{});
          Float16 d = h - r;
          if constexpr (!decltype(both)::value) d = detail::low_half(d);
          const Float16 inv_r = r > 1e-9f ? 1.0f / r : Float16{};
          const Float16 voj = pair_of(vo, j0, j1);
          const Float16 fp = -(voj * half_pi + pair_of(pv, j0, j1)) * spiky_c * d * d * inv_r;
          const Float16 fv = (visc * voj) * d;
          fx += fp * rx + fv * (pair_of(kin.vx, j0, j1) - vxi);
          fy += fp * ry + fv * (pair_of(kin.vy, j0, j1) - vyi);
          fz += fp * rz + fv * (pair_of(kin.vz, j0, j1) - vzi);
        });
        float sx[kLanes], sy[kLanes], sz[kLanes];
        for (uint32_t l = 0; l < kLanes; ++l) {
          sx[l] = detail::folded(fx, l);
          sy[l] = detail::folded(fy, l);
          sz[l] = detail::folded(fz, l);
        }
        detail::for_partners(nb, c, g, count, [&](uint32_t l, uint32_t j) { t.pair(g + l, j, sx[l], sy[l], sz[l]); });
        for (uint32_t l = 0; l < count; ++l) t.store(g + l, sx[l], sy[l], sz[l]);
      },
      [&](size_t i, const uint32_t* row, const uint32_t* stop) {
        float fx = 0, fy = 0, fz = 0;
        for (; row != stop; ++row) t.pair(i, *row, fx, fy, fz);
        t.store(i, fx, fy, fz);
      });
}

}  // namespace rivulet
