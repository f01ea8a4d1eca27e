// The pair pass: one terms functor, walked over rows and over bins, sees every pair
// within the cut-off once per point, whichever form the neighbourhood holds.
#include <gtest/gtest.h>

#include <atomic>
#include <random>

#include "physics/pair_pass.h"
#include "rivulet/neighborhood.h"
#include "test_support.h"

using namespace rivulet;

namespace {

// Counts, per point, its partners closer than cut (the point itself excluded).
struct CountTerms {
  using Acc = uint32_t;
  struct Lanes {
    simd::Float16 xi, yi, zi;
    simd::Int16 count;
  };
  static constexpr bool kSift = false;
  const float *x, *y, *z;
  float cut2;
  uint32_t* out;
  Acc row_start(size_t) const { return 0; }
  Acc wide_start(size_t) const { return 0; }
  void add(Acc& a, size_t i, uint32_t j) const {
    const float dx = x[j] - x[i], dy = y[j] - y[i], dz = z[j] - z[i];
    const float r2 = dx * dx + dy * dy + dz * dz;
    a += (r2 < cut2) & (r2 > 0.0f);
  }
  Lanes lanes(uint32_t g, uint32_t n) const {
    return {simd::twice(simd::lanes_of(x, g, n)), simd::twice(simd::lanes_of(y, g, n)),
            simd::twice(simd::lanes_of(z, g, n)), simd::Int16{}};
  }
  template <typename Both>
  void add2(Lanes& l, uint32_t j0, uint32_t j1, Both) const {
    const simd::Float16 dx = simd::pair_of(x, j0, j1) - l.xi, dy = simd::pair_of(y, j0, j1) - l.yi,
                        dz = simd::pair_of(z, j0, j1) - l.zi;
    const simd::Float16 r2 = dx * dx + dy * dy + dz * dz;
    simd::Int16 in = (r2 < cut2) & (r2 > 0.0f);  // the point itself is a candidate: r = 0
    if constexpr (!Both::value) in = simd::low_half(in);
    l.count -= in;
  }
  Acc fold(const Lanes& l, uint32_t lane) const { return static_cast<Acc>(simd::folded(l.count, lane)); }
  void row_finish(size_t i, Acc a) const { out[i] = a; }
  void finish(size_t i, Acc a) const { out[i] = a; }
};

}  // namespace

TEST(PairPass, RowsAndBinsGiveEveryPointItsPartners) {
  // A jittered block with some points that share a spot (r = 0 pairs count as none).
  std::mt19937 g(5);
  std::uniform_real_distribution<float> u(0, 12);
  const size_t n = 3000;
  std::vector<float> x(n), y(n), z(n), skin(n, 0.05f);
  for (size_t k = 0; k < n; ++k) x[k] = u(g), y[k] = u(g), z[k] = 0.25f * u(g);
  for (size_t k = 0; k < n; k += 50) skin[k] = 0.6f;  // wide points: rows of their own, partners of the groups
  x[1] = x[0], y[1] = y[0], z[1] = z[0];
  const float h = 1.0f;
  // Brute force: the oracle.
  std::vector<uint32_t> want(n, 0);
  for (size_t i = 0; i < n; ++i)
    for (size_t j = 0; j < n; ++j) {
      const float dx = x[j] - x[i], dy = y[j] - y[i], dz = z[j] - z[i];
      want[i] += (j != i) & (dx * dx + dy * dy + dz * dz < h * h) & (dx * dx + dy * dy + dz * dz > 0.0f);
    }
  // Bins need the points in bin order.
  NeighborScratch s;
  const float cap = 0.05f;  // the skin cap: the wider points lie after the others, with rows
  const std::vector<uint32_t> perm = bin_order({x.data(), y.data(), z.data(), n}, h, skin.data(), cap, s);
  std::vector<float> bx(n), by(n), bz(n), bs(n);
  std::vector<uint32_t> bwant(n);
  for (size_t k = 0; k < n; ++k) bx[k] = x[perm[k]], by[k] = y[perm[k]], bz[k] = z[perm[k]], bs[k] = skin[perm[k]];
  for (size_t k = 0; k < n; ++k) bwant[k] = want[perm[k]];
  for (int threads : {1, 2}) {
    test::ThreadScope scope(threads);
    PassScratch scratch;
    Neighborhood rows;
    build_neighbors(NeighborMethod::brute, {x.data(), y.data(), z.data(), n}, h, rows.use_rows(), s, skin.data());
    std::vector<uint32_t> got(n, 7);
    detail::pair_pass(rows, scratch, CountTerms{x.data(), y.data(), z.data(), h * h, got.data()});
    EXPECT_EQ(got, want) << "rows, " << threads << " threads";
    Neighborhood bins;
    ASSERT_TRUE(build_bins({bx.data(), by.data(), bz.data(), n}, h, bs.data(), cap, bins.use_bins(), s));
    ASSERT_EQ(bins.form(), Neighborhood::Form::bins);
    ASSERT_LT(bins.bins().binned, n);  // some points are wide
    std::vector<uint32_t> bgot(n, 7);
    detail::pair_pass(bins, scratch, CountTerms{bx.data(), by.data(), bz.data(), h * h, bgot.data()});
    EXPECT_EQ(bgot, bwant) << "bins, " << threads << " threads";
  }
}
