// The weakly compressible SPH (docs/physics.md): the continuity equation with
// density diffusion (Fourtakas et al. 2019, the hydrostatic part of the density
// difference removed from Molteni & Colagrossi 2009's term), Tait's equation of
// state, the symmetric (momentum-conserving) pressure gradient, Monaghan's
// artificial viscosity and an optional laminar viscosity (Morris et al. 1997), the
// Wendland C2 kernel, the solid felt through its kernel integral (FluidBoundary),
// Manning's bed stress, and symplectic Euler with the step from the CFL, force and
// viscous conditions. Two passes over the pairs per step.
#include <algorithm>
#include <atomic>
#include <cmath>

#include "physics/pair_pass.h"
#include "rivulet/boundary.h"
#include "rivulet/solver.h"
#include "solvers/fluid.h"
#include "solvers/pair_terms.h"

namespace rivulet {

namespace {

using simd::Float16;
using simd::lanes_of;
using simd::pair_of;
using simd::twice;

inline float vsqrt(float x) { return std::sqrt(x); }
inline Float16 vsqrt(Float16 x) { return simd::sqrt16(x); }

// The constants of a pass.
struct WcConst {
  float H2, inv_H, cgrad;  // the kernel: W'/r = cgrad (1 - q)^3
  float eta2;              // 0.01 hs^2: keeps 1 / (r^2 + eta^2) finite
  float hs_alpha_c0_2;     // 2 alpha c0 hs: Monaghan's Pi_ij = -that (v.r) / ((r^2 + eta^2) rho_bar 2)
  float nu4;               // 4 nu: the laminar term
  float grx, gry, grz;     // rho0 g / c0^2: the hydrostatic density gradient (1/m^4 kg)
};

// The passes of a step: the density rate (continuity and diffusion), then the
// accelerations at the updated density.
enum class WcPass { rate, force };

// The lowest density a particle may reach, as a fraction of rho0 (its pressure is 0
// below rho0).
constexpr float kDensityFloor = 0.97f;

// The sums of one particle over its pairs (or sixteen lanes of them): the rate pass
// fills drho and diff, the force pass ax, ay, az.
template <typename F>
struct WcSum {
  F drho{}, diff{}, ax{}, ay{}, az{};
};

// W'(r) / r for the squared distance r2 (zero beyond the support).
template <typename F>
inline F wc_fw(const WcConst& k, F r2) {
  const F r2c = r2 < k.H2 ? r2 : F{} + k.H2;
  const F a = 1.0f - vsqrt(r2c) * k.inv_H;
  return k.cgrad * (a * a * a);
}

// The terms of pair (i, j) with r = x_i - x_j, v = v_i - v_j, fw = W'(r) / r:
//   rate:  d rho_i / dt += m_j (v . grad_i W)
//          diffusion    += V_j ((rho_j - rho_i) - (rho_j^H - rho_i^H)) W'/r   (times -2 delta hs c0 at the end)
//   force: a_i += -m_j (p_i / rho_i^2 + p_j / rho_j^2 + Pi_ij) grad_i W
//                 + m_j 4 nu (r . grad W) v / ((rho_i + rho_j)(r^2 + eta^2))
// with Monaghan's Pi_ij = -alpha c0 hs (v . r) / ((r^2 + eta^2) (rho_i + rho_j) / 2) for
// approaching pairs (v . r < 0), 0 otherwise.
template <WcPass kPass, bool kLaminar, typename F>
inline void wc_terms(const WcConst& k, F fw, F r2, F rx, F ry, F rz, F vx, F vy, F vz, F rhoi, F rhoj, F mj,
                     F volj, F pri, F prj, WcSum<F>& s) {
  const F mfw = mj * fw;
  if constexpr (kPass == WcPass::rate) {
    s.drho += mfw * (vx * rx + vy * ry + vz * rz);
    s.diff += volj * fw * ((rhoj - rhoi) + (k.grx * rx + k.gry * ry + k.grz * rz));
  } else {
    add_pressure_and_viscosity<kLaminar>(mfw, r2, rx, ry, rz, vx, vy, vz, rhoi, rhoj, pri + prj, k.eta2,
                                         k.hs_alpha_c0_2, k.nu4, s.ax, s.ay, s.az);
  }
}

// One pass of the step over the pairs, as a terms functor of detail::pair_pass.
template <WcPass kPass, bool kLaminar>
struct WcTerms {
  using Acc = WcSum<float>;
  struct Lanes {
    Float16 xi, yi, zi, vxi, vyi, vzi, rhoi, pri;
    WcSum<Float16> s;
  };
  static constexpr bool kSift = false;
  WcConst k;
  KinematicView kin;
  const float* mass;
  const float* rho;
  const float* vol;  // m / rho
  const float* pr;   // p / rho^2
  const FluidArrays& b;
  float fade;        // 1 / (|g| H): f = (p / rho) fade
  float dcoef;       // -2 delta hs c0
  Vec3 g;
  float* out0;  // rate: d rho / dt; force: ax
  float* out1;  // force: ay
  float* out2;  // force: az

  Acc row_start(size_t) const { return {}; }
  Acc wide_start(size_t) const { return {}; }
  void add(Acc& a, size_t i, uint32_t j) const {
    const float rx = kin.x[i] - kin.x[j], ry = kin.y[i] - kin.y[j], rz = kin.z[i] - kin.z[j];
    const float r2 = rx * rx + ry * ry + rz * rz;
    wc_terms<kPass, kLaminar>(k, wc_fw(k, r2), r2, rx, ry, rz, kin.vx[i] - kin.vx[j], kin.vy[i] - kin.vy[j],
                              kin.vz[i] - kin.vz[j], rho[i], rho[j], mass[j], vol[j], pr[i], pr[j], a);
  }
  Lanes lanes(uint32_t g0, uint32_t count) const {
    return {twice(lanes_of(kin.x, g0, count)),  twice(lanes_of(kin.y, g0, count)),
            twice(lanes_of(kin.z, g0, count)),  twice(lanes_of(kin.vx, g0, count)),
            twice(lanes_of(kin.vy, g0, count)), twice(lanes_of(kin.vz, g0, count)),
            twice(lanes_of(rho, g0, count)),    twice(lanes_of(pr, g0, count)),
            {}};
  }
  // The point itself is a candidate: r = 0 and v = 0, so each of its terms is zero.
  template <typename Both>
  void add2(Lanes& l, uint32_t j0, uint32_t j1, Both) const {
    const Float16 rx = l.xi - pair_of(kin.x, j0, j1), ry = l.yi - pair_of(kin.y, j0, j1),
                  rz = l.zi - pair_of(kin.z, j0, j1);
    const Float16 r2 = rx * rx + ry * ry + rz * rz;
    Float16 fw = wc_fw(k, r2);
    if constexpr (!Both::value) fw = simd::low_half(fw);
    wc_terms<kPass, kLaminar>(k, fw, r2, rx, ry, rz, l.vxi - pair_of(kin.vx, j0, j1),
                              l.vyi - pair_of(kin.vy, j0, j1), l.vzi - pair_of(kin.vz, j0, j1), l.rhoi,
                              pair_of(rho, j0, j1), pair_of(mass, j0, j1), pair_of(vol, j0, j1), l.pri,
                              pair_of(pr, j0, j1), l.s);
  }
  Acc fold(const Lanes& l, uint32_t lane) const {
    return {simd::folded(l.s.drho, lane), simd::folded(l.s.diff, lane), simd::folded(l.s.ax, lane),
            simd::folded(l.s.ay, lane), simd::folded(l.s.az, lane)};
  }
  void row_finish(size_t i, const Acc& a) const { finish(i, a); }
  // The solid's terms, as mirror particles would give them: its density mirrored
  // from the particle's, its normal velocity the particle's reversed (so the
  // relative normal speed is twice the particle's, which also makes the solid's work
  // on the particle equal the compression it causes: no energy is created at a
  // wall), its pressure extrapolated hydrostatically from the particle's, with the
  // gradient rho g (with the particle's own acceleration, rho (g - a), the
  // extrapolation feeds back on the particle's noise and grows it):
  //   d rho / dt += 2 rho v . grad Gamma while p > 0,
  //   a += -2 max(p, 0) / rho grad Gamma + f Ma g + Mb g,
  // where f = min(1, p / (rho0 |g| H)) fades the part along the faces near the free
  // surface, where the solid above the water would pull.
  void finish(size_t i, const Acc& a) const {
    const float gx = b.gx[i], gy = b.gy[i], gz = b.gz[i], rhoi = rho[i];
    if constexpr (kPass == WcPass::rate) {
      // The solid couples only while the particle presses on it (p > 0), as its force
      // below: a particle leaving the solid is not stretched by it.
      const float wall = pr[i] > 0.0f ? 2.0f * rhoi : 0.0f;
      out0[i] = a.drho + dcoef * a.diff + wall * (kin.vx[i] * gx + kin.vy[i] * gy + kin.vz[i] * gz);
    } else {
      const float pp = std::max(pr[i], 0.0f) * rhoi;  // p / rho
      const float pb = -2.0f * pp;
      const float f = std::min(1.0f, pp * fade);
      const float ex = g.x, ey = g.y, ez = g.z;
      float m[6];
      for (int q = 0; q < 6; ++q) m[q] = f * b.ma[q][i] + b.mb[q][i];
      out0[i] = a.ax + pb * gx + m[0] * ex + m[3] * ey + m[4] * ez + g.x;
      out1[i] = a.ay + pb * gy + m[3] * ex + m[1] * ey + m[5] * ez + g.y;
      out2[i] = a.az + pb * gz + m[4] * ex + m[5] * ey + m[2] * ez + g.z;
    }
  }
};

// Runs pass kPass with or without the laminar terms.
template <WcPass kPass>
void wc_pass(const Neighborhood& hood, PassScratch& scratch, bool laminar, const WcTerms<kPass, false>& t) {
  if (laminar) {
    const WcTerms<kPass, true> tl{t.k,     t.kin,  t.mass, t.rho,  t.vol,  t.pr,  t.b,
                                  t.fade,  t.dcoef, t.g,   t.out0, t.out1, t.out2};
    detail::pair_pass(hood, scratch, tl);
  } else {
    detail::pair_pass(hood, scratch, t);
  }
}

class WcsphSolver final : public Solver {
 public:
  explicit WcsphSolver(const Model& m) : boundary_(m) {}
  const char* name() const override { return "wcsph"; }
  double advance(SolverContext& c) override;
  size_t bytes() const override {
    auto b = [](const std::vector<float>& v) { return v.capacity() * sizeof(float); };
    return arrays_.bytes() + b(ax_) + b(ay_) + b(az_) + b(drho_) + depth_.bytes();
  }
  std::vector<std::pair<std::string, double>> stats() const override { return log_.stats(); }
  void save(ArchiveWriter& a) const override { a.pod(last_accel_), a.pod(log_); }
  void load(ArchiveReader& a) override { a.pod(last_accel_), a.pod(log_); }

 private:
  FluidBoundary boundary_;
  FluidArrays arrays_;
  DepthGrid depth_;
  std::vector<float> ax_, ay_, az_, drho_;
  float last_accel_ = 0;  // largest acceleration of the last step (m/s^2)
  StepLog log_;
};

// Symplectic Euler in the order density, velocity, position: the density advances
// at the step's start velocities (the rate pass), the velocities at the
// accelerations of the new density (the force pass), the positions at the new
// velocities. Each pair (density-velocity, velocity-position) is then a symplectic
// update, which keeps the acoustic waves' energy bounded (updating the density and
// the velocities from the same old state grows them).
double WcsphSolver::advance(SolverContext& c) {
  const Model& m = c.m;
  State& s = c.s;
  Particles& p = s.p;
  const size_t n = p.size();
  const SphSettings& sph = m.sph;
  c.neighbors.ensure(c.verlet, s, PointsView{p.x.data(), p.y.data(), p.z.data(), n}, true, {}, c.scratch);
  const Neighborhood& hood = c.neighbors.hood();
  save_start(p, c.x0, c.y0, c.z0);
  for (auto* v : {&ax_, &ay_, &az_, &drho_}) v->resize(n);
  const float rho0 = sph.rest_density, c0 = sph.sound_speed, hs = 0.5f * sph.h;
  const float B = rho0 * c0 * c0 / 7.0f;
  // The step: the CFL condition at the speeds now, the force condition at the last
  // step's accelerations (gravity's at the first), the viscous condition with a
  // laminar viscosity; or the scene's.
  const float speed = max_speed(p);
  double dt = s.dt;
  if (adaptive_step(m)) {
    const double accel = std::max(double(last_accel_), double(length(sph.gravity)));
    dt = m.integrator.cfl * std::min(double(hs) / (c0 + speed), std::sqrt(hs / std::max(accel, 1e-9)));
    if (sph.kinematic_viscosity > 0) dt = std::min(dt, 0.125 * hs * hs / sph.kinematic_viscosity);
    dt = std::clamp(dt, m.integrator.dt_min, m.integrator.dt_max);
  }
  const float fdt = static_cast<float>(dt);
  float* vol = c.scratch.floats_for(2 * n);
  float* pr = vol + n;
  const float *mass = p.mass.data();
  float* rho = p.density.data();
  float* pressure = p.pressure.data();
  auto state_of_density = [&] {
#pragma omp parallel for schedule(static, loop_chunk(n))
    for (size_t k = 0; k < n; ++k) {
      const float q = rho[k] / rho0, q2 = q * q, q3 = q2 * q;
      pressure[k] = std::max(B * (q3 * q3 * q - 1.0f), 0.0f);  // Tait, gamma = 7
      vol[k] = mass[k] / rho[k];
      pr[k] = pressure[k] / (rho[k] * rho[k]);
    }
  };
  const Wendland w(sph.h);
  const float gr = rho0 / (c0 * c0);
  const WcConst k{w.H2,
                  w.inv_H,
                  w.cgrad,
                  0.01f * hs * hs,
                  2.0f * sph.alpha * c0 * hs,
                  4.0f * sph.kinematic_viscosity,
                  gr * sph.gravity.x,
                  gr * sph.gravity.y,
                  gr * sph.gravity.z};
  const KinematicView kin = view_of(p);
  const float dcoef = -2.0f * sph.delta * hs * c0;
  const float fade = 1.0f / std::max(length(sph.gravity) * sph.h, 1e-6f);
  const bool laminar = sph.kinematic_viscosity > 0;
  double err_sum = 0;
  float err_max = 0;
  {
    StageTimer t(s, Stage::density);
    arrays_.sample(boundary_, p, s.time);
    state_of_density();
    wc_pass<WcPass::rate>(hood, c.scratch, false,
                          {k, kin, mass, rho, vol, pr, arrays_, fade, dcoef, sph.gravity, drho_.data(), nullptr, nullptr});
    const float* dr = drho_.data();
#pragma omp parallel for schedule(static, loop_chunk(n)) reduction(+ : err_sum) reduction(max : err_max)
    for (size_t q = 0; q < n; ++q) {
      // Water holds no tension here: its density does not fall below rho0 (a particle
      // that left the water, whose density nothing restores, would otherwise pull at
      // whatever it meets next, or, with only its pressure floored, stay soft until
      // compressed back: an inflow on a slope stalled that way).
      rho[q] = std::max(rho[q] + fdt * dr[q], kDensityFloor * rho0);
      const float err = std::abs(rho[q] / rho0 - 1.0f);
      err_sum += err;
      err_max = std::max(err_max, err);
    }
    state_of_density();
  }
  {
    StageTimer t(s, Stage::forces);
    wc_pass<WcPass::force>(hood, c.scratch, laminar,
                           {k, kin, mass, rho, vol, pr, arrays_, fade, dcoef, sph.gravity, ax_.data(), ay_.data(), az_.data()});
  }
  StageTimer t(s, Stage::integrate);
  const BedFriction bed(m);
  if (bed.on()) depth_.build(p, arrays_, sph.h);
  float *vx = p.vx.data(), *vy = p.vy.data(), *vz = p.vz.data(), *x = p.x.data(), *y = p.y.data(), *z = p.z.data();
  const float *ax = ax_.data(), *ay = ay_.data(), *az = az_.data();
  float a2max = 0;
#pragma omp parallel for schedule(static, loop_chunk(n)) reduction(max : a2max)
  for (size_t q = 0; q < n; ++q) {
    a2max = std::max(a2max, ax[q] * ax[q] + ay[q] * ay[q] + az[q] * az[q]);
    float ux = vx[q] + fdt * ax[q], uy = vy[q] + fdt * ay[q], uz = vz[q] + fdt * az[q];
    if (bed.on()) {
      // The depth normal to the bed.
      const float d = std::max(depth_.at(x[q], y[q]) * arrays_.bnz[q], 0.25f * p.radius[q]);
      const float fric = bed.fric(x[q], y[q]);
      if (fric > 0) manning_drag(fric, fdt, d, arrays_.bnx[q], arrays_.bny[q], arrays_.bnz[q], ux, uy, uz);
    }
    vx[q] = ux;
    vy[q] = uy;
    vz[q] = uz;
    x[q] += fdt * ux;
    y[q] += fdt * uy;
    z[q] += fdt * uz;
  }
  last_accel_ = std::sqrt(a2max);
  s.dt = dt;
  log_.record(dt, speed / c0, n > 0 ? err_sum / static_cast<double>(n) : 0.0, err_max, c0);
  return dt;
}

}  // namespace

std::unique_ptr<Solver> make_wcsph_solver(const Model& m) { return std::make_unique<WcsphSolver>(m); }

}  // namespace rivulet
