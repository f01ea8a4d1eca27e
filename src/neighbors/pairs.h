// Internal: finding each pair once (find_pairs()) in blocks of the points, in
// parallel, identically for every thread count.
#pragma once

#include <algorithm>
#include <vector>

#include "rivulet/neighbors.h"

namespace rivulet::detail {

// Point i's pairs for every i, into out.blocks: points [n b / blocks, n (b + 1) /
// blocks) in block b, in index order, so the pairs and their order depend on the
// points alone. query(i, buf, kept) writes point i's pairs from buf[kept] on, growing
// buf as it needs, and returns the new count.
template <typename Query>
void pair_blocks(size_t n, PairList& out, Query query) {
  const size_t blocks = std::clamp<size_t>(n / 512, 1, 256);
  out.blocks.resize(blocks);
#pragma omp parallel for schedule(dynamic, 1)
  for (size_t b = 0; b < blocks; ++b) {
    thread_local std::vector<PointPair> buf(1024);  // the block's pairs, then copied once
    size_t kept = 0;
    for (size_t i = n * b / blocks, e = n * (b + 1) / blocks; i < e; ++i) kept = query(static_cast<uint32_t>(i), buf, kept);
    out.blocks[b].assign(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(kept));
  }
}

// Room in buf for `more` pairs after the first `kept`.
inline void room_for(std::vector<PointPair>& buf, size_t kept, size_t more) {
  if (buf.size() < kept + more) buf.resize(2 * (kept + more));
}

}  // namespace rivulet::detail
