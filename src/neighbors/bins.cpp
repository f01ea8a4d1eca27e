// The bins of the exact sorted search, kept for the simulation's passes instead of
// rows (NeighborBins in rivulet/neighbors.h).
#include <algorithm>
#include <cmath>
#include <omp.h>

#include "neighbors/grid.h"
#include "neighbors/sift.h"
#include "neighbors/radix.h"
#include "neighbors/scratch.h"
#include "rivulet/neighbors.h"

namespace rivulet {

namespace {

using detail::kAxisBits;
using detail::kAxisMask;
using detail::pack;

constexpr uint64_t kWideBit = uint64_t{1} << 63;  // above every packed bin id

constexpr int kSplit = 4;  // bins along x per bin edge: candidates reach kSplit bins either way
constexpr uint32_t kGroup = NeighborBins::kGroup;

// The grids of the bins' ids: bins of edge cell = radius + 2 skin_cap across y and z,
// from one bin below the lowest point, and cell / kSplit along x.
struct KeyGrids {
  detail::BinGrid yz;  // bins of edge cell, for y and z
  detail::BinGrid x;   // bins of edge cell / kSplit, for x
};
KeyGrids key_grids(PointsView pts, float radius, float skin_cap) {
  KeyGrids k{detail::make_grid(detail::lowest(pts), sorted_list_cell(radius, skin_cap), 0.0), {}};
  k.x = k.yz;
  k.x.inv = k.yz.inv * kSplit;
  return k;
}

// Bin ids of the points, |iy|iz|ix|: bins of edge cell = radius + 2 skin_cap across y
// and z, and cell / kSplit along x (the bins of NeighborBins). y is the slowest axis,
// so that a range of the order is a slab across y, all depths of water together: the
// threads' chunks of the order then meet along one plane. A point whose extra exceeds
// the cap gets kWideBit on top, so the wide points sort after the others.
void bin_keys(PointsView pts, float radius, const float* extra, float skin_cap, std::vector<uint64_t>& keys) {
  const KeyGrids k = key_grids(pts, radius, skin_cap);
  const detail::BinGrid &g = k.yz, &gx = k.x;
  keys.resize(pts.n);
#pragma omp parallel for schedule(static)
  for (size_t i = 0; i < pts.n; ++i) {
    const uint64_t wide = extra && extra[i] > skin_cap ? kWideBit : 0;
    keys[i] = pack(g.axis(pts.y[i], g.oy), g.axis(pts.z[i], g.oz), gx.axis(pts.x[i], gx.ox)) | wide;
  }
}

inline int64_t field(uint64_t key, int k) { return static_cast<int64_t>((key >> (k * kAxisBits)) & kAxisMask); }

// Key of bin (x, iy + dy, iz + dz) for row r = 3 (dy + 1) + (dz + 1) around `key` (rows
// in key order), x clamped to the field. No other field borrows: their indices are >= 1
// and below the top.
inline uint64_t row_key(uint64_t key, int r, int64_t x) {
  const int dy = r / 3 - 1, dz = r % 3 - 1;
  const int64_t cx = std::clamp<int64_t>(x, 0, static_cast<int64_t>(kAxisMask));
  return pack(static_cast<uint64_t>(field(key, 2) + dy), static_cast<uint64_t>(field(key, 1) + dz), static_cast<uint64_t>(cx));
}

}  // namespace

const std::vector<uint32_t>& bin_order(PointsView pts, float radius, const float* extra, float skin_cap,
                                       NeighborScratch& scratch) {
  detail::SearchScratch& s = scratch.get();
  bin_keys(pts, radius, extra, skin_cap, s.keys);
  s.order.resize(pts.n);
  uint32_t* order = s.order.data();
#pragma omp parallel for schedule(static)
  for (size_t i = 0; i < pts.n; ++i) order[i] = static_cast<uint32_t>(i);
  radix_sort(s.keys, s.order, s.keys_tmp, s.order_tmp);
  return s.order;
}

namespace {

// The groups (start) and the occupied bins of the grouped points [0, binned), from
// their sorted keys, in one pass. A group of one row holds up to kGroup points that
// span at most two bin edges along x; its start is appended when it opens (most
// points join the group before them). Bins hold one or two points each, so a branch
// on whether one opens would be a coin toss: each point rewrites the entry of the
// bin it is in, its key and first point, and the count moves on when a bin opens.
// (This one pass takes about as long as two passes, counting then writing, took on
// two threads.)
void groups_and_bins(const uint64_t* key, size_t binned, std::vector<uint32_t>& start, std::vector<uint64_t>& bin_key,
                     std::vector<uint32_t>& bin_start) {
  start.clear();
  // At most one bin per point: the sort's buffers (n entries) have the room, and are
  // not grown past it (the end entry is added once the count is known).
  bin_key.resize(binned);
  bin_start.resize(binned);
  uint64_t* bk = bin_key.data();
  uint32_t* bs = bin_start.data();
  size_t f = 0, nb = 0, first = 0;
  uint64_t fkey = 0, last = 0;
  for (size_t k = 0; k < binned; ++k) {
    const uint64_t kk = key[k];
    const bool joins = k > 0 && k - f < kGroup && (kk >> kAxisBits) == (fkey >> kAxisBits) &&
                       field(kk, 0) - field(fkey, 0) <= 2 * kSplit;
    if (!joins) {
      start.push_back(static_cast<uint32_t>(k));
      f = k;
      fkey = kk;
    }
    const bool opens = k == 0 || kk != last;
    nb += opens;
    first = opens ? k : first;
    bk[nb - 1] = kk;
    bs[nb - 1] = static_cast<uint32_t>(first);
    last = kk;
  }
  start.push_back(static_cast<uint32_t>(binned));
  bin_key.resize(nb);
  bin_start.resize(nb + 1);
  bin_start[nb] = static_cast<uint32_t>(binned);
}

// Nine ranges per group into out.range, of the occupied bins (bin_key, bin_start) of the
// grouped points with the sorted keys `key`. The groups come in key order, so each range
// only moves forward: a cursor per range over the bins, placed by binary search at the
// start of each block of groups.
void group_ranges(const uint64_t* key, const std::vector<uint64_t>& bin_key, const std::vector<uint32_t>& bin_start,
                  NeighborBins& out) {
  const size_t ng = out.start.size() - 1;
  const uint32_t* gs = out.start.data();
  const uint64_t* ck = bin_key.data();
  const uint32_t* cs = bin_start.data();
  const size_t nb = bin_key.size();
  constexpr int R = NeighborBins::kRanges;
  out.range.resize(2 * R * ng);
  uint32_t* rg = out.range.data();
  const size_t block = 256;
  const size_t blocks = (ng + block - 1) / block;
#pragma omp parallel for schedule(static)
  for (size_t b = 0; b < blocks; ++b) {
    const size_t g0 = b * block, g1 = std::min(ng, g0 + block);
    size_t lo_at[R], hi_at[R];
    for (int r = 0; r < R; ++r) {
      const uint64_t k0 = key[gs[g0]];
      lo_at[r] = hi_at[r] =
          static_cast<size_t>(std::lower_bound(ck, ck + nb, row_key(k0, r, field(k0, 0) - kSplit)) - ck);
    }
    for (size_t g = g0; g < g1; ++g) {
      const uint64_t first = key[gs[g]], last = key[gs[g + 1] - 1];
      for (int r = 0; r < R; ++r) {
        const uint64_t lo = row_key(first, r, field(first, 0) - kSplit);
        const uint64_t hi = row_key(first, r, field(last, 0) + kSplit);
        size_t a = lo_at[r];
        while (a < nb && ck[a] < lo) ++a;
        lo_at[r] = a;
        size_t e = std::max(a, hi_at[r]);
        while (e < nb && ck[e] <= hi) ++e;
        hi_at[r] = e;
        rg[2 * (R * g + r)] = cs[a];
        rg[2 * (R * g + r) + 1] = cs[e];
      }
    }
  }
}

// The candidates among the ranges' entries, into out.near_start and out.near: sixteen
// at a time against each of the group's points (detail::within_reach), with each
// pair's own reach (the cut-off alone without skins).
void sift_groups(PointsView pts, float radius, const float* extra, NeighborBins& out) {
  constexpr int R = NeighborBins::kRanges;
  const size_t ng = out.start.size() - 1;
  const uint32_t* gs = out.start.data();
  const uint32_t* rg = out.range.data();
  out.near_start.resize(ng + 1);
  uint32_t* ns = out.near_start.data();
  ns[0] = 0;
#pragma omp parallel for schedule(static)
  for (size_t g = 0; g < ng; ++g) {
    uint32_t masks = 0;
    for (int r = 0; r < R; ++r) masks += (rg[2 * (R * g + r) + 1] - rg[2 * (R * g + r)] + 15) / 16;
    ns[g + 1] = masks;
  }
  for (size_t g = 0; g < ng; ++g) ns[g + 1] += ns[g];
  out.near.resize(ns[ng]);
  uint16_t* near = out.near.data();
#pragma omp parallel for schedule(static)
  for (size_t g = 0; g < ng; ++g) {
    const detail::SiftLanes lanes(pts.x, pts.y, pts.z, extra, gs[g], gs[g + 1] - gs[g]);
    uint32_t at = ns[g];
    for (int r = 0; r < R; ++r)
      for (uint32_t j = rg[2 * (R * g + r)], e = rg[2 * (R * g + r) + 1]; j < e; j += 16)
        near[at++] = static_cast<uint16_t>(detail::within_reach(lanes, pts.x, pts.y, pts.z, extra, radius, j, e - j));
  }
}

// Wide points, those after the first `binned` of the sorted keys `key`: each searches
// the bins its cut-off reaches from where it lies, among the narrow bins (bin_key,
// bin_start) and the wide ones, for its row (out.wide_rows); its narrow partners get
// it as a partner (out.partners).
void wide_rows(PointsView pts, float radius, const float* extra, float skin_cap, const uint64_t* key, size_t binned,
               const std::vector<uint64_t>& bin_key, const std::vector<uint32_t>& bin_start, NeighborBins& out) {
  const size_t n = pts.n;
  const uint64_t* ck = bin_key.data();
  const uint32_t* cs = bin_start.data();
  const size_t nb = bin_key.size();
  const size_t nw = n - binned;
  float emax = 0;
  for (size_t k = binned; k < n; ++k) emax = std::max(emax, extra[k]);
  // The grids of bin_keys(): a point closer than `reach` lies in the bins between
  // those of the point's coordinates -/+ reach (the bin index does not decrease
  // with the coordinate). The reach is widened by a relative 1e-5, far above the
  // rounding of the float distance test.
  const KeyGrids grids = key_grids(pts, radius, skin_cap);
  const detail::BinGrid &g = grids.yz, &gx = grids.x;
  // Each thread takes a run of the wide points and lays their rows one after another
  // in buffers of its own; the runs are joined in order after.
  struct alignas(64) Part {
    std::vector<uint32_t> rows, ends;
    std::vector<std::pair<uint32_t, uint32_t>> found;
  };
  const int threads = nw >= 64 ? omp_get_max_threads() : 1;
  std::vector<Part> parts(static_cast<size_t>(threads));
#pragma omp parallel num_threads(threads)
  {
    const size_t t = static_cast<size_t>(omp_get_thread_num()), team = static_cast<size_t>(omp_get_num_threads());
    Part& part = parts[t];
    for (size_t w = nw * t / team; w < nw * (t + 1) / team; ++w) {
      const size_t k = binned + w;
      const double reach = double(radius + (extra[k] + emax)) * (1.0 + 1e-5);
      const double x = pts.x[k], y = pts.y[k], z = pts.z[k];
      const uint64_t x0 = gx.axis(x - reach, gx.ox), x1 = gx.axis(x + reach, gx.ox);
      const uint64_t y0 = g.axis(y - reach, g.oy), y1 = g.axis(y + reach, g.oy);
      const uint64_t z0 = g.axis(z - reach, g.oz), z1 = g.axis(z + reach, g.oz);
      const size_t row_start = part.rows.size();
      auto test = [&](size_t m0, size_t m1) {
        for (size_t m = m0; m < m1; ++m) {
          const float dx = pts.x[m] - pts.x[k], dy = pts.y[m] - pts.y[k], dz = pts.z[m] - pts.z[k];
          const float cut = radius + (extra[k] + extra[m]);
          if (m == k || dx * dx + dy * dy + dz * dz >= cut * cut) continue;
          part.rows.push_back(static_cast<uint32_t>(m));
          if (m < binned) part.found.emplace_back(static_cast<uint32_t>(m), static_cast<uint32_t>(k));
        }
      };
      // Each row of bins: the narrow points of its bins (found in the short list of
      // occupied bins), then the wide points of its bins.
      for (uint64_t by = y0; by <= y1; ++by)
        for (uint64_t bz = z0; bz <= z1; ++bz) {
          const uint64_t lo = pack(by, bz, x0), hi = pack(by, bz, x1);
          const size_t a = static_cast<size_t>(std::lower_bound(ck, ck + nb, lo) - ck);
          size_t e = a;
          while (e < nb && ck[e] <= hi) ++e;
          test(cs[a], cs[e]);
          size_t m = static_cast<size_t>(std::lower_bound(key + binned, key + n, lo | kWideBit) - key);
          const size_t m0 = m;
          while (m < n && key[m] <= (hi | kWideBit)) ++m;
          test(m0, m);
        }
      std::sort(part.rows.begin() + static_cast<std::ptrdiff_t>(row_start), part.rows.end());
      part.ends.push_back(static_cast<uint32_t>(part.rows.size()));
    }
  }
  for (const Part& part : parts) {
    const uint32_t base = static_cast<uint32_t>(out.wide_rows.size());
    out.wide_rows.insert(out.wide_rows.end(), part.rows.begin(), part.rows.end());
    for (uint32_t e : part.ends) out.wide_start.push_back(base + e);
    out.partners.insert(out.partners.end(), part.found.begin(), part.found.end());
  }
  std::sort(out.partners.begin(), out.partners.end());
}

// build_bins() with the points' keys in the scratch already (sorted) or not.
bool build_bins_from(PointsView pts, float radius, const float* extra, float skin_cap, NeighborBins& out,
                     detail::SearchScratch& s, bool sorted) {
  const size_t n = pts.n;
  out.radius = radius;
  out.n = 0;
  out.binned = 0;
  out.start.clear();
  out.range.clear();
  out.near_start.clear();
  out.near.clear();
  out.partner_start.clear();
  out.partners.clear();
  out.wide_start.assign(1, 0);
  out.wide_rows.clear();
  if (n == 0) return true;
  std::vector<uint64_t>& keys = s.keys;
  if (!sorted) {
    bin_keys(pts, radius, extra, skin_cap, keys);
    bool in_order = true;
#pragma omp parallel for schedule(static) reduction(&& : in_order)
    for (size_t i = 1; i < n; ++i) in_order = in_order && keys[i - 1] <= keys[i];
    if (!in_order) return false;
  }

  const uint64_t* key = keys.data();
  const size_t binned = static_cast<size_t>(std::lower_bound(key, key + n, kWideBit) - key);
  out.n = n;
  out.binned = binned;

  // Groups: runs of up to eight consecutive points of one (iy, iz) row that span at
  // most two bin edges along x. A group's candidates are, in each of the 3 x 3 rows
  // around it, the bins from kSplit before its first point's to kSplit past its last
  // point's: everything closer than a bin edge across y and z and than cell along x.
  // The occupied bins of the grouped points, each key once with its first point, live
  // in the radix sort's buffers, free once the points are in order.
  std::vector<uint64_t>& bin_key = s.keys_tmp;
  std::vector<uint32_t>& bin_start = s.order_tmp;
  groups_and_bins(key, binned, out.start, bin_key, bin_start);
  const size_t ng = out.start.size() - 1;
  group_ranges(key, bin_key, bin_start, out);
  sift_groups(pts, radius, extra, out);
  if (n > binned) wide_rows(pts, radius, extra, skin_cap, key, binned, bin_key, bin_start, out);
  // Where each group's partners start: the partners are sorted by their narrow point.
  out.partner_start.resize(ng + 1);
  size_t at = 0;
  for (size_t c = 0; c <= ng; ++c) {
    const uint32_t first = out.start[c];
    while (at < out.partners.size() && out.partners[at].first < first) ++at;
    out.partner_start[c] = static_cast<uint32_t>(at);
  }
  return true;
}

}  // namespace

bool build_bins(PointsView pts, float radius, const float* extra, float skin_cap, NeighborBins& out,
                NeighborScratch& scratch) {
  return build_bins_from(pts, radius, extra, skin_cap, out, scratch.get(), false);
}

bool build_bins_sorted(PointsView pts, float radius, const float* extra, float skin_cap, NeighborBins& out,
                       NeighborScratch& scratch) {
  detail::SearchScratch& s = scratch.get();
  // The sort's keys are those of the points only if it sorted as many.
  return build_bins_from(pts, radius, extra, skin_cap, out, s, s.keys.size() == pts.n);
}

size_t NeighborBins::bytes() const {
  auto b = [](const auto& v) { return v.capacity() * sizeof(v[0]); };
  return b(start) + b(range) + b(near_start) + b(near) + b(partner_start) + b(partners) + b(wide_start) + b(wide_rows);
}

}  // namespace rivulet
