// Convergence order of the integrators of step(): one particle under gravity and
// wind drag, a = g + c (w - v), against the analytic solution
//   v(t) = u + (v0 - u) e^{-ct},  x(t) = x0 + u t + (v0 - u) (1 - e^{-ct}) / c,  u = w + g / c.
// A lone particle has no SPH neighbours, so pressure and viscosity add nothing.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "test_support.h"
#include "rivulet/core.h"
#include "rivulet/model.h"
#include "rivulet/sim.h"
#include "rivulet/state.h"
#include "rivulet/terrain.h"

using namespace rivulet;

namespace {

constexpr double kC = 3.0;  // drag rate (1/s)
const Vec3 kWind{6.0f, -4.0f, 1.0f};
const Vec3 kGravity{0.0f, 0.0f, -9.81f};
const Vec3 kV0{-5.0f, 2.0f, 12.0f};

// Runs the parallel loops on one thread for the scope: one particle would spend
// its time in thread barriers on a loaded machine.
struct OneThread : test::ThreadScope {
  OneThread() : test::ThreadScope(1) {}
};

// Flat terrain 1 km below the particle, 4 km across: no contact, never leaves.
Model drag_model(Integrator scheme, double dt) {
  Model m;
  m.terrain = Heightfield(2, 2, 4000.0, 4000.0, -2000.0, -2000.0, std::vector<float>(4, -1000.0f));
  m.sph.gravity = kGravity;
  m.sph.wind = kWind;
  m.sph.wind_drag = static_cast<float>(kC);
  m.integrator.scheme = scheme;
  m.integrator.dt = dt;
  if (scheme == Integrator::rk32) {
    // Fixed steps: dt_min = dt_max = dt clamps every proposal to dt, and a step at
    // dt_min is always accepted.
    m.integrator.dt_min = dt;
    m.integrator.dt_max = dt;
    m.integrator.tolerance = 1e-12;
  }
  return m;
}

struct Exact {
  double v[3], x[3];
};
Exact exact(double t) {
  const double g[3] = {kGravity.x, kGravity.y, kGravity.z}, w[3] = {kWind.x, kWind.y, kWind.z},
               v0[3] = {kV0.x, kV0.y, kV0.z};
  Exact e{};
  const double decay = std::exp(-kC * t);
  for (int c = 0; c < 3; ++c) {
    const double u = w[c] + g[c] / kC;
    e.v[c] = u + (v0[c] - u) * decay;
    e.x[c] = u * t + (v0[c] - u) * (1 - decay) / kC;
  }
  return e;
}

struct Result {
  double verr = 0, xerr = 0, time = 0;
  int64_t steps = 0;
  uint64_t rejected = 0;
};

// Runs until time T (fixed steps land on T exactly: dt is a power of two) and
// returns the velocity and position errors against the exact solution at the
// time reached.
Result run(const Model& m, double T) {
  OneThread one_thread;
  State s = make_state(m);
  Workspace w;
  s.p.push({0, 0, 0}, kV0, 0.25f, m.sph.rest_density * particle_volume(0.25f), s.next_id++);
  s.p.density.back() = m.sph.rest_density;
  s.counters.emitted = 1;
  while (s.time < T - 1e-12) {
    step(m, s, w);
    if (s.p.size() != 1) {
      ADD_FAILURE() << "the particle was removed at t = " << s.time;
      return {};
    }
  }
  const Exact e = exact(s.time);
  const double v[3] = {s.p.vx[0], s.p.vy[0], s.p.vz[0]}, x[3] = {s.p.x[0], s.p.y[0], s.p.z[0]};
  Result r;
  for (int c = 0; c < 3; ++c) {
    r.verr += (v[c] - e.v[c]) * (v[c] - e.v[c]);
    r.xerr += (x[c] - e.x[c]) * (x[c] - e.x[c]);
  }
  r.verr = std::sqrt(r.verr);
  r.xerr = std::sqrt(r.xerr);
  r.time = s.time;
  r.steps = s.steps;
  r.rejected = s.counters.rejected_steps;
  EXPECT_EQ(s.counters.terrain_tests + s.counters.terrain_skipped, uint64_t(s.steps));
  return r;
}

// Errors at dt, dt/2, dt/4 and the observed orders log2(e(dt)/e(dt/2)).
void check_order(Integrator scheme, double dt, double lo, double hi, const char* name) {
  const double T = 1.0;
  Result r[3];
  for (int q = 0; q < 3; ++q) {
    const double h = dt / (1 << q);
    r[q] = run(drag_model(scheme, h), T);
    ASSERT_EQ(r[q].time, T) << name;
    ASSERT_EQ(r[q].steps, static_cast<int64_t>(std::llround(T / h))) << name;
    EXPECT_EQ(r[q].rejected, 0u) << name;
    testing::Test::RecordProperty(std::string(name) + "_verr_" + std::to_string(q), std::to_string(r[q].verr));
    testing::Test::RecordProperty(std::string(name) + "_xerr_" + std::to_string(q), std::to_string(r[q].xerr));
  }
  for (int q = 0; q < 2; ++q) {
    const double pv = std::log2(r[q].verr / r[q + 1].verr);
    const double px = std::log2(r[q].xerr / r[q + 1].xerr);
    EXPECT_GE(pv, lo) << name << " velocity order, dt " << dt / (1 << q) << ": errors "
                      << r[q].verr << " -> " << r[q + 1].verr;
    EXPECT_LE(pv, hi) << name << " velocity order, dt " << dt / (1 << q) << ": errors "
                      << r[q].verr << " -> " << r[q + 1].verr;
    EXPECT_GE(px, lo) << name << " position order, dt " << dt / (1 << q) << ": errors "
                      << r[q].xerr << " -> " << r[q + 1].xerr;
    EXPECT_LE(px, hi) << name << " position order, dt " << dt / (1 << q) << ": errors "
                      << r[q].xerr << " -> " << r[q + 1].xerr;
    const std::string key = std::string(name) + "_order_" + std::to_string(q);
    testing::Test::RecordProperty(key + "_v", std::to_string(pv));
    testing::Test::RecordProperty(key + "_x", std::to_string(px));
  }
  // Errors well above float rounding, so the orders measure truncation error.
  EXPECT_GT(r[2].verr, 1e-4) << name;
}

}  // namespace

TEST(IntegratorOrder, ExactSolutionSanity) {
  // The analytic solution satisfies v' = g + c (w - v) and x' = v.
  const double t = 0.37, h = 1e-5;
  const Exact a = exact(t - h), b = exact(t + h), e = exact(t);
  const double g[3] = {kGravity.x, kGravity.y, kGravity.z}, w[3] = {kWind.x, kWind.y, kWind.z};
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR((b.v[c] - a.v[c]) / (2 * h), g[c] + kC * (w[c] - e.v[c]), 1e-6);
    EXPECT_NEAR((b.x[c] - a.x[c]) / (2 * h), e.v[c], 1e-6);
  }
}

TEST(IntegratorOrder, SymplecticEulerIsFirstOrder) {
  check_order(Integrator::euler, 1.0 / 32, 0.85, 1.15, "euler");
}

TEST(IntegratorOrder, MidpointRk2IsSecondOrder) {
  check_order(Integrator::rk2, 1.0 / 16, 1.8, 2.3, "rk2");
}

TEST(IntegratorOrder, BogackiShampineWithFixedStepsIsThirdOrder) {
  check_order(Integrator::rk32, 1.0 / 8, 2.7, 3.4, "rk32");
}

TEST(IntegratorOrder, AdaptiveRk32TighterToleranceIsMoreAccurate) {
  // Adaptive: dt_min 1e-5 s, dt_max 0.25 s; the first step (0.25 s) is far too large
  // for a tight tolerance, so it is rejected and retried smaller.
  auto adaptive = [](double tol) {
    Model m = drag_model(Integrator::rk2, 0.25);
    m.integrator.scheme = Integrator::rk32;
    m.integrator.dt_min = 1e-5;
    m.integrator.dt_max = 0.25;
    m.integrator.tolerance = tol;
    return run(m, 1.5);
  };
  const Result loose = adaptive(1e-2), tight = adaptive(1e-6);
  EXPECT_LT(tight.xerr, 0.1 * loose.xerr) << "loose " << loose.xerr << " tight " << tight.xerr;
  EXPECT_LT(tight.verr, 0.1 * loose.verr) << "loose " << loose.verr << " tight " << tight.verr;
  EXPECT_GT(tight.steps, 3 * loose.steps);
  EXPECT_GT(tight.rejected, 0u) << "the 0.25 s first step breaks a 1e-6 m tolerance";
  EXPECT_LE(loose.rejected, tight.rejected);
  // The global position error stays within a modest multiple of the local tolerance
  // summed over the steps.
  EXPECT_LT(tight.xerr, 1e-6 * tight.steps * 10 + 1e-5);
  RecordProperty("loose_xerr", std::to_string(loose.xerr));
  RecordProperty("tight_xerr", std::to_string(tight.xerr));
  RecordProperty("loose_steps", static_cast<int>(loose.steps));
  RecordProperty("tight_steps", static_cast<int>(tight.steps));
  RecordProperty("tight_rejected", static_cast<int>(tight.rejected));
}
