// The divergence-free model: the density of water at rest, a pool that settles
// to hydrostatic pressure, warm starts, results that do not depend on the thread
// count, and the scene keys.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <string>

#include "rivulet/scene.h"
#include "rivulet/sim.h"
#include "test_support.h"

namespace rivulet {
namespace {

// A closed box 1 x 0.5 m, kernel support 0.1 m (spacing 0.05 m).
std::string box_scene(const std::string& extra = "") {
  return "name = \"box\"\n[terrain]\ngenerator = \"plane\"\nsize = [1, 0.5]\ncells = [2, 2]\nslope = 0\n"
         "[boundary]\nedges = \"closed\"\n[sph]\nmodel = \"dfsph\"\nh = 0.1\nexpected_speed = 2\n" +
         extra;
}

// Water on the lattice of spacing 0.05 m over the box's floor, `layers` deep, from
// x = 0 to `width` (m).
void fill_box(const Model& m, State& s, int layers, double width) {
  const float dx = 0.05f, rad = 0.5f * dx, mass = 1000 * particle_volume(rad);
  const int ni = static_cast<int>(width / dx + 1e-6), nj = static_cast<int>(0.5 / dx + 1e-6);
  for (int j = 0; j < nj; ++j)
    for (int i = 0; i < ni; ++i)
      for (int k = 0; k < layers; ++k) {
        s.p.push({static_cast<float>(m.terrain.x0() + (i + 0.5) * dx), static_cast<float>(m.terrain.y0() + (j + 0.5) * dx),
                  (k + 0.5f) * dx},
                 {0, 0, 0}, rad, mass, s.next_id++);
        s.p.density.back() = 1000;
      }
}

std::map<std::string, double> stats_of(const Workspace& w) {
  std::map<std::string, double> m;
  for (const auto& [k, v] : w.solver->stats()) m[k] = v;
  return m;
}

// The summation density of a lattice at rest, with the walls' kernel integral, is
// rho0 within 0.5 % in the bulk and on a face (the lattice's own bias and the face's
// calibrated away), and at most 4 % over it in the corners.
TEST(Dfsph, LatticeAtRestHasTheRestDensity) {
  const Model m = test::model_from(box_scene("gravity = [0, 0, 0]\n"));
  State s = make_state(m);
  fill_box(m, s, 8, 1.0);
  Workspace w;
  step(m, s, w);
  double worst = 0, bulk = 0, face = 0;
  for (size_t q = 0; q < s.p.size(); ++q) {
    const double e = s.p.density[q] / 1000.0 - 1;
    worst = std::max(worst, e);
    const double x = s.p.x[q] - m.terrain.x0(), y = s.p.y[q] - m.terrain.y0(), z = s.p.z[q];
    const bool inside = x > 0.1 && x < 0.9 && y > 0.1 && y < 0.4;
    if (inside && z > 0.1 && z < 0.3) bulk = std::max(bulk, std::abs(e));
    if (inside && z < 0.05) face = std::max(face, std::abs(e));  // the floor's layer
  }
  EXPECT_LT(worst, 0.04);  // the corners, where the walls' integrals overlap
  EXPECT_LT(bulk, 0.005);
  EXPECT_LT(face, 0.005);
}

// Water 10 layers deep in a box 0.5 m wide starts on the lattice at rest and settles:
// within 15 s its RMS speed is under 0.1 % of sqrt(g D) and its mean compression
// under the solve's tolerance, every step's solve converged, at steps of about 0.01
// s (the force condition; wcsph's are 20 times shorter).
TEST(Dfsph, PoolSettles) {
  const Model m = test::model_from(box_scene().replace(box_scene().find("size = [1, 0.5]"), 15, "size = [0.5, 0.5]"));
  State s = make_state(m);
  fill_box(m, s, 10, 0.5);
  Workspace w;
  while (s.time < 15) step(m, s, w);
  double v2 = 0;
  for (size_t q = 0; q < s.p.size(); ++q) v2 += s.p.vx[q] * s.p.vx[q] + s.p.vy[q] * s.p.vy[q] + s.p.vz[q] * s.p.vz[q];
  EXPECT_EQ(s.p.size(), 1000u);
  EXPECT_LT(std::sqrt(v2 / double(s.p.size())), 0.001 * std::sqrt(9.81 * 0.5));
  const auto st = stats_of(w);
  EXPECT_EQ(st.at("pressure_unconverged_steps"), 0);
  EXPECT_EQ(st.at("divergence_unconverged_steps"), 0);
  EXPECT_LE(st.at("pressure_residual"), 5e-4);
  EXPECT_GT(st.at("pressure_iterations_mean"), 1.9);  // at least the two the solve always takes
  EXPECT_GT(st.at("dt_mean"), 0.009);
  // The pressure grows with depth (the bottom layer against the top).
  double top = 0, bottom = 0;
  int nt = 0, nb = 0;
  for (size_t q = 0; q < s.p.size(); ++q) {
    if (s.p.z[q] < 0.05) bottom += s.p.pressure[q], ++nb;
    if (s.p.z[q] > 0.4) top += s.p.pressure[q], ++nt;
  }
  ASSERT_GT(nb, 0);
  ASSERT_GT(nt, 0);
  EXPECT_GT(bottom / nb, 3000.0);  // rho g d is 4,660 Pa at the bottom layer's centre
  EXPECT_LT(top / nt, 1000.0);
}

// A collapse at one and two threads: the same particles and iterations, bit for
// bit (the residuals that stop the solves are summed in fixed blocks).
TEST(Dfsph, ResultsDoNotDependOnTheThreadCount) {
  auto run = [](int threads) {
    test::ThreadScope scope(threads);
    const Model m = test::model_from(box_scene("manning = 0.02\n"));
    State s = make_state(m);
    fill_box(m, s, 12, 0.3);
    Workspace w;
    for (int q = 0; q < 60; ++q) step(m, s, w);
    return std::make_pair(std::move(s), stats_of(w));
  };
  const auto [a, sa] = run(1);
  const auto [b, sb] = run(2);
  EXPECT_EQ(a.time, b.time);
  EXPECT_EQ(sa.at("pressure_iterations_mean"), sb.at("pressure_iterations_mean"));
  test::expect_same_particles(a.p, b.p);
}

// The warm start pays: a settled pool's steps take fewer pressure iterations with
// it than from zero.
TEST(Dfsph, WarmStartCutsIterations) {
  auto iterations = [](const char* warm) {
    const Model m = test::model_from(box_scene(), {std::string("sph.warm_start=") + warm});
    State s = make_state(m);
    fill_box(m, s, 6, 0.5);
    Workspace w;
    while (s.time < 3) step(m, s, w);
    const double before = stats_of(w).at("pressure_iterations_mean"), steps = stats_of(w).at("steps");
    for (int q = 0; q < 50; ++q) step(m, s, w);
    const auto st = stats_of(w);
    return (st.at("pressure_iterations_mean") * st.at("steps") - before * steps) / (st.at("steps") - steps);
  };
  const double warm = iterations("0.5"), cold = iterations("0");
  EXPECT_LT(warm, 0.8 * cold) << warm << " " << cold;
}

// A reservoir whose lattice does not fit its dam (the wall's face 0.013 m from the
// first row, against the 0.025 m of half a spacing) starts with a push off the wall;
// sph.settle lets it come to rest first: the first step's kinetic energy is a small
// share of the unsettled start's, the run begins at t = 0 at rest, and nothing is lost.
TEST(Dfsph, SettledReservoirStartsAtRest) {
  const std::string scene = box_scene(
      "[[dams]]\nline = [[0.0, 0.238], [1.0, 0.238]]\ncrest = 0.3\nthickness = 0.05\nwater_level = 0.2\n"
      "reservoir = [0.5, 0.1]\nradius = 0.025\n");
  auto first_step = [&](double settle, State& s) {
    const Model m = test::model_from(scene, {"sph.settle=" + std::to_string(settle)});
    s = make_state(m);
    EXPECT_EQ(s.time, 0.0);
    EXPECT_EQ(s.steps, 0);
    for (size_t k = 0; k < s.p.size(); ++k) EXPECT_EQ(s.p.vx[k] * s.p.vx[k] + s.p.vy[k] * s.p.vy[k] + s.p.vz[k] * s.p.vz[k], 0.0f);
    Workspace w;
    step(m, s, w);
    return diagnose(m, s).kinetic_energy;
  };
  State raw, settled;
  const double ke_raw = first_step(0, raw), ke_settled = first_step(1.0, settled);
  EXPECT_GT(ke_raw, 0);
  EXPECT_LT(ke_settled, 0.05 * ke_raw) << ke_settled << " J settled against " << ke_raw << " J";
  EXPECT_GT(settled.settle_steps, 10);
  EXPECT_EQ(settled.p.size(), raw.p.size());
  EXPECT_EQ(settled.counters.emitted, settled.p.size() + settled.counters.left_domain + settled.counters.absorbed);
  // The paper's model starts as filled: the key is refused there.
  try {
    test::model_from(scene, {"sph.model=\"paper\"", "sph.settle=1"});
    FAIL() << "sph.settle accepted for the paper's model";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("sph.settle"), std::string::npos) << e.what();
  }
}

// The model's keys: accepted, resolved, refused with the key named.
TEST(Dfsph, SceneKeys) {
  const Model m = test::model_from(box_scene());
  EXPECT_EQ(m.sph.model, SphModel::dfsph);
  EXPECT_STREQ(sph_model_name(m.sph.model), "dfsph");
  EXPECT_FALSE(m.collision.particles);  // the fluid models' defaults
  EXPECT_TRUE(adaptive_step(m));
  EXPECT_FLOAT_EQ(m.sph.density_tolerance, 5e-4f);
  // A fixed step is kept (no speed of sound bounds it).
  const Model fixed = test::model_from(box_scene("[sim]\ndt = 0.01\n"));
  EXPECT_FALSE(adaptive_step(fixed));
  for (const char* bad : {"sph.density_tolerance=0", "sph.divergence_tolerance=1", "sph.max_iterations=0"}) {
    try {
      test::model_from(box_scene(), {bad});
      FAIL() << bad << " was accepted";
    } catch (const std::exception& e) {
      const std::string key = std::string(bad).substr(0, std::string(bad).find('='));
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace rivulet
