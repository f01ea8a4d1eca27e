// The GL splat carpet (OpenGL 4.5 through EGL; Mesa's llvmpipe without a GPU) against
// its CPU reference, on the same particles step after step.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "rivulet/rivulet.h"
#include "rivulet/splat_carpet.h"
#include "rivulet/synthetic.h"

using namespace rivulet;

TEST(GlCarpet, AgreesWithTheCpuSplatCarpet) {
  std::string why;
  // The project's set-up installs Mesa's EGL and OpenGL: a missing context is a failure.
  ASSERT_TRUE(gl_carpet_available(&why)) << why;
  SyntheticScene sc = make_synthetic_scene(SyntheticLayout::river, 3000);
  CarpetSettings cs;
  cs.spacing = 0.5f;
  SplatCarpet cpu(sc.model.terrain, cs);
  GlCarpet gl(sc.model.terrain, cs);
  ASSERT_EQ(gl.size(), cpu.size());
  Workspace w;
  const float dt = static_cast<float>(sc.model.integrator.dt);
  std::vector<float> got;
  for (int k = 0; k < 12; ++k) {
    step(sc.model, sc.state, w);
    cpu.update(sc.state.p, dt);
    gl.update(sc.state.p, dt);
  }
  gl.read_heights(got);
  const auto& want = cpu.heights();
  ASSERT_EQ(got.size(), want.size());
  size_t water = 0, off = 0;
  float worst = 0;
  for (size_t v = 0; v < want.size(); ++v) {
    const float d = std::abs(got[v] - want[v]);
    worst = std::max(worst, d);
    off += d > 1e-3f;
    water += want[v] > cpu.terrain()[v];
  }
  // Within 1 mm at all but a few vertices (depth ties between nearly equal heights),
  // and within 5 cm everywhere.
  EXPECT_LE(off, want.size() / 2000) << "renderer " << gl.renderer();
  EXPECT_LT(worst, 0.05f) << "renderer " << gl.renderer();
  EXPECT_GT(water, 2000u);  // the layer's carpet is above the bed
  // Pass 3 draws water where the carpet is above the terrain: about the same share of
  // a top view as of the vertices.
  const int side = 256;
  const size_t pixels = gl.draw_top_view(side, side);
  const double share_px = double(pixels) / (side * side), share_v = double(water) / want.size();
  EXPECT_NEAR(share_px, share_v, 0.25 * share_v + 0.01);
}

TEST(SplatCarpet, FallsAndIsPushedLikeTheCarpet) {
  SyntheticScene sc = make_synthetic_scene(SyntheticLayout::river, 200);
  CarpetSettings cs;
  cs.spacing = 0.5f;
  SplatCarpet c(sc.model.terrain, cs);
  Particles one;
  const float x = 5.0f, y = 2.0f, z = sc.model.terrain.height(x, y) + 1.5f;
  one.push({x, y, z}, {}, 0.5f, 1, 0);
  c.update(one, 0.01f);
  const float x0 = static_cast<float>(sc.model.terrain.x0()), y0 = static_cast<float>(sc.model.terrain.y0());
  const int i = static_cast<int>(std::lround((x - x0) / cs.spacing)), j = static_cast<int>(std::lround((y - y0) / cs.spacing));
  const size_t v = static_cast<size_t>(j) * c.size() + i;
  EXPECT_NEAR(c.heights()[v], z + 0.5f, 1e-3);
  Particles none;
  for (int k = 0; k < 10; ++k) c.update(none, 0.01f);
  EXPECT_NEAR(c.heights()[v], z + 0.5f - 9.81 * 0.01 * 0.01 * 55, 1e-3);  // sum of g dt^2 (1..10)
  for (int k = 0; k < 100; ++k) c.update(none, 0.01f);
  EXPECT_LT(c.heights()[v], c.terrain()[v]);
}
