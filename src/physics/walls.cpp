// Dams as vertical walls along polylines, and the closed edges of the terrain.
#include <algorithm>
#include <cmath>
#include <limits>

#include "rivulet/collide.h"

namespace rivulet {

namespace {

// dam_top with the dam's length given.
double top_of(const DamSettings& d, double len, double along, double t) {
  if (!d.breach || t < d.breach_time) return d.crest;
  if (d.breach_width > 0 && std::abs(along - d.breach_at * len) > 0.5 * d.breach_width) return d.crest;
  const double f = d.breach_duration > 0 ? std::clamp((t - d.breach_time) / d.breach_duration, 0.0, 1.0) : 1.0;
  // Without a given bottom the gap opens below all terrain: nothing is held there.
  const double bottom = std::isnan(d.breach_bottom) ? d.gap_floor : d.breach_bottom;
  return d.crest - f * (d.crest - bottom);
}

using Segment = WallSegment;

// Where a particle at (x, y) that moved from (sx, sy) this step lies against segment s.
struct Across {
  double u, sd;    // along the segment and across it (signed distance, + on the left) now (m)
  double u0, sd0;  // the same at the start
  // Whether the straight path crossed the axis within slack (m) of the segment's ends.
  bool crossed(double len, double slack) const {
    if ((sd0 > 0) == (sd > 0) || sd0 == sd) return false;
    const double f = sd0 / (sd0 - sd);
    const double uc = u0 + f * (u - u0);
    return uc >= -slack && uc <= len + slack;
  }
};

Across across(const Segment& s, double x, double y, double sx, double sy) {
  const double px = x - s.ax, py = y - s.ay;
  const double qx = sx - s.ax, qy = sy - s.ay;
  return {px * s.ex + py * s.ey, -px * s.ey + py * s.ex, qx * s.ex + qy * s.ey, -qx * s.ey + qy * s.ex};
}

// Pushes particle k (radius r), which moved from (start_x, start_y), out of the walls
// it crossed (within slack of a segment's ends) or overlaps below their top at time t;
// e: the restitution. Returns the contacts.
uint64_t push_off_walls(const std::vector<Segment>& segs, Particles& p, size_t k, double r, float start_x,
                        float start_y, double t, float e, double slack) {
  uint64_t contacts = 0;
  for (const Segment& s : segs) {
    const double half = 0.5 * s.dam->thickness + r;
    const Across a = across(s, p.x[k], p.y[k], start_x, start_y);
    const double u = a.u, sd = a.sd, sd0 = a.sd0;
    const bool crossed = a.crossed(s.len, slack);
    const bool overlap = std::abs(sd) < half && u >= 0 && u <= s.len;
    if (!crossed && !overlap) continue;
    const double top = top_of(*s.dam, s.dam_len, s.along0 + std::clamp(u, 0.0, s.len), t);
    if (p.z[k] - r >= top) continue;  // above the wall (overtopping)
    // Back to the side it came from, touching the wall face.
    const double side = sd0 != 0 ? (sd0 > 0 ? 1.0 : -1.0) : (sd >= 0 ? 1.0 : -1.0);
    const double uu = std::clamp(u, 0.0, s.len);
    const double nx = -s.ey * side, ny = s.ex * side;  // outward normal of the face
    p.x[k] = static_cast<float>(s.ax + uu * s.ex + nx * half);
    p.y[k] = static_cast<float>(s.ay + uu * s.ey + ny * half);
    const double vn = p.vx[k] * nx + p.vy[k] * ny;
    if (vn < 0) {
      p.vx[k] -= static_cast<float>((1 + e) * vn * nx);
      p.vy[k] -= static_cast<float>((1 + e) * vn * ny);
    }
    ++contacts;
  }
  return contacts;
}

// Whether particle k (radius r) holds: the straight path from (start_x, start_y) to
// its position crosses no wall below the wall's top at time t (the test of
// push_off_walls, with the segments' ends widened by slack), and it is inside the
// closed edges. With reflect, the velocity into each wall crossed is reflected with
// restitution e, as a push off that wall would.
bool holds(const Model& m, const std::vector<Segment>& segs, Particles& p, size_t k, double r, float start_x,
           float start_y, double t, double slack, bool reflect, float e) {
  bool ok = true;
  for (const Segment& s : segs) {
    const Across a = across(s, p.x[k], p.y[k], start_x, start_y);
    if (!a.crossed(s.len, slack)) continue;
    if (p.z[k] - r >= top_of(*s.dam, s.dam_len, s.along0 + std::clamp(a.u, 0.0, s.len), t)) continue;
    ok = false;
    if (!reflect) return false;
    const double side = a.sd0 > 0 ? 1.0 : -1.0;  // sd0 != 0 on a crossing path
    const double nx = -s.ey * side, ny = s.ex * side;
    const double vn = p.vx[k] * nx + p.vy[k] * ny;
    if (vn < 0) {
      p.vx[k] -= static_cast<float>((1 + e) * vn * nx);
      p.vy[k] -= static_cast<float>((1 + e) * vn * ny);
    }
  }
  const Heightfield& tr = m.terrain;
  const EdgeSettings& ed = m.edges;
  const float x = p.x[k], y = p.y[k];
  if ((ed.edge[0] == EdgeKind::closed && x < static_cast<float>(tr.x0())) ||
      (ed.edge[1] == EdgeKind::closed && x > static_cast<float>(tr.x1())) ||
      (ed.edge[2] == EdgeKind::closed && y < static_cast<float>(tr.y0())) ||
      (ed.edge[3] == EdgeKind::closed && y > static_cast<float>(tr.y1())))
    ok = false;
  return ok;
}

// Keeps particle k (radius r) inside the terrain's closed edges. Returns the contacts.
uint64_t push_off_edges(const Model& m, Particles& p, size_t k, double r, float e) {
  const Heightfield& tr = m.terrain;
  uint64_t contacts = 0;
  const float lo[2] = {static_cast<float>(tr.x0()), static_cast<float>(tr.y0())};
  const float hi[2] = {static_cast<float>(tr.x1()), static_cast<float>(tr.y1())};
  float* pos[2] = {&p.x[k], &p.y[k]};
  float* vel[2] = {&p.vx[k], &p.vy[k]};
  const float rf = static_cast<float>(r);
  for (int a = 0; a < 2; ++a) {
    if (m.edges.edge[2 * a] == EdgeKind::closed && *pos[a] < lo[a] + rf) {
      *pos[a] = std::min(lo[a] + rf, hi[a]);
      if (*vel[a] < 0) *vel[a] = -e * *vel[a];
      ++contacts;
    }
    if (m.edges.edge[2 * a + 1] == EdgeKind::closed && *pos[a] > hi[a] - rf) {
      *pos[a] = std::max(hi[a] - rf, lo[a]);
      if (*vel[a] > 0) *vel[a] = -e * *vel[a];
      ++contacts;
    }
  }
  return contacts;
}

}  // namespace

std::vector<WallSegment> wall_segments(const Model& m) {
  std::vector<WallSegment> segs;
  for (const DamSettings& d : m.dams) {
    const double dam_len = polyline_length(d.line);
    double along = 0;
    for (size_t v = 1; v < d.line.size(); ++v) {
      const double dx = d.line[v][0] - d.line[v - 1][0], dy = d.line[v][1] - d.line[v - 1][1];
      const double l = std::hypot(dx, dy);
      segs.push_back({d.line[v - 1][0], d.line[v - 1][1], dx / l, dy / l, l, along, &d, dam_len});
      along += l;
    }
  }
  return segs;
}

double WallSegment::top(double u, double t) const { return top_of(*dam, dam_len, along0 + std::clamp(u, 0.0, len), t); }

double dam_top(const DamSettings& d, double along, double t) {
  return top_of(d, polyline_length(d.line), along, t);
}

void collide_walls(const Model& m, Particles& p, const float* start_x, const float* start_y, double t,
                   Counters& c) {
  constexpr int kPasses = 4;        // pushes of walls and edges before the fallback to the start
  constexpr double kSlack = 1e-9;   // m; rounding of a crossing at a vertex is ~1e-14 m
  const std::vector<Segment> segs = wall_segments(m);
  const bool edges = m.edges.any_closed();
  if (segs.empty() && !edges) return;
  const Heightfield& tr = m.terrain;
  const float e = m.collision.terrain_restitution;
  const size_t n = p.size();
  uint64_t contacts = 0;
#pragma omp parallel for schedule(static, loop_chunk(n)) reduction(+ : contacts)
  for (size_t k = 0; k < n; ++k) {
    // A particle the solver sent to a non-finite place is removed after the step (its
    // height would be read outside the terrain here).
    if (!std::isfinite(p.x[k]) || !std::isfinite(p.y[k]) || !std::isfinite(p.z[k])) continue;
    const double r = m.collision.contact_radius * p.radius[k];
    uint64_t hits = push_off_walls(segs, p, k, r, start_x[k], start_y[k], t, e, 0.0);
    if (edges) hits += push_off_edges(m, p, k, r, e);
    // The pushes go one wall at a time, so one can put the particle across another
    // (into an acute corner of a zig-zag) and the edge push can put it back across a
    // wall that meets the edge. The start was legal: push again while the position
    // does not hold, and after kPasses return the particle to its start, its
    // velocity into the walls it crossed reflected. A position that holds is kept as
    // the pushes left it. Later passes widen each segment by kSlack at its ends, so a
    // path through a vertex cannot slip between two segments by rounding.
    for (int pass = 1; !holds(m, segs, p, k, r, start_x[k], start_y[k], t, kSlack, false, e); ++pass) {
      if (pass == kPasses) {
        holds(m, segs, p, k, r, start_x[k], start_y[k], t, kSlack, true, e);
        p.x[k] = start_x[k];
        p.y[k] = start_y[k];
        ++hits;
        break;
      }
      hits += push_off_walls(segs, p, k, r, start_x[k], start_y[k], t, e, kSlack);
      if (edges) hits += push_off_edges(m, p, k, r, e);
    }
    contacts += hits;
    if (hits > 0) {
      // The move is not on the path the terrain test saw: no frozen shortcut next step.
      p.budget[k] = 0;
      p.flags[k] &= static_cast<uint8_t>(~kFrozen);
      // A push sideways can put the sphere into rising ground: lift it clear.
      const float g = tr.clearance({p.x[k], p.y[k], p.z[k]}, static_cast<float>(r));
      if (g < 0) p.z[k] -= g;
    }
  }
  c.dam_contacts += contacts;
}

}  // namespace rivulet
