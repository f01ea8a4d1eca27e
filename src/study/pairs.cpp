// The study's pairs of points, each found once (collision detection as the paper's
// Figure 3 times it): by brute force, the paper's staggered lists and the octree, point
// by point or leaf by leaf (rivulet/neighbor_study.h).
#include <algorithm>
#include <cstdint>
#include <limits>
#include <utility>
#include <vector>

#include "neighbors/octree.h"
#include "neighbors/pairs.h"
#include "neighbors/scratch.h"
#include "neighbors/staggered.h"
#include "rivulet/neighbor_study.h"
#include "study/forward.h"
#include "study/pair_blocks.h"

namespace rivulet {

size_t Octree::query_forward(const PointsView& pts, uint32_t i, float cut, std::vector<PointPair>& to,
                             size_t kept) const {
  if (nodes_.empty() || leaf_of_[i] == std::numeric_limits<uint32_t>::max()) return kept;
  return detail::forward_query(pts, i, cut, o_, leaf_, cells_, [this](const int64_t* a, const int64_t* b, auto visit) {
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
    detail::unpack_cell(cell_key_[items[0]], c);
    const int64_t top = int64_t(cells_) - 1;
    const int64_t qa[3] = {c[0], std::max<int64_t>(c[1] - 1, 0), std::max<int64_t>(c[2] - 1, 0)};
    const int64_t qb[3] = {std::min(c[0] + 1, top), std::min(c[1] + 1, top), std::min(c[2] + 1, top)};
    near.clear();
    descend(qa, qb, [&](const std::vector<uint32_t>& it) { near.push_back(&it); });
    for (const uint32_t i : items) {
      const float p[3] = {pts.x[i], pts.y[i], pts.z[i]};
      for (const std::vector<uint32_t>* it : near) {
        detail::room_for(buf, kept, it->size());
        kept = detail::append_forward(pts, *it, i, p, cut, buf.data(), kept);
      }
    }
    return kept;
  });
}

StaggeredResult paper_staggered_pairs(PointsView pts, float cell) {
  detail::StaggeredScan scan;
  detail::SearchScratch s;
  detail::staggered_scan(pts, cell, cell, nullptr, scan, s.staggered_blocks, s, true);
  StaggeredResult res;
  res.pairs = std::move(scan.pairs);
  for (int list = 0; list < 3; ++list) res.found_per_list[list] = scan.found_per_list[list];
  res.duplicates = scan.duplicates;
  return res;
}

bool find_pairs(NeighborMethod method, PointsView pts, float cut, PairList& out, NeighborScratch& scratch) {
  if (method == NeighborMethod::sorted || method == NeighborMethod::hashgrid) return false;
  if (pts.n == 0) {
    out.blocks.clear();
    return true;
  }
  switch (method) {
    case NeighborMethod::brute:
      detail::pair_blocks(pts.n, out, [&](uint32_t i, std::vector<PointPair>& buf, size_t kept) {
        for (uint32_t j = i + 1; j < pts.n; ++j) {
          const float dx = pts.x[j] - pts.x[i], dy = pts.y[j] - pts.y[i], dz = pts.z[j] - pts.z[i];
          if (dx * dx + dy * dy + dz * dz < cut * cut) {
            detail::room_for(buf, kept, 1);
            buf[kept++] = {i, j};
          }
        }
        return kept;
      });
      return true;
    case NeighborMethod::staggered: {
      detail::StaggeredScan res;
      detail::staggered_scan(pts, cut, cut, nullptr, res, out.blocks, scratch.get(), false);
      return true;
    }
    case NeighborMethod::octree: {
      Octree& tree = scratch.get().octree;
      tree.fit(pts, cut);
      detail::pair_blocks(pts.n, out, [&](uint32_t i, std::vector<PointPair>& buf, size_t kept) {
        return tree.query_forward(pts, i, cut, buf, kept);
      });
      return true;
    }
    case NeighborMethod::sorted:
    case NeighborMethod::hashgrid:
      break;
  }
  return false;
}

void octree_pairs_by_leaf(PointsView pts, float cut, PairList& out, NeighborScratch& scratch) {
  // The tree fitted as find_pairs() fits it for the octree, kept and updated.
  Octree& tree = scratch.get().octree;
  tree.fit(pts, cut);
  tree.pairs_by_leaf(pts, cut, out);
}

}  // namespace rivulet
