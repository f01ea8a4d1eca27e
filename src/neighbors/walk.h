// Internal: walking NeighborBins in the passes over particle pairs. A group's points
// (up to eight) are the lanes of a vector, and each candidate of the group's ranges
// is read once and tested against all of them. The passes take the candidates two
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

// Whether any lane of a comparison's result (0 or -1 per lane) is set.
inline bool any_lane(Int16 v) {
#if defined(__AVX512F__)
  const __m512i u = reinterpret_cast<__m512i>(v);
  return _mm512_test_epi32_mask(u, u) != 0;
#else
  int32_t a = 0;
  for (uint32_t l = 0; l < 2 * kLanes; ++l) a |= v[l];
  return a != 0;
#endif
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

// A thread's buffer of at least `entries` candidate indices, for a pass that sifts a
// group's candidates before its main sweep.
inline uint32_t* grow_pair_scratch(size_t entries) {
  thread_local std::vector<uint32_t> buffer;
  if (buffer.size() < entries) buffer.resize(entries);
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

// Calls f(j0, j1, std::true_type) for the candidates of group c's ranges two by two,
// in order (a pair may straddle two ranges); an odd count ends with f(j, j,
// std::false_type), whose high half the pass must drop (low_half).
template <typename F>
inline void for_candidate_pairs(const NeighborBins& nb, size_t c, F&& f) {
  const uint32_t* r = nb.range.data() + 2 * NeighborBins::kRanges * c;
  uint32_t held = 0;
  bool holding = false;
  for (int q = 0; q < NeighborBins::kRanges; ++q) {
    uint32_t j = r[2 * q];
    const uint32_t e = r[2 * q + 1];
    if (holding && j < e) {
      f(held, j++, std::true_type{});
      holding = false;
    }
    for (; j + 1 < e; j += 2) f(j, j + 1, std::true_type{});
    if (j < e) {
      held = j;
      holding = true;
    }
  }
  if (holding) f(held, held, std::false_type{});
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
