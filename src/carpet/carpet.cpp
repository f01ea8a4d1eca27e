#include "rivulet/carpet.h"

#include "core/simd.h"

#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <numeric>
#include <omp.h>
#include <ostream>
#include <sstream>
#include <type_traits>
#include <unordered_map>

#include "carpet/wet_cells.h"
#include "rivulet/archive.h"

namespace rivulet {

namespace {

// The nearest integer to w (|w| < 2^23), halves away from zero, inline and without
// branches, so that the loops over particles vectorize (std::lround is a library call
// that costs more than the rest of a particle's push). A float within an ulp of a half
// may round either way.
inline int nearest(float w) { return static_cast<int>(w + std::copysign(0.5f, w)); }

// The cells beside cell b of a k x k leaf (cell b is vertex (b % k, b / k) from the
// leaf's corner), as bits.
constexpr uint32_t leaf_near(int k, int b) {
  const int i = b % k, j = b / k;
  return (i > 0 ? 1u << (b - 1) : 0u) | (i + 1 < k ? 1u << (b + 1) : 0u) | (j > 0 ? 1u << (b - k) : 0u) |
         (j + 1 < k ? 1u << (b + k) : 0u);
}

// Each particle's nearest vertex (i, j), packed as j << 16 | i, and its top there, z
// plus the cap of its sphere over the vertex; 0xFFFFFFFE for a particle of a radius of
// a spacing or more (it reaches past its nearest vertex), 0xFFFFFFFF off the carpet of
// nq x nq quads. A loop without branches, so that it vectorizes.
void nearest_vertices(const float* __restrict px, const float* __restrict py, const float* __restrict pz,
                      const float* __restrict pr, size_t n, float x0, float y0, float sp, int nq,
                      uint32_t* __restrict ij, float* __restrict top) {
  const float inv = 1.0f / sp, hi = static_cast<float>(nq) + 0.5f;
  for (size_t q = 0; q < n; ++q) {
    const float u = (px[q] - x0) * inv, w = (py[q] - y0) * inv;
    const bool in = (u > -0.5f) & (w > -0.5f) & (u < hi) & (w < hi);
    const uint32_t at = static_cast<uint32_t>(nearest(in ? w : 0.0f)) << 16 | static_cast<uint32_t>(nearest(in ? u : 0.0f));
    ij[q] = in ? (pr[q] * inv >= 1.0f ? 0xFFFFFFFEu : at) : 0xFFFFFFFFu;
  }
  // (Two loops: one of them both would not vectorize.) Off the carpet, or wide, the
  // top is not used.
  for (size_t q = 0; q < n; ++q) {
    const int ci = static_cast<int>(ij[q] & 0xFFFFu), cj = static_cast<int>(ij[q] >> 16);
    const float dx = (x0 + ci * sp) - px[q], dy = (y0 + cj * sp) - py[q], r = pr[q];
    const float d2 = dx * dx + dy * dy;
    top[q] = pz[q] + std::sqrt(std::max(r * r - d2, 0.0f));
  }
}

// A supported vertex at z over terrain t is a drop: no supported neighbour; a spike
// standing more than `lift` (two spacings) above every supported neighbour, the highest
// of which is at `top` (a particle flying over the water's surface); or spray, more
// than `lift` above the terrain with fewer than five of its eight neighbours supported
// (a few particles in flight, not a body of water, whose edge has five).
// For one vertex (int, float: a bool) or eight (Int8, Float8: a mask).
template <class I, class F>
inline auto is_drop(I supported, F top, F z, F t, float lift) {
  return (supported == 0) | ((supported < 5) & (z > t + lift)) | !(top + lift >= z);
}

// Vertex v joins the active carpet: its bit in its tile's mask (the small mask array,
// not the flags, is what a push reads), its tile into `joined` if new. Nearly every
// vertex a push reaches is in it already.
inline void join_active(uint64_t* tile_mask, uint8_t* active, std::vector<uint32_t>& joined, size_t tile,
                        uint64_t bit, size_t v) {
  const uint64_t bits = tile_mask[tile];
  if (bits & bit) [[likely]]
    return;
  active[v] = 1;
  if (!bits) joined.push_back(static_cast<uint32_t>(tile));
  tile_mask[tile] = bits | bit;
}

// Eight lanes, from the simd layer.
using simd::Byte8;
using simd::Float8;
using simd::Int8;
using simd::lane_bits;
using simd::load8;
using simd::store8;
constexpr Int8 lanes8 = simd::kLaneIndex8;
// -1 in lane l where bit l of a tile row's mask is set.
inline Int8 row_lanes(uint32_t row) { return (((Int8{} + static_cast<int>(row)) >> lanes8) & 1) != 0; }
// -1 where the vertex carries this update's mark, pushed (even) or held (odd).
inline Int8 supported8(const uint8_t* marks, uint8_t pushed) {
  Byte8 b;
  std::memcpy(&b, marks, sizeof b);
  return __builtin_convertvector((b - pushed) < 2, Int8);
}

// Unsupported carpet at h, falling at vz, after dt: it falls under gravity g until it is
// `below` under its terrain t, and there goes to `lo`, the floor under all terrain; a
// drop's carpet goes there at once. For one vertex (float, bool) or eight (Float8, Int8).
template <class F, class M>
inline F fall(F h, F& vz, F t, M was_drop, float g, float dt, float below, float lo) {
  vz += g * dt;
  const F next = was_drop ? F{} + lo : h - vz * dt;
  return next > t - below ? next : F{} + lo;
}

}  // namespace

Carpet::Carpet(const Heightfield& terrain, const CarpetSettings& s) : s_(s) {
  if (!(s.spacing > 0) || !std::isfinite(s.spacing))
    throw UserError("carpet.spacing", "expected a vertex spacing > 0 (m)");
  if (!(s.gravity >= 0) || !(s.below >= 0)) throw UserError("carpet", "expected gravity >= 0 and below >= 0");
  if (s.leaf < 1 || s.leaf > 4) throw UserError("carpet.leaf", "expected 1 to 4 vertices per leaf side");
  const double ex = terrain.x1() - terrain.x0(), ey = terrain.y1() - terrain.y0();
  const double need = std::ceil(std::max(ex, ey) / s.spacing);
  if (need > 4096) throw UserError("carpet.spacing", "the carpet would need more than 4096 x 4096 quads; use a larger spacing");
  nq_ = 1;
  while (nq_ < need) nq_ *= 2;
  levels_ = 1;
  while ((1 << (levels_ - 1)) < nq_) ++levels_;
  // Tiles of 8 x 8 vertices, the nodes of level 3 (smaller for a carpet of fewer quads).
  tile_log_ = std::min(3, levels_ - 1);
  tile_ = 1 << tile_log_;
  nt_ = (nq_ + 1 + tile_ - 1) / tile_;
  x0_ = static_cast<float>(terrain.x0());
  y0_ = static_cast<float>(terrain.y0());
  const size_t nv = static_cast<size_t>(nq_ + 1) * (nq_ + 1);
  h_.assign(nv, 0.0f);
  vz_.assign(nv, 0.0f);
  uv_.assign(2 * nv, 0.0f);
  support_.assign(nv, 0);
  cls_.assign(nv, CarpetClass::none);
  in_active_.assign(nv, 0);
  tile_mask_.assign(static_cast<size_t>(nt_) * nt_, 0);
  if (s.leaf > 1) {
    const int k = s.leaf;
    fill_table_.resize(size_t(1) << (k * k));
    for (uint32_t m = 0; m < fill_table_.size(); ++m) fill_table_[m] = static_cast<uint16_t>(leaf_fill(k, m));
    leaves_ = (nq_ + 1 + k - 1) / k;
    leaf_mask_.assign(static_cast<size_t>(leaves_) * leaves_, 0);
  }
  hmax_.resize(levels_);
  tmin_.resize(levels_);
  stamp_.resize(levels_);
  tmax_.resize(levels_);
  for (int l = tile_log_; l < levels_; ++l) {
    const size_t side = static_cast<size_t>(nq_ >> l);
    hmax_[l].assign(side * side, 0.0f);
    tmin_[l].assign(side * side, 0.0f);
    tmax_[l].assign(side * side, 0.0f);
    stamp_[l].assign(side * side, 0);
  }
  // Initially under the terrain everywhere: each vertex starts where its fall stops.
  set_terrain(terrain);
}

void Carpet::set_terrain(const Heightfield& terrain) {
  const int nv = nq_ + 1;
  t_.resize(static_cast<size_t>(nv) * nv);
  for (int j = 0; j < nv; ++j)
    for (int i = 0; i < nv; ++i) t_[idx(i, j)] = terrain.height(vertex_x(i), vertex_y(j));
  // The tiles' nodes: the lowest and highest terrain of their (B + 1)^2 vertices; above,
  // the lowest and highest of the four children.
  const int lb = tile_log_, B = tile_, side0 = nq_ >> lb;
  for (int nj = 0; nj < side0; ++nj)
    for (int ni = 0; ni < side0; ++ni) {
      float lo = std::numeric_limits<float>::max(), hi = -lo;
      for (int j = nj * B; j <= nj * B + B; ++j)
        for (int i = ni * B; i <= ni * B + B; ++i) {
          lo = std::min(lo, t_[idx(i, j)]);
          hi = std::max(hi, t_[idx(i, j)]);
        }
      tmin_[lb][static_cast<size_t>(nj) * side0 + ni] = lo;
      tmax_[lb][static_cast<size_t>(nj) * side0 + ni] = hi;
    }
  for (int l = lb + 1; l < levels_; ++l) {
    const int side = nq_ >> l, below = side * 2;
    for (int j = 0; j < side; ++j)
      for (int i = 0; i < side; ++i) {
        const auto& c = tmin_[l - 1];
        const auto& x = tmax_[l - 1];
        const size_t a = static_cast<size_t>(2 * j) * below + 2 * i;
        tmin_[l][static_cast<size_t>(j) * side + i] = std::min({c[a], c[a + 1], c[a + below], c[a + below + 1]});
        tmax_[l][static_cast<size_t>(j) * side + i] = std::max({x[a], x[a + 1], x[a + below], x[a + below + 1]});
      }
  }
  // Carpet at rest (not active) lies flat under all of the terrain, as the paper's
  // carpet starts, so that every node without water is pruned at once; active
  // carpet keeps its height and falls from there.
  float lo = std::numeric_limits<float>::max();
  for (float v : t_) lo = std::min(lo, v);
  floor_ = lo - s_.below - 1.0f;
  for (size_t v = 0; v < h_.size(); ++v)
    if (!in_active_[v]) h_[v] = floor_;
  pull();
}

CarpetSettings carpet_settings(const Model& m) {
  CarpetSettings cs;
  const float s = m.output.carpet_spacing > 0 ? m.output.carpet_spacing : 2.0f * m.max_radius;
  cs.spacing = s > 0 ? s : 1.0f;
  cs.leaf = m.output.carpet_leaf;
  return cs;
}

uint32_t Carpet::leaf_fill(int k, uint32_t mask) {
  uint32_t fill = 0;
  for (int b = 0; b < k * k; ++b)
    if (!(mask >> b & 1u) && std::popcount(mask & leaf_near(k, b)) >= 2) fill |= 1u << b;
  return fill;
}

namespace {

// Row r of a tile's mask of active vertices (tiles of B x B), bit i for vertex i of the row.
inline uint32_t tile_row(uint64_t bits, int r, int B) {
  return static_cast<uint32_t>(bits >> (r * B)) & ((1u << B) - 1);
}
// Vertex (i, j) of a carpet of nv1 vertices a row.
inline size_t vertex_at(int nv1, int i, int j) { return static_cast<size_t>(j) * nv1 + i; }

constexpr uint32_t kWide = 0xFFFFFFFEu;  // a particle's nearest vertex: it reaches past it
constexpr float kNone = -std::numeric_limits<float>::max();

// The carpet's vertex arrays as plain pointers, and this update's marks: what the passes
// over the active carpet read, copied into locals of each pass (see Carpet::Update).
struct Vertices {
  float* H;
  float* VZ;
  const float* T;
  float* UV;  // velocity: x then y of each vertex, side by side
  uint8_t* SUP;
  uint8_t* ACT;
  uint64_t* TM;
  CarpetClass* CLS;
  int nv1;
  // This update's marks of the pushed vertices and of those their leaf holds up: a
  // vertex is supported when it carries one of them. Other marks are stale, from the
  // update before, and the fall clears them (every unsupported active vertex falls), so
  // none survives the 127 updates after which the marks come round again.
  uint8_t mark_pushed, mark_held;
};

// The highest supported carpet of a tile, of its first column, of its first row and at
// its first vertex: the node over the tile holds all of it, the nodes to the left,
// below and diagonally below hold those.
struct TileTops {
  float all = kNone, col = kNone, row = kNone, corner = kNone;
};

// 2a for a tile of 8 x 8 vertices inside the carpet, row by row: eight vertices and
// their neighbours at once.
__attribute__((always_inline)) inline void classify_rows8(const Vertices& c, float lift, int i0, int j0t,
                                                          uint64_t tile_bits, TileTops& tops) {
  constexpr int B = 8;
  float* const H = c.H;
  float* const VZ = c.VZ;
  const float* const T = c.T;
  const uint8_t* const SUP = c.SUP;
  CarpetClass* const CLS = c.CLS;
  const uint8_t mark_pushed = c.mark_pushed;
  const std::ptrdiff_t n1 = c.nv1;  // the eight neighbours of a vertex inside the carpet
  const std::ptrdiff_t around[8] = {-n1 - 1, -n1, -n1 + 1, -1, 1, n1 - 1, n1, n1 + 1};
  for (int r = 0; r < B; ++r) {
    const uint32_t row = tile_row(tile_bits, r, B);
    if (!row) continue;
    const size_t v0 = vertex_at(c.nv1, i0, j0t + r);
    const Int8 s = supported8(SUP + v0, mark_pushed) & row_lanes(row);  // -1: supported and active
    const uint32_t srow = lane_bits(s);
    if (!srow) continue;
    Int8 supported{};
    Float8 top = Float8{} + kNone;  // the highest supported neighbour
    for (std::ptrdiff_t o : around) {
      const Int8 su = supported8(SUP + v0 + o, mark_pushed);
      const Float8 hu = load8(H + v0 + o);
      supported -= su;  // su is -1 where supported
      top = (su != 0) & (hu > top) ? hu : top;
    }
    const Float8 z = load8(H + v0);
    const Int8 drop = is_drop(supported, top, z, load8(T + v0), lift);
    // The classes and the stopped fall of the supported lanes; the other lanes
    // are written back as they were.
    const Byte8 sb = __builtin_convertvector(s, Byte8);
    static_assert((static_cast<int>(CarpetClass::drop) | static_cast<int>(CarpetClass::water)) ==
                  static_cast<int>(CarpetClass::drop));
    const Byte8 cs = (__builtin_convertvector(drop != 0, Byte8) & static_cast<uint8_t>(CarpetClass::drop)) |
                     static_cast<uint8_t>(CarpetClass::water);
    Byte8 cls;
    std::memcpy(&cls, CLS + v0, sizeof cls);
    cls = (cls & ~sb) | (cs & sb);
    std::memcpy(CLS + v0, &cls, sizeof cls);
    store8(VZ + v0, s ? Float8{} : load8(VZ + v0));
    const Float8 zs = s ? z : Float8{} + kNone;
    float row_top = kNone;
    for (int l = 0; l < 8; ++l) row_top = std::max(row_top, zs[l]);
    tops.all = std::max(tops.all, row_top);
    tops.col = std::max(tops.col, zs[0]);
    if (r == 0) {
      tops.row = std::max(tops.row, row_top);
      tops.corner = zs[0];
    }
  }
}

// 2a for any other tile of B x B vertices (2^lb = B), vertex by vertex.
__attribute__((always_inline)) inline void classify_vertices(const Vertices& c, int B, int lb, float lift, int i0,
                                                             int j0t, uint64_t tile_bits, TileTops& tops) {
  float* const H = c.H;
  float* const VZ = c.VZ;
  const float* const T = c.T;
  const uint8_t* const SUP = c.SUP;
  CarpetClass* const CLS = c.CLS;
  const uint8_t mark_pushed = c.mark_pushed;
  const int nv1 = c.nv1;
  auto supported_at = [&](size_t u) { return static_cast<uint8_t>(SUP[u] - mark_pushed) < 2; };
  for (uint64_t bits = tile_bits; bits; bits &= bits - 1) {
    const int bit = std::countr_zero(bits);
    const int i = i0 + (bit & (B - 1)), j = j0t + (bit >> lb);
    const size_t v = vertex_at(nv1, i, j);
    if (!supported_at(v)) continue;
    // Its supported neighbours, without branches: water's edges make them
    // unpredictable.
    int supported = 0;
    float top = kNone;  // the highest supported neighbour
    for (int b = std::max(j - 1, 0); b <= std::min(j + 1, nv1 - 1); ++b)
      for (int a2 = std::max(i - 1, 0); a2 <= std::min(i + 1, nv1 - 1); ++a2) {
        const size_t u = vertex_at(nv1, a2, b);
        const bool su = u != v && supported_at(u);
        supported += su;
        top = std::max(top, su ? H[u] : kNone);
      }
    const bool drop = is_drop(supported, top, H[v], T[v], lift);
    CLS[v] = drop ? CarpetClass::drop : CarpetClass::water;
    VZ[v] = 0.0f;  // its fall stops
    const float z = H[v];
    tops.all = std::max(tops.all, z);
    tops.col = i == i0 ? std::max(tops.col, z) : tops.col;
    tops.row = j == j0t ? std::max(tops.row, z) : tops.row;
    tops.corner = i == i0 && j == j0t ? z : tops.corner;
  }
}

// What unsupported carpet falls by: gravity g over dt, to rest `below` under its
// terrain, there at the floor lo.
struct FallBy {
  float g, dt, below, lo;
};

// 2b for row r (`row`: its active vertices) of a tile of 8 x 8 vertices, at vertex v0,
// eight vertices at once; the supported and the inactive ones are written back
// unchanged. Counts the row's active vertices into `active`, lists those that come to
// rest in `rest` and returns them (bit i for vertex i of the row).
__attribute__((always_inline)) inline uint32_t fall_row8(const Vertices& c, const FallBy& f, size_t v0, uint32_t row,
                                                         size_t& active, std::vector<uint32_t>& rest_list) {
  float* const H = c.H;
  float* const VZ = c.VZ;
  const float* const T = c.T;
  uint8_t* const SUP = c.SUP;
  uint8_t* const ACT = c.ACT;
  CarpetClass* const CLS = c.CLS;
  const Int8 falling = row_lanes(row) & ~supported8(SUP + v0, c.mark_pushed);
  const uint32_t frow = lane_bits(falling);
  active += std::popcount(row & ~frow);
  if (!frow) return 0;
  Byte8 marks, cls;
  std::memcpy(&marks, SUP + v0, sizeof marks);
  std::memcpy(&cls, CLS + v0, sizeof cls);
  const Float8 h = load8(H + v0), t = load8(T + v0), vz0 = load8(VZ + v0);
  Float8 vz = vz0;
  const Int8 was_drop = __builtin_convertvector(cls == static_cast<uint8_t>(CarpetClass::drop), Int8);
  const Float8 hf = fall(h, vz, t, was_drop, f.g, f.dt, f.below, f.lo);
  const Int8 rests = falling & !(hf > f.lo);
  store8(H + v0, falling ? hf : h);
  store8(VZ + v0, rests ? Float8{} : falling ? vz : vz0);  // at rest, no fall
  const Byte8 fb = __builtin_convertvector(falling, Byte8), rb = __builtin_convertvector(rests, Byte8);
  const Byte8 border = __builtin_convertvector(hf > t, Byte8) & static_cast<uint8_t>(CarpetClass::border);
  cls = (cls & ~fb) | (border & fb);
  std::memcpy(CLS + v0, &cls, sizeof cls);
  marks &= ~fb;  // stale marks cleared
  std::memcpy(SUP + v0, &marks, sizeof marks);
  Byte8 act;
  std::memcpy(&act, ACT + v0, sizeof act);
  act &= ~rb;
  std::memcpy(ACT + v0, &act, sizeof act);
  const uint32_t rest = lane_bits(rests);
  active += std::popcount(frow & ~rest);
  for (uint32_t b = rest; b; b &= b - 1) rest_list.push_back(static_cast<uint32_t>(v0 + std::countr_zero(b)));
  return rest;
}

// The lines a push of the particle with nearest vertex `ahead` reads, asked for when
// that vertex is in the stripe's rows [j0, j0 + span) of `stride` vertices.
__attribute__((always_inline)) inline void prefetch_push(const float* h, const uint8_t* sup, const float* uv,
                                                         uint32_t ahead, int stride, int j0, uint32_t span) {
  if ((ahead >> 16) - static_cast<uint32_t>(j0) < span) {
    const size_t u = static_cast<size_t>(ahead >> 16) * stride + (ahead & 0xFFFFu);
    __builtin_prefetch(h + u, 1);
    __builtin_prefetch(sup + u, 1);
    __builtin_prefetch(uv + 2 * u, 1);
  }
}

// A particle at (x, y, z) of radius r over a spacing reaches the vertices within it
// around its nearest: push(i, j, top) for those of rows [j0, j1) of the carpet (nv1
// vertices a row from (x0, y0), sp apart); rows outside the stripe are left to their
// thread.
template <class Push>
__attribute__((always_inline)) inline void push_wide(float x, float y, float z, float r, float x0, float y0, float sp,
                                                     float inv, int nv1, int j0, int j1, Push&& push) {
  const int ci = nearest((x - x0) * inv), cj = nearest((y - y0) * inv);
  const int reach = static_cast<int>(std::floor(r * inv));
  const int ja = std::max(cj - reach, j0), jb = std::min(cj + reach, j1 - 1);
  for (int j = ja; j <= jb; ++j)
    for (int i = std::max(ci - reach, 0); i <= std::min(ci + reach, nv1 - 1); ++i) {
      const float dx = (x0 + i * sp) - x, dy = (y0 + j * sp) - y;
      const float d2 = dx * dx + dy * dy;
      if ((i != ci || j != cj) && d2 >= r * r) continue;
      push(i, j, z + std::sqrt(std::max(r * r - d2, 0.0f)));
    }
}

}  // namespace

// The values an update's phases share: the arrays as plain pointers and the constants,
// taken from the members once. Each phase copies what its loops read into locals of its
// own: a byte store to the flags may alias any member, or anything read through a
// reference, and would make the compiler load it again after each.
struct Carpet::Update {
  Vertices c;
  const float *PX, *PY, *PZ, *PR, *PVX, *PVY;
  uint16_t* MASK;
  const uint16_t* FILL;
  uint32_t* PIJ;  // per particle, its nearest vertex, packed
  float* PTOP;    // per particle, its top there
  size_t np;
  int k, B, lb, side0, nt, nqs, leaves;
  float lo, below, g, sp, x0, y0, inv, lift, dt;
};

void Carpet::update(const Particles& p, float dt) {
  if (nq_ == 0) return;
  ++clock_;
  dirty_.clear();
  const int nv1 = nq_ + 1;
  // The pushes are split by stripes of vertex rows, one per thread, so that each
  // vertex is written by one thread only and sees the particles in their order: the
  // carpet is the same for any thread count. Stripes hold whole leaves and whole tiles.
  const int unit = std::lcm(tile_, s_.leaf);
  const int threads = std::max(1, std::min(omp_get_max_threads(), nv1 / (4 * unit)));
  split_stripes(p, threads, unit);
  const Update u = begin_update(p, dt, threads);
#pragma omp parallel num_threads(threads)
  {
    nearest_pass(u);
#pragma omp barrier
    // A team smaller than asked for (a thread limit, or a call from inside a parallel
    // region) takes the stripes in turns.
    const int t = omp_get_thread_num(), team = omp_get_num_threads();
    for (int stripe = t; stripe < threads; stripe += team) stripe_pass(u, stripe);
#pragma omp barrier
    Lane& own = lanes_[t];  // this thread's, for the passes over the active carpet
    merge_tiles(own);
    classify_tiles(u, own.merged);
    fall_tiles(u, own);
  }
  end_update();
  // 3. Where carpet came to rest, the exact maxima pulled up the tree.
  pull_dirty();
}

// Stripes of about equal work (the split changes only the speed): a push costs per
// particle and, more, per vertex it reaches first, which the carpet active in the
// update before tells. So each row weighs its particles (from a sample) and its
// active vertices, and the stripes end where the running weight passes each share.
// One thread takes every row. The work moves slowly, so the split is found again
// every fourth update only.
void Carpet::split_stripes(const Particles& p, int threads, int unit) {
  const int nv1 = nq_ + 1, B = tile_;
  const float inv = 1.0f / s_.spacing;
  const bool split = stripe_.size() != static_cast<size_t>(threads) + 1 || clock_ % 4 == 1;
  if (split) {
    stripe_.assign(static_cast<size_t>(threads) + 1, nv1);
    stripe_[0] = 0;
  }
  if (!split || threads <= 1) return;
  row_count_.assign(static_cast<size_t>(nv1), 0);
  const size_t stride = std::max<size_t>(1, p.size() / 256);
  for (size_t q = 0; q < p.size(); q += stride) {
    const float w = (p.y[q] - y0_) * inv;
    row_count_[std::clamp(nearest(std::clamp(w, -1.0f, static_cast<float>(nv1))), 0, nv1 - 1)] += stride;
  }
  for (uint32_t tile : tiles_)
    for (int r = 0; r < B; ++r) {
      const int j = static_cast<int>(tile / nt_) * B + r;
      if (j < nv1) row_count_[j] += std::popcount(tile_row(tile_mask_[tile], r, B));
    }
  const size_t total = std::accumulate(row_count_.begin(), row_count_.end(), size_t{0});
  size_t seen = 0;
  int t = 1;
  for (int j = 0; j < nv1 && t < threads; ++j) {
    seen += row_count_[j];
    while (t < threads && seen * threads >= total * static_cast<size_t>(t)) {
      stripe_[t] = std::max(stripe_[t - 1], std::min(nv1, (j + 1 + unit - 1) / unit * unit));
      ++t;
    }
  }
}

// The start of an update: a lane per stripe (lane t also holds thread t's part of the
// passes after), emptied; room for each particle's nearest vertex and top; this
// update's marks; the values the phases share.
Carpet::Update Carpet::begin_update(const Particles& p, float dt, int threads) {
  lanes_.resize(threads);
  for (Lane& l : lanes_) {
    l.npushed = 0;
    l.joined.clear();
    l.next.clear();
    l.rest.clear();
    l.active = 0;
  }
  const size_t np = p.size();
  push_ij_.resize(np);
  push_top_.resize(np);
  const uint8_t mark_pushed = static_cast<uint8_t>(2 + 2 * (clock_ % 127));
  const Vertices c{h_.data(),        vz_.data(),        t_.data(),  uv_.data(), support_.data(),
                   in_active_.data(), tile_mask_.data(), cls_.data(), nq_ + 1,    mark_pushed,
                   static_cast<uint8_t>(mark_pushed + 1)};
  return Update{c, p.x.data(), p.y.data(), p.z.data(), p.radius.data(), p.vx.data(), p.vy.data(),
                leaf_mask_.data(), fill_table_.data(), push_ij_.data(), push_top_.data(), np,
                s_.leaf, tile_, tile_log_, nq_ >> tile_log_, nt_, nq_, leaves_,
                floor_, s_.below, s_.gravity, s_.spacing, x0_, y0_, 1.0f / s_.spacing, 2.0f * s_.spacing, dt};
}

// Each particle's nearest vertex, packed as j << 16 | i (wide: the particle reaches
// past it; out: off the carpet), and its top there: found once, by all threads (each
// its share of the particles), so that a stripe's pass over the particles is a compare
// for those outside it.
void Carpet::nearest_pass(const Update& u) {
  const int t = omp_get_thread_num(), team = omp_get_num_threads();
  const size_t a = u.np * t / team, b = u.np * (t + 1) / team;
  nearest_vertices(u.PX + a, u.PY + a, u.PZ + a, u.PR + a, b - a, u.x0, u.y0, u.sp, u.nqs, u.PIJ + a, u.PTOP + a);
}

// 1. The pushes of stripe `stripe`, by its lane, then the shapes of the leaves they
//    pushed; the leaf's side known to the compiler.
void Carpet::stripe_pass(const Update& u, int stripe) {
  Lane& lane = lanes_[stripe];
  const int j0 = stripe_[stripe], j1 = stripe_[stripe + 1];
  if (j0 < j1) {
    switch (u.k) {
      case 2: push_stripe<2>(u, lane, j0, j1); break;
      case 3: push_stripe<3>(u, lane, j0, j1); break;
      case 4: push_stripe<4>(u, lane, j0, j1); break;
      default: push_stripe<1>(u, lane, j0, j1); break;
    }
    // 1b. Leaves of k x k vertices take their shape from the configuration table:
    //     each gap the table fills is held at the mean of its supported neighbours in
    //     the leaf (height and velocity), a smooth surface across it, as surface
    //     tension would hold it. The table reads only the particles' support, so the
    //     order of the leaves does not matter.
    switch (u.k) {  // the leaf's side known to the compiler: its loops unroll
      case 2: shape_leaves<2>(u, lane); break;
      case 3: shape_leaves<3>(u, lane); break;
      case 4: shape_leaves<4>(u, lane); break;
      default: break;
    }
  }
}

// 1. Each particle pushes the vertices under it (within its radius, at least the
//    nearest one) to its top. Their fall stops. Each thread takes the vertices of its
//    stripe, rows [j0, j1).
template <int K>
void Carpet::push_stripe(const Update& u, Lane& lane, int j0, int j1) {
  // The loop's arrays and counts in locals of its own: inside the parallel region the
  // shared ones are read through memory that every byte store might alias, and the
  // compiler would load each again after every push.
  float* __restrict const h = u.c.H;
  float* __restrict const uv = u.c.UV;
  uint8_t* __restrict const sup = u.c.SUP;
  uint16_t* __restrict const mask = u.MASK;
  uint64_t* __restrict const tm = u.c.TM;
  uint8_t* __restrict const act = u.c.ACT;
  const uint32_t* __restrict const pij = u.PIJ;
  const float* __restrict const ptop = u.PTOP;
  const float* __restrict const pvx = u.PVX;
  const float* __restrict const pvy = u.PVY;
  const uint8_t mark = u.c.mark_pushed;
  const int stride = u.c.nv1, nleaves = u.leaves, tlog = u.lb, ntiles = u.nt;
  const size_t np = u.np;
  uint32_t* pushed = lane.pushed.data();
  size_t npushed = 0, room = lane.pushed.size();
  // A particle pushes vertex (i, j) to its top: a max over this update's particles, so
  // a vertex sits at its topmost particle and follows it down as well as up. (The
  // leaf's side K known to the compiler, so that a vertex's leaf and its place there
  // are a shift or a multiply, not a table.)
  auto push = [&](int i, int j, float top, size_t q) __attribute__((always_inline)) {
    const size_t v = static_cast<size_t>(j) * stride + i;
    // Selects rather than branches: whether another particle pushed the vertex
    // already is a coin toss.
    const bool marked = sup[v] == mark;
    const float hv = h[v];
    const bool take = !marked || top > hv;
    h[v] = take ? top : hv;
    const float u0 = uv[2 * v], u1 = uv[2 * v + 1];
    uv[2 * v] = take ? pvx[q] : u0;
    uv[2 * v + 1] = take ? pvy[q] : u1;
    sup[v] = mark;
    if constexpr (K > 1) {
      // The leaf's mask of pushed vertices, empty until this update's first push
      // there (the shaping empties it again); the leaf is listed when first pushed,
      // appended without a branch (whether the leaf is new is a coin toss): written
      // always, kept when new.
      const int li = i / K, lj = j / K;
      const size_t leaf = static_cast<size_t>(lj) * nleaves + li;
      const uint32_t before = mask[leaf];
      mask[leaf] = static_cast<uint16_t>(before | 1u << ((j - lj * K) * K + (i - li * K)));
      if (npushed == room) [[unlikely]] {
        lane.pushed.resize(2 * room + 64);
        pushed = lane.pushed.data();
        room = lane.pushed.size();
      }
      pushed[npushed] = static_cast<uint32_t>(lj) << 16 | static_cast<uint32_t>(li);
      npushed += before == 0;
    }
    join_active(tm, act, lane.joined, tile_at(i, j, tlog, ntiles), bit_at(i, j, tlog), v);
  };
  // The lines a push reads are asked for 32 particles ahead: the step between two
  // updates has moved the carpet out of the caches, and the pushes wait on their
  // lines more than they compute.
  constexpr size_t kAhead = 32;
  const uint32_t span = static_cast<uint32_t>(j1 - j0);
  const float *const px = u.PX, *const py = u.PY, *const pz = u.PZ, *const pr = u.PR;
  const float x0 = u.x0, y0 = u.y0, inv = u.inv, sp = u.sp;
  for (size_t q = 0; q < np; ++q) {
    prefetch_push(h, sup, uv, pij[std::min(q + kAhead, np - 1)], stride, j0, span);
    const uint32_t ij = pij[q];
    if ((ij >> 16) - static_cast<uint32_t>(j0) < span) {
      push(static_cast<int>(ij & 0xFFFFu), static_cast<int>(ij >> 16), ptop[q], q);
      continue;
    }
    if (ij != kWide) continue;
    push_wide(px[q], py[q], pz[q], pr[q], x0, y0, sp, inv, stride, j0, j1,
              [&](int i, int j, float top) __attribute__((always_inline)) { push(i, j, top, q); });
  }
  lane.npushed = npushed;
}

// The leaves of K x K vertices that a stripe pushed take their shape, each from the
// mask of its pushed vertices that the pushes kept (listed once, when first pushed),
// and empty the mask for the next update.
template <int K>
void Carpet::shape_leaves(const Update& u, Lane& lane) {
  float* const H = u.c.H;
  float* const UV = u.c.UV;
  uint8_t* const SUP = u.c.SUP;
  uint8_t* const ACT = u.c.ACT;
  uint64_t* const TM = u.c.TM;
  uint16_t* const MASK = u.MASK;
  const uint16_t* const FILL = u.FILL;
  const int nv1 = u.c.nv1, leaves = u.leaves, lb = u.lb, nt = u.nt;
  const uint8_t mark_held = u.c.mark_held;
  for (size_t a = 0; a < lane.npushed; ++a) {
    const uint32_t leaf = lane.pushed[a];
    // Cell b of the leaf is vertex (ci + b % K, cj + b / K).
    const int li = static_cast<int>(leaf & 0xFFFFu), lj = static_cast<int>(leaf >> 16);
    const int ci = li * K, cj = lj * K;
    const size_t at_leaf = static_cast<size_t>(lj) * leaves + li;
    const uint32_t mask = MASK[at_leaf];
    MASK[at_leaf] = 0;
    for (uint32_t fill = FILL[mask]; fill; fill &= fill - 1) {
      const int b = std::countr_zero(fill);
      const int i = ci + b % K, j = cj + b / K;
      if (i >= nv1 || j >= nv1) continue;
      float hs = 0, us = 0, vs = 0;
      int n = 0;
      for (uint32_t near = mask & leaf_near(K, b); near; near &= near - 1) {
        const int c = std::countr_zero(near);
        const size_t e = vertex_at(nv1, ci + c % K, cj + c / K);
        hs += H[e], us += UV[2 * e], vs += UV[2 * e + 1];
        ++n;
      }
      const size_t v = vertex_at(nv1, i, j);
      H[v] = hs / n;
      UV[2 * v] = us / n;
      UV[2 * v + 1] = vs / n;
      SUP[v] = mark_held;
      join_active(TM, ACT, lane.joined, tile_at(i, j, lb, nt), bit_at(i, j, lb), v);
    }
  }
}

// The active tiles and those that joined, merged into index order in own.merged, so
// that the passes walk memory forward. Every thread merges its own copy, the same list,
// rather than wait for one thread to do it.
void Carpet::merge_tiles(Lane& own) const {
  own.joined_sorted.clear();
  for (const Lane& l : lanes_) own.joined_sorted.insert(own.joined_sorted.end(), l.joined.begin(), l.joined.end());
  std::sort(own.joined_sorted.begin(), own.joined_sorted.end());
  own.merged.resize(tiles_.size() + own.joined_sorted.size());
  std::merge(tiles_.begin(), tiles_.end(), own.joined_sorted.begin(), own.joined_sorted.end(), own.merged.begin());
}

// The tree's maxima are upper bounds of the carpet under each node, kept so cheaply: a
// tile's supported carpet raises the nodes over it (here, from tile node (qi, qj) up to
// z); carpet that falls leaves them high, which only lets the traversal look closer,
// until it comes to rest and its nodes get their exact maximum again (end_update, then
// pull_dirty). The threads raise concurrently: a max does not depend on the order, and
// a node found high enough has its ancestors raised by whoever raised it.
void Carpet::raise_nodes(int qi, int qj, float z) {
  const int lb = tile_log_, side0 = nq_ >> lb;
  if (qi < 0 || qj < 0 || qi >= side0 || qj >= side0) return;
  for (int l = lb; l < levels_; ++l, qi >>= 1, qj >>= 1) {
    std::atomic_ref<float> m(hmax_[l][static_cast<size_t>(qj) * (nq_ >> l) + qi]);
    float seen = m.load(std::memory_order_relaxed);
    while (seen < z && !m.compare_exchange_weak(seen, z, std::memory_order_relaxed)) {
    }
    if (seen >= z) break;
  }
}

// 2. The classes, then the fall. Supported vertices are water, or a drop, and each
//    tile's supported carpet raises the bounds of the nodes that hold it (a).
//    Unsupported carpet falls under gravity until it is `below` under the terrain;
//    there it rests at the common floor under all terrain, where the tree prunes it,
//    and leaves the active set; above the terrain it is border (b). A drop leaves no
//    surface behind: the carpet under a particle in flight goes straight to the floor
//    when the particle moves on.
// (a) The supported vertices of the tiles: their classes, and the bounds of the nodes
//     over them; the team shares the tiles. Nothing writes a height in this pass, so a
//     vertex reads its neighbours' while other threads read theirs.
void Carpet::classify_tiles(const Update& u, const std::vector<uint32_t>& tiles) {
  const Vertices c = u.c;
  const uint64_t* const TM = c.TM;
  const uint32_t* const TL2 = tiles.data();
  const size_t ntl = tiles.size();
  const int nv1 = c.nv1, B = u.B, lb = u.lb, nt = u.nt;
  const float lift = u.lift;
#pragma omp for schedule(static)
  for (size_t a = 0; a < ntl; ++a) {
    const int ti = static_cast<int>(TL2[a] % nt), tj = static_cast<int>(TL2[a] / nt);
    const int i0 = ti * B, j0t = tj * B;
    TileTops tops;
    const uint64_t tile_bits = TM[TL2[a]];
    if (B == 8 && i0 > 0 && j0t > 0 && i0 + B < nv1 && j0t + B < nv1)
      classify_rows8(c, lift, i0, j0t, tile_bits, tops);
    else
      classify_vertices(c, B, lb, lift, i0, j0t, tile_bits, tops);
    raise_nodes(ti, tj, tops.all);
    raise_nodes(ti - 1, tj, tops.col);
    raise_nodes(ti, tj - 1, tops.row);
    raise_nodes(ti - 1, tj - 1, tops.corner);
  }
}

// (b) The unsupported carpet falls, each thread over the tiles it took in (a): the
//     tiles that stay active into own.next, the vertices that come to rest into
//     own.rest.
void Carpet::fall_tiles(const Update& u, Lane& own) {
  const Vertices c = u.c;
  float* const H = c.H;
  float* const VZ = c.VZ;
  const float* const T = c.T;
  uint8_t* const SUP = c.SUP;
  uint8_t* const ACT = c.ACT;
  uint64_t* const TM = c.TM;
  CarpetClass* const CLS = c.CLS;
  const FallBy by{u.g, u.dt, u.below, u.lo};
  const float g = u.g, dt = u.dt, below = u.below, lo = u.lo;
  const int nv1 = c.nv1, B = u.B, lb = u.lb, nt = u.nt;
  const uint32_t* const TL2 = own.merged.data();
  const size_t ntl = own.merged.size();
  auto supported_at = [&](size_t v) { return static_cast<uint8_t>(SUP[v] - c.mark_pushed) < 2; };
#pragma omp for schedule(static) nowait
  for (size_t a = 0; a < ntl; ++a) {
    const int i0 = static_cast<int>(TL2[a] % nt) * B, j0t = static_cast<int>(TL2[a] / nt) * B;
    size_t active = 0;
    const uint64_t tile_bits = TM[TL2[a]];
    uint64_t resting = 0;  // the tile's vertices that come to rest
    if (B == 8 && i0 + B <= nv1) {
      for (int r = 0; r < B; ++r) {
        const uint32_t row = tile_row(tile_bits, r, B);
        if (!row) continue;
        const uint32_t rest = fall_row8(c, by, vertex_at(nv1, i0, j0t + r), row, active, own.rest);
        resting |= static_cast<uint64_t>(rest) << (r * B);
      }
    } else {
      for (uint64_t bits = tile_bits; bits; bits &= bits - 1) {
        const int bit = std::countr_zero(bits);
        const size_t v = vertex_at(nv1, i0 + (bit & (B - 1)), j0t + (bit >> lb));
        if (supported_at(v)) {
          ++active;
          continue;
        }
        SUP[v] = 0;  // a stale mark cleared
        H[v] = fall(H[v], VZ[v], T[v], CLS[v] == CarpetClass::drop, g, dt, below, lo);
        CLS[v] = H[v] > T[v] ? CarpetClass::border : CarpetClass::none;
        if (H[v] > lo) {
          ++active;
          continue;
        }
        ACT[v] = 0;  // at rest
        VZ[v] = 0.0f;
        resting |= uint64_t{1} << bit;
        own.rest.push_back(static_cast<uint32_t>(v));
      }
    }
    TM[TL2[a]] = tile_bits & ~resting;
    if (active) own.next.push_back(TL2[a]);
    own.active += active;
  }
}

// After the passes: the tiles still active, in index order (the lanes took consecutive
// chunks), and the count of active vertices; the tile nodes over carpet that came to
// rest are queued, as they need their exact maximum again.
void Carpet::end_update() {
  next_tiles_.clear();
  active_count_ = 0;
  for (const Lane& l : lanes_) {
    next_tiles_.insert(next_tiles_.end(), l.next.begin(), l.next.end());
    active_count_ += l.active;
  }
  tiles_.swap(next_tiles_);
  const int nv1 = nq_ + 1, B = tile_, lb = tile_log_, side0 = nq_ >> lb;
  for (const Lane& l : lanes_) {
    for (uint32_t v : l.rest) {
      const int i = static_cast<int>(v % nv1), j = static_cast<int>(v / nv1);
      // The nodes whose (B + 1)^2 vertices hold it: one to four.
      const int na = (i & (B - 1)) == 0 ? (i >> lb) - 1 : i >> lb, nb = i >> lb;
      const int ma = (j & (B - 1)) == 0 ? (j >> lb) - 1 : j >> lb, mb = j >> lb;
      for (int nj = std::max(ma, 0); nj <= std::min(mb, side0 - 1); ++nj)
        for (int ni = std::max(na, 0); ni <= std::min(nb, side0 - 1); ++ni) {
          const size_t node = static_cast<size_t>(nj) * side0 + ni;
          if (stamp_[lb][node] == clock_) continue;
          stamp_[lb][node] = clock_;
          dirty_.push_back(static_cast<uint32_t>(node));
        }
    }
  }
}

void Carpet::pull_dirty() {
  const int lb = tile_log_;
  for (uint32_t node : dirty_) hmax_[lb][node] = tile_node_max(node);
  for (int l = lb + 1; l < levels_; ++l) {
    const int side = nq_ >> l, below = side * 2;
    dirty_next_.clear();
    for (uint32_t q : dirty_) {
      const int ci = static_cast<int>(q % below), cj = static_cast<int>(q / below);
      const size_t node = static_cast<size_t>(cj / 2) * side + ci / 2;
      if (stamp_[l][node] == clock_) continue;
      stamp_[l][node] = clock_;
      dirty_next_.push_back(static_cast<uint32_t>(node));
    }
    for (uint32_t node : dirty_next_) hmax_[l][node] = children_max(l, node);
    dirty_.swap(dirty_next_);
  }
}

void Carpet::pull() {
  const int lb = tile_log_;
  const size_t side0 = static_cast<size_t>(nq_ >> lb);
  for (size_t node = 0; node < side0 * side0; ++node) hmax_[lb][node] = tile_node_max(static_cast<uint32_t>(node));
  for (int l = lb + 1; l < levels_; ++l) {
    const size_t side = static_cast<size_t>(nq_ >> l);
    for (size_t node = 0; node < side * side; ++node) hmax_[l][node] = children_max(l, static_cast<uint32_t>(node));
  }
}

float Carpet::children_max(int level, uint32_t node) const {
  const int side = nq_ >> level, below = side * 2;
  const int i = static_cast<int>(node % side), j = static_cast<int>(node / side);
  const auto& c = hmax_[level - 1];
  const size_t a = static_cast<size_t>(2 * j) * below + 2 * i;
  return std::max({c[a], c[a + 1], c[a + below], c[a + below + 1]});
}

float Carpet::tile_node_max(uint32_t node) const {
  const int side0 = nq_ >> tile_log_, B = tile_;
  const int ni = static_cast<int>(node % side0), nj = static_cast<int>(node / side0);
  float m = -std::numeric_limits<float>::max();
  for (int j = nj * B; j <= nj * B + B; ++j)
    for (size_t v = idx(ni * B, j), e = idx(ni * B + B, j); v <= e; ++v) m = std::max(m, h_[v]);
  return m;
}

float Carpet::quad_max(int qi, int qj) const {
  return std::max({h_[idx(qi, qj)], h_[idx(qi + 1, qj)], h_[idx(qi, qj + 1)], h_[idx(qi + 1, qj + 1)]});
}

namespace {

// Whether the box of quads [qi0, qi1) x [qj0, qj1), heights [zlo, zhi], meets the
// view: it overlaps the rectangle and is not wholly outside any frustum plane.
bool meets(const CarpetView* view, float x0, float y0, float sp, int qi0, int qj0, int qi1, int qj1, float zlo,
           float zhi) {
  if (!view) return true;
  const float xa = x0 + qi0 * sp, xb = x0 + qi1 * sp, ya = y0 + qj0 * sp, yb = y0 + qj1 * sp;
  if (!(xa <= view->xmax && xb >= view->xmin && ya <= view->ymax && yb >= view->ymin)) return false;
  for (int k = 0; k < view->planes; ++k) {
    const auto& p = view->plane[k];
    // The box's corner farthest along the plane's normal.
    const float v = p[0] * (p[0] > 0 ? xb : xa) + p[1] * (p[1] > 0 ? yb : ya) + p[2] * (p[2] > 0 ? zhi : zlo) + p[3];
    if (v < 0) return false;
  }
  return true;
}

}  // namespace

bool Carpet::quad_drawn(int qi, int qj, const CarpetView* view) const {
  const size_t a = idx(qi, qj), b = a + 1, c = a + nq_ + 1, d = c + 1;
  // Drawn when its carpet is above the terrain at a corner...
  if (!(h_[a] > t_[a] || h_[b] > t_[b] || h_[c] > t_[c] || h_[d] > t_[d])) return false;
  if (!view) return true;
  // ... and its box, from the resting carpet under its lowest terrain to the higher
  // of its carpet and the resting carpet under its highest terrain, meets the view.
  const float tlo = std::min({t_[a], t_[b], t_[c], t_[d]}), thi = std::max({t_[a], t_[b], t_[c], t_[d]});
  return meets(view, x0_, y0_, s_.spacing, qi, qj, qi + 1, qj + 1, tlo - s_.below,
               std::max(quad_max(qi, qj), thi - s_.below));
}

void Carpet::descend(int level, int qi, int qj, const CarpetView* view, std::vector<uint32_t>& quads) const {
  const int side = nq_ >> level;
  const size_t node = static_cast<size_t>(qj) * side + qi;
  // The carpet over this node lies entirely under its lowest terrain: nothing to draw.
  if (hmax_[level][node] <= tmin_[level][node]) return;
  const int span = 1 << level;
  // What is drawn here lies between the resting carpet under the lowest terrain and
  // the higher of the carpet's top and the resting carpet under the highest terrain.
  if (view && !meets(view, x0_, y0_, s_.spacing, qi * span, qj * span, (qi + 1) * span, (qj + 1) * span,
                     tmin_[level][node] - s_.below, std::max(hmax_[level][node], tmax_[level][node] - s_.below)))
    return;
  if (level == tile_log_) {
    // A tile's node: its quads are tested one by one.
    for (int b = qj * span; b < (qj + 1) * span; ++b)
      for (int a = qi * span; a < (qi + 1) * span; ++a)
        if (quad_drawn(a, b, view)) quads.push_back(static_cast<uint32_t>(idx(a, b)));
    return;
  }
  for (int b = 0; b < 2; ++b)
    for (int a = 0; a < 2; ++a) descend(level - 1, 2 * qi + a, 2 * qj + b, view, quads);
}

void Carpet::traverse(std::vector<uint32_t>& quads, const CarpetView* view) const {
  quads.clear();
  if (nq_ == 0) return;
  descend(levels_ - 1, 0, 0, view, quads);
}

void Carpet::scan(std::vector<uint32_t>& quads, const CarpetView* view) const {
  quads.clear();
  for (int qj = 0; qj < nq_; ++qj)
    for (int qi = 0; qi < nq_; ++qi)
      if (quad_drawn(qi, qj, view)) quads.push_back(static_cast<uint32_t>(idx(qi, qj)));
  // traverse() emits in the tree's order; compare as sets by sorting both.
  std::sort(quads.begin(), quads.end());
}

Vec3 Carpet::normal(int i, int j) const {
  const int a = std::max(i - 1, 0), b = std::min(i + 1, nq_), c = std::max(j - 1, 0), d = std::min(j + 1, nq_);
  const float gx = (shown(idx(b, j)) - shown(idx(a, j))) / ((b - a) * s_.spacing);
  const float gy = (shown(idx(i, d)) - shown(idx(i, c))) / ((d - c) * s_.spacing);
  return normalize(Vec3{-gx, -gy, 1.0f});
}

float Carpet::surface(float x, float y) const {
  const float u = std::clamp((x - x0_) / s_.spacing, 0.0f, float(nq_)), w = std::clamp((y - y0_) / s_.spacing, 0.0f, float(nq_));
  const int i = std::min(static_cast<int>(u), nq_ - 1), j = std::min(static_cast<int>(w), nq_ - 1);
  const float fu = u - i, fw = w - j;
  const float h00 = shown(idx(i, j)), h10 = shown(idx(i + 1, j)), h01 = shown(idx(i, j + 1)), h11 = shown(idx(i + 1, j + 1));
  const float a = h00 + (h10 - h00) * fu, b = h01 + (h11 - h01) * fu;
  return a + (b - a) * fw;
}

Coverage carpet_coverage(const Carpet& c, const Heightfield& t, const Particles& p, float wet_radius,
                         float cell) {
  std::vector<uint32_t> quads;
  c.traverse(quads);
  std::vector<uint8_t> drawn(static_cast<size_t>(c.vertices_x()) * c.vertices_x(), 0);
  for (uint32_t q : quads) drawn[q] = 1;
  Coverage cov;
  detail::for_wet_cells(t, p, wet_radius, cell, [&](float x, float y, const detail::ParticleBins&) {
    ++cov.wet;
    const int i = std::clamp(static_cast<int>((x - c.x0()) / c.spacing()), 0, c.quads_x() - 1);
    const int j = std::clamp(static_cast<int>((y - c.y0()) / c.spacing()), 0, c.quads_x() - 1);
    if (drawn[static_cast<size_t>(j) * c.vertices_x() + i] && c.surface(x, y) > t.height(x, y)) ++cov.covered;
  });
  return cov;
}

Coverage splat_coverage(const Heightfield& t, const Particles& p, float wet_radius, float cell) {
  Coverage cov;
  detail::for_wet_cells(t, p, wet_radius, cell, [&](float x, float y, const detail::ParticleBins& bins) {
    ++cov.wet;
    cov.covered += bins.any_near(x, y, [&](uint32_t k) {
      const float dx = p.x[k] - x, dy = p.y[k] - y;
      return dx * dx + dy * dy < p.radius[k] * p.radius[k];
    });
  });
  return cov;
}

void Carpet::save(ArchiveWriter& a) const {
  a.tag("carpet");
  a.pod(nq_), a.pod(clock_), a.pod(active_count_);
  a.vec(h_), a.vec(vz_), a.vec(uv_), a.vec(support_), a.vec(leaf_mask_), a.vec(cls_), a.vec(in_active_);
  a.vec(tiles_), a.vec(tile_mask_), a.vec(dirty_), a.vec(dirty_next_);
  a.pod<uint64_t>(hmax_.size());
  for (const auto& l : hmax_) a.vec(l);
  a.pod<uint64_t>(stamp_.size());
  for (const auto& l : stamp_) a.vec(l);
}

void Carpet::load(ArchiveReader& a) {
  a.tag("carpet");
  if (a.get<int>() != nq_) a.fail("a carpet of another size than the scene's");
  a.pod(clock_), a.pod(active_count_);
  const size_t nv = h_.size(), nl = leaf_mask_.size(), nc = cls_.size(), nt = tile_mask_.size();
  a.vec(h_), a.vec(vz_), a.vec(uv_), a.vec(support_), a.vec(leaf_mask_), a.vec(cls_), a.vec(in_active_);
  a.vec(tiles_), a.vec(tile_mask_), a.vec(dirty_), a.vec(dirty_next_);
  if (h_.size() != nv || vz_.size() != nv || uv_.size() != 2 * nv || support_.size() != nv || in_active_.size() != nv ||
      leaf_mask_.size() != nl || cls_.size() != nc || tile_mask_.size() != nt)
    a.fail("carpet fields of other sizes than the scene's");
  for (uint32_t t : tiles_)
    if (t >= nt) a.fail("an active carpet tile outside the carpet");
  auto levels = [&a](auto& tree) {
    const uint64_t n = a.get<uint64_t>();
    if (n != tree.size()) a.fail("a carpet tree of another depth than the scene's");
    for (auto& l : tree) {
      const size_t size = l.size();
      a.vec(l);
      if (l.size() != size) a.fail("a carpet tree level of another size than the scene's");
    }
  };
  levels(hmax_);
  levels(stamp_);
}

}  // namespace rivulet
