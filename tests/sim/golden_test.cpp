// Golden hashes of the step: every particle field after a fixed number of steps of
// the synthetic scenes, through each path of the passes (the bins of the sorted
// search, the rows of the octree, rk32's stage evaluations, the particle collisions,
// one and two threads). A change that moves any result by one bit fails here; a
// change meant to alter the physics updates the table and says so. The table holds
// the release build's results on an AVX-512 CPU with FMA (-O3 -march=native, the
// default build); other builds (sanitizers, other optimisation levels, other
// instruction sets) round differently and check only that 1 and 2 threads agree.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstring>
#include <string>

#include "rivulet/rivulet.h"
#include "rivulet/synthetic.h"
#include "test_support.h"

using namespace rivulet;

namespace {

// FNV-1a over the bytes of every particle array, in field order.
uint64_t hash_particles(const Particles& p) {
  uint64_t h = 1469598103934665603ull;
  auto add = [&h](const auto& v) {
    const auto* b = reinterpret_cast<const unsigned char*>(v.data());
    for (size_t k = 0; k < v.size() * sizeof(v[0]); ++k) h = (h ^ b[k]) * 1099511628211ull;
  };
  add(p.x), add(p.y), add(p.z), add(p.vx), add(p.vy), add(p.vz), add(p.radius), add(p.mass), add(p.density);
  add(p.pressure), add(p.budget), add(p.flags), add(p.id);
  return h;
}

struct Case {
  const char* name;
  SyntheticLayout layout;
  NeighborMethod method;
  Integrator scheme;
  bool collisions;
  uint64_t golden;
};

std::string hex(uint64_t v) {
  char b[24];
  std::snprintf(b, sizeof b, "%016llx", static_cast<unsigned long long>(v));
  return b;
}

uint64_t run_case(const Case& c, int threads) {
  test::ThreadScope scope(threads);
  SyntheticScene sc = make_synthetic_scene(c.layout, 3000);
  sc.model.neighbors = c.method;
  sc.model.integrator.scheme = c.scheme;
  if (c.scheme == Integrator::rk32) {
    sc.model.integrator.dt_max = 2 * sc.model.integrator.dt;
    sc.model.integrator.dt_min = 1e-4;
    sc.model.integrator.tolerance = 1e-4;
  }
  sc.model.collision.particles = c.collisions;
  Workspace w;
  for (int k = 0; k < 30; ++k) step(sc.model, sc.state, w);
  return hash_particles(sc.state.p);
}

}  // namespace

TEST(Golden, StepResultsAreBitIdenticalToTheTable) {
  const Case cases[] = {
      {"river sorted rk2", SyntheticLayout::river, NeighborMethod::sorted, Integrator::rk2, false, 0x0a10dbab068f1d6bull},
      {"dense sorted rk2", SyntheticLayout::dense, NeighborMethod::sorted, Integrator::rk2, false, 0x7935a8d782eb3268ull},
      {"river sorted rk2 collisions", SyntheticLayout::river, NeighborMethod::sorted, Integrator::rk2, true, 0x2f959cf5310e5471ull},
      {"dense octree rk2 collisions", SyntheticLayout::dense, NeighborMethod::octree, Integrator::rk2, true, 0x6032a04974d54f52ull},
      {"river octree euler", SyntheticLayout::river, NeighborMethod::octree, Integrator::euler, false, 0xae8d724d1e6de91full},
      {"river sorted rk32", SyntheticLayout::river, NeighborMethod::sorted, Integrator::rk32, true, 0x0c991cb677264336ull},
      {"dense hashgrid rk2", SyntheticLayout::dense, NeighborMethod::hashgrid, Integrator::rk2, false, 0xc5f734b50f2eba30ull},
      {"river staggered rk2 collisions", SyntheticLayout::river, NeighborMethod::staggered, Integrator::rk2, true, 0x080bb74fb7542fa1ull},
      {"dense brute rk2", SyntheticLayout::dense, NeighborMethod::brute, Integrator::rk2, false, 0x17a46477b66e8f53ull},
  };
  for (const Case& c : cases) {
    const uint64_t one = run_case(c, 1), two = run_case(c, 2);
    EXPECT_EQ(hex(one), hex(two)) << c.name << ": 1 and 2 threads differ";
#if defined(RIVULET_GOLDEN_BUILD) && defined(__AVX512F__) && defined(__FMA__)
    EXPECT_EQ(hex(one), hex(c.golden)) << c.name;
#else
    (void)c.golden;
#endif
  }
}
