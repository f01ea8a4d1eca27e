// The octree of the paper's Figure 3 as the paper describes it: a full octree, every
// node of every level over the points' root cube (FullOctree, rivulet/neighbor_study.h).
#include <algorithm>
#include <cmath>
#include <limits>

#include "neighbors/assemble.h"
#include "neighbors/octree.h"
#include "rivulet/neighbor_study.h"
#include "study/forward.h"
#include "study/pair_blocks.h"

namespace rivulet {

using detail::append_leaf;
using detail::Bounds;
using detail::finite_bounds;
using detail::forward_query;
using detail::leaf_cell;
using detail::leaf_serves;
using detail::query_cells;

bool FullOctree::cell_of(const PointsView& pts, size_t i, uint32_t c[3]) const {
  return leaf_cell(pts, i, o_, leaf_, cells_, c);  // false outside the root cube, or NaN
}

void FullOctree::count_path(const uint32_t c[3], int delta) {
  for (int level = depth_; level >= 0; --level) {
    const int up = depth_ - level;
    count_[level][node(level, c[0] >> up, c[1] >> up, c[2] >> up)] += static_cast<uint32_t>(delta);
  }
}

bool FullOctree::rebuild(const PointsView& pts, float leaf_edge) {
  count_.clear();
  items_.clear();
  leaf_of_.clear();
  slot_of_.clear();
  leaf_ = leaf_edge > 0 ? leaf_edge : 1.0f;
  // The same root cube as Octree's: the points and a leaf of margin on every side.
  const Bounds box = finite_bounds(pts);
  const double extent = box.side + 2.0 * leaf_;
  depth_ = 0;
  while (double(leaf_) * double(1u << depth_) < extent) {
    if (++depth_ > kMaxDepth) return false;
  }
  cells_ = 1u << depth_;
  for (int a = 0; a < 3; ++a) o_[a] = box.lo[a] - leaf_;
  count_.resize(static_cast<size_t>(depth_) + 1);
  for (int level = 0; level <= depth_; ++level) count_[level].assign(size_t{1} << (3 * level), 0);
  items_.assign(size_t{1} << (3 * depth_), {});
  leaf_of_.assign(pts.n, std::numeric_limits<uint32_t>::max());
  slot_of_.assign(pts.n, 0);
  for (size_t i = 0; i < pts.n; ++i) {
    uint32_t c[3];
    if (!cell_of(pts, i, c)) continue;  // non-finite: in no leaf, never a neighbour
    const size_t leaf = node(depth_, c[0], c[1], c[2]);
    leaf_of_[i] = static_cast<uint32_t>(leaf);
    slot_of_[i] = static_cast<uint32_t>(items_[leaf].size());
    items_[leaf].push_back(static_cast<uint32_t>(i));
    count_path(c, +1);
  }
  return true;
}

bool FullOctree::update(const PointsView& pts) {
  if (count_.empty() || pts.n != leaf_of_.size()) return false;
  constexpr uint32_t kNone = std::numeric_limits<uint32_t>::max();
  // First check every point, so that a failed update leaves the tree as it was.
  for (size_t i = 0; i < pts.n; ++i) {
    uint32_t c[3];
    if (cell_of(pts, i, c) != (leaf_of_[i] != kNone)) return false;
  }
  for (size_t i = 0; i < pts.n; ++i) {
    uint32_t c[3];
    if (!cell_of(pts, i, c)) continue;
    const size_t leaf = node(depth_, c[0], c[1], c[2]);
    const size_t old = leaf_of_[i];
    if (leaf == old) continue;
    // Out of the old leaf (swap with the last reference there), its counts down ...
    std::vector<uint32_t>& items = items_[old];
    const uint32_t last = items.back();
    items[slot_of_[i]] = last;
    slot_of_[last] = slot_of_[i];
    items.pop_back();
    const uint32_t oc[3] = {static_cast<uint32_t>(old % cells_), static_cast<uint32_t>(old / cells_ % cells_),
                            static_cast<uint32_t>(old / cells_ / cells_)};
    count_path(oc, -1);
    // ... into the new one, its counts up.
    leaf_of_[i] = static_cast<uint32_t>(leaf);
    slot_of_[i] = static_cast<uint32_t>(items_[leaf].size());
    items_[leaf].push_back(static_cast<uint32_t>(i));
    count_path(c, +1);
  }
  return true;
}

template <typename Visit>
void FullOctree::descend(const int64_t qa[3], const int64_t qb[3], Visit visit) const {
  // Depth-first from the root; node (x, y, z) of a level spans 2^(depth - level) leaves
  // per axis from leaf (x, y, z) << (depth - level).
  struct Item {
    int level;
    uint32_t x, y, z;
  };
  Item stack[8 * (kMaxDepth + 1)];
  int top = 0;
  stack[top++] = {0, 0, 0, 0};
  while (top > 0) {
    const Item it = stack[--top];
    if (it.level == depth_) {
      visit(items_[node(depth_, it.x, it.y, it.z)]);
      continue;
    }
    const int level = it.level + 1, up = depth_ - level;
    const std::vector<uint32_t>& counts = count_[level];
    for (int oct = 7; oct >= 0; --oct) {
      const uint32_t x = 2 * it.x + (oct & 1), y = 2 * it.y + ((oct >> 1) & 1), z = 2 * it.z + ((oct >> 2) & 1);
      if (counts[node(level, x, y, z)] == 0) continue;
      const int64_t b[3] = {int64_t{x} << up, int64_t{y} << up, int64_t{z} << up}, span = int64_t{1} << up;
      bool meets = true;
      for (int a = 0; a < 3; ++a) meets &= b[a] <= qb[a] && b[a] + span > qa[a];
      if (meets) stack[top++] = {level, x, y, z};
    }
  }
}

void FullOctree::query(const PointsView& pts, uint32_t i, float cut, NeighborRow& row) const {
  if (count_.empty() || leaf_of_[i] == std::numeric_limits<uint32_t>::max()) return;
  const float reach = cut * 1.0001f + 1e-6f;  // the box only prunes; pairs are tested exactly
  const float p[3] = {pts.x[i], pts.y[i], pts.z[i]};
  int64_t qa[3], qb[3];
  query_cells(p, reach, o_, leaf_, cells_, qa, qb);
  descend(qa, qb, [&](const std::vector<uint32_t>& items) {
    append_leaf(pts, items, i, p, [cut](uint32_t) { return cut; }, row);
  });
}

size_t FullOctree::query_forward(const PointsView& pts, uint32_t i, float cut, std::vector<PointPair>& to,
                                 size_t kept) const {
  if (count_.empty() || leaf_of_[i] == std::numeric_limits<uint32_t>::max()) return kept;
  return forward_query(pts, i, cut, o_, leaf_, cells_, [this](const int64_t* a, const int64_t* b, auto visit) {
    descend(a, b, visit);
  }, to, kept);
}

size_t FullOctree::bytes() const {
  size_t b = count_.capacity() * sizeof(count_[0]) + items_.capacity() * sizeof(items_[0]);
  for (const auto& c : count_) b += c.capacity() * sizeof(uint32_t);
  for (const auto& v : items_) b += v.capacity() * sizeof(uint32_t);
  return b + (leaf_of_.capacity() + slot_of_.capacity()) * sizeof(uint32_t);
}

// As Octree::fit() (src/neighbors/octree.cpp): the tree is updated while its leaves
// serve the edge asked for, else built anew (update() refuses an empty tree).
bool FullOctree::fit(const PointsView& pts, float leaf_edge) {
  return (leaf_serves(leaf_, leaf_edge) && update(pts)) || rebuild(pts, leaf_edge);
}

bool build_full_octree(PointsView pts, float radius, NeighborList& out, FullOctree& tree) {
  if (!tree.fit(pts, radius)) return false;  // leaves of edge >= the cut-off: a query meets at most 27
  std::vector<uint32_t> order(pts.n);  // the rows in index order
  for (size_t i = 0; i < pts.n; ++i) order[i] = static_cast<uint32_t>(i);
  detail::assemble(pts.n, order, out, [&](size_t i, NeighborRow& row, bool) {
    tree.query(pts, static_cast<uint32_t>(i), radius, row);
  });
  out.radius = radius;
  return true;
}

bool find_pairs_full_octree(PointsView pts, float cut, PairList& out, FullOctree& tree) {
  if (!tree.fit(pts, cut)) return false;
  detail::pair_blocks(pts.n, out, [&](uint32_t i, std::vector<PointPair>& buf, size_t kept) {
    return tree.query_forward(pts, i, cut, buf, kept);
  });
  return true;
}

}  // namespace rivulet
