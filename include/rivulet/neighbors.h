// rivulet neighbour search: brute force, the exact sorted-list search, and the
// paper's staggered lists (for study).
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include "rivulet/model.h"

namespace rivulet {

/// Neighbours of every particle in compressed rows: the neighbours of particle i are
/// index[start[i] .. start[i+1]), every j != i with |x_i - x_j| < radius, each once.
struct NeighborList {
  std::vector<uint32_t> start;  ///< n + 1 row offsets
  std::vector<uint32_t> index;  ///< neighbour indices
  float radius = 0;             ///< cut-off the list was built with (m)
  size_t rows() const { return start.empty() ? 0 : start.size() - 1; }
};

/// Scratch reused between builds (no allocation after warm-up).
struct NeighborScratch {
  std::vector<uint64_t> keys, keys_tmp;
  std::vector<uint32_t> order, order_tmp;
  std::vector<float> sx, sy, sz, se;
  std::vector<uint64_t> cell_key;
  std::vector<uint32_t> cell_start;
  std::vector<uint32_t> counts;
  std::vector<std::vector<uint32_t>> thread_rows;
  std::vector<uint32_t> wide;                        ///< visit positions searched wide
  std::vector<std::vector<uint32_t>> wide_rows;      ///< their rows
  std::vector<std::pair<uint32_t, uint32_t>> wide_pairs;  ///< (narrow visit position, wide index)
};

/// Positions as three arrays of n floats (m).
struct PointsView {
  const float* x;
  const float* y;
  const float* z;
  size_t n;
};

/// Builds the neighbour list of all points within `radius` with the chosen method.
/// With `extra` (n floats, m), the pair (i, j) is listed when closer than
/// radius + extra[i] + extra[j]: a per-particle skin, so the list stays exact for
/// `radius` while every particle moves less than its extra.
void build_neighbors(NeighborMethod method, PointsView pts, float radius, NeighborList& out,
                     NeighborScratch& scratch, const float* extra = nullptr);

/// The order that sorts the points by their 64-bit bin id |0|iz|iy|ix| for bins of
/// edge `cell` (stable; ties keep index order). perm[k] = old index of new index k.
void spatial_order(PointsView pts, float cell, std::vector<uint32_t>& perm,
                   NeighborScratch& scratch);

/// Stable LSD radix sort of 64-bit keys with a 32-bit payload, on the key bits
/// that vary. keys and values have equal length; tmp arrays are scratch.
void radix_sort(std::vector<uint64_t>& keys, std::vector<uint32_t>& values,
                std::vector<uint64_t>& keys_tmp, std::vector<uint32_t>& values_tmp);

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
