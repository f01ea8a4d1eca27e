// Internal (study): finding each pair once (find_pairs(), rivulet/neighbor_study.h) in
// blocks of the points, in parallel, identically for every thread count.
#pragma once

#include <algorithm>
#include <type_traits>
#include <vector>

#include "neighbors/assemble.h"
#include "neighbors/pairs.h"
#include "rivulet/neighbor_study.h"

namespace rivulet::detail {

// Point i's pairs for every i, into out.blocks: points [n b / blocks, n (b + 1) /
// blocks) in block b, in index order, so the pairs and their order depend on the
// points alone. query(i, block, kept) writes point i's pairs from block[kept] on,
// making room with room_for(), and returns the new count. With a BlockState,
// query(i, block, kept, state) also gets a BlockState made afresh for each block.
template <typename BlockState = NoBlockState, typename Query>
void pair_blocks(size_t n, PairList& out, Query query) {
  const size_t blocks = std::clamp<size_t>(n / 512, 1, 256);
  out.blocks.resize(blocks);
#pragma omp parallel for schedule(dynamic, 1)
  for (size_t b = 0; b < blocks; ++b) {
    std::vector<PointPair>& block = out.blocks[b];
    open_block(block);
    size_t kept = 0;
    [[maybe_unused]] BlockState state{};
    for (size_t i = n * b / blocks, e = n * (b + 1) / blocks; i < e; ++i) {
      if constexpr (std::is_same_v<BlockState, NoBlockState>) kept = query(static_cast<uint32_t>(i), block, kept);
      else kept = query(static_cast<uint32_t>(i), block, kept, state);
    }
    block.resize(kept);
  }
}

}  // namespace rivulet::detail
