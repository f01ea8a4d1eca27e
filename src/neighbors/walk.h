// Internal: walking NeighborBins in the passes over particle pairs. A group's points
// (up to eight) are the lanes of a vector, and each candidate of the group's ranges
// is read once and tested against all of them. Every lane adds its terms in the
// order of the candidates, so a point's sum does not depend on its lane or the
// thread count.
#pragma once

#if defined(__AVX__)
#include <immintrin.h>
#endif

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "rivulet/core.h"
#include "rivulet/neighbors.h"

namespace rivulet::detail {

using Float8 = float __attribute__((vector_size(32)));
using Int8 = int32_t __attribute__((vector_size(32)));
constexpr uint32_t kLanes = 8;

inline Float8 splat(float v) { return Float8{v, v, v, v, v, v, v, v}; }

// a[g + l] for the lanes l < count; the lanes past count repeat the last point (they
// are computed and dropped).
inline Float8 lanes_of(const float* a, uint32_t g, uint32_t count) {
  Float8 v;
  for (uint32_t l = 0; l < kLanes; ++l) v[l] = a[g + std::min(l, count - 1)];
  return v;
}

inline Float8 sqrt8(Float8 v) {
#if defined(__AVX__)
  return reinterpret_cast<Float8>(_mm256_sqrt_ps(reinterpret_cast<__m256>(v)));
#else
  for (uint32_t l = 0; l < kLanes; ++l) v[l] = std::sqrt(v[l]);
  return v;
#endif
}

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

// Calls f(j) for every candidate j of group c's ranges, in order.
template <typename F>
inline void for_candidates(const NeighborBins& nb, size_t c, F&& f) {
  const uint32_t* r = nb.range.data() + 2 * NeighborBins::kRanges * c;
  for (int q = 0; q < NeighborBins::kRanges; ++q)
    for (uint32_t j = r[2 * q], e = r[2 * q + 1]; j < e; ++j) f(j);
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
