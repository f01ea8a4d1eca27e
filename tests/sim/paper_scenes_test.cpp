// The built-in scenes on real terrain do what their descriptions say: the cascade's
// stream ends in the closed hollow below its spring.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <queue>
#include <vector>

#include "rivulet/core.h"
#include "rivulet/scene.h"
#include "rivulet/sim.h"

namespace {

// The terrain with its closed depressions filled to their spill level (a priority
// flood from the edges): water below this surface is held by the ground around it.
std::vector<float> filled(const rivulet::Heightfield& t) {
  const int nx = t.nx(), ny = t.ny();
  std::vector<float> f(t.heights());
  std::vector<char> seen(f.size(), 0);
  using Item = std::pair<float, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> q;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i)
      if (i == 0 || j == 0 || i == nx - 1 || j == ny - 1) {
        seen[j * nx + i] = 1;
        q.push({f[j * nx + i], j * nx + i});
      }
  while (!q.empty()) {
    const auto [level, c] = q.top();
    q.pop();
    const int i = c % nx, j = c / nx;
    for (int b = -1; b <= 1; ++b)
      for (int a = -1; a <= 1; ++a) {
        const int u = i + a, v = j + b;
        if (u < 0 || v < 0 || u >= nx || v >= ny || seen[v * nx + u]) continue;
        seen[v * nx + u] = 1;
        f[v * nx + u] = std::max(f[v * nx + u], level);
        q.push({f[v * nx + u], v * nx + u});
      }
  }
  return f;
}

}  // namespace

TEST(PaperScenes, CascadeFillsTheHollowBelowItsSpring) {
  const rivulet::Model m = rivulet::load_model("cascade", {});
  const rivulet::Heightfield& t = m.terrain;
  const std::vector<float> fill = filled(t);
  // The scene's hollow is a real closed depression of the elevation model, and its
  // spring stands well above it.
  float deepest = 0;
  size_t low = 0;
  for (size_t c = 0; c < fill.size(); ++c)
    if (fill[c] - t.heights()[c] > deepest) deepest = fill[c] - t.heights()[c], low = c;
  ASSERT_GT(deepest, 10.0f);
  const float spill = fill[low];
  const auto& spring = m.springs.at(0);
  EXPECT_GT(t.height(spring.position.x, spring.position.y), spill + 120.0f);

  // The whole scene: all 3000 particles emitted, and time to settle.
  rivulet::State s = rivulet::make_state(m);
  rivulet::Workspace w;
  const int steps = static_cast<int>(m.duration / m.integrator.dt + 0.5);
  for (int k = 0; k < steps; ++k) rivulet::step(m, s, w);
  ASSERT_EQ(s.counters.emitted, 3000u);
  EXPECT_EQ(s.counters.left_domain, 0u);
  EXPECT_EQ(rivulet::diagnose(m, s).below_terrain, 0u);
  // Two thirds of the water lie in the hollow, below its spill level (the filled surface,
  // bilinear like the terrain).
  const rivulet::Heightfield level(t.nx(), t.ny(), t.dx(), t.dy(), t.x0(), t.y0(), std::vector<float>(fill));
  size_t held = 0;
  for (size_t k = 0; k < s.p.size(); ++k) {
    const float x = s.p.x[k], y = s.p.y[k];
    if (level.height(x, y) > t.height(x, y) + 0.01f && s.p.z[k] < level.height(x, y)) ++held;
  }
  std::printf("%zu of %zu particles in the hollow\n", held, s.p.size());
  EXPECT_GT(3 * held, 2 * s.p.size()) << held << " of " << s.p.size() << " particles in the hollow";
}
