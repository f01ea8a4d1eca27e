// The octree of Vemuri et al. (1998), the reference structure of the paper's Figure 3.
#include <algorithm>
#include <cmath>
#include <limits>

#include "neighbors/assemble.h"
#include "neighbors/pairs.h"
#include "rivulet/neighbors.h"

namespace rivulet {

namespace {

constexpr int kMaxDepth = 20;  // 2^20 leaves per axis; cell coordinates fit 21 bits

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
Bounds finite_bounds(const PointsView& pts) {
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
bool leaf_cell(const PointsView& pts, size_t i, const double o[3], float leaf, uint32_t cells, uint32_t c[3]) {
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
void query_cells(const float p[3], float reach, const double o[3], float leaf, uint32_t cells, int64_t qa[3],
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

// Writes to to[kept, ...) the pairs of point i (at p) with the points j of a leaf that
// are closer than `cut` and come after i in the order (x, index), as (min, max), and
// returns the new count; to has room for items.size() more. Over every i, that finds
// each pair once. Written and kept without a branch, as append_leaf.
size_t append_forward(const PointsView& pts, const std::vector<uint32_t>& items, uint32_t i, const float p[3],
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

// Whether leaves of edge `have` serve a search that needs at least `want`: not
// smaller, and not more than a quarter larger.
bool leaf_serves(float have, float want) { return have >= want && have <= 1.25f * want; }

// The leaf column of p along x: no point after it in (x, index) order lies below it.
// (The expression of leaf_cell(), so that both round alike.)
int64_t forward_start(const float p[3], const double o[3], float leaf) {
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

}  // namespace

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

size_t Octree::query_forward(const PointsView& pts, uint32_t i, float cut, std::vector<PointPair>& to,
                             size_t kept) const {
  if (nodes_.empty() || leaf_of_[i] == std::numeric_limits<uint32_t>::max()) return kept;
  return forward_query(pts, i, cut, o_, leaf_, cells_, [this](const int64_t* a, const int64_t* b, auto visit) {
    descend(a, b, visit);
  }, to, kept);
}

void Octree::pairs_by_leaf(const PointsView& pts, float cut, PairList& out) const {
  using Near = std::vector<const std::vector<uint32_t>*>;  // the leaves a leaf's partners can be in
  detail::pair_blocks<Near>(leaf_items_.size(), out, [&](uint32_t leaf, std::vector<PointPair>& buf, size_t kept,
                                                          Near& near) {
    const std::vector<uint32_t>& items = leaf_items_[leaf];
    if (items.empty()) return kept;
    // A partner is less than a leaf away: in the leaf's column or the next along x,
    // and the rows beside it along y and z.
    int64_t c[3];
    unpack_cell(cell_key_[items[0]], c);
    const int64_t top = int64_t(cells_) - 1;
    const int64_t qa[3] = {c[0], std::max<int64_t>(c[1] - 1, 0), std::max<int64_t>(c[2] - 1, 0)};
    const int64_t qb[3] = {std::min(c[0] + 1, top), std::min(c[1] + 1, top), std::min(c[2] + 1, top)};
    near.clear();
    descend(qa, qb, [&](const std::vector<uint32_t>& it) { near.push_back(&it); });
    for (const uint32_t i : items) {
      const float p[3] = {pts.x[i], pts.y[i], pts.z[i]};
      for (const std::vector<uint32_t>* it : near) {
        detail::room_for(buf, kept, it->size());
        kept = append_forward(pts, *it, i, p, cut, buf.data(), kept);
      }
    }
    return kept;
  });
}

void Octree::query(const PointsView& pts, uint32_t i, float cut, NeighborRow& row) const {
  query(pts, i, cut, nullptr, 0.0f, row);
}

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

// Both octrees update their tree while its leaves serve the edge asked for, else build
// it anew (update() refuses an empty tree).
bool FullOctree::fit(const PointsView& pts, float leaf_edge) {
  return (leaf_serves(leaf_, leaf_edge) && update(pts)) || rebuild(pts, leaf_edge);
}

void Octree::fit(const PointsView& pts, float leaf_edge) {
  if (!(leaf_serves(leaf_, leaf_edge) && update(pts))) rebuild(pts, leaf_edge);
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

size_t Octree::bytes() const {
  size_t b = nodes_.capacity() * sizeof(Node) + leaf_items_.capacity() * sizeof(leaf_items_[0]);
  for (const auto& v : leaf_items_) b += v.capacity() * sizeof(uint32_t);
  b += (leaf_of_.capacity() + slot_of_.capacity()) * sizeof(uint32_t) + cell_key_.capacity() * sizeof(uint64_t);
  return b;
}

}  // namespace rivulet
