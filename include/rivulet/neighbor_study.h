// rivulet neighbour-search study code, for `rivulet bench neighbors` and the tests: the
// pairs of points each found once (collision detection as the paper's Figure 3 times
// it), the paper's full octree, and the paper's staggered lists with their recall.
// The searches the simulation step uses are in rivulet/neighbors.h.
#pragma once

#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

#include "rivulet/neighbors.h"

namespace rivulet {

/// Two point indices, the smaller first.
using PointPair = std::pair<uint32_t, uint32_t>;

/// Pairs of points, each once, in blocks (find_pairs()): which block holds a pair and
/// the pairs' order depend only on the points, not on the thread count.
struct PairList {
  std::vector<std::vector<PointPair>> blocks;
  size_t size() const {
    size_t t = 0;
    for (const auto& b : blocks) t += b.size();
    return t;
  }
};

/// The octree of the paper's Figure 3 as the paper describes it: a *full* octree. Every
/// node of every level over the points' root cube exists and counts the points under
/// it; the leaves (edge >= the cut-off) hold references to their points. update()
/// moves the references of the points that changed leaf and updates the counts on both
/// paths to the root; a query descends into the nodes that hold points. Its size grows
/// with the cube's volume, not with the points (a river of 20,000 particles, 200 m
/// long, has 2^21 leaves), so rebuild() refuses cubes of more than kMaxLeaves leaves.
/// NeighborMethod::octree (Octree, src/neighbors/octree.h) is the same search with
/// nodes only where points have been.
class FullOctree {
 public:
  static constexpr int kMaxDepth = 7;
  static constexpr size_t kMaxLeaves = size_t{1} << (3 * kMaxDepth);
  /// Builds the tree with leaves of edge >= leaf_edge. False, leaving the tree empty,
  /// when the cube would need more than kMaxLeaves leaves.
  bool rebuild(const PointsView& pts, float leaf_edge);
  /// As Octree::update(): false, changing nothing, when a point left the root cube,
  /// became non-finite or n changed.
  bool update(const PointsView& pts);
  /// Appends to `row` every point j != i with |x_i - x_j| < cut (cut <= leaf edge).
  void query(const PointsView& pts, uint32_t i, float cut, NeighborRow& row) const;
  /// Writes from to[kept] on, growing `to` as needed, the pairs of i with the points j
  /// closer than cut (cut <= leaf edge) that come after it in the order (x, index):
  /// over every i, each pair once. Returns the new count. (As Octree::query_forward().)
  size_t query_forward(const PointsView& pts, uint32_t i, float cut, std::vector<PointPair>& to, size_t kept) const;
  /// update() while the leaf edge is within 25 % above `leaf_edge`, else rebuild();
  /// false as rebuild().
  bool fit(const PointsView& pts, float leaf_edge);
  bool empty() const { return count_.empty(); }
  float leaf_edge() const { return leaf_; }
  int depth() const { return depth_; }
  size_t leaves() const { return items_.size(); }
  size_t bytes() const;  ///< memory held (capacity)

 private:
  size_t node(int level, uint32_t x, uint32_t y, uint32_t z) const {
    const size_t side = size_t{1} << level;
    return (size_t{z} * side + y) * side + x;
  }
  bool cell_of(const PointsView& pts, size_t i, uint32_t c[3]) const;
  void count_path(const uint32_t c[3], int delta);  // the leaf's count and its ancestors'
  template <typename Visit>
  void descend(const int64_t qa[3], const int64_t qb[3], Visit visit) const;  // visit(items) per leaf met
  double o_[3] = {0, 0, 0};  // root cube corner (m)
  float leaf_ = 1;
  int depth_ = 0;          // levels below the root
  uint32_t cells_ = 1;     // leaves per axis: 2^depth
  std::vector<std::vector<uint32_t>> count_;  // per level (0: the root), per node: points under it
  std::vector<std::vector<uint32_t>> items_;  // per leaf: its points
  std::vector<uint32_t> leaf_of_, slot_of_;   // per point: its leaf (or none) and place there
};

/// Rows by the full octree, kept in `tree` between calls and updated while its leaf
/// edge fits the cut-off (within 25 %). False, with `out` untouched, when the tree
/// would be too large (FullOctree::kMaxLeaves).
bool build_full_octree(PointsView pts, float radius, NeighborList& out, FullOctree& tree);
/// find_pairs() by the full octree kept in `tree` (as build_full_octree()). False, with
/// `out` untouched, when the tree would be too large.
bool find_pairs_full_octree(PointsView pts, float cut, PairList& out, FullOctree& tree);

/// Collision detection as the paper's Figure 3 times it: the pairs of points closer
/// than `cut`, each found once, as (i, j) with i < j. brute and octree find every such
/// pair (the octree by its forward query); staggered is the paper's three lists, with
/// their scans' recall (paper_staggered_pairs()). False, with `out` untouched, for the
/// methods without such a form (sorted, hashgrid).
bool find_pairs(NeighborMethod method, PointsView pts, float cut, PairList& out, NeighborScratch& scratch);
/// The octree's pairs found leaf by leaf (the bench's "octree-leaves"): the scratch's
/// octree is fitted to `cut` (m) as find_pairs() with NeighborMethod::octree fits it,
/// kept and updated between calls, then the pairs closer than `cut`, each once, are
/// written leaf by leaf, blocks of leaves in leaf order.
void octree_pairs_by_leaf(PointsView pts, float cut, PairList& out, NeighborScratch& scratch);

/// What a method's list holds compared with the exact one.
struct NeighborRecall {
  size_t exact_pairs = 0, found_pairs = 0;
  double recall() const { return exact_pairs ? double(found_pairs) / exact_pairs : 1.0; }
};

/// Result of the paper's staggered-list search, for study.
struct StaggeredResult {
  std::vector<std::pair<uint32_t, uint32_t>> pairs;  ///< i < j, each found pair once
  size_t found_per_list[3] = {0, 0, 0};  ///< new pairs each list contributed
  size_t duplicates = 0;                 ///< pairs a later list found again
};

/// The paper's grid-less search (Kipfer & Westermann, Section 3.1): three linear lists
/// sorted by bin id, each left-scanned until id <= id_self - 2; list k orders its id
/// with axis k fastest and its grid is staggered by k/3 of a bin. Returns the pairs
/// closer than `cell` that the three scans find (it misses diagonal pairs).
StaggeredResult paper_staggered_pairs(PointsView pts, float cell);

}  // namespace rivulet
