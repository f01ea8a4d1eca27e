#include "rivulet/sources.h"

#include <algorithm>
#include <memory>
#include <cmath>
#include <limits>
#include <queue>
#include <string>

namespace rivulet {

namespace {

// True when the segment p -> q crosses segment a -> b (proper or touching).
bool crosses(double px, double py, double qx, double qy, const Point2& a, const Point2& b) {
  auto orient = [](double ax, double ay, double bx, double by, double cx, double cy) {
    const double v = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax);
    return (v > 0) - (v < 0);
  };
  const int o1 = orient(px, py, qx, qy, a[0], a[1]), o2 = orient(px, py, qx, qy, b[0], b[1]);
  const int o3 = orient(a[0], a[1], b[0], b[1], px, py), o4 = orient(a[0], a[1], b[0], b[1], qx, qy);
  return o1 != o2 && o3 != o4;
}

bool crosses_any_wall(const Model& m, double px, double py, double qx, double qy) {
  for (const DamSettings& d : m.dams)
    for (size_t v = 1; v < d.line.size(); ++v)
      if (crosses(px, py, qx, qy, d.line[v - 1], d.line[v])) return true;
  return false;
}

// Distance from (x, y) to the nearest wall axis (m) and that wall's half thickness.
double wall_clearance(const Model& m, double x, double y) {
  double best = std::numeric_limits<double>::infinity();
  for (const DamSettings& d : m.dams)
    for (size_t v = 1; v < d.line.size(); ++v) {
      const double ax = d.line[v - 1][0], ay = d.line[v - 1][1];
      const double ex = d.line[v][0] - ax, ey = d.line[v][1] - ay;
      const double f = std::clamp(((x - ax) * ex + (y - ay) * ey) / (ex * ex + ey * ey), 0.0, 1.0);
      best = std::min(best, std::hypot(x - ax - f * ex, y - ay - f * ey) - 0.5 * d.thickness);
    }
  return best;
}

double node_x(const Heightfield& t, int i) { return t.x0() + i * t.dx(); }
double node_y(const Heightfield& t, int j) { return t.y0() + j * t.dy(); }

// The terrain samples a reservoir fills.
struct FilledSamples {
  std::vector<uint8_t> in;             // 1 where filled, j * nx + i
  int i0 = 0, i1 = 0, j0 = 0, j1 = 0;  // the box of the filled samples
};

// One terrain cell's corner heights, h[cv][cu], and where its bilinear surface's
// sublevel set (below `level`) falls apart: two diagonal corners below the level, the
// other two at or above it and the saddle between them at or above it too. Then the
// water of each low corner lies in that corner's quadrant about the saddle (us, vs).
struct CellShape {
  double h[2][2];
  bool split = false;
  double us = 0, vs = 0;
  CellShape(const Heightfield& t, int i, int j, double level) {
    h[0][0] = t.at(i, j), h[0][1] = t.at(i + 1, j), h[1][0] = t.at(i, j + 1), h[1][1] = t.at(i + 1, j + 1);
    const bool lo00 = h[0][0] < level, lo10 = h[0][1] < level, lo01 = h[1][0] < level, lo11 = h[1][1] < level;
    if ((lo00 && lo11 && !lo10 && !lo01) || (lo10 && lo01 && !lo00 && !lo11)) {
      const double d = h[0][0] - h[0][1] - h[1][0] + h[1][1];  // nonzero here
      const double saddle = (h[0][0] * h[1][1] - h[0][1] * h[1][0]) / d;
      if (saddle >= level) {
        split = true;
        us = (h[0][0] - h[1][0]) / d;
        vs = (h[0][0] - h[0][1]) / d;
      }
    }
  }
  double height(double u, double v) const {
    const double a = h[0][0] + (h[0][1] - h[0][0]) * u, b = h[1][0] + (h[1][1] - h[1][0]) * u;
    return a + (b - a) * v;
  }
  // Whether the water at (u, v) (a point below the level) is that of corner (cu, cv).
  bool reaches(double u, double v, int cu, int cv) const {
    return !split || ((u < us) == (cu == 0) && (v < vs) == (cv == 0));
  }
};

// The lowest of the four samples around the reservoir point that lies below the level
// and is reached from the point without crossing a wall; false when none is.
bool seed_sample(const Model& m, const DamSettings& d, int& si, int& sj) {
  const Heightfield& t = m.terrain;
  const int nx = t.nx(), ny = t.ny();
  const double fi = (d.reservoir[0] - t.x0()) / t.dx(), fj = (d.reservoir[1] - t.y0()) / t.dy();
  double lowest = d.water_level;
  for (int j = static_cast<int>(std::floor(fj)); j <= static_cast<int>(std::floor(fj)) + 1; ++j)
    for (int i = static_cast<int>(std::floor(fi)); i <= static_cast<int>(std::floor(fi)) + 1; ++i)
      if (i >= 0 && j >= 0 && i < nx && j < ny && t.at(i, j) < lowest &&
          !crosses_any_wall(m, d.reservoir[0], d.reservoir[1], node_x(t, i), node_y(t, j))) {
        lowest = t.at(i, j);
        si = i, sj = j;
      }
  return si >= 0;
}

// Flood fill over the terrain's samples from (si, sj): below the level and not across
// a wall, to the four neighbours, and to a diagonal one where the cell between holds
// one body of water (the bilinear surface's saddle below the level).
FilledSamples flood_fill(const Model& m, double level, int si, int sj) {
  const Heightfield& t = m.terrain;
  const int nx = t.nx(), ny = t.ny();
  FilledSamples f;
  std::vector<uint8_t>& in = f.in;
  in.assign(static_cast<size_t>(nx) * ny, 0);
  std::queue<std::pair<int, int>> todo;
  todo.push({si, sj});
  in[static_cast<size_t>(sj) * nx + si] = 1;
  int i0 = si, i1 = si, j0 = sj, j1 = sj;
  while (!todo.empty()) {
    const auto [i, j] = todo.front();
    todo.pop();
    i0 = std::min(i0, i), i1 = std::max(i1, i), j0 = std::min(j0, j), j1 = std::max(j1, j);
    const int di[8] = {1, -1, 0, 0, 1, -1, 1, -1}, dj[8] = {0, 0, 1, -1, 1, 1, -1, -1};
    for (int q = 0; q < 8; ++q) {
      const int a = i + di[q], b = j + dj[q];
      if (a < 0 || b < 0 || a >= nx || b >= ny) continue;
      uint8_t& c = in[static_cast<size_t>(b) * nx + a];
      if (c || t.at(a, b) >= level) continue;
      if (q >= 4 && CellShape(t, std::min(i, a), std::min(j, b), level).split) continue;
      if (crosses_any_wall(m, node_x(t, i), node_y(t, j), node_x(t, a), node_y(t, b))) continue;
      c = 1;
      todo.push({a, b});
    }
  }
  f.i0 = i0, f.i1 = i1, f.j0 = j0, f.j1 = j1;
  return f;
}

// The water body of a reservoir in plan: the points inside the terrain's extent,
// outside every wall's body, whose ground lies below the level and whose water is
// that of a filled corner of their terrain cell not across a wall from them.
class WaterBody {
 public:
  WaterBody(const Model& m, const FilledSamples& f, double level) : m_(m), t_(m.terrain), f_(f), level_(level) {}

  // Whether (x, y) is under the reservoir's water; its ground height h (the bilinear
  // surface, in double) when it is.
  bool wet(double x, double y, double& h) const {
    if (!(x >= t_.x0() && x <= t_.x1() && y >= t_.y0() && y <= t_.y1())) return false;
    const double u = (x - t_.x0()) / t_.dx(), v = (y - t_.y0()) / t_.dy();
    const int i = std::clamp(static_cast<int>(std::floor(u)), 0, t_.nx() - 2);
    const int j = std::clamp(static_cast<int>(std::floor(v)), 0, t_.ny() - 2);
    bool any = false;
    for (int c = 0; c < 4; ++c) any = any || filled(i + (c & 1), j + (c >> 1));
    if (!any) return false;
    const CellShape cell(t_, i, j, level_);
    const double fu = u - i, fv = v - j;
    h = cell.height(fu, fv);
    if (!(h < level_) || wall_clearance(m_, x, y) < 0) return false;
    for (int c = 0; c < 4; ++c) {
      const int ci = i + (c & 1), cj = j + (c >> 1);
      if (filled(ci, cj) && cell.reaches(fu, fv, c & 1, c >> 1) &&
          !crosses_any_wall(m_, node_x(t_, ci), node_y(t_, cj), x, y))
        return true;
    }
    return false;
  }

  // Whether any terrain cell the world box [xa, xb] x [ya, yb] touches has a filled corner.
  bool near(double xa, double ya, double xb, double yb) const {
    const int ia = std::max(static_cast<int>(std::floor((xa - t_.x0()) / t_.dx())), 0);
    const int ib = std::min(static_cast<int>(std::floor((xb - t_.x0()) / t_.dx())) + 1, t_.nx() - 1);
    const int ja = std::max(static_cast<int>(std::floor((ya - t_.y0()) / t_.dy())), 0);
    const int jb = std::min(static_cast<int>(std::floor((yb - t_.y0()) / t_.dy())) + 1, t_.ny() - 1);
    for (int j = ja; j <= jb; ++j)
      for (int i = ia; i <= ib; ++i)
        if (filled(i, j)) return true;
    return false;
  }

 private:
  bool filled(int i, int j) const { return f_.in[static_cast<size_t>(j) * t_.nx() + i] != 0; }
  const Model& m_;
  const Heightfield& t_;
  const FilledSamples& f_;
  double level_;
};

// The lattice's frame: horizontal axes e (along the wall segment nearest the
// reservoir point) and n (across it, toward the reservoir), origin on that segment's
// face on the reservoir's side, the cells along e aligned to the projection of the
// terrain's origin. A straight wall's face is then a boundary between lattice cells,
// and a wall along a terrain axis keeps the cells aligned to the terrain's extent.
struct Frame {
  double ox = 0, oy = 0, ex = 1, ey = 0, nx = 0, ny = 1, u0 = 0;
  Frame(const Heightfield& t, const DamSettings& d) {
    double best = std::numeric_limits<double>::infinity();
    const double px = d.reservoir[0], py = d.reservoir[1];
    for (size_t v = 1; v < d.line.size(); ++v) {
      const double ax = d.line[v - 1][0], ay = d.line[v - 1][1];
      const double sx = d.line[v][0] - ax, sy = d.line[v][1] - ay, l = std::hypot(sx, sy);
      const double f = std::clamp(((px - ax) * sx + (py - ay) * sy) / (l * l), 0.0, 1.0);
      const double dist = std::hypot(px - ax - f * sx, py - ay - f * sy);
      if (!(dist < best)) continue;
      best = dist;
      ex = sx / l, ey = sy / l;
      const double side = -(px - ax) * ey + (py - ay) * ex >= 0 ? 1.0 : -1.0;
      nx = -ey * side, ny = ex * side;
      ox = ax + 0.5 * d.thickness * nx, oy = ay + 0.5 * d.thickness * ny;
    }
    u0 = (t.x0() - ox) * ex + (t.y0() - oy) * ey;
  }
  double x(double u, double v) const { return ox + u * ex + v * nx; }
  double y(double u, double v) const { return oy + u * ey + v * ny; }
  double u(double x, double y) const { return (x - ox) * ex + (y - oy) * ey; }
  double v(double x, double y) const { return (x - ox) * nx + (y - oy) * ny; }
};

constexpr int kSub = 8;     // quadrature squares per column side
constexpr int kRefine = 4;  // halvings of a square that a terrain edge or a wall face crosses

// The water of a reservoir over its lattice's columns (squares of side 2r in plan),
// integrated on kSub x kSub squares per column by the midpoint rule, which is exact
// for the bilinear surface where a square lies wholly in the water; a square that a
// terrain edge or a wall face crosses is split in four, kRefine times over (there
// the water's depth jumps to zero). Where the water's edge is the shore, the depth
// falls to zero continuously and the midpoint rule errs little.
class Columns {
 public:
  Columns(const Model& m, const WaterBody& body, const Frame& fr, double level, double dd)
      : m_(m), body_(body), fr_(fr), level_(level), dd_(dd), sub_(dd / kSub) {}

  // The water over column (a, b) (m^3) and whether it lies wholly under water in plan.
  double water(int64_t a, int64_t b, bool& whole) const {
    whole = false;
    const double u = fr_.u0 + static_cast<double>(a) * dd_, v = static_cast<double>(b) * dd_;
    double xa = std::numeric_limits<double>::infinity(), xb = -xa, ya = xa, yb = -xa;
    for (int c = 0; c < 4; ++c) {
      const double x = fr_.x(u + (c & 1) * dd_, v + (c >> 1) * dd_), y = fr_.y(u + (c & 1) * dd_, v + (c >> 1) * dd_);
      xa = std::min(xa, x), xb = std::max(xb, x), ya = std::min(ya, y), yb = std::max(yb, y);
    }
    if (!body_.near(xa, ya, xb, yb)) return 0;
    double w = 0;
    bool all = true;
    for (int q = 0; q < kSub; ++q)
      for (int p = 0; p < kSub; ++p) w += square(u + (p + 0.5) * sub_, v + (q + 0.5) * sub_, sub_, kRefine, all);
    whole = all;
    return w;
  }
  // The centre of column (a, b) and, when it lies in the water, the ground there.
  bool centre(int64_t a, int64_t b, double& x, double& y, double& ground) const {
    const double u = fr_.u0 + (static_cast<double>(a) + 0.5) * dd_, v = (static_cast<double>(b) + 0.5) * dd_;
    x = fr_.x(u, v), y = fr_.y(u, v);
    return body_.wet(x, y, ground);
  }

 private:
  // The water over the square of side s centred at (u, v) (m^3); `all` false when a
  // point it was read at is dry.
  double square(double u, double v, double s, int refine, bool& all) const {
    const double x = fr_.x(u, v), y = fr_.y(u, v);
    if (refine > 0 && edge_distance(x, y) < 0.7072 * s) {
      double w = 0;
      for (int c = 0; c < 4; ++c)
        w += square(u + ((c & 1) - 0.5) * 0.5 * s, v + ((c >> 1) - 0.5) * 0.5 * s, 0.5 * s, refine - 1, all);
      return w;
    }
    double h = 0;
    if (body_.wet(x, y, h)) return (level_ - h) * s * s;
    all = false;
    return 0;
  }
  // Distance from (x, y) to the nearest edge of the terrain or face of a wall.
  double edge_distance(double x, double y) const {
    const Heightfield& t = m_.terrain;
    const double e = std::min(std::min(std::abs(x - t.x0()), std::abs(t.x1() - x)),
                              std::min(std::abs(y - t.y0()), std::abs(t.y1() - y)));
    return std::min(e, std::abs(wall_clearance(m_, x, y)));  // infinite without walls
  }
  const Model& m_;
  const WaterBody& body_;
  const Frame& fr_;
  double level_, dd_, sub_;
};

// The particles of the reservoir: columns on a square lattice of spacing 2r in plan
// (Frame), each a stack of touching particles standing on the ground at the column's
// centre (the lowest r above it, as the terrain collision measures clearance). A
// column holds particles only when its centre lies in the water (in the water body in
// plan, below the level): a midpoint rule in plan. A column of depth D at its centre
// holds n particles, floor(D / 2r) <= n <= ceil(D / 2r): every cube of the stack that
// lies below the level holds one (where the whole column lies in the water in plan),
// and no particle's centre lies more than r above the level. Between those bounds
// the columns are given their extra particle in the order of the water they hold
// beyond their particles (its volume / (2r)^3 - n, largest first; equal ones in an
// order that spreads them evenly), until the particles' volume is the geometric
// volume (to half a particle) or no column can take one. On flat ground whose depth
// is not a multiple of 2r the water's surface is then rough by 2r, and the volume is
// right. The geometric volume and the wetted area (of the columns holding particles)
// go to `out`. Throws past max_particles.
std::vector<Vec3> lattice(const Model& m, const DamSettings& d, const FilledSamples& f, ReservoirFill& out) {
  const Heightfield& t = m.terrain;
  const double level = d.water_level;
  const double r = d.radius, dd = 2 * r, cell = dd * dd * dd;
  const WaterBody body(m, f, level);
  const Frame fr(t, d);
  const Columns cols(m, body, fr, level, dd);
  auto too_many = [&] {
    throw UserError("", "dams: the reservoir of '" + d.name + "' needs more than " + std::to_string(d.max_particles) +
                            " particles (max_particles); expected a larger radius, a lower "
                            "water_level or a higher max_particles");
  };
  // The columns over the filled samples' box and one terrain cell around it.
  const double xa = node_x(t, std::max(f.i0 - 1, 0)), xb = node_x(t, std::min(f.i1 + 1, t.nx() - 1));
  const double ya = node_y(t, std::max(f.j0 - 1, 0)), yb = node_y(t, std::min(f.j1 + 1, t.ny() - 1));
  double ua = std::numeric_limits<double>::infinity(), ub = -ua, va = ua, vb = -ua;
  for (int c = 0; c < 4; ++c) {
    const double x = c & 1 ? xb : xa, y = c & 2 ? yb : ya;
    ua = std::min(ua, fr.u(x, y)), ub = std::max(ub, fr.u(x, y));
    va = std::min(va, fr.v(x, y)), vb = std::max(vb, fr.v(x, y));
  }
  const auto a0 = static_cast<int64_t>(std::floor((ua - fr.u0) / dd)) - 1;
  const auto a1 = static_cast<int64_t>(std::ceil((ub - fr.u0) / dd)) + 1;
  const auto b0 = static_cast<int64_t>(std::floor(va / dd)) - 1, b1 = static_cast<int64_t>(std::ceil(vb / dd)) + 1;

  // The geometric volume; the columns whose centre lies in the water, each with the
  // particles it must hold (lo), may hold (hi) and the water it holds in cells.
  struct Column {
    int64_t a, b;
    double x, y, ground, cells;
    int64_t lo, hi, n;
  };
  std::vector<Column> columns;
  double geometric = 0;
  int64_t placed = 0;
  for (int64_t b = b0; b < b1; ++b)
    for (int64_t a = a0; a < a1; ++a) {
      bool whole = false;
      const double w = cols.water(a, b, whole);
      geometric += w;
      Column c{a, b, 0, 0, 0, w / cell, 0, 0, 0};
      if (!cols.centre(a, b, c.x, c.y, c.ground)) continue;
      // The depth in cells, exact multiples kept exact (to a millionth of a cell).
      const double depth = (level - c.ground) / dd;
      c.hi = static_cast<int64_t>(std::ceil(depth - 1e-6));
      c.lo = whole ? std::min(c.hi, static_cast<int64_t>(std::floor(depth + 1e-6))) : 0;
      c.n = c.lo;
      if (c.hi <= 0) continue;
      placed += c.lo;
      if (placed > d.max_particles) too_many();
      columns.push_back(c);
    }
  out.geometric_volume += geometric;
  const double vol = particle_volume(d.radius);
  const auto target = static_cast<int64_t>(std::floor(geometric / vol + 0.5));

  // The extra particles, each column's in turn: the water beyond the particles it
  // would hold (in 2^-20 of a cell, so that equal columns tie), then a hash of the
  // column, then the column.
  struct Extra {
    int64_t want;
    uint64_t tie;
    uint32_t column;
  };
  std::vector<Extra> extras;
  for (size_t k = 0; k < columns.size(); ++k) {
    const Column& c = columns[k];
    const uint64_t tie = mix_seed(static_cast<uint64_t>(c.a) * 0x9e3779b97f4a7c15ull, static_cast<uint64_t>(c.b));
    for (int64_t n = c.lo; n < c.hi; ++n)
      extras.push_back({std::llround((c.cells - static_cast<double>(n)) * 1048576.0), tie, static_cast<uint32_t>(k)});
  }
  const auto take = static_cast<size_t>(
      std::clamp<int64_t>(target - placed, 0, static_cast<int64_t>(extras.size())));
  std::nth_element(extras.begin(), extras.begin() + static_cast<std::ptrdiff_t>(take), extras.end(),
                   [](const Extra& p, const Extra& q) {
                     if (p.want != q.want) return p.want > q.want;
                     return p.tie != q.tie ? p.tie < q.tie : p.column < q.column;
                   });
  for (size_t k = 0; k < take; ++k) ++columns[extras[k].column].n;
  placed += static_cast<int64_t>(take);
  if (placed > d.max_particles) too_many();

  // Each column's particles from the bottom up: the lowest clear of the ground by four
  // units in the last place of z (so that the clearance reads >= 0 however the
  // height's arithmetic is rounded where it is evaluated), the others 2r apart.
  std::vector<Vec3> pts;
  pts.reserve(static_cast<size_t>(placed));
  const auto rf = static_cast<float>(r);
  for (const Column& c : columns) {
    if (c.n <= 0) continue;
    out.area += dd * dd;
    const auto x = static_cast<float>(c.x), y = static_cast<float>(c.y);
    Vec3 q{x, y, static_cast<float>(c.ground + r)};
    for (int guard = 0; guard < 8; ++guard) {
      const float mag = std::max(std::abs(q.z), rf);
      const float margin = 4 * (std::nextafter(mag, INFINITY) - mag);
      const float g = t.clearance(q, rf);
      if (g >= margin) break;
      q.z += margin - g;
    }
    const double base = q.z;
    for (int64_t k = 0; k < c.n; ++k) pts.push_back({x, y, static_cast<float>(base + static_cast<double>(k) * dd)});
  }
  return pts;
}

}  // namespace

ReservoirFill fill_reservoir(const Model& m, const DamSettings& d, State& s) {
  ReservoirFill out;
  int si = -1, sj = -1;
  if (!seed_sample(m, d, si, sj)) return out;
  const FilledSamples f = flood_fill(m, d.water_level, si, sj);
  const std::vector<Vec3> pts = lattice(m, d, f, out);
  const float vol = particle_volume(d.radius);
  const float mass = m.sph.rest_density * vol;
  for (const Vec3& q : pts) {
    s.p.push(q, {0, 0, 0}, d.radius, mass, s.next_id++);
    s.p.density.back() = m.sph.rest_density;
    s.counters.volume_emitted += vol;
    ++s.counters.emitted;
  }
  out.particles = pts.size();
  out.particle_volume = static_cast<double>(pts.size()) * vol;
  return out;
}

EmissionSpace::EmissionSpace(const Particles& p, double xa, double ya, double xb, double yb, float reach) {
  for (size_t k = 0; k < p.size(); ++k)
    if (p.x[k] >= xa - reach && p.x[k] <= xb + reach && p.y[k] >= ya - reach && p.y[k] <= yb + reach)
      add({p.x[k], p.y[k], p.z[k]}, p.radius[k]);
}

bool EmissionSpace::free(Vec3 q, float r) const {
  for (size_t k = 0; k < x_.size(); ++k) {
    const float dx = x_[k] - q.x, dy = y_[k] - q.y, dz = z_[k] - q.z, g = kGap * (r + r_[k]);
    if (dx * dx + dy * dy + dz * dz < g * g) return false;
  }
  return true;
}

void EmissionSpace::add(Vec3 q, float r) {
  x_.push_back(q.x);
  y_.push_back(q.y);
  z_.push_back(q.z);
  r_.push_back(r);
}

void emit_hydrographs(const Model& m, State& s, double span) {
  // The weakly compressible model keeps the density a particle is given: a particle
  // placed closer to another than their radii would pack the water tighter than its
  // volume for good, so it places only where there is room (EmissionSpace) and
  // carries what it could not place to the next step. The paper's model places at
  // random, as it always has.
  const bool spaced = m.sph.model != SphModel::paper;
  for (size_t k = 0; k < m.hydrographs.size(); ++k) {
    const HydrographSettings& h = m.hydrographs[k];
    HydrographState& hs = s.hydrographs[k];
    hs.owed += h.volume(s.time, s.time + span);
    const double len = polyline_length(h.where);  // to place particles uniformly along a line
    std::unique_ptr<EmissionSpace> space;
    if (spaced && hs.owed >= particle_volume(h.r_min)) {
      double xa = 1e300, ya = 1e300, xb = -1e300, yb = -1e300;
      for (const Point2& q : h.where) {
        xa = std::min(xa, q[0]);
        ya = std::min(ya, q[1]);
        xb = std::max(xb, q[0]);
        yb = std::max(yb, q[1]);
      }
      space = std::make_unique<EmissionSpace>(s.p, xa, ya, xb, yb, static_cast<float>(h.spread + 2 * h.r_max));
    }
    for (;;) {
      if (hs.next_r < 0) hs.next_r = static_cast<float>(hs.rng.uniform(h.r_min, h.r_max));
      const float vol = particle_volume(hs.next_r);
      if (hs.owed < vol) break;
      Vec3 at{};
      bool placed = false;
      for (int attempt = 0; attempt < (spaced ? EmissionSpace::kAttempts : 1) && !placed; ++attempt) {
        double x = h.where[0][0], y = h.where[0][1];
        if (h.where.size() == 1) {
          const double rho = h.spread * std::sqrt(hs.rng.uniform());
          const double th = 2.0 * 3.14159265358979323846 * hs.rng.uniform();
          x += rho * std::cos(th);
          y += rho * std::sin(th);
        } else {
          const double along = hs.rng.uniform() * len;
          const double side = (2 * hs.rng.uniform() - 1) * h.spread;
          Point2 dir;
          const Point2 q = polyline_point(h.where, along, &dir);
          x = q[0] - side * dir[1];
          y = q[1] + side * dir[0];
        }
        const Heightfield& t = m.terrain;
        x = std::clamp(x, t.x0(), t.x1());
        y = std::clamp(y, t.y0(), t.y1());
        const float z = t.height(static_cast<float>(x), static_cast<float>(y)) + h.r_max + h.above_terrain;
        at = {static_cast<float>(x), static_cast<float>(y), z};
        placed = !spaced || space->free(at, hs.next_r);
      }
      if (!placed) break;  // no room this step: the volume stays owed
      if (spaced) space->add(at, hs.next_r);
      s.p.push(at, h.velocity, hs.next_r, m.sph.rest_density * vol, s.next_id++);
      s.p.density.back() = m.sph.rest_density;
      s.counters.volume_emitted += vol;
      ++s.counters.emitted;
      hs.owed -= vol;
      hs.volume += vol;
      ++hs.emitted;
      hs.next_r = -1;
    }
  }
}

SpringSettings placed_spring(const Model& m, Vec3 at, double time, const std::string& name) {
  SpringSettings sp = m.springs.empty() ? SpringSettings{} : m.springs.front();
  sp.name = name;
  sp.at_pixel = false;
  sp.start = time;
  sp.stop = 1e30;
  sp.rate = sp.rate > 0 ? sp.rate : 50.0;
  sp.flow = 0;
  sp.max_particles = 2000;
  // Downhill: the horizontal part of the terrain's normal points down the slope. A
  // spring copied with its velocity would throw the water wherever the scene's first
  // spring points; copied at rest, a fast spring's particles pile up where they start.
  const float speed = std::max(1.0f, length(sp.velocity));
  const Vec3 n = m.terrain.normal(at.x, at.y);
  const float slope = std::sqrt(n.x * n.x + n.y * n.y);
  sp.velocity = slope > 1e-3f ? Vec3{speed * n.x / slope, speed * n.y / slope, 0.0f} : Vec3{};
  sp.position = {at.x, at.y, at.z + sp.r_max + 0.5f};
  return sp;
}

}  // namespace rivulet
