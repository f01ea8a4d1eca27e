// The octree of Vemuri et al. (1998), the reference structure of the paper's Figure 3:
// its build, update and row queries (NeighborMethod::octree). Its pair queries, for
// the study, are in src/study/pairs.cpp.
#include "neighbors/octree.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "neighbors/assemble.h"
#include "rivulet/neighbors.h"

namespace rivulet {

using detail::append_leaf;
using detail::Bounds;
using detail::finite_bounds;
using detail::leaf_cell;
using detail::leaf_serves;
using detail::pack_cell;
using detail::query_cells;

bool Octree::cell_of(const PointsView& pts, size_t i, uint32_t c[3]) const {
  return leaf_cell(pts, i, o_, leaf_, cells_, c);  // false outside the root cube, or NaN
}

int32_t Octree::leaf_for(uint32_t cx, uint32_t cy, uint32_t cz) {
  int32_t node = 0;
  for (int level = depth_ - 1; level >= 0; --level) {
    const int oct = int((cx >> level) & 1) | (int((cy >> level) & 1) << 1) | (int((cz >> level) & 1) << 2);
    int32_t next = nodes_[node].child[oct];
    if (next < 0) {
      next = static_cast<int32_t>(nodes_.size());
      nodes_[node].child[oct] = next;  // before the push_back, which may move nodes_
      Node fresh;
      std::fill(std::begin(fresh.child), std::end(fresh.child), -1);
      fresh.leaf = -1;
      nodes_.push_back(fresh);
    }
    node = next;
  }
  if (nodes_[node].leaf < 0) {
    nodes_[node].leaf = static_cast<int32_t>(leaf_items_.size());
    leaf_items_.emplace_back();
  }
  return nodes_[node].leaf;
}

void Octree::rebuild(const PointsView& pts, float leaf_edge) {
  leaf_ = leaf_edge > 0 ? leaf_edge : 1.0f;
  nodes_.clear();
  leaf_items_.clear();
  const Bounds box = finite_bounds(pts);
  // A margin of one leaf on every side lets points move a little before the cube
  // must grow (update() then asks for a rebuild).
  const double extent = box.side + 2.0 * leaf_;
  // Past kMaxDepth levels (points spread over more than 2^20 leaves) the leaves grow
  // instead, so that the cube always covers every point.
  if (double(leaf_) * double(1u << kMaxDepth) < extent)
    leaf_ = static_cast<float>(extent / double(1u << kMaxDepth) * (1.0 + 1e-6));
  depth_ = 0;
  while (depth_ < kMaxDepth && double(leaf_) * double(1u << depth_) < extent) ++depth_;
  cells_ = 1u << depth_;
  for (int a = 0; a < 3; ++a) o_[a] = box.lo[a] - leaf_;
  Node root;
  std::fill(std::begin(root.child), std::end(root.child), -1);
  root.leaf = -1;
  nodes_.push_back(root);
  leaf_of_.assign(pts.n, std::numeric_limits<uint32_t>::max());
  slot_of_.assign(pts.n, 0);
  cell_key_.assign(pts.n, ~0ull);
  for (size_t i = 0; i < pts.n; ++i) {
    uint32_t c[3];
    if (!cell_of(pts, i, c)) continue;  // non-finite: in no leaf, never a neighbour
    const int32_t leaf = leaf_for(c[0], c[1], c[2]);
    leaf_of_[i] = static_cast<uint32_t>(leaf);
    slot_of_[i] = static_cast<uint32_t>(leaf_items_[leaf].size());
    leaf_items_[leaf].push_back(static_cast<uint32_t>(i));
    cell_key_[i] = pack_cell(c);
  }
}

bool Octree::update(const PointsView& pts) {
  if (pts.n != leaf_of_.size() || nodes_.empty()) return false;
  // First check that every point is still inside the root cube, so that a failed
  // update leaves the tree as it was.
  for (size_t i = 0; i < pts.n; ++i) {
    uint32_t c[3];
    if (!cell_of(pts, i, c)) return false;
  }
  for (size_t i = 0; i < pts.n; ++i) {
    uint32_t c[3];
    if (!cell_of(pts, i, c)) continue;  // (not so: every point was found in the cube above)
    const uint64_t key = pack_cell(c);
    if (key == cell_key_[i]) continue;
    // Remove the reference from the old leaf (swap with the last one there) ...
    if (leaf_of_[i] != std::numeric_limits<uint32_t>::max()) {
      auto& items = leaf_items_[leaf_of_[i]];
      const uint32_t last = items.back();
      items[slot_of_[i]] = last;
      slot_of_[last] = slot_of_[i];
      items.pop_back();
    }
    // ... and insert it at its new leaf, descending from the root.
    const int32_t leaf = leaf_for(c[0], c[1], c[2]);
    leaf_of_[i] = static_cast<uint32_t>(leaf);
    slot_of_[i] = static_cast<uint32_t>(leaf_items_[leaf].size());
    leaf_items_[leaf].push_back(static_cast<uint32_t>(i));
    cell_key_[i] = key;
  }
  return true;
}

void Octree::query(const PointsView& pts, uint32_t i, float radius, const float* extra, float emax,
                   NeighborRow& row) const {
  if (nodes_.empty() || leaf_of_[i] == std::numeric_limits<uint32_t>::max()) return;
  const float ei = extra ? extra[i] : 0.0f;
  // No partner of i is farther than radius + ei + emax; the margin covers rounding,
  // since the box only prunes and every pair is tested exactly.
  const float reach = (radius + (ei + emax)) * 1.0001f + 1e-6f;
  const float p[3] = {pts.x[i], pts.y[i], pts.z[i]};
  int64_t qa[3], qb[3];
  query_cells(p, reach, o_, leaf_, cells_, qa, qb);
  descend(qa, qb, [&](const std::vector<uint32_t>& items) {
    append_leaf(pts, items, i, p, [&](uint32_t j) { return extra ? radius + (ei + extra[j]) : radius; }, row);
  });
}

void Octree::query(const PointsView& pts, uint32_t i, float cut, NeighborRow& row) const {
  query(pts, i, cut, nullptr, 0.0f, row);
}

// Both octrees update their tree while its leaves serve the edge asked for, else build
// it anew (update() refuses an empty tree).
void Octree::fit(const PointsView& pts, float leaf_edge) {
  if (!(leaf_serves(leaf_, leaf_edge) && update(pts))) rebuild(pts, leaf_edge);
}

size_t Octree::bytes() const {
  size_t b = nodes_.capacity() * sizeof(Node) + leaf_items_.capacity() * sizeof(leaf_items_[0]);
  for (const auto& v : leaf_items_) b += v.capacity() * sizeof(uint32_t);
  b += (leaf_of_.capacity() + slot_of_.capacity()) * sizeof(uint32_t) + cell_key_.capacity() * sizeof(uint64_t);
  return b;
}

}  // namespace rivulet
