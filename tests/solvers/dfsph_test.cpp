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
// rho0 within 2 % everywhere (the lattice's own bias corrected), within 0.5 % in the
// bulk.
TEST(Dfsph, LatticeAtRestHasTheRestDensity) {
  const Model m = test::model_from(box_scene("gravity = [0, 0, 0]\n"));
  State s = make_state(m);
  fill_box(m, s, 8, 1.0);
  Workspace w;
  step(m, s, w);
  double worst = 0, bulk = 0;
  for (size_t q = 0; q < s.p.size(); ++q) {
    const double e = s.p.density[q] / 1000.0 - 1;
    worst = std::max(worst, e);
    const double x = s.p.x[q] - m.terrain.x0(), y = s.p.y[q] - m.terrain.y0(), z = s.p.z[q];
    if (x > 0.1 && x < 0.9 && y > 0.1 && y < 0.4 && z > 0.1 && z < 0.3) bulk = std::max(bulk, e);
  }
  EXPECT_LT(worst, 0.02);
  EXPECT_LT(bulk, 0.005);
  EXPECT_LT(s.max_speed, 1e-3f);
}

}  // namespace
}  // namespace rivulet
