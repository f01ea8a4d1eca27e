// No tunnelling: particles fired fast onto a rough real-raster terrain never end
// below its surface, through the real step() and through collide_terrain directly.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <random>
#include <vector>

#include "rivulet/collide.h"
#include "rivulet/model.h"
#include "rivulet/sim.h"
#include "rivulet/state.h"
#include "rivulet/terrain.h"

using namespace rivulet;

namespace {

const char* kTrinidad = "/usr/share/ncarg/data/cdf/trinidad.nc";

// A rough canyon of the Trinidad raster (geographic degrees, heights in feet):
// 185 x 185 samples of about 74 m x 93 m, 2424-3991 m high, slopes up to ~2.2.
SceneSettings raster_scene() {
  SceneSettings s;
  s.name = "tunnelling";
  s.terrain_from_raster = true;
  s.raster.path = kTrinidad;
  s.raster.crop = {1022, 800, 185, 185};
  s.raster.height_scale = 0.3048;
  return s;
}

#define REQUIRE_TRINIDAD()                                                                   \
  do {                                                                                       \
    if (!std::filesystem::exists(kTrinidad))                                                 \
      GTEST_SKIP() << "real raster " << kTrinidad << " is missing (NCL data files not installed)"; \
  } while (0)

float min_clearance(const Model& m, const Particles& p) {
  float lo = 1e30f;
  for (size_t k = 0; k < p.size(); ++k)
    lo = std::min(lo, m.terrain.clearance({p.x[k], p.y[k], p.z[k]}, p.radius[k]));
  return lo;
}

}  // namespace

TEST(Tunnelling, HundredThousandFastParticlesNeverEndBelowRasterTerrain) {
  REQUIRE_TRINIDAD();
  SceneSettings sc = raster_scene();
  sc.integrator.scheme = Integrator::rk2;
  // 50 m/s covers 2.5 m per step: ten times the default step's reach.
  sc.integrator.dt = 0.05;
  const Model m = build_model(sc);
  const Heightfield& t = m.terrain;
  ASSERT_GT(t.slope_bound(), 1.5f) << "test setup: rough terrain";
  ASSERT_GT(t.max_height() - t.min_height(), 1000.0f) << "test setup: a canyon";

  State s = make_state(m);
  Workspace w;
  const uint32_t kN = 100000;
  std::mt19937_64 g(2024);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const float margin = 600.0f;  // m from the edges: no particle leaves the crop
  const float kPi = 3.14159265f;
  for (uint32_t k = 0; k < kN; ++k) {
    const float r = 0.2f + 0.1f * u(g);
    const float x = static_cast<float>(t.x0()) + margin + (static_cast<float>(t.x1() - t.x0()) - 2 * margin) * u(g);
    const float y = static_cast<float>(t.y0()) + margin + (static_cast<float>(t.y1() - t.y0()) - 2 * margin) * u(g);
    const float z = t.height(x, y) + r + 0.05f + 3.0f * u(g);
    // Speed up to 50 m/s (a tenth exactly 50), aimed into the surface: within 57
    // degrees of the inward normal -n there, so steeply down on flat ground and
    // obliquely (even upward) against the canyon walls.
    const float speed = (k % 10 == 0) ? 50.0f : 50.0f * u(g);
    const Vec3 n = t.normal(x, y);
    const Vec3 e1 = normalize(cross(n, Vec3{0.3f, 0.5f, 0.1f})), e2 = cross(n, e1);
    const float th = 1.0f * std::sqrt(u(g)), ph = 2 * kPi * u(g);
    const Vec3 v = speed * (std::sin(th) * (std::cos(ph) * e1 + std::sin(ph) * e2) - std::cos(th) * n);
    s.p.push({x, y, z}, v, r, m.sph.rest_density * particle_volume(r), s.next_id++);
    s.p.density.back() = m.sph.rest_density;
  }
  s.counters.emitted = kN;
  ASSERT_GT(min_clearance(m, s.p), 0.0f);

  std::vector<uint8_t> touched(kN, 0);
  size_t untouched = kN;
  int steps = 0;
  uint64_t touch_events = 0;
  auto check_step = [&] {
    const Diagnostics d = diagnose(m, s);
    ASSERT_EQ(d.below_terrain, 0u) << "after step " << s.steps;
    ASSERT_EQ(d.nan_particles, 0u) << "after step " << s.steps;
    ASSERT_EQ(s.counters.nan_removed, 0u) << "after step " << s.steps;
    for (size_t k = 0; k < s.p.size(); ++k) {
      const float c = t.clearance({s.p.x[k], s.p.y[k], s.p.z[k]}, s.p.radius[k]);
      ASSERT_GE(c, -1e-4f) << "particle " << s.p.id[k] << " after step " << s.steps << ", flags "
                           << int(s.p.flags[k]) << ", z " << s.p.z[k] << ", v " << s.p.vx[k] << " " << s.p.vy[k]
                           << " " << s.p.vz[k];
      if (s.p.flags[k] & kTouched) {
        ++touch_events;
        if (!touched[s.p.id[k]]) {
          touched[s.p.id[k]] = 1;
          --untouched;
        }
      }
    }
  };
  // Until every particle has hit the terrain at least once, then 10 more steps of
  // particles sliding and resting on the slopes.
  for (; steps < 60 && untouched > 0; ++steps) {
    step(m, s, w);
    check_step();
    if (HasFatalFailure()) return;
  }
  EXPECT_EQ(untouched, 0u) << "particles never reached the terrain in " << steps << " steps";
  for (int extra = 0; extra < 10; ++extra, ++steps) {
    step(m, s, w);
    check_step();
    if (HasFatalFailure()) return;
  }
  EXPECT_EQ(s.counters.left_domain, 0u);
  EXPECT_EQ(s.p.size(), kN);
  EXPECT_GT(touch_events, uint64_t(kN) * 3) << "particles bounce and slide repeatedly";
  EXPECT_GE(s.counters.terrain_tests, uint64_t(kN) * steps / 2);
  RecordProperty("steps", steps);
  RecordProperty("touch_events", static_cast<int>(touch_events));
  RecordProperty("terrain_skipped", static_cast<int>(s.counters.terrain_skipped));
  RecordProperty("min_clearance_mm", static_cast<int>(std::floor(1e3f * min_clearance(m, s.p))));
}

TEST(Tunnelling, SegmentsDrivenFarBelowRasterEndAboveSurface) {
  REQUIRE_TRINIDAD();
  const Model m = build_model(raster_scene());
  const Heightfield& t = m.terrain;
  const CollisionSettings& cs = m.collision;
  std::mt19937_64 g(77);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const float margin = 300.0f;
  float worst = 1e30f;
  int touched = 0;
  const int kTrials = 200000;
  for (int k = 0; k < kTrials; ++k) {
    const float r = 0.2f + 0.1f * u(g);
    Vec3 a{static_cast<float>(t.x0()) + margin + (static_cast<float>(t.x1() - t.x0()) - 2 * margin) * u(g),
           static_cast<float>(t.y0()) + margin + (static_cast<float>(t.y1() - t.y0()) - 2 * margin) * u(g), 0};
    a.z = t.height(a.x, a.y) + r + 1e-3f + 60.0f * u(g) * u(g);
    // Up to 200 m sideways, ending 1-300 m under the surface.
    const float len = 200.0f * u(g), th = 6.2831853f * u(g);
    Vec3 b{a.x + len * std::cos(th), a.y + len * std::sin(th), 0};
    b.z = t.height(b.x, b.y) - 1.0f - 300.0f * u(g);
    const float dt = 0.01f + 0.1f * u(g);
    Particles p;
    p.push(b, (1.0f / dt) * (b - a), r, 1.0f, 0);
    const bool hit = collide_terrain(cs, t, p, 0, a, dt);
    ASSERT_TRUE(hit) << "a path that ends under the surface touches it, trial " << k;
    touched += (p.flags[0] & kTouched) ? 1 : 0;
    const float c = t.clearance({p.x[0], p.y[0], p.z[0]}, r);
    worst = std::min(worst, c);
    ASSERT_GE(c, -1e-4f) << "trial " << k;
    ASSERT_TRUE(std::isfinite(p.x[0]) && std::isfinite(p.y[0]) && std::isfinite(p.z[0]) &&
                std::isfinite(p.vx[0]) && std::isfinite(p.vy[0]) && std::isfinite(p.vz[0]))
        << "trial " << k;
    ASSERT_TRUE(t.contains(p.x[0], p.y[0])) << "trial " << k;
  }
  EXPECT_EQ(touched, kTrials);
  RecordProperty("worst_clearance_um", static_cast<int>(std::floor(1e6f * worst)));
}
