// Whole-step properties: conservation of particle counts, determinism across
// seeds and thread counts, a pool that settles, and the frozen-particle shortcut.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <string>

#include "rivulet/core.h"
#include "rivulet/scene.h"
#include "rivulet/sim.h"
#include "test_support.h"

namespace {

using rivulet::Model;
using rivulet::State;
using rivulet::Workspace;

using rivulet::test::model_from;

// A 20 m plane falling toward -y: water runs off its southern edge; a sink on the
// way absorbs part of it.
const char* kRunoff = R"(
name = "runoff"
[terrain]
generator = "plane"
size = [20.0, 20.0]
cells = [41, 41]
slope = 0.3
roughness = 0.05
[sim]
dt = 0.004
[sph]
h = 0.6
[[springs]]
position = [10.0, 17.0]
above_terrain = 0.3
spread = 1.5
rate = 400.0
radius = [0.12, 0.18]
velocity = [0.0, -1.0, 0.0]
[[sinks]]
center = [7.0, 8.0]
radius = 2.0
)";

// A bowl, 12 m across and 3 m deep, filled gently by a spring that stops after 2 s
// (about 16 m^3 of water, a pool about 1.5 m deep).
const char* kBowl = R"(
name = "bowl"
[terrain]
generator = "bowl"
size = [12.0, 12.0]
cells = [49, 49]
depth = 3.0
[sim]
dt = 0.004
[sph]
h = 0.6
viscosity = 8.0
[collision]
terrain_friction = 2.0
[[springs]]
position = [6.0, 6.0]
above_terrain = 0.4
spread = 2.0
rate = 300.0
radius = [0.14, 0.16]
stop = 2.0
)";

void expect_same_particles(const State& a, const State& b) {
  ASSERT_EQ(a.p.size(), b.p.size());
  const size_t n = a.p.size();
  auto same = [n](const std::vector<float>& u, const std::vector<float>& v) {
    return std::memcmp(u.data(), v.data(), n * sizeof(float)) == 0;
  };
  EXPECT_TRUE(same(a.p.x, b.p.x));
  EXPECT_TRUE(same(a.p.y, b.p.y));
  EXPECT_TRUE(same(a.p.z, b.p.z));
  EXPECT_TRUE(same(a.p.vx, b.p.vx));
  EXPECT_TRUE(same(a.p.vy, b.p.vy));
  EXPECT_TRUE(same(a.p.vz, b.p.vz));
  EXPECT_TRUE(same(a.p.density, b.p.density));
  EXPECT_EQ(a.p.id, b.p.id);
  EXPECT_EQ(a.p.flags, b.p.flags);
  EXPECT_EQ(a.counters.emitted, b.counters.emitted);
  EXPECT_EQ(a.counters.absorbed, b.counters.absorbed);
  EXPECT_EQ(a.counters.left_domain, b.counters.left_domain);
}

State run_steps(const Model& m, int steps) {
  State s = rivulet::make_state(m);
  Workspace w;
  for (int k = 0; k < steps; ++k) rivulet::step(m, s, w);
  return s;
}


TEST(SimInvariant, EmittedEqualsAliveAbsorbedLeftEveryStep) {
  const Model m = model_from(kRunoff);
  State s = rivulet::make_state(m);
  Workspace w;
  for (int k = 0; k < 1500; ++k) {
    rivulet::step(m, s, w);
    const auto& c = s.counters;
    ASSERT_EQ(c.emitted, s.p.size() + c.absorbed + c.left_domain) << "step " << k;
  }
  // The run exercised every term: water was emitted, absorbed and ran off.
  EXPECT_GT(s.counters.emitted, 2000u);
  EXPECT_GT(s.counters.absorbed, 50u);
  EXPECT_GT(s.counters.left_domain, 50u);
  EXPECT_GT(s.p.size(), 200u);
  EXPECT_EQ(rivulet::diagnose(m, s).below_terrain, 0u);
  EXPECT_EQ(s.counters.nan_removed, 0u);
}

TEST(SimDeterminism, SameSeedSameResultOtherSeedDiffers) {
  const Model m = rivulet::load_model("rock", {"springs[0].rate=800"});
  const State a = run_steps(m, 300);
  const State b = run_steps(m, 300);
  ASSERT_GT(a.p.size(), 500u);
  expect_same_particles(a, b);

  const Model other = rivulet::load_model("rock", {"springs[0].rate=800", "sim.seed=2"});
  const State c = run_steps(other, 300);
  ASSERT_GT(c.p.size(), 500u);
  EXPECT_TRUE(c.p.size() != a.p.size() ||
              std::memcmp(a.p.x.data(), c.p.x.data(), a.p.size() * sizeof(float)) != 0);
}

TEST(SimDeterminism, OneAndTwoThreadsBitIdentical) {
  rivulet::test::ThreadScope guard;
  for (const char* scene : {"rock", "runoff"}) {
    const Model m = std::string(scene) == "rock"
                        ? rivulet::load_model("rock", {"springs[0].rate=800"})
                        : model_from(kRunoff);
    rivulet::set_thread_count(1);
    ASSERT_EQ(rivulet::thread_count(), 1);
    const State one = run_steps(m, 400);
    rivulet::set_thread_count(2);
    ASSERT_EQ(rivulet::thread_count(), 2);
    const State two = run_steps(m, 400);
    SCOPED_TRACE(scene);
    ASSERT_GT(one.p.size(), 300u);
    expect_same_particles(one, two);
  }
}

// The pool fills the bowl, settles, and stays: kinetic energy per unit mass falls
// below a small bound and nothing leaves or ends under the terrain.
TEST(SimBowl, PoolSettlesAndStays) {
  const Model m = model_from(kBowl);
  State s = rivulet::make_state(m);
  Workspace w;
  double ke_peak = 0;
  double ke = 0;
  for (int k = 0; k < 2500; ++k) {  // 10 s
    rivulet::step(m, s, w);
    const rivulet::Diagnostics d = rivulet::diagnose(m, s);
    ASSERT_EQ(d.below_terrain, 0u) << "step " << k;
    ASSERT_EQ(d.nan_particles, 0u) << "step " << k;
    ke = d.kinetic_energy;
    ke_peak = std::max(ke_peak, ke);
  }
  ASSERT_GT(s.p.size(), 500u);
  EXPECT_EQ(s.counters.left_domain, 0u);
  EXPECT_EQ(s.counters.absorbed, 0u);
  double mass = 0;
  for (float mk : s.p.mass) mass += mk;
  const double specific_ke = ke / mass;  // J/kg = (m/s)^2 / 2
  EXPECT_LT(specific_ke, 2e-3) << "rms speed " << std::sqrt(2 * specific_ke) << " m/s";
  EXPECT_LT(ke, 0.01 * ke_peak);
  // The water stays in the bowl: every centre is under the rim.
  for (size_t k = 0; k < s.p.size(); ++k) ASSERT_LT(s.p.z[k], 3.0f) << k;
}

// The frozen shortcut only skips terrain tests whose path provably cannot reach
// the surface, so switching it off changes nothing: positions agree to within
// 1e-5 m (in practice they are bit-identical) while most tests were skipped.
TEST(SimFrozen, OnAndOffAgree) {
  const Model on = model_from(kBowl, {"collision.frozen_speed=0.2"});
  const Model off = model_from(kBowl, {"collision.frozen_speed=0.2", "collision.frozen=false"});
  const State a = run_steps(on, 2000);
  const State b = run_steps(off, 2000);
  ASSERT_EQ(a.p.size(), b.p.size());
  EXPECT_GT(a.counters.terrain_skipped, a.counters.terrain_tests / 10)
      << "the shortcut was hardly used, so the test shows nothing";
  EXPECT_EQ(b.counters.terrain_skipped, 0u);
  float worst = 0;
  for (size_t k = 0; k < a.p.size(); ++k) {
    ASSERT_EQ(a.p.id[k], b.p.id[k]);
    worst = std::max({worst, std::abs(a.p.x[k] - b.p.x[k]), std::abs(a.p.y[k] - b.p.y[k]),
                      std::abs(a.p.z[k] - b.p.z[k])});
  }
  EXPECT_LE(worst, 1e-5f);
  std::printf("frozen on/off: %llu of %llu terrain tests skipped, largest position difference %g m\n",
              static_cast<unsigned long long>(a.counters.terrain_skipped),
              static_cast<unsigned long long>(a.counters.terrain_skipped + a.counters.terrain_tests),
              static_cast<double>(worst));
}

// With adaptive steps a spring emits for the time actually simulated: rejected
// attempts do not count, so a run of T seconds at rate R emits R T particles, give
// or take one step's worth.
TEST(SimRk32, SpringEmitsForTheTimeTaken) {
  const Model m = model_from(kRunoff, {"sim.integrator=\"rk32\"", "sim.dt=0.02", "sim.dt_max=0.02",
                                       "sim.tolerance=1e-5", "springs[0].rate=300"});
  State s = rivulet::make_state(m);
  Workspace w;
  while (s.time < 1.0) rivulet::step(m, s, w);
  ASSERT_GT(s.counters.rejected_steps + static_cast<uint64_t>(s.steps), 0u);
  const double want = 300.0 * (s.time - s.last_taken);  // the last step's share comes next
  EXPECT_NEAR(static_cast<double>(s.counters.emitted), want, 1.0)
      << "steps " << s.steps << ", rejected " << s.counters.rejected_steps;
  EXPECT_GT(s.counters.rejected_steps, 0u) << "the test needs rejected attempts to mean anything";
}

}  // namespace
