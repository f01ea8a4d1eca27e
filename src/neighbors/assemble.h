// Internal: assembling a NeighborList from rows produced in any visit order, in
// parallel, identically for every thread count. Shared by the search methods.
#pragma once

#include <omp.h>

#include <algorithm>
#include <type_traits>
#include <vector>

#include "rivulet/neighbors.h"

namespace rivulet::detail {

// Resizes v to n, growing its capacity by an eighth over n when it must grow, not by
// the doubling of std::vector: the neighbour arrays are most of the memory, and their
// size changes little between builds.
template <typename V>
inline void grow_to(V& v, size_t n) {
  if (n > v.capacity()) v.reserve(n + n / 8);
  v.resize(n);
}

// Assembles a NeighborList from rows produced in "visit order": visit position k
// belongs to particle order[k]. emit(k, row, first) appends the neighbours of that
// particle; first is true at the start of each block of visit positions. With a
// BlockState, emit(k, row, first, state) also gets a BlockState made afresh for each
// block: a cache of what the block's consecutive rows share, local to the block.
// The visit positions are cut into many more blocks than threads, taken by the
// threads as they come free (rows differ a lot in cost between a dense lake and
// a thin stream). Each block appends its rows to its own part of the list, where
// they stay: no second copy. A block holds the same visit positions whichever thread
// takes it, so its part keeps about the same size from one build to the next and
// seldom has to grow (a part per thread grew, and was copied, whenever the
// scheduling gave its thread more rows than the build before). A row depends only on
// its particle, so every row is identical for any blocking and any thread count.
// A block state of nothing: the callbacks of assemble() and pair_blocks() without one.
struct NoBlockState {};
template <typename BlockState = NoBlockState, typename Emit>
void assemble(size_t n, const std::vector<uint32_t>& order, NeighborList& out, Emit emit) {
  const int threads = omp_get_max_threads();
  const size_t blocks = threads == 1 ? 1 : std::clamp<size_t>(n / 256, 1, 16 * static_cast<size_t>(threads));
  std::vector<size_t> block(blocks + 1);
  for (size_t b = 0; b <= blocks; ++b) block[b] = n * b / blocks;
  out.parts.resize(blocks);
  out.offset.resize(n);
  out.count.resize(n);
  out.part.resize(n);
#pragma omp parallel for num_threads(threads) schedule(dynamic, 1)
  for (size_t b = 0; b < blocks; ++b) {
    // The block's part is moved to the thread's stack while it grows: the parts lie
    // side by side, and a part's size, written at every append, would share a cache
    // line with the parts other threads are filling.
    NeighborRow rows = std::move(out.parts[b]);
    rows.clear();
    [[maybe_unused]] BlockState state{};
    for (size_t k = block[b]; k < block[b + 1]; ++k) {
      const size_t before = rows.size();
      if constexpr (std::is_same_v<BlockState, NoBlockState>) emit(k, rows, k == block[b]);
      else emit(k, rows, k == block[b], state);
      const uint32_t i = order[k];
      out.offset[i] = static_cast<uint32_t>(before);
      out.count[i] = static_cast<uint32_t>(rows.size() - before);
      out.part[i] = static_cast<uint16_t>(b);
    }
    out.parts[b] = std::move(rows);
  }
}

/// Appends to `row` the particles of the candidate ranges [lo[r], hi[r]) (positions
/// in the sorted copies sx, sy, sz with skins se) closer to visit position k than
/// radius + se[k] + se[m], skipping k itself and candidates whose skin exceeds `ecap`;
/// each is written as its particle index order[m]. Candidates are written
/// unconditionally and kept by advancing the write position: no unpredictable branch
/// per candidate. The cut-off sums the skins first, so it is symmetric in (k, m).
inline void append_within(NeighborRow& row, size_t k, const uint32_t* lo, const uint32_t* hi, int ranges,
                          const float* sx, const float* sy, const float* sz, const float* se,
                          const uint32_t* order, float radius, float ecap) {
  size_t candidates = 0;
  for (int r = 0; r < ranges; ++r) candidates += hi[r] - lo[r];
  const size_t at = row.size();
  grow_to(row, at + candidates);
  uint32_t* dst = row.data() + at;
  size_t kept = 0;
  const float px = sx[k], py = sy[k], pz = sz[k], pe = se[k];
  for (int r = 0; r < ranges; ++r)
    for (uint32_t m = lo[r]; m < hi[r]; ++m) {
      const float dx = sx[m] - px, dy = sy[m] - py, dz = sz[m] - pz;
      const float c = radius + (pe + se[m]);
      dst[kept] = order[m];
      kept += static_cast<size_t>((dx * dx + dy * dy + dz * dz < c * c) & (m != k) & (se[m] <= ecap));
    }
  row.resize(at + kept);
}

}  // namespace rivulet::detail
