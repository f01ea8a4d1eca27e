// Internal: what the neighbour searches keep between builds, behind the public
// NeighborScratch handle (rivulet/neighbors.h), and the sorted copies of the points
// that the sorted searches gather into it. The searches take it by
// detail::SearchScratch&; the public entry points unwrap the handle with get().
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include "neighbors/octree.h"
#include "rivulet/neighbors.h"

namespace rivulet::detail {

/// Scratch reused between builds (no allocation after warm-up).
struct SearchScratch {
  std::vector<uint64_t> keys, keys_tmp;
  std::vector<uint32_t> order, order_tmp;
  std::vector<float> sx, sy, sz, se;
  /// The last sort found the points in order already (as the step leaves them for the
  /// sorted search): the sorted copies are then the points themselves and sx, sy, sz
  /// stay empty (se holds zeros when there is no extra).
  bool in_order = false;
  std::vector<uint64_t> cell_key;
  std::vector<uint32_t> cell_start;
  std::vector<uint32_t> counts;
  std::vector<uint32_t> wide;                        ///< visit positions searched wide
  std::vector<std::vector<uint32_t>> wide_rows;      ///< their rows
  std::vector<std::pair<uint32_t, uint32_t>> wide_pairs;  ///< (narrow visit position, wide index)
  Octree octree;                                     ///< kept between builds and updated
  std::vector<uint64_t> hash_key;                    ///< hashgrid: open-addressing table keys
  std::vector<uint32_t> hash_cell;                   ///< hashgrid: the cell each slot holds
  std::vector<std::vector<std::pair<uint32_t, uint32_t>>> staggered_blocks;  ///< staggered: each block's pairs
  std::vector<size_t> staggered_start;               ///< staggered: where each block's pairs go
  std::vector<uint64_t> staggered_keys[3];           ///< staggered: each list's sorted keys
  std::vector<uint32_t> staggered_order[3];          ///< staggered: each list's order
  std::vector<uint64_t> staggered_keys_tmp[3];       ///< staggered: each list's radix buffers
  std::vector<uint32_t> staggered_order_tmp[3];
  std::vector<std::pair<uint64_t, uint32_t>> staggered_moved[3];  ///< staggered: points whose key changed
  /// staggered: the points a block of a left scan reads, in the list's order.
  struct ScanBuffers {
    std::vector<float> x, y, z, e;
    std::vector<uint64_t> k0, k1;  ///< keys in lists 0 and 1
  };
  std::vector<ScanBuffers> staggered_scan;            ///< staggered: one per thread
};

// The points in sorted order as a search reads them: coordinates and extra.
struct SortedPoints {
  const float *x, *y, *z, *e;
};

// After a sort of the points by cell key (s.keys ascending, s.order the permutation):
// copies the coordinates and the per-point extra (0 without one) into sorted order,
// unless the points were in order already (s.in_order: the searches read the points
// themselves, and an absent extra as zeros in se), and lists the occupied cells, each
// key once with the sorted index where its points start (cell_start ends with n).
// Returns where the sorted points are.
inline SortedPoints gather_sorted_cells(const PointsView& pts, const float* extra, SearchScratch& s) {
  const size_t n = pts.n;
  if (s.in_order) {
    if (!extra) s.se.assign(n, 0.0f);
  } else {
    s.sx.resize(n);
    s.sy.resize(n);
    s.sz.resize(n);
    s.se.resize(n);
#pragma omp parallel for schedule(static)
    for (size_t k = 0; k < n; ++k) {
      s.sx[k] = pts.x[s.order[k]];
      s.sy[k] = pts.y[s.order[k]];
      s.sz[k] = pts.z[s.order[k]];
      s.se[k] = extra ? extra[s.order[k]] : 0.0f;
    }
  }
  s.cell_key.clear();
  s.cell_start.clear();
  for (size_t k = 0; k < n; ++k)
    if (k == 0 || s.keys[k] != s.keys[k - 1]) {
      s.cell_key.push_back(s.keys[k]);
      s.cell_start.push_back(static_cast<uint32_t>(k));
    }
  s.cell_start.push_back(static_cast<uint32_t>(n));
  if (s.in_order) return {pts.x, pts.y, pts.z, extra ? extra : s.se.data()};
  return {s.sx.data(), s.sy.data(), s.sz.data(), s.se.data()};
}

}  // namespace rivulet::detail
