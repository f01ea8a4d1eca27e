// Internal: the search methods that live in their own files.
#pragma once

#include "neighbors/scratch.h"
#include "rivulet/neighbors.h"

namespace rivulet::detail {

/// The compact hashed grid with z-order (hashgrid.cpp).
void build_hashgrid(PointsView pts, float radius, const float* extra, NeighborList& out,
                    SearchScratch& s);

}  // namespace rivulet::detail
