// Walls that hold: particles thrown fast at a thin zig-zag dam on a closed plane
// never end on the other side of the dam below its crest, nor outside a closed edge,
// at any step the models accept.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "rivulet/collide.h"
#include "rivulet/model.h"
#include "rivulet/sim.h"
#include "rivulet/state.h"
#include "test_support.h"

using namespace rivulet;

namespace {

// A flat 40 m x 40 m plane with all edges closed, cut from the west edge to the east
// edge by a 0.2 m thick dam whose axis zig-zags between y = 16 and y = 24 every 2 m
// (arms 28 degrees apart), crest 5 m: the dam meets the closed edges at (0, 20) and
// (40, 20) on slanted arms.
constexpr double kSize = 40.0, kCrest = 5.0, kThickness = 0.2;

std::vector<std::array<double, 2>> zigzag() {
  std::vector<std::array<double, 2>> v{{0.0, 20.0}};
  for (int i = 1; i < 20; ++i) v.push_back({2.0 * i, i % 2 ? 24.0 : 16.0});
  v.push_back({kSize, 20.0});
  return v;
}

std::string zigzag_scene() {
  std::string line;
  for (const auto& q : zigzag()) {
    if (!line.empty()) line += ", ";
    line += '[';
    line += std::to_string(q[0]);
    line += ", ";
    line += std::to_string(q[1]);
    line += ']';
  }
  std::string scene = R"(
name = "zigzag"
[terrain]
generator = "plane"
size = [40.0, 40.0]
cells = [41, 41]
slope = 0.0
[sph]
h = 0.6
[[dams]]
line = [)";
  scene += line;
  scene += R"(]
crest = 5.0
thickness = 0.2
[boundary]
edges = "closed"
[output]
render = false
vtp = false
)";
  return scene;
}

// The dam's axis as a function of x (it runs west to east): +1 north of it, -1 south.
int side(double x, double y) {
  const auto v = zigzag();
  const double xc = std::clamp(x, 0.0, kSize);
  size_t i = 1;
  while (i + 1 < v.size() && v[i][0] < xc) ++i;
  const double f = (xc - v[i - 1][0]) / (v[i][0] - v[i - 1][0]);
  return y > v[i - 1][1] + f * (v[i][1] - v[i - 1][1]) ? 1 : -1;
}

// Distance from (x, y) to the dam's axis (m).
double axis_distance(double x, double y) {
  const auto v = zigzag();
  double best = 1e30;
  for (size_t i = 1; i < v.size(); ++i) {
    const double ex = v[i][0] - v[i - 1][0], ey = v[i][1] - v[i - 1][1];
    const double u = std::clamp(((x - v[i - 1][0]) * ex + (y - v[i - 1][1]) * ey) / (ex * ex + ey * ey), 0.0, 1.0);
    best = std::min(best, std::hypot(x - v[i - 1][0] - u * ex, y - v[i - 1][1] - u * ey));
  }
  return best;
}

struct Leaks {
  int through_dam = 0;   // particles that ended a step across the dam, below its crest
  int out_of_edges = 0;  // particles that ended a step outside the plane, or were removed
  int near_edges = 0;    // of through_dam: within 0.4 m of the west or east edge
  int nonfinite = 0;     // particles the solver removed as non-finite (not counted above)
  int particles = 0;
  int steps = 0;
};

// Throws 300 particles of radius 0.15 m from both sides at the dam, at 60-120 m/s
// (every fifth exactly 120) and in varied directions, a third of them aimed at the
// ends where the dam meets the closed edges; runs 1 s at the fixed step dt and
// counts the particles that leaked (each once).
Leaks throw_at_dam(const std::vector<std::string>& sets, double dt) {
  std::vector<std::string> all = sets;
  all.push_back("sim.dt=" + std::to_string(dt));
  const Model m = test::model_from(zigzag_scene(), all);
  State s = make_state(m);
  Workspace w;
  const int kN = 300;
  const float r = 0.15f;
  const double clear = 0.5 * kThickness + r + 0.05;  // start clear of the wall
  std::mt19937_64 g(4242);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double kPi = 3.14159265358979;
  std::vector<int> home;  // each particle's side, by id
  while (static_cast<int>(home.size()) < kN) {
    const int k = static_cast<int>(home.size());
    const int sd = k % 2 ? 1 : -1;
    // A target on the axis: at the ends for every third particle.
    const double tx = k % 3 == 0 ? (k % 2 ? 1.5 * u(g) : kSize - 1.5 * u(g)) : kSize * u(g);
    const auto v = zigzag();
    size_t i = 1;
    while (i + 1 < v.size() && v[i][0] < tx) ++i;
    const double ty = v[i - 1][1] + (tx - v[i - 1][0]) / (v[i][0] - v[i - 1][0]) * (v[i][1] - v[i - 1][1]);
    // Launched from 1-6 m away on side sd, within 80 degrees of straight across.
    const double a = (0.5 * sd + (u(g) - 0.5) * (160.0 / 180.0)) * kPi, d = 1.0 + 5.0 * u(g);
    const double x = tx - d * std::cos(a), y = ty - d * std::sin(a);
    if (x < r + 0.05 || x > kSize - r - 0.05 || y < r + 0.05 || y > kSize - r - 0.05) continue;
    if (side(x, y) != -sd || axis_distance(x, y) < clear) continue;
    const double speed = k % 5 == 0 ? 120.0 : 60.0 + 60.0 * u(g);
    s.p.push({static_cast<float>(x), static_cast<float>(y), r + 0.01f},
             {static_cast<float>(speed * std::cos(a)), static_cast<float>(speed * std::sin(a)), 0.0f}, r,
             static_cast<float>(m.sph.rest_density * particle_volume(r)), s.next_id++);
    s.p.density.back() = m.sph.rest_density;
    home.push_back(-sd);
  }
  s.counters.emitted = kN;
  Leaks l;
  l.particles = kN;
  std::vector<uint8_t> leaked(kN, 0), seen(kN, 0);
  for (double t = 0; t < 1.0 - 1e-9; t += dt) {
    step(m, s, w);
    ++l.steps;
    std::fill(seen.begin(), seen.end(), 0);
    for (size_t k = 0; k < s.p.size(); ++k) {
      const uint32_t id = s.p.id[k];
      seen[id] = 1;
      const double x = s.p.x[k], y = s.p.y[k];
      const bool outside = !(x >= 0 && x <= kSize && y >= 0 && y <= kSize);
      const int now = side(x, y);
      // The walls touch the sphere of the contact radius.
      if (s.p.z[k] - m.collision.contact_radius * r >= kCrest) home[id] = now;  // over the crest: it may come down on either side
      const bool through = !outside && now != home[id];
      if ((outside || through) && !leaked[id]) {
        leaked[id] = 1;
        if (outside) ++l.out_of_edges;
        if (through) {
          ++l.through_dam;
          if (x < 0.4 || x > kSize - 0.4) ++l.near_edges;
        }
      }
    }
    for (int id = 0; id < kN; ++id)
      if (!seen[id] && !leaked[id]) {
        leaked[id] = 1;
        ++l.out_of_edges;
      }
  }
  // A particle removed as non-finite counts above as out of the edges; say so.
  l.nonfinite = static_cast<int>(s.counters.nan_removed);
  return l;
}

void expect_no_leaks(const std::vector<std::string>& sets, double dt) {
  const Leaks l = throw_at_dam(sets, dt);
  const std::string model = sets.front();
  ::testing::Test::RecordProperty("through_dam", l.through_dam);
  ::testing::Test::RecordProperty("near_edges", l.near_edges);
  ::testing::Test::RecordProperty("out_of_edges", l.out_of_edges);
  EXPECT_EQ(l.through_dam, 0) << model << " at dt " << dt << ": " << l.through_dam << " of " << l.particles
                              << " particles crossed the dam below its crest (" << l.near_edges
                              << " within 0.4 m of a closed edge) in " << l.steps << " steps";
  EXPECT_EQ(l.out_of_edges, 0) << model << " at dt " << dt << ": " << l.out_of_edges
                               << " particles left through a closed edge or were removed (" << l.nonfinite
                               << " as non-finite)";
}

}  // namespace

TEST(Walls, ZigzagDamHoldsFastParticlesPaper) {
  for (double dt : {0.02, 0.03, 0.05}) expect_no_leaks({"sph.model=paper"}, dt);
}

TEST(Walls, WcsphAcceptsNoneOfTheLargeSteps) {
  // wcsph refuses a fixed step past four times its stable one, cfl h / 2 / c0 (3.5 ms
  // here, c0 = 34 m/s), so the large steps never run under it. (Forced with a lower
  // c0, or at 13.5 ms, its particles at 60-120 m/s all turn non-finite within a few
  // steps: a test of its stability, not of the walls.)
  for (const char* dt : {"0.02", "0.03", "0.05"})
    EXPECT_THROW(test::model_from(zigzag_scene(), {"sph.model=wcsph", std::string("sim.dt=") + dt}), SettingsError)
        << dt;
}

TEST(Walls, ZigzagDamHoldsFastParticlesDfsph) {
  for (double dt : {0.02, 0.03, 0.05}) expect_no_leaks({"sph.model=dfsph"}, dt);
}

TEST(Walls, NonFiniteParticleAtAClosedEdgeIsLeftForRemoval) {
  // A solver that blows up can hand the walls x = +inf, y = NaN: the east edge pulls x
  // back inside, and the terrain's height must not be read at y = NaN (it indexed
  // the height field at INT_MIN and crashed). The particle is left non-finite, for
  // the removal after the step; a finite one beside it is still pushed off the dam.
  const Model m = test::model_from(zigzag_scene());
  State s = make_state(m);
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  s.p.push({inf, nan, 1.0f}, {1.0f, 0.0f, 0.0f}, 0.15f, 1.0f, s.next_id++);
  s.p.push({5.0f, 21.0f, 0.16f}, {0.0f, 60.0f, 0.0f}, 0.15f, 1.0f, s.next_id++);  // crossed the arm at x = 5
  const std::vector<float> x0{10.0f, 5.0f}, y0{10.0f, 19.0f};
  collide_walls(m, s.p, x0.data(), y0.data(), 0.0, s.counters);
  EXPECT_TRUE(std::isnan(s.p.y[0]));
  EXPECT_EQ(side(s.p.x[1], s.p.y[1]), -1) << s.p.x[1] << " " << s.p.y[1];
  // Its velocity no longer points into the arm (normal (8, -2) / |(8, -2)| on its side).
  EXPECT_GE(8.0f * s.p.vx[1] - 2.0f * s.p.vy[1], 0.0f) << s.p.vx[1] << " " << s.p.vy[1];
}
