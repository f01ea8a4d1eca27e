#include <algorithm>
#include <cmath>
#include <limits>

#include "rivulet/terrain.h"

namespace rivulet {

Heightfield::Heightfield(int nx, int ny, double dx, double dy, double x0, double y0,
                         std::vector<float> heights)
    : nx_(nx), ny_(ny), dx_(dx), dy_(dy), x0_(x0), y0_(y0), inv_dx_(1.0 / dx), inv_dy_(1.0 / dy),
      h_(std::move(heights)) {
  if (nx < 2 || ny < 2) throw UserError("", "terrain needs at least 2 x 2 samples");
  if (!(dx > 0) || !(dy > 0)) throw UserError("", "terrain cell size must be > 0");
  if (h_.size() != static_cast<size_t>(nx) * ny)
    throw UserError("", "terrain height count does not match its size");
  finish();
}

void Heightfield::finish() {
  // Valid range, then the hole level, then the Lipschitz bound over cell edges:
  // the bilinear interpolant's partial derivatives are convex combinations of
  // the edge differences, so the largest edge slope per axis bounds them.
  float lo = std::numeric_limits<float>::max(), hi = std::numeric_limits<float>::lowest();
  size_t holes = 0;
  for (float v : h_) {
    if (std::isnan(v)) {
      ++holes;
      continue;
    }
    if (!std::isfinite(v)) throw UserError("", "terrain contains an infinite height");
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  if (holes == h_.size()) throw UserError("", "terrain has no valid height (all samples are holes)");
  min_ = lo;
  max_ = hi;
  hole_ = lo - std::max(100.0f, hi - lo);
  for (float& v : h_)
    if (std::isnan(v)) v = hole_;
  double sx = 0, sy = 0;
  for (int j = 0; j < ny_; ++j)
    for (int i = 0; i + 1 < nx_; ++i) sx = std::max(sx, std::abs(double(at(i + 1, j)) - at(i, j)));
  for (int j = 0; j + 1 < ny_; ++j)
    for (int i = 0; i < nx_; ++i) sy = std::max(sy, std::abs(double(at(i, j + 1)) - at(i, j)));
  sx /= dx_;
  sy /= dy_;
  slope_bound_ = static_cast<float>(std::sqrt(sx * sx + sy * sy) * 1.0001);
  // The same bound per cell (from its own four edges), then the maximum per tile.
  tiles_x_ = (nx_ - 2) / kTile + 1;
  tiles_y_ = (ny_ - 2) / kTile + 1;
  tile_slope_.assign(static_cast<size_t>(tiles_x_) * tiles_y_, 0.0f);
  for (int j = 0; j + 1 < ny_; ++j)
    for (int i = 0; i + 1 < nx_; ++i) {
      const double cx = std::max(std::abs(double(at(i + 1, j)) - at(i, j)),
                                 std::abs(double(at(i + 1, j + 1)) - at(i, j + 1))) / dx_;
      const double cy = std::max(std::abs(double(at(i, j + 1)) - at(i, j)),
                                 std::abs(double(at(i + 1, j + 1)) - at(i + 1, j))) / dy_;
      float& t = tile_slope_[static_cast<size_t>(j / kTile) * tiles_x_ + i / kTile];
      t = std::max(t, static_cast<float>(std::sqrt(cx * cx + cy * cy) * 1.0001));
    }
}

float Heightfield::slope_bound(float xa, float ya, float xb, float yb) const {
  // Cells the rectangle touches (outside the extent the height is clamped to the
  // border, which only flattens it).
  const double ua = (std::min(xa, xb) - x0_) * inv_dx_, ub = (std::max(xa, xb) - x0_) * inv_dx_;
  const double va = (std::min(ya, yb) - y0_) * inv_dy_, vb = (std::max(ya, yb) - y0_) * inv_dy_;
  if (!(ua == ua && ub == ub && va == va && vb == vb)) return slope_bound_;  // NaN
  const int i0 = static_cast<int>(std::clamp(std::floor(ua), 0.0, double(nx_ - 2)));
  const int i1 = static_cast<int>(std::clamp(std::floor(ub), 0.0, double(nx_ - 2)));
  const int j0 = static_cast<int>(std::clamp(std::floor(va), 0.0, double(ny_ - 2)));
  const int j1 = static_cast<int>(std::clamp(std::floor(vb), 0.0, double(ny_ - 2)));
  const int ti0 = i0 / kTile, ti1 = i1 / kTile, tj0 = j0 / kTile, tj1 = j1 / kTile;
  if ((ti1 - ti0 + 1) * (tj1 - tj0 + 1) > 64) return slope_bound_;
  float b = 0;
  for (int tj = tj0; tj <= tj1; ++tj)
    for (int ti = ti0; ti <= ti1; ++ti) b = std::max(b, tile_slope_[static_cast<size_t>(tj) * tiles_x_ + ti]);
  return b;
}

Vec3 Heightfield::normal(float x, float y) const {
  float gx, gy;
  height_grad(x, y, gx, gy);
  return normalize(Vec3{-gx, -gy, 1.0f});
}

std::array<float, 2> Heightfield::min_max(float xa, float ya, float xb, float yb) const {
  auto col = [&](double x) {
    return std::clamp(static_cast<int>(std::floor((x - x0_) / dx_)), 0, nx_ - 1);
  };
  auto row = [&](double y) {
    return std::clamp(static_cast<int>(std::floor((y - y0_) / dy_)), 0, ny_ - 1);
  };
  int i0 = col(std::min(xa, xb)), i1 = std::min(col(std::max(xa, xb)) + 1, nx_ - 1);
  int j0 = row(std::min(ya, yb)), j1 = std::min(row(std::max(ya, yb)) + 1, ny_ - 1);
  float lo = std::numeric_limits<float>::max(), hi = std::numeric_limits<float>::lowest();
  for (int j = j0; j <= j1; ++j)
    for (int i = i0; i <= i1; ++i) {
      lo = std::min(lo, at(i, j));
      hi = std::max(hi, at(i, j));
    }
  return {lo, hi};
}

namespace {

// The search along one path a + t d (t in [0, 1]) for a sphere of radius r, one piece
// between grid lines at a time. Bisection runs between a clear parameter lo and a
// parameter hi inside, until the bracket is shorter than the tolerance along the path
// (len: the path's length) or the iterations are spent.
class ContactSearch {
 public:
  ContactSearch(const Heightfield& hf, Vec3 a, Vec3 d, float r, float len, int iterations, float tolerance)
      : hf_(hf), a_(a), d_(d), r_(r), len_(len), iterations_(iterations), tolerance_(tolerance) {}

  // The clearance read from the surface at t.
  float surface(float t) const { return hf_.clearance(a_ + t * d_, r_); }

  // One piece [t0, t1] of the path, inside one cell, with its clearance gs, gm, g1 at
  // start, middle and end; `sample` reads the clearance on the piece. Inside a cell
  // the bilinear height along a straight line is a quadratic in t, so the clearance
  // on the piece is the quadratic through those three values: where it is convex its
  // minimum is at the vertex, which is checked too. No ridge top between two samples
  // can be stepped over. Returns the contact's t, or -1 when the piece is clear.
  template <class Sample>
  float piece(float t0, float t1, float gs, float gm, float g1, Sample&& sample) {
    q0_ = gs;
    qm_ = gm;
    q1_ = g1;
    qa_ = t0;
    qw_ = 1.0f / (t1 - t0);
    const float tm = 0.5f * (t0 + t1);
    if (gm < 0) return bisect(t0, tm);
    float t_clear = tm;
    const float curv = gs - 2 * gm + g1;  // > 0: the clearance is convex on the piece
    if (curv > 0) {
      const float tv = tm - 0.25f * (t1 - t0) * (g1 - gs) / curv;
      if (tv > t0 && tv < t1) {
        if (sample(tv) < 0) return bisect(tv < tm ? t0 : tm, tv);
        if (tv > tm) t_clear = tv;
      }
    }
    if (g1 < 0) return bisect(t_clear, t1);
    return -1.0f;
  }

 private:
  // The piece's quadratic: exactly the clearance inside one piece (rounding aside).
  float model(float t) const {
    const float u = (t - qa_) * qw_;  // 0 at t0, 1 at t1
    return 2 * (u - 0.5f) * (u - 1) * q0_ - 4 * u * (u - 1) * qm_ + 2 * u * (u - 0.5f) * q1_;
  }
  template <class G>
  float halve(float lo, float hi, G&& g) const {
    for (int it = 0; it < iterations_ && (hi - lo) * len_ > tolerance_; ++it) {
      const float mid = 0.5f * (lo + hi);
      (g(mid) < 0 ? hi : lo) = mid;
    }
    return lo;
  }
  // Halves on the piece's quadratic; the surface is read again only to confirm the
  // result is clear (rounding), else the bisection reruns on the surface itself.
  float bisect(float lo0, float hi0) const {
    const float lo = halve(lo0, hi0, [this](float t) { return model(t); });
    if (lo == lo0 || surface(lo) >= 0) return lo;  // lo0 is known clear
    return halve(lo0, hi0, [this](float t) { return surface(t); });
  }

  const Heightfield& hf_;
  const Vec3 a_, d_;
  const float r_, len_;
  const int iterations_;
  const float tolerance_;
  float q0_ = 0, qm_ = 0, q1_ = 0, qa_ = 0, qw_ = 1;  // the piece's quadratic, from t0 to t1
};

}  // namespace

float Heightfield::first_contact(Vec3 a, Vec3 b, float r, int iterations, float tolerance) const {
  const Vec3 d = b - a;
  if (!std::isfinite(a.x + a.y + a.z + b.x + b.y + b.z)) return -1.0f;  // removed later
  // Conservative early out: along the segment the clearance g(t) can fall at most
  // by |dz| + L * |d_horizontal| (L = the local slope bound), so a large start
  // clearance proves the path clear without sampling.
  const float dh = std::sqrt(d.x * d.x + d.y * d.y);
  const float g0 = clearance(a, r);
  if (g0 < 0) return 0.0f;
  const float fall = std::abs(d.z);
  if (g0 > fall + slope_bound_ * dh) return -1.0f;  // the global bound is free
  if (g0 > fall && g0 > fall + slope_bound(a.x, a.y, b.x, b.y) * dh) return -1.0f;
  const float len = std::sqrt(dh * dh + d.z * d.z);
  ContactSearch search(*this, a, d, r, len, iterations, tolerance);
  auto surface = [&](float t) { return search.surface(t); };
  // A path inside one cell, the common case (a step moves a particle far less than a
  // cell): its one piece's clearance g0 + t (c1 + t c2) comes from the cell's corners,
  // with no more lookups.
  const double ua = (a.x - x0_) * inv_dx_, va = (a.y - y0_) * inv_dy_;
  const double ub = (b.x - x0_) * inv_dx_, vb = (b.y - y0_) * inv_dy_;
  const double ci = std::floor(ua), cj = std::floor(va);
  if (ci >= 0 && cj >= 0 && ci <= nx_ - 2 && cj <= ny_ - 2 && ub >= ci && ub <= ci + 1 && vb >= cj &&
      vb <= cj + 1) {
    const float* r0 = &h_[static_cast<size_t>(cj) * nx_ + static_cast<size_t>(ci)];
    const float* r1 = r0 + nx_;
    const float fu = static_cast<float>(ua - ci), fv = static_cast<float>(va - cj);
    const float du = static_cast<float>(ub - ua), dv = static_cast<float>(vb - va);
    float c1, c2;
    detail::cell_path_quadratic(r0[0], r0[1], r1[0], r1[1], fu, fv, du, dv, d.z, c1, c2);
    auto g = [&](float t) { return g0 + t * (c1 + t * c2); };
    // The end is read from the surface, so that a path judged clear ends clear of
    // it to the last bit (the quadratic rounds differently at large heights).
    return search.piece(0.0f, 1.0f, g0, g(0.5f), surface(1.0f), g);
  }
  // Otherwise walk the pieces of the path between grid-line crossings.
  auto line_t = [](float p, float dp, double o, double cell, double k) {
    return dp == 0 ? 2.0f : static_cast<float>((o + k * cell - p) / dp);
  };
  const int sx = d.x > 0 ? 1 : -1, sy = d.y > 0 ? 1 : -1;
  double kx = sx > 0 ? std::floor(ua) + 1 : std::ceil(ua) - 1;
  double ky = sy > 0 ? std::floor(va) + 1 : std::ceil(va) - 1;
  float tx = line_t(a.x, d.x, x0_, dx_, kx), ty = line_t(a.y, d.y, y0_, dy_, ky);
  // A path crossing more grid lines than the terrain has leaves it; past that the
  // walk is capped (heights outside are the clamped border).
  int budget = 2 * (nx_ + ny_) + 8;
  float t0 = 0.0f, gs = g0;
  for (;;) {
    float t1 = std::min({tx, ty, 1.0f});
    if (--budget <= 0) t1 = 1.0f;
    if (tx <= t1) tx = line_t(a.x, d.x, x0_, dx_, kx += sx);
    if (ty <= t1) ty = line_t(a.y, d.y, y0_, dy_, ky += sy);
    if (t1 <= t0) continue;
    const float g1 = surface(t1);
    const float hit = search.piece(t0, t1, gs, surface(0.5f * (t0 + t1)), g1, surface);
    if (hit >= 0) return hit;
    if (t1 >= 1.0f) return -1.0f;
    t0 = t1;
    gs = g1;
  }
}

std::array<double, 6> Heightfield::grid_geotransform() const {
  if (!georeferenced) return {x0_ - 0.5 * dx_, dx_, 0, y1() + 0.5 * dy_, 0, -dy_};
  // geotransform is the source raster's, with its origin moved to the crop: the first
  // kept sample is the centre of its pixel, and a sample spans `stride` source pixels.
  const auto& g = geotransform;
  const double st = stride;
  return {g[0] + 0.5 * g[1] * (1 - st), g[1] * st, 0, g[3] + 0.5 * g[5] * (1 - st), 0, g[5] * st};
}

}  // namespace rivulet
