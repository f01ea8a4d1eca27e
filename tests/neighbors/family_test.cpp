// Tests of the neighbour-search family beyond the shared equality tests in
// neighbors_test.cpp: the octree's incremental update, the paper's staggered lists as
// a list (recall, each pair once), and the method names of the scene and CLI.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "rivulet/core.h"
#include "rivulet/model.h"
#include "neighbors/octree.h"
#include "neighbors/scratch.h"
#include "rivulet/neighbor_study.h"
#include "rivulet/neighbors.h"
#include "test_support.h"

using namespace rivulet;
using test::Cloud;
using test::sorted_rows;

namespace {

Cloud box(uint64_t seed, size_t n, double side) {
  Rng rng(seed);
  Cloud c;
  for (size_t i = 0; i < n; ++i) c.add(rng.uniform(0, side), rng.uniform(0, side), rng.uniform(0, side));
  return c;
}

}  // namespace

TEST(Octree, UpdateAfterMotionMatchesBruteAndRebuild) {
  Cloud c = box(3, 3000, 12.0);
  Rng rng(4);
  NeighborScratch s;  // kept: the octree is updated, not rebuilt
  NeighborList l, ref;
  NeighborScratch sb;
  build_neighbors(NeighborMethod::octree, c.view(), 0.9f, l, s);
  const size_t nodes0 = s.get().octree.nodes();
  ASSERT_GT(s.get().octree.depth(), 0);
  for (int round = 0; round < 6; ++round) {
    // Every point moves up to 0.3 (a third of a leaf): many change leaf, none leave the cube.
    for (size_t i = 0; i < c.size(); ++i) {
      c.x[i] = std::clamp(c.x[i] + static_cast<float>(rng.uniform(-0.3, 0.3)), 0.0f, 12.0f);
      c.y[i] = std::clamp(c.y[i] + static_cast<float>(rng.uniform(-0.3, 0.3)), 0.0f, 12.0f);
      c.z[i] = std::clamp(c.z[i] + static_cast<float>(rng.uniform(-0.3, 0.3)), 0.0f, 12.0f);
    }
    ASSERT_TRUE(s.get().octree.update(c.view())) << "round " << round;
    build_neighbors(NeighborMethod::octree, c.view(), 0.9f, l, s);
    build_neighbors(NeighborMethod::brute, c.view(), 0.9f, ref, sb);
    EXPECT_EQ(sorted_rows(l), sorted_rows(ref)) << "round " << round;
  }
  // The tree grew only where points went: no rebuild happened (same root, more or equal nodes).
  EXPECT_GE(s.get().octree.nodes(), nodes0);
  EXPECT_EQ(s.get().octree.points(), c.size());
  // A point leaving the root cube makes update() refuse without changing the tree ...
  c.x[0] = 1e4f;
  EXPECT_FALSE(s.get().octree.update(c.view()));
  // ... and the build then rebuilds: still exact.
  build_neighbors(NeighborMethod::octree, c.view(), 0.9f, l, s);
  build_neighbors(NeighborMethod::brute, c.view(), 0.9f, ref, sb);
  EXPECT_EQ(sorted_rows(l), sorted_rows(ref));
}

TEST(Octree, LeafEdgeAndQueriesWiderThanALeaf) {
  const Cloud c = box(5, 1500, 6.0);
  Octree t;
  t.rebuild(c.view(), 0.5f);
  EXPECT_GE(t.leaf_edge(), 0.5f);
  EXPECT_GE(t.leaf_edge() * double(1u << t.depth()), 6.0);  // the cube covers the points
  // A cut-off of three leaves: the descent still finds every pair.
  NeighborList ref;
  NeighborScratch sb;
  build_neighbors(NeighborMethod::brute, c.view(), 1.5f, ref, sb);
  const auto rows = sorted_rows(ref);
  for (uint32_t i = 0; i < c.size(); i += 37) {
    NeighborRow found;
    t.query(c.view(), i, 1.5f, found);
    std::vector<uint32_t> row(found.begin(), found.end());
    std::sort(row.begin(), row.end());
    EXPECT_EQ(row, rows[i]) << "point " << i;
  }
}

TEST(Octree, NonFinitePointsAreNobodysNeighbour) {
  Cloud c = box(6, 500, 3.0);
  c.add(NAN, 1, 1);
  c.add(1, INFINITY, 1);
  NeighborScratch s;
  NeighborList l;
  build_neighbors(NeighborMethod::octree, c.view(), 0.6f, l, s);
  const auto rows = sorted_rows(l);
  EXPECT_TRUE(rows[500].empty());
  EXPECT_TRUE(rows[501].empty());
  for (size_t i = 0; i < 500; ++i)
    for (uint32_t j : rows[i]) EXPECT_LT(j, 500u);
}

TEST(Staggered, ListIsASubsetWithEachPairOnceAndReportsItsRecall) {
  const Cloud c = box(7, 4000, 14.0);
  test::ThreadScope guard;
  NeighborList ref, st1, st2;
  NeighborScratch s;
  build_neighbors(NeighborMethod::brute, c.view(), 1.0f, ref, s);
  set_thread_count(1);
  build_neighbors(NeighborMethod::staggered, c.view(), 1.0f, st1, s);
  set_thread_count(2);
  build_neighbors(NeighborMethod::staggered, c.view(), 1.0f, st2, s);
  EXPECT_EQ(test::rows_of(st1), test::rows_of(st2));
  const auto exact = sorted_rows(ref), got = sorted_rows(st1);
  size_t found = 0;
  for (size_t i = 0; i < c.size(); ++i) {
    // Every listed pair is a true pair, listed once, and in both rows.
    EXPECT_TRUE(std::adjacent_find(got[i].begin(), got[i].end()) == got[i].end()) << i;
    for (uint32_t j : got[i]) {
      EXPECT_TRUE(std::binary_search(exact[i].begin(), exact[i].end(), j)) << i << "," << j;
      EXPECT_TRUE(std::binary_search(got[j].begin(), got[j].end(), uint32_t(i))) << i << "," << j;
    }
    found += got[i].size();
  }
  const NeighborRecall r{ref.entries(), found};
  // In a volume the three axis scans miss the diagonal pairs: recall well below 1,
  // but most pairs are found.
  EXPECT_GT(r.recall(), 0.5);
  EXPECT_LT(r.recall(), 0.95);
  // The same pairs as the study function, which also counts what each list added.
  const StaggeredResult sr = paper_staggered_pairs(c.view(), 1.0f);
  EXPECT_EQ(sr.pairs.size() * 2, found);
  EXPECT_EQ(sr.found_per_list[0] + sr.found_per_list[1] + sr.found_per_list[2], sr.pairs.size());
  EXPECT_GT(sr.found_per_list[1], 0u);
  EXPECT_GT(sr.found_per_list[2], 0u);
  std::set<std::pair<uint32_t, uint32_t>> uniq(sr.pairs.begin(), sr.pairs.end());
  EXPECT_EQ(uniq.size(), sr.pairs.size());
}

// The paper's full octree: exact through motion (updated, not rebuilt), every node of
// every level present, non-finite points in no row, and a cube too large refused.
TEST(FullOctree, UpdateAfterMotionMatchesBruteAndRefusesTooLargeCubes) {
  Cloud c = box(5, 3000, 12.0);
  c.x[17] = std::nanf("");  // in no leaf and no row
  Rng rng(6);
  FullOctree tree;
  NeighborList l, ref;
  NeighborScratch sb;
  ASSERT_TRUE(build_full_octree(c.view(), 0.9f, l, tree));
  // Cube of 12 m and a leaf of margin on each side, leaves of 0.9 m: 16 per axis.
  EXPECT_EQ(tree.depth(), 4);
  EXPECT_EQ(tree.leaves(), size_t{4096});
  build_neighbors(NeighborMethod::brute, c.view(), 0.9f, ref, sb);
  EXPECT_EQ(sorted_rows(l), sorted_rows(ref));
  EXPECT_EQ(l.count[17], 0u);
  for (int round = 0; round < 5; ++round) {
    for (size_t i = 0; i < c.size(); ++i) {
      if (i == 17) continue;
      c.x[i] = std::clamp(c.x[i] + static_cast<float>(rng.uniform(-0.3, 0.3)), 0.0f, 12.0f);
      c.y[i] = std::clamp(c.y[i] + static_cast<float>(rng.uniform(-0.3, 0.3)), 0.0f, 12.0f);
      c.z[i] = std::clamp(c.z[i] + static_cast<float>(rng.uniform(-0.3, 0.3)), 0.0f, 12.0f);
    }
    ASSERT_TRUE(tree.update(c.view())) << "round " << round;
    ASSERT_TRUE(build_full_octree(c.view(), 0.9f, l, tree));
    build_neighbors(NeighborMethod::brute, c.view(), 0.9f, ref, sb);
    EXPECT_EQ(sorted_rows(l), sorted_rows(ref)) << "round " << round;
  }
  // A point leaving the cube makes update() refuse; the build then rebuilds.
  c.x[0] = 40.0f;
  EXPECT_FALSE(tree.update(c.view()));
  ASSERT_TRUE(build_full_octree(c.view(), 0.9f, l, tree));
  build_neighbors(NeighborMethod::brute, c.view(), 0.9f, ref, sb);
  EXPECT_EQ(sorted_rows(l), sorted_rows(ref));
  // Points 1 km apart at leaves of 0.9 m: more than 2^21 leaves, refused, list kept.
  c.x[1] = 1000.0f;
  const auto before = sorted_rows(l);
  EXPECT_FALSE(build_full_octree(c.view(), 0.9f, l, tree));
  EXPECT_TRUE(tree.empty());
  EXPECT_EQ(sorted_rows(l), before);
}

// The staggered lists start each sort from the last build's lists: the rows must be
// those of a fresh scratch, row for row and in order, whether few points changed bin
// (the lists are merged), many did (they are sorted anew) or the count changed.
TEST(Staggered, ReusedScratchGivesTheRowsOfAFreshOne) {
  Cloud c = box(11, 4000, 14.0);
  Rng rng(12);
  NeighborScratch kept;
  NeighborList l, fresh;
  build_neighbors(NeighborMethod::staggered, c.view(), 1.0f, l, kept);
  size_t merged_rounds = 0;
  for (int round = 0; round < 8; ++round) {
    const double step = round < 5 ? 0.02 : 3.0;  // a few bins crossed, then most
    for (size_t i = 0; i < c.size(); ++i) {
      c.x[i] += static_cast<float>(rng.uniform(-step, step));
      c.y[i] += static_cast<float>(rng.uniform(-step, step));
      c.z[i] += static_cast<float>(rng.uniform(-step, step));
    }
    // Two points on one spot: keys tie, and the index breaks the tie.
    c.x[7] = c.x[3];
    c.y[7] = c.y[3];
    c.z[7] = c.z[3];
    build_neighbors(NeighborMethod::staggered, c.view(), 1.0f, l, kept);
    NeighborScratch s;
    build_neighbors(NeighborMethod::staggered, c.view(), 1.0f, fresh, s);
    EXPECT_EQ(test::rows_of(l), test::rows_of(fresh)) << "round " << round;
    const size_t moved = kept.get().staggered_moved[0].size();
    if (moved > 0 && moved < c.size() / 16) ++merged_rounds;
  }
  // The small steps took the merge (some points moved, not too many).
  EXPECT_GE(merged_rounds, 4u);
  // Fewer points than the kept lists hold.
  c = box(13, 3000, 14.0);
  build_neighbors(NeighborMethod::staggered, c.view(), 1.0f, l, kept);
  NeighborScratch s;
  build_neighbors(NeighborMethod::staggered, c.view(), 1.0f, fresh, s);
  EXPECT_EQ(test::rows_of(l), test::rows_of(fresh));
}

TEST(NeighborMethods, NamesRoundTrip) {
  for (NeighborMethod m : {NeighborMethod::brute, NeighborMethod::sorted, NeighborMethod::staggered,
                           NeighborMethod::octree, NeighborMethod::hashgrid}) {
    NeighborMethod back = NeighborMethod::brute;
    ASSERT_TRUE(parse_neighbor_method(neighbor_method_name(m), back));
    EXPECT_EQ(back, m);
    EXPECT_NE(std::string(neighbor_method_names()).find(neighbor_method_name(m)), std::string::npos);
  }
  NeighborMethod m = NeighborMethod::sorted;
  EXPECT_FALSE(parse_neighbor_method("kdtree", m));
  EXPECT_EQ(m, NeighborMethod::sorted);
}
