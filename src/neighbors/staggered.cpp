// The paper's three staggered lists (Kipfer & Westermann, Section 3.1): the sorts of
// the lists and their left scans (NeighborMethod::staggered, and the study's pairs and
// recall in src/study/pairs.cpp).
#include "neighbors/staggered.h"

#include <omp.h>

#include "core/simd.h"  // the staggered scans' and merges' AVX-512 kernels (intrinsics)

#include <algorithm>
#include <atomic>
#include <bit>
#include <thread>
#include <type_traits>

#include "neighbors/assemble.h"
#include "neighbors/grid.h"
#include "neighbors/pairs.h"
#include "neighbors/radix.h"
#include "neighbors/scratch.h"

namespace rivulet::detail {

namespace {

// Where each block starts in their pairs taken in block order (`start`, ending with
// the total), and the total.
size_t block_starts(const std::vector<std::vector<PointPair>>& blocks, std::vector<size_t>& start) {
  const size_t nb = blocks.size();
  start.resize(nb + 1);
  start[0] = 0;
  for (size_t b = 0; b < nb; ++b) start[b + 1] = start[b] + blocks[b].size();
  return start[nb];
}

// A short wait in a spin loop.
inline void pause_briefly() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#else
  std::this_thread::yield();
#endif
}

// Gathers points [from, to) of the list `order` into a scan block's buffers: the
// coordinates, the skins with E, the keys of the earlier lists for list L (keys3: every
// point's key in each list, list after list).
template <int L, bool E>
void gather_scan_points(SearchScratch::ScanBuffers& g, PointsView pts, const float* extra, const uint64_t* keys3,
                        size_t n, const uint32_t* order, size_t from, size_t to) {
  const size_t m = to - from;
  g.x.resize(m);
  g.y.resize(m);
  g.z.resize(m);
  if (E) g.e.resize(m);
  if (L > 0) g.k0.resize(m);
  if (L > 1) g.k1.resize(m);
  float *const gx = g.x.data(), *const gy = g.y.data(), *const gz = g.z.data(), *const ge = g.e.data();
  uint64_t *const g0 = g.k0.data(), *const g1 = g.k1.data();
  const uint32_t* const ord = order + from;
  for (size_t t = 0; t < m; ++t) {
    const uint32_t a = ord[t];
    gx[t] = pts.x[a];
    gy[t] = pts.y[a];
    gz[t] = pts.z[a];
    if constexpr (E) ge[t] = extra[a];
    if constexpr (L > 0) g0[t] = keys3[a];
    if constexpr (L > 1) g1[t] = keys3[n + a];
  }
}

// What keep_unchanged() leaves: the count of entries kept at the front of the list, and
// whether few enough points moved for a merge (else the list is sorted anew).
struct Kept {
  size_t count;
  bool few;
};

// The list's entries whose key is unchanged are in order among themselves: the list
// was sorted by (key, index), and their keys are the same. They are moved to the
// front of the list, in place (entry p goes to kept <= p); the others go to `moved`,
// until more than most_moved would.
Kept keep_unchanged(const uint64_t* keys, size_t n, std::vector<uint64_t>& sorted, std::vector<uint32_t>& order,
                    std::vector<std::pair<uint64_t, uint32_t>>& moved, size_t most_moved) {
  moved.clear();
  size_t kept = 0;
  bool few = true;
  size_t p = 0;
#if defined(__AVX512F__) && defined(__AVX512VL__)
  // Eight entries at a time (indices below 2^31, as the gather takes them): their
  // keys gathered and compared, the unchanged ones compressed to the front. A
  // chunk's stores reach at most its own end, which it has read already.
  if (n < (size_t{1} << 31)) {
    const __m256i limit = _mm256_set1_epi32(static_cast<int>(n));
    uint64_t* const sk = sorted.data();
    uint32_t* const so = order.data();
    for (; p + 8 <= n; p += 8) {
      const __m256i idx = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(so + p));
      if (_mm256_cmpge_epu32_mask(idx, limit)) {  // (an index past n: sorted anew below)
        few = false;
        break;
      }
      const __m512i key = _mm512_mask_i32gather_epi64(_mm512_setzero_si512(), 0xFF, idx, keys, 8);
      const __mmask8 same = _mm512_cmpeq_epu64_mask(key, _mm512_loadu_si512(sk + p));
      if (same != 0xFF) {
        if (moved.size() + static_cast<size_t>(8 - std::popcount(static_cast<unsigned>(same))) > most_moved) {
          few = false;
          break;
        }
        alignas(32) uint32_t lane_idx[8];
        _mm256_store_si256(reinterpret_cast<__m256i*>(lane_idx), idx);
        for (unsigned m = static_cast<uint8_t>(~same); m; m &= m - 1) {
          const uint32_t i = lane_idx[std::countr_zero(m)];
          moved.emplace_back(keys[i], i);
        }
      }
      _mm512_storeu_si512(sk + kept, _mm512_maskz_compress_epi64(same, key));
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(so + kept), _mm256_maskz_compress_epi32(same, idx));
      kept += static_cast<size_t>(std::popcount(static_cast<unsigned>(same)));
    }
  }
#endif
  for (; few && p < n; ++p) {
    const uint32_t i = order[p];
    // (An index past n: not a list this function left; sorted anew.)
    if (i >= n || (keys[i] != sorted[p] && moved.size() >= most_moved)) {
      few = false;
      break;
    }
    if (keys[i] == sorted[p]) {
      sorted[kept] = keys[i];
      order[kept++] = i;
    } else {
      moved.emplace_back(keys[i], i);
    }
  }
  return {kept, few};
}

// The moved entries (sorted) merged into the kept ones, sorted/order [0, kept), by
// (key, index), the stable sort's order, from the back: the moved ones from the
// largest down, each after the kept ones below it, which move up by the count of
// moved ones still to place as one block (a gallop then a binary search finds where
// the block starts). Once no moved one is left, the kept ones are where they belong.
void merge_moved(std::vector<uint64_t>& sorted, std::vector<uint32_t>& order,
                 const std::vector<std::pair<uint64_t, uint32_t>>& moved, size_t kept) {
  auto below = [&](size_t e, const std::pair<uint64_t, uint32_t>& m) {  // kept entry e before m
    return sorted[e] < m.first || (sorted[e] == m.first && order[e] < m.second);
  };
  size_t a = kept;
  for (size_t b = moved.size(); b > 0; --b) {
    const std::pair<uint64_t, uint32_t>& m = moved[b - 1];
    // The kept entries [lo, a) come after m: lo is the first of [0, a) not below it.
    size_t hi = a, step = 1;
    while (hi >= step && !below(hi - step, m)) {
      hi -= step;
      step *= 2;
    }
    size_t lo = hi >= step ? hi - step + 1 : 0;  // below(lo - 1, m) holds, or lo is 0
    while (lo < hi) {
      const size_t mid = lo + (hi - lo) / 2;
      if (below(mid, m)) lo = mid + 1;
      else hi = mid;
    }
    std::copy_backward(sorted.begin() + lo, sorted.begin() + a, sorted.begin() + (a + b));
    std::copy_backward(order.begin() + lo, order.begin() + a, order.begin() + (a + b));
    sorted[lo + b - 1] = m.first;
    order[lo + b - 1] = m.second;
    a = lo;
  }
}

// One staggered list: keys (n, per point) sorted with their point indices into
// sorted/order, ties in index order. The last build's list (sorted/order, when it
// has n entries) is the start: where few points changed bin since, the points whose
// key is the same keep their order, and only the others are sorted and merged in.
// Either way the result is the one stable sort of the keys.
void sort_list(const uint64_t* keys, size_t n, std::vector<uint64_t>& sorted, std::vector<uint32_t>& order,
               std::vector<uint64_t>& keys_tmp, std::vector<uint32_t>& order_tmp,
               std::vector<std::pair<uint64_t, uint32_t>>& moved) {
  // Past this share of points moved, a whole radix sort is the quicker: below it the
  // merge was, near it the radix sort, though against an earlier, slower merge (the
  // share is if anything low).
  const size_t most_moved = n / 16;
  if (sorted.size() == n && order.size() == n && n > 0) {
    const Kept kept = keep_unchanged(keys, n, sorted, order, moved, most_moved);
    if (kept.few) {
      std::sort(moved.begin(), moved.end());
      merge_moved(sorted, order, moved, kept.count);
      return;
    }
  }
  sorted.assign(keys, keys + n);
  order.resize(n);
  for (size_t i = 0; i < n; ++i) order[i] = static_cast<uint32_t>(i);
  radix_sort(sorted, order, keys_tmp, order_tmp);
}

// What the sorts and the block scans of one staggered_scan() share: the points, the
// lists' keys, grids and sorts (in the scratch), and where the blocks' pairs go.
struct ScanJob {
  PointsView pts;
  const float* extra;
  float radius;
  size_t n;
  size_t blocks;    // blocks per list
  uint64_t* keys3;  // keys3[list * n + i]: point i's key in list `list`
  BinGrid grids[3];
  std::vector<std::vector<PointPair>>& blocks_out;
  SearchScratch& s;
};

// List L's keys: axis L varies fastest in them, so a left scan walks along it.
template <int L>
void list_keys(const ScanJob& job) {
  const BinGrid g = job.grids[L];
  uint64_t* const k3 = job.keys3 + L * job.n;
  const float *const x = job.pts.x, *const y = job.pts.y, *const z = job.pts.z;
  const size_t count = job.n;  // (a local: the keys' stores could alias the job's n)
  for (size_t i = 0; i < count; ++i) {
    const uint64_t ix = g.axis(x[i], g.ox), iy = g.axis(y[i], g.oy), iz = g.axis(z[i], g.oz);
    k3[i] = L == 0 ? pack(iz, iy, ix) : L == 1 ? pack(iz, ix, iy) : pack(iy, ix, iz);
  }
}

// One list's keys and sort, on one thread, with its own buffers (in the scratch, so
// that they count in its bytes).
void sort_one(const ScanJob& job, int list) {
  if (list == 0) list_keys<0>(job);
  if (list == 1) list_keys<1>(job);
  if (list == 2) list_keys<2>(job);
  SearchScratch& s = job.s;
  sort_list(job.keys3 + list * job.n, job.n, s.staggered_keys[list], s.staggered_order[list],
            s.staggered_keys_tmp[list], s.staggered_order_tmp[list], s.staggered_moved[list]);
}

// The points a block's left scans read, gathered in the list's order (point t of the
// list is entry t - o of the arrays), and the list's order itself.
struct Gathered {
  const float *x, *y, *z, *e;
  const uint64_t *k0, *k1;
  const uint32_t* ord;
  size_t o;
};

// The left scan of point q of list L over the candidates [lo, q): its pairs closer
// than the cut-off and found by no earlier list are written to `to` from `kept` on
// (which has room for q - lo + 8 more), the count of those an earlier list found
// added to `dup`. Returns the new count.
template <int L, bool E>
__attribute__((always_inline)) inline size_t scan_point(const Gathered p, size_t lo, size_t q, float cut0,
                                                        PointPair* to, size_t kept, size_t& dup) {
  const float *const px = p.x, *const py = p.y, *const pz = p.z, *const pe = p.e;
  const uint64_t *const pk0 = p.k0, *const pk1 = p.k1;
  const uint32_t* const ord = p.ord;
  const size_t o = p.o;
  const float xq = px[q - o], yq = py[q - o], zq = pz[q - o];
  // (Skins and earlier keys only where the gathers wrote them.)
  const float eq = E ? pe[q - o] : 0.0f;
  const uint64_t k0 = L > 0 ? pk0[q - o] : 0, k1 = L > 1 ? pk1[q - o] : 0;
  const uint32_t a = ord[q];
#if defined(__AVX512F__) && defined(__AVX512VL__)
  // Eight candidates at a time, in memory order, as the scalar loop below takes
  // them: a chunk's pairs are compressed into lane order. The pairs are stored
  // whether or not there are any: a branch on it is a coin toss.
  const __m256 vxq = _mm256_set1_ps(xq), vyq = _mm256_set1_ps(yq), vzq = _mm256_set1_ps(zq);
  const __m256 veq = _mm256_set1_ps(eq), vr = _mm256_set1_ps(cut0);
  const __m512i vk0 = _mm512_set1_epi64(static_cast<long long>(k0 + 1));
  const __m512i vk1 = _mm512_set1_epi64(static_cast<long long>(k1 + 1));
  const __m256i va = _mm256_set1_epi32(static_cast<int>(a));
  const __m512i two = _mm512_set1_epi64(2);
  for (size_t base = lo; base < q; base += 8) {
    const uint32_t c = static_cast<uint32_t>(std::min<size_t>(8, q - base));
    const __mmask8 lanes = static_cast<__mmask8>((1u << c) - 1u);
    const __m256 dx = _mm256_sub_ps(vxq, _mm256_maskz_loadu_ps(lanes, px + (base - o)));
    const __m256 dy = _mm256_sub_ps(vyq, _mm256_maskz_loadu_ps(lanes, py + (base - o)));
    const __m256 dz = _mm256_sub_ps(vzq, _mm256_maskz_loadu_ps(lanes, pz + (base - o)));
    __m256 cut = vr;
    if constexpr (E) cut = _mm256_add_ps(vr, _mm256_add_ps(veq, _mm256_maskz_loadu_ps(lanes, pe + (base - o))));
    // (dx^2 + dy^2) + dz^2 without fused steps, as the scalar test rounds it.
    const __m256 d2 = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy)), _mm256_mul_ps(dz, dz));
    // !(d2 >= cut^2), as the scalar test: true for NaN.
    const __mmask8 in = _mm256_mask_cmp_ps_mask(lanes, d2, _mm256_mul_ps(cut, cut), _CMP_NGE_UQ);
    // Found by an earlier list: the keys there differ by at most one, that is
    // k - k_l + 1 <= 2 unsigned.
    __mmask8 seen = 0;
    if constexpr (L > 0)
      seen = _mm512_mask_cmple_epu64_mask(in, _mm512_sub_epi64(vk0, _mm512_maskz_loadu_epi64(lanes, pk0 + (base - o))), two);
    if constexpr (L > 1)
      seen |= _mm512_mask_cmple_epu64_mask(in, _mm512_sub_epi64(vk1, _mm512_maskz_loadu_epi64(lanes, pk1 + (base - o))), two);
    const __mmask8 keep = in & static_cast<__mmask8>(~seen);
    dup += static_cast<size_t>(std::popcount(static_cast<unsigned>(seen)));
    const __m256i b = _mm256_maskz_loadu_epi32(lanes, ord + base);
    // (The masked forms: GCC 12 warns on the unmasked ones' undefined sources.)
    const __m512i pair = _mm512_or_si512(_mm512_maskz_cvtepu32_epi64(0xFF, _mm256_min_epu32(va, b)),
                                         _mm512_maskz_slli_epi64(0xFF, _mm512_maskz_cvtepu32_epi64(0xFF, _mm256_max_epu32(va, b)), 32));
    // Compressed in a register and stored whole (the buffer has room for eight
    // more): a compressing store to memory is slow on some CPUs.
    _mm512_storeu_si512(to + kept, _mm512_maskz_compress_epi64(keep, pair));
    kept += static_cast<size_t>(std::popcount(static_cast<unsigned>(keep)));
  }
#else
  // Found by an earlier list: the keys there differ by at most one.
  auto near = [](uint64_t ka, uint64_t kb) { return (ka > kb ? ka - kb : kb - ka) <= 1; };
  for (size_t l = lo; l < q; ++l) {
    const float dx = xq - px[l - o], dy = yq - py[l - o], dz = zq - pz[l - o];
    float cut = cut0;
    if constexpr (E) cut = cut0 + (eq + pe[l - o]);
    const bool in = !(dx * dx + dy * dy + dz * dz >= cut * cut);
    bool seen = false;
    if constexpr (L > 0) seen = near(k0, pk0[l - o]);
    if constexpr (L > 1) seen |= near(k1, pk1[l - o]);
    const uint32_t b = ord[l];
    to[kept] = {std::min(a, b), std::max(a, b)};
    kept += in & !seen;
    dup += in & seen;
  }
#endif
  return kept;
}

// A block's scan, for list L and with skins or without (E) known to the compiler:
// list 0 checks no earlier list, and the cut-off is one number without skins. Returns
// the count of pairs an earlier list found.
template <int L, bool E>
size_t scan_block(const ScanJob& job, size_t blk) {
  const uint64_t* const keys = job.s.staggered_keys[L].data();
  const uint32_t* const order = job.s.staggered_order[L].data();
  std::vector<PointPair>* const found = job.blocks_out.data() + L * job.blocks;
  // The block's pairs go straight into its storage (detail::open_block), every
  // candidate written and kept when it is a pair: whether it is, is a coin toss.
  std::vector<PointPair>& buf = found[blk];
  detail::open_block(buf);
  size_t kept = 0, dup = 0;
  const size_t q0 = job.n * blk / job.blocks, q1 = job.n * (blk + 1) / job.blocks;
  // The left scan of q reaches back to the first point whose key is at most one
  // below its own (the same bin, or the one before along the list's axis): as q
  // moves right that point only moves right too.
  size_t lo = q0;
  while (lo > 0 && keys[lo - 1] + 2 > keys[q0]) --lo;
  // The scans read the points in the list's order: the coordinates, skins and keys
  // in the earlier lists of the block's points and of those its scans reach back
  // to are gathered into that order first, by the thread that scans them, so the
  // scan walks memory forward instead of jumping through the permutation. (Point
  // t of the list is entry t - o of the gathered arrays.)
  const size_t o = lo;
  SearchScratch::ScanBuffers& g = job.s.staggered_scan[static_cast<size_t>(omp_get_thread_num())];
  gather_scan_points<L, E>(g, job.pts, job.extra, job.keys3, job.n, order, o, q1);
  // (Everything the loop reads in locals: the vector stores in scan_point() may alias
  // any memory, the job's fields included, which would then be read again.)
  const Gathered p{g.x.data(), g.y.data(), g.z.data(), g.e.data(), g.k0.data(), g.k1.data(), order, o};
  const uint64_t* const key = keys;
  const float cut0 = job.radius;
  PointPair* to = buf.data();
  size_t room = buf.size();
  for (size_t q = q0; q < q1; ++q) {
    while (key[lo] + 2 <= key[q]) ++lo;
    if (room < kept + (q - lo) + 8) {
      detail::room_for(buf, kept, (q - lo) + 8);
      to = buf.data();
      room = buf.size();
    }
    kept = scan_point<L, E>(p, lo, q, cut0, to, kept, dup);
  }
  buf.resize(kept);
  return dup;
}

template <int L>
size_t scan_with(const ScanJob& job, size_t blk) {
  return job.extra ? scan_block<L, true>(job, blk) : scan_block<L, false>(job, blk);
}

// The three sorts and then the scans of every list, in one loop: a thread that has
// sorted a list goes on to scan while the others still sort. A block of list L waits
// until the lists up to L are sorted (its scan reads the keys of the earlier lists);
// a list not yet taken by a thread is sorted by the one that waits for it, so the
// loop finishes whatever order the threads take its items in. Returns the count of
// pairs a later list found again.
size_t sort_and_scan(const ScanJob& job) {
  SearchScratch& s = job.s;
  const size_t blocks = job.blocks;
  std::atomic<bool> taken[3], done[3];
  for (int l = 0; l < 3; ++l) {
    taken[l].store(false, std::memory_order_relaxed);
    done[l].store(false, std::memory_order_relaxed);
  }
  auto sort_if_untaken = [&](int list) {
    if (taken[list].exchange(true, std::memory_order_acq_rel)) return;
    sort_one(job, list);
    done[list].store(true, std::memory_order_release);
  };
  size_t dup = 0;
  if (s.staggered_scan.size() < static_cast<size_t>(omp_get_max_threads()))
    s.staggered_scan.resize(static_cast<size_t>(omp_get_max_threads()));
#pragma omp parallel for schedule(dynamic, 1) reduction(+ : dup)
  for (size_t item = 0; item < 3 + 3 * blocks; ++item) {
    if (item < 3) {
      sort_if_untaken(static_cast<int>(item));
      continue;
    }
    const int list = static_cast<int>((item - 3) / blocks);
    const size_t blk = (item - 3) % blocks;
    for (int l = 0; l <= list; ++l) {
      sort_if_untaken(l);
      while (!done[l].load(std::memory_order_acquire)) pause_briefly();
    }
    dup += list == 0   ? scan_with<0>(job, blk)
           : list == 1 ? scan_with<1>(job, blk)
                       : scan_with<2>(job, blk);
  }
  return dup;
}

// The blocks' pairs joined in order into `pairs`, each copied to its place in parallel.
void join_blocks(const std::vector<std::vector<PointPair>>& blocks_out, std::vector<PointPair>& pairs,
                 std::vector<size_t>& starts) {
  pairs.resize(block_starts(blocks_out, starts));
  const size_t nb = blocks_out.size();
  const std::vector<size_t>& start = starts;
#pragma omp parallel for schedule(static)
  for (size_t b = 0; b < nb; ++b)
    std::copy(blocks_out[b].begin(), blocks_out[b].end(), pairs.begin() + static_cast<std::ptrdiff_t>(start[b]));
}

}  // namespace

// The paper's three staggered lists. A pair is reported by the first list whose
// left scan reaches it: list k reaches (a, b) exactly when their keys in grid k differ
// by at most one (same bins on the two slower axes, adjacent or equal along axis k),
// so a later list skips a pair an earlier one found by comparing keys, with no set
// of found pairs. That has the effect of the paper's marking bit: each pair once.
// The pairs stay in `blocks`, blocks per list (list-major); with `join` they are also
// joined, in that order, into res.pairs.
void staggered_scan(PointsView pts, float cell, float radius, const float* extra, StaggeredScan& res,
                    std::vector<std::vector<PointPair>>& blocks_out, SearchScratch& s, bool join) {
  const size_t n = pts.n;
  res.pairs.clear();
  res.found_per_list[0] = res.found_per_list[1] = res.found_per_list[2] = 0;
  res.duplicates = 0;
  // keys3[list * n + i]: point i's key in list `list`; each list is sorted on a copy.
  std::vector<uint64_t>& keys3 = s.cell_key;
  keys3.resize(3 * n);
  const Lowest low = lowest(pts);
  // Left scans in blocks of the sorted list; each block's pairs in its own storage,
  // taken in block order, so the result is the same for any thread count. Blocks of
  // about 2,048 points: each block gathers again the points its first scans reach back
  // to, and finer blocks were slower, on one thread and on two.
  const size_t blocks = std::clamp<size_t>(n / 2048, 1, 256);
  blocks_out.resize(3 * blocks);
  const ScanJob job{pts,
                    extra,
                    radius,
                    n,
                    blocks,
                    keys3.data(),
                    {make_grid(low, cell, 0.0), make_grid(low, cell, 1 / 3.0), make_grid(low, cell, 2 / 3.0)},
                    blocks_out,
                    s};
  res.duplicates = sort_and_scan(job);
  for (int list = 0; list < 3; ++list)
    for (size_t blk = 0; blk < blocks; ++blk) res.found_per_list[list] += blocks_out[list * blocks + blk].size();
  if (join) join_blocks(blocks_out, res.pairs, s.staggered_start);
}

void build_staggered(PointsView pts, float radius, const float* extra, NeighborList& out,
                     SearchScratch& s) {
  const size_t n = pts.n;
  float emax = 0;
  if (extra)
    for (size_t i = 0; i < n; ++i) emax = std::max(emax, extra[i]);
  StaggeredScan res;
  staggered_scan(pts, radius + 2 * emax, radius, extra, res, s.staggered_blocks, s, false);
  // Rows from the pairs, in the order the scans found them, one part with the rows one
  // after the other in the first list's order: near points have near rows, so the
  // pairs write to memory close by. The scans' blocks are split into a run of
  // consecutive blocks per thread: each run counts its pairs per point, and a point's
  // entries from run r start after those of the runs before it, so every entry lands
  // where one pass in order would put it, whatever the number of runs. A run per
  // 2^19 pairs at most: the runs write rows that share cache lines, and below that
  // one run was the quicker (on larger sets the two were level).
  const std::vector<std::pair<uint32_t, uint32_t>>* const blocks = s.staggered_blocks.data();
  const size_t np = block_starts(s.staggered_blocks, s.staggered_start);
  const std::vector<size_t>& start = s.staggered_start;
  const int runs = std::max(1, std::min(omp_get_max_threads(), static_cast<int>(np >> 19) + 1));
  s.counts.resize(static_cast<size_t>(runs) * n);
  out.parts.resize(1);
  out.offset.resize(n);
  out.count.resize(n);
  out.part.assign(n, 0);
  auto& index = out.parts[0];
  uint32_t* const counts = s.counts.data();
  // Run r takes the blocks from the first whose pairs start at r / runs of them.
  auto first_block = [&](int r) {
    return static_cast<size_t>(std::lower_bound(start.begin(), start.end() - 1, np * r / runs) - start.begin());
  };
#pragma omp parallel num_threads(runs)
  {
#pragma omp for schedule(static)
    for (int r = 0; r < runs; ++r) {
      uint32_t* const c = counts + static_cast<size_t>(r) * n;
      std::fill(c, c + n, 0u);
      for (size_t k = first_block(r), e = first_block(r + 1); k < e; ++k)
        for (const auto& [a, b] : blocks[k]) {
          ++c[a];
          ++c[b];
        }
    }
#pragma omp single
    {
      uint32_t at = 0;
      for (const uint32_t i : s.staggered_order[0]) {
        out.offset[i] = at;
        for (int r = 0; r < runs; ++r) {
          const uint32_t c = counts[static_cast<size_t>(r) * n + i];
          counts[static_cast<size_t>(r) * n + i] = at;  // where run r's entries of i start
          at += c;
        }
        out.count[i] = at - out.offset[i];
      }
      detail::grow_to(index, at);
    }
#pragma omp for schedule(static)
    for (int r = 0; r < runs; ++r) {
      uint32_t* const c = counts + static_cast<size_t>(r) * n;
      uint32_t* const to = index.data();
      for (size_t k = first_block(r), e = first_block(r + 1); k < e; ++k)
        for (const auto& [a, b] : blocks[k]) {
          to[c[a]++] = b;
          to[c[b]++] = a;
        }
    }
  }
}

}  // namespace rivulet::detail
