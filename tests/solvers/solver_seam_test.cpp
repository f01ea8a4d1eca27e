// The solver seam: the step runs whatever Solver the workspace holds between its own
// stages, lends it the neighbourhood, and reads the start positions it leaves.
#include <gtest/gtest.h>

#include <cmath>

#include "rivulet/sim.h"
#include "rivulet/solver.h"
#include "rivulet/summary.h"
#include "test_support.h"

using namespace rivulet;

namespace {

// Ballistic motion by symplectic Euler, no forces between particles; it counts its
// calls and the neighbours the neighbourhood gives it.
class BallisticSolver final : public Solver {
 public:
  int calls = 0;
  size_t hood_points = 0;
  const char* name() const override { return "ballistic"; }
  size_t bytes() const override { return 0; }
  std::vector<std::pair<std::string, double>> stats() const override { return {{"calls", double(calls)}}; }
  double advance(SolverContext& c) override {
    ++calls;
    Particles& p = c.s.p;
    const size_t n = p.size();
    c.neighbors.ensure(c.verlet, c.s, {p.x.data(), p.y.data(), p.z.data(), n}, true, {}, c.scratch);
    hood_points = c.neighbors.hood().size();
    c.x0 = p.x;
    c.y0 = p.y;
    c.z0 = p.z;
    const float dt = static_cast<float>(c.s.dt), g = c.m.sph.gravity.z;
    for (size_t k = 0; k < n; ++k) {
      p.vz[k] += dt * g;
      p.x[k] += dt * p.vx[k];
      p.y[k] += dt * p.vy[k];
      p.z[k] += dt * p.vz[k];
    }
    return c.s.dt;
  }
};

const char* kHigh = R"(
name = "high"
[terrain]
generator = "plane"
size = [20.0, 20.0]
cells = [21, 21]
slope = 0.0
[sim]
dt = 0.01
[sph]
h = 1.0
[collision]
particles = false
[[springs]]
position = [10.0, 10.0]
above_terrain = 50.0
rate = 0.0
max_particles = 0
)";

}  // namespace

TEST(SolverSeam, TheStepRunsTheWorkspacesSolver) {
  const Model m = test::model_from(kHigh);
  State s = make_state(m);
  // Three particles 50 m up, moving sideways; far from the terrain and the edges.
  for (uint32_t k = 0; k < 3; ++k)
    s.p.push({8.0f + k, 10.0f, 50.0f}, {1.0f, 0.0f, 0.0f}, 0.1f, 1.0f, s.next_id++);
  Workspace w;
  auto solver = std::make_unique<BallisticSolver>();
  BallisticSolver* b = solver.get();
  w.solver = std::move(solver);
  const int steps = 25;
  for (int q = 0; q < steps; ++q) step(m, s, w);
  EXPECT_EQ(b->calls, steps);
  EXPECT_EQ(b->hood_points, 3u);  // the neighbourhood was prepared for the particles
  ASSERT_EQ(s.p.size(), 3u);
  // Symplectic Euler from rest in z: z_n = z_0 + g dt^2 n (n + 1) / 2.
  const double dt = m.integrator.dt, g = m.sph.gravity.z;
  const double z = 50.0 + g * dt * dt * steps * (steps + 1) / 2.0;
  for (size_t k = 0; k < 3; ++k) {
    EXPECT_NEAR(s.p.z[k], z, 1e-3);
    EXPECT_NEAR(s.p.vx[k], 1.0f, 1e-6f);
  }
  EXPECT_NEAR(s.time, steps * dt, 1e-12);
}

TEST(SolverSeam, ThePapersModelIsTheDefaultAndReportsItself) {
  const Model m = test::model_from(kHigh);
  const std::unique_ptr<Solver> solver = make_solver(m);
  EXPECT_STREQ(solver->name(), "paper");
  EXPECT_TRUE(solver->stats().empty());
  RunSummary r;
  r.solver = "ballistic";
  r.solver_stats = {{"calls", 7}};
  const std::string j = summary_json(r);
  EXPECT_NE(j.find("\"solver\": {\n    \"model\": \"ballistic\",\n    \"calls\": 7.0"), std::string::npos) << j;
}
