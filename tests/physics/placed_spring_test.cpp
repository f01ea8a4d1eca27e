// A spring placed on the terrain (a click in `rivulet view`) emits downhill.
#include <gtest/gtest.h>

#include <cmath>

#include "rivulet/rivulet.h"

using namespace rivulet;

TEST(PlacedSpring, EmitsDownhillAtTheFirstSpringsSpeed) {
  // A plane falling towards +x and -y: z = 100 - 0.2 x + 0.1 y.
  Model m;
  const int n = 101;
  std::vector<float> h(n * n);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) h[j * n + i] = 100.0f - 0.2f * i + 0.1f * j;
  m.terrain = Heightfield(n, n, 1.0, 1.0, 0.0, 0.0, std::move(h));
  SpringSettings first;
  first.velocity = {0.0f, 6.0f, 0.0f};  // the scene's spring points elsewhere, at 6 m/s
  first.rate = 75;
  first.spread = 12;
  first.r_min = 1.2f;
  first.r_max = 1.8f;
  m.springs.push_back(first);
  const Vec3 at{50.0f, 50.0f, m.terrain.height(50.0f, 50.0f)};
  const SpringSettings sp = placed_spring(m, at, 12.5, "placed 1");
  EXPECT_EQ(sp.name, "placed 1");
  EXPECT_DOUBLE_EQ(sp.start, 12.5);
  EXPECT_EQ(sp.max_particles, 2000);
  EXPECT_DOUBLE_EQ(sp.rate, 75);
  EXPECT_FLOAT_EQ(sp.spread, 12);
  EXPECT_FLOAT_EQ(sp.r_max, 1.8f);
  // Downhill is (0.2, -0.1) normalised, at 6 m/s.
  EXPECT_NEAR(length(sp.velocity), 6.0f, 1e-4);
  EXPECT_NEAR(sp.velocity.x / sp.velocity.y, -2.0f, 1e-3);
  EXPECT_GT(sp.velocity.x, 0);
  EXPECT_FLOAT_EQ(sp.velocity.z, 0);
  EXPECT_NEAR(sp.position.z, at.z + 1.8f + 0.5f, 1e-4);

  // A spring whose water starts at rest gives the placed one 1 m/s; flat ground, none.
  m.springs.front().velocity = {};
  EXPECT_NEAR(length(placed_spring(m, at, 0, "p").velocity), 1.0f, 1e-4);
  std::vector<float> flat(n * n, 3.0f);
  m.terrain = Heightfield(n, n, 1.0, 1.0, 0.0, 0.0, std::move(flat));
  EXPECT_FLOAT_EQ(length(placed_spring(m, {50, 50, 3}, 0, "p").velocity), 0.0f);
}
