// rivulet scenario: what a flood study adds to a scene. Dams with a reservoir and a
// breach, hydrograph inflows, places of interest, the domain's edges and the
// settings of the flood answers (docs/flood.md).
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "rivulet/core.h"

namespace rivulet {

/// How the coordinates of a scenario point are given.
enum class Coords {
  world,  ///< metres in the simulation's frame (x east, y north, origin at the terrain's centre)
  pixel,  ///< source-raster column, row (pixel centres at +0.5); raster terrains only
  map,    ///< the raster's own coordinate system (degrees or projected units); world on generated terrains
};

/// A 2-D point (x, y).
using Point2 = std::array<double, 2>;

/// Length of a polyline (m).
double polyline_length(const std::vector<Point2>& line);
/// The point at arc length `along` from the first vertex (clamped to the line); with
/// `dir`, also the unit direction of the segment it lies on.
Point2 polyline_point(const std::vector<Point2>& line, double along, Point2* dir = nullptr);
/// Calls f(x, y, along) at arc lengths 0, step, 2 step, ... along each segment, then
/// at the last vertex: no two successive points farther apart than `step` (> 0).
template <typename F>
void walk_polyline(const std::vector<Point2>& line, double step, F f) {
  double along = 0;
  for (size_t v = 1; v < line.size(); ++v) {
    const double ex = line[v][0] - line[v - 1][0], ey = line[v][1] - line[v - 1][1];
    const double l = std::hypot(ex, ey);
    for (double u = 0; u < l; u += step) f(line[v - 1][0] + ex * u / l, line[v - 1][1] + ey * u / l, along + u);
    along += l;
  }
  if (!line.empty()) f(line.back()[0], line.back()[1], along);
}

/// A line read from a vector file (`line_file`): map coordinates, of `crs` when that is
/// set (the file's own coordinate system), else of the terrain's.
struct LineFile {
  bool used = false;
  std::string crs;    ///< WKT; empty: the terrain's
  std::string where;  ///< "KEY (FILE: layer 'L', feature K ('NAME'))", for messages
};

/// A dam: a vertical wall along a polyline, standing on the terrain up to its crest,
/// optionally holding a reservoir filled with particles and breaking at a given time.
struct DamSettings {
  std::string name;
  Coords coords = Coords::world;
  std::vector<Point2> line;     ///< wall axis, two or more vertices (world m once built)
  LineFile line_file;           ///< where `line` came from when a vector file gave it
  double crest = NAN;           ///< crest elevation (m, absolute)
  double thickness = 2.0;       ///< wall thickness (m)
  // Reservoir (optional): the terrain below water_level connected to `reservoir`
  // without crossing the wall, filled with particles of one radius on a cubic lattice.
  double water_level = NAN;     ///< reservoir surface elevation (m, absolute); NaN: none
  Point2 reservoir{NAN, NAN};   ///< a point inside the reservoir (in `coords`)
  float radius = 0.5f;          ///< reservoir particle radius (m)
  int64_t max_particles = 200000;  ///< refuse reservoirs that need more particles
  // Breach (optional): a gap of `width` centred at `at` (fraction of the wall's length)
  // whose top falls from the crest to `bottom` over `duration` seconds from `time`.
  bool breach = false;
  double breach_time = 0;       ///< (s)
  double breach_duration = 0;   ///< 0: instant (s)
  double breach_width = 0;      ///< gap width along the wall (m); 0: the whole wall
  double breach_bottom = NAN;   ///< elevation the gap opens down to (m); NaN: the terrain
  double breach_at = 0.5;       ///< gap centre as a fraction of the wall's length
  double gap_floor = NAN;       ///< set by build_model: 1 m below the lowest terrain under the gap (m)
};

/// An inflow hydrograph: volume per second over time, linear between rows, entering
/// at a point (a disc of `spread`) or along a line.
struct HydrographSettings {
  std::string name;
  Coords coords = Coords::world;
  std::vector<Point2> where;    ///< one point, or a line of two or more (world m once built)
  LineFile line_file;           ///< where the line came from when a vector file gave it
  std::vector<Point2> table;    ///< rows (t s, Q m^3/s), t strictly increasing, Q >= 0
  float r_min = 0.3f, r_max = 0.3f;  ///< particle radius range (m)
  float spread = 0.0f;          ///< point source: radius of the emitting disc (m)
  float above_terrain = 0.2f;   ///< gap under the largest particle (m)
  Vec3 velocity{};              ///< initial velocity (m/s)
  /// Q at time t (m^3/s): linear between rows, 0 outside the table.
  double flow(double t) const;
  /// Volume delivered over [a, b] (m^3), exact for the piecewise-linear table.
  double volume(double a, double b) const;
  /// Everything the table delivers (m^3).
  double total_volume() const;
};

/// The kinds of place a flood report answers for.
enum class PlaceKind { point, line, polygon };

/// A place of interest: a named point (also a gauge), a polyline (a road) or a
/// polygon (a town). A polygon is closed: its last vertex repeats the first.
struct PlaceSettings {
  std::string name;
  PlaceKind kind = PlaceKind::point;
  Coords coords = Coords::world;
  std::vector<Point2> points;   ///< vertices (world m once built)
  bool from_file = false;       ///< read from flood.places_file (GeoJSON)
  std::string where;            ///< from a file: "FILE: feature K", for messages
  /// The coordinate system of map coordinates that are not the terrain's (a GeoJSON
  /// file's "crs" member); empty: the terrain's.
  std::string crs;
};

/// What happens to water at one edge of the terrain.
enum class EdgeKind {
  open,    ///< outflow: particles leaving the extent are removed and counted per edge
  closed,  ///< a wall: particles are kept inside and bounce
};

/// Edges in the order west, east, south, north.
struct EdgeSettings {
  std::array<EdgeKind, 4> edge{EdgeKind::open, EdgeKind::open, EdgeKind::open, EdgeKind::open};
  bool any_closed() const {
    for (EdgeKind e : edge)
      if (e == EdgeKind::closed) return true;
    return false;
  }
};
/// "west", "east", "south", "north".
const char* edge_name(int k);

/// The flood answers (rasters, gauges, report), written under DIR/flood/.
struct FloodSettings {
  bool enabled = false;          ///< set by a [flood] table, a dam, a hydrograph or a place
  double threshold = 0.01;       ///< depth above which a cell counts as wet (m)
  double interval = 0;           ///< simulated seconds between samples of the depth (0: every step)
  double gauge_interval = 0;     ///< seconds between gauge rows (0: duration / 400, at least a step)
  std::string places_file;       ///< GeoJSON file of places (resolved against the scene's directory)
  Coords places_coords = Coords::map;  ///< coordinates of the GeoJSON file
};

}  // namespace rivulet
