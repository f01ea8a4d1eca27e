// A study of the paper's staggered-list neighbour search (Kipfer & Westermann, Section 3.1)
// as implemented by rivulet::paper_staggered_pairs, against brute force, with the bin edge
// equal to the cut-off radius. Prints a recall table and checks the facts it shows.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <utility>
#include <vector>

#include "rivulet/core.h"
#include "rivulet/neighbor_study.h"
#include "rivulet/neighbors.h"
#include "test_support.h"

using namespace rivulet;

namespace {

using test::Cloud;

Cloud box(uint64_t seed, size_t n, double edge) {
  Rng rng(seed);
  Cloud c;
  for (size_t i = 0; i < n; ++i) c.add(rng.uniform(0, edge), rng.uniform(0, edge), rng.uniform(0, edge));
  return c;
}

// One layer on a gently sloping, wavy surface; flat: every z equal (the 2D case of the
// paper's Figure 2).
Cloud sheet(uint64_t seed, size_t n, bool flat) {
  Rng rng(seed);
  Cloud c;
  for (size_t i = 0; i < n; ++i) {
    const double px = rng.uniform(0, 20), py = rng.uniform(0, 5);
    const double pz = flat ? 1.0
                           : 3.0 - 0.05 * px + 0.1 * std::sin(px) * std::cos(0.7 * py) +
                                 1e-3 * rng.uniform(-1, 1);
    c.add(px, py, pz);
  }
  return c;
}

uint64_t pair_key(uint32_t a, uint32_t b) {
  return (uint64_t(std::min(a, b)) << 32) | std::max(a, b);
}

// All pairs i < j closer than `cut`, from the brute-force oracle, as sorted keys.
std::vector<uint64_t> true_pairs(const Cloud& c, float cut) {
  NeighborList l;
  NeighborScratch s;
  build_neighbors(NeighborMethod::brute, c.view(), cut, l, s);
  std::vector<uint64_t> keys;
  for (uint32_t i = 0; i < l.rows(); ++i)
    for (const uint32_t* k = l.begin(i); k != l.end(i); ++k)
      if (i < *k) keys.push_back(pair_key(i, *k));
  std::sort(keys.begin(), keys.end());
  return keys;
}

// Bin index of v along one axis of staggered grid `list` (shift list/3 of a bin), as the
// paper's structure defines it: bins of edge `cell` starting one bin below the minimum.
struct Grid {
  double o[3];
  double inv;
  int64_t bin(int axis, float v) const {
    return static_cast<int64_t>(std::floor((double(v) - o[axis]) * inv));
  }
};
Grid grid(const Cloud& c, float cell, int list) {
  const double shift = list / 3.0;
  Grid g;
  g.inv = 1.0 / cell;
  g.o[0] = double(*std::min_element(c.x.begin(), c.x.end())) - cell * (1.0 + shift);
  g.o[1] = double(*std::min_element(c.y.begin(), c.y.end())) - cell * (1.0 + shift);
  g.o[2] = double(*std::min_element(c.z.begin(), c.z.end())) - cell * (1.0 + shift);
  return g;
}

struct Study {
  std::string name;
  size_t n = 0;
  size_t truth = 0;           // brute-force pairs within the cut-off
  size_t found = 0;           // distinct pairs the three lists returned
  size_t per_list[3] = {};    // new pairs each list contributed
  size_t duplicates = 0;      // pairs found again by a later list
  size_t alone[3] = {};       // pairs list k finds on its own (model below)
  double recall() const { return truth ? double(found) / truth : 1.0; }
  double share(int k) const { return truth ? double(per_list[k]) / truth : 0.0; }
  double alone_recall(int k) const { return truth ? double(alone[k]) / truth : 0.0; }
};

// Runs paper_staggered_pairs and checks it pair by pair: every returned pair is a true
// pair (i < j, each once), and the returned set, the per-list counts and the duplicates
// equal the structure's prediction: list k finds a true pair iff, in grid k, the two
// particles share their bins on the two other axes and their bins on axis k differ by
// at most one (a left scan until id <= id_self - 2 visits the own bin and the bin left
// of it along the fastest axis, which is axis k).
Study study(const std::string& name, const Cloud& c, float cell) {
  Study st;
  st.name = name;
  st.n = c.size();
  const std::vector<uint64_t> truth = true_pairs(c, cell);
  st.truth = truth.size();
  const StaggeredResult r = paper_staggered_pairs(c.view(), cell);
  st.found = r.pairs.size();
  for (int k = 0; k < 3; ++k) st.per_list[k] = r.found_per_list[k];
  st.duplicates = r.duplicates;

  std::vector<uint64_t> got;
  got.reserve(r.pairs.size());
  for (const auto& [a, b] : r.pairs) {
    EXPECT_LT(a, b) << name;
    EXPECT_LT(b, c.size()) << name;
    got.push_back(pair_key(a, b));
  }
  std::sort(got.begin(), got.end());
  EXPECT_TRUE(std::adjacent_find(got.begin(), got.end()) == got.end()) << name << ": pair twice";
  // Precision 1: every returned pair is within the cut-off.
  EXPECT_TRUE(std::includes(truth.begin(), truth.end(), got.begin(), got.end()))
      << name << ": a returned pair is not within the cut-off";
  EXPECT_EQ(st.per_list[0] + st.per_list[1] + st.per_list[2], st.found) << name;

  // The structural prediction.
  const Grid g[3] = {grid(c, cell, 0), grid(c, cell, 1), grid(c, cell, 2)};
  const float* axis[3] = {c.x.data(), c.y.data(), c.z.data()};
  std::vector<uint64_t> predicted;
  size_t predicted_new[3] = {}, predicted_dup = 0;
  for (uint64_t key : truth) {
    const uint32_t a = static_cast<uint32_t>(key >> 32), b = static_cast<uint32_t>(key);
    int first = -1, lists = 0;
    for (int k = 0; k < 3; ++k) {
      bool hit = true;
      for (int ax = 0; ax < 3; ++ax) {
        const int64_t d = g[k].bin(ax, axis[ax][a]) - g[k].bin(ax, axis[ax][b]);
        hit = hit && (ax == k ? std::abs(d) <= 1 : d == 0);
      }
      if (hit) {
        ++st.alone[k];
        ++lists;
        if (first < 0) first = k;
      }
    }
    if (first >= 0) {
      predicted.push_back(key);
      ++predicted_new[first];
      predicted_dup += lists - 1;
    }
  }
  EXPECT_EQ(got, predicted) << name << ": returned pairs differ from the structure's prediction";
  for (int k = 0; k < 3; ++k) EXPECT_EQ(st.per_list[k], predicted_new[k]) << name << " list " << k;
  EXPECT_EQ(st.duplicates, predicted_dup) << name;
  EXPECT_EQ(st.alone[0], st.per_list[0]) << name << ": list 0 runs first";
  return st;
}

void print_table(const std::vector<Study>& rows) {
  std::printf(
      "\npaper_staggered_pairs vs brute force, bin edge = cut-off radius\n"
      "%-14s %6s %9s %9s %7s %7s %7s %7s %9s %7s %7s %7s\n",
      "input", "n", "true", "found", "recall", "new L0", "new L1", "new L2", "dupl", "L0 only",
      "L1 only", "L2 only");
  for (const Study& s : rows)
    std::printf("%-14s %6zu %9zu %9zu %7.3f %7.3f %7.3f %7.3f %9zu %7.3f %7.3f %7.3f\n",
                s.name.c_str(), s.n, s.truth, s.found, s.recall(), s.share(0), s.share(1),
                s.share(2), s.duplicates, s.alone_recall(0), s.alone_recall(1),
                s.alone_recall(2));
  std::fflush(stdout);
}

}  // namespace

TEST(StaggeredRecall, TableAgainstBruteForce) {
  std::vector<Study> rows;
  // Uniform box: 4000 points in 10^3 m^3, cut-off 1 m (about 16 neighbours each).
  rows.push_back(study("uniform box", box(1, 4000, 10.0), 1.0f));
  // A second seed and a finer cut-off on the same density.
  rows.push_back(study("uniform box 2", box(2, 4000, 10.0), 0.7f));
  // One layer of a river: a sloping, wavy sheet, cut-off 0.4 m (about 20 neighbours).
  rows.push_back(study("sheet", sheet(3, 4000, false), 0.4f));
  // The same sheet exactly flat: the 2D situation of the paper's Figure 2.
  rows.push_back(study("flat sheet", sheet(3, 4000, true), 0.4f));
  // Dense block: 3000 points in 3^3 m^3, cut-off 1 m (about 110 per bin).
  rows.push_back(study("dense block", box(4, 3000, 3.0), 1.0f));
  print_table(rows);

  for (const Study& s : rows) {
    SCOPED_TRACE(s.name);
    ASSERT_GT(s.truth, 10000u);
    // The lists miss pairs on every input: recall strictly below 1 ...
    EXPECT_LT(s.recall(), 1.0);
    // ... the second and third lists add pairs the first one missed ...
    EXPECT_GT(s.per_list[1], 0u);
    EXPECT_GT(s.per_list[2], 0u);
    EXPECT_LT(s.alone_recall(0), s.recall());
    // ... and every list finds pairs already found (same-bin pairs in several grids).
    EXPECT_GT(s.duplicates, 0u);
  }
  // Bounds around the measured values (docs/neighbors.md lists them).
  const Study &uni = rows[0], &uni2 = rows[1], &sh = rows[2], &flat = rows[3], &dense = rows[4];
  for (const Study* s : {&uni, &uni2}) {
    SCOPED_TRACE(s->name);
    EXPECT_GT(s->recall(), 0.75);  // measured 0.800 and 0.796
    EXPECT_LT(s->recall(), 0.85);
    EXPECT_GT(s->alone_recall(0), 0.33);  // the first list alone: measured 0.401 and 0.384
    EXPECT_LT(s->alone_recall(0), 0.45);
  }
  EXPECT_GT(dense.recall(), 0.78);  // measured 0.822
  EXPECT_LT(dense.recall(), 0.87);
  EXPECT_GT(sh.recall(), 0.85);  // measured 0.886
  EXPECT_LT(sh.recall(), 0.92);
  EXPECT_GT(flat.recall(), 0.87);  // measured 0.898
  EXPECT_LT(flat.recall(), 0.92);
  // A layer spans few z bins, so fewer pairs are diagonal than in a volume.
  EXPECT_GT(sh.recall(), uni.recall());
  EXPECT_GT(flat.recall(), uni.recall());
  // In a flat layer every point has the same z bin: the z list (L2) only finds pairs that
  // share their x and y bins in grid 2, and adds few new ones.
  EXPECT_LT(flat.share(2), 0.1);
}

TEST(StaggeredRecall, UniformRecallMatchesGeometricProbability) {
  // Independent of the implementation: the probability that a pair with a uniformly random
  // offset d in the ball of radius `cell` (= 1 here), at a uniformly random position p, is
  // found by list k: same bins on the two axes other than k in grid k (shifted by k/3 of a
  // bin); on axis k any bins do, since |d| < cell keeps them adjacent.
  Rng rng(7);
  size_t n = 0, hit = 0, hit0 = 0;
  while (n < 300000) {
    const double d[3] = {rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)};
    if (d[0] * d[0] + d[1] * d[1] + d[2] * d[2] >= 1) continue;
    const double p[3] = {rng.uniform(), rng.uniform(), rng.uniform()};
    ++n;
    bool any = false;
    for (int k = 0; k < 3; ++k) {
      bool ok = true;
      for (int ax = 0; ax < 3; ++ax)
        if (ax != k) ok = ok && std::floor(p[ax] + k / 3.0) == std::floor(p[ax] + d[ax] + k / 3.0);
      if (k == 0) hit0 += ok;
      any = any || ok;
    }
    hit += any;
  }
  const double expected = double(hit) / n, expected0 = double(hit0) / n;
  // List 0 alone: E[(1 - |d_y|)(1 - |d_z|)] over the unit ball = 1/4 + 2/(5 pi) = 0.377.
  EXPECT_NEAR(expected0, 0.25 + 2 / (5 * M_PI), 0.005);
  // The 2D situation of the paper's Figure 2 with its two lists: a pair is missed iff it
  // crosses a y edge of grid 0 and an x edge of grid 1, with probability |d_x| |d_y| for
  // any stagger; over the unit disc that is 1/(2 pi), so recall = 1 - 1/(2 pi) = 0.841.
  size_t n2 = 0, hit2 = 0;
  while (n2 < 300000) {
    const double dx = rng.uniform(-1, 1), dy = rng.uniform(-1, 1);
    if (dx * dx + dy * dy >= 1) continue;
    const double px = rng.uniform(), py = rng.uniform();
    ++n2;
    hit2 += std::floor(py) == std::floor(py + dy) ||
            std::floor(px + 0.5) == std::floor(px + 0.5 + dx);
  }
  const double expected2d = double(hit2) / n2;
  EXPECT_NEAR(expected2d, 1 - 1 / (2 * M_PI), 0.005);

  const Study uni = study("uniform box 3", box(5, 4000, 10.0), 1.0f);
  std::printf(
      "geometric: recall %.3f (list 0 alone %.3f; 2D, two lists %.3f); measured uniform box: "
      "recall %.3f (list 0 alone %.3f)\n",
      expected, expected0, expected2d, uni.recall(), uni.alone_recall(0));
  // The box walls favour short offsets, which are found more often: measured is a bit higher.
  EXPECT_NEAR(uni.recall(), expected, 0.02);
  EXPECT_NEAR(uni.alone_recall(0), expected0, 0.04);
  EXPECT_LT(expected, 0.85);
}

// Whether paper_staggered_pairs returns the pair (1, 2) of a three-point input whose
// point 0 at the origin fixes the grids: with cell 1, grid k has its bin edges at
// integers + (3 - k)/3 mod 1 on every axis, i.e. grid 0 at 0, grid 1 at 2/3, grid 2 at 1/3.
bool staggered_finds(Vec3 a, Vec3 b) {
  Cloud c;
  c.add(0, 0, 0);
  c.add(a.x, a.y, a.z);
  c.add(b.x, b.y, b.z);
  NeighborList l;
  NeighborScratch scratch;
  build_neighbors(NeighborMethod::brute, c.view(), 1.0f, l, scratch);
  // Brute force: 1 and 2 are neighbours, 0 is no one's.
  EXPECT_EQ(l.count[0], 0u);
  EXPECT_EQ(l.count[1], 1u);
  const StaggeredResult r = paper_staggered_pairs(c.view(), 1.0f);
  bool found = false;
  for (const auto& p : r.pairs) {
    EXPECT_EQ(p, std::make_pair(1u, 2u));
    found |= p == std::make_pair(1u, 2u);
  }
  return found;
}

TEST(StaggeredRecall, DiagonalPairs) {
  // 0.51 apart, crossing the y edge at 1 (grid 0), the x edge at 2/3 (grid 1) and the y edge
  // at 4/3 (grid 2): diagonal in all three grids, so no list finds it.
  EXPECT_FALSE(staggered_finds({0.6f, 0.9f, 0.5f}, {0.7f, 1.4f, 0.5f}));
  // Diagonal across the corner x = y = 1 of grid 0, but inside one bin of grids 1 and 2
  // (edges at 2/3, 5/3 and at 1/3, 4/3): the staggered lists find it.
  EXPECT_TRUE(staggered_finds({0.9f, 0.9f, 0.5f}, {1.1f, 1.1f, 0.5f}));
  // Along x across an edge of grid 0: the first list finds it.
  EXPECT_TRUE(staggered_finds({0.8f, 0.5f, 0.5f}, {1.2f, 0.5f, 0.5f}));
  // Along z across edges of every grid (z from 0.3 to 1.1 crosses 1/3, 2/3 and 1): only
  // the z list (grid 2, which allows neighbouring z bins) finds it.
  EXPECT_TRUE(staggered_finds({0.8f, 0.8f, 0.3f}, {0.8f, 0.8f, 1.1f}));
}
