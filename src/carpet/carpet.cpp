#include "rivulet/carpet.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <limits>
#include <omp.h>
#include <ostream>
#include <sstream>
#include <unordered_map>

#include "carpet/wet_cells.h"
#include "rivulet/io.h"

namespace rivulet {

namespace {

// std::lround for |w| < 2^24, inline: the nearest integer, halves away from zero
// (the library call costs more than the rest of a particle's push).
inline int nearest(float w) {
  const int t = static_cast<int>(w);
  const float f = w - static_cast<float>(t);
  return t + (f >= 0.5f) - (f <= -0.5f);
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
  x0_ = static_cast<float>(terrain.x0());
  y0_ = static_cast<float>(terrain.y0());
  const size_t nv = static_cast<size_t>(nq_ + 1) * (nq_ + 1);
  h_.assign(nv, 0.0f);
  vz_.assign(nv, 0.0f);
  ux_.assign(nv, 0.0f);
  uy_.assign(nv, 0.0f);
  support_.assign(nv, 0);
  cls_.assign(nv, CarpetClass::none);
  in_active_.assign(nv, 0);
  if (s.leaf > 1) {
    const int k = s.leaf, leaves = (nq_ + 1 + k - 1) / k;
    fill_table_.resize(size_t(1) << (k * k));
    for (uint32_t m = 0; m < fill_table_.size(); ++m) fill_table_[m] = static_cast<uint16_t>(leaf_fill(k, m));
    leaf_stamp_.assign(static_cast<size_t>(leaves) * leaves, 0);
  }
  hmax_.resize(levels_);
  tmin_.resize(levels_);
  stamp_.resize(levels_);
  tmax_.resize(levels_);
  // The quads' own maxima are not stored: a quad's is the max of its four corners,
  // read where the descent reaches it. The bounds start one level up (where the tree
  // has more than its root), a quarter of the memory, and a push raises one to four
  // nodes there instead of four quads.
  base_ = levels_ > 1 ? 1 : 0;
  for (int l = 0; l < levels_; ++l) {
    const size_t side = static_cast<size_t>(nq_ >> l);
    if (l >= base_) hmax_[l].assign(side * side, 0.0f);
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
  // Level 0: a quad's lowest corner terrain; above: the lowest of the four children.
  for (int qj = 0; qj < nq_; ++qj)
    for (int qi = 0; qi < nq_; ++qi) {
      const float a = t_[idx(qi, qj)], b = t_[idx(qi + 1, qj)], c = t_[idx(qi, qj + 1)], e = t_[idx(qi + 1, qj + 1)];
      tmin_[0][static_cast<size_t>(qj) * nq_ + qi] = std::min({a, b, c, e});
      tmax_[0][static_cast<size_t>(qj) * nq_ + qi] = std::max({a, b, c, e});
    }
  for (int l = 1; l < levels_; ++l) {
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
  for (int j = 0; j < k; ++j)
    for (int i = 0; i < k; ++i) {
      const int b = j * k + i;
      if (mask >> b & 1u) continue;
      const int n = (i > 0 && (mask >> (b - 1) & 1u)) + (i + 1 < k && (mask >> (b + 1) & 1u)) +
                    (j > 0 && (mask >> (b - k) & 1u)) + (j + 1 < k && (mask >> (b + k) & 1u));
      if (n >= 2) fill |= 1u << b;
    }
  return fill;
}

void Carpet::update(const Particles& p, float dt) {
  ++clock_;
  dirty_.clear();
  const int nv1 = nq_ + 1;
  // The work is split by stripes of vertex rows, one per thread, so that each vertex
  // is written by one thread only and sees the particles in their order: the carpet
  // is the same for any thread count. Stripes hold whole leaves.
  const int threads = std::max(1, std::min(omp_get_max_threads(), nv1 / (4 * s_.leaf)));
  const int k = s_.leaf;
  const float inv = 1.0f / s_.spacing;
  // Stripes of about equal particle counts (the split changes only the speed): each
  // particle's nearest vertex row, and where the running count passes each share.
  // One thread takes every row and needs none of it.
  stripe_.assign(static_cast<size_t>(threads) + 1, nv1);
  stripe_[0] = 0;
  float rmax = 0;
  if (threads > 1) {
    row_of_.resize(p.size());
    row_count_.assign(static_cast<size_t>(nv1), 0);
    for (size_t q = 0; q < p.size(); ++q) {
      rmax = std::max(rmax, p.radius[q]);
      const float w = (p.y[q] - y0_) * inv;
      const int cj = std::clamp(nearest(std::clamp(w, -1.0f, static_cast<float>(nv1))), 0, nv1 - 1);
      row_of_[q] = cj;
      ++row_count_[cj];
    }
    size_t seen = 0;
    int t = 1;
    for (int j = 0; j < nv1 && t < threads; ++j) {
      seen += row_count_[j];
      while (t < threads && seen * threads >= p.size() * static_cast<size_t>(t)) {
        stripe_[t] = std::max(stripe_[t - 1], std::min(nv1, (j + 1 + k - 1) / k * k));
        ++t;
      }
    }
  }
  const int reach_rows = std::max(0, static_cast<int>(std::floor(rmax * inv)));
  lanes_.resize(threads);
  // The tree's maxima are upper bounds of the carpet under each node, kept so
  // cheaply: a vertex pushed up raises the nodes above it (raise); carpet that
  // falls leaves them high, which only lets the traversal look closer, until it
  // comes to rest and its quads get their exact maximum again (mark, then
  // pull_dirty). The threads raise concurrently: a max does not depend on the
  // order, and a node found high enough has its ancestors raised by whoever raised it.
  auto raise = [&](uint32_t v) {
    const int i = static_cast<int>(v % nv1), j = static_cast<int>(v / nv1);
    const float z = h_[v];
    // The quads around the vertex, (i-1 .. i) x (j-1 .. j), inside the carpet, and
    // the distinct nodes above them at the first stored level.
    const int sh = base_;
    const int ia = std::max(i - 1, 0) >> sh, ib = std::min(i, nq_ - 1) >> sh;
    const int ja = std::max(j - 1, 0) >> sh, jb = std::min(j, nq_ - 1) >> sh;
    for (int b = ja; b <= jb; ++b)
      for (int a = ia; a <= ib; ++a) {
        int qi = a, qj = b;
        for (int l = base_; l < levels_; ++l, qi >>= 1, qj >>= 1) {
          std::atomic_ref<float> m(hmax_[l][static_cast<size_t>(qj) * (nq_ >> l) + qi]);
          float seen = m.load(std::memory_order_relaxed);
          while (seen < z && !m.compare_exchange_weak(seen, z, std::memory_order_relaxed)) {
          }
          if (seen >= z) break;
        }
      }
  };
  auto mark = [&](uint32_t v) {
    // The quads around vertex v need their exact maximum again.
    const int i = static_cast<int>(v % nv1), j = static_cast<int>(v / nv1);
    for (int b = j - 1; b <= j; ++b)
      for (int a = i - 1; a <= i; ++a) {
        if (a < 0 || b < 0 || a >= nq_ || b >= nq_) continue;
        const size_t q = static_cast<size_t>(b) * nq_ + a;
        if (stamp_[0][q] == clock_) continue;
        stamp_[0][q] = clock_;
        dirty_.push_back(static_cast<uint32_t>(q));
      }
  };
  const size_t kept = active_.size();  // active_ is in index order
#pragma omp parallel num_threads(threads)
  {
    const int t = omp_get_thread_num();
    Lane& lane = lanes_[t];
    lane.pushed.clear();
    lane.joined.clear();
    lane.next.clear();
    lane.rest.clear();
    const int j0 = stripe_[t], j1 = stripe_[t + 1];
    // 1. Unsupported carpet falls under gravity until it is `below` under the terrain;
    //    there it rests at the common floor under all terrain, where the tree prunes
    //    it. A drop leaves no surface behind: the carpet under a particle in flight
    //    goes straight to the floor when the particle moves on.
#pragma omp for schedule(static)
    for (size_t a = 0; a < kept; ++a) {
      const uint32_t v = active_[a];
      support_[v] = 0;
      vz_[v] += s_.gravity * dt;
      h_[v] = cls_[v] == CarpetClass::drop ? floor_ : h_[v] - vz_[v] * dt;
      if (!(h_[v] > t_[v] - s_.below)) h_[v] = floor_;
    }
    // 2. Each particle pushes the vertices under it (within its radius, at least the
    //    nearest one) to its top: a max over this update's particles, so a vertex sits
    //    at its topmost particle and follows it down as well as up. Its fall stops.
    //    Each thread takes the vertices of its stripe.
    if (j0 < j1) {
      for (size_t q = 0; q < p.size(); ++q) {
        // A particle reaches at most its radius from its nearest row.
        if (threads > 1 && (row_of_[q] + reach_rows < j0 || row_of_[q] - reach_rows >= j1)) continue;
        const float x = p.x[q], y = p.y[q], z = p.z[q], r = p.radius[q];
        const float u = (x - x0_) * inv, w = (y - y0_) * inv;
        if (!(u > -0.5f && w > -0.5f && u < nq_ + 0.5f && w < nq_ + 0.5f)) continue;
        const int ci = nearest(u), cj = nearest(w);
        const int reach = std::max(0, static_cast<int>(std::floor(r * inv)));
        const int ja = std::max(cj - reach, j0), jb = std::min(cj + reach, j1 - 1);
        for (int j = ja; j <= jb; ++j)
          for (int i = ci - reach; i <= ci + reach; ++i) {
            if (i < 0 || i >= nv1) continue;
            const float dx = vertex_x(i) - x, dy = vertex_y(j) - y;
            const float d2 = dx * dx + dy * dy;
            const bool nearest = i == ci && j == cj;
            if (!nearest && d2 >= r * r) continue;
            const float top = z + std::sqrt(std::max(r * r - d2, 0.0f));
            const size_t v = idx(i, j);
            if (!support_[v] || top > h_[v]) {
              h_[v] = top;
              ux_[v] = p.vx[q];
              uy_[v] = p.vy[q];
            }
            vz_[v] = 0.0f;
            if (!support_[v]) {
              support_[v] = 1;
              if (k > 1) lane.pushed.push_back(static_cast<uint32_t>(v));
              if (!in_active_[v]) {
                in_active_[v] = 1;
                lane.joined.push_back(static_cast<uint32_t>(v));
              }
            }
          }
      }
      // 2b. Leaves of k x k vertices take their shape from the configuration table:
      //     each gap the table fills is held at the mean of its supported neighbours in
      //     the leaf (height and velocity), a smooth surface across it, as surface
      //     tension would hold it. The table reads only the particles' support, so the
      //     order of the leaves does not matter.
      if (k > 1) {
        const int leaves = (nv1 + k - 1) / k;
        const size_t pushed = lane.pushed.size();
        for (size_t a = 0; a < pushed; ++a) {
          const uint32_t v0 = lane.pushed[a];
          const int li = static_cast<int>(v0 % nv1) / k, lj = static_cast<int>(v0 / nv1) / k;
          uint32_t& stamp = leaf_stamp_[static_cast<size_t>(lj) * leaves + li];
          if (stamp == clock_) continue;
          stamp = clock_;
          uint32_t mask = 0;
          for (int b = 0; b < k * k; ++b) {
            const int i = li * k + b % k, j = lj * k + b / k;
            if (i < nv1 && j < nv1 && support_[idx(i, j)] == 1) mask |= 1u << b;
          }
          const uint32_t fill = fill_table_[mask];
          for (int b = 0; b < k * k; ++b) {
            if (!(fill >> b & 1u)) continue;
            const int i = li * k + b % k, j = lj * k + b / k;
            if (i >= nv1 || j >= nv1) continue;
            float hs = 0, us = 0, vs = 0;
            int n = 0;
            for (int c : {b - 1, b + 1, b - k, b + k}) {
              const bool inside = c >= 0 && c < k * k && (c / k == b / k || c % k == b % k);
              if (!inside || !(mask >> c & 1u)) continue;
              const size_t e = idx(li * k + c % k, lj * k + c / k);
              hs += h_[e], us += ux_[e], vs += uy_[e];
              ++n;
            }
            const size_t v = idx(i, j);
            h_[v] = hs / n;
            ux_[v] = us / n;
            uy_[v] = vs / n;
            vz_[v] = 0.0f;
            support_[v] = 2;
            lane.pushed.push_back(static_cast<uint32_t>(v));
            if (!in_active_[v]) {
              in_active_[v] = 1;
              lane.joined.push_back(static_cast<uint32_t>(v));
            }
          }
        }
      }
    }
#pragma omp barrier
#pragma omp single
    {
      // The vertices that joined, merged into index order (the lanes' stripes are in
      // order): the passes over the active carpet then walk memory forward.
      for (const Lane& l : lanes_) active_.insert(active_.end(), l.joined.begin(), l.joined.end());
      std::sort(active_.begin() + static_cast<std::ptrdiff_t>(kept), active_.end());
      std::inplace_merge(active_.begin(), active_.begin() + static_cast<std::ptrdiff_t>(kept), active_.end());
    }
    // 3. Classes: supported vertices are water, or a drop; unsupported carpet above
    //    the terrain is border. A vertex that reached its floor unsupported leaves the
    //    active set (after all classes are found: they read the state before).
#pragma omp for schedule(static) nowait
    for (size_t a = 0; a < active_.size(); ++a) {
      const uint32_t v = active_[a];
      const int i = static_cast<int>(v % nv1), j = static_cast<int>(v / nv1);
      if (support_[v]) {
        // Its nodes' bounds raised here rather than at the push: the class pass walks
        // the vertices in index order, so the tree is read in order too.
        raise(v);
        // A drop: no supported neighbour; a spike standing more than two spacings
        // above every neighbour (a particle flying over the water's surface); or
        // spray, a vertex more than two spacings above the terrain with fewer than
        // five of its eight neighbours supported (a few particles in flight, not a
        // body of water, whose edge has five).
        const int ia = std::max(i - 1, 0), ib = std::min(i + 1, nv1 - 1);
        const int ja = std::max(j - 1, 0), jb = std::min(j + 1, nv1 - 1);
        int supported = 0;
        for (int b = ja; b <= jb; ++b)
          for (int a2 = ia; a2 <= ib; ++a2) supported += support_[idx(a2, b)] != 0;
        --supported;  // itself
        const float lift = 2.0f * s_.spacing, z = h_[v];
        bool drop = supported == 0 || (supported < 5 && z > t_[v] + lift);
        if (!drop) {
          // A spike unless some neighbour stands within `lift` of it (the first one
          // looked at, nearly always).
          drop = true;
          for (int b = ja; b <= jb && drop; ++b)
            for (int a2 = ia; a2 <= ib; ++a2)
              if ((a2 != i || b != j) && shown(idx(a2, b)) + lift >= z) {
                drop = false;
                break;
              }
        }
        cls_[v] = drop ? CarpetClass::drop : CarpetClass::water;
      } else {
        cls_[v] = h_[v] > t_[v] ? CarpetClass::border : CarpetClass::none;
      }
      if (support_[v] || h_[v] > floor_) lane.next.push_back(v);
      else lane.rest.push_back(v);
    }
  }
  // Both lists in index order: the lanes took consecutive chunks of active_.
  next_active_.clear();
  for (const Lane& l : lanes_) next_active_.insert(next_active_.end(), l.next.begin(), l.next.end());
  active_.swap(next_active_);
  for (const Lane& l : lanes_) {
    for (uint32_t v : l.rest) {
      in_active_[v] = 0;
      vz_[v] = 0.0f;
      mark(v);
    }
  }
  // 4. Where carpet came to rest, the exact maxima pulled up the tree.
  pull_dirty();
}

void Carpet::pull_dirty() {
  if (base_ == 0) {
    for (uint32_t q : dirty_) hmax_[0][q] = quad_max(static_cast<int>(q % nq_), static_cast<int>(q / nq_));
  }
  for (int l = 1; l < levels_; ++l) {
    const int side = nq_ >> l, below = side * 2;
    dirty_next_.clear();
    for (uint32_t q : dirty_) {
      const int ci = static_cast<int>(q % below), cj = static_cast<int>(q / below);
      const size_t node = static_cast<size_t>(cj / 2) * side + ci / 2;
      if (stamp_[l][node] == clock_) continue;
      stamp_[l][node] = clock_;
      dirty_next_.push_back(static_cast<uint32_t>(node));
    }
    for (uint32_t node : dirty_next_) hmax_[l][node] = node_from_children(l, node);
    dirty_.swap(dirty_next_);
  }
}

void Carpet::pull() {
  if (base_ == 0) {
    for (int qj = 0; qj < nq_; ++qj)
      for (int qi = 0; qi < nq_; ++qi) hmax_[0][static_cast<size_t>(qj) * nq_ + qi] = quad_max(qi, qj);
  }
  for (int l = 1; l < levels_; ++l) {
    const size_t side = static_cast<size_t>(nq_ >> l);
    for (size_t node = 0; node < side * side; ++node) hmax_[l][node] = node_from_children(l, node);
  }
}

float Carpet::quad_max(int qi, int qj) const {
  return std::max({h_[idx(qi, qj)], h_[idx(qi + 1, qj)], h_[idx(qi, qj + 1)], h_[idx(qi + 1, qj + 1)]});
}

float Carpet::node_max(int level, size_t node) const {
  if (level >= base_) return hmax_[level][node];
  const int side = nq_ >> level;
  return quad_max(static_cast<int>(node % side), static_cast<int>(node / side));
}

float Carpet::node_from_children(int level, size_t node) const {
  const int side = nq_ >> level, below = side * 2;
  const int i = static_cast<int>(node % side), j = static_cast<int>(node / side);
  if (level - 1 >= base_) {
    const auto& c = hmax_[level - 1];
    const size_t a = static_cast<size_t>(2 * j) * below + 2 * i;
    return std::max({c[a], c[a + 1], c[a + below], c[a + below + 1]});
  }
  // The children are quads: the max over the node's 3 x 3 vertices.
  float m = -std::numeric_limits<float>::max();
  for (int b = 0; b <= 2; ++b)
    for (int a = 0; a <= 2; ++a) m = std::max(m, h_[idx(2 * i + a, 2 * j + b)]);
  return m;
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

template <typename Emit>
void Carpet::descend(int level, int qi, int qj, const CarpetView* view, Emit& emit) const {
  const int side = nq_ >> level;
  const size_t node = static_cast<size_t>(qj) * side + qi;
  // A quad's own test is the one emit makes at its corners.
  if (level == 0 && !view) {
    emit(qi, qj);
    return;
  }
  // The carpet over this node lies entirely under its lowest terrain: nothing to draw.
  const float top = node_max(level, node);
  if (top <= tmin_[level][node]) return;
  const int span = 1 << level;
  // What is drawn here lies between the resting carpet under the lowest terrain and
  // the higher of the carpet's top and the resting carpet under the highest terrain.
  if (view && !meets(view, x0_, y0_, s_.spacing, qi * span, qj * span, (qi + 1) * span, (qj + 1) * span,
                     tmin_[level][node] - s_.below, std::max(top, tmax_[level][node] - s_.below)))
    return;
  if (level == 0) {
    emit(qi, qj);
    return;
  }
  for (int b = 0; b < 2; ++b)
    for (int a = 0; a < 2; ++a) descend(level - 1, 2 * qi + a, 2 * qj + b, view, emit);
}

void Carpet::traverse(std::vector<uint32_t>& quads, const CarpetView* view) const {
  quads.clear();
  if (nq_ == 0) return;
  auto emit = [&](int qi, int qj) {
    // A quad is drawn when its carpet is above the terrain at a corner.
    const bool up = h_[idx(qi, qj)] > t_[idx(qi, qj)] || h_[idx(qi + 1, qj)] > t_[idx(qi + 1, qj)] ||
                    h_[idx(qi, qj + 1)] > t_[idx(qi, qj + 1)] || h_[idx(qi + 1, qj + 1)] > t_[idx(qi + 1, qj + 1)];
    if (up) quads.push_back(static_cast<uint32_t>(idx(qi, qj)));
  };
  descend(levels_ - 1, 0, 0, view, emit);
}

void Carpet::scan(std::vector<uint32_t>& quads, const CarpetView* view) const {
  quads.clear();
  for (int qj = 0; qj < nq_; ++qj)
    for (int qi = 0; qi < nq_; ++qi) {
      const size_t q = static_cast<size_t>(qj) * nq_ + qi;
      if (view && !meets(view, x0_, y0_, s_.spacing, qi, qj, qi + 1, qj + 1, tmin_[0][q] - s_.below,
                         std::max(quad_max(qi, qj), tmax_[0][q] - s_.below)))
        continue;
      bool up = false;
      for (int b = 0; b < 2; ++b)
        for (int a = 0; a < 2; ++a) up |= h_[idx(qi + a, qj + b)] > t_[idx(qi + a, qj + b)];
      if (up) quads.push_back(static_cast<uint32_t>(idx(qi, qj)));
    }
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

void write_carpet_mesh(const std::string& path, const Carpet& c, const std::vector<uint32_t>& quads) {
  // The vertices the quads use, numbered in order of first use.
  const int nv1 = c.vertices_x();
  std::unordered_map<uint32_t, uint32_t> number;
  std::vector<uint32_t> verts;
  std::vector<uint32_t> tris;
  auto use = [&](uint32_t v) {
    auto [it, fresh] = number.emplace(v, static_cast<uint32_t>(verts.size()));
    if (fresh) verts.push_back(v);
    return it->second;
  };
  for (uint32_t q : quads) {
    const uint32_t a = use(q), b = use(q + 1), cc = use(q + nv1 + 1), d = use(q + nv1);
    tris.insert(tris.end(), {a, b, cc, a, cc, d});
  }
  struct V {
    float x, y, z;
    Vec3 n;
    uint8_t cls;
    std::array<float, 2> u;
  };
  std::vector<V> vs;
  vs.reserve(verts.size());
  for (uint32_t v : verts) {
    const int i = static_cast<int>(v % nv1), j = static_cast<int>(v / nv1);
    vs.push_back({c.vertex_x(i), c.vertex_y(j), c.height(i, j), c.normal(i, j),
                  static_cast<uint8_t>(c.vertex_class(i, j)), c.velocity(i, j)});
  }
  const std::string ext = path.size() >= 4 ? path.substr(path.size() - 4) : "";
  if (ext == ".ply") {
    write_atomic(path, [&](std::ostream& out) {
      out << "ply\nformat binary_little_endian 1.0\ncomment rivulet carpet\n"
          << "element vertex " << vs.size() << "\nproperty float x\nproperty float y\nproperty float z\n"
          << "property float nx\nproperty float ny\nproperty float nz\nproperty uchar class\n"
          << "element face " << tris.size() / 3 << "\nproperty list uchar int vertex_indices\nend_header\n";
      for (const V& v : vs) {
        const float f[6] = {v.x, v.y, v.z, v.n.x, v.n.y, v.n.z};
        out.write(reinterpret_cast<const char*>(f), sizeof(f));
        out.put(static_cast<char>(v.cls));
      }
      for (size_t t = 0; t < tris.size(); t += 3) {
        out.put(3);
        const int32_t ix[3] = {int32_t(tris[t]), int32_t(tris[t + 1]), int32_t(tris[t + 2])};
        out.write(reinterpret_cast<const char*>(ix), sizeof(ix));
      }
    }, true);
  } else if (ext == ".obj") {
    write_atomic(path, [&](std::ostream& out) {
      out << "# rivulet carpet: " << vs.size() << " vertices, " << tris.size() / 3 << " triangles\n";
      for (const V& v : vs) out << "v " << v.x << ' ' << v.y << ' ' << v.z << '\n';
      for (const V& v : vs) out << "vn " << v.n.x << ' ' << v.n.y << ' ' << v.n.z << '\n';
      for (size_t t = 0; t < tris.size(); t += 3)
        out << "f " << tris[t] + 1 << "//" << tris[t] + 1 << ' ' << tris[t + 1] + 1 << "//" << tris[t + 1] + 1 << ' '
            << tris[t + 2] + 1 << "//" << tris[t + 2] + 1 << '\n';
    });
  } else if (ext == ".vtp") {
    write_atomic(path, [&](std::ostream& out) {
      out << "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"0.1\" byte_order=\"LittleEndian\">\n"
          << "<PolyData><Piece NumberOfPoints=\"" << vs.size() << "\" NumberOfPolys=\"" << tris.size() / 3 << "\">\n"
          << "<Points><DataArray type=\"Float32\" NumberOfComponents=\"3\" format=\"ascii\">\n";
      for (const V& v : vs) out << v.x << ' ' << v.y << ' ' << v.z << '\n';
      out << "</DataArray></Points>\n<PointData Normals=\"normal\">\n"
          << "<DataArray type=\"Float32\" Name=\"normal\" NumberOfComponents=\"3\" format=\"ascii\">\n";
      for (const V& v : vs) out << v.n.x << ' ' << v.n.y << ' ' << v.n.z << '\n';
      out << "</DataArray>\n<DataArray type=\"UInt8\" Name=\"class\" format=\"ascii\">\n";
      for (const V& v : vs) out << int(v.cls) << '\n';
      out << "</DataArray>\n<DataArray type=\"Float32\" Name=\"velocity\" NumberOfComponents=\"2\" format=\"ascii\">\n";
      for (const V& v : vs) out << v.u[0] << ' ' << v.u[1] << '\n';
      out << "</DataArray>\n</PointData>\n<Polys><DataArray type=\"Int32\" Name=\"connectivity\" format=\"ascii\">\n";
      for (size_t t = 0; t < tris.size(); t += 3) out << tris[t] << ' ' << tris[t + 1] << ' ' << tris[t + 2] << '\n';
      out << "</DataArray>\n<DataArray type=\"Int32\" Name=\"offsets\" format=\"ascii\">\n";
      for (size_t t = 3; t <= tris.size(); t += 3) out << t << '\n';
      out << "</DataArray></Polys>\n</Piece></PolyData>\n</VTKFile>\n";
    });
  } else if (ext == ".glb") {
    // glTF 2.0 binary: a JSON chunk describing one indexed triangle mesh and a BIN
    // chunk with the positions, normals and indices. glTF is y-up, so the node
    // turns rivulet's z-up world by -90 degrees about x.
    std::string bin;
    auto put = [&bin](const void* p, size_t n) { bin.append(static_cast<const char*>(p), n); };
    float lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
    for (size_t k = 0; k < vs.size(); ++k) {
      const float q[3] = {vs[k].x, vs[k].y, vs[k].z};
      for (int a = 0; a < 3; ++a) {
        lo[a] = k ? std::min(lo[a], q[a]) : q[a];
        hi[a] = k ? std::max(hi[a], q[a]) : q[a];
      }
      put(q, sizeof q);
    }
    const size_t normals_at = bin.size();
    for (const V& v : vs) {
      const float q[3] = {v.n.x, v.n.y, v.n.z};
      put(q, sizeof q);
    }
    const size_t indices_at = bin.size();
    put(tris.data(), tris.size() * sizeof(uint32_t));
    while (bin.size() % 4) bin.push_back('\0');
    std::ostringstream js;
    js.precision(9);  // min/max must bound the stored floats exactly
    js << "{\"asset\":{\"version\":\"2.0\",\"generator\":\"rivulet\"},\"scene\":0,\"scenes\":[{\"nodes\":[0]}],"
       << "\"nodes\":[{\"mesh\":0,\"rotation\":[-0.70710678,0,0,0.70710678]}],"
       << "\"meshes\":[{\"name\":\"carpet\",\"primitives\":[{\"attributes\":{\"POSITION\":0,\"NORMAL\":1},"
       << "\"indices\":2,\"mode\":4}]}],\"buffers\":[{\"byteLength\":" << bin.size() << "}],"
       << "\"bufferViews\":[{\"buffer\":0,\"byteOffset\":0,\"byteLength\":" << normals_at << ",\"target\":34962},"
       << "{\"buffer\":0,\"byteOffset\":" << normals_at << ",\"byteLength\":" << indices_at - normals_at
       << ",\"target\":34962},{\"buffer\":0,\"byteOffset\":" << indices_at
       << ",\"byteLength\":" << tris.size() * sizeof(uint32_t) << ",\"target\":34963}],"
       << "\"accessors\":[{\"bufferView\":0,\"componentType\":5126,\"count\":" << vs.size()
       << ",\"type\":\"VEC3\",\"min\":[" << lo[0] << ',' << lo[1] << ',' << lo[2] << "],\"max\":[" << hi[0] << ','
       << hi[1] << ',' << hi[2] << "]},{\"bufferView\":1,\"componentType\":5126,\"count\":" << vs.size()
       << ",\"type\":\"VEC3\"},{\"bufferView\":2,\"componentType\":5125,\"count\":" << tris.size()
       << ",\"type\":\"SCALAR\"}]}";
    std::string json = js.str();
    while (json.size() % 4) json.push_back(' ');
    write_atomic(path, [&](std::ostream& out) {
      auto u32 = [&out](uint32_t v) {
        const unsigned char b[4] = {static_cast<unsigned char>(v), static_cast<unsigned char>(v >> 8),
                                    static_cast<unsigned char>(v >> 16), static_cast<unsigned char>(v >> 24)};
        out.write(reinterpret_cast<const char*>(b), 4);
      };
      u32(0x46546C67u);  // "glTF"
      u32(2);
      u32(static_cast<uint32_t>(12 + 8 + json.size() + 8 + bin.size()));
      u32(static_cast<uint32_t>(json.size()));
      u32(0x4E4F534Au);  // "JSON"
      out << json;
      u32(static_cast<uint32_t>(bin.size()));
      u32(0x004E4942u);  // "BIN"
      out.write(bin.data(), static_cast<std::streamsize>(bin.size()));
    }, true);
  } else {
    throw UserError(path, "unknown carpet mesh format (expected .ply, .obj, .vtp or .glb)");
  }
}

}  // namespace rivulet
