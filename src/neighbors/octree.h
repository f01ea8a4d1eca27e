// Internal: the octree of Vemuri et al. (1998), the reference structure of the paper's
// Figure 3 and NeighborMethod::octree, and the helpers it shares with the paper's full
// octree (FullOctree, rivulet/neighbor_study.h).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <utility>
#include <vector>

#include "neighbors/assemble.h"
#include "rivulet/neighbors.h"

namespace rivulet {

struct PairList;  // rivulet/neighbor_study.h

namespace detail {

inline uint64_t pack_cell(const uint32_t c[3]) {
  return uint64_t(c[0]) | (uint64_t(c[1]) << 21) | (uint64_t(c[2]) << 42);
}
inline void unpack_cell(uint64_t key, int64_t c[3]) {
  const uint64_t mask = (uint64_t{1} << 21) - 1;
  c[0] = int64_t(key & mask);
  c[1] = int64_t((key >> 21) & mask);
  c[2] = int64_t(key >> 42);
}

// The lowest corner of the finite points' bounding box, and its longest side (zeros
// without finite points). Both octrees' root cubes are built on it.
struct Bounds {
  double lo[3] = {0, 0, 0};
  double side = 0;
};
inline Bounds finite_bounds(const PointsView& pts) {
  Bounds b;
  double hi[3] = {0, 0, 0};
  bool any = false;
  for (size_t i = 0; i < pts.n; ++i) {
    const double v[3] = {pts.x[i], pts.y[i], pts.z[i]};
    if (!(std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]))) continue;
    for (int a = 0; a < 3; ++a) {
      b.lo[a] = any ? std::min(b.lo[a], v[a]) : v[a];
      hi[a] = any ? std::max(hi[a], v[a]) : v[a];
    }
    any = true;
  }
  b.side = std::max({hi[0] - b.lo[0], hi[1] - b.lo[1], hi[2] - b.lo[2]});
  return b;
}

// Point i's leaf cell in a cube from corner o with leaves of edge `leaf`, `cells` per
// axis. False outside the cube, or for a NaN coordinate.
inline bool leaf_cell(const PointsView& pts, size_t i, const double o[3], float leaf, uint32_t cells,
                      uint32_t c[3]) {
  const double v[3] = {(pts.x[i] - o[0]) / leaf, (pts.y[i] - o[1]) / leaf, (pts.z[i] - o[2]) / leaf};
  for (int a = 0; a < 3; ++a) {
    const double f = std::floor(v[a]);
    if (!(f >= 0.0 && f < double(cells))) return false;
    c[a] = static_cast<uint32_t>(f);
  }
  return true;
}

// The leaf cells [qa, qb] that the box of half-edge `reach` about p meets, clamped to
// the cube.
inline void query_cells(const float p[3], float reach, const double o[3], float leaf, uint32_t cells, int64_t qa[3],
                        int64_t qb[3]) {
  for (int a = 0; a < 3; ++a) {
    qa[a] = std::max<int64_t>(0, static_cast<int64_t>(std::floor((p[a] - reach - o[a]) / leaf)));
    qb[a] = std::min<int64_t>(int64_t(cells) - 1, static_cast<int64_t>(std::floor((p[a] + reach - o[a]) / leaf)));
  }
}

// Appends to `row` the points j != i of a leaf closer to p (point i) than cut(j): each
// is written and kept when it is a partner, without a branch on whether it is (as the
// sorted searches append).
template <typename Cut>
void append_leaf(const PointsView& pts, const std::vector<uint32_t>& items, uint32_t i, const float p[3], Cut cut,
                 NeighborRow& row) {
  const size_t at = row.size();
  detail::grow_to(row, at + items.size());
  uint32_t* const dst = row.data() + at;
  size_t kept = 0;
  for (const uint32_t j : items) {
    const float dx = pts.x[j] - p[0], dy = pts.y[j] - p[1], dz = pts.z[j] - p[2];
    const float c = cut(j);
    dst[kept] = j;
    kept += static_cast<size_t>((dx * dx + dy * dy + dz * dz < c * c) & (j != i));
  }
  row.resize(at + kept);
}

// Whether leaves of edge `have` serve a search that needs at least `want`: not
// smaller, and not more than a quarter larger.
inline bool leaf_serves(float have, float want) { return have >= want && have <= 1.25f * want; }

}  // namespace detail

/// The octree of Vemuri et al. (1998) as the paper used it for its Figure 3: the root
/// cube is halved down to leaves whose edge is at least the cut-off, references to the
/// points are kept at the leaves only, and update() moves the references of the points
/// that changed leaf. Nodes exist only where points have been (a full tree over a
/// river's bounding cube would hold mostly empty leaves).
class Octree {
 public:
  /// Builds the tree for `pts` with leaves of edge >= `leaf_edge` (m).
  void rebuild(const PointsView& pts, float leaf_edge);
  /// Moves the references of points that left their leaf (same n as the last build).
  /// Returns false, changing nothing, when a point left the root cube or n changed:
  /// then rebuild.
  bool update(const PointsView& pts);
  /// Appends to `row` every point j != i with |x_i - x_j| < cut (cut <= leaf edge),
  /// by descending from the root into the nodes whose cube meets the query box.
  void query(const PointsView& pts, uint32_t i, float cut, NeighborRow& row) const;
  /// Appends every j != i with |x_i - x_j| < radius + extra_i + extra_j (extra may be null).
  void query(const PointsView& pts, uint32_t i, float radius, const float* extra, float emax,
             NeighborRow& row) const;
  /// Writes from to[kept] on, growing `to` as needed, the pairs (PointPair,
  /// rivulet/neighbor_study.h) of i with the points j closer than cut (cut <= leaf
  /// edge) that come after it in the order (x, index): over every i, each pair once.
  /// The query box is the half of i's on the side of larger x. Returns the new count.
  /// (Study code: src/study/pairs.cpp.)
  size_t query_forward(const PointsView& pts, uint32_t i, float cut, std::vector<std::pair<uint32_t, uint32_t>>& to,
                       size_t kept) const;
  /// The pairs closer than cut (cut <= leaf edge), each once, leaf by leaf: one descent
  /// per leaf finds the leaves its points' partners can be in, instead of one per point
  /// (query_forward()). Blocks of leaves in leaf order. (Study code: src/study/pairs.cpp.)
  void pairs_by_leaf(const PointsView& pts, float cut, PairList& out) const;
  /// update() while the leaf edge is within 25 % above `leaf_edge`, else rebuild().
  void fit(const PointsView& pts, float leaf_edge);
  float leaf_edge() const { return leaf_; }
  size_t points() const { return leaf_of_.size(); }
  size_t nodes() const { return nodes_.size(); }
  size_t leaves() const { return leaf_items_.size(); }
  int depth() const { return depth_; }
  size_t bytes() const;  ///< memory held (capacity)

 private:
  static constexpr int kMaxDepth = 20;  // 2^20 leaves per axis; cell coordinates fit 21 bits
  struct Node {
    int32_t child[8];  ///< -1: none
    int32_t leaf;      ///< at the leaf level: index into leaf_items_, else -1
  };
  int32_t leaf_for(uint32_t cx, uint32_t cy, uint32_t cz);  // creates nodes on the way
  template <typename Visit>
  void descend(const int64_t qa[3], const int64_t qb[3], Visit visit) const;  // visit(items) per leaf met
  bool cell_of(const PointsView& pts, size_t i, uint32_t c[3]) const;
  double o_[3] = {0, 0, 0};  // root cube corner (m)
  float leaf_ = 1;
  int depth_ = 0;                    // levels below the root
  uint32_t cells_ = 1;               // leaves per axis: 2^depth
  std::vector<Node> nodes_;
  std::vector<std::vector<uint32_t>> leaf_items_;  // point references per leaf
  std::vector<uint32_t> leaf_of_, slot_of_;         // per point: its leaf and place there
  std::vector<uint64_t> cell_key_;                   // per point: packed leaf cell, to spot moves
};

template <typename Visit>
void Octree::descend(const int64_t qa[3], const int64_t qb[3], Visit visit) const {
  // Depth-first descent; a node at `level` (leaves at 0) spans 2^level cells per axis
  // from its base cell.
  struct Item {
    int32_t node;
    int level;
    uint32_t base[3];
  };
  Item stack[8 * (kMaxDepth + 1)];
  int top = 0;
  stack[top++] = {0, depth_, {0, 0, 0}};
  while (top > 0) {
    const Item it = stack[--top];
    const Node& nd = nodes_[it.node];
    if (it.level == 0) {
      if (nd.leaf >= 0) visit(leaf_items_[nd.leaf]);
      continue;
    }
    const int cl = it.level - 1;
    const uint32_t span = 1u << cl;
    for (int oct = 7; oct >= 0; --oct) {
      const int32_t ch = nd.child[oct];
      if (ch < 0) continue;
      const uint32_t b[3] = {it.base[0] + ((oct & 1) ? span : 0), it.base[1] + ((oct & 2) ? span : 0),
                             it.base[2] + ((oct & 4) ? span : 0)};
      bool meets = true;
      for (int a = 0; a < 3; ++a) meets &= int64_t(b[a]) <= qb[a] && int64_t(b[a] + span) > qa[a];
      if (meets) stack[top++] = {ch, cl, {b[0], b[1], b[2]}};
    }
  }
}

}  // namespace rivulet
