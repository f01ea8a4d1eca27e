// The sorted-list search with a few particles whose skin is far larger than the
// rest (fast particles): bins are sized for the common skin and the wide particles
// are searched separately; the rows must still equal brute force exactly.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <vector>

#include "rivulet/core.h"
#include "neighbors/scratch.h"
#include "rivulet/neighbors.h"
#include "test_support.h"

namespace {

using rivulet::NeighborList;
using rivulet::NeighborMethod;
using rivulet::NeighborScratch;
using rivulet::PointsView;

using rivulet::test::skin_sheet;
using rivulet::test::SkinCloud;

using rivulet::test::sorted_rows;

TEST(NeighborWideSkin, FewFastParticlesMatchBruteAtOneAndTwoThreads) {
  rivulet::test::ThreadScope guard;
  struct Case {
    double share;
    float skin;
  };
  for (const Case cs : {Case{0.004, 0.8f}, Case{0.008, 0.4f}, Case{0.002, 3.0f}, Case{0.3, 0.5f}}) {
    const SkinCloud c = skin_sheet(6000, cs.share, cs.skin, 11);
    const float radius = 0.9f;
    NeighborList brute, sorted1, sorted2;
    NeighborScratch s0, s1, s2;
    rivulet::build_neighbors(NeighborMethod::brute, c.view(), radius, brute, s0, c.extra.data());
    rivulet::set_thread_count(1);
    rivulet::build_neighbors(NeighborMethod::sorted, c.view(), radius, sorted1, s1, c.extra.data());
    rivulet::set_thread_count(2);
    rivulet::build_neighbors(NeighborMethod::sorted, c.view(), radius, sorted2, s2, c.extra.data());
    SCOPED_TRACE(testing::Message() << "share " << cs.share << " skin " << cs.skin);
    // The case really has wide particles searched separately (except the last,
    // where they are too common to split off).
    if (cs.share < 0.1) {
      EXPECT_GT(s1.get().wide.size(), 0u);
    }
    const auto want = sorted_rows(brute);
    EXPECT_EQ(sorted_rows(sorted1), want);
    EXPECT_EQ(rivulet::test::rows_of(sorted1), rivulet::test::rows_of(sorted2));
    size_t total = 0;
    for (const auto& r : want) total += r.size();
    EXPECT_GT(total, 6000u * 10);  // a meaningful neighbourhood: > 10 per particle
  }
}

// Reusing the scratch between a build with wide particles and one without must
// not leak rows from the earlier build.
TEST(NeighborWideSkin, ScratchReuseAcrossWideAndNarrowBuilds) {
  const SkinCloud a = skin_sheet(3000, 0.004, 1.0f, 3);
  SkinCloud b = skin_sheet(3000, 0.0, 0.0f, 4);
  NeighborScratch s;
  NeighborList out, brute;
  NeighborScratch sb;
  rivulet::build_neighbors(NeighborMethod::sorted, a.view(), 0.8f, out, s, a.extra.data());
  ASSERT_GT(s.get().wide.size(), 0u);
  rivulet::build_neighbors(NeighborMethod::sorted, b.view(), 0.8f, out, s, b.extra.data());
  EXPECT_EQ(s.get().wide.size(), 0u);
  rivulet::build_neighbors(NeighborMethod::brute, b.view(), 0.8f, brute, sb, b.extra.data());
  EXPECT_EQ(sorted_rows(out), sorted_rows(brute));
  rivulet::build_neighbors(NeighborMethod::sorted, a.view(), 0.8f, out, s, a.extra.data());
  rivulet::build_neighbors(NeighborMethod::brute, a.view(), 0.8f, brute, sb, a.extra.data());
  EXPECT_EQ(sorted_rows(out), sorted_rows(brute));
}

}  // namespace
