// The compact hashed uniform grid with z-order (Ihmsen et al. 2011, the approach of
// CompactNSearch): today's reference for the neighbour search.
#include <algorithm>
#include <cmath>
#include <limits>

#include "neighbors/assemble.h"
#include "neighbors/hashgrid.h"
#include "neighbors/radix.h"
#include "neighbors/scratch.h"

namespace rivulet::detail {

namespace {

// Spreads the low 21 bits of v to every third bit.
inline uint64_t spread3(uint64_t v) {
  v &= 0x1fffff;
  v = (v | (v << 32)) & 0x1f00000000ffffull;
  v = (v | (v << 16)) & 0x1f0000ff0000ffull;
  v = (v | (v << 8)) & 0x100f00f00f00f00full;
  v = (v | (v << 4)) & 0x10c30c30c30c30c3ull;
  v = (v | (v << 2)) & 0x1249249249249249ull;
  return v;
}

inline uint64_t morton(uint32_t x, uint32_t y, uint32_t z) {
  return spread3(x) | (spread3(y) << 1) | (spread3(z) << 2);
}

inline size_t hash_slot(uint64_t key, size_t mask) {
  return static_cast<size_t>((key * 0x9e3779b97f4a7c15ull) >> 17) & mask;
}

constexpr uint64_t kEmpty = ~0ull;
constexpr uint32_t kTop = (1u << 21) - 2;  // largest cell coordinate (room for +1)

// The hash table of the compact cell list (s.cell_key), in s.hash_key and s.hash_cell:
// open addressing, at most half full. Returns the mask of its slots.
size_t hash_cells(SearchScratch& s) {
  const size_t ncell = s.cell_key.size();
  size_t cap = 16;
  while (cap < 2 * ncell) cap *= 2;
  const size_t mask = cap - 1;
  s.hash_key.assign(cap, kEmpty);
  s.hash_cell.resize(cap);
  for (size_t c = 0; c < ncell; ++c) {
    size_t h = hash_slot(s.cell_key[c], mask);
    while (s.hash_key[h] != kEmpty) h = (h + 1) & mask;
    s.hash_key[h] = s.cell_key[c];
    s.hash_cell[h] = static_cast<uint32_t>(c);
  }
  return mask;
}

// The rows from the 27 cells around each point's, found in the hash table (slot mask
// `mask`) once per cell; coord(v, o) is a cell coordinate, from the origin (ox, oy, oz).
template <typename Coord>
void assemble_cells(const SortedPoints& sorted, size_t n, float radius, Coord coord, double ox, double oy, double oz,
                    size_t mask, NeighborList& out, SearchScratch& s) {
  const uint64_t* hk = s.hash_key.data();
  const uint32_t* hc = s.hash_cell.data();
  const uint32_t* cs = s.cell_start.data();
  auto find = [&](uint64_t key) -> int64_t {
    for (size_t h = hash_slot(key, mask);; h = (h + 1) & mask) {
      if (hk[h] == key) return hc[h];
      if (hk[h] == kEmpty) return -1;
    }
  };
  const float *sx = sorted.x, *sy = sorted.y, *sz = sorted.z, *se = sorted.e;
  struct Cells {
    uint64_t key = 0;
    bool valid = false;
    int count = 0;
    uint32_t lo[27], hi[27];
  };
  assemble<Cells>(n, s.order, out, [&](size_t k, NeighborRow& row, bool first, Cells& cc) {
    if (first) cc.valid = false;
    if (!cc.valid || cc.key != s.keys[k]) {
      // The 27 cells around this one, looked up in the hash table once per cell.
      cc.key = s.keys[k];
      cc.valid = true;
      cc.count = 0;
      const uint32_t x = coord(sx[k], ox), y = coord(sy[k], oy), z = coord(sz[k], oz);
      for (uint32_t dz = 0; dz < 3; ++dz)
        for (uint32_t dy = 0; dy < 3; ++dy)
          for (uint32_t dx = 0; dx < 3; ++dx) {
            const int64_t c = find(morton(x + dx - 1, y + dy - 1, z + dz - 1));
            if (c < 0) continue;
            cc.lo[cc.count] = cs[c];
            cc.hi[cc.count] = cs[c + 1];
            ++cc.count;
          }
    }
    // Every skin is at most emax, so no candidate is left to a wide search.
    append_within(row, k, cc.lo, cc.hi, cc.count, sx, sy, sz, se, s.order.data(), radius,
                  std::numeric_limits<float>::infinity());
  });
}

}  // namespace

void build_hashgrid(PointsView pts, float radius, const float* extra, NeighborList& out,
                    SearchScratch& s) {
  const size_t n = pts.n;
  float emax = 0;
  if (extra)
    for (size_t i = 0; i < n; ++i) emax = std::max(emax, extra[i]);
  const float cell = radius + 2 * emax;
  const double inv = 1.0 / cell;
  float mx = std::numeric_limits<float>::max(), my = mx, mz = mx;
#pragma omp parallel for reduction(min : mx, my, mz) schedule(static)
  for (size_t i = 0; i < n; ++i) {
    mx = std::min(mx, pts.x[i]);
    my = std::min(my, pts.y[i]);
    mz = std::min(mz, pts.z[i]);
  }
  // Cell coordinates start at 1 (one cell below the lowest point), so that the cells
  // around any cell have coordinates >= 0; far or non-finite values are clamped.
  const double ox = double(mx) - cell, oy = double(my) - cell, oz = double(mz) - cell;
  auto coord = [inv](float v, double o) {
    const double b = std::floor((v - o) * inv);
    if (!(b >= 1.0)) return 1u;
    return static_cast<uint32_t>(std::min(b, double(kTop)));
  };
  // z-order: the points sorted by the Morton code of their cell, and their
  // coordinates copied in that order, so that the search walks memory along space.
  s.keys.resize(n);
  s.order.resize(n);
#pragma omp parallel for schedule(static)
  for (size_t i = 0; i < n; ++i) {
    s.keys[i] = morton(coord(pts.x[i], ox), coord(pts.y[i], oy), coord(pts.z[i], oz));
    s.order[i] = static_cast<uint32_t>(i);
  }
  s.in_order = radix_sort(s.keys, s.order, s.keys_tmp, s.order_tmp);
  // The compact cell list (one entry per occupied cell), then its hash table.
  const detail::SortedPoints sorted = detail::gather_sorted_cells(pts, extra, s);
  const size_t mask = hash_cells(s);
  assemble_cells(sorted, n, radius, coord, ox, oy, oz, mask, out, s);
}

}  // namespace rivulet::detail
