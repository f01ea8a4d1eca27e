#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include <limits>

#include "rivulet/model.h"

namespace rivulet {

const char* integrator_name(Integrator i) {
  switch (i) {
    case Integrator::euler: return "euler";
    case Integrator::rk2: return "rk2";
    case Integrator::rk32: return "rk32";
  }
  return "?";
}

bool parse_integrator(const std::string& name, Integrator& i) {
  for (Integrator c : {Integrator::rk2, Integrator::euler, Integrator::rk32})
    if (name == integrator_name(c)) {
      i = c;
      return true;
    }
  return false;
}

const char* integrator_names() { return "\"rk2\", \"euler\" or \"rk32\""; }

const char* sph_model_name(SphModel m) {
  switch (m) {
    case SphModel::paper: return "paper";
    case SphModel::wcsph: return "wcsph";
    case SphModel::dfsph: return "dfsph";
  }
  return "?";
}

bool parse_sph_model(const std::string& name, SphModel& m) {
  for (SphModel c : {SphModel::paper, SphModel::wcsph, SphModel::dfsph})
    if (name == sph_model_name(c)) {
      m = c;
      return true;
    }
  return false;
}

const char* sph_model_names() { return "\"paper\", \"wcsph\" or \"dfsph\""; }

bool adaptive_step(const Model& m) {
  return m.sph.model == SphModel::paper ? m.integrator.scheme == Integrator::rk32 : !m.integrator.dt_given;
}

bool is_carpet_mesh_format(const std::string& f) {
  for (const char* k : kCarpetMeshFormats)
    if (f == k) return true;
  return false;
}

std::string carpet_mesh_format_list() {
  std::string out;
  for (const char* k : kCarpetMeshFormats) out += (out.empty() ? "\"" : ", \"") + std::string(k) + "\"";
  return out;
}

namespace {

void check(bool ok, const std::string& key, const std::string& what) {
  if (!ok) throw SettingsError(key, what);
}

bool finite(Vec3 v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

std::string num(double v) {
  char b[48];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}

// A count or a large amount, in whole units ("42126848").
std::string whole(double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%.0f", std::floor(v));
  return b;
}

std::string pair_text(const Point2& p) {
  char b[64];
  std::snprintf(b, sizeof b, "(%.6g, %.6g)", p[0], p[1]);
  return b;
}

// Checks what a place needs before its coordinates are known: enough vertices, and a
// polygon that closes.
void validate_place(const PlaceSettings& p, const std::string& key) {
  switch (p.kind) {
    case PlaceKind::point:
      check(p.points.size() == 1, key + ".point", "expected one point");
      break;
    case PlaceKind::line:
      check(p.points.size() >= 2, key + ".line", "expected a line of at least two vertices");
      break;
    case PlaceKind::polygon:
      check(p.points.size() >= 4, key + ".polygon",
            "expected a closed polygon of at least three corners, the first repeated at the end "
            "(got " + std::to_string(p.points.size()) + " vertices)");
      check(p.points.front() == p.points.back(), key + ".polygon",
            "the polygon '" + p.name + "' is not closed: its last vertex " + pair_text(p.points.back()) +
                " differs from its first " + pair_text(p.points.front()) +
                "; expected the first vertex repeated at the end");
      break;
  }
}

}  // namespace

const char* edge_name(int k) {
  static const char* names[4] = {"west", "east", "south", "north"};
  return k >= 0 && k < 4 ? names[k] : "?";
}

double polyline_length(const std::vector<Point2>& line) {
  double l = 0;
  for (size_t v = 1; v < line.size(); ++v) l += std::hypot(line[v][0] - line[v - 1][0], line[v][1] - line[v - 1][1]);
  return l;
}

Point2 polyline_point(const std::vector<Point2>& line, double along, Point2* dir) {
  for (size_t v = 1; v < line.size(); ++v) {
    const double ex = line[v][0] - line[v - 1][0], ey = line[v][1] - line[v - 1][1];
    const double l = std::hypot(ex, ey);
    if (along <= l || v + 1 == line.size()) {
      const double f = std::clamp(along / l, 0.0, 1.0);
      if (dir) *dir = {ex / l, ey / l};
      return {line[v - 1][0] + f * ex, line[v - 1][1] + f * ey};
    }
    along -= l;
  }
  if (dir) *dir = {1, 0};
  return line.empty() ? Point2{0, 0} : line[0];
}

double HydrographSettings::flow(double t) const {
  if (table.empty() || t < table.front()[0] || t > table.back()[0]) return 0;
  for (size_t k = 1; k < table.size(); ++k)
    if (t <= table[k][0]) {
      const double a = table[k - 1][0], b = table[k][0];
      const double f = (t - a) / (b - a);
      return table[k - 1][1] + f * (table[k][1] - table[k - 1][1]);
    }
  return 0;
}

double HydrographSettings::volume(double a, double b) const {
  // Exact integral of the piecewise-linear Q: trapezoids over the table's pieces
  // clipped to [a, b].
  double v = 0;
  for (size_t k = 1; k < table.size(); ++k) {
    const double lo = std::max(a, table[k - 1][0]), hi = std::min(b, table[k][0]);
    if (hi > lo) v += 0.5 * (flow(lo) + flow(hi)) * (hi - lo);
  }
  return v;
}

double HydrographSettings::total_volume() const {
  return table.empty() ? 0 : volume(table.front()[0], table.back()[0]);
}

namespace {

void validate_generator(const GeneratorSettings& g) {
  check(g.kind == "cascade" || g.kind == "plane" || g.kind == "bowl" || g.kind == "channel",
        "terrain.generator", "expected one of cascade, plane, bowl, channel");
  check(g.size_x > 0 && g.size_y > 0 && g.size_x < 1e7 && g.size_y < 1e7, "terrain.size",
        "expected two sizes > 0 m");
  check(g.cells_x >= 2 && g.cells_y >= 2 && g.cells_x <= 20000 && g.cells_y <= 20000,
        "terrain.cells", "expected two sample counts in [2, 20000]");
  check(g.depth >= 0, "terrain.depth", "expected a depth >= 0 m");
  check(g.cliff_height >= 0, "terrain.cliff_height", "expected a height >= 0 m");
  check(g.bank_width > 0, "terrain.bank_width", "expected a width > 0 m");
  check(g.bed_width >= 0, "terrain.bed_width", "expected a width >= 0 m");
  check(g.roughness >= 0, "terrain.roughness", "expected an amplitude >= 0 m");
  check(std::isfinite(g.slope), "terrain.slope", "expected a finite slope");
}

void validate_raster(const RasterSettings& r) {
  check(!r.path.empty(), "terrain.raster", "expected the path of a raster file");
  check(r.band >= 1, "terrain.band", "expected a band number >= 1");
  const bool whole = r.crop[0] == 0 && r.crop[1] == 0 && r.crop[2] == 0 && r.crop[3] == 0;
  check(whole || (r.crop[0] >= 0 && r.crop[1] >= 0 && r.crop[2] >= 2 && r.crop[3] >= 2),
        "terrain.crop",
        "expected [column, row, width, height] with column, row >= 0 and width, height >= 2 "
        "(or [0, 0, 0, 0] for the whole raster)");
  check(r.height_scale > 0 && std::isfinite(r.height_scale), "terrain.height_scale",
        "expected a factor > 0");
  check(r.stride >= 1, "terrain.stride", "expected an integer >= 1");
  check(r.wall_height > 0, "terrain.wall_height", "expected a height > 0 m");
  if (!r.crs.empty()) {
    std::string wkt, why;
    const bool ok = crs_to_wkt(r.crs, wkt, why);
    check(ok, "terrain.crs",
          "cannot read '" + r.crs + "' as a coordinate system (" + why +
              "); expected an EPSG code (\"EPSG:32613\"), WKT or a PROJ string");
  }
}

void validate_sph(const SphSettings& p) {
  check(p.rest_density > 0, "sph.rest_density", "expected a density > 0 kg/m^3");
  check(p.stiffness > 0, "sph.stiffness", "expected a stiffness > 0 m^2/s^2");
  check(p.viscosity >= 0, "sph.viscosity", "expected a viscosity >= 0 Pa s");
  check(p.h > 0 && std::isfinite(p.h), "sph.h", "expected a kernel radius > 0 m");
  check(finite(p.gravity), "sph.gravity", "expected three finite components (m/s^2)");
  check(finite(p.wind), "sph.wind", "expected three finite components (m/s)");
  check(p.wind_drag >= 0, "sph.wind_drag", "expected a rate >= 0 1/s");
  check(p.expected_speed >= 0 && std::isfinite(p.expected_speed), "sph.expected_speed",
        "expected a speed >= 0 m/s (0: from the sources)");
  check(p.sound_speed >= 0 && std::isfinite(p.sound_speed), "sph.sound_speed",
        "expected a speed >= 0 m/s (0: 10 x sph.expected_speed)");
  check(p.alpha >= 0 && p.alpha <= 1, "sph.alpha", "expected an artificial viscosity in [0, 1]");
  check(p.kinematic_viscosity >= 0 && p.kinematic_viscosity <= 10, "sph.kinematic_viscosity",
        "expected a kinematic viscosity in [0, 10] m^2/s");
  check(p.delta >= 0 && p.delta <= 1, "sph.delta", "expected a density diffusion coefficient in [0, 1]");
  check(p.manning >= 0 && p.manning <= 1, "sph.manning", "expected Manning's n in [0, 1] s/m^(1/3)");
  check(p.density_tolerance >= 1e-6f && p.density_tolerance <= 0.1f, "sph.density_tolerance",
        "expected a mean density error in [1e-6, 0.1]");
  check(p.divergence_tolerance >= 1e-6f && p.divergence_tolerance <= 0.1f, "sph.divergence_tolerance",
        "expected a mean density change per step in [1e-6, 0.1]");
  check(p.warm_start >= 0 && p.warm_start <= 1, "sph.warm_start", "expected a share in [0, 1]");
  check(p.max_iterations >= 1 && p.max_iterations <= 10000, "sph.max_iterations",
        "expected a number of iterations in [1, 10000]");
  check(std::isfinite(p.settle) && p.settle >= 0 && p.settle <= 3600, "sph.settle",
        "expected seconds in [0, 3600] for the reservoirs to settle before the run");
  check(p.manning_raster.empty() || p.model != SphModel::paper, "sph.manning_raster",
        "Manning's bed stress is the fluid models' (sph.model = \"wcsph\" or \"dfsph\"); the paper's model "
        "has collision.terrain_friction");
  check(p.settle == 0 || p.model != SphModel::paper, "sph.settle",
        "settling is for the fluid models (sph.model = \"wcsph\" or \"dfsph\"); the paper's model starts as filled");
}

void validate_collision(const CollisionSettings& c) {
  check(c.particle_restitution >= 0 && c.particle_restitution <= 1,
        "collision.particle_restitution", "expected a value in [0, 1]");
  check(c.terrain_restitution >= 0 && c.terrain_restitution <= 1,
        "collision.terrain_restitution", "expected a value in [0, 1]");
  check(c.terrain_friction >= 0 && c.terrain_friction <= 1000, "collision.terrain_friction",
        "expected a bed drag rate in [0, 1000] 1/s");
  check(c.bisection_iterations >= 1 && c.bisection_iterations <= 60,
        "collision.bisection_iterations", "expected an integer in [1, 60]");
  check(c.contact_tolerance >= 0 && c.contact_tolerance <= 1, "collision.contact_tolerance",
        "expected a fraction of the particle radius in [0, 1]");
  check(c.max_bounces >= 1 && c.max_bounces <= 64, "collision.max_bounces",
        "expected an integer in [1, 64]");
  check(c.frozen_speed >= 0, "collision.frozen_speed", "expected a speed >= 0 m/s");
  check(c.contact_radius > 0 && c.contact_radius <= 1, "collision.contact_radius",
        "expected a fraction of the particle radius in (0, 1]");
}

// The sim.* keys: the integrator's steps, the threads and the duration.
void validate_sim(const SceneSettings& s) {
  const IntegratorSettings& it = s.integrator;
  check(it.dt > 0 && it.dt <= 1, "sim.dt", "expected a step in (0, 1] s");
  check(it.tolerance > 0, "sim.tolerance", "expected a tolerance > 0 m");
  check(it.dt_min > 0 && it.dt_min <= it.dt_max, "sim.dt_min", "expected 0 < dt_min <= dt_max");
  if (it.scheme == Integrator::rk32)
    check(it.dt >= it.dt_min && it.dt <= it.dt_max, "sim.dt",
          "expected the first rk32 step within [dt_min, dt_max]");
  check(s.threads >= 0 && s.threads <= 4096, "sim.threads", "expected a thread count in [0, 4096] (0: all cores)");
  check(it.cfl > 0, "sim.cfl", "expected a number > 0");
  check(s.duration >= 0 && std::isfinite(s.duration), "sim.duration",
        "expected a duration >= 0 s");
  check(s.steps == -1 || s.steps >= 0, "sim.steps", "expected a number of steps >= 0");
}

// The output.* and camera.* keys.
void validate_output(const OutputSettings& o) {
  check(o.interval == 0 || o.interval >= kMinOutputInterval, "output.interval",
        "expected an interval >= " + num(kMinOutputInterval) + " s (0: the final particles only)");
  check(o.frame_interval >= kMinOutputInterval, "output.frame_interval",
        "expected a frame interval >= " + num(kMinOutputInterval) + " s");
  check(o.fps >= 1 && o.fps <= 240, "output.fps", "expected 1 .. 240 frames per second");
  check(o.width >= 16 && o.width <= 8192, "output.width", "expected 16 .. 8192 pixels");
  check(o.samples >= 0 && o.samples <= 16, "render.samples", "expected 0 (automatic) .. 16 samples a pixel");
  check(o.height >= 16 && o.height <= 8192, "output.height", "expected 16 .. 8192 pixels");
  check(o.camera_fov > 1 && o.camera_fov < 170, "camera.fov", "expected a field of view in (1, 170) degrees");
  check(!o.camera_set || o.camera_position.x != o.camera_target.x ||
            o.camera_position.y != o.camera_target.y || o.camera_position.z != o.camera_target.z,
        "camera.target", "expected a target apart from the camera position");
  check(o.carpet_leaf >= 1 && o.carpet_leaf <= 4, "output.carpet_leaf",
        "expected 1 to 4 carpet vertices per leaf side (1: no leaf shapes)");
  check(o.carpet_spacing >= 0, "output.carpet_spacing", "expected a carpet spacing >= 0 m (0: twice the largest radius)");
}

// h: the SPH kernel radius, which bounds the particle radii.
void validate_springs(const std::vector<SpringSettings>& springs, float h) {
  for (size_t k = 0; k < springs.size(); ++k) {
    const SpringSettings& sp = springs[k];
    const std::string key = "springs[" + std::to_string(k) + "]";
    check(std::isfinite(sp.position.x) && std::isfinite(sp.position.y), key + ".position",
          "expected finite coordinates");
    check(sp.r_min > 0, key + ".radius", "expected r_min > 0 m");
    check(sp.r_min <= sp.r_max, key + ".radius",
          "expected [r_min, r_max] with r_min <= r_max");
    check(2 * sp.r_max <= h, key + ".radius",
          "expected r_max <= sph.h / 2 (collisions are found among SPH neighbours)");
    check(sp.rate >= 0 && sp.rate <= kMaxEmissionRate, key + ".rate",
          "expected a rate in [0, " + num(kMaxEmissionRate) + "] particles/s");
    // The particles it asks for: at most that rate even were every one the smallest.
    const double most_flow = kMaxEmissionRate * particle_volume(sp.r_min);
    check(sp.flow >= 0 && sp.flow <= most_flow, key + ".flow",
          "expected a flow in [0, " + num(most_flow) + "] m^3/s (" + num(kMaxEmissionRate) +
              " particles/s of radius r_min)");
    check(sp.spread >= 0, key + ".spread", "expected a radius >= 0 m");
    check(sp.above_terrain >= 0 && std::isfinite(sp.above_terrain), key + ".above_terrain",
          "expected a height >= 0 m");
    check(finite(sp.velocity), key + ".velocity", "expected three finite components (m/s)");
    check(sp.start >= 0 && sp.start <= sp.stop, key + ".start", "expected 0 <= start <= stop");
    check(sp.max_particles >= -1, key + ".max_particles", "expected -1 (no cap) or a count >= 0");
  }
}

void validate_sinks(const std::vector<SinkSettings>& sinks) {
  for (size_t k = 0; k < sinks.size(); ++k) {
    const SinkSettings& sk = sinks[k];
    const std::string key = "sinks[" + std::to_string(k) + "]";
    check(sk.radius >= 0, key + ".radius", "expected a radius >= 0 m");
    check(sk.radius > 0 || (sk.box[2] > sk.box[0] && sk.box[3] > sk.box[1]), key + ".box",
          "expected a radius > 0 or a box [xmin, ymin, xmax, ymax] with xmin < xmax, ymin < ymax");
  }
}

// One dam, named `key`: its wall, then its reservoir (or the lack of one), then its breach.
void validate_dam(const DamSettings& d, const std::string& key, float h) {
  check(d.line.size() >= 2, key + ".line", "expected a wall axis of at least two vertices");
  for (size_t v = 1; v < d.line.size(); ++v)
    check(d.line[v] != d.line[v - 1], key + ".line",
          "vertices " + std::to_string(v - 1) + " and " + std::to_string(v) + " coincide; expected a wall of nonzero length");
  check(std::isfinite(d.crest), key + ".crest", "expected a finite crest elevation (m)");
  check(d.thickness > 0 && d.thickness < 1e5, key + ".thickness", "expected a wall thickness > 0 m");
  const bool reservoir = !std::isnan(d.water_level);
  if (reservoir) {
    check(std::isfinite(d.water_level), key + ".water_level", "expected a finite elevation (m)");
    check(d.water_level <= d.crest, key + ".water_level",
          "expected a water level at or below the crest (" + num(d.crest) + " m)");
    check(std::isfinite(d.reservoir[0]) && std::isfinite(d.reservoir[1]), key + ".reservoir",
          "a water level needs a point inside the reservoir: reservoir = [x, y]");
    check(d.radius > 0, key + ".radius", "expected a particle radius > 0 m");
    check(2 * d.radius <= h, key + ".radius",
          "expected radius <= sph.h / 2 (collisions are found among SPH neighbours)");
    check(d.max_particles >= 1 && static_cast<double>(d.max_particles) <= particle_limit(), key + ".max_particles",
          "expected a count in [1, " + whole(particle_limit()) + "] (the particles " + memory_limit_text() +
          " holds at " + num(kBytesPerParticleBound) + " bytes each)");
  } else {
    check(std::isnan(d.reservoir[0]), key + ".reservoir", "a reservoir point needs water_level = <m>");
  }
  if (d.breach) {
    check(d.breach_time >= 0, key + ".breach.time", "expected a time >= 0 s");
    check(d.breach_duration >= 0, key + ".breach.duration", "expected a duration >= 0 s (0: instant)");
    check(d.breach_width >= 0, key + ".breach.width", "expected a width >= 0 m (0: the whole wall)");
    check(d.breach_at >= 0 && d.breach_at <= 1, key + ".breach.at",
          "expected the gap centre as a fraction of the wall's length in [0, 1]");
    check(std::isnan(d.breach_bottom) || d.breach_bottom <= d.crest, key + ".breach.bottom",
          "expected a breach bottom at or below the crest (" + num(d.crest) + " m)");
  }
}

void validate_hydrograph(const HydrographSettings& hg, const std::string& key, float h) {
  check(hg.table.size() >= 2, key + ".table", "expected at least two rows [t, Q]");
  for (size_t r = 0; r < hg.table.size(); ++r) {
    check(hg.table[r][1] >= 0, key + ".table",
          "row " + std::to_string(r) + " has a negative flow (" + num(hg.table[r][1]) +
              " m^3/s); expected Q >= 0");
    if (r > 0)
      check(hg.table[r][0] > hg.table[r - 1][0], key + ".table",
            "time goes backwards at row " + std::to_string(r) + " (t = " + num(hg.table[r][0]) +
                " s after " + num(hg.table[r - 1][0]) + " s); expected strictly increasing times");
  }
  check(hg.table.front()[0] >= 0, key + ".table", "expected times >= 0 s");
  check(hg.r_min > 0 && hg.r_min <= hg.r_max, key + ".radius", "expected 0 < r_min <= r_max (m)");
  // The particles it asks for: at most kMaxEmissionRate even were every one the smallest.
  const double most_flow = kMaxEmissionRate * particle_volume(hg.r_min);
  for (size_t r = 0; r < hg.table.size(); ++r)
    check(hg.table[r][1] <= most_flow, key + ".table",
          "row " + std::to_string(r) + " has a flow of " + num(hg.table[r][1]) + " m^3/s; expected Q <= " +
              num(most_flow) + " m^3/s (" + num(kMaxEmissionRate) + " particles/s of radius r_min)");
  check(2 * hg.r_max <= h, key + ".radius",
        "expected r_max <= sph.h / 2 (collisions are found among SPH neighbours)");
  // Everything it delivers, as particles of its mean size, must fit in memory.
  const double r_mean = 0.5 * (double(hg.r_min) + double(hg.r_max));
  const double count = hg.total_volume() / particle_volume(static_cast<float>(r_mean));
  check(count <= particle_limit(), key + ".table",
        "delivers " + whole(hg.total_volume()) + " m^3, about " + whole(count) + " particles of its radius, more than " +
            whole(particle_limit()) + " (" + memory_limit_text() + " at " + num(kBytesPerParticleBound) +
            " bytes a particle); expected a smaller volume or larger particles (radius)");
  check(hg.spread >= 0, key + ".spread", "expected a radius >= 0 m");
  check(hg.above_terrain >= 0, key + ".above_terrain", "expected a height >= 0 m");
  check(finite(hg.velocity), key + ".velocity", "expected three finite components (m/s)");
}

void validate_flood(const FloodSettings& f) {
  check(f.threshold > 0 && std::isfinite(f.threshold), "flood.threshold", "expected a depth > 0 m");
  check(f.interval == 0 || f.interval >= kMinOutputInterval, "flood.interval",
        "expected an interval >= " + num(kMinOutputInterval) + " s (0: every step)");
  check(f.gauge_interval == 0 || f.gauge_interval >= kMinOutputInterval, "flood.gauge_interval",
        "expected an interval >= " + num(kMinOutputInterval) + " s (0: automatic)");
}

}  // namespace

void validate(const SceneSettings& s) {
  // The name names the output directory (out/NAME) and files in it.
  check(!s.name.empty() && s.name != "." && s.name != ".." && s.name.find_first_of("/\\") == std::string::npos,
        "name", "expected a name usable as a file name: not empty, '.' or '..', without '/' or '\\'");
  if (!s.terrain_from_raster)
    validate_generator(s.generator);
  else
    validate_raster(s.raster);
  validate_sph(s.sph);
  validate_collision(s.collision);
  validate_sim(s);
  validate_output(s.output);
  const float h = s.sph.h;
  validate_springs(s.springs, h);
  validate_sinks(s.sinks);
  for (size_t k = 0; k < s.dams.size(); ++k) validate_dam(s.dams[k], "dams[" + std::to_string(k) + "]", h);
  for (size_t k = 0; k < s.hydrographs.size(); ++k)
    validate_hydrograph(s.hydrographs[k], "hydrographs[" + std::to_string(k) + "]", h);
  for (size_t k = 0; k < s.places.size(); ++k)
    if (!s.places[k].from_file) validate_place(s.places[k], "places[" + std::to_string(k) + "]");
  validate_flood(s.flood);
}

namespace {

// The scene's terrain: its raster (a relative path from the scene's directory) or its generator.
Heightfield load_terrain(const SceneSettings& s) {
  if (s.terrain_from_raster) {
    RasterSettings r = s.raster;
    std::filesystem::path path(r.path);
    // A GDAL dataset name with a driver prefix (NETCDF:"file.nc":var) is taken as is.
    const bool gdal_name = r.path.find(":\"") != std::string::npos;
    if (path.is_relative() && !gdal_name) path = std::filesystem::path(s.source_dir) / path;
    r.path = path.string();
    return load_raster(r);
  }
  return generate_terrain(s.generator);
}

// sph.manning_raster on the terrain's grid: read as the terrain is (its crop and
// stride when the terrain is a raster), its samples checked in [0, 1] s/m^(1/3),
// nodata taking sph.manning.
Heightfield load_manning_map(const SceneSettings& s, const Heightfield& terrain) {
  RasterSettings r;
  std::filesystem::path path(s.sph.manning_raster);
  if (path.is_relative() && s.sph.manning_raster.find(":\"") == std::string::npos)
    path = std::filesystem::path(s.source_dir) / path;
  r.path = path.string();
  if (s.terrain_from_raster) {
    r.crop = s.raster.crop;
    r.stride = s.raster.stride;
  }
  r.nodata = NodataPolicy::hole;
  const Heightfield n = load_raster(r);
  const std::string key = "sph.manning_raster";
  if (n.nx() != terrain.nx() || n.ny() != terrain.ny())
    throw SettingsError(key, "'" + r.path + "' has " + std::to_string(n.nx()) + " x " + std::to_string(n.ny()) +
                                 " samples" + (s.terrain_from_raster ? " after the terrain's crop and stride" : "") +
                                 ", the terrain " + std::to_string(terrain.nx()) + " x " + std::to_string(terrain.ny()) +
                                 ": expected a raster on the terrain's grid");
  if (terrain.georeferenced && n.georeferenced) {
    // Both placed on the map: the same grid, within half a cell.
    const auto a = n.grid_geotransform(), b = terrain.grid_geotransform();
    const bool same = std::abs(a[0] - b[0]) <= 0.5 * std::abs(b[1]) && std::abs(a[3] - b[3]) <= 0.5 * std::abs(b[5]) &&
                      std::abs(a[1] - b[1]) <= 1e-6 * std::abs(b[1]) && std::abs(a[5] - b[5]) <= 1e-6 * std::abs(b[5]);
    if (!same) {
      char m[512];
      std::snprintf(m, sizeof m,
                    "'%s' lies off the terrain's grid: its first sample at (%.6g, %.6g) with cells %.6g x %.6g, the "
                    "terrain's at (%.6g, %.6g) with cells %.6g x %.6g: expected a raster on the terrain's grid",
                    r.path.c_str(), a[0], a[3], a[1], a[5], b[0], b[3], b[1], b[5]);
      throw SettingsError(key, m);
    }
  }
  std::vector<float> v(n.heights().size());
  for (int j = 0; j < n.ny(); ++j)
    for (int i = 0; i < n.nx(); ++i) {
      const float x = n.at(i, j);
      const size_t k = static_cast<size_t>(j) * n.nx() + i;
      if (x == n.hole_height()) {
        v[k] = s.sph.manning;
        continue;
      }
      if (!(x >= 0 && x <= 1))
      {
        char m[512];
        std::snprintf(m, sizeof m, "'%s': the sample at column %d, row %d (from the top) is %g: expected Manning's n in "
                      "[0, 1] s/m^(1/3) or nodata", r.path.c_str(), i, n.ny() - 1 - j, double(x));
        throw SettingsError(key, m);
      }
      v[k] = x;
    }
  return Heightfield(terrain.nx(), terrain.ny(), terrain.dx(), terrain.dy(), terrain.x0(), terrain.y0(), std::move(v));
}

// The springs to world metres, each inside the terrain; one without a height starts
// above the ground. Widens m.max_radius to their radii.
void place_springs(Model& m, const SceneSettings& s) {
  const Heightfield& t = m.terrain;
  for (size_t k = 0; k < m.springs.size(); ++k) {
    SpringSettings& sp = m.springs[k];
    const std::string key = "springs[" + std::to_string(k) + "].position";
    if (sp.at_pixel) {
      check(s.terrain_from_raster, key, "a pixel position needs a raster terrain");
      // Source-raster column/row: the pixel centre through the (crop-adjusted)
      // geotransform to map coordinates, then to world metres. Any orientation of
      // the raster and any stride map correctly.
      const RasterSettings& r = s.raster;
      const auto& gt = t.geotransform;
      const double col = sp.position.x - r.crop[0] + 0.5, row = sp.position.y - r.crop[1] + 0.5;
      sp.position.x = static_cast<float>(t.world_x(gt[0] + col * gt[1] + row * gt[2]));
      sp.position.y = static_cast<float>(t.world_y(gt[3] + col * gt[4] + row * gt[5]));
    }
    check(t.contains(sp.position.x, sp.position.y), key,
          "the spring lies outside the terrain (x in [" + std::to_string(t.x0()) + ", " +
              std::to_string(t.x1()) + "], y in [" + std::to_string(t.y0()) + ", " +
              std::to_string(t.y1()) + "] m)");
    if (std::isnan(sp.position.z))
      sp.position.z = t.height(sp.position.x, sp.position.y) + sp.r_max + sp.above_terrain;
    m.max_radius = std::max(m.max_radius, sp.r_max);
  }
}

// Scenario points to world metres, each inside the terrain.
struct WorldPoints {
  const Heightfield& t;
  const SceneSettings& s;
  const std::string extent = "the terrain spans x in [" + num(t.x0()) + ", " + num(t.x1()) + "], y in [" +
                             num(t.y0()) + ", " + num(t.y1()) + "] m";

  Point2 to_world(Coords c, const Point2& q, const std::string& key) const {
    switch (c) {
      case Coords::world: return q;
      case Coords::map: return {t.world_x(q[0]), t.world_y(q[1])};
      case Coords::pixel: {
        check(s.terrain_from_raster, key, "pixel coordinates need a raster terrain");
        const auto& gt = t.geotransform;
        const double col = q[0] - s.raster.crop[0] + 0.5, row = q[1] - s.raster.crop[1] + 0.5;
        return {t.world_x(gt[0] + col * gt[1] + row * gt[2]), t.world_y(gt[3] + col * gt[4] + row * gt[5])};
      }
    }
    return q;
  }
  // What is wrong with a point outside the terrain ("" inside).
  std::string outside(const Point2& q, const std::string& what) const {
    return t.contains(static_cast<float>(q[0]), static_cast<float>(q[1]))
               ? std::string()
               : what + " lies outside the terrain, at " + pair_text(q) + " m (world); " + extent;
  }
  // q moved onto the terrain's edge when it lies beyond it by no more than a
  // thousandth of a cell: an edge given in decimal (0.6 m) is not exact in binary,
  // and the terrain's float test must then find the point inside.
  Point2 onto_edge(Point2 q) const {
    auto clamp = [](double v, double lo, double hi, double tol) {
      if (v < lo && v >= lo - tol) v = lo;
      if (v > hi && v <= hi + tol) v = hi;
      float f = static_cast<float>(v);
      if (v < lo || v > hi || (f >= lo && f <= hi)) return v;  // outside (refused after), or inside as it is
      constexpr float inf = std::numeric_limits<float>::infinity();
      while (f > hi) f = std::nextafter(f, -inf);  // the nearest float inside
      while (f < lo) f = std::nextafter(f, inf);
      return static_cast<double>(f);
    };
    const double tol = 1e-3 * std::min(t.dx(), t.dy());
    return {clamp(q[0], t.x0(), t.x1(), tol), clamp(q[1], t.y0(), t.y1(), tol)};
  }
  void inside(const Point2& q, const std::string& key, const std::string& what) const {
    const std::string why = outside(q, what);
    check(why.empty(), key, why);
  }
};

// The lowest ground under a dam's breach gap, less 1 m: a gap "down to the terrain" opens to there.
double gap_floor(const DamSettings& d, const Heightfield& t) {
  const double c = d.breach_at * polyline_length(d.line);
  const double w = d.breach_width > 0 ? d.breach_width : std::numeric_limits<double>::infinity();
  double lowest = std::numeric_limits<double>::infinity();
  walk_polyline(d.line, 0.5 * std::min(t.dx(), t.dy()), [&](double x, double y, double along) {
    if (std::abs(along - c) <= 0.5 * w)
      lowest = std::min(lowest, double(t.height(static_cast<float>(x), static_cast<float>(y))));
  });
  return (std::isfinite(lowest) ? lowest : t.min_height()) - 1.0;
}

// Points from a file in its own coordinate system `crs` (WKT; empty: the terrain's) to the
// terrain's map coordinates; `crs` is cleared once done.
void into_terrain_crs(const Model& m, std::string& crs, std::vector<Point2>& pts, const std::string& where) {
  if (crs.empty()) return;
  if (m.terrain.projection_wkt.empty())
    throw UserError(where, "its coordinates are in " + crs +
                               ", but the terrain has no coordinate system to place them in (a raster "
                               "without one: set terrain.crs)");
  std::string why;
  if (!transform_points(crs, m.terrain.projection_wkt, pts, why)) throw UserError(where, why);
  crs.clear();
}

// A line from a vector file (map coordinates, now the terrain's) to world metres, each
// vertex inside the terrain; an error names the file and the feature.
void place_file_line(const WorldPoints& w, std::vector<Point2>& line, const LineFile& src, const std::string& key,
                     const std::string& what, bool onto_edge = false) {
  for (size_t v = 0; v < line.size(); ++v) {
    line[v] = w.to_world(Coords::map, line[v], key);
    if (onto_edge) line[v] = w.onto_edge(line[v]);
    const std::string why = w.outside(line[v], "vertex " + std::to_string(v) + " of " + what);
    if (!why.empty()) throw UserError(src.where, why);
  }
}

// The dams' walls and reservoir points to world metres, each checked; a reservoir's
// point must lie under its water.
void place_dams(Model& m, const WorldPoints& w) {
  const Heightfield& t = m.terrain;
  for (size_t k = 0; k < m.dams.size(); ++k) {
    DamSettings& d = m.dams[k];
    const std::string key = "dams[" + std::to_string(k) + "]";
    if (d.line_file.used) {
      into_terrain_crs(m, d.line_file.crs, d.line, d.line_file.where);
      place_file_line(w, d.line, d.line_file, key + ".line_file", "dam '" + d.name + "'", true);
    }
    for (size_t v = 0; v < d.line.size() && !d.line_file.used; ++v) {
      d.line[v] = w.onto_edge(w.to_world(d.coords, d.line[v], key + ".line"));
      w.inside(d.line[v], key + ".line", "vertex " + std::to_string(v) + " of dam '" + d.name + "'");
    }
    if (!std::isnan(d.water_level)) {
      d.reservoir = w.to_world(d.coords, d.reservoir, key + ".reservoir");
      w.inside(d.reservoir, key + ".reservoir", "the reservoir point of dam '" + d.name + "'");
      const double ground = t.height(static_cast<float>(d.reservoir[0]), static_cast<float>(d.reservoir[1]));
      check(ground < d.water_level, key + ".reservoir",
            "the terrain at the reservoir point (" + num(ground) + " m) is not below the water level (" +
                num(d.water_level) + " m); expected a point under water");
      m.max_radius = std::max(m.max_radius, d.radius);
    }
    d.coords = Coords::world;
    d.gap_floor = gap_floor(d, t);
  }
}

void place_hydrographs(Model& m, const WorldPoints& w) {
  for (size_t k = 0; k < m.hydrographs.size(); ++k) {
    HydrographSettings& h = m.hydrographs[k];
    const std::string key = "hydrographs[" + std::to_string(k) + "]";
    if (h.line_file.used) {
      into_terrain_crs(m, h.line_file.crs, h.where, h.line_file.where);
      place_file_line(w, h.where, h.line_file, key + ".line_file", "hydrograph '" + h.name + "'");
    }
    for (size_t v = 0; v < h.where.size() && !h.line_file.used; ++v) {
      h.where[v] = w.to_world(h.coords, h.where[v], key + (h.where.size() == 1 ? ".point" : ".line"));
      w.inside(h.where[v], key, "hydrograph '" + h.name + "'" +
                                    (h.where.size() == 1 ? std::string() : " (vertex " + std::to_string(v) + ")"));
    }
    h.coords = Coords::world;
    m.max_radius = std::max(m.max_radius, h.r_max);
  }
}

void place_places(Model& m, const WorldPoints& w) {
  for (size_t k = 0; k < m.places.size(); ++k) {
    PlaceSettings& pl = m.places[k];
    const std::string key = "places[" + std::to_string(k) + "]";
    into_terrain_crs(m, pl.crs, pl.points, pl.where);
    for (size_t v = 0; v < pl.points.size(); ++v) {
      pl.points[v] = w.to_world(pl.coords, pl.points[v], key);
      const std::string what = "place '" + pl.name + "'" +
                               (pl.points.size() == 1 ? std::string() : " (vertex " + std::to_string(v) + ")");
      if (pl.from_file) {
        // From a GeoJSON file: name the file and the feature, not a scene key.
        const std::string why = w.outside(pl.points[v], what);
        if (!why.empty()) throw UserError(pl.where, why);
        continue;
      }
      const char* kind = pl.kind == PlaceKind::point ? ".point" : pl.kind == PlaceKind::line ? ".line" : ".polygon";
      w.inside(pl.points[v], key + kind, what);
    }
    pl.coords = Coords::world;
  }
}

// The gauges' lines to world metres, each vertex inside the terrain.
void place_gauges(Model& m, const WorldPoints& w) {
  for (size_t k = 0; k < m.gauges.size(); ++k) {
    PlaceSettings& g = m.gauges[k];
    const std::string key = "gauges[" + std::to_string(k) + "].line";
    if (g.from_file) {
      into_terrain_crs(m, g.crs, g.points, g.where);
      place_file_line(w, g.points, LineFile{true, "", g.where}, key, "gauge '" + g.name + "'");
      g.coords = Coords::world;
      continue;
    }
    for (size_t v = 0; v < g.points.size(); ++v) {
      g.points[v] = w.to_world(g.coords, g.points[v], key);
      w.inside(g.points[v], key, "gauge '" + g.name + "' (vertex " + std::to_string(v) + ")");
    }
    g.coords = Coords::world;
  }
}

}  // namespace

namespace {

// The largest speed the sources can give the water (m/s): each source's own speed plus
// that of a free fall from it to the terrain's lowest point, and a reservoir's front
// speed 2 sqrt(g D) (Ritter) for its depth D at the breach.
float expected_speed(const Model& m) {
  const double g = length(m.sph.gravity);
  const double low = m.terrain.min_height();
  double u = std::sqrt(2.0 * g * m.sph.h);  // a fall over one kernel radius: the floor
  for (const SpringSettings& sp : m.springs)
    u = std::max(u, double(length(sp.velocity)) + std::sqrt(2.0 * g * std::max(0.0, double(sp.position.z) - low)));
  for (const HydrographSettings& hg : m.hydrographs) {
    double top = -1e30;
    for (const Point2& q : hg.where)
      top = std::max(top, double(m.terrain.height(float(q[0]), float(q[1]))) + hg.r_max + hg.above_terrain);
    u = std::max(u, double(length(hg.velocity)) + std::sqrt(2.0 * g * std::max(0.0, top - low)));
  }
  for (const DamSettings& d : m.dams)
    if (!std::isnan(d.water_level)) {
      const double floor = std::isnan(d.breach_bottom) ? d.gap_floor + 1.0 : d.breach_bottom;
      u = std::max(u, 2.0 * std::sqrt(g * std::max(0.0, d.water_level - floor)));
    }
  return static_cast<float>(u);
}

// The weakly compressible model: the sound speed from the
// expected speed, and the collision settings they use unless the scene sets them (no
// particle collisions, no contact drag or bounce: the fluid's boundary and bed
// friction are the solver's; the terrain pass is a safety net at half the radius).
void resolve_fluid(Model& m, const SceneSettings& s) {
  if (m.sph.expected_speed <= 0) m.sph.expected_speed = expected_speed(m);
  if (m.sph.sound_speed <= 0) m.sph.sound_speed = 10.0f * m.sph.expected_speed;
  // A fixed step far past the stable one gives nonsense, not a slow run: refuse it
  // (the weakly compressible model's bound, from the speed of sound).
  const double stable = m.integrator.cfl * 0.5 * m.sph.h / m.sph.sound_speed;
  if (m.sph.model == SphModel::wcsph && m.integrator.dt_given && m.integrator.dt > 4 * stable)
    throw SettingsError("sim.dt", "sim.dt = " + std::to_string(m.integrator.dt) + " s is more than four times the step "
                        "the weakly compressible model is stable at (sim.cfl * sph.h / 2 / c0 = " +
                        std::to_string(stable) + " s with c0 = " + std::to_string(m.sph.sound_speed) +
                        " m/s); remove sim.dt to let the solver choose the step, or lower it (--set sim.dt=...)");
  auto unset = [&s](const char* key) { return s.where.count(key) == 0; };
  if (unset("collision.particles")) m.collision.particles = false;
  if (unset("collision.terrain_friction")) m.collision.terrain_friction = 0;
  if (unset("collision.terrain_restitution")) m.collision.terrain_restitution = 0;
  if (unset("collision.contact_radius")) m.collision.contact_radius = 0.5f;
  if (unset("collision.frozen")) m.collision.frozen = false;
}

}  // namespace

void use_fluid_model(Model& m, SphModel model) {
  m.sph.model = model;
  if (model == SphModel::paper) return;
  m.integrator.dt_given = false;  // the scene's step was the paper model's
  m.sph.expected_speed = 0;
  m.sph.sound_speed = 0;
  resolve_fluid(m, SceneSettings{});
}

Model build_model(const SceneSettings& s) {
  validate(s);
  Model m;
  m.name = s.name;
  m.scene_toml = s.resolved_toml;
  m.terrain = load_terrain(s);
  m.sph = s.sph;
  if (!s.sph.manning_raster.empty()) m.manning_map = load_manning_map(s, m.terrain);
  m.collision = s.collision;
  m.integrator = s.integrator;
  m.integrator.dt_given = m.integrator.dt_given || s.where.count("sim.dt") > 0;
  m.neighbors = s.neighbors;
  m.springs = s.springs;
  m.sinks = s.sinks;
  m.output = s.output;
  m.duration = s.duration;
  m.steps = s.steps;
  m.seed = s.seed;
  m.on_instability = s.on_instability;
  place_springs(m, s);
  const WorldPoints w{m.terrain, s};
  m.dams = s.dams;
  place_dams(m, w);
  m.hydrographs = s.hydrographs;
  place_hydrographs(m, w);
  m.places = s.places;
  place_places(m, w);
  m.gauges = s.gauges;
  place_gauges(m, w);
  m.edges = s.edges;
  m.flood = s.flood;
  if (m.sph.model != SphModel::paper) resolve_fluid(m, s);
  return m;
}

}  // namespace rivulet
