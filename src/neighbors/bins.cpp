// The bins of the exact sorted search, kept for the simulation's passes instead of
// rows (NeighborBins in rivulet/neighbors.h).
#include <algorithm>
#include <cmath>

#include "neighbors/grid.h"
#include "rivulet/neighbors.h"

namespace rivulet {

namespace {

using detail::kAxisBits;
using detail::kAxisMask;
using detail::pack;

constexpr uint64_t kWideBit = uint64_t{1} << 63;  // above every packed bin id

constexpr int kSplit = 4;  // bins along x per bin edge: candidates reach kSplit bins either way
constexpr uint32_t kGroup = NeighborBins::kGroup;

// Bin ids of the points, |iy|iz|ix|: bins of edge cell = radius + 2 skin_cap across y
// and z, and cell / kSplit along x (the bins of NeighborBins). y is the slowest axis,
// so that a range of the order is a slab across y, all depths of water together: the
// threads' chunks of the order then meet along one plane. A point whose extra exceeds
// the cap gets kWideBit on top, so the wide points sort after the others.
void bin_keys(PointsView pts, float radius, const float* extra, float skin_cap, std::vector<uint64_t>& keys) {
  const detail::BinGrid g = detail::make_grid(detail::lowest(pts), sorted_list_cell(radius, skin_cap), 0.0);
  detail::BinGrid gx = g;
  gx.inv = g.inv * kSplit;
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
                                       NeighborScratch& s) {
  bin_keys(pts, radius, extra, skin_cap, s.keys);
  s.order.resize(pts.n);
  uint32_t* order = s.order.data();
#pragma omp parallel for schedule(static)
  for (size_t i = 0; i < pts.n; ++i) order[i] = static_cast<uint32_t>(i);
  radix_sort(s.keys, s.order, s.keys_tmp, s.order_tmp);
  return s.order;
}

bool build_bins(PointsView pts, float radius, const float* extra, float skin_cap, NeighborBins& out,
                NeighborScratch& s) {
  const size_t n = pts.n;
  out.radius = radius;
  out.n = 0;
  out.binned = 0;
  out.start.clear();
  out.range.clear();
  out.partner_start.clear();
  out.partners.clear();
  out.wide_start.assign(1, 0);
  out.wide_rows.clear();
  if (n == 0) return true;
  std::vector<uint64_t>& keys = s.keys;
  bin_keys(pts, radius, extra, skin_cap, keys);
  bool in_order = true;
#pragma omp parallel for schedule(static) reduction(&& : in_order)
  for (size_t i = 1; i < n; ++i) in_order = in_order && keys[i - 1] <= keys[i];
  if (!in_order) return false;

  const uint64_t* key = keys.data();
  const size_t binned = static_cast<size_t>(std::lower_bound(key, key + n, kWideBit) - key);
  out.n = n;
  out.binned = binned;

  // Groups: runs of up to eight consecutive points of one (iy, iz) row that span at
  // most two bin edges along x. A group's candidates are, in each of the 3 x 3 rows
  // around it, the bins from kSplit before its first point's to kSplit past its last
  // point's: everything closer than a bin edge across y and z and than cell along x.
  out.start.clear();
  for (size_t k = 0; k < binned; ++k) {
    const bool open = !out.start.empty();
    const size_t f = open ? out.start.back() : 0;
    const bool joins = open && k - f < kGroup && (keys[k] >> kAxisBits) == (keys[f] >> kAxisBits) &&
                       field(keys[k], 0) - field(keys[f], 0) <= 2 * kSplit;
    if (!joins) out.start.push_back(static_cast<uint32_t>(k));
  }
  const size_t ng = out.start.size();
  out.start.push_back(static_cast<uint32_t>(binned));
  const uint32_t* gs = out.start.data();

  // Occupied bins of the grouped points, each key once with its first point. They
  // live in the radix sort's buffers, free once the points are in order.
  std::vector<uint64_t>& bin_key = s.keys_tmp;
  std::vector<uint32_t>& bin_start = s.order_tmp;
  bin_key.clear();
  bin_start.clear();
  for (size_t k = 0; k < binned; ++k)
    if (k == 0 || key[k] != key[k - 1]) {
      bin_key.push_back(key[k]);
      bin_start.push_back(static_cast<uint32_t>(k));
    }
  bin_start.push_back(static_cast<uint32_t>(binned));
  const uint64_t* ck = bin_key.data();
  const uint32_t* cs = bin_start.data();
  const size_t nb = bin_key.size();

  // Nine ranges per group. The groups come in key order, so each range only moves
  // forward: a cursor per range over the bins, placed by binary search at the start
  // of each block of groups.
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

  // Wide points: each searches as many bins as its cut-off needs, among the narrow
  // bins and the wide ones, for its row; its narrow partners get it as a partner.
  const size_t nw = n - binned;
  if (nw > 0) {
    float emax = 0;
    for (size_t k = binned; k < n; ++k) emax = std::max(emax, extra[k]);
    const float cell = sorted_list_cell(radius, skin_cap);
    std::vector<std::vector<uint32_t>> rows(nw);
    std::vector<std::vector<std::pair<uint32_t, uint32_t>>> found(nw);
#pragma omp parallel for schedule(dynamic, 4)
    for (size_t w = 0; w < nw; ++w) {
      const size_t k = binned + w;
      const float reach = radius + (extra[k] + emax);
      const int64_t span = static_cast<int64_t>(std::ceil(double(reach) / double(cell)));
      const uint64_t own = key[k] & ~kWideBit;
      const int64_t ix = field(own, 0), iz = field(own, 1), iy = field(own, 2);
      const int64_t top = static_cast<int64_t>(kAxisMask);
      const int64_t span_x = kSplit * span;
      for (const uint64_t space : {uint64_t{0}, kWideBit})
        for (int64_t y = std::max<int64_t>(0, iy - span); y <= std::min(top, iy + span); ++y)
          for (int64_t z = std::max<int64_t>(0, iz - span); z <= std::min(top, iz + span); ++z) {
            const uint64_t lo = pack(y, z, std::max<int64_t>(0, ix - span_x)) | space;
            const uint64_t hi = pack(y, z, std::min(top, ix + span_x)) | space;
            for (size_t m = static_cast<size_t>(std::lower_bound(key, key + n, lo) - key); m < n && key[m] <= hi;
                 ++m) {
                const float dx = pts.x[m] - pts.x[k], dy = pts.y[m] - pts.y[k], dz = pts.z[m] - pts.z[k];
                const float cut = radius + (extra[k] + extra[m]);
                if (m == k || dx * dx + dy * dy + dz * dz >= cut * cut) continue;
                rows[w].push_back(static_cast<uint32_t>(m));
                if (m < binned) found[w].emplace_back(static_cast<uint32_t>(m), static_cast<uint32_t>(k));
              }
          }
      std::sort(rows[w].begin(), rows[w].end());
    }
    for (size_t w = 0; w < nw; ++w) {
      out.wide_rows.insert(out.wide_rows.end(), rows[w].begin(), rows[w].end());
      out.wide_start.push_back(static_cast<uint32_t>(out.wide_rows.size()));
      out.partners.insert(out.partners.end(), found[w].begin(), found[w].end());
    }
    std::sort(out.partners.begin(), out.partners.end());
  }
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

size_t NeighborBins::bytes() const {
  auto b = [](const auto& v) { return v.capacity() * sizeof(v[0]); };
  return b(start) + b(range) + b(partner_start) + b(partners) + b(wide_start) + b(wide_rows);
}

}  // namespace rivulet
