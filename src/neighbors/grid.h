// Internal: the bins of the sorted searches, a regular grid whose three indices are
// packed into one 64-bit id |0|iz|iy|ix|. Shared by the sorted rows and the bins.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include "rivulet/neighbors.h"

namespace rivulet::detail {

constexpr int kAxisBits = 21;
constexpr uint64_t kAxisMask = (1ull << kAxisBits) - 1;
constexpr int64_t kAxisMax = static_cast<int64_t>(kAxisMask) - 1;  // room for +1 neighbours

struct BinGrid {
  double ox = 0, oy = 0, oz = 0;  // origin: one bin below the lowest point, so index >= 1
  double inv = 1;
  uint32_t axis(double v, double o) const {
    // Clamped to [1, kAxisMax] in double before the cast, so far or non-finite values
    // stay defined (NaN gives 1). There the cast's truncation is the floor, and the
    // function has no branch or call, so that loops over points vectorize.
    double b = (v - o) * inv;
    b = b >= 1.0 ? b : 1.0;
    b = b < static_cast<double>(kAxisMax) ? b : static_cast<double>(kAxisMax);
    return static_cast<uint32_t>(b);
  }
};

inline uint64_t pack(uint64_t hi, uint64_t mid, uint64_t lo) {
  return (hi << (2 * kAxisBits)) | (mid << kAxisBits) | lo;
}

struct Lowest {
  float x, y, z;
};

inline Lowest lowest(PointsView pts) {
  float mx = std::numeric_limits<float>::max(), my = mx, mz = mx;
#pragma omp parallel for reduction(min : mx, my, mz) schedule(static)
  for (size_t i = 0; i < pts.n; ++i) {
    mx = std::min(mx, pts.x[i]);
    my = std::min(my, pts.y[i]);
    mz = std::min(mz, pts.z[i]);
  }
  return {mx, my, mz};
}

// Bins of edge `cell` from one bin (plus `shift` of a bin) below the lowest point.
inline BinGrid make_grid(Lowest m, float cell, double shift) {
  const float mx = m.x, my = m.y, mz = m.z;
  BinGrid g;
  g.inv = 1.0 / cell;
  g.ox = double(mx) - cell * (1.0 + shift);
  g.oy = double(my) - cell * (1.0 + shift);
  g.oz = double(mz) - cell * (1.0 + shift);
  return g;
}

}  // namespace rivulet::detail
