#include "rivulet/neighbors.h"

#include "neighbors/assemble.h"
#include "neighbors/grid.h"
#include "neighbors/hashgrid.h"
#include "neighbors/octree.h"
#include "neighbors/radix.h"
#include "neighbors/scratch.h"
#include "neighbors/staggered.h"

#include <omp.h>

#include "core/simd.h"  // radix_sort's BMI2 bit gathers and scatters (intrinsics)

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>

namespace rivulet {

namespace {

using detail::BinGrid;
using detail::Lowest;
using detail::kAxisBits;
using detail::kAxisMask;
using detail::lowest;
using detail::make_grid;
using detail::pack;
using detail::SearchScratch;

// Sorts the points by bin id |0|iz|iy|ix|; fills scratch.keys (sorted) and scratch.order.
void sort_by_bin(PointsView pts, float cell, SearchScratch& s) {
  const BinGrid g = make_grid(lowest(pts), cell, 0.0);
  s.keys.resize(pts.n);
  s.order.resize(pts.n);
#pragma omp parallel for schedule(static)
  for (size_t i = 0; i < pts.n; ++i) {
    s.keys[i] = pack(g.axis(pts.z[i], g.oz), g.axis(pts.y[i], g.oy), g.axis(pts.x[i], g.ox));
    s.order[i] = static_cast<uint32_t>(i);
  }
  s.in_order = radix_sort(s.keys, s.order, s.keys_tmp, s.order_tmp);
}

// Pair cut-off: radius + extra_i + extra_j (extra may be null: 0).
inline float cutoff2(float radius, const float* extra, size_t i, size_t j) {
  const float c = extra ? radius + (extra[i] + extra[j]) : radius;
  return c * c;
}

void build_brute(PointsView pts, float radius, const float* extra, NeighborList& out,
                 SearchScratch& s) {
  s.order.resize(pts.n);
  for (size_t i = 0; i < pts.n; ++i) s.order[i] = static_cast<uint32_t>(i);
  detail::assemble(pts.n, s.order, out, [&](size_t i, NeighborRow& row, bool) {
    for (size_t j = 0; j < pts.n; ++j) {
      if (j == i) continue;
      const float dx = pts.x[j] - pts.x[i], dy = pts.y[j] - pts.y[i], dz = pts.z[j] - pts.z[i];
      if (dx * dx + dy * dy + dz * dz < cutoff2(radius, extra, i, j))
        row.push_back(static_cast<uint32_t>(j));
    }
  });
}

// e_cap: the 99th percentile of the skins, but never so small that the wide
// particles would be a large share.
float skin_cap_of(float radius, const float* extra, size_t n) {
  if (!extra || n == 0) return 0;
  float emax = 0;
  for (size_t i = 0; i < n; ++i) emax = std::max(emax, extra[i]);
  // The percentile of all skins, or of an even sample of 65,536 of them.
  constexpr size_t kSample = size_t{1} << 16;
  const size_t m = std::min(n, kSample);
  std::vector<float> sample(m);
  for (size_t k = 0; k < m; ++k) sample[k] = extra[m == n ? k : k * n / m];
  const size_t q = std::min(m - 1, m * 99 / 100);
  std::nth_element(sample.begin(), sample.begin() + static_cast<std::ptrdiff_t>(q), sample.end());
  const float ecap = sample[q];
  return emax <= 1.25f * ecap || emax <= 0.02f * radius ? emax : ecap;  // emax: no split worth it
}

// The exact sorted-list search. The list sorted by |0|iz|iy|ix| keeps the three bins
// (ix-1..ix+1) of one (iy, iz) row contiguous, so the 27-bin neighbourhood of a bin
// is nine contiguous key ranges of the same list. Their starts only move forward as
// the visit walks the list in key order, so each is found by a cursor that advances
// (amortised O(1)) instead of a search.
//
// The bin edge must cover the largest pair cut-off, radius + extra_i + extra_j. A
// few fast particles with a large skin would inflate every bin, so bins are sized
// for the skins of most particles (e_cap) and the particles with a larger skin
// ("wide" ones) are searched separately over as many bins as their cut-off needs;
// each pair they form is then added to both rows, so every row stays exact.
float largest(const float* extra, size_t n) {
  float emax = 0;
  if (extra)
    for (size_t i = 0; i < n; ++i) emax = std::max(emax, extra[i]);
  return emax;
}

// The wide particles of the sorted search (visit positions, ascending, into s.wide):
// their full rows (s.wide_rows), each searched over as many bins as its cut-off needs,
// and for each narrow partner the wide particle to append to the partner's row
// (s.wide_pairs).
void search_wide(const detail::SortedPoints& sorted, size_t n, float radius, float cell, float ecap, float emax,
                 SearchScratch& s) {
  const uint64_t* ck = s.cell_key.data();
  const uint32_t* cs = s.cell_start.data();
  const size_t ncell = s.cell_key.size();
  const float *sx = sorted.x, *sy = sorted.y, *sz = sorted.z, *se = sorted.e;
  s.wide.clear();
  if (ecap < emax)
    for (size_t k = 0; k < n; ++k)
      if (se[k] > ecap) s.wide.push_back(static_cast<uint32_t>(k));
  const size_t nw = s.wide.size();
  s.wide_rows.resize(nw);
  s.wide_pairs.clear();
  if (nw > 0) {
    std::vector<std::vector<std::pair<uint32_t, uint32_t>>> partners(nw);
#pragma omp parallel for schedule(dynamic, 4)
    for (size_t w = 0; w < nw; ++w) {
      const uint32_t k = s.wide[w];
      auto& row = s.wide_rows[w];
      row.clear();
      partners[w].clear();
      const float reach = radius + (se[k] + emax);
      const int64_t R = static_cast<int64_t>(std::ceil(double(reach) / double(cell)));
      const uint64_t key = s.keys[k];
      const int64_t ix = static_cast<int64_t>(key & kAxisMask),
                    iy = static_cast<int64_t>((key >> kAxisBits) & kAxisMask),
                    iz = static_cast<int64_t>(key >> (2 * kAxisBits));
      const int64_t top = static_cast<int64_t>(kAxisMask);
      for (int64_t z = std::max<int64_t>(0, iz - R); z <= std::min(top, iz + R); ++z)
        for (int64_t y = std::max<int64_t>(0, iy - R); y <= std::min(top, iy + R); ++y) {
          const uint64_t lo = pack(z, y, std::max<int64_t>(0, ix - R));
          const uint64_t hi = pack(z, y, std::min(top, ix + R));
          for (size_t c = static_cast<size_t>(std::lower_bound(ck, ck + ncell, lo) - ck);
               c < ncell && ck[c] <= hi; ++c)
            for (uint32_t m = cs[c]; m < cs[c + 1]; ++m) {
              const float dx = sx[m] - sx[k], dy = sy[m] - sy[k], dz = sz[m] - sz[k];
              const float cut = radius + (se[k] + se[m]);
              if (m == k || dx * dx + dy * dy + dz * dz >= cut * cut) continue;
              row.push_back(m);
              if (se[m] <= ecap) partners[w].emplace_back(m, s.order[k]);
            }
        }
      // Visit order is bin order, not index order: sort to match the narrow rows.
      std::sort(row.begin(), row.end());
      for (uint32_t& m : row) m = s.order[m];
    }
    for (const auto& pw : partners) s.wide_pairs.insert(s.wide_pairs.end(), pw.begin(), pw.end());
    // Pairs by narrow visit position, then by wide index: a deterministic order.
    std::sort(s.wide_pairs.begin(), s.wide_pairs.end());
  }
}

// The rows of the sorted search: a narrow particle's from the nine ranges around its
// bin, with the wide particles it is a partner of appended; a wide particle's as
// search_wide() found it.
void assemble_sorted(const detail::SortedPoints& sorted, size_t n, float radius, float ecap, NeighborList& out,
                     SearchScratch& s) {
  const uint64_t* ck = s.cell_key.data();
  const uint32_t* cs = s.cell_start.data();
  const size_t ncell = s.cell_key.size();
  const float *sx = sorted.x, *sy = sorted.y, *sz = sorted.z, *se = sorted.e;
  const size_t nw = s.wide.size();
  // Per visit position k we need the nine ranges of k's bin; they are recomputed only
  // when the bin changes.
  struct Ranges {
    uint64_t key = 0;
    bool valid = false;  // lo/hi hold the ranges of `key` in this build
    int count = 0;
    size_t cursor[9];
    uint32_t lo[9], hi[9];
    size_t wide_at = 0;   // next entry of wide_pairs
    size_t wide_row = 0;  // next entry of wide
  };
  // Key of bin (ix, iy + dy, iz + dz) for row r = 3 (dz + 1) + (dy + 1) of the 3 x 3
  // rows around `key`: pack(iz + dz, iy + dy, ix). No field borrows, since every
  // index is >= 1 and below the field's top, so ix -/+ 1 is base -/+ 1.
  auto row_base = [](uint64_t key, int r) {
    const int dz = r / 3 - 1, dy = r % 3 - 1;
    return key + (uint64_t(int64_t(dz)) << (2 * kAxisBits)) + (uint64_t(int64_t(dy)) << kAxisBits);
  };
  const auto* wp = s.wide_pairs.data();
  const size_t nwp = s.wide_pairs.size();
  detail::assemble<Ranges>(n, s.order, out, [&](size_t k, NeighborRow& row, bool first, Ranges& rg) {
    const uint64_t key = s.keys[k];
    if (first) {
      rg.valid = false;
      // Cursors start at the first bin not below each range, by binary search.
      for (int r = 0; r < 9; ++r)
        rg.cursor[r] = static_cast<size_t>(std::lower_bound(ck, ck + ncell, row_base(key, r) - 1) - ck);
      rg.wide_at = static_cast<size_t>(
          std::lower_bound(wp, wp + nwp, std::pair<uint32_t, uint32_t>(static_cast<uint32_t>(k), 0)) - wp);
      rg.wide_row = static_cast<size_t>(
          std::lower_bound(s.wide.begin(), s.wide.end(), static_cast<uint32_t>(k)) - s.wide.begin());
    }
    if (rg.wide_row < nw && s.wide[rg.wide_row] == k) {
      const auto& wr = s.wide_rows[rg.wide_row++];
      row.insert(row.end(), wr.begin(), wr.end());
      return;
    }
    if (!rg.valid || rg.key != key) {
      rg.key = key;
      rg.valid = true;
      rg.count = 0;
      for (int r = 0; r < 9; ++r) {
        const uint64_t base = row_base(key, r);
        const uint64_t lo = base - 1, hi = base + 1;
        size_t c = rg.cursor[r];
        while (c < ncell && ck[c] < lo) ++c;
        rg.cursor[r] = c;
        if (c == ncell || ck[c] > hi) continue;
        size_t e = c;
        while (e + 1 < ncell && ck[e + 1] <= hi) ++e;
        rg.lo[rg.count] = cs[c];
        rg.hi[rg.count] = cs[e + 1];
        ++rg.count;
      }
    }
    detail::append_within(row, k, rg.lo, rg.hi, rg.count, sx, sy, sz, se, s.order.data(), radius, ecap);
    while (rg.wide_at < nwp && wp[rg.wide_at].first == k) row.push_back(wp[rg.wide_at++].second);
  });
}

void build_sorted(PointsView pts, float radius, const float* extra, NeighborList& out, SearchScratch& s,
                  float skin_cap) {
  const size_t n = pts.n;
  const float emax = largest(extra, n);
  const float ecap = skin_cap >= 0 ? skin_cap : skin_cap_of(radius, extra, n);
  const float cell = sorted_list_cell(radius, ecap);
  sort_by_bin(pts, cell, s);
  const detail::SortedPoints sorted = detail::gather_sorted_cells(pts, extra, s);
  search_wide(sorted, n, radius, cell, ecap, emax, s);
  assemble_sorted(sorted, n, radius, ecap, out, s);
}

// The bits that differ between keys k[1..n) and k[0] (diff), and whether the keys are
// in order already.
struct KeyBits {
  uint64_t diff;
  bool in_order;
};
KeyBits key_bits(const uint64_t* k, size_t n, bool wide) {
  uint64_t diff = 0;
  bool in_order = true;
  const uint64_t k0 = k[0];
#pragma omp parallel for schedule(static) reduction(| : diff) reduction(&& : in_order) if (wide)
  for (size_t i = 1; i < n; ++i) {
    diff |= k[i] ^ k0;
    in_order = in_order && k[i - 1] <= k[i];
  }
  return {diff, in_order};
}

// One pass of the radix sort, on the digit (src_k >> shift) & 0xff, from src into dst
// (the keys alone when `packed`: they carry their values), with count holding 256
// entries per thread.
void radix_pass(const uint64_t* src_k, const uint32_t* src_v, uint64_t* dst_k, uint32_t* dst_v, size_t n, int shift,
                bool packed, bool wide, std::vector<size_t>& count) {
#pragma omp parallel if (wide)
  {
    const size_t threads = static_cast<size_t>(omp_get_num_threads()), t = static_cast<size_t>(omp_get_thread_num());
    const size_t i0 = n * t / threads, i1 = n * (t + 1) / threads;
    size_t* mine = count.data() + 256 * t;
    std::fill(mine, mine + 256, size_t{0});
    for (size_t i = i0; i < i1; ++i) ++mine[(src_k[i] >> shift) & 0xff];
#pragma omp barrier
#pragma omp single
    {
      size_t at = 0;
      for (size_t d = 0; d < 256; ++d)
        for (size_t q = 0; q < threads; ++q) {
          const size_t c = count[256 * q + d];
          count[256 * q + d] = at;
          at += c;
        }
    }
    if (packed) {
      for (size_t i = i0; i < i1; ++i) dst_k[mine[(src_k[i] >> shift) & 0xff]++] = src_k[i];
    } else {
      for (size_t i = i0; i < i1; ++i) {
        const size_t at = mine[(src_k[i] >> shift) & 0xff]++;
        dst_k[at] = src_k[i];
        dst_v[at] = src_v[i];
      }
    }
  }
}

}  // namespace

bool radix_sort(std::vector<uint64_t>& keys, std::vector<uint32_t>& values,
                std::vector<uint64_t>& keys_tmp, std::vector<uint32_t>& values_tmp) {
  const size_t n = keys.size();
  if (n < 2) return true;
  // Large sorts run on all threads: each pass, every thread counts the digits of its
  // slice, and writes its slice after the same digits of the slices before it, so the
  // sort stays stable and its result does not depend on the thread count.
  const bool wide = n >= (size_t{1} << 15);
  uint64_t* k = keys.data();
  // Only the bits that differ between keys need passes; keys in order need none (a
  // stable sort leaves them as they are).
  const KeyBits bits = key_bits(k, n, wide);
  if (bits.in_order) return true;
  uint64_t diff = bits.diff;
  keys_tmp.resize(n);
  values_tmp.resize(n);
#if defined(__BMI2__)
  // The bits that differ, gathered into the low bits (their order kept, so the order of
  // the keys is too): a key of three 21-bit bin indices then takes a pass per 8 bits
  // that vary, not per byte that holds one. The keys get their other bits back after.
  const uint64_t varying = diff, base = k[0] & ~varying;
  const bool compact = std::popcount(varying) < 64;
  if (compact) {
#pragma omp parallel for schedule(static) if (wide)
    for (size_t i = 0; i < n; ++i) k[i] = _pext_u64(k[i], varying);
    diff = (uint64_t{1} << std::popcount(varying)) - 1;
  }
#endif
  // Keys of at most 32 varying bits travel with their values in one word, key << 32 |
  // value, so that a pass moves 8 bytes per entry instead of 12.
  bool packed = false;
#if defined(__BMI2__)
  packed = compact && diff <= 0xFFFFFFFFu;
#endif
  uint32_t* v = values.data();
  if (packed) {
#pragma omp parallel for schedule(static) if (wide)
    for (size_t i = 0; i < n; ++i) k[i] = k[i] << 32 | v[i];
    diff <<= 32;
  }
  std::vector<size_t> count(256 * static_cast<size_t>(wide ? omp_get_max_threads() : 1));
  for (int shift = 0; shift < 64 && (diff >> shift) != 0; shift += 8) {
    if (((diff >> shift) & 0xff) == 0) continue;
    const uint64_t* src_k = keys.data();
    const uint32_t* src_v = values.data();
    uint64_t* dst_k = keys_tmp.data();
    uint32_t* dst_v = values_tmp.data();
    radix_pass(src_k, src_v, dst_k, dst_v, n, shift, packed, wide, count);
    keys.swap(keys_tmp);
    if (!packed) values.swap(values_tmp);
  }
  if (packed) {
    uint64_t* out = keys.data();
    v = values.data();
#pragma omp parallel for schedule(static) if (wide)
    for (size_t i = 0; i < n; ++i) {
      v[i] = static_cast<uint32_t>(out[i]);
      out[i] >>= 32;
    }
  }
#if defined(__BMI2__)
  if (compact) {
    uint64_t* out = keys.data();
#pragma omp parallel for schedule(static) if (wide)
    for (size_t i = 0; i < n; ++i) out[i] = _pdep_u64(out[i], varying) | base;
  }
#endif
  return false;
}

void spatial_order(PointsView pts, float cell, std::vector<uint32_t>& perm,
                   NeighborScratch& scratch) {
  SearchScratch& s = scratch.get();
  sort_by_bin(pts, cell, s);
  perm = s.order;
}

float sorted_skin_cap(float radius, const float* extra, size_t n, NeighborScratch&) {
  return skin_cap_of(radius, extra, n);
}

namespace {

void build_octree(PointsView pts, float radius, const float* extra, NeighborList& out,
                  SearchScratch& s) {
  const size_t n = pts.n;
  float emax = 0;
  if (extra)
    for (size_t i = 0; i < n; ++i) emax = std::max(emax, extra[i]);
  // Leaves of edge >= the largest cut-off: then a query meets at most 27 leaves.
  // The tree is kept and updated while its leaf size still fits.
  Octree& t = s.octree;
  t.fit(pts, radius + 2 * emax);
  s.order.resize(n);
  for (size_t i = 0; i < n; ++i) s.order[i] = static_cast<uint32_t>(i);
  detail::assemble(n, s.order, out, [&](size_t i, NeighborRow& row, bool) {
    t.query(pts, static_cast<uint32_t>(i), radius, extra, emax, row);
  });
}

}  // namespace

const char* neighbor_method_name(NeighborMethod m) {
  switch (m) {
    case NeighborMethod::brute: return "brute";
    case NeighborMethod::sorted: return "sorted";
    case NeighborMethod::staggered: return "staggered";
    case NeighborMethod::octree: return "octree";
    case NeighborMethod::hashgrid: return "hashgrid";
  }
  return "?";
}

bool parse_neighbor_method(const std::string& name, NeighborMethod& m) {
  for (NeighborMethod c : {NeighborMethod::sorted, NeighborMethod::brute, NeighborMethod::staggered,
                           NeighborMethod::octree, NeighborMethod::hashgrid})
    if (name == neighbor_method_name(c)) {
      m = c;
      return true;
    }
  return false;
}

const char* neighbor_method_names() {
  return "\"sorted\", \"brute\", \"staggered\", \"octree\", \"hashgrid\"";
}

void build_neighbors(NeighborMethod method, PointsView pts, float radius, NeighborList& out,
                     NeighborScratch& scratch, const float* extra, float skin_cap) {
  SearchScratch& s = scratch.get();
  out.radius = radius;
  if (pts.n == 0) {
    out.parts.clear();
    out.offset.clear();
    out.count.clear();
    out.part.clear();
    return;
  }
  switch (method) {
    case NeighborMethod::brute:
      build_brute(pts, radius, extra, out, s);
      break;
    case NeighborMethod::sorted:
      build_sorted(pts, radius, extra, out, s, skin_cap);
      break;
    case NeighborMethod::staggered:
      detail::build_staggered(pts, radius, extra, out, s);
      break;
    case NeighborMethod::octree:
      build_octree(pts, radius, extra, out, s);
      break;
    case NeighborMethod::hashgrid:
      detail::build_hashgrid(pts, radius, extra, out, s);
      break;
  }
}

NeighborScratch::NeighborScratch() : s_(std::make_unique<SearchScratch>()) {}
NeighborScratch::~NeighborScratch() = default;
NeighborScratch::NeighborScratch(NeighborScratch&&) noexcept = default;
NeighborScratch& NeighborScratch::operator=(NeighborScratch&&) noexcept = default;

size_t neighbor_list_bytes(const NeighborList& l) {
  auto b = [](const auto& v) { return v.capacity() * sizeof(v[0]); };
  size_t t = b(l.offset) + b(l.count) + b(l.part) + b(l.parts);
  for (const auto& r : l.parts) t += b(r);
  return t;
}

size_t neighbor_scratch_bytes(const NeighborScratch& scratch) {
  const SearchScratch& s = scratch.get();
  auto b = [](const auto& v) { return v.capacity() * sizeof(v[0]); };
  size_t t = b(s.keys) + b(s.keys_tmp) + b(s.order) + b(s.order_tmp) + b(s.sx) + b(s.sy) + b(s.sz) + b(s.se) +
             b(s.cell_key) + b(s.cell_start) + b(s.counts) + b(s.wide) + b(s.wide_pairs) + b(s.hash_key) +
             b(s.hash_cell) + s.octree.bytes();
  for (const auto& r : s.wide_rows) t += b(r);
  for (const auto& r : s.staggered_blocks) t += b(r);
  for (const auto& g : s.staggered_scan) t += b(g.x) + b(g.y) + b(g.z) + b(g.e) + b(g.k0) + b(g.k1);
  for (int k = 0; k < 3; ++k)
    t += b(s.staggered_moved[k]) + b(s.staggered_keys[k]) + b(s.staggered_order[k]) + b(s.staggered_keys_tmp[k]) +
         b(s.staggered_order_tmp[k]);
  return t + b(s.staggered_start);
}

}  // namespace rivulet
