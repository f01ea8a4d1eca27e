// Internal (study): both octrees' forward query, which finds each pair of points once
// (find_pairs(), rivulet/neighbor_study.h): the pairs of a point with the points after
// it in the order (x, index).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "neighbors/octree.h"
#include "neighbors/pairs.h"
#include "rivulet/neighbor_study.h"
#include "rivulet/neighbors.h"

namespace rivulet::detail {

// Writes to to[kept, ...) the pairs of point i (at p) with the points j of a leaf that
// are closer than `cut` and come after i in the order (x, index), as (min, max), and
// returns the new count; to has room for items.size() more. Over every i, that finds
// each pair once. Written and kept without a branch, as append_leaf.
inline size_t append_forward(const PointsView& pts, const std::vector<uint32_t>& items, uint32_t i, const float p[3],
                             float cut, PointPair* to, size_t kept) {
  const float c2 = cut * cut;
  for (const uint32_t j : items) {
    const float xj = pts.x[j];
    const float dx = xj - p[0], dy = pts.y[j] - p[1], dz = pts.z[j] - p[2];
    const bool after = (xj > p[0]) | ((xj == p[0]) & (j > i));
    to[kept] = {std::min(i, j), std::max(i, j)};
    kept += static_cast<size_t>((dx * dx + dy * dy + dz * dz < c2) & after);
  }
  return kept;
}

// The leaf column of p along x: no point after it in (x, index) order lies below it.
// (The expression of leaf_cell(), so that both round alike.)
inline int64_t forward_start(const float p[3], const double o[3], float leaf) {
  return static_cast<int64_t>(std::floor((double(p[0]) - o[0]) / leaf));
}

// Both octrees' forward query of point i: the half of its box from its leaf column on,
// through descend(qa, qb, visit) of the tree with corner o, leaf edge `leaf` and
// `cells` leaves per axis. Returns the new count of pairs in `to`.
template <typename Descend>
size_t forward_query(const PointsView& pts, uint32_t i, float cut, const double o[3], float leaf, uint32_t cells,
                     Descend descend, std::vector<PointPair>& to, size_t kept) {
  const float reach = cut * 1.0001f + 1e-6f;  // the box only prunes; pairs are tested exactly
  const float p[3] = {pts.x[i], pts.y[i], pts.z[i]};
  int64_t qa[3], qb[3];
  query_cells(p, reach, o, leaf, cells, qa, qb);
  qa[0] = std::max(qa[0], forward_start(p, o, leaf));
  descend(qa, qb, [&](const std::vector<uint32_t>& items) {
    detail::room_for(to, kept, items.size());
    kept = append_forward(pts, items, i, p, cut, to.data(), kept);
  });
  return kept;
}

}  // namespace rivulet::detail
