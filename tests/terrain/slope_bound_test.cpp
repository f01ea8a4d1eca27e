// The local Lipschitz bound of the height field: it must hold (no pair of points in
// the rectangle has a steeper height difference), and it must be local (gentle
// ground far from a cliff gets a small bound), which is what makes frozen
// particles and the early out of first_contact pay off.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "rivulet/collide.h"
#include "rivulet/model.h"
#include "rivulet/state.h"
#include "rivulet/terrain.h"

namespace {

using rivulet::Heightfield;

// 80 x 60 samples, 0.5 m apart: gentle waves, and a 10 m cliff along x = 30 m.
Heightfield cliff_terrain() {
  const int nx = 80, ny = 60;
  std::vector<float> h(nx * ny);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const float x = 0.5f * i, y = 0.5f * j;
      h[j * nx + i] = 0.05f * std::sin(0.7f * x) * std::cos(0.3f * y) + (x > 30 ? 10.0f : 0.0f);
    }
  return Heightfield(nx, ny, 0.5, 0.5, 0.0, 0.0, std::move(h));
}

TEST(TerrainSlopeBound, HoldsForRandomPairsInRandomRectangles) {
  const Heightfield t = cliff_terrain();
  std::mt19937 g(5);
  std::uniform_real_distribution<float> u(-2.0f, 42.0f);  // past the edges too
  std::uniform_real_distribution<float> f(0.0f, 1.0f);
  for (int q = 0; q < 2000; ++q) {
    const float xa = u(g), ya = u(g) * 0.75f, xb = xa + 6 * f(g), yb = ya + 6 * f(g);
    const float L = t.slope_bound(xa, ya, xb, yb);
    EXPECT_LE(L, t.slope_bound());
    for (int s = 0; s < 20; ++s) {
      const float px = xa + (xb - xa) * f(g), py = ya + (yb - ya) * f(g);
      const float qx = xa + (xb - xa) * f(g), qy = ya + (yb - ya) * f(g);
      const float d = std::hypot(px - qx, py - qy);
      const float dh = std::abs(t.height(px, py) - t.height(qx, qy));
      ASSERT_LE(dh, L * d + 1e-5f) << "rect [" << xa << "," << xb << "]x[" << ya << "," << yb << "]";
    }
  }
}

TEST(TerrainSlopeBound, IsLocal) {
  const Heightfield t = cliff_terrain();
  const float global = t.slope_bound();
  EXPECT_GT(global, 15.0f);  // the cliff: 10 m over one 0.5 m cell
  // Far from the cliff: only the gentle waves (slope <= 0.05 * 0.7 + 0.05 * 0.3).
  const float far = t.slope_bound(2, 2, 8, 8);
  EXPECT_LT(far, 0.1f);
  EXPECT_GT(far, 0.0f);
  // A rectangle touching the cliff sees it.
  EXPECT_GT(t.slope_bound(28, 10, 31, 12), 15.0f);
  // Corner order does not matter.
  EXPECT_EQ(t.slope_bound(8, 8, 2, 2), far);
}

// After a terrain test the budget of a particle resting above gentle ground is
// almost its whole clearance, not the clearance shrunk by the far cliff's slope.
TEST(TerrainSlopeBound, FrozenBudgetUsesTheLocalBound) {
  rivulet::Model m;
  m.terrain = cliff_terrain();
  const float r = 0.2f, x = 5, y = 5;
  const float g = 0.3f;  // clearance
  rivulet::Particles p;
  p.push({x, y, m.terrain.height(x, y) + r + g}, {0, 0, 0}, r, 1, 0);
  rivulet::Counters c;
  const float sx = p.x[0], sy = p.y[0], sz = p.z[0];
  std::vector<uint8_t> status;
  rivulet::collide_terrain_all(m, p, &sx, &sy, &sz, 0.01f, c, status);
  EXPECT_EQ(c.terrain_tests, 1u);
  const float L = m.terrain.slope_bound(x - g, y - g, x + g, y + g);
  EXPECT_NEAR(p.budget[0], (g - 1e-4f) / (1 + L), 1e-5f);
  EXPECT_GT(p.budget[0], 0.9f * g);
  EXPECT_LT((g - 1e-4f) / (1 + m.terrain.slope_bound()), 0.1f * g);  // what a global bound gives
}

}  // namespace
