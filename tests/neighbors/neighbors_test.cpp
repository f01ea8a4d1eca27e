// Tests of the neighbour search: the exact sorted-list search (NeighborMethod::sorted)
// against the brute-force oracle (NeighborMethod::brute) and an independent oracle
// computed here, plus spatial_order and radix_sort.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <string>
#include <utility>
#include <vector>

#include "rivulet/core.h"
#include "neighbors/radix.h"
#include "neighbors/scratch.h"
#include "rivulet/neighbors.h"
#include "test_support.h"

using namespace rivulet;

namespace {

using test::Cloud;
using test::sorted_rows;

// Standard normal deviate (Box-Muller) from the project's generator.
double gauss(Rng& rng) {
  const double u = 1.0 - rng.uniform(), v = rng.uniform();
  return std::sqrt(-2.0 * std::log(u)) * std::cos(2.0 * M_PI * v);
}

Cloud uniform_box(uint64_t seed, size_t n, double lo, double hi) {
  Rng rng(seed);
  Cloud c;
  for (size_t i = 0; i < n; ++i) c.add(rng.uniform(lo, hi), rng.uniform(lo, hi), rng.uniform(lo, hi));
  return c;
}

// Dense Gaussian blobs, sparse outliers and groups of exactly coincident points.
Cloud clustered(uint64_t seed) {
  Rng rng(seed);
  Cloud c;
  const double centres[4][3] = {{0, 0, 0}, {0.3, 0.1, -0.2}, {-4, 2, 1}, {3, -3, -3}};
  for (const auto& ctr : centres)
    for (int i = 0; i < 450; ++i)
      c.add(ctr[0] + 0.05 * gauss(rng), ctr[1] + 0.05 * gauss(rng), ctr[2] + 0.05 * gauss(rng));
  for (int i = 0; i < 200; ++i)
    c.add(rng.uniform(-6, 6), rng.uniform(-6, 6), rng.uniform(-6, 6));
  // Coincident points: copies of existing points (inside blobs and among outliers).
  const size_t base = c.size();
  for (int g = 0; g < 20; ++g) {
    const size_t src = static_cast<size_t>(rng.next_u64() % base);
    for (int k = 0; k < 4; ++k) c.add(c.x[src], c.y[src], c.z[src]);
  }
  return c;
}

// One layer of particles on a gently sloping, wavy surface (a river-like sheet).
Cloud river_sheet(uint64_t seed, size_t n, double jitter = 1e-3) {
  Rng rng(seed);
  Cloud c;
  for (size_t i = 0; i < n; ++i) {
    const double px = rng.uniform(0, 20), py = rng.uniform(0, 5);
    const double pz = 3.0 - 0.05 * px + 0.1 * std::sin(px) * std::cos(0.7 * py);
    c.add(px, py, pz + jitter * rng.uniform(-1, 1));
  }
  return c;
}

// Structure of a list: n rows, monotone offsets, indices in range, no self, each once.
// With extra == nullptr also: every pair within radius, and the list is symmetric.
void check_invariants(const NeighborList& l, const Cloud& c, float radius, const float* extra,
                      const std::string& what) {
  const size_t n = c.size();
  ASSERT_EQ(l.rows(), n) << what;
  ASSERT_EQ(l.offset.size(), n) << what;
  ASSERT_EQ(l.part.size(), n) << what;
  // Every row lies inside its part, and the rows of a part do not overlap.
  std::vector<std::vector<std::pair<uint32_t, uint32_t>>> spans(l.parts.size());
  for (size_t i = 0; i < n; ++i) {
    ASSERT_LT(l.part[i], l.parts.size()) << what;
    ASSERT_LE(size_t(l.offset[i]) + l.count[i], l.parts[l.part[i]].size()) << what;
    if (l.count[i]) spans[l.part[i]].push_back({l.offset[i], l.offset[i] + l.count[i]});
  }
  for (auto& sp : spans) {
    std::sort(sp.begin(), sp.end());
    for (size_t k = 1; k < sp.size(); ++k) ASSERT_LE(sp[k - 1].second, sp[k].first) << what;
  }
  EXPECT_EQ(l.radius, radius) << what;
  const auto rows = sorted_rows(l);
  for (size_t i = 0; i < n; ++i) {
    for (size_t k = 0; k < rows[i].size(); ++k) {
      const uint32_t j = rows[i][k];
      ASSERT_LT(j, n) << what << " row " << i;
      ASSERT_NE(j, i) << what << ": self in row " << i;
      if (k > 0) {
        ASSERT_NE(rows[i][k - 1], j) << what << ": " << j << " twice in row " << i;
      }
      if (!extra) {
        const double dx = double(c.x[j]) - c.x[i], dy = double(c.y[j]) - c.y[i],
                     dz = double(c.z[j]) - c.z[i];
        ASSERT_LT(std::sqrt(dx * dx + dy * dy + dz * dz), double(radius) * (1 + 1e-6))
            << what << ": pair " << i << "," << j << " beyond the radius";
        ASSERT_TRUE(std::binary_search(rows[j].begin(), rows[j].end(), static_cast<uint32_t>(i)))
            << what << ": " << j << " in row " << i << " but not " << i << " in row " << j;
      }
    }
  }
}

// An oracle independent of the library, in double precision. Pairs within a relative
// 1e-5 of their cut-off are left out of the comparison (float rounding decides them).
void check_against_own_oracle(const NeighborList& l, const Cloud& c, float radius,
                              const float* extra, const std::string& what) {
  const auto rows = sorted_rows(l);
  const size_t n = c.size();
  size_t compared = 0;
  for (size_t i = 0; i < n; ++i) {
    for (size_t j = 0; j < n; ++j) {
      if (i == j) continue;
      const double dx = double(c.x[j]) - c.x[i], dy = double(c.y[j]) - c.y[i],
                   dz = double(c.z[j]) - c.z[i];
      const double d = std::sqrt(dx * dx + dy * dy + dz * dz);
      const double cut = double(radius) + (extra ? double(extra[i]) + double(extra[j]) : 0.0);
      if (std::abs(d - cut) <= 1e-5 * cut) continue;
      const bool listed =
          std::binary_search(rows[i].begin(), rows[i].end(), static_cast<uint32_t>(j));
      ASSERT_EQ(listed, d < cut) << what << ": pair " << i << "," << j << " d=" << d
                                 << " cut-off=" << cut;
      ++compared;
    }
  }
  EXPECT_GT(compared + 1, n * (n - (n > 0 ? 1 : 0)) * 9 / 10) << what << ": too few compared";
}


struct Stats {
  size_t pairs = 0;      // directed entries
  double mean_row = 0;   // mean neighbours per particle
  size_t max_row = 0;
};

// The exact methods other than the oracle.
constexpr NeighborMethod kExact[] = {NeighborMethod::sorted, NeighborMethod::octree,
                                     NeighborMethod::hashgrid};

// Builds brute and every exact method at 1 and 2 threads; requires equal neighbour
// sets between the methods and identical arrays between thread counts. Returns
// statistics of the list.
Stats compare_methods(const Cloud& c, float radius, const float* extra, const std::string& what,
                      NeighborScratch* shared_scratch = nullptr, bool own_oracle = false) {
  test::ThreadScope guard;
  NeighborList ref_brute;
  std::vector<NeighborList> ref(std::size(kExact));
  for (int threads : {1, 2}) {
    set_thread_count(threads);
    const std::string tag = what + " threads=" + std::to_string(threads);
    NeighborScratch local;
    NeighborScratch& s = shared_scratch ? *shared_scratch : local;
    NeighborList brute;
    build_neighbors(NeighborMethod::brute, c.view(), radius, brute, s, extra);
    check_invariants(brute, c, radius, extra, tag + " brute");
    const auto rb = sorted_rows(brute);
    if (own_oracle && threads == 1) check_against_own_oracle(brute, c, radius, extra, tag);
    if (threads == 1) ref_brute = brute;
    else {
      EXPECT_EQ(rivulet::test::rows_of(brute), rivulet::test::rows_of(ref_brute)) << tag << ": brute differs from 1 thread";
    }
    for (size_t q = 0; q < std::size(kExact); ++q) {
      const std::string mt = tag + " " + neighbor_method_name(kExact[q]);
      NeighborList l;
      build_neighbors(kExact[q], c.view(), radius, l, s, extra);
      check_invariants(l, c, radius, extra, mt);
      const auto rs = sorted_rows(l);
      for (size_t i = 0; i < c.size(); ++i)
        EXPECT_EQ(rs[i], rb[i]) << mt << ": row " << i << " differs from brute force";
      if (threads == 1) {
        ref[q] = l;
      } else {
        EXPECT_EQ(rivulet::test::rows_of(l), rivulet::test::rows_of(ref[q])) << mt << ": differs from 1 thread";
      }
    }
  }
  Stats st;
  st.pairs = ref_brute.entries();
  st.mean_row = c.size() ? double(st.pairs) / c.size() : 0;
  for (size_t i = 0; i < ref_brute.rows(); ++i)
    st.max_row = std::max<size_t>(st.max_row, ref_brute.count[i]);
  return st;
}

}  // namespace

TEST(NeighborSorted, UniformBoxMatchesBrute) {
  // ~30 neighbours each at radius 1.34 (density 3 per m^3), plus a sparse and a dense radius.
  const Cloud c = uniform_box(11, 3000, 0.0, 10.0);
  const Stats st = compare_methods(c, 1.34f, nullptr, "uniform r=1.34", nullptr, true);
  EXPECT_GT(st.mean_row, 20);
  EXPECT_LT(st.mean_row, 40);
  compare_methods(c, 0.3f, nullptr, "uniform r=0.3");
  const Stats dense = compare_methods(uniform_box(12, 800, 0.0, 10.0), 4.0f, nullptr, "r=4");
  EXPECT_GT(dense.mean_row, 100);
}

TEST(NeighborSorted, RadiusLargerThanTheBoxListsAllPairs) {
  const Cloud c = uniform_box(13, 300, -1.0, 1.0);
  const Stats st = compare_methods(c, 10.0f, nullptr, "all pairs");
  EXPECT_EQ(st.pairs, 300u * 299u);
}

TEST(NeighborSorted, NegativeCoordinatesMatchBrute) {
  Rng rng(21);
  Cloud c;
  for (int i = 0; i < 2500; ++i)
    c.add(rng.uniform(-60, -50), rng.uniform(-5, 5), rng.uniform(-1010, -1000));
  const Stats st = compare_methods(c, 1.0f, nullptr, "negative", nullptr, true);
  EXPECT_GT(st.mean_row, 5);
}

TEST(NeighborSorted, ClusteredWithOutliersAndCoincidentPointsMatchesBrute) {
  const Cloud c = clustered(31);
  const Stats st = compare_methods(c, 0.1f, nullptr, "clustered", nullptr, true);
  EXPECT_GT(st.max_row, 200u);  // inside a blob
  // Coincident copies see each other (distance 0 < radius).
  NeighborList l;
  NeighborScratch s;
  build_neighbors(NeighborMethod::sorted, c.view(), 0.1f, l, s);
  const size_t last = c.size() - 1;  // the last 4 points are copies of one point
  const auto rows = sorted_rows(l);
  for (size_t k = last - 3; k < last; ++k)
    EXPECT_TRUE(std::binary_search(rows[last].begin(), rows[last].end(), uint32_t(k)));
}

TEST(NeighborSorted, RiverSheetMatchesBrute) {
  const Cloud c = river_sheet(41, 4000);
  const Stats st = compare_methods(c, 0.4f, nullptr, "sheet", nullptr, true);
  EXPECT_GT(st.mean_row, 15);  // about 20 neighbours each
  EXPECT_LT(st.mean_row, 25);
  // Exactly flat (all z equal) as well.
  Cloud flat = c;
  std::fill(flat.z.begin(), flat.z.end(), 2.5f);
  compare_methods(flat, 0.4f, nullptr, "flat sheet");
}

TEST(NeighborSorted, PerParticleExtraMatchesBruteAndOwnOracle) {
  Rng rng(51);
  for (int variant = 0; variant < 3; ++variant) {
    const Cloud c = variant == 2 ? river_sheet(52, 2500) : uniform_box(53 + variant, 2500, -5, 5);
    const float radius = variant == 2 ? 0.3f : 0.8f;
    std::vector<float> extra(c.size());
    for (auto& e : extra) e = static_cast<float>(rng.uniform(0.0, 0.25 * radius));
    for (size_t i = 0; i < extra.size(); i += 7) extra[i] = 0.0f;
    if (variant == 1) extra[123] = 3.0f * radius;  // one large skin widens the bins
    const std::string what = "extra variant " + std::to_string(variant);
    const Stats st = compare_methods(c, radius, extra.data(), what, nullptr, true);
    // The skins add pairs: more than the plain radius gives.
    NeighborList plain;
    NeighborScratch s;
    build_neighbors(NeighborMethod::brute, c.view(), radius, plain, s);
    EXPECT_GT(st.pairs, plain.entries()) << what;
    if (variant == 1) {
      EXPECT_GT(st.max_row, 100u) << what;  // the particle with the big skin
    }
  }
}

TEST(NeighborSorted, FewLargeSkinsAmongSmallOnesMatchBrute) {
  // Skins with a heavy tail (a few fast particles): pairs between two large skins, between
  // a large and a small one, and between small ones must all be listed in both rows.
  Rng rng(57);
  struct Variant {
    const char* name;
    double heavy_share, heavy_lo, heavy_hi, light_hi;
  };
  const Variant variants[] = {{"5% heavy", 0.05, 0.5, 3.0, 0.05},
                              {"12% heavy", 0.12, 0.5, 3.0, 0.05},
                              {"1 heavy in 2000", 0.0005, 2.0, 4.0, 0.1},
                              {"all small", 0.0, 0.0, 0.0, 0.015},
                              {"all equal", 0.0, 0.0, 0.0, 0.0}};
  for (const Variant& v : variants) {
    const Cloud c = uniform_box(58, 2000, -4, 4);
    const float radius = 0.7f;
    std::vector<float> extra(c.size());
    for (auto& e : extra) {
      const bool heavy = rng.uniform() < v.heavy_share;
      e = static_cast<float>(radius * (heavy ? rng.uniform(v.heavy_lo, v.heavy_hi)
                                             : rng.uniform(0.0, v.light_hi)));
    }
    if (std::string(v.name) == "all equal") std::fill(extra.begin(), extra.end(), 0.1f * radius);
    compare_methods(c, radius, extra.data(), v.name, nullptr, true);
  }
  // Large skins on coincident points inside dense blobs.
  const Cloud cl = clustered(59);
  std::vector<float> extra(cl.size(), 0.002f);
  for (size_t i = cl.size() - 80; i < cl.size(); i += 3) extra[i] = 0.3f;
  compare_methods(cl, 0.05f, extra.data(), "clustered, large skins on copies");
}

TEST(NeighborSorted, ZeroExtraEqualsNoExtra) {
  const Cloud c = uniform_box(61, 1500, 0, 6);
  const std::vector<float> zero(c.size(), 0.0f);
  NeighborScratch s;
  NeighborList a, b;
  build_neighbors(NeighborMethod::sorted, c.view(), 0.7f, a, s);
  build_neighbors(NeighborMethod::sorted, c.view(), 0.7f, b, s, zero.data());
  EXPECT_EQ(sorted_rows(a), sorted_rows(b));
}

TEST(NeighborSorted, EmptyAndTinyInputs) {
  for (NeighborMethod m : {NeighborMethod::brute, NeighborMethod::sorted, NeighborMethod::octree,
                           NeighborMethod::hashgrid, NeighborMethod::staggered}) {
    NeighborScratch s;
    NeighborList l;
    l = rivulet::test::list_from_rows({{1, 2, 3}, {4, 5}});  // stale content must be replaced
    Cloud empty;
    build_neighbors(m, empty.view(), 1.0f, l, s);
    EXPECT_EQ(l.rows(), 0u);
    EXPECT_EQ(l.entries(), 0u);
    EXPECT_EQ(l.radius, 1.0f);
  }
  Cloud one;
  one.add(-3, 4, 5);
  EXPECT_EQ(compare_methods(one, 1.0f, nullptr, "n=1").pairs, 0u);
  Cloud two;
  two.add(0.5, -0.25, 7);
  two.add(0.5, 0.25, 7);
  EXPECT_EQ(compare_methods(two, 0.6f, nullptr, "n=2 near").pairs, 2u);
  EXPECT_EQ(compare_methods(two, 0.4f, nullptr, "n=2 far").pairs, 0u);
  const float e[2] = {0.06f, 0.06f};  // 0.4 + 0.12 > 0.5
  EXPECT_EQ(compare_methods(two, 0.4f, e, "n=2 skins").pairs, 2u);
}

TEST(NeighborSorted, AllPointsIdentical) {
  Cloud c;
  for (int i = 0; i < 64; ++i) c.add(-1.5, 2.25, 1e3);
  const Stats st = compare_methods(c, 0.01f, nullptr, "identical");
  EXPECT_EQ(st.pairs, 64u * 63u);
}

TEST(NeighborSorted, PointsExactlyAtRadiusAreNotNeighbours) {
  // A lattice of spacing 0.5 (exact in float): distance == radius is excluded (strict <),
  // one ulp more radius includes the 6 axis neighbours.
  Cloud c;
  for (int i = -4; i < 4; ++i)
    for (int j = -4; j < 4; ++j)
      for (int k = -4; k < 4; ++k) c.add(0.5 * i, 0.5 * j, 0.5 * k);
  EXPECT_EQ(compare_methods(c, 0.5f, nullptr, "at radius").pairs, 0u);
  const float above = std::nextafter(0.5f, 1.0f);
  const Stats st = compare_methods(c, above, nullptr, "above radius");
  EXPECT_EQ(st.pairs, 3u * 2u * 7u * 8u * 8u);  // 7 edges per line, 64 lines per axis, both ways
  EXPECT_EQ(st.max_row, 6u);
  // Diagonals at 0.5*sqrt(2): just inside a radius of 0.7072, just outside 0.7071.
  EXPECT_EQ(compare_methods(c, 0.7072f, nullptr, "diagonal in").max_row, 18u);
  EXPECT_EQ(compare_methods(c, 0.7071f, nullptr, "diagonal out").max_row, 6u);
}

TEST(NeighborSorted, FarOutlierInflatingTheBoundingBox) {
  // The outliers are ~1e7 bins away: bin indices clamp, and results must still be exact.
  Cloud c = uniform_box(71, 2000, 0.0, 1.0);
  c.add(1e5, -1e5, 1e5);
  c.add(1e5 + 0.004, -1e5, 1e5);  // a neighbour of the outlier, far out
  c.add(-1e5, 1e5, -1e5);
  const Stats st = compare_methods(c, 0.01f, nullptr, "far outlier r=0.01");
  EXPECT_GT(st.pairs, 0u);
  NeighborList l;
  NeighborScratch s;
  build_neighbors(NeighborMethod::sorted, c.view(), 0.01f, l, s);
  const auto rows = sorted_rows(l);
  EXPECT_EQ(rows[2000], std::vector<uint32_t>{2001});
  EXPECT_TRUE(rows[2002].empty());
  compare_methods(c, 0.1f, nullptr, "far outlier r=0.1");
}

TEST(NeighborSorted, ScratchReuseAcrossInputs) {
  // One scratch for inputs of different sizes and radii, in an order that shrinks and grows.
  NeighborScratch s;
  compare_methods(uniform_box(81, 2000, 0, 8), 1.0f, nullptr, "reuse a", &s);
  compare_methods(clustered(82), 0.08f, nullptr, "reuse b", &s);
  compare_methods(uniform_box(83, 50, 0, 2), 0.5f, nullptr, "reuse c", &s);
  compare_methods(river_sheet(84, 3000), 0.45f, nullptr, "reuse d", &s);
}

TEST(NeighborSorted, SeveralSeedsAndRadii) {
  for (uint64_t seed = 100; seed < 106; ++seed) {
    Rng rng(seed);
    const size_t n = 200 + rng.next_u64() % 1200;
    const float r = static_cast<float>(rng.uniform(0.2, 2.0));
    compare_methods(uniform_box(seed, n, -3, 4), r, nullptr,
                    "seed " + std::to_string(seed) + " r=" + std::to_string(r));
  }
}

// Ulp-level skins: the bin edge is radius + 2*e_cap, so a pair's cut-off must never
// round above it, and it must be the same seen from either particle. Both hold when
// the cut-off is evaluated as radius + (extra_i + extra_j); evaluated as
// (radius + extra_i) + extra_j a pair two bins apart is missed, or listed in one row.
TEST(NeighborSorted, UlpLevelSkinsAreExactAndSymmetric) {
  const float e = 0.6f * std::ldexp(1.0f, -23);
  for (int a = -40; a <= 40; a += 4)
    for (int b = -2; b <= 2; ++b) {
      Cloud c;
      c.add(-1.0f - std::ldexp(1.0f, -23), 0, 0);
      c.add(-std::ldexp(1.0f, -30) + a * std::ldexp(1.0f, -28), 0, 0);
      c.add(1.0f + std::ldexp(1.0f, -23) + b * std::ldexp(1.0f, -23), 0, 0);
      const float extra[3] = {e, e, e};
      compare_methods(c, 1.0f, extra, "a=" + std::to_string(a) + " b=" + std::to_string(b));
    }
  // Two skins whose sums round differently in the two orders; the distance lies between.
  const float ei = 0.0649144053f, ej = 0.0215577018f;
  ASSERT_NE((1.0f + ei) + ej, (1.0f + ej) + ei);
  Cloud c;
  c.add(0, 0, 0);
  c.add(std::min((1.0f + ei) + ej, (1.0f + ej) + ei), 0, 0);
  const float extra[2] = {ei, ej};
  for (NeighborMethod m : {NeighborMethod::brute, NeighborMethod::sorted, NeighborMethod::octree,
                           NeighborMethod::hashgrid, NeighborMethod::staggered}) {
    NeighborList l;
    NeighborScratch s;
    build_neighbors(m, c.view(), 1.0f, l, s, extra);
    EXPECT_EQ(l.count[0], l.count[1])
        << (m == NeighborMethod::brute ? "brute" : "sorted") << ": asymmetric rows";
  }
}

TEST(NeighborSpatialOrder, IsAPermutationSortedByBinId) {
  for (int variant = 0; variant < 3; ++variant) {
    const Cloud c = variant == 0   ? uniform_box(91, 5000, -20, 30)
                    : variant == 1 ? clustered(92)
                                   : river_sheet(93, 4000);
    const float cell = variant == 1 ? 0.1f : 0.7f;
    NeighborScratch s;
    std::vector<uint32_t> perm;
    spatial_order(c.view(), cell, perm, s);
    ASSERT_EQ(perm.size(), c.size());
    std::vector<uint32_t> sorted = perm;
    std::sort(sorted.begin(), sorted.end());
    std::vector<uint32_t> iota(c.size());
    std::iota(iota.begin(), iota.end(), 0u);
    ASSERT_EQ(sorted, iota) << "not a permutation";
    // Bin ids computed here: bins of edge `cell` from the lowest coordinate.
    const float mx = *std::min_element(c.x.begin(), c.x.end());
    const float my = *std::min_element(c.y.begin(), c.y.end());
    const float mz = *std::min_element(c.z.begin(), c.z.end());
    auto id = [&](uint32_t i) {
      const uint64_t ix = static_cast<uint64_t>(std::floor((double(c.x[i]) - mx) / cell));
      const uint64_t iy = static_cast<uint64_t>(std::floor((double(c.y[i]) - my) / cell));
      const uint64_t iz = static_cast<uint64_t>(std::floor((double(c.z[i]) - mz) / cell));
      return (iz << 42) | (iy << 21) | ix;
    };
    size_t distinct = 1;
    for (size_t k = 1; k < perm.size(); ++k) {
      const uint64_t a = id(perm[k - 1]), b = id(perm[k]);
      ASSERT_LE(a, b) << "variant " << variant << " position " << k;
      if (a == b) {
        ASSERT_LT(perm[k - 1], perm[k]) << "ties must keep index order";
      }
      distinct += a != b;
    }
    EXPECT_GT(distinct, 50u);  // the order is not trivially one bin
    // Not the identity: the input is not already in bin order.
    EXPECT_NE(perm, iota);
  }
}

TEST(NeighborSpatialOrder, ZFirstThenYThenX) {
  // Four points in four bins: the id |0|iz|iy|ix| makes z the slowest axis.
  Cloud c;
  c.add(0.0, 0.0, 1.5);  // iz=1
  c.add(0.0, 1.5, 0.0);  // iy=1
  c.add(1.5, 0.0, 0.0);  // ix=1
  c.add(0.0, 0.0, 0.0);  // origin bin
  NeighborScratch s;
  std::vector<uint32_t> perm;
  spatial_order(c.view(), 1.0f, perm, s);
  EXPECT_EQ(perm, (std::vector<uint32_t>{3, 2, 1, 0}));
}

TEST(NeighborRadixSort, MatchesStableSortOnRandomKeys) {
  Rng rng(101);
  std::vector<uint64_t> keys, kt;
  std::vector<uint32_t> values, vt;
  // 100,000 keys take the parallel passes; both sizes run on one thread and on two.
  rivulet::test::ThreadScope guard;
  for (int variant = 0; variant < 14; ++variant) {
    const size_t n = variant < 7 ? 20000 : 100000;
    rivulet::set_thread_count(1 + variant % 2);
    keys.resize(n);
    values.resize(n);
    for (size_t i = 0; i < n; ++i) {
      uint64_t k = rng.next_u64();
      const int shape = variant % 7;
      if (shape == 1) k %= 97;                     // many ties, one byte varies
      if (shape == 2) k &= 0xff00'0000'0000'00ffull;  // low and top byte vary only
      if (shape == 3) k = (k % 5) << 61;           // top bits only (most passes skipped)
      if (shape == 4) k = 0x1234'5678'9abc'def0ull;  // all equal: nothing to do
      // 32 varying bits, every other one: the most that travel packed with the value;
      // 33: one more, apart from it.
      if (shape == 5) k &= 0x5555'5555'5555'5555ull;
      if (shape == 6) k &= 0x0000'0001'ffff'ffffull;
      keys[i] = k;
      values[i] = static_cast<uint32_t>(i);
    }
    std::vector<std::pair<uint64_t, uint32_t>> ref(n);
    for (size_t i = 0; i < n; ++i) ref[i] = {keys[i], values[i]};
    std::stable_sort(ref.begin(), ref.end(),
                     [](const auto& a, const auto& b) { return a.first < b.first; });
    radix_sort(keys, values, kt, vt);
    ASSERT_EQ(keys.size(), n);
    ASSERT_EQ(values.size(), n);
    for (size_t i = 0; i < n; ++i) {
      ASSERT_EQ(keys[i], ref[i].first) << "variant " << variant << " at " << i;
      ASSERT_EQ(values[i], ref[i].second) << "variant " << variant << " at " << i << " (stability)";
    }
  }
}

TEST(NeighborRadixSort, PayloadFollowsKeysAndTinyInputs) {
  std::vector<uint64_t> keys{5, 3, 5, 1, 3}, kt;
  std::vector<uint32_t> values{50, 30, 51, 10, 31}, vt;
  radix_sort(keys, values, kt, vt);
  EXPECT_EQ(keys, (std::vector<uint64_t>{1, 3, 3, 5, 5}));
  EXPECT_EQ(values, (std::vector<uint32_t>{10, 30, 31, 50, 51}));
  std::vector<uint64_t> one{42};
  std::vector<uint32_t> one_v{7};
  radix_sort(one, one_v, kt, vt);
  EXPECT_EQ(one, std::vector<uint64_t>{42});
  EXPECT_EQ(one_v, std::vector<uint32_t>{7});
  std::vector<uint64_t> none;
  std::vector<uint32_t> none_v;
  radix_sort(none, none_v, kt, vt);
  EXPECT_TRUE(none.empty());
  // Keys differing only in the top bit (bit 63) and the lowest bit.
  std::vector<uint64_t> hi{1ull << 63, 1, 0, (1ull << 63) | 1};
  std::vector<uint32_t> hi_v{0, 1, 2, 3};
  radix_sort(hi, hi_v, kt, vt);
  EXPECT_EQ(hi_v, (std::vector<uint32_t>{2, 1, 0, 3}));
}

TEST(NeighborSorted, PointsAlreadyInBinOrderAreSearchedInPlace) {
  // Points put in the search's own bin order (as the step puts the particles before
  // each build): the search sorts nothing, copies nothing, and finds the same pairs as
  // brute force, with skins and without.
  for (int with_extra = 0; with_extra < 2; ++with_extra) {
    const Cloud raw = river_sheet(61, 3000);
    const float radius = 0.3f;
    std::vector<float> skin(raw.size(), 0.0f);
    Rng rng(62);
    for (auto& e : skin) e = with_extra ? static_cast<float>(rng.uniform(0.0, 0.05)) : 0.0f;
    NeighborScratch s;
    const float cap = with_extra ? sorted_skin_cap(radius, skin.data(), raw.size(), s) : 0.0f;
    std::vector<uint32_t> perm;
    spatial_order(raw.view(), sorted_list_cell(radius, cap), perm, s);
    Cloud c;
    std::vector<float> e;
    for (uint32_t k : perm) {
      c.add(raw.x[k], raw.y[k], raw.z[k]);
      e.push_back(skin[k]);
    }
    const float* extra = with_extra ? e.data() : nullptr;
    NeighborList got, ref;
    NeighborScratch fresh, sb;
    build_neighbors(NeighborMethod::sorted, c.view(), radius, got, fresh, extra, with_extra ? cap : -1.0f);
    EXPECT_TRUE(fresh.get().in_order) << with_extra;
    EXPECT_TRUE(fresh.get().sx.empty() && fresh.get().sy.empty() && fresh.get().sz.empty()) << with_extra;
    build_neighbors(NeighborMethod::brute, c.view(), radius, ref, sb, extra);
    EXPECT_EQ(sorted_rows(got), sorted_rows(ref)) << with_extra;
    EXPECT_GT(ref.entries(), 5 * c.size()) << with_extra;
    // The same points shuffled are sorted and copied, with the same pairs.
    NeighborScratch again;
    Cloud shuffled;
    std::vector<uint32_t> back(c.size());
    for (size_t k = 0; k < c.size(); ++k) back[k] = static_cast<uint32_t>(c.size() - 1 - k);
    for (uint32_t k : back) shuffled.add(c.x[k], c.y[k], c.z[k]);
    std::vector<float> es;
    for (uint32_t k : back) es.push_back(e[k]);
    NeighborList rev;
    build_neighbors(NeighborMethod::sorted, shuffled.view(), radius, rev, again, with_extra ? es.data() : nullptr);
    EXPECT_FALSE(again.get().in_order) << with_extra;
    const auto rrows = sorted_rows(rev), frows = sorted_rows(got);
    for (size_t k = 0; k < c.size(); ++k) {
      std::vector<uint32_t> mapped;
      for (uint32_t m : rrows[k]) mapped.push_back(back[m]);
      std::sort(mapped.begin(), mapped.end());
      ASSERT_EQ(mapped, frows[back[k]]) << with_extra << " point " << k;
    }
  }
}
