// The benchmark workloads: neighbour counts as documented, and synthetic scenes that
// step cleanly.
#include <gtest/gtest.h>

#include "rivulet/rivulet.h"
#include "rivulet/synthetic.h"
#include "test_support.h"

#include <algorithm>
#include <cmath>

using namespace rivulet;

namespace {

double mean_neighbours(SyntheticLayout l, size_t n) {
  std::vector<float> x, y, z;
  synthetic_points(l, n, 1, x, y, z);
  EXPECT_EQ(x.size(), n);
  NeighborList nl;
  NeighborScratch s;
  build_neighbors(NeighborMethod::sorted, {x.data(), y.data(), z.data(), x.size()}, synthetic_radius(l), nl, s);
  return double(nl.entries()) / n;
}

}  // namespace

TEST(Synthetic, NeighbourCountsMatchTheWorkloads) {
  // River-like: about 20 neighbours; dense: about 30 (docs/benchmarks.md).
  for (size_t n : {5000u, 40000u}) {
    const double river = mean_neighbours(SyntheticLayout::river, n);
    EXPECT_GT(river, 17) << n;
    EXPECT_LT(river, 26) << n;
    const double dense = mean_neighbours(SyntheticLayout::dense, n);
    EXPECT_GT(dense, 24) << n;
    EXPECT_LT(dense, 34) << n;
  }
}

TEST(Synthetic, RiverLayerIsOneToThreeDeepOnItsBed) {
  SyntheticScene sc = make_synthetic_scene(SyntheticLayout::river, 6000);
  const Particles& p = sc.state.p;
  ASSERT_EQ(p.size(), 6000u);
  float lo = 1e9f, hi = -1e9f;
  for (size_t k = 0; k < p.size(); ++k) {
    const float above = p.z[k] - sc.model.terrain.height(p.x[k], p.y[k]);
    lo = std::min(lo, above);
    hi = std::max(hi, above);
  }
  EXPECT_GT(lo, p.radius[0]);  // every particle clears the bed
  EXPECT_LT(hi, 3.3f);         // at most three particles of 1 m deep
}

TEST(Synthetic, ScenesStepCleanlyAndKeepTheirCount) {
  for (SyntheticLayout l : {SyntheticLayout::river, SyntheticLayout::dense}) {
    SyntheticScene sc = make_synthetic_scene(l, 3000);
    Workspace w;
    for (int k = 0; k < 40; ++k) step(sc.model, sc.state, w);
    const Diagnostics d = diagnose(sc.model, sc.state);
    const Counters& c = sc.state.counters;
    EXPECT_EQ(d.nan_particles, 0u) << synthetic_layout_name(l);
    EXPECT_EQ(d.below_terrain, 0u) << synthetic_layout_name(l);
    EXPECT_EQ(c.emitted, 3000u);
    EXPECT_EQ(c.emitted, sc.state.p.size() + c.absorbed + c.left_domain);
    EXPECT_GT(sc.state.p.size(), 2900u) << synthetic_layout_name(l);  // 0.4 s: nothing has left yet
    EXPECT_GT(memory_bytes(sc.state, w), 3000u * 100u);
  }
}

TEST(Synthetic, NamesParse) {
  SyntheticLayout l;
  size_t n = 0;
  EXPECT_TRUE(parse_synthetic_name("river-20k", l, n));
  EXPECT_EQ(l, SyntheticLayout::river);
  EXPECT_EQ(n, 20000u);
  EXPECT_TRUE(parse_synthetic_name("dense-1m", l, n));
  EXPECT_EQ(l, SyntheticLayout::dense);
  EXPECT_EQ(n, 1000000u);
  EXPECT_TRUE(parse_synthetic_name("river-5000", l, n));
  EXPECT_EQ(n, 5000u);
  for (const char* bad : {"river", "river-", "river-0", "lake-20k", "river-20q", "river-k", "dense-99999999999"})
    EXPECT_FALSE(parse_synthetic_name(bad, l, n)) << bad;
}

TEST(Synthetic, EveryExactNeighbourMethodGivesTheSameFlow) {
  // Rows come in a different order from each method, so sums round differently:
  // after 10 steps the positions agree to well under a millimetre, and each method
  // is bit-identical between 1 and 2 threads.
  auto run = [](NeighborMethod m, int threads) {
    rivulet::test::ThreadScope scope(threads);
    SyntheticScene sc = make_synthetic_scene(SyntheticLayout::river, 2000);
    sc.model.neighbors = m;
    Workspace w;
    for (int k = 0; k < 10; ++k) step(sc.model, sc.state, w);
    return sc.state.p;
  };
  const Particles ref = run(NeighborMethod::sorted, 1);
  for (NeighborMethod m : {NeighborMethod::octree, NeighborMethod::hashgrid, NeighborMethod::brute}) {
    const Particles a = run(m, 1), b = run(m, 2);
    ASSERT_EQ(a.size(), ref.size()) << neighbor_method_name(m);
    EXPECT_EQ(a.x, b.x) << neighbor_method_name(m);
    EXPECT_EQ(a.vz, b.vz) << neighbor_method_name(m);
    // Methods may keep the particles in different orders: match them by id.
    std::vector<size_t> at(ref.size());
    for (size_t k = 0; k < ref.size(); ++k) at[ref.id[k]] = k;
    float worst = 0;
    for (size_t k = 0; k < a.size(); ++k) {
      const size_t r = at[a.id[k]];
      worst = std::max({worst, std::abs(a.x[k] - ref.x[r]), std::abs(a.y[k] - ref.y[r]), std::abs(a.z[k] - ref.z[r])});
    }
    EXPECT_LT(worst, 1e-3f) << neighbor_method_name(m);
  }
}

TEST(Synthetic, SortedSearchWalksBinsOfParticlesInBinOrder) {
  // With the sorted search the step keeps no rows: the particles are put in bin
  // order at each build and the passes walk the bins. Particles out of that order
  // would make build_bins refuse, and the step fall back to rows, which this catches.
  for (int threads : {1, 2}) {
    rivulet::test::ThreadScope scope(threads);
    SyntheticScene sc = make_synthetic_scene(SyntheticLayout::river, 4000);
    Workspace w;
    for (int k = 0; k < 6; ++k) {
      step(sc.model, sc.state, w);
      const Neighborhood& hood = w.neighbors.hood();
      ASSERT_EQ(hood.form(), Neighborhood::Form::bins) << threads << " threads, step " << k;
      EXPECT_EQ(hood.rows().rows(), 0u);
      EXPECT_EQ(hood.bins().n, sc.state.p.size());
    }
    // The positions of the last build are in the order bin_order() gives them.
    const VerletNeighbors& nb = w.neighbors;
    const size_t n = nb.built_x().size();
    rivulet::NeighborScratch s;
    const float cap = rivulet::sorted_skin_cap(sc.model.sph.h, nb.skins().data(), n, s);
    const std::vector<uint32_t>& perm =
        rivulet::bin_order({nb.built_x().data(), nb.built_y().data(), nb.built_z().data(), n}, sc.model.sph.h,
                           nb.skins().data(), cap, s);
    size_t moved = 0;
    for (size_t k = 0; k < n; ++k) moved += perm[k] != k;
    EXPECT_EQ(moved, 0u) << threads << " threads";
  }
}
