// Tests of rivulet collisions: particle-particle impulses (collide_particles), the
// particle-terrain bounce by bisection (collide_terrain), and the frozen-particle
// shortcut (collide_terrain_all, classify_frozen).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <random>
#include <utility>
#include <vector>

#include "test_support.h"
#include "rivulet/collide.h"
#include "rivulet/core.h"
#include "rivulet/model.h"
#include "rivulet/neighbors.h"
#include "rivulet/state.h"
#include "rivulet/terrain.h"

using namespace rivulet;

namespace {

// Runs the parallel loops on one thread for the scope: the small problems here
// would spend their time in thread barriers on a loaded machine.
struct OneThread : test::ThreadScope {
  OneThread() : test::ThreadScope(1) {}
};

// A neighbour list with both (i, j) and (j, i) for every given pair; rows hold
// their neighbours in the order the pairs are given.
NeighborList list_of(size_t n, const std::vector<std::pair<uint32_t, uint32_t>>& pairs) {
  std::vector<std::vector<uint32_t>> rows(n);
  for (auto [i, j] : pairs) {
    rows[i].push_back(j);
    rows[j].push_back(i);
  }
  return rivulet::test::list_from_rows(rows);
}

// All pairs closer than cut (brute force), i < j.
std::vector<std::pair<uint32_t, uint32_t>> pairs_within(const Particles& p, float cut) {
  std::vector<std::pair<uint32_t, uint32_t>> out;
  for (uint32_t i = 0; i < p.size(); ++i)
    for (uint32_t j = i + 1; j < p.size(); ++j) {
      const float dx = p.x[j] - p.x[i], dy = p.y[j] - p.y[i], dz = p.z[j] - p.z[i];
      if (dx * dx + dy * dy + dz * dz < cut * cut) out.push_back({i, j});
    }
  return out;
}

Vec3 pos(const Particles& p, size_t k) { return {p.x[k], p.y[k], p.z[k]}; }
Vec3 vel(const Particles& p, size_t k) { return {p.vx[k], p.vy[k], p.vz[k]}; }

struct D3 {
  double x = 0, y = 0, z = 0;
};
D3 d3(Vec3 v) { return {v.x, v.y, v.z}; }
double ddot(D3 a, D3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
double dlen(D3 a) { return std::sqrt(ddot(a, a)); }

CollisionSettings with_e(float e) {
  CollisionSettings s;
  s.particle_restitution = e;
  return s;
}

// n random overlapping, approaching pairs; pair q holds particles 2q and 2q+1, far
// from every other pair. Masses differ by up to a factor 1000.
Particles random_pairs(size_t pairs, uint64_t seed) {
  std::mt19937_64 g(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  auto uv = [&] { return normalize(Vec3{u(g) - 0.5f, u(g) - 0.5f, u(g) - 0.5f}); };
  Particles p;
  for (size_t q = 0; q < pairs; ++q) {
    const Vec3 c{10.0f * (q % 100), 10.0f * (q / 100), 3.0f};
    const float ri = 0.1f + 0.2f * u(g), rj = 0.1f + 0.2f * u(g);
    const Vec3 n = uv();
    const float d = (0.05f + 0.9f * u(g)) * (ri + rj);  // overlapping
    const Vec3 vi = (8.0f * u(g)) * uv(), vj0 = (8.0f * u(g)) * uv();
    // Make j approach i along n: (vj - vi) . n < 0.
    Vec3 vj = vj0;
    const float vn = dot(vj - vi, n);
    if (vn >= -0.01f) vj = vj - (vn + 0.1f + 3.0f * u(g)) * n;
    const float mi = std::pow(10.0f, 3.0f * u(g) - 1.0f), mj = std::pow(10.0f, 3.0f * u(g) - 1.0f);
    p.push(c, vi, ri, mi, static_cast<uint32_t>(2 * q));
    p.push(c + d * n, vj, rj, mj, static_cast<uint32_t>(2 * q + 1));
  }
  return p;
}

std::vector<std::pair<uint32_t, uint32_t>> consecutive_pairs(size_t pairs) {
  std::vector<std::pair<uint32_t, uint32_t>> out;
  for (uint32_t q = 0; q < pairs; ++q) out.push_back({2 * q, 2 * q + 1});
  return out;
}

}  // namespace

// ---------------------------------------------------------------- particle-particle

TEST(CollideParticles, ConservesMomentumAndAppliesRestitutionOnRandomPairs) {
  const size_t kPairs = 4000;
  for (float e : {0.0f, 0.3f, 0.75f, 1.0f}) {
    Particles p = random_pairs(kPairs, 11 + static_cast<uint64_t>(e * 100));
    const Particles before = p;
    const NeighborList nl = list_of(p.size(), consecutive_pairs(kPairs));
    const size_t contacts = collide_particles(with_e(e), p, nl);
    EXPECT_EQ(contacts, 2 * kPairs) << "every pair overlaps and approaches, counted twice";
    double worst_p = 0, worst_n = 0, worst_t = 0;
    size_t hit_count = 0;
    for (size_t q = 0; q < kPairs; ++q) {
      const size_t i = 2 * q, j = 2 * q + 1;
      const double mi = before.mass[i], mj = before.mass[j];
      const D3 vi0 = d3(vel(before, i)), vj0 = d3(vel(before, j));
      const D3 vi1 = d3(vel(p, i)), vj1 = d3(vel(p, j));
      // Linear momentum: exact up to float rounding of the velocities.
      const D3 dp{mi * (vi1.x - vi0.x) + mj * (vj1.x - vj0.x), mi * (vi1.y - vi0.y) + mj * (vj1.y - vj0.y),
                  mi * (vi1.z - vi0.z) + mj * (vj1.z - vj0.z)};
      const double scale = mi * dlen(vi0) + mj * dlen(vj0) + 1e-30;
      worst_p = std::max(worst_p, dlen(dp) / scale);
      // Relative normal velocity becomes -e times the approach speed; the relative
      // tangential velocity is unchanged.
      const Vec3 dxv = pos(before, j) - pos(before, i);
      const D3 n = d3(normalize(dxv));
      const D3 rel0{vj0.x - vi0.x, vj0.y - vi0.y, vj0.z - vi0.z};
      const D3 rel1{vj1.x - vi1.x, vj1.y - vi1.y, vj1.z - vi1.z};
      const double vn0 = ddot(rel0, n), vn1 = ddot(rel1, n);
      ASSERT_LT(vn0, 0.0) << "test setup: pair " << q << " approaches";
      const double vscale = dlen(vi0) + dlen(vj0);
      worst_n = std::max(worst_n, std::abs(vn1 - (-e * vn0)) / vscale);
      const D3 t0{rel0.x - vn0 * n.x, rel0.y - vn0 * n.y, rel0.z - vn0 * n.z};
      const D3 t1{rel1.x - vn1 * n.x, rel1.y - vn1 * n.y, rel1.z - vn1 * n.z};
      worst_t = std::max(worst_t, dlen({t1.x - t0.x, t1.y - t0.y, t1.z - t0.z}) / vscale);
      // kHit marks a velocity change above the frozen speed (a wake-up); nothing
      // else moved.
      for (size_t k : {i, j}) {
        const double dv = dlen({p.vx[k] - double(before.vx[k]), p.vy[k] - double(before.vy[k]),
                                p.vz[k] - double(before.vz[k])});
        const double wake = CollisionSettings{}.frozen_speed;
        if (std::abs(dv - wake) > 0.01 * wake) {
          EXPECT_EQ(bool(p.flags[k] & kHit), dv > wake) << "pair " << q << " dv " << dv;
          hit_count += dv > wake;
        }
      }
      ASSERT_EQ(p.x[i], before.x[i]);
      ASSERT_EQ(p.z[j], before.z[j]);
    }
    EXPECT_LT(worst_p, 2e-6) << "momentum, e = " << e;
    EXPECT_LT(worst_n, 2e-6) << "normal restitution, e = " << e;
    EXPECT_LT(worst_t, 2e-6) << "tangential relative velocity, e = " << e;
    EXPECT_GT(hit_count, kPairs) << "most collisions are strong enough to set kHit";
  }
}

TEST(CollideParticles, MomentumConservedInDenseClusters) {
  // Many particles overlapping many others at once: the sum of all impulses is zero.
  std::mt19937_64 g(5);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (int trial = 0; trial < 20; ++trial) {
    Particles p;
    for (uint32_t k = 0; k < 60; ++k)
      p.push({2.0f * u(g), 2.0f * u(g), 2.0f * u(g)},
             {10.0f * (u(g) - 0.5f), 10.0f * (u(g) - 0.5f), 10.0f * (u(g) - 0.5f)},
             0.15f + 0.2f * u(g), std::pow(10.0f, 2.0f * u(g)), k);
    const NeighborList nl = list_of(p.size(), pairs_within(p, 0.7f));
    const Particles before = p;
    const size_t contacts = collide_particles(with_e(0.4f), p, nl);
    ASSERT_GT(contacts, 20u) << "test setup: the cluster has collisions";
    double px = 0, py = 0, pz = 0, scale = 0;
    for (size_t k = 0; k < p.size(); ++k) {
      px += double(p.mass[k]) * (double(p.vx[k]) - before.vx[k]);
      py += double(p.mass[k]) * (double(p.vy[k]) - before.vy[k]);
      pz += double(p.mass[k]) * (double(p.vz[k]) - before.vz[k]);
      scale += double(p.mass[k]) * (dlen(d3(vel(before, k))) + dlen(d3(vel(p, k))));
    }
    EXPECT_LT(std::sqrt(px * px + py * py + pz * pz) / scale, 1e-6) << "trial " << trial;
  }
}

TEST(CollideParticles, ElasticHeadOnConservesKineticEnergy) {
  Particles p;
  const float m1 = 2.0f, m2 = 5.0f, v1 = 3.0f, v2 = -1.0f;
  p.push({0, 0, 0}, {v1, 0, 0}, 0.3f, m1, 0);
  p.push({0.5f, 0, 0}, {v2, 0, 0}, 0.3f, m2, 1);
  const NeighborList nl = list_of(2, {{0, 1}});
  EXPECT_EQ(collide_particles(with_e(1.0f), p, nl), 2u);
  const double ke0 = 0.5 * m1 * v1 * v1 + 0.5 * m2 * v2 * v2;
  const double ke1 = 0.5 * m1 * p.vx[0] * p.vx[0] + 0.5 * m2 * p.vx[1] * p.vx[1];
  EXPECT_NEAR(ke1, ke0, 1e-6 * ke0);
  // Textbook 1-D elastic collision.
  EXPECT_NEAR(p.vx[0], ((m1 - m2) * v1 + 2 * m2 * v2) / (m1 + m2), 1e-6);
  EXPECT_NEAR(p.vx[1], ((m2 - m1) * v2 + 2 * m1 * v1) / (m1 + m2), 1e-6);
  EXPECT_EQ(p.vy[0], 0.0f);
  EXPECT_EQ(p.vz[1], 0.0f);
}

TEST(CollideParticles, PerfectlyInelasticLeavesEqualNormalVelocity) {
  // Oblique pair: the line of centres is n = (1, 1, 0)/sqrt2; tangential parts stay.
  Particles p;
  const float m1 = 1.0f, m2 = 4.0f;
  const Vec3 u1{2.0f, 0.5f, 1.0f}, u2{-1.0f, -2.0f, -0.5f};
  p.push({1, 1, 1}, u1, 0.3f, m1, 0);
  p.push({1.3f, 1.3f, 1}, u2, 0.3f, m2, 1);
  const NeighborList nl = list_of(2, {{0, 1}});
  collide_particles(with_e(0.0f), p, nl);
  const Vec3 n = normalize(Vec3{1, 1, 0});
  const Vec3 w1 = vel(p, 0), w2 = vel(p, 1);
  EXPECT_NEAR(dot(w1, n), dot(w2, n), 1e-6);
  // The common normal speed is the centre-of-mass normal speed.
  const float vcm = (m1 * dot(u1, n) + m2 * dot(u2, n)) / (m1 + m2);
  EXPECT_NEAR(dot(w1, n), vcm, 1e-6);
  const Vec3 t1 = u1 - dot(u1, n) * n, t2 = u2 - dot(u2, n) * n;
  EXPECT_NEAR(length((w1 - dot(w1, n) * n) - t1), 0.0f, 1e-6);
  EXPECT_NEAR(length((w2 - dot(w2, n) * n) - t2), 0.0f, 1e-6);
  // Kinetic energy is lost.
  auto ke = [&](Vec3 a, Vec3 b) { return 0.5 * m1 * dot(a, a) + 0.5 * m2 * dot(b, b); };
  EXPECT_LT(ke(w1, w2), ke(u1, u2) - 0.1);
}

TEST(CollideParticles, IntermediateRestitutionBlendsElasticAndInelastic) {
  auto run = [](float e) {
    Particles p;
    p.push({0, 0, 0}, {1.5f, -0.5f, 2.0f}, 0.25f, 3.0f, 0);
    p.push({0.2f, 0.1f, 0.3f}, {-2.0f, 1.0f, -1.0f}, 0.2f, 0.7f, 1);
    const NeighborList nl = list_of(2, {{0, 1}});
    collide_particles(with_e(e), p, nl);
    return p;
  };
  const Particles in = run(0.0f), el = run(1.0f);
  for (float e : {0.25f, 0.5f, 0.8f}) {
    const Particles b = run(e);
    for (size_t k = 0; k < 2; ++k) {
      // The impulse is (1 + e) times the inelastic one: v(e) = (1 - e) v(0) + e v(1).
      EXPECT_NEAR(b.vx[k], (1 - e) * in.vx[k] + e * el.vx[k], 1e-5) << e;
      EXPECT_NEAR(b.vy[k], (1 - e) * in.vy[k] + e * el.vy[k], 1e-5) << e;
      EXPECT_NEAR(b.vz[k], (1 - e) * in.vz[k] + e * el.vz[k], 1e-5) << e;
    }
    // The normal relative speed after is e times the approach speed.
    const Vec3 n = normalize(Vec3{0.2f, 0.1f, 0.3f});
    const float vn0 = dot(Vec3{-3.5f, 1.5f, -3.0f}, n);
    EXPECT_NEAR(dot(vel(b, 1) - vel(b, 0), n), -e * vn0, 1e-5);
  }
}

TEST(CollideParticles, SeparatingAndDistantPairsAreUntouched) {
  Particles p;
  // 0-1: overlapping but separating.
  p.push({0, 0, 0}, {-1, 0, 0}, 0.3f, 1, 0);
  p.push({0.4f, 0, 0}, {1, 0.5f, 0}, 0.3f, 2, 1);
  // 2-3: approaching fast but not overlapping (gap of 1 mm).
  p.push({5, 0, 0}, {10, 0, 0}, 0.3f, 1, 2);
  p.push({5.601f, 0, 0}, {-10, 0, 0}, 0.3f, 1, 3);
  // 4-5: overlapping with zero normal relative speed (sliding past).
  p.push({10, 0, 0}, {0, 1, 0}, 0.3f, 1, 4);
  p.push({10.5f, 0, 0}, {0, -1, 0}, 0.3f, 1, 5);
  // 6-7: a colliding pair next to them, so the call does something.
  p.push({20, 0, 0}, {1, 0, 0}, 0.3f, 1, 6);
  p.push({20.5f, 0, 0}, {-1, 0, 0}, 0.3f, 1, 7);
  p.flags[0] = kFrozen;
  const Particles before = p;
  const NeighborList nl = list_of(p.size(), {{0, 1}, {2, 3}, {4, 5}, {6, 7}});
  EXPECT_EQ(collide_particles(with_e(0.5f), p, nl), 2u);
  for (size_t k = 0; k < 6; ++k) {
    EXPECT_EQ(p.vx[k], before.vx[k]) << k;
    EXPECT_EQ(p.vy[k], before.vy[k]) << k;
    EXPECT_EQ(p.vz[k], before.vz[k]) << k;
    EXPECT_EQ(p.flags[k], before.flags[k]) << k;
  }
  EXPECT_NE(p.vx[6], before.vx[6]);
  EXPECT_EQ(p.flags[6], kHit);
  EXPECT_EQ(p.flags[7], kHit);
}

TEST(CollideParticles, ResultIndependentOfParticleAndListOrder) {
  // A cluster where most particles touch several others at once: every impulse is
  // computed from the velocities before the call (a Jacobi sum), so the result
  // matches a double-precision reference and does not change when the particles or
  // the neighbour rows are reordered.
  std::mt19937_64 g(17);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  Particles p;
  for (uint32_t k = 0; k < 80; ++k)
    p.push({2.5f * u(g), 2.5f * u(g), 2.5f * u(g)},
           {6.0f * (u(g) - 0.5f), 6.0f * (u(g) - 0.5f), 6.0f * (u(g) - 0.5f)}, 0.2f + 0.15f * u(g),
           0.5f + 5.0f * u(g), k);
  const float e = 0.6f;
  const auto pairs = pairs_within(p, 0.8f);
  // Reference: sum of the pair impulses from the initial velocities, in double.
  std::vector<D3> ref(p.size());
  for (size_t k = 0; k < p.size(); ++k) ref[k] = d3(vel(p, k));
  size_t colliding = 0;
  std::vector<int> hits(p.size(), 0);
  for (auto [i, j] : pairs) {
    const D3 d{double(p.x[j]) - p.x[i], double(p.y[j]) - p.y[i], double(p.z[j]) - p.z[i]};
    const double dist = dlen(d);
    if (dist >= double(p.radius[i]) + p.radius[j]) continue;
    const D3 n{d.x / dist, d.y / dist, d.z / dist};
    const double vn = (double(p.vx[j]) - p.vx[i]) * n.x + (double(p.vy[j]) - p.vy[i]) * n.y +
                      (double(p.vz[j]) - p.vz[i]) * n.z;
    if (vn >= 0) continue;
    ++colliding;
    ++hits[i];
    ++hits[j];
    const double mi = p.mass[i], mj = p.mass[j], J = (1 + e) * mi * mj / (mi + mj) * vn;
    ref[i] = {ref[i].x + J / mi * n.x, ref[i].y + J / mi * n.y, ref[i].z + J / mi * n.z};
    ref[j] = {ref[j].x - J / mj * n.x, ref[j].y - J / mj * n.y, ref[j].z - J / mj * n.z};
  }
  ASSERT_GT(colliding, 30u) << "test setup";
  ASSERT_GT(*std::max_element(hits.begin(), hits.end()), 2) << "test setup: multi-contacts";

  Particles a = p;
  EXPECT_EQ(collide_particles(with_e(e), a, list_of(a.size(), pairs)), 2 * colliding);
  const double wake = CollisionSettings{}.frozen_speed;
  for (size_t k = 0; k < a.size(); ++k) {
    const D3 v = d3(vel(a, k));
    EXPECT_LT(dlen({v.x - ref[k].x, v.y - ref[k].y, v.z - ref[k].z}), 2e-5) << k;
    const double dv = dlen({ref[k].x - p.vx[k], ref[k].y - p.vy[k], ref[k].z - p.vz[k]});
    if (std::abs(dv - wake) > 0.01 * wake) {
      EXPECT_EQ(bool(a.flags[k] & kHit), dv > wake) << k;
    }
    if (hits[k] == 0) {
      EXPECT_EQ(a.flags[k], 0) << k;
    }
  }

  // Shuffle the particles and the order of the pairs (so every row is reordered).
  std::vector<uint32_t> perm(p.size());
  std::iota(perm.begin(), perm.end(), 0u);
  std::shuffle(perm.begin(), perm.end(), g);
  Particles b = p;
  b.permute(perm);  // new index k holds old particle perm[k]
  std::vector<uint32_t> where(p.size());
  for (uint32_t k = 0; k < perm.size(); ++k) where[perm[k]] = k;
  auto shuffled = pairs;
  std::shuffle(shuffled.begin(), shuffled.end(), g);
  for (auto& [i, j] : shuffled) {
    i = where[i];
    j = where[j];
    if (g() & 1) std::swap(i, j);
  }
  EXPECT_EQ(collide_particles(with_e(e), b, list_of(b.size(), shuffled)), 2 * colliding);
  for (size_t k = 0; k < b.size(); ++k) {
    const size_t o = perm[k];
    EXPECT_NEAR(b.vx[k], a.vx[o], 1e-5) << o;
    EXPECT_NEAR(b.vy[k], a.vy[o], 1e-5) << o;
    EXPECT_NEAR(b.vz[k], a.vz[o], 1e-5) << o;
    EXPECT_EQ(b.flags[k], a.flags[o]) << o;
  }
}

TEST(CollideParticles, GentleContactChangesVelocityWithoutHit) {
  // A resting stack: contacts that change the velocity by less than the frozen
  // speed still exchange momentum but do not set kHit (they do not wake particles).
  CollisionSettings s = with_e(0.3f);
  Particles p;
  p.push({0, 0, 0}, {0.01f, 0, 0}, 0.3f, 1, 0);
  p.push({0.5f, 0, 0}, {-0.01f, 0, 0}, 0.3f, 1, 1);
  p.flags = {kFrozen, kFrozen};
  p.budget = {1.0f, 1.0f};
  EXPECT_EQ(collide_particles(s, p, list_of(2, {{0, 1}})), 2u);
  EXPECT_NEAR(p.vx[0], -0.3f * 0.01f, 1e-7);  // dv = 1.3 * 0.01 < 0.05
  EXPECT_NEAR(p.vx[1], 0.3f * 0.01f, 1e-7);
  EXPECT_EQ(p.flags[0], kFrozen);
  EXPECT_EQ(p.flags[1], kFrozen);
  classify_frozen(s, p);
  EXPECT_EQ(p.flags[0], kFrozen);
  // The same pair at 1 m/s: a real hit.
  p.vx = {0.5f, -0.5f};
  collide_particles(s, p, list_of(2, {{0, 1}}));
  EXPECT_EQ(p.flags[0], kFrozen | kHit);
  EXPECT_EQ(p.flags[1], kFrozen | kHit);
  classify_frozen(s, p);
  EXPECT_EQ(p.flags[0], kHit) << "a hit particle is no longer frozen";
}

TEST(CollideParticles, SetsHitAndKeepsOtherFlags) {
  Particles p;
  p.push({0, 0, 0}, {1, 0, 0}, 0.3f, 1, 0);
  p.push({0.5f, 0, 0}, {0, 0, 0}, 0.3f, 1, 1);
  p.push({3, 0, 0}, {0, 0, 0}, 0.3f, 1, 2);
  p.flags = {kTouched, kFrozen, kFrozen};
  collide_particles(with_e(0.3f), p, list_of(3, {{0, 1}, {1, 2}}));
  EXPECT_EQ(p.flags[0], kTouched | kHit);
  EXPECT_EQ(p.flags[1], kFrozen | kHit);
  EXPECT_EQ(p.flags[2], kFrozen);  // listed neighbour, too far to touch
}

// ---------------------------------------------------------------- particle-terrain

namespace {

// A plane h = h0 + sx x + sy y sampled on n x n points over [x0, x0 + (n-1) d]^2;
// bilinear interpolation reproduces it exactly.
Heightfield plane(float h0, float sx, float sy, int n = 21, double d = 1.0, double x0 = -10) {
  std::vector<float> h(static_cast<size_t>(n) * n);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i)
      h[static_cast<size_t>(j) * n + i] =
          h0 + sx * static_cast<float>(x0 + i * d) + sy * static_cast<float>(x0 + j * d);
  return Heightfield(n, n, d, d, x0, x0, std::move(h));
}

Particles one(Vec3 x, Vec3 v, float r) {
  Particles p;
  p.push(x, v, r, 1.0f, 0);
  return p;
}

// Checks a single bounce on the plane h = h0 + sx x + sy y against the analytic
// answer: contact where the path reaches clearance 0, the normal velocity reversed
// times the restitution, the tangential one kept minus the friction fraction, and the
// rest of the step travelled at the new speed from the contact.
// The contact is located to within 2^-iterations of the path, or to within
// contact_tolerance * r along it, whichever stops the bisection first; the final
// position is checked to the matching tolerance.
void check_plane_bounce(float h0, float sx, float sy, Vec3 a, Vec3 v, float r, float dt,
                        int iterations, float contact_tolerance,
                        float friction = CollisionSettings{}.terrain_friction) {
  SCOPED_TRACE(testing::Message() << "slope (" << sx << ", " << sy << "), iterations " << iterations
                                  << ", contact tolerance " << contact_tolerance << ", friction "
                                  << friction);
  const Heightfield hf = plane(h0, sx, sy);
  CollisionSettings s;
  s.bisection_iterations = iterations;
  s.contact_tolerance = contact_tolerance;
  s.terrain_friction = friction;
  const Vec3 b = a + dt * v;
  Particles p = one(b, v, r);
  ASSERT_GT(hf.clearance(a, r), 0.0f) << "test setup: starts clear";
  ASSERT_LT(hf.clearance(b, r), 0.0f) << "test setup: ends inside";
  ASSERT_TRUE(collide_terrain(s, hf, p, 0, a, dt));
  EXPECT_EQ(p.flags[0], kTouched);

  // Analytic contact: g(t) = g(a) + t (dz - sx dx - sy dy) = 0, linear in t.
  const double ga = double(a.z) - r - (h0 + sx * double(a.x) + sy * double(a.y));
  const D3 d{double(b.x) - a.x, double(b.y) - a.y, double(b.z) - a.z};
  const double ts = ga / -(d.z - sx * d.x - sy * d.y);
  const D3 c{a.x + ts * d.x, a.y + ts * d.y, a.z + ts * d.z};
  const double nl = std::sqrt(1.0 + double(sx) * sx + double(sy) * sy);
  const D3 n{-sx / nl, -sy / nl, 1.0 / nl};
  const D3 v0 = d3(v);
  const double vn = ddot(v0, n);
  ASSERT_LT(vn, 0.0);
  // Friction is a drag rate on the tangential part, applied once per step in contact.
  const double e = s.terrain_restitution, keep = std::exp(-double(s.terrain_friction) * dt);
  const D3 vt{v0.x - vn * n.x, v0.y - vn * n.y, v0.z - vn * n.z};
  const D3 v1{keep * vt.x - e * vn * n.x, keep * vt.y - e * vn * n.y, keep * vt.z - e * vn * n.z};
  const double rest = dt * (1 - ts);
  const D3 x1{c.x + rest * v1.x, c.y + rest * v1.y, c.z + rest * v1.z};
  // Error of the contact parameter t, and what it does to the final position.
  const double len = dlen(d);
  const double terr = std::max(std::ldexp(1.0, -iterations), double(contact_tolerance) * r / len);
  const double tol = 1.05 * terr * (len + dt * dlen(v1)) + 2e-6;

  EXPECT_NEAR(p.vx[0], v1.x, 1e-4);
  EXPECT_NEAR(p.vy[0], v1.y, 1e-4);
  EXPECT_NEAR(p.vz[0], v1.z, 1e-4);
  // Normal speed reversed and scaled by e; tangential speed times exp(-friction dt).
  const D3 w = d3(vel(p, 0));
  EXPECT_NEAR(ddot(w, n), -e * vn, 1e-4);
  const D3 wt{w.x - ddot(w, n) * n.x, w.y - ddot(w, n) * n.y, w.z - ddot(w, n) * n.z};
  EXPECT_NEAR(dlen(wt), keep * dlen(vt), 1e-4);
  // Final position: contact point plus the rest of the step at the new speed.
  EXPECT_NEAR(p.x[0], x1.x, tol);
  EXPECT_NEAR(p.y[0], x1.y, tol);
  EXPECT_NEAR(p.z[0], x1.z, tol);
  // The path after the bounce has length |v1| (1 - t) dt from the contact.
  const D3 moved{p.x[0] - c.x, p.y[0] - c.y, p.z[0] - c.z};
  EXPECT_NEAR(dlen(moved), dlen(v1) * rest, tol);
  EXPECT_GT(hf.clearance(pos(p, 0), r), 0.0f) << "ends above the surface";
}

}  // namespace

TEST(CollideTerrain, BounceOnFlatPlaneMatchesAnalyticPath) {
  // Falls onto h = 2 at 10 m/s with 2 m/s sideways; contact at t* = 0.7 of the path.
  const float r = 0.25f, dt = 0.1f;
  const Vec3 v{2.0f, 1.0f, -10.0f};
  const Vec3 a{3.0f, 4.0f, 2.0f + r + 0.7f};
  // The default bisection (12 iterations, 1% of the radius), then a tight one.
  const CollisionSettings def;
  check_plane_bounce(2.0f, 0, 0, a, v, r, dt, def.bisection_iterations, def.contact_tolerance);
  check_plane_bounce(2.0f, 0, 0, a, v, r, dt, 30, 0.0f);
  check_plane_bounce(2.0f, 0, 0, a, v, r, dt, 30, 0.0f, 4.0f);  // strong bed friction

  // Explicitly, for the flat plane: vz reversed times e, vx, vy times exp(-f dt).
  const Heightfield hf = plane(2.0f, 0, 0);
  CollisionSettings s;
  s.terrain_friction = 3.0f;
  Particles p = one(a + dt * v, v, r);
  ASSERT_TRUE(collide_terrain(s, hf, p, 0, a, dt));
  const float keep = std::exp(-3.0f * dt);
  EXPECT_NEAR(p.vz[0], -s.terrain_restitution * v.z, 1e-6);
  EXPECT_NEAR(p.vx[0], keep * v.x, 1e-6);
  EXPECT_NEAR(p.vy[0], keep * v.y, 1e-6);
  EXPECT_LT(std::abs(p.vx[0]), 0.8f * std::abs(v.x)) << "friction slowed it";
  EXPECT_GT(p.z[0], 2.0f + r);
}

TEST(CollideTerrain, SlidingFrictionDoesNotDependOnStepLength) {
  // A particle pressed onto a flat bed (vz reset to -1 m/s each step) slides at
  // 3 m/s; after 1 s in contact its speed is 3 exp(-friction * 1 s) whatever dt.
  const Heightfield hf = plane(0.0f, 0, 0);
  CollisionSettings s;
  s.terrain_friction = 0.8f;
  for (int steps : {20, 40, 160}) {
    const float dt = 1.0f / static_cast<float>(steps), r = 0.25f;
    Particles p = one({-5.0f, 0.0f, r + 1e-3f}, {3.0f, 0, -1.0f}, r);
    int contacts = 0;
    for (int k = 0; k < steps; ++k) {
      const Vec3 a = pos(p, 0);
      p.vz[0] = -1.0f;
      p.x[0] += dt * p.vx[0];
      p.y[0] += dt * p.vy[0];
      p.z[0] += dt * p.vz[0];
      contacts += collide_terrain(s, hf, p, 0, a, dt) ? 1 : 0;
      ASSERT_GE(hf.clearance(pos(p, 0), r), -1e-6f);
    }
    EXPECT_EQ(contacts, steps) << "in contact every step";
    EXPECT_NEAR(p.vx[0], 3.0f * std::exp(-0.8f), 1e-4) << steps << " steps";
    EXPECT_NEAR(p.vy[0], 0.0f, 1e-7);
  }
}

TEST(CollideTerrain, BounceOnTiltedPlaneUsesSurfaceNormal) {
  const float r = 0.2f;
  const CollisionSettings def;
  check_plane_bounce(1.0f, 0.4f, -0.25f, {1.0f, -2.0f, 5.0f}, {3.0f, -1.0f, -20.0f}, r, 0.2f, 30,
                     0.0f);
  check_plane_bounce(1.0f, 0.4f, -0.25f, {1.0f, -2.0f, 5.0f}, {3.0f, -1.0f, -20.0f}, r, 0.2f,
                     def.bisection_iterations, def.contact_tolerance);
  check_plane_bounce(1.0f, -0.8f, 0.3f, {-2.0f, 1.0f, 5.0f}, {-6.0f, 4.0f, -9.0f}, r, 0.25f, 30,
                     0.0f, 2.0f);
  // Sliding up a slope with a small normal approach: friction only on the tangent.
  check_plane_bounce(0.0f, 0.5f, 0.0f, {2.0f, 0.0f, 1.3f}, {4.0f, 0.0f, 1.0f}, r, 0.2f, 30, 0.0f);
}

TEST(CollideTerrain, ClearPathIsUntouched) {
  const Heightfield hf = plane(0.0f, 0.1f, 0.0f);
  CollisionSettings s;
  const Vec3 a{0, 0, 3}, v{5, 1, -4};
  Particles p = one(a + 0.2f * v, v, 0.3f);
  const Particles before = p;
  EXPECT_FALSE(collide_terrain(s, hf, p, 0, a, 0.2f));
  EXPECT_EQ(p.flags[0], 0);
  EXPECT_EQ(p.x[0], before.x[0]);
  EXPECT_EQ(p.z[0], before.z[0]);
  EXPECT_EQ(p.vz[0], before.vz[0]);
}

TEST(CollideTerrain, FastParticleDoesNotPassThroughThinRidge) {
  // Flat ground at 0 with a ridge one sample wide (0.2 m at the base, 10 m high) at
  // x = 5; particles cross 10-20 m per step, starting west of it and ending east
  // of it, both ends well clear of the ground.
  const int nx = 101, ny = 21;
  const double d = 0.1;
  std::vector<float> h(static_cast<size_t>(nx) * ny, 0.0f);
  for (int j = 0; j < ny; ++j) h[static_cast<size_t>(j) * nx + 50] = 10.0f;
  const Heightfield hf(nx, ny, d, d, 0.0, 0.0, h);
  CollisionSettings s;
  std::mt19937_64 g(3);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  int n = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    const float r = 0.2f + 0.1f * u(g);
    const Vec3 a{0.5f + 3.5f * u(g), 0.3f + 1.4f * u(g), 1.0f + 5.0f * u(g)};
    const Vec3 b{6.0f + 3.5f * u(g), 0.3f + 1.4f * u(g), 1.0f + 5.0f * u(g)};
    const float dt = 0.05f + 0.05f * u(g);
    const Vec3 v = (1.0f / dt) * (b - a);
    Particles p = one(b, v, r);
    ASSERT_TRUE(collide_terrain(s, hf, p, 0, a, dt)) << trial;
    ++n;
    EXPECT_LT(p.x[0], 5.0f) << "crossed the ridge, trial " << trial;
    EXPECT_LT(p.vx[0], 0.0f) << "bounced back, trial " << trial;
    EXPECT_GE(hf.clearance(pos(p, 0), r), -1e-5f) << trial;
    EXPECT_EQ(p.flags[0], kTouched);
  }
  EXPECT_EQ(n, 2000);
}

// A path whose two ends are clear but whose middle cuts through a sharp bilinear
// crest: sampling the path at fixed steps would miss it; first_contact checks each
// piece between grid lines where its clearance is lowest.
TEST(CollideTerrain, PathGrazingACrestTipTouchesIt) {
  // The thin ridge again: both ends of the path clear, the crest 0.75 m into the
  // sphere between them.
  const int nx = 101, ny = 21;
  std::vector<float> h(static_cast<size_t>(nx) * ny, 0.0f);
  for (int j = 0; j < ny; ++j) h[static_cast<size_t>(j) * nx + 50] = 10.0f;
  const Heightfield ridge(nx, ny, 0.1, 0.1, 0.0, 0.0, h);
  const float r = 0.25f;
  const Vec3 a{4.96f, 1.0f, 9.5f}, b{5.06f, 1.0f, 9.5f};
  ASSERT_GT(ridge.clearance(a, r), 0.0f);
  ASSERT_GT(ridge.clearance(b, r), 0.0f);
  ASSERT_LT(ridge.clearance({5.0f, 1.0f, 9.5f}, r), -0.5f);
  EXPECT_GE(ridge.first_contact(a, b, r), 0.0f);

  // Short paths hugging a rough surface: whenever a dense scan finds the path
  // inside, first_contact reports a contact.
  GeneratorSettings gs;
  gs.kind = "plane";
  gs.roughness = 1.5;
  gs.cells_x = gs.cells_y = 31;
  const Heightfield hf = generate_terrain(gs);
  std::mt19937_64 g(4);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  int missed = 0, inside = 0;
  for (int trial = 0; trial < 20000; ++trial) {
    const float len = 0.2f + 3.0f * u(g), th = 6.2831853f * u(g);
    Vec3 p{5 + 50 * u(g), 5 + 50 * u(g), 0};
    Vec3 q{p.x + len * std::cos(th), p.y + len * std::sin(th), 0};
    p.z = hf.height(p.x, p.y) + r + 0.02f * len * u(g);
    q.z = hf.height(q.x, q.y) + r + 0.02f * len * u(g);
    float lo = 1e30f;
    for (int k = 0; k <= 1000; ++k) lo = std::min(lo, hf.clearance(p + (k / 1000.0f) * (q - p), r));
    if (lo > -1e-4f) continue;
    ++inside;
    if (hf.first_contact(p, q, r) < 0) ++missed;
  }
  ASSERT_GT(inside, 100) << "test setup";
  EXPECT_EQ(missed, 0) << "of " << inside << " paths that enter the terrain";
}

TEST(CollideTerrain, EndsAboveSurfaceWhenPathEndsFarBelow) {
  // A particle driven far into a rough surface in one step ends on or above it.
  GeneratorSettings gs;
  gs.kind = "plane";
  gs.roughness = 1.5;
  gs.cells_x = gs.cells_y = 61;
  const Heightfield hf = generate_terrain(gs);
  CollisionSettings s;
  std::mt19937_64 g(9);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (int trial = 0; trial < 3000; ++trial) {
    const float r = 0.2f + 0.1f * u(g);
    Vec3 a{5 + 50 * u(g), 5 + 50 * u(g), 0};
    a.z = hf.height(a.x, a.y) + r + 3.0f * u(g) + 1e-3f;
    Vec3 b{a.x + 4 * (u(g) - 0.5f), a.y + 4 * (u(g) - 0.5f), 0};
    b.z = hf.height(b.x, b.y) - 5.0f - 20.0f * u(g);
    const float dt = 0.02f;
    Particles p = one(b, (1.0f / dt) * (b - a), r);
    ASSERT_TRUE(collide_terrain(s, hf, p, 0, a, dt));
    ASSERT_GE(hf.clearance(pos(p, 0), r), -1e-5f) << trial;
    ASSERT_TRUE(std::isfinite(p.vx[0]) && std::isfinite(p.vy[0]) && std::isfinite(p.vz[0]));
  }
}

// ---------------------------------------------------------------- frozen particles

namespace {

Model rough_model(bool frozen) {
  Model m;
  GeneratorSettings gs;
  gs.kind = "plane";
  gs.slope = 1.5;  // steeper than 1: horizontal motion uses clearance faster than its length
  gs.roughness = 0.4;
  gs.cells_x = gs.cells_y = 61;
  m.terrain = generate_terrain(gs);
  m.collision.frozen = frozen;
  return m;
}

struct FrozenRun {
  Particles p;
  Counters c;
  uint64_t touched = 0, frozen_steps = 0;
};

// Slow particles just above a rough slope, moved by a random walk that keeps them
// below the frozen speed and drifts them into the surface; the same random numbers
// whether or not the shortcut is on.
FrozenRun frozen_walk(const Model& m, int steps) {
  FrozenRun r;
  std::mt19937_64 g(21);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const float vmax = 0.9f * m.collision.frozen_speed;
  for (uint32_t k = 0; k < 3000; ++k) {
    const float rad = 0.2f + 0.1f * u(g);
    Vec3 x{5 + 50 * u(g), 5 + 50 * u(g), 0};
    x.z = m.terrain.height(x.x, x.y) + rad + 0.002f + 0.15f * u(g);
    r.p.push(x, {0, 0, 0}, rad, 1.0f, k);
  }
  const size_t n = r.p.size();
  r.p.budget.assign(n, 0.0f);
  const float dt = 0.02f;
  std::vector<float> x0, y0, z0;
  for (int st = 0; st < steps; ++st) {
    x0 = r.p.x;
    y0 = r.p.y;
    z0 = r.p.z;
    for (size_t k = 0; k < n; ++k) {
      // New velocity: half the old one (bounces included) plus a random push,
      // mostly uphill (+y) and slightly down, capped below the frozen speed.
      Vec3 v{0.5f * r.p.vx[k], 0.5f * r.p.vy[k], 0.5f * r.p.vz[k]};
      v = v + Vec3{vmax * (u(g) - 0.5f), vmax * (u(g) - 0.2f), vmax * (0.2f * u(g) - 0.25f)};
      const float sp = length(v);
      if (sp > vmax) v = (vmax / sp) * v;
      r.p.vx[k] = v.x;
      r.p.vy[k] = v.y;
      r.p.vz[k] = v.z;
      r.p.x[k] += dt * v.x;
      r.p.y[k] += dt * v.y;
      r.p.z[k] += dt * v.z;
      r.p.flags[k] &= kFrozen;  // as step() does before the collide stage
      if (r.p.flags[k] & kFrozen) ++r.frozen_steps;
    }
    collide_terrain_all(m, r.p, x0.data(), y0.data(), z0.data(), dt, r.c);
    for (size_t k = 0; k < n; ++k) r.touched += (r.p.flags[k] & kTouched) ? 1 : 0;
    classify_frozen(m.collision, r.p);
  }
  return r;
}

}  // namespace

TEST(CollideTerrainAll, FrozenShortcutGivesSamePositionsAsFullTest) {
  OneThread one_thread;
  const int steps = 300;
  const Model on = rough_model(true), off = rough_model(false);
  ASSERT_GT(on.terrain.slope_bound(), 1.5f) << "test setup: a rough slope steeper than 1";
  const FrozenRun a = frozen_walk(on, steps);
  const FrozenRun b = frozen_walk(off, steps);
  const size_t n = a.p.size();
  // The walk reaches the surface often, and the shortcut skips many tests.
  EXPECT_GT(b.touched, n) << "test setup: particles touch the terrain";
  EXPECT_GT(a.touched, n);
  EXPECT_GT(a.c.terrain_skipped, n * steps / 10) << "the shortcut is used";
  EXPECT_EQ(a.c.terrain_skipped + a.c.terrain_tests, n * steps);
  EXPECT_EQ(b.c.terrain_skipped, 0u) << "collision.frozen = false disables the shortcut";
  EXPECT_EQ(b.c.terrain_tests, n * steps);
  EXPECT_EQ(b.frozen_steps, 0u);
  EXPECT_GT(a.frozen_steps, n * steps / 10);
  // Identical motion: a skipped test would have found no contact.
  size_t differ = 0;
  for (size_t k = 0; k < n; ++k) {
    if (a.p.x[k] != b.p.x[k] || a.p.y[k] != b.p.y[k] || a.p.z[k] != b.p.z[k] ||
        a.p.vx[k] != b.p.vx[k] || a.p.vy[k] != b.p.vy[k] || a.p.vz[k] != b.p.vz[k])
      ++differ;
    EXPECT_GE(on.terrain.clearance(pos(a.p, k), a.p.radius[k]), -1e-5f) << k;
  }
  EXPECT_EQ(differ, 0u);
  RecordProperty("touched", static_cast<int>(a.touched));
  RecordProperty("skipped", static_cast<int>(a.c.terrain_skipped));
  RecordProperty("tests", static_cast<int>(a.c.terrain_tests));
}

TEST(CollideTerrainAll, FrozenParticleThatMovesPastItsBudgetIsTested) {
  Model m = rough_model(true);
  const float r = 0.25f;
  const Vec3 a{21.0f, 32.0f, m.terrain.height(21.0f, 32.0f) + r + 0.01f};
  Particles p = one(a, {0, 0, -0.04f}, r);
  p.budget[0] = 0.01f;
  p.flags[0] = kFrozen;
  // Moved 2 cm down: through the surface, beyond the 1 cm budget.
  p.z[0] = a.z - 0.02f;
  Counters c;
  collide_terrain_all(m, p, &a.x, &a.y, &a.z, 0.5f, c);
  EXPECT_EQ(c.terrain_tests, 1u);
  EXPECT_EQ(c.terrain_skipped, 0u);
  EXPECT_TRUE(p.flags[0] & kTouched);
  EXPECT_GE(m.terrain.clearance(pos(p, 0), r), -1e-5f);

  // Within its budget (a distance to travel) it is skipped and its budget shrinks
  // by the distance moved.
  Particles q = one(a, {0, 0, 0.01f}, r);
  q.budget[0] = 0.5f;
  q.flags[0] = kFrozen;
  q.z[0] = a.z + 0.01f;
  Counters c2;
  collide_terrain_all(m, q, &a.x, &a.y, &a.z, 0.5f, c2);
  EXPECT_EQ(c2.terrain_skipped, 1u);
  EXPECT_EQ(c2.terrain_tests, 0u);
  EXPECT_NEAR(q.budget[0], 0.5f - 0.01f, 1e-5);
  EXPECT_EQ(q.flags[0], kFrozen);

  // After a full test the budget is (clearance - 1e-4 m) / (1 + L), L the local
  // slope bound over the square of half-side `clearance` around the particle.
  for (float above : {0.3f, 2.0f}) {
    const Vec3 s0{30.0f, 20.0f, m.terrain.height(30.0f, 20.0f) + r + above};
    Particles f = one(s0, {0, 0, 0}, r);
    Counters c3;
    collide_terrain_all(m, f, &s0.x, &s0.y, &s0.z, 0.5f, c3);
    EXPECT_EQ(c3.terrain_tests, 1u);
    const float g = m.terrain.clearance(s0, r);
    const float L = m.terrain.slope_bound(s0.x - g, s0.y - g, s0.x + g, s0.y + g);
    EXPECT_GT(L, 1.0f) << "test setup: steep ground";
    EXPECT_LE(L, m.terrain.slope_bound());
    EXPECT_NEAR(f.budget[0], (g - 1e-4f) / (1.0f + L), 1e-6) << above;
  }
}

TEST(ClassifyFrozen, SetsAndResetsFrozen) {
  CollisionSettings s;  // frozen_speed 0.05 m/s
  Particles p;
  const float slow = 0.5f * s.frozen_speed, fast = 2.0f * s.frozen_speed;
  p.push({0, 0, 0}, {slow, 0, 0}, 0.2f, 1, 0);  // 0: slow, budget: freezes
  p.push({0, 0, 0}, {0, fast, 0}, 0.2f, 1, 1);  // 1: frozen, gains speed
  p.push({0, 0, 0}, {0, 0, slow}, 0.2f, 1, 2);  // 2: frozen, hit by a particle
  p.push({0, 0, 0}, {0, 0, 0}, 0.2f, 1, 3);     // 3: frozen, no budget left
  p.push({0, 0, 0}, {0, slow, 0}, 0.2f, 1, 4);  // 4: frozen, touched terrain, stays
  p.budget = {1.0f, 1.0f, 1.0f, 0.0f, 0.3f};
  p.flags = {0, kFrozen, kFrozen | kHit, kFrozen, kFrozen | kTouched};
  classify_frozen(s, p);
  EXPECT_EQ(p.flags[0], kFrozen);
  EXPECT_EQ(p.flags[1], 0) << "gained speed";
  EXPECT_EQ(p.flags[2], kHit) << "hit by another particle";
  EXPECT_EQ(p.flags[3], 0) << "no clearance budget";
  EXPECT_EQ(p.flags[4], kFrozen | kTouched);

  // Slowing down again freezes 1; the shortcut switched off clears everything.
  p.vy[1] = slow;
  classify_frozen(s, p);
  EXPECT_TRUE(p.flags[1] & kFrozen);
  s.frozen = false;
  classify_frozen(s, p);
  for (size_t k = 0; k < p.size(); ++k) EXPECT_FALSE(p.flags[k] & kFrozen) << k;
}

namespace {

// The same rough slope 3 km up: there a float's ulp is 2.4e-4 m, so clearances near
// zero round to either sign (as on real terrain), and the cell pass must still agree.
Model raised(Model m, float by) {
  const Heightfield& t = m.terrain;
  std::vector<float> h = t.heights();
  for (float& v : h) v += by;
  m.terrain = Heightfield(t.nx(), t.ny(), t.dx(), t.dy(), t.x0(), t.y0(), std::move(h));
  return m;
}

// The terrain pass resolves the common paths sixteen at a time inside one cell; it
// must agree with collide_terrain, the general path walk, on every particle: paths
// that stay clear, touch once, cross cells, start far above or end deep inside.
void cell_pass_against_walk(const Model& m) {
  const Heightfield& hf = m.terrain;
  std::mt19937_64 g(5);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  Particles p;
  std::vector<float> x0, y0, z0;
  const float dt = 0.01f;
  for (uint32_t k = 0; k < 6000; ++k) {
    const float r = 0.2f + 0.2f * u(g);
    // One in twenty anywhere about the terrain's extent, some outside it.
    Vec3 a = k % 20 == 1 ? Vec3{-3 + 66 * u(g), -3 + 66 * u(g), 0} : Vec3{3 + 54 * u(g), 3 + 54 * u(g), 0};
    // Most start within a few cm of the surface (the bed layer), some far above.
    const float lift = k % 5 == 0 ? 2.0f * u(g) : 0.03f * u(g) * u(g);
    a.z = hf.height(a.x, a.y) + r + lift;
    // Paths of up to 0.8 m (a cell is 1 m), mostly down into the surface.
    const float reach = k % 7 == 0 ? 0.8f : 0.05f;
    const Vec3 d{reach * (u(g) - 0.5f), reach * (u(g) - 0.5f), -0.06f * u(g) + 0.01f};
    const Vec3 b = a + d;
    p.push(b, (1.0f / dt) * d, r, 1.0f, k);
    x0.push_back(a.x);
    y0.push_back(a.y);
    z0.push_back(a.z);
  }
  const size_t n = p.size();
  p.budget.assign(n, 0.0f);
  Particles walk = p;
  for (size_t k = 0; k < n; ++k) collide_terrain(m.collision, hf, walk, k, {x0[k], y0[k], z0[k]}, dt);
  for (int threads : {1, 2}) {
    test::ThreadScope scope(threads);
    Particles q = p;
    Counters c;
    collide_terrain_all(m, q, x0.data(), y0.data(), z0.data(), dt, c);
    EXPECT_EQ(c.terrain_tests, n);
    // The cell pass takes most of them, and leaves the others to the walk.
    EXPECT_GT(c.terrain_in_cell, n / 2);
    EXPECT_LT(c.terrain_in_cell, n);
    size_t touched = 0, apart = 0;
    for (size_t k = 0; k < n; ++k) {
      const bool hit = (q.flags[k] & kTouched) != 0;
      touched += hit;
      ASSERT_EQ(hit, (walk.flags[k] & kTouched) != 0) << k;
      // The contact is bracketed to the tolerance along the path; where the two
      // round a sample at the contact to different signs, their brackets differ (1 in
      // 6,000 of these paths by more than 1 mm, 8 at 3 km up).
      const float tol = m.collision.contact_tolerance * q.radius[k];
      const float off = length(pos(q, k) - pos(walk, k));
      EXPECT_LE(off, tol) << k;
      apart += off > 1e-3f;
      const float sp = std::max(1.0f, length(Vec3{walk.vx[k], walk.vy[k], walk.vz[k]}));
      EXPECT_NEAR(q.vx[k], walk.vx[k], 1e-4f * sp) << k;
      EXPECT_NEAR(q.vy[k], walk.vy[k], 1e-4f * sp) << k;
      EXPECT_NEAR(q.vz[k], walk.vz[k], 1e-4f * sp) << k;
      ASSERT_GE(hf.clearance(pos(q, k), q.radius[k]), -1e-5f) << k;
    }
    EXPECT_LT(apart, n / 500) << "the two agree but for rounding at the contact";
    EXPECT_GT(touched, n / 3) << "test setup: many paths reach the surface";
    EXPECT_LT(touched, n - n / 10) << "test setup: many stay clear";
  }
}

}  // namespace

TEST(CollideTerrainAll, CellPassAgreesWithThePathWalk) {
  cell_pass_against_walk(rough_model(false));
  cell_pass_against_walk(raised(rough_model(false), 3000.0f));
}
