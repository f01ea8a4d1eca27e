#include "rivulet/sources.h"

#include <algorithm>
#include <cmath>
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

// Flood fill over the terrain's samples from (si, sj): below the level and not across a wall.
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
    const int di[4] = {1, -1, 0, 0}, dj[4] = {0, 0, 1, -1};
    for (int q = 0; q < 4; ++q) {
      const int a = i + di[q], b = j + dj[q];
      if (a < 0 || b < 0 || a >= nx || b >= ny) continue;
      uint8_t& c = in[static_cast<size_t>(b) * nx + a];
      if (c || t.at(a, b) >= level) continue;
      if (crosses_any_wall(m, node_x(t, i), node_y(t, j), node_x(t, a), node_y(t, b))) continue;
      c = 1;
      todo.push({a, b});
    }
  }
  f.i0 = i0, f.i1 = i1, f.j0 = j0, f.j1 = j1;
  return f;
}

// A cubic lattice of touching particles over the filled samples' cells: a column up to
// the level on each. Adds the columns' volume and area to `out`; throws past max_particles.
std::vector<Vec3> lattice(const Model& m, const DamSettings& d, const FilledSamples& f, ReservoirFill& out) {
  const Heightfield& t = m.terrain;
  const int nx = t.nx(), ny = t.ny();
  const double level = d.water_level;
  const std::vector<uint8_t>& in = f.in;
  const double r = d.radius, dd = 2 * r;
  const double xa = node_x(t, std::max(f.i0 - 1, 0)), xb = node_x(t, std::min(f.i1 + 1, nx - 1));
  const double ya = node_y(t, std::max(f.j0 - 1, 0)), yb = node_y(t, std::min(f.j1 + 1, ny - 1));
  std::vector<Vec3> pts;
  for (double y = ya + r; y <= yb - r; y += dd)
    for (double x = xa + r; x <= xb - r; x += dd) {
      const int i = std::clamp(static_cast<int>(std::lround((x - t.x0()) / t.dx())), 0, nx - 1);
      const int j = std::clamp(static_cast<int>(std::lround((y - t.y0()) / t.dy())), 0, ny - 1);
      if (!in[static_cast<size_t>(j) * nx + i]) continue;
      if (crosses_any_wall(m, node_x(t, i), node_y(t, j), x, y)) continue;
      if (wall_clearance(m, x, y) < r) continue;
      const double ground = t.height(static_cast<float>(x), static_cast<float>(y));
      if (ground >= level) continue;
      // The stack stands on the highest ground under the particle's footprint (the
      // bilinear surface over a square inside one cell peaks at a corner).
      double high = ground;
      for (int c = 0; c < 4; ++c)
        high = std::max<double>(high, t.height(static_cast<float>(x + (c & 1 ? r : -r)),
                                               static_cast<float>(y + (c & 2 ? r : -r))));
      const double base = high + r + 1e-3;
      const auto count = static_cast<int64_t>(std::floor((level - (base - r)) / dd + 0.5));
      if (count <= 0) continue;
      out.geometric_volume += (level - ground) * dd * dd;
      out.area += dd * dd;
      for (int64_t q = 0; q < count; ++q)
        pts.push_back({static_cast<float>(x), static_cast<float>(y), static_cast<float>(base + q * dd)});
      if (static_cast<int64_t>(pts.size()) > d.max_particles)
        throw UserError("", "dams: the reservoir of '" + d.name + "' needs more than " +
                                std::to_string(d.max_particles) +
                                " particles (max_particles); expected a larger radius, a lower "
                                "water_level or a higher max_particles");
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

void emit_hydrographs(const Model& m, State& s, double span) {
  for (size_t k = 0; k < m.hydrographs.size(); ++k) {
    const HydrographSettings& h = m.hydrographs[k];
    HydrographState& hs = s.hydrographs[k];
    hs.owed += h.volume(s.time, s.time + span);
    const double len = polyline_length(h.where);  // to place particles uniformly along a line
    for (;;) {
      if (hs.next_r < 0) hs.next_r = static_cast<float>(hs.rng.uniform(h.r_min, h.r_max));
      const float vol = particle_volume(hs.next_r);
      if (hs.owed < vol) break;
      double x = h.where[0][0], y = h.where[0][1];
      if (h.where.size() == 1) {
        const double rho = h.spread * std::sqrt(hs.rng.uniform());
        const double th = 2.0 * 3.14159265358979323846 * hs.rng.uniform();
        x += rho * std::cos(th);
        y += rho * std::sin(th);
      } else {
        const double at = hs.rng.uniform() * len;
        const double side = (2 * hs.rng.uniform() - 1) * h.spread;
        Point2 dir;
        const Point2 q = polyline_point(h.where, at, &dir);
        x = q[0] - side * dir[1];
        y = q[1] + side * dir[0];
      }
      const Heightfield& t = m.terrain;
      x = std::clamp(x, t.x0(), t.x1());
      y = std::clamp(y, t.y0(), t.y1());
      const float z = t.height(static_cast<float>(x), static_cast<float>(y)) + h.r_max + h.above_terrain;
      s.p.push({static_cast<float>(x), static_cast<float>(y), z}, h.velocity, hs.next_r,
               m.sph.rest_density * vol, s.next_id++);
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
