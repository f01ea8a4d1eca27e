#include "rivulet/sph.h"

#include "physics/pair_pass.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace rivulet {

namespace {

using detail::Float16;
using detail::kLanes;
using simd::lanes_of;
using simd::pair_of;
using simd::twice;

// The density pass: rho_i = poly6_c (m_i h^6 + sum_j m_j (h^2 - r^2)^3).
struct DensityTerms {
  using Acc = float;  // sum of m_j (h^2 - r^2)^3
  struct Lanes {
    Float16 xi, yi, zi, acc;
  };
  static constexpr bool kSift = false;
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
  Acc row_start(size_t) const { return 0.0f; }
  Acc wide_start(size_t i) const { return mass[i] * (w.h2 * w.h2 * w.h2); }  // its own term: r = 0
  void add(Acc& a, size_t i, uint32_t j) const { a += term(i, j); }
  Lanes lanes(uint32_t g, uint32_t count) const {
    return {twice(lanes_of(kin.x, g, count)), twice(lanes_of(kin.y, g, count)), twice(lanes_of(kin.z, g, count)),
            Float16{}};
  }
  // Candidates beyond h contribute zero; the point itself is one (r = 0: its own m_i h^6).
  template <typename Both>
  void add2(Lanes& l, uint32_t j0, uint32_t j1, Both) const {
    const float h2 = w.h2;
    const Float16 dx = pair_of(kin.x, j0, j1) - l.xi, dy = pair_of(kin.y, j0, j1) - l.yi,
                  dz = pair_of(kin.z, j0, j1) - l.zi;
    const Float16 r2 = dx * dx + dy * dy + dz * dz;
    Float16 d = h2 - r2 > 0.0f ? h2 - r2 : Float16{};
    if constexpr (!Both::value) d = simd::low_half(d);
    l.acc += pair_of(mass, j0, j1) * (d * d * d);
  }
  Acc fold(const Lanes& l, uint32_t lane) const { return simd::folded(l.acc, lane); }
  void row_finish(size_t i, Acc sum) const { store(i, mass[i] * w.poly6(0.0f) + w.poly6_c * sum); }
  void finish(size_t i, Acc sum) const { store(i, w.poly6_c * sum); }
  void store(size_t i, float rho) const {
    density[i] = rho;
    float p = s.stiffness * (rho - s.rest_density);
    if (s.clamp_negative_pressure) p = std::max(p, 0.0f);
    pressure[i] = p;
  }
};

// The force pass. vo and pv hold, per particle, its volume m_j / rho_j and half
// pressure volume m_j p_j / (2 rho_j), filled once per pass (in the pass scratch).
struct ForceTerms {
  struct Acc {
    float x = 0, y = 0, z = 0;
  };
  struct Lanes {
    Float16 xi, yi, zi, vxi, vyi, vzi, half_pi, fx, fy, fz;
  };
  static constexpr bool kSift = false;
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
             float* y, float* z, size_t n, PassScratch& scratch)
      : s(st), w(st.h), kin(k), density(rho), pressure(p), ax(x), ay(y), az(z), vo(scratch.floats_for(2 * n)),
        pv(vo + n), visc(st.viscosity * w.visc_c) {
    float* v = vo;
    float* q = pv;
#pragma omp parallel for schedule(static, loop_chunk(n))
    for (size_t j = 0; j < n; ++j) {
      v[j] = mass[j] / rho[j];
      q[j] = 0.5f * v[j] * p[j];
    }
  }
  Acc row_start(size_t) const { return {}; }
  Acc wide_start(size_t) const { return {}; }
  // Adds the terms of the pair (i, j): r_vec = x_i - x_j; grad W points along r_vec
  // scaled by spiky_grad(r) < 0.
  void add(Acc& f, size_t i, uint32_t j) const {
    const float rx = kin.x[i] - kin.x[j], ry = kin.y[i] - kin.y[j], rz = kin.z[i] - kin.z[j];
    const float r2 = std::min(rx * rx + ry * ry + rz * rz, w.h2);
    const float r = std::sqrt(r2);
    const float d = w.h - r;  // 0 outside the support: both kernels vanish there
    const float inv_r = r > 1e-9f ? 1.0f / r : 0.0f;
    // Pressure: f_i = -sum_j m_j (p_i + p_j) / (2 rho_j) grad W_spiky(r_ij).
    const float fp = -(vo[j] * (0.5f * pressure[i]) + pv[j]) * w.spiky_c * d * d * inv_r;
    // Viscosity: f_i = mu sum_j m_j (v_j - v_i) / rho_j lap W_visc(r_ij).
    const float fv = visc * vo[j] * d;
    f.x += fp * rx + fv * (kin.vx[j] - kin.vx[i]);
    f.y += fp * ry + fv * (kin.vy[j] - kin.vy[i]);
    f.z += fp * rz + fv * (kin.vz[j] - kin.vz[i]);
  }
  Lanes lanes(uint32_t g, uint32_t count) const {
    return {twice(lanes_of(kin.x, g, count)),  twice(lanes_of(kin.y, g, count)),
            twice(lanes_of(kin.z, g, count)),  twice(lanes_of(kin.vx, g, count)),
            twice(lanes_of(kin.vy, g, count)), twice(lanes_of(kin.vz, g, count)),
            0.5f * twice(lanes_of(pressure, g, count)), Float16{}, Float16{}, Float16{}};
  }
  // The point itself is a candidate: r = 0 and v_j = v_i, so its terms are zero.
  template <typename Both>
  void add2(Lanes& l, uint32_t j0, uint32_t j1, Both) const {
    const float h = w.h, h2 = w.h2, spiky_c = w.spiky_c;
    const Float16 rx = l.xi - pair_of(kin.x, j0, j1), ry = l.yi - pair_of(kin.y, j0, j1),
                  rz = l.zi - pair_of(kin.z, j0, j1);
    const Float16 q = rx * rx + ry * ry + rz * rz;
    const Float16 r = simd::sqrt16(q < h2 ? q : h2 + Float16{});
    Float16 d = h - r;
    if constexpr (!Both::value) d = simd::low_half(d);
    const Float16 inv_r = r > 1e-9f ? 1.0f / r : Float16{};
    const Float16 voj = pair_of(vo, j0, j1);
    const Float16 fp = -(voj * l.half_pi + pair_of(pv, j0, j1)) * spiky_c * d * d * inv_r;
    const Float16 fv = (visc * voj) * d;
    l.fx += fp * rx + fv * (pair_of(kin.vx, j0, j1) - l.vxi);
    l.fy += fp * ry + fv * (pair_of(kin.vy, j0, j1) - l.vyi);
    l.fz += fp * rz + fv * (pair_of(kin.vz, j0, j1) - l.vzi);
  }
  Acc fold(const Lanes& l, uint32_t lane) const {
    return {simd::folded(l.fx, lane), simd::folded(l.fy, lane), simd::folded(l.fz, lane)};
  }
  void row_finish(size_t i, const Acc& f) const { finish(i, f); }
  void finish(size_t i, const Acc& f) const {
    const float inv_rho = 1.0f / density[i];
    ax[i] = f.x * inv_rho + s.gravity.x + s.wind_drag * (s.wind.x - kin.vx[i]);
    ay[i] = f.y * inv_rho + s.gravity.y + s.wind_drag * (s.wind.y - kin.vy[i]);
    az[i] = f.z * inv_rho + s.gravity.z + s.wind_drag * (s.wind.z - kin.vz[i]);
  }
};

}  // namespace

void compute_density(const SphSettings& s, KinematicView kin, const float* mass, const Neighborhood& hood,
                     PassScratch& scratch, float* density, float* pressure) {
  detail::pair_pass(hood, scratch, DensityTerms{s, Kernels(s.h), kin, mass, density, pressure});
}

void compute_accelerations(const SphSettings& s, KinematicView kin, const float* mass, const float* density,
                           const float* pressure, const Neighborhood& hood, PassScratch& scratch, float* ax,
                           float* ay, float* az) {
  detail::pair_pass(hood, scratch,
                    ForceTerms(s, kin, mass, density, pressure, ax, ay, az, hood.size(), scratch));
}

}  // namespace rivulet
