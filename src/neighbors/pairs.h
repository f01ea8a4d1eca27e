// Internal: the storage of a block of pairs, written to its capacity: the staggered
// scans' blocks, and those of the study's pairs each once (pair_blocks() in
// src/study/pair_blocks.h).
#pragma once

#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

namespace rivulet::detail {

// Two point indices, the smaller first: the type of rivulet::PointPair
// (rivulet/neighbor_study.h), named here for the searches below the study.
using PointPair = std::pair<uint32_t, uint32_t>;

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

}  // namespace rivulet::detail
