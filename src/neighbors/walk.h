// Internal: walking NeighborBins in the passes over particle pairs. A group's points
// (up to eight) are the lanes of a vector, and each kept candidate of the group's
// ranges (marked by the bins, or sifted by the pass) is read once and tested against
// all of them. The passes take the candidates two
// at a time, in a vector of sixteen lanes: lanes [0, 8) hold the group's points
// against the first candidate, lanes [8, 16) the same points against the second, so
// that one AVX-512 instruction does the work of two (the square roots and
// divisions, which bound the passes, run at the same rate per instruction at either
// width on this hardware). A point's sum is its low lane's sum (the first, third,
// ... candidate) plus its high lane's (the second, fourth, ...), each in the order
// of the candidates: it depends on the candidates alone, not on the lane, the
// thread or the thread count.
#pragma once

#if defined(__AVX__)
#include <immintrin.h>
#endif

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <type_traits>
#include <vector>

#include "rivulet/core.h"
#include "rivulet/neighbors.h"

namespace rivulet::detail {

using Float8 = float __attribute__((vector_size(32)));
constexpr uint32_t kLanes = 8;

// a[g + l] for the lanes l < count; the lanes past count repeat the last point (they
// are computed and dropped).
inline Float8 lanes_of(const float* a, uint32_t g, uint32_t count) {
#if defined(__AVX512F__) && defined(__AVX512VL__)
  // One masked load of the points and one broadcast of the last into the lanes past
  // count (a group holds 1 to 8 points).
  const __mmask8 in = static_cast<__mmask8>((1u << count) - 1u);
  const __m256 v = _mm256_maskz_loadu_ps(in, a + g);
  return reinterpret_cast<Float8>(_mm256_mask_broadcastss_ps(v, static_cast<__mmask8>(~in), _mm_load_ss(a + g + count - 1)));
#else
  Float8 v;
  for (uint32_t l = 0; l < kLanes; ++l) v[l] = a[g + std::min(l, count - 1)];
  return v;
#endif
}

// Sixteen lanes: a group's eight points twice, against two candidates.
using Float16 = float __attribute__((vector_size(64)));
using Int16 = int32_t __attribute__((vector_size(64)));

// The group's lanes in both halves.
inline Float16 twice(Float8 v) { return __builtin_shufflevector(v, v, 0, 1, 2, 3, 4, 5, 6, 7, 0, 1, 2, 3, 4, 5, 6, 7); }

// a[j0] in the low half, a[j1] in the high half.
inline Float16 pair_of(const float* a, uint32_t j0, uint32_t j1) {
#if defined(__AVX512F__)
  return reinterpret_cast<Float16>(_mm512_mask_broadcastss_ps(_mm512_set1_ps(a[j0]), 0xFF00, _mm_load_ss(a + j1)));
#else
  const float u = a[j0], w = a[j1];
  return Float16{u, u, u, u, u, u, u, u, w, w, w, w, w, w, w, w};
#endif
}

inline Float16 sqrt16(Float16 v) {
#if defined(__AVX512F__)
  // (The masked form: GCC 12 warns on the unmasked one's undefined source.)
  return reinterpret_cast<Float16>(_mm512_maskz_sqrt_ps(0xFFFF, reinterpret_cast<__m512>(v)));
#else
  for (uint32_t l = 0; l < 2 * kLanes; ++l) v[l] = std::sqrt(v[l]);
  return v;
#endif
}

// The high half set to zero (the last candidate of an odd count has no partner).
template <typename V>
inline V low_half(V v) {
  V z{};
  return __builtin_shufflevector(v, z, 0, 1, 2, 3, 4, 5, 6, 7, 16, 17, 18, 19, 20, 21, 22, 23);
}

// Lane l's low and high sums, added: a point's total.
inline float folded(Float16 v, uint32_t l) { return v[l] + v[l + kLanes]; }
inline int32_t folded(Int16 v, uint32_t l) { return v[l] + v[l + kLanes]; }

// Scratch of the passes over pairs (the SPH forces' per-particle factors, the
// particle collisions' impulses): at least `floats` floats in one buffer for all of
// them, since they run one after the other, each called outside parallel regions.
inline float* pass_scratch(size_t floats) {
  thread_local std::vector<float> buffer;
  if (buffer.size() < floats) buffer.resize(floats);
  return buffer.data();
}

// Calls group(c, g, count) for every group c of `count` points [g, g + count), and
// wide(k, row, row_end) for every wide point k with its row. Each call writes only
// its own points. A group is taken by the thread that the per-particle loops'
// static schedule (loop_chunk) gives its first point, so that the points' data
// stays in one core's cache from pass to pass.
template <typename Group, typename Wide>
void walk_bins(const NeighborBins& nb, Group&& group, Wide&& wide) {
  static_assert(NeighborBins::kGroup == kLanes);
  const size_t groups = nb.groups();
  const uint32_t* start = nb.start.data();
  const size_t chunk = static_cast<size_t>(loop_chunk(nb.n));
#pragma omp parallel
  {
    const size_t threads = static_cast<size_t>(omp_get_num_threads());
    for (size_t q = static_cast<size_t>(omp_get_thread_num()); q * chunk < nb.binned; q += threads) {
      const uint32_t* g0 = std::lower_bound(start, start + groups, static_cast<uint32_t>(q * chunk));
      const uint32_t* g1 = std::lower_bound(g0, start + groups, static_cast<uint32_t>(std::min(nb.binned, (q + 1) * chunk)));
      for (size_t c = static_cast<size_t>(g0 - start); c < static_cast<size_t>(g1 - start); ++c)
        group(c, start[c], start[c + 1] - start[c]);
    }
#pragma omp for schedule(dynamic, 4)
    for (size_t k = nb.binned; k < nb.n; ++k) {
      const size_t w = k - nb.binned;
      const uint32_t* row = nb.wide_rows.data();
      wide(k, row + nb.wide_start[w], row + nb.wide_start[w + 1]);
    }
  }
}

// Sifting a group's candidates. A pass whose terms vanish beyond some distance (the
// SPH forces beyond h, the collisions beyond r_i + r_j) takes only the candidates
// that are near at least one of the group's points, found sixteen candidates at a
// time against one point at a time (at the bins' build for the SPH passes, in the
// pass for the collisions), and does its full work on pairs of the kept ones only.
// A candidate dropped adds exactly zero, so a point's sum is that of the same terms
// in the same candidates' order, paired differently; it still depends on the
// candidates alone, not on the thread or the thread count. The sift reaches a
// relative kSiftReachMargin further than the terms (about 1e-5 of the squared
// distance), so that rounding in a different order of operations never drops a term.
constexpr float kSiftReachMargin = 1.0f + 5e-6f;

// A group's points as eight lanes for the sifts, the lanes past its count repeating
// the last point (they find what it finds), r scaled by kSiftReachMargin (zero
// without radii).
struct SiftLanes {
  float x[kLanes], y[kLanes], z[kLanes], r[kLanes];
  SiftLanes(const float* px, const float* py, const float* pz, const float* pr, uint32_t g, uint32_t count) {
    for (uint32_t l = 0; l < kLanes; ++l) {
      const uint32_t i = g + std::min(l, count - 1);
      x[l] = px[i];
      y[l] = py[i];
      z[l] = pz[i];
      r[l] = pr ? pr[i] * kSiftReachMargin : 0.0f;
    }
  }
};

// Bit k set where candidate j + k (k < valid) is closer to one of the group's points
// l than base + r_l + r_j (and kSiftReachMargin): with base 0 and the radii, where
// they overlap; with the cut-off and the skins, where the pair is a candidate. Without
// r (nullptr, and lanes made without it) the reach is base alone.
inline uint32_t within_reach(const SiftLanes& gl, const float* x, const float* y, const float* z, const float* r,
                             float base, uint32_t j, uint32_t valid) {
#if defined(__AVX512F__)
  const __mmask16 in = valid >= 16 ? __mmask16(0xFFFF) : __mmask16((1u << valid) - 1u);
  const __m512 cx = _mm512_maskz_loadu_ps(in, x + j), cy = _mm512_maskz_loadu_ps(in, y + j),
               cz = _mm512_maskz_loadu_ps(in, z + j);
  // The margin scales both parts of the reach by its square root (rounded up).
  const __m512 rj = r ? _mm512_maskz_loadu_ps(in, r + j) : _mm512_setzero_ps();
  const __m512 cr = _mm512_mul_ps(_mm512_add_ps(rj, _mm512_set1_ps(base)), _mm512_set1_ps(kSiftReachMargin));
  __mmask16 near = 0;
  for (uint32_t l = 0; l < kLanes; ++l) {
    const __m512 dx = _mm512_sub_ps(cx, _mm512_set1_ps(gl.x[l])), dy = _mm512_sub_ps(cy, _mm512_set1_ps(gl.y[l])),
                 dz = _mm512_sub_ps(cz, _mm512_set1_ps(gl.z[l]));
    const __m512 rr = _mm512_add_ps(cr, _mm512_set1_ps(gl.r[l]));
    const __m512 d2 = _mm512_fmadd_ps(dz, dz, _mm512_fmadd_ps(dy, dy, _mm512_mul_ps(dx, dx)));
    near = _kor_mask16(near, _mm512_cmp_ps_mask(d2, _mm512_mul_ps(rr, rr), _CMP_LT_OQ));
  }
  return near & in;
#else
  uint32_t near = 0;
  for (uint32_t k = 0; k < std::min<uint32_t>(valid, 16); ++k)
    for (uint32_t l = 0; l < kLanes; ++l) {
      const float dx = x[j + k] - gl.x[l], dy = y[j + k] - gl.y[l], dz = z[j + k] - gl.z[l];
      const float rr = ((r ? r[j + k] : 0.0f) + base) * kSiftReachMargin + gl.r[l];
      if (dx * dx + dy * dy + dz * dz < rr * rr) near |= 1u << k;
    }
  return near;
#endif
}

// Appends to kept the indices j + k of the bits k set in mask, in order; writes up
// to 16 entries past the end. Returns the new count.
inline size_t append_marked(uint32_t* kept, size_t at, uint32_t j, uint32_t mask) {
#if defined(__AVX512F__)
  const __m512i idx = _mm512_add_epi32(_mm512_set1_epi32(static_cast<int>(j)),
                                       _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15));
  _mm512_storeu_si512(kept + at, _mm512_maskz_compress_epi32(static_cast<__mmask16>(mask), idx));
  return at + static_cast<size_t>(__builtin_popcount(mask));
#else
  for (uint32_t k = 0; k < 16; ++k)
    if (mask & (1u << k)) kept[at++] = j + k;
  return at;
#endif
}

// A thread's buffer of at least `entries` candidate indices.
inline uint32_t* sift_scratch(size_t entries) {
  thread_local std::vector<uint32_t> buffer;
  if (buffer.size() < entries) buffer.resize(entries);
  return buffer.data();
}

// Calls f(j0, j1, std::true_type) for the candidates of group c that near(j, valid)
// marks (bit k for candidate j + k, k < min(valid, 16)), two by two in order; an odd
// count ends with f(j, j, std::false_type), whose high half the pass must drop
// (low_half).
template <typename Near, typename F>
inline void for_sifted_pairs(const NeighborBins& nb, size_t c, Near&& near, F&& f) {
  const uint32_t* r = nb.range.data() + 2 * NeighborBins::kRanges * c;
  size_t candidates = 0;
  for (int q = 0; q < NeighborBins::kRanges; ++q) candidates += r[2 * q + 1] - r[2 * q];
  uint32_t* kept = sift_scratch(candidates + 16);
  size_t count = 0;
  for (int q = 0; q < NeighborBins::kRanges; ++q)
    for (uint32_t j = r[2 * q], e = r[2 * q + 1]; j < e; j += 16) count = append_marked(kept, count, j, near(j, e - j));
  size_t q = 0;
  for (; q + 1 < count; q += 2) f(kept[q], kept[q + 1], std::true_type{});
  if (q < count) f(kept[q], kept[q], std::false_type{});
}

// Like for_sifted_pairs, over the entries of group c's ranges that the bins mark as
// candidates (NeighborBins::near, one mask per sixteen entries, in the same order).
template <typename F>
inline void for_near_pairs(const NeighborBins& nb, size_t c, F&& f) {
  const uint16_t* m = nb.near.data() + nb.near_start[c];
  for_sifted_pairs(nb, c, [&m](uint32_t, uint32_t) -> uint32_t { return *m++; }, f);
}

// Calls f(lane, j) for every wide partner j of the points [g, g + count) of group c,
// by point, then by partner.
template <typename F>
inline void for_partners(const NeighborBins& nb, size_t c, uint32_t g, uint32_t count, F&& f) {
  for (uint32_t a = nb.partner_start[c]; a < nb.partner_start[c + 1]; ++a) {
    const auto [i, j] = nb.partners[a];
    if (i >= g && i < g + count) f(i - g, j);
  }
}

}  // namespace rivulet::detail
