// Internal: the paper's three staggered lists (Kipfer & Westermann, Section 3.1), as the
// rows of NeighborMethod::staggered and, for the study, as pairs (find_pairs(),
// paper_staggered_pairs() in rivulet/neighbor_study.h). staggered.cpp.
#pragma once

#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

#include "neighbors/pairs.h"
#include "neighbors/scratch.h"
#include "rivulet/neighbors.h"

namespace rivulet::detail {

/// What staggered_scan() reports besides its blocks: the fields of the study's
/// StaggeredResult (rivulet/neighbor_study.h), which paper_staggered_pairs() returns.
struct StaggeredScan {
  std::vector<std::pair<uint32_t, uint32_t>> pairs;  ///< with join: i < j, each found pair once
  size_t found_per_list[3] = {0, 0, 0};  ///< new pairs each list contributed
  size_t duplicates = 0;                 ///< pairs a later list found again
};

/// The pairs that the left scans of the three lists, sorted by bin id for bins of edge
/// `cell` (m), find closer than radius + extra_i + extra_j (extra may be null), each
/// once: into `blocks_out`, blocks per list (list-major), in an order that depends on
/// the points alone. With `join` they are also joined, in that order, into res.pairs;
/// res counts what each list added and the pairs a later list found again.
void staggered_scan(PointsView pts, float cell, float radius, const float* extra, StaggeredScan& res,
                    std::vector<std::vector<PointPair>>& blocks_out, SearchScratch& s, bool join);

/// NeighborMethod::staggered: rows from staggered_scan() with bins of edge
/// radius + 2 max(extra), the pairs it misses (diagonal ones) left out.
void build_staggered(PointsView pts, float radius, const float* extra, NeighborList& out, SearchScratch& s);

}  // namespace rivulet::detail
