// The marching-cubes baseline: its generated case table, a watertight mesh, a lone
// particle's sphere, and its coverage of a sparse layer beside the carpet's.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <set>
#include <utility>

#include "rivulet/carpet.h"
#include "rivulet/core.h"
#include "rivulet/marching_cubes.h"
#include "rivulet/synthetic.h"
#include "test_support.h"

using namespace rivulet;

TEST(MarchingCubes, CaseTableCutsEachIntersectedEdgeOnce) {
  const int edge[12][2] = {{0, 1}, {2, 3}, {4, 5}, {6, 7}, {0, 2}, {1, 3}, {4, 6}, {5, 7}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};
  for (int mask = 0; mask < 256; ++mask) {
    const auto loops = marching_cubes_case(mask);
    std::multiset<int> used;
    for (const auto& l : loops) {
      EXPECT_GE(l.size(), 3u) << mask;
      used.insert(l.begin(), l.end());
    }
    for (int e = 0; e < 12; ++e) {
      const bool cut = ((mask >> edge[e][0]) & 1) != ((mask >> edge[e][1]) & 1);
      EXPECT_EQ(used.count(e), cut ? 1u : 0u) << "mask " << mask << " edge " << e;
    }
  }
  EXPECT_TRUE(marching_cubes_case(0).empty());
  EXPECT_TRUE(marching_cubes_case(255).empty());
  EXPECT_EQ(marching_cubes_case(1).size(), 1u);         // one corner: a triangle
  EXPECT_EQ(marching_cubes_case(1 | 128).size(), 2u);   // opposite corners: two
}

TEST(MarchingCubes, MeshIsClosedAndALoneParticleIsItsSphere) {
  Particles one;
  one.push({1, 2, 3}, {}, 0.5f, 1, 0);
  MarchingCubesSettings s;
  s.cell = 0.1f;
  const TriangleMesh m = marching_cubes(one, s);
  ASSERT_GT(m.triangles(), 100u);
  for (size_t v = 0; v < m.vertices(); ++v) {
    const float dx = m.xyz[3 * v] - 1, dy = m.xyz[3 * v + 1] - 2, dz = m.xyz[3 * v + 2] - 3;
    EXPECT_NEAR(std::sqrt(dx * dx + dy * dy + dz * dz), 0.5f, 0.02f);
  }
  // Random overlapping blobs: every triangle edge is shared by exactly two triangles.
  Rng rng(3);
  Particles p;
  for (int k = 0; k < 60; ++k)
    p.push({float(rng.uniform(0, 4)), float(rng.uniform(0, 4)), float(rng.uniform(0, 2))}, {},
           float(rng.uniform(0.2, 0.5)), 1, k);
  const TriangleMesh b = marching_cubes(p, {0.15f, 2.0f, 0.421875f});
  std::map<std::pair<uint32_t, uint32_t>, int> edges;
  for (size_t t = 0; t < b.tri.size(); t += 3)
    for (int e = 0; e < 3; ++e) {
      const uint32_t u = b.tri[t + e], v = b.tri[t + (e + 1) % 3];
      ++edges[{std::min(u, v), std::max(u, v)}];
    }
  ASSERT_FALSE(edges.empty());
  size_t open = 0;
  for (const auto& [e, count] : edges) open += count != 2;
  EXPECT_EQ(open, 0u);
}

TEST(MarchingCubes, SparseLayerLeavesHolesWhereTheCarpetCloses) {
  SyntheticScene sc = make_synthetic_scene(SyntheticLayout::river, 4000);
  const Particles sparse = test::sparse_river_layer(sc);
  CarpetSettings cs;
  cs.spacing = 2.0f;
  Carpet c(sc.model.terrain, cs);
  c.update(sparse, 0.01f);
  const TriangleMesh m = marching_cubes(sparse, {0.5f, 2.0f, 0.421875f});
  const Coverage mc = mesh_coverage(m, sc.model.terrain, sparse, 2.0f, 0.25f);
  const Coverage carpet = carpet_coverage(c, sc.model.terrain, sparse, 2.0f, 0.25f);
  EXPECT_EQ(mc.wet, carpet.wet);
  EXPECT_GT(carpet.fraction(), 0.9);
  EXPECT_LT(mc.fraction(), 0.6);
  EXPECT_GT(mc.fraction(), 0.1);  // the blobs themselves are there
}

TEST(MarchingCubes, HeightErrorAgainstTheTopmostParticles) {
  // A lone particle: the sphere's top is z + r, so marching cubes is off by at most
  // about a grid cell's rounding; the carpet's vertex sits at z + r.
  Particles one;
  one.push({5.2f, 5.2f, 3.0f}, {}, 0.5f, 1, 0);
  const TriangleMesh m = marching_cubes(one, {0.1f, 2.0f, 0.421875f});
  const HeightError me = mesh_height_error(m, one, 1.0f);
  EXPECT_EQ(me.points, 1u);
  EXPECT_EQ(me.missed, 0u);
  EXPECT_LT(me.max_abs, 0.03);
  // A flat layer over a plane: the carpet is within a few centimetres of the tops;
  // a layer with a hole in the mesh counts the points it misses.
  SyntheticScene sc = make_synthetic_scene(SyntheticLayout::river, 3000);
  CarpetSettings cs;
  cs.spacing = 1.0f;
  Carpet c(sc.model.terrain, cs);
  c.update(sc.state.p, 0.01f);
  const HeightError ce = carpet_height_error(c, sc.state.p, 1.0f);
  EXPECT_GT(ce.points, 1000u);
  EXPECT_LT(double(ce.missed), 0.02 * ce.points);
  EXPECT_LT(ce.mean_abs, 0.3);
  const std::vector<uint32_t> top = topmost_particles(sc.state.p, 1.0f);
  EXPECT_EQ(top.size(), ce.points);
  EXPECT_EQ(mesh_height_error(TriangleMesh{}, sc.state.p, 1.0f).missed, top.size());
}
