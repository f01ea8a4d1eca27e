// Tests of find_pairs(): collision detection as the paper's Figure 3 times it, each
// pair of points closer than the cut-off found once. Brute force, the octree and the
// full octree must find exactly the pairs of the rows; the paper's staggered lists
// must find the pairs their rows hold, once each.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <utility>
#include <vector>

#include "rivulet/core.h"
#include "rivulet/neighbor_study.h"
#include "rivulet/neighbors.h"
#include "test_support.h"

using namespace rivulet;
using test::Cloud;

namespace {

using PairSet = std::set<PointPair>;

Cloud box(uint64_t seed, size_t n, double side) {
  Rng rng(seed);
  Cloud c;
  for (size_t i = 0; i < n; ++i) c.add(rng.uniform(0, side), rng.uniform(0, side), rng.uniform(0, side));
  return c;
}

// The pairs (i < j) that a list's rows hold.
PairSet pairs_of(const NeighborList& l) {
  PairSet s;
  for (size_t i = 0; i < l.rows(); ++i)
    for (const uint32_t* j = l.begin(i); j != l.end(i); ++j)
      if (i < *j) s.insert({static_cast<uint32_t>(i), *j});
  return s;
}

// The found pairs, checked to be (i < j) and each once.
PairSet checked_set(const PairList& p) {
  PairSet s;
  for (const auto& block : p.blocks)
    for (const PointPair& q : block) {
      EXPECT_LT(q.first, q.second);
      EXPECT_TRUE(s.insert(q).second) << "pair (" << q.first << ", " << q.second << ") found twice";
    }
  EXPECT_EQ(s.size(), p.size());
  return s;
}

std::vector<PointPair> in_order(const PairList& p) {
  std::vector<PointPair> v;
  for (const auto& block : p.blocks) v.insert(v.end(), block.begin(), block.end());
  return v;
}

}  // namespace

// Exact methods through motion (the octrees kept and updated; the octree's queries
// point by point and leaf by leaf), with points on one
// spot, points with equal x (the forward query's tie), and a non-finite point.
TEST(FindPairs, ExactMethodsFindEveryPairOnceThroughMotion) {
  Cloud c = box(21, 3000, 12.0);
  c.x[17] = std::nanf("");  // nobody's partner
  Rng rng(22);
  NeighborScratch so, sb, sr;
  FullOctree tree;
  PairList po, pf, pb;
  NeighborList rows;
  for (int round = 0; round < 5; ++round) {
    if (round > 0)
      for (size_t i = 0; i < c.size(); ++i) {
        if (i == 17) continue;
        c.x[i] = std::clamp(c.x[i] + static_cast<float>(rng.uniform(-0.3, 0.3)), 0.0f, 12.0f);
        c.y[i] = std::clamp(c.y[i] + static_cast<float>(rng.uniform(-0.3, 0.3)), 0.0f, 12.0f);
        c.z[i] = std::clamp(c.z[i] + static_cast<float>(rng.uniform(-0.3, 0.3)), 0.0f, 12.0f);
      }
    // Two points on one spot, and a column of points with the same x.
    c.x[5] = c.x[4];
    c.y[5] = c.y[4];
    c.z[5] = c.z[4];
    for (size_t i = 30; i < 40; ++i) {
      c.x[i] = 6.0f;
      c.y[i] = 6.0f + 0.1f * static_cast<float>(i - 30);
      c.z[i] = 6.0f;
    }
    build_neighbors(NeighborMethod::sorted, c.view(), 0.9f, rows, sr);
    const PairSet exact = pairs_of(rows);
    ASSERT_TRUE(find_pairs(NeighborMethod::octree, c.view(), 0.9f, po, so));
    ASSERT_TRUE(find_pairs_full_octree(c.view(), 0.9f, pf, tree));
    ASSERT_TRUE(find_pairs(NeighborMethod::brute, c.view(), 0.9f, pb, sb));
    EXPECT_EQ(checked_set(po), exact) << "octree, round " << round;
    PairList pl;
    octree_pairs_by_leaf(c.view(), 0.9f, pl, so);
    EXPECT_EQ(checked_set(pl), exact) << "octree leaf by leaf, round " << round;
    EXPECT_EQ(checked_set(pf), exact) << "full octree, round " << round;
    EXPECT_EQ(checked_set(pb), exact) << "brute, round " << round;
    EXPECT_TRUE(exact.count({4, 5}));
    EXPECT_TRUE(exact.count({30, 31}));
    for (const PointPair& q : exact) EXPECT_TRUE(q.first != 17 && q.second != 17);
  }
}

// The paper's lists: the pairs their rows hold, each once; the same pairs as the study
// function; and, as every method, the same blocks in the same order on 1 and 2 threads.
TEST(FindPairs, StaggeredPairsAreItsRowsAndTheSameOnAnyThreadCount) {
  const Cloud c = box(23, 5000, 15.0);
  test::ThreadScope guard;
  NeighborScratch s;
  NeighborList rows;
  build_neighbors(NeighborMethod::staggered, c.view(), 1.0f, rows, s);
  const StaggeredResult study = paper_staggered_pairs(c.view(), 1.0f);
  for (const NeighborMethod m : {NeighborMethod::staggered, NeighborMethod::octree, NeighborMethod::brute}) {
    PairList one, two;
    NeighborScratch s1, s2;
    set_thread_count(1);
    ASSERT_TRUE(find_pairs(m, c.view(), 1.0f, one, s1));
    set_thread_count(2);
    ASSERT_TRUE(find_pairs(m, c.view(), 1.0f, two, s2));
    EXPECT_EQ(in_order(one), in_order(two)) << neighbor_method_name(m);
    if (m == NeighborMethod::staggered) {
      EXPECT_EQ(checked_set(one), pairs_of(rows));
      EXPECT_EQ(in_order(one), study.pairs);
    }
  }
}

// Methods without a pairs form refuse and leave the list as it was; no points, no pairs.
TEST(FindPairs, RefusedMethodsAndEmptyInput) {
  const Cloud c = box(25, 200, 4.0);
  NeighborScratch s;
  PairList p;
  ASSERT_TRUE(find_pairs(NeighborMethod::octree, c.view(), 1.0f, p, s));
  const std::vector<PointPair> before = in_order(p);
  ASSERT_FALSE(before.empty());
  EXPECT_FALSE(find_pairs(NeighborMethod::sorted, c.view(), 1.0f, p, s));
  EXPECT_FALSE(find_pairs(NeighborMethod::hashgrid, c.view(), 1.0f, p, s));
  EXPECT_EQ(in_order(p), before);
  const Cloud none;
  for (const NeighborMethod m : {NeighborMethod::staggered, NeighborMethod::octree, NeighborMethod::brute}) {
    PairList q;
    NeighborScratch sq;
    EXPECT_TRUE(find_pairs(m, none.view(), 1.0f, q, sq)) << neighbor_method_name(m);
    EXPECT_EQ(q.size(), 0u);
  }
}
