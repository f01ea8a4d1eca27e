// The paper's SPH (Müller et al. 2003 as Kipfer & Westermann use it): density by
// poly6, pressure by the spiky gradient with p = k (rho - rho0), viscosity by its
// Laplacian kernel, integrated by symplectic Euler, explicit midpoint RK2 (the
// paper's) or embedded Bogacki-Shampine RK3(2).
#include <algorithm>
#include <cmath>

#include "rivulet/solver.h"
#include "rivulet/sph.h"
#include "solvers/fluid.h"

namespace rivulet {

namespace {

class PaperSolver final : public Solver {
 public:
  explicit PaperSolver(Integrator scheme) : scheme_(scheme) {}
  const char* name() const override { return "paper"; }
  double advance(SolverContext& c) override {
    switch (scheme_) {
      case Integrator::euler: euler(c, static_cast<float>(c.s.dt)); break;
      case Integrator::rk2: rk2(c, static_cast<float>(c.s.dt)); break;
      case Integrator::rk32: return rk32(c);
    }
    return c.s.dt;
  }
  size_t bytes() const override {
    auto b = [](const std::vector<float>& v) { return v.capacity() * sizeof(float); };
    size_t t = 0;
    for (const auto* v : {&xs_, &ys_, &zs_, &vxs_, &vys_, &vzs_, &ax_, &ay_, &az_}) t += b(*v);
    for (const auto* k : {&k1_, &k2_, &k3_, &k4_})
      for (const auto& v : *k) t += b(v);
    return t;
  }

 private:
  void evaluate(SolverContext& c, KinematicView kin, bool own);
  void euler(SolverContext& c, float dt);
  void rk2(SolverContext& c, float dt);
  double rk32(SolverContext& c);
  template <bool kAtStart>
  void rk2_advance(SolverContext& c, float span);
  void rk32_stage(SolverContext& c, double dt, std::initializer_list<std::pair<double, std::vector<float>*>> terms);
  void rk32_eval(SolverContext& c, std::vector<float>* k);
  double rk32_error(SolverContext& c, double dt);

  Integrator scheme_;
  std::vector<float> xs_, ys_, zs_, vxs_, vys_, vzs_;  // rk32: stage state; rk2: start velocities in vxs_ ..
  std::vector<float> ax_, ay_, az_;                    // acceleration of the last evaluation
  std::vector<float> k1_[6], k2_[6], k3_[6], k4_[6];   // rk32 stage derivatives
};

// The SPH acceleration at the given state into ax_, ay_, az_. own: kin is the
// particles' own arrays (a rebuild may then reorder them, with the start state).
void PaperSolver::evaluate(SolverContext& c, KinematicView kin, bool own) {
  State& s = c.s;
  const size_t n = s.p.size();
  for (auto* v : {&ax_, &ay_, &az_}) v->resize(n);
  c.neighbors.ensure(c.verlet, s, PointsView{kin.x, kin.y, kin.z, n}, own,
                     {&c.x0, &c.y0, &c.z0, &vxs_, &vys_, &vzs_}, c.scratch);
  const Neighborhood& hood = c.neighbors.hood();
  {
    StageTimer t(s, Stage::density);
    compute_density(c.m.sph, kin, s.p.mass.data(), hood, c.scratch, s.p.density.data(), s.p.pressure.data());
  }
  StageTimer t(s, Stage::forces);
  compute_accelerations(c.m.sph, kin, s.p.mass.data(), s.p.density.data(), s.p.pressure.data(), hood, c.scratch,
                        ax_.data(), ay_.data(), az_.data());
}

void PaperSolver::euler(SolverContext& c, float dt) {
  Particles& p = c.s.p;
  const size_t n = p.size();
  save_start(c.s.p, c.x0, c.y0, c.z0);
  evaluate(c, view_of(p), true);
  StageTimer t(c.s, Stage::integrate);
#pragma omp parallel for schedule(static, loop_chunk(n))
  for (size_t k = 0; k < n; ++k) {
    p.vx[k] += dt * ax_[k];
    p.vy[k] += dt * ay_[k];
    p.vz[k] += dt * az_[k];
    p.x[k] += dt * p.vx[k];
    p.y[k] += dt * p.vy[k];
    p.z[k] += dt * p.vz[k];
  }
}

// One RK2 update from the start state (x0 .. z0, vxs_ .. vzs_) over `span`:
// positions advance at the start velocities (kAtStart) or the particles' current ones
// (each read before it is overwritten), velocities at the last evaluation's
// accelerations.
template <bool kAtStart>
void PaperSolver::rk2_advance(SolverContext& c, float span) {
  Particles& p = c.s.p;
  const size_t n = p.size();
  float *x = p.x.data(), *y = p.y.data(), *z = p.z.data(), *vx = p.vx.data(), *vy = p.vy.data(), *vz = p.vz.data();
  const float *x0 = c.x0.data(), *y0 = c.y0.data(), *z0 = c.z0.data(), *vx0 = vxs_.data(), *vy0 = vys_.data(),
              *vz0 = vzs_.data(), *ax = ax_.data(), *ay = ay_.data(), *az = az_.data();
#pragma omp parallel for schedule(static, loop_chunk(n))
  for (size_t k = 0; k < n; ++k) {
    x[k] = x0[k] + span * (kAtStart ? vx0[k] : vx[k]);
    y[k] = y0[k] + span * (kAtStart ? vy0[k] : vy[k]);
    z[k] = z0[k] + span * (kAtStart ? vz0[k] : vz[k]);
    vx[k] = vx0[k] + span * ax[k];
    vy[k] = vy0[k] + span * ay[k];
    vz[k] = vz0[k] + span * az[k];
  }
}

// Explicit midpoint RK2: k1 = f(y); y_mid = y + dt/2 k1; y' = y + dt f(y_mid). The
// start state moves out of the particles (positions to x0 .. z0, velocities to
// vxs_ .. vzs_) by swapping storage, and the midpoint state is written into the
// particles' arrays: one pass that reads 9 arrays and writes 6, and no stage copies.
void PaperSolver::rk2(SolverContext& c, float dt) {
  Particles& p = c.s.p;
  const size_t n = p.size();
  evaluate(c, view_of(p), true);
  {
    StageTimer t(c.s, Stage::integrate);
    for (auto* v : {&c.x0, &c.y0, &c.z0, &vxs_, &vys_, &vzs_}) v->resize(n);
    std::swap(p.x, c.x0);
    std::swap(p.y, c.y0);
    std::swap(p.z, c.z0);
    std::swap(p.vx, vxs_);
    std::swap(p.vy, vys_);
    std::swap(p.vz, vzs_);
    rk2_advance<true>(c, 0.5f * dt);  // to the midpoint, at the start velocities
  }
  evaluate(c, view_of(p), true);
  StageTimer t(c.s, Stage::integrate);
  rk2_advance<false>(c, dt);  // the whole step, at the midpoint's velocities and accelerations
}

// Stage state y + dt * sum_q c_q k_q, written to the stage arrays.
void PaperSolver::rk32_stage(SolverContext& c, double dt,
                             std::initializer_list<std::pair<double, std::vector<float>*>> terms) {
  StageTimer t(c.s, Stage::integrate);
  const Particles& p = c.s.p;
  const size_t n = p.size();
  std::vector<float>* out[6] = {&xs_, &ys_, &zs_, &vxs_, &vys_, &vzs_};
  const std::vector<float>* base[6] = {&p.x, &p.y, &p.z, &p.vx, &p.vy, &p.vz};
  for (int q = 0; q < 6; ++q) {
    float* o = out[q]->data();
    const float* b = base[q]->data();
#pragma omp parallel for schedule(static, loop_chunk(n))
    for (size_t k = 0; k < n; ++k) {
      double acc = 0;
      for (const auto& [coef, kk] : terms) acc += coef * kk[q][k];
      o[k] = static_cast<float>(b[k] + dt * acc);
    }
  }
}

// The derivative at the stage state into k: velocities and accelerations.
void PaperSolver::rk32_eval(SolverContext& c, std::vector<float>* k) {
  evaluate(c, {xs_.data(), ys_.data(), zs_.data(), vxs_.data(), vys_.data(), vzs_.data()}, false);
  k[0] = vxs_;
  k[1] = vys_;
  k[2] = vzs_;
  k[3] = ax_;
  k[4] = ay_;
  k[5] = az_;
}

// Embedded error |y3 - y2| in position, largest over the particles (m), with
// y2 = y + dt (7/24 k1 + 1/4 k2 + 1/3 k3 + 1/8 k4).
double PaperSolver::rk32_error(SolverContext& c, double dt) {
  StageTimer t(c.s, Stage::integrate);
  const size_t n = c.s.p.size();
  const double e1 = 2.0 / 9 - 7.0 / 24, e2 = 1.0 / 3 - 1.0 / 4, e3 = 4.0 / 9 - 1.0 / 3, e4 = -1.0 / 8;
  double err = 0;
#pragma omp parallel for reduction(max : err) schedule(static, loop_chunk(n))
  for (size_t k = 0; k < n; ++k) {
    double q = 0;
    for (int d = 0; d < 3; ++d) {
      const double v = dt * (e1 * k1_[d][k] + e2 * k2_[d][k] + e3 * k3_[d][k] + e4 * k4_[d][k]);
      q += v * v;
    }
    err = std::max(err, std::sqrt(q));
  }
  return err;
}

// Bogacki-Shampine 3(2) with step control on the position error. Returns the step
// taken (s); s.dt becomes the proposal for the next step.
double PaperSolver::rk32(SolverContext& c) {
  State& s = c.s;
  Particles& p = s.p;
  const size_t n = p.size();
  const IntegratorSettings& is = c.m.integrator;
  save_start(c.s.p, c.x0, c.y0, c.z0);
  for (auto* arr : {&k1_, &k2_, &k3_, &k4_})
    for (auto& v : *arr) v.resize(n);
  for (auto* v : {&xs_, &ys_, &zs_, &vxs_, &vys_, &vzs_}) v->resize(n);
  for (;;) {
    const double dt = s.dt;
    rk32_stage(c, 0.0, {});
    rk32_eval(c, k1_);
    rk32_stage(c, dt, {{0.5, k1_}});
    rk32_eval(c, k2_);
    rk32_stage(c, dt, {{0.75, k2_}});
    rk32_eval(c, k3_);
    rk32_stage(c, dt, {{2.0 / 9, k1_}, {1.0 / 3, k2_}, {4.0 / 9, k3_}});
    rk32_eval(c, k4_);  // xs_ .. now hold the third-order solution
    const double err = rk32_error(c, dt);
    const double ratio = err > 0 ? is.tolerance / err : 1e9;
    const double grow = std::clamp(0.9 * std::cbrt(ratio), 0.2, 2.0);
    if (err <= is.tolerance || dt <= is.dt_min * (1 + 1e-12)) {
      p.x = xs_;
      p.y = ys_;
      p.z = zs_;
      p.vx = vxs_;
      p.vy = vys_;
      p.vz = vzs_;
      s.dt = std::clamp(dt * grow, is.dt_min, is.dt_max);
      return dt;
    }
    ++s.counters.rejected_steps;
    s.dt = std::clamp(dt * grow, is.dt_min, is.dt_max);
  }
}

}  // namespace

std::unique_ptr<Solver> make_solver(const Model& m) {
  switch (m.sph.model) {
    case SphModel::wcsph: return make_wcsph_solver(m);
    case SphModel::dfsph: return make_dfsph_solver(m);
    case SphModel::paper: break;
  }
  return std::make_unique<PaperSolver>(m.integrator.scheme);
}

}  // namespace rivulet
