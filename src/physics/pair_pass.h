// Internal: the pair pass, the one loop every pass over particle pairs is written
// with (the SPH density and forces, the particle collisions, a solver's passes). A
// pass is a terms functor (the maths of one pair, and how a point's sums start and
// end); pair_pass() walks the Neighborhood in whichever form it holds:
//
// - rows: point by point, over its row (the point itself is not listed);
// - bins: a group's points (up to eight) are the lanes of a vector, and each kept
//   candidate of the group's ranges (marked by the bins, or sifted by the pass) is
//   read once and tested against all of them. Candidates are taken two at a time, in
//   a vector of sixteen lanes: lanes [0, 8) hold the group's points against the first
//   candidate, lanes [8, 16) the same points against the second, so that one AVX-512
//   instruction does the work of two (the square roots and divisions, which bound
//   the passes, run at the same rate per instruction at either width). A point's sum
//   is its low lane's sum (the first, third, ... candidate) plus its high lane's (the
//   second, fourth, ...), each in the order of the candidates: it depends on the
//   candidates alone, not on the lane, the thread or the thread count. The point
//   itself is among its candidates. Wide points (a skin above the bins' cap) keep
//   rows, without themselves, and their partners are added to the groups' points
//   one by one.
//
// The terms functor T provides:
//   Acc                                   a point's sums (scalar)
//   Lanes                                 a group's points and sums in vector lanes
//   static constexpr bool kSift           sift the candidates in the pass (sift())
//                                         instead of taking the bins' marks
//   Acc row_start(i), wide_start(i)       a point's sums before its row (rows / wide)
//   void add(Acc&, i, j)                  the terms of pair (i, j), scalar
//   Lanes lanes(g, count)                 a group's points [g, g + count)
//   void add2(Lanes&, j0, j1, both)       the terms of candidates j0 and j1 on every
//                                         lane (both false: j1 == j0, the last of an
//                                         odd count, whose high half must be dropped)
//   uint32_t sift(const Lanes&, j, valid) with kSift: bit k where candidate j + k
//                                         (k < min(valid, 16)) may add a term
//   Acc fold(const Lanes&, l)             lane l's sums
//   void row_finish(i, const Acc&)        stores point i's result (rows)
//   void finish(i, const Acc&)            stores point i's result (bins, grouped or wide)
#pragma once

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <type_traits>
#include <vector>

#include "core/simd.h"
#include "neighbors/sift.h"
#include "rivulet/core.h"
#include "rivulet/neighborhood.h"

namespace rivulet::detail {

using simd::Float16;
using simd::Int16;
using simd::kLanes;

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

// Calls f(j0, j1, std::true_type) for the candidates of group c that near(j, valid)
// marks (bit k for candidate j + k, k < min(valid, 16)), two by two in order; an odd
// count ends with f(j, j, std::false_type), whose high half the pass must drop
// (low_half). kept is the calling thread's buffer.
template <typename Near, typename F>
inline void for_sifted_pairs(const NeighborBins& nb, size_t c, std::vector<uint32_t>& kept, Near&& near, F&& f) {
  const uint32_t* r = nb.range.data() + 2 * NeighborBins::kRanges * c;
  size_t candidates = 0;
  for (int q = 0; q < NeighborBins::kRanges; ++q) candidates += r[2 * q + 1] - r[2 * q];
  if (kept.size() < candidates + 16) kept.resize(candidates + 16);
  uint32_t* k = kept.data();
  size_t count = 0;
  for (int q = 0; q < NeighborBins::kRanges; ++q)
    for (uint32_t j = r[2 * q], e = r[2 * q + 1]; j < e; j += 16) count = simd::compress_indices(k, count, j, near(j, e - j));
  size_t q = 0;
  for (; q + 1 < count; q += 2) f(k[q], k[q + 1], std::true_type{});
  if (q < count) f(k[q], k[q], std::false_type{});
}

// Like for_sifted_pairs, over the entries of group c's ranges that the bins mark as
// candidates (NeighborBins::near, one mask per sixteen entries, in the same order).
template <typename F>
inline void for_near_pairs(const NeighborBins& nb, size_t c, std::vector<uint32_t>& kept, F&& f) {
  const uint16_t* m = nb.near.data() + nb.near_start[c];
  for_sifted_pairs(nb, c, kept, [&m](uint32_t, uint32_t) -> uint32_t { return *m++; }, f);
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

// The pass of terms t over every point of the neighbourhood (see the top of this
// file). Each point's result is written by one call, on the thread that the
// per-particle loops' static schedule gives it.
template <typename T>
void pair_pass(const Neighborhood& hood, PassScratch& scratch, const T& t) {
  using Acc = typename T::Acc;
  if (hood.form() == Neighborhood::Form::rows) {
    const NeighborList& nl = hood.rows();
    const size_t n = nl.rows();
#pragma omp parallel for schedule(static, loop_chunk(n))
    for (size_t i = 0; i < n; ++i) {
      Acc a = t.row_start(i);
      for (const uint32_t *e = nl.begin(i), *stop = nl.end(i); e != stop; ++e) t.add(a, i, *e);
      t.row_finish(i, a);
    }
    return;
  }
  if (hood.form() != Neighborhood::Form::bins) return;
  const NeighborBins& nb = hood.bins();
  const size_t threads = static_cast<size_t>(omp_get_max_threads());
  if (scratch.kept.size() < threads) scratch.kept.resize(threads);
  walk_bins(
      nb,
      [&](size_t c, uint32_t g, uint32_t count) {
        std::vector<uint32_t>& kept = scratch.kept[static_cast<size_t>(omp_get_thread_num())];
        typename T::Lanes lanes = t.lanes(g, count);
        auto add2 = [&](uint32_t j0, uint32_t j1, auto both) { t.add2(lanes, j0, j1, both); };
        if constexpr (T::kSift)
          for_sifted_pairs(nb, c, kept, [&](uint32_t j, uint32_t valid) { return t.sift(lanes, j, valid); }, add2);
        else
          for_near_pairs(nb, c, kept, add2);
        Acc a[kLanes];
        for (uint32_t l = 0; l < kLanes; ++l) a[l] = t.fold(lanes, l);
        for_partners(nb, c, g, count, [&](uint32_t l, uint32_t j) { t.add(a[l], g + l, j); });
        for (uint32_t l = 0; l < count; ++l) t.finish(g + l, a[l]);
      },
      [&](size_t i, const uint32_t* row, const uint32_t* stop) {
        Acc a = t.wide_start(i);
        for (; row != stop; ++row) t.add(a, i, *row);
        t.finish(i, a);
      });
}

}  // namespace rivulet::detail
