#include <cmath>
#include <filesystem>

#include "rivulet/model.h"

namespace rivulet {

namespace {

void check(bool ok, const std::string& key, const std::string& what) {
  if (!ok) throw SettingsError(key, what);
}

bool finite(Vec3 v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

}  // namespace

void validate(const SceneSettings& s) {
  const GeneratorSettings& g = s.generator;
  if (!s.terrain_from_raster) {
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
  } else {
    const RasterSettings& r = s.raster;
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
  }
  const SphSettings& p = s.sph;
  check(p.rest_density > 0, "sph.rest_density", "expected a density > 0 kg/m^3");
  check(p.stiffness > 0, "sph.stiffness", "expected a stiffness > 0 m^2/s^2");
  check(p.viscosity >= 0, "sph.viscosity", "expected a viscosity >= 0 Pa s");
  check(p.h > 0 && std::isfinite(p.h), "sph.h", "expected a kernel radius > 0 m");
  check(finite(p.gravity), "sph.gravity", "expected three finite components (m/s^2)");
  check(finite(p.wind), "sph.wind", "expected three finite components (m/s)");
  check(p.wind_drag >= 0, "sph.wind_drag", "expected a rate >= 0 1/s");
  const CollisionSettings& c = s.collision;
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
  check(s.output.interval >= 0, "output.interval", "expected an interval >= 0 s");
  check(s.output.frame_interval > 0, "output.frame_interval", "expected a frame interval > 0 s");
  check(s.output.fps >= 1 && s.output.fps <= 240, "output.fps", "expected 1 .. 240 frames per second");
  check(s.output.width >= 16 && s.output.width <= 8192, "output.width", "expected 16 .. 8192 pixels");
  check(s.output.height >= 16 && s.output.height <= 8192, "output.height", "expected 16 .. 8192 pixels");
  check(s.output.camera_fov > 1 && s.output.camera_fov < 170, "camera.fov", "expected a field of view in (1, 170) degrees");
  check(!s.output.camera_set || s.output.camera_position.x != s.output.camera_target.x ||
            s.output.camera_position.y != s.output.camera_target.y || s.output.camera_position.z != s.output.camera_target.z,
        "camera.target", "expected a target apart from the camera position");
  check(s.output.carpet_spacing >= 0, "output.carpet_spacing", "expected a carpet spacing >= 0 m (0: twice the largest radius)");
  for (size_t k = 0; k < s.springs.size(); ++k) {
    const SpringSettings& sp = s.springs[k];
    const std::string key = "springs[" + std::to_string(k) + "]";
    check(std::isfinite(sp.position.x) && std::isfinite(sp.position.y), key + ".position",
          "expected finite coordinates");
    check(sp.r_min > 0, key + ".radius", "expected r_min > 0 m");
    check(sp.r_min <= sp.r_max, key + ".radius",
          "expected [r_min, r_max] with r_min <= r_max");
    check(2 * sp.r_max <= p.h, key + ".radius",
          "expected r_max <= sph.h / 2 (collisions are found among SPH neighbours)");
    check(sp.rate >= 0 && std::isfinite(sp.rate), key + ".rate",
          "expected a rate >= 0 particles/s");
    check(sp.flow >= 0 && std::isfinite(sp.flow), key + ".flow", "expected a flow >= 0 m^3/s");
    check(sp.spread >= 0, key + ".spread", "expected a radius >= 0 m");
    check(sp.above_terrain >= 0 && std::isfinite(sp.above_terrain), key + ".above_terrain",
          "expected a height >= 0 m");
    check(finite(sp.velocity), key + ".velocity", "expected three finite components (m/s)");
    check(sp.start >= 0 && sp.start <= sp.stop, key + ".start", "expected 0 <= start <= stop");
    check(sp.max_particles >= -1, key + ".max_particles", "expected -1 (no cap) or a count >= 0");
  }
  for (size_t k = 0; k < s.sinks.size(); ++k) {
    const SinkSettings& sk = s.sinks[k];
    const std::string key = "sinks[" + std::to_string(k) + "]";
    check(sk.radius >= 0, key + ".radius", "expected a radius >= 0 m");
    check(sk.radius > 0 || (sk.box[2] > sk.box[0] && sk.box[3] > sk.box[1]), key + ".box",
          "expected a radius > 0 or a box [xmin, ymin, xmax, ymax] with xmin < xmax, ymin < ymax");
  }
}

Model build_model(const SceneSettings& s) {
  validate(s);
  Model m;
  m.name = s.name;
  if (s.terrain_from_raster) {
    RasterSettings r = s.raster;
    std::filesystem::path path(r.path);
    // A GDAL dataset name with a driver prefix (NETCDF:"file.nc":var) is taken as is.
    const bool gdal_name = r.path.find(":\"") != std::string::npos;
    if (path.is_relative() && !gdal_name) path = std::filesystem::path(s.source_dir) / path;
    r.path = path.string();
    m.terrain = load_raster(r);
  } else {
    m.terrain = generate_terrain(s.generator);
  }
  m.sph = s.sph;
  m.collision = s.collision;
  m.integrator = s.integrator;
  m.neighbors = s.neighbors;
  m.springs = s.springs;
  m.sinks = s.sinks;
  m.output = s.output;
  m.duration = s.duration;
  m.seed = s.seed;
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
  return m;
}

}  // namespace rivulet
