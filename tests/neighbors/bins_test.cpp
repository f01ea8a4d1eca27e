// The bins of the exact sorted search (NeighborBins), as the simulation's passes walk
// them: every pair within the cut-off is a candidate exactly once, and the SPH sums
// and the particle collisions over the bins match those over brute-force rows.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <vector>

#include "rivulet/collide.h"
#include "rivulet/core.h"
#include "neighbors/scratch.h"
#include "rivulet/neighbors.h"
#include "rivulet/sph.h"
#include "test_support.h"

namespace {

using rivulet::NeighborBins;
using rivulet::NeighborList;
using rivulet::NeighborMethod;
using rivulet::NeighborScratch;
using rivulet::PointsView;

using rivulet::test::skin_sheet;
using Sheet = rivulet::test::SkinCloud;

// The sheet put in bin order, with the scratch that sorted it.
Sheet in_bin_order(const Sheet& c, float radius, float cap, NeighborScratch& s) {
  const std::vector<uint32_t>& perm = rivulet::bin_order(c.view(), radius, c.extra.data(), cap, s);
  Sheet o;
  for (uint32_t k : perm) {
    o.add(c.x[k], c.y[k], c.z[k]);
    o.extra.push_back(c.extra[k]);
  }
  return o;
}
Sheet in_bin_order(const Sheet& c, float radius, float cap) {
  NeighborScratch s;
  return in_bin_order(c, radius, cap, s);
}

// Two builds of the bins are the same.
void expect_same_bins(const NeighborBins& a, const NeighborBins& b) {
  EXPECT_EQ(a.n, b.n);
  EXPECT_EQ(a.binned, b.binned);
  EXPECT_EQ(a.start, b.start);
  EXPECT_EQ(a.range, b.range);
  EXPECT_EQ(a.near_start, b.near_start);
  EXPECT_EQ(a.near, b.near);
  EXPECT_EQ(a.partner_start, b.partner_start);
  EXPECT_EQ(a.partners, b.partners);
  EXPECT_EQ(a.wide_start, b.wide_start);
  EXPECT_EQ(a.wide_rows, b.wide_rows);
}

// The entries of group c's ranges, in order, each with whether `near` marks it.
std::vector<std::pair<uint32_t, bool>> range_entries(const NeighborBins& b, size_t c) {
  std::vector<std::pair<uint32_t, bool>> out;
  uint32_t m = b.near_start[c];
  for (int q = 0; q < NeighborBins::kRanges; ++q) {
    const uint32_t lo = b.range[2 * (NeighborBins::kRanges * c + q)], hi = b.range[2 * (NeighborBins::kRanges * c + q) + 1];
    for (uint32_t j = lo; j < hi; j += 16, ++m) {
      // No mark past the range's end.
      EXPECT_EQ(b.near[m] >> std::min<uint32_t>(hi - j, 16), 0u) << "group " << c << " range " << q;
      for (uint32_t k = j; k < std::min(hi, j + 16); ++k) out.emplace_back(k, (b.near[m] >> (k - j)) & 1u);
    }
  }
  EXPECT_EQ(m, b.near_start[c + 1]) << "group " << c;
  return out;
}

// Candidates of point i: its group's marked range entries and its wide partners, or
// its wide row.
std::vector<uint32_t> candidates(const NeighborBins& b, uint32_t i) {
  std::vector<uint32_t> out;
  if (i >= b.binned) {
    const size_t w = i - b.binned;
    return {b.wide_rows.begin() + b.wide_start[w], b.wide_rows.begin() + b.wide_start[w + 1]};
  }
  const size_t c = static_cast<size_t>(std::upper_bound(b.start.begin(), b.start.end(), i) - b.start.begin()) - 1;
  for (const auto& [j, marked] : range_entries(b, c))
    if (marked) out.push_back(j);
  for (uint32_t a = b.partner_start[c]; a < b.partner_start[c + 1]; ++a)
    if (b.partners[a].first == i) out.push_back(b.partners[a].second);
  return out;
}

struct Case {
  double share;
  float skin;
};
const Case kCases[] = {{0.0, 0.0f}, {0.004, 0.8f}, {0.008, 0.4f}, {0.002, 3.0f}};

// A sheet of case cs in bin order for the cut-off `radius`, with its skin cap.
struct BinnedSheet {
  Sheet c;
  float cap;
};
BinnedSheet binned_sheet(size_t n, Case cs, unsigned seed, float radius) {
  const Sheet raw = skin_sheet(n, cs.share, cs.skin, seed);
  NeighborScratch s;
  const float cap = rivulet::sorted_skin_cap(radius, raw.extra.data(), raw.size(), s);
  return {in_bin_order(raw, radius, cap), cap};
}

TEST(NeighborBins, EveryPairWithinTheCutOffIsACandidateOnce) {
  rivulet::test::ThreadScope guard;
  const float radius = 0.9f;
  for (const Case cs : kCases) {
    SCOPED_TRACE(testing::Message() << "share " << cs.share << " skin " << cs.skin);
    const auto [c, cap] = binned_sheet(5000, cs, 17, radius);
    NeighborScratch s;
    NeighborBins b1, b2;
    rivulet::set_thread_count(1);
    ASSERT_TRUE(rivulet::build_bins(c.view(), radius, c.extra.data(), cap, b1, s));
    rivulet::set_thread_count(2);
    NeighborScratch s2;
    ASSERT_TRUE(rivulet::build_bins(c.view(), radius, c.extra.data(), cap, b2, s2));
    expect_same_bins(b1, b2);
    ASSERT_EQ(b1.n, c.size());
    for (size_t g = 0; g < b1.groups(); ++g) {
      ASSERT_GE(b1.start[g + 1], b1.start[g] + 1) << "group " << g;
      ASSERT_LE(b1.start[g + 1], b1.start[g] + NeighborBins::kGroup) << "group " << g;
    }
    if (cs.share > 0) {
      EXPECT_LT(b1.binned, b1.n);  // wide points, kept apart
      EXPECT_GT(b1.partners.size(), 0u);
    } else {
      EXPECT_EQ(b1.binned, b1.n);
    }
    NeighborList brute;
    NeighborScratch sb;
    rivulet::build_neighbors(NeighborMethod::brute, c.view(), radius, brute, sb, c.extra.data());
    const auto want = rivulet::test::sorted_rows(brute);
    size_t listed = 0, offered = 0;
    for (uint32_t i = 0; i < c.size(); ++i) {
      std::vector<uint32_t> got = candidates(b1, i);
      const size_t self = static_cast<size_t>(std::count(got.begin(), got.end(), i));
      // A binned point is among its own bin's candidates; a wide row leaves it out.
      ASSERT_EQ(self, i < b1.binned ? 1u : 0u) << "point " << i;
      got.erase(std::remove(got.begin(), got.end(), i), got.end());
      std::sort(got.begin(), got.end());
      ASSERT_TRUE(std::adjacent_find(got.begin(), got.end()) == got.end()) << "point " << i << " has a twice-listed candidate";
      ASSERT_TRUE(std::includes(got.begin(), got.end(), want[i].begin(), want[i].end())) << "point " << i;
      if (i >= b1.binned) {
        EXPECT_EQ(got, want[i]) << "wide point " << i;
      }
      listed += want[i].size();
      offered += got.size();
    }
    EXPECT_GT(listed, c.size() * 10);  // a meaningful neighbourhood
    // The candidates are a bounded superset: those of the group's points.
    EXPECT_LT(offered, 4 * listed);
    // The marks are exact: an entry is marked where it is within the reach of one of
    // the group's points (to a relative 1e-4), and only there.
    size_t entries = 0, marked = 0;
    for (size_t g = 0; g < b1.groups(); ++g)
      for (const auto& [j, mark] : range_entries(b1, g)) {
        float nearest = 1e30f;  // least distance / reach over the group's points
        for (uint32_t i = b1.start[g]; i < b1.start[g + 1]; ++i) {
          const float dx = c.x[j] - c.x[i], dy = c.y[j] - c.y[i], dz = c.z[j] - c.z[i];
          nearest = std::min(nearest, std::sqrt(dx * dx + dy * dy + dz * dz) / (radius + c.extra[i] + c.extra[j]));
        }
        if (std::abs(nearest - 1.0f) > 1e-4f) {
          ASSERT_EQ(mark, nearest < 1.0f) << "group " << g << " entry " << j << ": " << nearest;
        }
        ++entries;
        marked += mark;
      }
    EXPECT_LT(marked, entries * 3 / 4);  // the marks leave a good share out
    EXPECT_GT(marked, entries / 5);
  }
}

// Without skins the marks take the cut-off alone: every pair within it is a marked
// candidate, and an entry is marked only where it is within the cut-off of one of its
// group's points.
TEST(NeighborBins, MarksWithoutSkinsTakeTheCutOff) {
  const float radius = 0.9f;
  const Sheet raw = skin_sheet(3000, 0.0, 0.0f, 23);
  NeighborScratch s;
  const std::vector<uint32_t>& perm = rivulet::bin_order(raw.view(), radius, nullptr, 0.0f, s);
  rivulet::test::Cloud c;
  for (uint32_t k : perm) c.add(raw.x[k], raw.y[k], raw.z[k]);
  NeighborBins b;
  ASSERT_TRUE(rivulet::build_bins(c.view(), radius, nullptr, 0.0f, b, s));
  ASSERT_EQ(b.binned, b.n);
  NeighborList brute;
  NeighborScratch sb;
  rivulet::build_neighbors(NeighborMethod::brute, c.view(), radius, brute, sb);
  const auto want = rivulet::test::sorted_rows(brute);
  for (uint32_t i = 0; i < c.size(); ++i) {
    std::vector<uint32_t> got = candidates(b, i);
    std::sort(got.begin(), got.end());
    ASSERT_TRUE(std::includes(got.begin(), got.end(), want[i].begin(), want[i].end())) << "point " << i;
  }
  size_t entries = 0, marked = 0;
  for (size_t g = 0; g < b.groups(); ++g)
    for (const auto& [j, mark] : range_entries(b, g)) {
      float nearest = 1e30f;
      for (uint32_t i = b.start[g]; i < b.start[g + 1]; ++i) {
        const float dx = c.x[j] - c.x[i], dy = c.y[j] - c.y[i], dz = c.z[j] - c.z[i];
        nearest = std::min(nearest, std::sqrt(dx * dx + dy * dy + dz * dz) / radius);
      }
      if (std::abs(nearest - 1.0f) > 1e-4f) {
        ASSERT_EQ(mark, nearest < 1.0f) << "group " << g << " entry " << j;
      }
      ++entries;
      marked += mark;
    }
  EXPECT_LT(marked, entries * 3 / 4);
}

TEST(NeighborBins, PointsOutOfBinOrderAreRefused) {
  const Sheet c = skin_sheet(2000, 0.0, 0.0f, 5);
  Sheet shuffled = c;
  std::mt19937 g(2);
  std::vector<size_t> idx(c.size());
  std::iota(idx.begin(), idx.end(), 0);
  std::shuffle(idx.begin(), idx.end(), g);
  for (size_t k = 0; k < idx.size(); ++k) {
    shuffled.x[k] = c.x[idx[k]];
    shuffled.y[k] = c.y[idx[k]];
    shuffled.z[k] = c.z[idx[k]];
  }
  NeighborScratch s;
  NeighborBins b;
  EXPECT_FALSE(rivulet::build_bins(shuffled.view(), 0.9f, shuffled.extra.data(), 0.02f, b, s));
  EXPECT_EQ(b.n, 0u);
  EXPECT_EQ(b.groups(), 0u);
  const Sheet o = in_bin_order(c, 0.9f, 0.02f);
  EXPECT_TRUE(rivulet::build_bins(o.view(), 0.9f, o.extra.data(), 0.02f, b, s));
  EXPECT_EQ(b.n, c.size());
}

// build_bins_sorted() takes the bin ids the sort left in the scratch: its bins are
// those build_bins() finds again from the points, on one thread or two, and the rows
// of the wide points (enough of them that their search runs on every thread) hold
// exactly the points within their cut-off.
TEST(NeighborBins, SortedBuildTakesTheSortsKeys) {
  rivulet::test::ThreadScope guard;
  const float radius = 0.9f;
  const Sheet raw = skin_sheet(20000, 0.008, 0.4f, 41);
  NeighborScratch s;
  const float cap = rivulet::sorted_skin_cap(radius, raw.extra.data(), raw.size(), s);
  for (int threads : {1, 2}) {
    SCOPED_TRACE(testing::Message() << threads << " thread(s)");
    rivulet::set_thread_count(threads);
    const Sheet o = in_bin_order(raw, radius, cap, s);
    NeighborBins sorted, found;
    ASSERT_TRUE(rivulet::build_bins_sorted(o.view(), radius, o.extra.data(), cap, sorted, s));
    rivulet::set_thread_count(1);
    NeighborScratch fresh;
    ASSERT_TRUE(rivulet::build_bins(o.view(), radius, o.extra.data(), cap, found, fresh));
    expect_same_bins(sorted, found);
    ASSERT_GE(sorted.n - sorted.binned, 64u);
    // The bins' list lives in the sort's buffers without growing them (the memory
    // per particle counts their capacity).
    const rivulet::detail::SearchScratch& ss = s.get();
    for (size_t cap_now : {ss.keys.capacity(), ss.keys_tmp.capacity(), ss.order.capacity(), ss.order_tmp.capacity()})
      EXPECT_LE(cap_now, raw.size());
    for (size_t k = sorted.binned; k < sorted.n; ++k) {
      std::vector<uint32_t> want;
      for (size_t m = 0; m < o.size(); ++m) {
        const float dx = o.x[m] - o.x[k], dy = o.y[m] - o.y[k], dz = o.z[m] - o.z[k];
        const float cut = radius + (o.extra[k] + o.extra[m]);
        if (m != k && dx * dx + dy * dy + dz * dz < cut * cut) want.push_back(static_cast<uint32_t>(m));
      }
      const size_t w = k - sorted.binned;
      const std::vector<uint32_t> got(sorted.wide_rows.begin() + sorted.wide_start[w],
                                      sorted.wide_rows.begin() + sorted.wide_start[w + 1]);
      ASSERT_EQ(got, want) << "wide point " << k;
    }
  }
  // Without wide points every point may have its bin: still no growth.
  {
    const Sheet plain = skin_sheet(3000, 0.0, 0.0f, 43);
    NeighborScratch s3;
    const Sheet o = in_bin_order(plain, radius, 0.02f, s3);
    NeighborBins b3;
    ASSERT_TRUE(rivulet::build_bins_sorted(o.view(), radius, o.extra.data(), 0.02f, b3, s3));
    EXPECT_EQ(b3.binned, b3.n);
    for (size_t cap_now : {s3.get().keys_tmp.capacity(), s3.get().order_tmp.capacity()})
      EXPECT_LE(cap_now, plain.size());
  }
  // With a scratch that holds no sort of these points, it finds the ids itself, and
  // refuses points out of order as build_bins() does.
  NeighborScratch other;
  NeighborBins b;
  EXPECT_FALSE(rivulet::build_bins_sorted(raw.view(), radius, raw.extra.data(), cap, b, other));
  EXPECT_EQ(b.n, 0u);
}

// Relative difference, with a floor for values near zero.
float rel(float a, float b, float floor) { return std::abs(a - b) / std::max({std::abs(a), std::abs(b), floor}); }

TEST(NeighborBins, SphSumsAndCollisionsMatchTheRows) {
  rivulet::test::ThreadScope guard(2);
  const float h = 0.9f;
  for (const Case cs : kCases) {
    SCOPED_TRACE(testing::Message() << "share " << cs.share << " skin " << cs.skin);
    const auto [c, cap] = binned_sheet(4000, cs, 29, h);
    NeighborScratch s;
    const size_t n = c.size();
    // Particles with radius 0.2-0.3 m (contacts at spacing 0.5) and random velocities.
    rivulet::Particles p;
    std::mt19937 g(3);
    std::uniform_real_distribution<float> u(-1, 1);
    for (size_t i = 0; i < n; ++i) {
      const float r = 0.25f + 0.05f * u(g);
      p.push({c.x[i], c.y[i], c.z[i]}, {u(g), u(g), u(g)}, r, 1000.0f * rivulet::particle_volume(r),
             static_cast<uint32_t>(i));
    }
    NeighborBins b;
    ASSERT_TRUE(rivulet::build_bins(c.view(), h, c.extra.data(), cap, b, s));
    NeighborList rows;
    NeighborScratch sr;
    rivulet::build_neighbors(NeighborMethod::brute, c.view(), h, rows, sr, c.extra.data());
    rivulet::SphSettings sph;
    sph.h = h;
    sph.viscosity = 2.0f;
    const rivulet::KinematicView kin{p.x.data(), p.y.data(), p.z.data(), p.vx.data(), p.vy.data(), p.vz.data()};
    std::vector<float> d1(n), p1(n), d2(n), p2(n);
    rivulet::compute_density(sph, kin, p.mass.data(), rows, d1.data(), p1.data(), n);
    rivulet::compute_density(sph, kin, p.mass.data(), b, d2.data(), p2.data());
    float worst = 0;
    for (size_t i = 0; i < n; ++i) worst = std::max(worst, rel(d1[i], d2[i], 1e-3f));
    EXPECT_LT(worst, 2e-5f) << "density";
    std::vector<float> a1[3], a2[3];
    for (int k = 0; k < 3; ++k) {
      a1[k].resize(n);
      a2[k].resize(n);
    }
    rivulet::compute_accelerations(sph, kin, p.mass.data(), d1.data(), p1.data(), rows, a1[0].data(), a1[1].data(),
                                   a1[2].data(), n);
    rivulet::compute_accelerations(sph, kin, p.mass.data(), d1.data(), p1.data(), b, a2[0].data(), a2[1].data(),
                                   a2[2].data());
    worst = 0;
    for (int k = 0; k < 3; ++k)
      for (size_t i = 0; i < n; ++i) worst = std::max(worst, rel(a1[k][i], a2[k][i], 1.0f));
    EXPECT_LT(worst, 1e-4f) << "accelerations";
    rivulet::Particles q = p;
    rivulet::CollisionSettings cols;
    const size_t hits_rows = rivulet::collide_particles(cols, p, rows);
    const size_t hits_bins = rivulet::collide_particles(cols, q, b);
    EXPECT_GT(hits_rows, n / 4);
    EXPECT_EQ(hits_bins, hits_rows);
    EXPECT_EQ(q.flags, p.flags);
    worst = 0;
    for (size_t i = 0; i < n; ++i)
      worst = std::max({worst, rel(p.vx[i], q.vx[i], 0.1f), rel(p.vy[i], q.vy[i], 0.1f), rel(p.vz[i], q.vz[i], 0.1f)});
    EXPECT_LT(worst, 1e-5f) << "velocities after the collisions";
  }
}

}  // namespace
