// The divergence-free SPH of Bender & Koschier (2015, 2017) (docs/physics.md): the
// density by summation over the particles and the solid's kernel integral
// (FluidBoundary), two pressure solves per step by relaxed Jacobi iteration on each
// particle's stiffness (the divergence solve makes the velocity field free of
// compression, the density solve brings the predicted density to rho0), each warm
// started from the last step's, the pressures kept non-negative (water holds no
// tension); viscosity as the weakly compressible model's (Monaghan's artificial and
// Morris's laminar), Manning's bed stress; the step from the CFL and force
// conditions. Every pass shares the Wendland C2 kernel with wcsph.
//
// Per step, with k_i = p_i / rho_i^2 and the effective masses m'_j:
//   rho_i   = sum_j m'_j W_ij + rho0 Gamma_i
//   alpha_i = 1 / ((G_i + rho0 grad Gamma_i) . (G_i + 2 rho0 grad Gamma_i) + sum_j |m'_j grad W_ij|^2),
//             G_i = sum_j m'_j grad W_ij
//   D rho_i = sum_j m'_j (v_i - v_j) . grad W_ij + rho0 v_i . grad Gamma_i
//   dv_i    = -dt (sum_j m'_j (k_i + k_j) grad W_ij + k_i rho0 grad Gamma_i)
// The solid pushes with the particle's own stiffness (Akinci et al. 2012's
// coupling; the mirror's factor 2 let a tank at rest gain energy), and alpha is the
// inverse of the change of D rho_i per unit k_i dt, so that an update of
// k_i = D rho_i alpha_i / dt (divergence) or (rho_i + dt D rho_i - rho0) alpha_i / dt^2
// (density) would cancel particle i's error alone. Jacobi's update takes each
// particle alone, so it is relaxed (kRelax); the stiffness may fall as well as rise
// but stays >= 0; the warm start is a share of the last step's (sph.warm_start, half
// by default: with all of it, a transient push of one step, a correction, was
// repeated in the next and grew).
#include <algorithm>
#include <cmath>
#include <unordered_map>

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

constexpr float kRelax = 0.5f;  // Jacobi's relaxation

inline float vsqrt(float x) { return std::sqrt(x); }
inline Float16 vsqrt(Float16 x) { return simd::sqrt16(x); }

// The kernel and the viscosity's constants.
struct DfConst {
  float H2, inv_H, cw, cgrad;  // W = cw (1 - q)^4 (1 + 4 q), W'/r = cgrad (1 - q)^3
  float eta2;                  // 0.01 hs^2
  float av;                    // 2 alpha c0 hs (Monaghan's term, as wcsph)
  float nu4;                   // 4 nu (Morris's term)
};

// The passes: the density and alpha; the density rate; the velocity change of the
// stiffnesses; the viscous accelerations.
enum class DfPass { density, rate, push, viscosity };

// A point's sums over its pairs: s the scalar (density or its rate), x, y, z the
// vector (the kernel gradient's sum or an acceleration), q the squared gradients.
template <typename F>
struct DfSum {
  F s{}, x{}, y{}, z{}, q{};
};

template <DfPass kPass, bool kLaminar, typename F>
inline void df_terms(const DfConst& k, F r2, F rx, F ry, F rz, F vx, F vy, F vz, F rhoi, F rhoj, F mj, F ki, F kj,
                     DfSum<F>& s) {
  const F r2c = r2 < k.H2 ? r2 : F{} + k.H2;
  const F q = vsqrt(r2c) * k.inv_H;
  const F a = 1.0f - q;
  const F mfw = mj * (k.cgrad * (a * a * a));  // m'_j W'(r) / r
  if constexpr (kPass == DfPass::density) {
    s.s += mj * (k.cw * (a * a) * (a * a) * (1.0f + 4.0f * q));
    s.x += mfw * rx;
    s.y += mfw * ry;
    s.z += mfw * rz;
    s.q += mfw * mfw * r2;
  } else if constexpr (kPass == DfPass::rate) {
    s.s += mfw * (vx * rx + vy * ry + vz * rz);
  } else if constexpr (kPass == DfPass::push) {
    const F c = mfw * (ki + kj);
    s.x += c * rx;
    s.y += c * ry;
    s.z += c * rz;
  } else {  // the viscosity alone: the pressure is the solves'
    add_pressure_and_viscosity<kLaminar>(mfw, r2, rx, ry, rz, vx, vy, vz, rhoi, rhoj, F{}, k.eta2, k.av, k.nu4, s.x,
                                         s.y, s.z);
  }
}

// One pass over the pairs, as a terms functor of detail::pair_pass.
template <DfPass kPass, bool kLaminar>
struct DfTerms {
  using Acc = DfSum<float>;
  struct Lanes {
    Float16 xi, yi, zi, vxi, vyi, vzi, rhoi, ki;
    DfSum<Float16> s;
  };
  static constexpr bool kSift = false;
  DfConst k;
  KinematicView kin;
  const float* mass;  // m'
  const float* rho;
  const float* kk;    // push: the stiffness times the step, per particle
  const FluidArrays& b;
  float rho0;  // times the solid's calibration (DfsphSolver::wall_)
  Vec3 g;
  float* out0;  // density: rho; rate: D rho; push, viscosity: x
  float* out1;  // density: alpha; push, viscosity: y
  float* out2;  // push, viscosity: z

  // The point's own term (r = 0), in the density alone; the bins list the point
  // among its candidates, rows and wide points do not.
  Acc own(size_t i) const {
    Acc a;
    if constexpr (kPass == DfPass::density) a.s = mass[i] * k.cw;
    return a;
  }
  Acc row_start(size_t i) const { return own(i); }
  Acc wide_start(size_t i) const { return own(i); }
  void add(Acc& a, size_t i, uint32_t j) const {
    const float rx = kin.x[i] - kin.x[j], ry = kin.y[i] - kin.y[j], rz = kin.z[i] - kin.z[j];
    df_terms<kPass, kLaminar>(k, rx * rx + ry * ry + rz * rz, rx, ry, rz, kin.vx[i] - kin.vx[j],
                              kin.vy[i] - kin.vy[j], kin.vz[i] - kin.vz[j], rho[i], rho[j], mass[j], kk[i], kk[j], a);
  }
  Lanes lanes(uint32_t g0, uint32_t count) const {
    return {twice(lanes_of(kin.x, g0, count)),  twice(lanes_of(kin.y, g0, count)),
            twice(lanes_of(kin.z, g0, count)),  twice(lanes_of(kin.vx, g0, count)),
            twice(lanes_of(kin.vy, g0, count)), twice(lanes_of(kin.vz, g0, count)),
            twice(lanes_of(rho, g0, count)),    twice(lanes_of(kk, g0, count)),
            {}};
  }
  template <typename Both>
  void add2(Lanes& l, uint32_t j0, uint32_t j1, Both) const {
    const Float16 rx = l.xi - pair_of(kin.x, j0, j1), ry = l.yi - pair_of(kin.y, j0, j1),
                  rz = l.zi - pair_of(kin.z, j0, j1);
    Float16 mj = pair_of(mass, j0, j1);
    if constexpr (!Both::value) mj = simd::low_half(mj);  // every term carries m'_j
    df_terms<kPass, kLaminar>(k, rx * rx + ry * ry + rz * rz, rx, ry, rz, l.vxi - pair_of(kin.vx, j0, j1),
                              l.vyi - pair_of(kin.vy, j0, j1), l.vzi - pair_of(kin.vz, j0, j1), l.rhoi,
                              pair_of(rho, j0, j1), mj, l.ki, pair_of(kk, j0, j1), l.s);
  }
  Acc fold(const Lanes& l, uint32_t lane) const {
    return {simd::folded(l.s.s, lane), simd::folded(l.s.x, lane), simd::folded(l.s.y, lane),
            simd::folded(l.s.z, lane), simd::folded(l.s.q, lane)};
  }
  void row_finish(size_t i, const Acc& a) const { finish(i, a); }
  void finish(size_t i, const Acc& a) const {
    const float gx = b.gx[i], gy = b.gy[i], gz = b.gz[i];
    if constexpr (kPass == DfPass::density) {
      out0[i] = a.s + rho0 * b.gamma[i];
      const float ax = a.x + rho0 * gx, ay = a.y + rho0 * gy, az = a.z + rho0 * gz;
      const float den = ax * ax + ay * ay + az * az + a.q;
      out1[i] = den > 0.0f ? 1.0f / den : 0.0f;
    } else if constexpr (kPass == DfPass::rate) {
      out0[i] = a.s + rho0 * (kin.vx[i] * gx + kin.vy[i] * gy + kin.vz[i] * gz);
    } else if constexpr (kPass == DfPass::push) {
      const float w = rho0 * kk[i];
      out0[i] = -(a.x + w * gx);
      out1[i] = -(a.y + w * gy);
      out2[i] = -(a.z + w * gz);
    } else {
      out0[i] = a.x + g.x;
      out1[i] = a.y + g.y;
      out2[i] = a.z + g.z;
    }
  }
};

// A sum over n values independent of the thread count (fixed blocks, in order): the
// solves' residuals decide their iterations, which must not depend on it.
double ordered_sum(const float* v, size_t n) {
  constexpr size_t kBlock = 4096;
  const size_t blocks = (n + kBlock - 1) / kBlock;
  std::vector<double> part(blocks);
#pragma omp parallel for schedule(static)
  for (size_t b = 0; b < blocks; ++b) {
    double s = 0;
    for (size_t k = b * kBlock, e = std::min(n, k + kBlock); k < e; ++k) s += v[k];
    part[b] = s;
  }
  double s = 0;
  for (double p : part) s += p;
  return s;
}

// Sum of W(|x|) dx^3 over the cubic lattice of spacing dx, its layers k >= k0 (of
// the point's own, k = 0): over all of it, the summation density of particles of
// volume dx^3 on the lattice as a fraction of their density; from k0 = 0, that of
// a particle in the first layer over a plane dx / 2 below it.
double lattice_sum(const Wendland& w, double dx, int k0) {
  const int r = static_cast<int>(std::ceil(w.H / dx));
  double s = 0;
  for (int i = -r; i <= r; ++i)
    for (int j = -r; j <= r; ++j)
      for (int k = std::max(k0, -r); k <= r; ++k) s += w.w(static_cast<float>(dx * std::sqrt(double(i * i + j * j + k * k))));
  return s * dx * dx * dx;
}

// The iterations and residuals of the solves, for the summary.
struct SolveLog {
  uint64_t steps = 0, iterations = 0, most = 0, unconverged = 0;
  double residual = 0, worst = 0;
  void record(int it, double res, bool converged) {
    ++steps;
    iterations += static_cast<uint64_t>(it);
    most = std::max<uint64_t>(most, static_cast<uint64_t>(it));
    unconverged += !converged;
    residual = res;
    worst = std::max(worst, res);
  }
  void add(std::vector<std::pair<std::string, double>>& s, const std::string& name) const {
    s.emplace_back(name + "_iterations_mean", steps ? double(iterations) / double(steps) : 0.0);
    s.emplace_back(name + "_iterations_max", double(most));
    s.emplace_back(name + "_residual", residual);
    s.emplace_back(name + "_residual_max", worst);
    s.emplace_back(name + "_unconverged_steps", double(unconverged));
  }
};

class DfsphSolver final : public Solver {
 public:
  explicit DfsphSolver(const Model& m) : boundary_(m), w_(m.sph.h) {}
  const char* name() const override { return "dfsph"; }
  double advance(SolverContext& c) override;
  size_t bytes() const override {
    size_t t = arrays_.bytes() + depth_.bytes() + ids_.capacity() * sizeof(uint32_t);
    for (const auto* v : {&alpha_, &drho_, &kv_, &kp_, &res_, &kk_, &mp_, &ax_, &ay_, &az_}) t += v->capacity() * sizeof(float);
    return t;
  }
  std::vector<std::pair<std::string, double>> stats() const override {
    auto s = log_.stats();
    s.emplace_back("rest_lattice_factor", factor_);
    s.emplace_back("boundary_factor", wall_);
    divergence_.add(s, "divergence");
    density_.add(s, "pressure");
    return s;
  }
  void save(ArchiveWriter& a) const override { carried(a, *this); }
  void load(ArchiveReader& a) override {
    carried(a, *this);
    if (kv_.size() != ids_.size()) a.fail("divergence stiffnesses without their particles' ids");
  }

 private:
  // What it carries from step to step (save() and load()), in one list for both.
  template <typename Archive, typename Self>
  static void carried(Archive& a, Self& d) {
    a.vec(d.kv_), a.vec(d.ids_), a.pod(d.factor_), a.pod(d.wall_), a.pod(d.log_), a.pod(d.divergence_),
        a.pod(d.density_);
  }
  template <DfPass kPass>
  void pass(SolverContext& c, const float* kk, float* o0, float* o1, float* o2, bool laminar = false);
  void keep_warm_start(const Particles& p);
  // One solve of the stiffnesses `total` (warm: last step's): their push first, then
  // iterations until the residual is at most `tolerance` (and at least
  // min_iterations of them). error(q) gives particle q's error E from the density
  // rate in drho_ (positive when compressed); an iteration adds kRelax gain E alpha
  // to its stiffness (kept >= 0) and pushes by scale times the change; the residual
  // is the mean of |E| (max(E, 0) where the stiffness is 0) times norm.
  template <typename Error>
  void solve(SolverContext& c, std::vector<float>& total, float gain, float scale, double norm, int min_iterations,
             double tolerance, Error&& error, SolveLog& log);

  FluidBoundary boundary_;
  Wendland w_;
  FluidArrays arrays_;
  DepthGrid depth_;
  std::vector<float> alpha_, drho_, kv_, kp_, res_, kk_, mp_, ax_, ay_, az_;
  std::vector<uint32_t> ids_;  // the particles' ids for kv_, at the end of the last step
  // Fixed at the first step with particles, from their mean volume: the masses'
  // factor, 1 / lattice_sum (the lattice at rest has rho0), and the solid's, which
  // scales Gamma so that a lattice resting on a face has rho0 too (the continuous
  // integral and the fluid's discrete sum miss each other by about 5 % there).
  double factor_ = 0, wall_ = 1;
  DfConst k_{};
  StepLog log_;
  SolveLog divergence_, density_;
};

template <DfPass kPass>
void DfsphSolver::pass(SolverContext& c, const float* kk, float* o0, float* o1, float* o2, bool laminar) {
  const Particles& p = c.s.p;
  const DfTerms<kPass, false> t{k_,     view_of(p), mp_.data(), p.density.data(),
                                kk,     arrays_,    static_cast<float>(c.m.sph.rest_density * wall_),
                                c.m.sph.gravity, o0, o1, o2};
  if (laminar) {
    const DfTerms<kPass, true> tl{t.k, t.kin, t.mass, t.rho, t.kk, t.b, t.rho0, t.g, t.out0, t.out1, t.out2};
    detail::pair_pass(c.neighbors.hood(), c.scratch, tl);
  } else {
    detail::pair_pass(c.neighbors.hood(), c.scratch, t);
  }
}

// The divergence solve's stiffnesses follow the particles from step to step: the
// step keeps the order of those it keeps and appends new ones, so one walk over the
// old and new ids finds each survivor's value (new particles start at zero).
void DfsphSolver::keep_warm_start(const Particles& p) {
  const size_t n = p.size();
  std::vector<float> kv(n, 0.0f);
  size_t j = 0, work = 0;
  bool ordered = true;
  for (size_t i = 0; i < n && j < ids_.size() && ordered; ++i) {
    size_t q = j;
    while (q < ids_.size() && ids_[q] != p.id[i]) ++q;
    work += q - j + 1;
    ordered = work <= 2 * (n + ids_.size());
    if (q < ids_.size()) {
      kv[i] = kv_[q];
      j = q + 1;
    }
  }
  if (!ordered) {
    // Reordered after all: look each id up.
    std::unordered_map<uint32_t, float> old;
    old.reserve(ids_.size());
    for (size_t q = 0; q < ids_.size(); ++q) old.emplace(ids_[q], kv_[q]);
    for (size_t i = 0; i < n; ++i) {
      const auto f = old.find(p.id[i]);
      kv[i] = f == old.end() ? 0.0f : f->second;
    }
  }
  kv_.swap(kv);
}

template <typename Error>
void DfsphSolver::solve(SolverContext& c, std::vector<float>& total, float gain, float scale, double norm,
                        int min_iterations, double tolerance, Error&& error, SolveLog& log) {
  Particles& p = c.s.p;
  const size_t n = p.size();
  float *vx = p.vx.data(), *vy = p.vy.data(), *vz = p.vz.data();
  float* kk = kk_.data();
  float* tot = total.data();
  const float* al = alpha_.data();
  float* res = res_.data();
  auto push = [&] {
    pass<DfPass::push>(c, kk, ax_.data(), ay_.data(), az_.data());
    const float *ax = ax_.data(), *ay = ay_.data(), *az = az_.data();
#pragma omp parallel for schedule(static, loop_chunk(n))
    for (size_t q = 0; q < n; ++q) {
      vx[q] += ax[q];
      vy[q] += ay[q];
      vz[q] += az[q];
    }
  };
  // The warm start: a share of last step's stiffnesses, applied first.
#pragma omp parallel for schedule(static, loop_chunk(n))
  for (size_t q = 0; q < n; ++q) {
    tot[q] *= c.m.sph.warm_start;
    kk[q] = scale * tot[q];
  }
  push();
  const int most = c.m.sph.max_iterations;
  int it = 0;
  double residual = 0;
  for (;;) {
    pass<DfPass::rate>(c, kk, drho_.data(), nullptr, nullptr);
    // Each particle's error (positive: compressed); where the stiffness is 0, an
    // expansion is no error (water holds no tension).
#pragma omp parallel for schedule(static, loop_chunk(n))
    for (size_t q = 0; q < n; ++q) {
      const float e0 = error(q);
      const float e = tot[q] > 0.0f ? e0 : std::max(e0, 0.0f);
      res[q] = std::abs(e);
      kk[q] = e;
    }
    residual = n ? norm * ordered_sum(res, n) / double(n) : 0.0;
    if ((it >= min_iterations && residual <= tolerance) || it >= most) break;
    ++it;
#pragma omp parallel for schedule(static, loop_chunk(n))
    for (size_t q = 0; q < n; ++q) {
      const float next = std::max(tot[q] + kRelax * gain * kk[q] * al[q], 0.0f);
      kk[q] = scale * (next - tot[q]);
      tot[q] = next;
    }
    push();
  }
  log.record(it, residual, residual <= tolerance);
}

// The loop of Bender & Koschier (2017) begun at its divergence solve: the density
// and alpha at the step's start positions, the divergence solve on the velocities
// the last step ended with, the step's length, the non-pressure accelerations, the
// density solve, the positions.
double DfsphSolver::advance(SolverContext& c) {
  const Model& m = c.m;
  State& s = c.s;
  Particles& p = s.p;
  const size_t n = p.size();
  const SphSettings& sph = m.sph;
  keep_warm_start(p);
  c.neighbors.ensure(c.verlet, s, PointsView{p.x.data(), p.y.data(), p.z.data(), n}, true, {&kv_}, c.scratch);
  save_start(p, c.x0, c.y0, c.z0);
  for (auto* v : {&alpha_, &drho_, &kp_, &res_, &kk_, &mp_, &ax_, &ay_, &az_}) v->resize(n);
  const float rho0 = sph.rest_density, hs = 0.5f * sph.h;
  if (factor_ == 0 && n > 0) {
    double mass = 0;
    for (size_t q = 0; q < n; ++q) mass += p.mass[q];
    const double dx = std::cbrt(mass / double(n) / rho0);
    factor_ = 1.0 / lattice_sum(w_, dx, -1 << 20);
    const double face = boundary_.kernel().volume(static_cast<float>(0.5 * dx));
    if (face > 0) wall_ = std::max(0.0, 1.0 - factor_ * lattice_sum(w_, dx, 0)) / face;
  }
  float* rho = p.density.data();
  float* kp = kp_.data();
  // The density solve's warm start: last step's pressures, as stiffnesses at last
  // step's densities (new particles have none).
#pragma omp parallel for schedule(static, loop_chunk(n))
  for (size_t q = 0; q < n; ++q) {
    kp[q] = rho[q] > 0 ? p.pressure[q] / (rho[q] * rho[q]) : 0.0f;
    mp_[q] = static_cast<float>(factor_) * p.mass[q];
  }
  k_ = {w_.H2, w_.inv_H, w_.c, w_.cgrad, 0.01f * hs * hs, 2.0f * sph.alpha * sph.sound_speed * hs,
        4.0f * sph.kinematic_viscosity};
  {
    StageTimer t(s, Stage::density);
    arrays_.sample(boundary_, p, s.time);
    // Into drho_ first: the pass reads the densities it replaces.
    pass<DfPass::density>(c, kk_.data(), drho_.data(), alpha_.data(), nullptr);
    std::copy(drho_.begin(), drho_.end(), p.density.begin());
  }
  StageTimer t(s, Stage::forces);
  // The divergence solve, on the particles under full support (rho >= rho0; at
  // the free surface the flow may diverge). Its stiffness is kept times the step
  // (the velocity change needs no step).
  // Its residual is the density change over the last step's length.
  const float* dr = drho_.data();
  const double prev_dt = s.dt > 0 ? s.dt : m.integrator.dt;
  solve(
      c, kv_, 1.0f, 1.0f, prev_dt / rho0, 1, sph.divergence_tolerance,
      [&](size_t q) { return rho[q] >= rho0 ? dr[q] : 0.0f; }, divergence_);
  // The step: the CFL condition at the divergence-free velocities; the force
  // condition dt <= (cfl / 2) sqrt(hs / (2 |g|)), under which gravity alone moves a
  // particle at most cfl^2 / 16 of hs (1 % at cfl = 0.4: at twice that step a tank
  // at rest kept sloshing); or the scene's.
  const float speed = max_speed(p);
  double dt = s.dt;
  if (adaptive_step(m)) {
    const double cfl = m.integrator.cfl;
    dt = std::min(cfl * double(hs) / std::max(double(speed), 1e-6),
                  0.5 * cfl * std::sqrt(hs / (2.0 * std::max(double(length(sph.gravity)), 1e-9))));
    if (sph.kinematic_viscosity > 0) dt = std::min(dt, 0.125 * hs * hs / sph.kinematic_viscosity);
    dt = std::clamp(dt, m.integrator.dt_min, m.integrator.dt_max);
  }
  const float fdt = static_cast<float>(dt);
  // The non-pressure accelerations and Manning's stress.
  if (sph.alpha > 0 || sph.kinematic_viscosity > 0) {
    pass<DfPass::viscosity>(c, kk_.data(), ax_.data(), ay_.data(), az_.data(), sph.kinematic_viscosity > 0);
  } else {
    std::fill(ax_.begin(), ax_.end(), sph.gravity.x);
    std::fill(ay_.begin(), ay_.end(), sph.gravity.y);
    std::fill(az_.begin(), az_.end(), sph.gravity.z);
  }
  const BedFriction bed(m);
  if (bed.on()) depth_.build(p, arrays_, sph.h);
  {
    float *vx = p.vx.data(), *vy = p.vy.data(), *vz = p.vz.data();
    const float *ax = ax_.data(), *ay = ay_.data(), *az = az_.data();
#pragma omp parallel for schedule(static, loop_chunk(n))
    for (size_t q = 0; q < n; ++q) {
      float ux = vx[q] + fdt * ax[q], uy = vy[q] + fdt * ay[q], uz = vz[q] + fdt * az[q];
      if (bed.on()) {
        const float d = std::max(depth_.at(p.x[q], p.y[q]) * arrays_.bnz[q], 0.25f * p.radius[q]);
        const float fric = bed.fric(p.x[q], p.y[q]);
        if (fric > 0) manning_drag(fric, fdt, d, arrays_.bnx[q], arrays_.bny[q], arrays_.bnz[q], ux, uy, uz);
      }
      vx[q] = ux;
      vy[q] = uy;
      vz[q] = uz;
    }
  }
  // The density solve: the predicted density rho + dt D rho against rho0.
  solve(
      c, kp_, 1.0f / (fdt * fdt), fdt, 1.0 / rho0, 2, sph.density_tolerance,
      [&](size_t q) { return rho[q] + fdt * dr[q] - rho0; }, density_);
  StageTimer ti(s, Stage::integrate);
  float *x = p.x.data(), *y = p.y.data(), *z = p.z.data();
  const float *vx = p.vx.data(), *vy = p.vy.data(), *vz = p.vz.data();
  double err_sum = 0;
  float err_max = 0;
#pragma omp parallel for schedule(static, loop_chunk(n)) reduction(+ : err_sum) reduction(max : err_max)
  for (size_t q = 0; q < n; ++q) {
    x[q] += fdt * vx[q];
    y[q] += fdt * vy[q];
    z[q] += fdt * vz[q];
    p.pressure[q] = kp[q] * rho[q] * rho[q];
    const float err = std::max(rho[q] / rho0 - 1.0f, 0.0f);
    err_sum += err;
    err_max = std::max(err_max, err);
  }
  ids_.assign(p.id.begin(), p.id.end());
  s.dt = dt;
  log_.record(dt, speed / std::max(sph.sound_speed, 1e-6f), n > 0 ? err_sum / static_cast<double>(n) : 0.0, err_max,
              sph.sound_speed);
  return dt;
}

}  // namespace

std::unique_ptr<Solver> make_dfsph_solver(const Model& m) { return std::make_unique<DfsphSolver>(m); }

}  // namespace rivulet
