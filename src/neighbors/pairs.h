// Internal: finding each pair once (find_pairs()) in blocks of the points, in
// parallel, identically for every thread count.
#pragma once

#include <algorithm>
#include <type_traits>
#include <vector>

#include "rivulet/neighbors.h"

namespace rivulet::detail {

// A block's pairs are written straight into its own storage, each candidate whether or
// not it is a pair, and kept when it is. The storage is used to its capacity between
// builds: open_block() sizes it so (only what the last build left unused is zeroed),
// room_for() grows it by an eighth when `more` pairs after the first `kept` would not
// fit, and the block ends with resize(kept).
inline void open_block(std::vector<PointPair>& block) { block.resize(block.capacity()); }
inline void room_for(std::vector<PointPair>& block, size_t kept, size_t more) {
  const size_t need = kept + more;
  if (block.size() >= need) return;
  block.reserve(need + need / 8 + 64);
  block.resize(block.capacity());
}

// Point i's pairs for every i, into out.blocks: points [n b / blocks, n (b + 1) /
// blocks) in block b, in index order, so the pairs and their order depend on the
// points alone. query(i, block, kept) writes point i's pairs from block[kept] on,
// making room with room_for(), and returns the new count. With a BlockState,
// query(i, block, kept, state) also gets a BlockState made afresh for each block.
struct NoPairState {};
template <typename BlockState = NoPairState, typename Query>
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
      if constexpr (std::is_same_v<BlockState, NoPairState>) kept = query(static_cast<uint32_t>(i), block, kept);
      else kept = query(static_cast<uint32_t>(i), block, kept, state);
    }
    block.resize(kept);
  }
}

}  // namespace rivulet::detail
