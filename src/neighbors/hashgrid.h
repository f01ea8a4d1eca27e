// Internal: the search methods that live in their own files.
#pragma once

#include "rivulet/neighbors.h"

namespace rivulet::detail {

/// The compact hashed grid with z-order (hashgrid.cpp).
void build_hashgrid(PointsView pts, float radius, const float* extra, NeighborList& out,
                    NeighborScratch& s);

}  // namespace rivulet::detail
