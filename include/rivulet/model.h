// rivulet model: the immutable description of a simulation (terrain, settings, sources).
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "rivulet/core.h"
#include "rivulet/neighbors.h"
#include "rivulet/scenario.h"
#include "rivulet/terrain.h"

namespace rivulet {

/// The fluid models (docs/physics.md): the paper's SPH (Müller et al. 2003 as
/// Kipfer & Westermann use it), a weakly compressible SPH with density diffusion,
/// and the divergence-free SPH of Bender & Koschier (2017); the last two with a
/// boundary the fluid feels.
enum class SphModel { paper, wcsph, dfsph };
/// The scene and summary name of a model ("paper", ...).
const char* sph_model_name(SphModel m);
/// Parses a model name; false when unknown.
bool parse_sph_model(const std::string& name, SphModel& m);
/// The accepted names, for messages.
const char* sph_model_names();

/// Smoothed Particle Hydrodynamics constants. The first group is the paper's model's
/// (Müller et al. 2003); the second the weakly compressible and divergence-free models'.
struct SphSettings {
  SphModel model = SphModel::paper;  ///< which fluid model advances the particles
  float rest_density = 1000.0f;  ///< rho0 (kg/m^3)
  float stiffness = 400.0f;      ///< k in p = k (rho - rho0) (m^2/s^2; the speed of sound squared)
  float viscosity = 4.0f;        ///< mu of the viscosity force (Pa s)
  float h = 1.0f;                ///< kernel support radius (m)
  bool clamp_negative_pressure = true;  ///< p = max(0, p): no attraction at free surfaces
  Vec3 gravity{0, 0, -9.81f};    ///< (m/s^2)
  Vec3 wind{0, 0, 0};            ///< wind velocity the water is dragged toward (m/s)
  float wind_drag = 0.0f;        ///< drag rate toward the wind velocity (1/s)
  // wcsph (the paper's model ignores these).
  float expected_speed = 0;      ///< largest flow speed expected (m/s); 0: from the sources (build_model)
  float sound_speed = 0;         ///< c0 (m/s); 0: 10 x expected_speed (build_model resolves it)
  float alpha = 0.02f;           ///< Monaghan's artificial viscosity (wcsph)
  float kinematic_viscosity = 0; ///< laminar viscosity nu (m^2/s; water 1e-6)
  float delta = 0.1f;            ///< density diffusion coefficient (wcsph; 0: none)
  float manning = 0;             ///< Manning's n of the bed (s/m^(1/3)); 0: a frictionless bed
  /// A raster of Manning's n aligned with the terrain (land cover): its samples on the
  /// terrain's grid (after the terrain's crop and stride), nodata taking `manning`;
  /// relative to the scene's directory; empty: `manning` everywhere.
  std::string manning_raster;
  // dfsph.
  float density_tolerance = 5e-4f;     ///< the density solve stops at this mean compression (rho / rho0 - 1)
  float divergence_tolerance = 1e-3f;  ///< the divergence solve stops at this mean compression rate times dt
  int max_iterations = 100;            ///< most iterations of each solve per step
  float warm_start = 0.5f;             ///< share of the last step's stiffnesses each solve starts from
  /// Fluid models: seconds the reservoirs settle before the run starts (the solver
  /// steps them with nothing emitted and no breach, their velocities zeroed after
  /// each step), so that a fill that is not at rest under the model (a lattice beside
  /// a wall it does not fit) does not start the run with sloshing; 0: none.
  double settle = 0;
};

/// Particle-particle and particle-terrain collision constants.
struct CollisionSettings {
  bool particles = true;              ///< resolve particle-particle collisions
  float particle_restitution = 0.3f;  ///< blend: 1 elastic, 0 perfectly inelastic
  float terrain_restitution = 0.1f;   ///< normal speed kept after a terrain bounce (0..1)
  float terrain_friction = 0.5f;      ///< bed drag rate in contact: v_t *= exp(-friction dt) (1/s)
  int bisection_iterations = 12;      ///< most bisection steps locating the contact on the path
  float contact_tolerance = 0.01f;    ///< bisection stops once the contact is bracketed to this fraction of the radius
  int max_bounces = 4;                ///< terrain contacts resolved per particle and step
  float contact_radius = 1.0f;        ///< the terrain, walls and edges touch a particle at this fraction of its radius
  bool frozen = true;                 ///< skip the terrain test for frozen particles
  float frozen_speed = 0.05f;         ///< below this speed a particle may freeze (m/s)
};

/// Time integration schemes.
enum class Integrator { euler, rk2, rk32 };
/// The scene and summary name of an integrator ("rk2", ...).
const char* integrator_name(Integrator i);
/// Parses an integrator name; false when unknown.
bool parse_integrator(const std::string& name, Integrator& i);
/// The accepted names, for messages: "rk2", "euler" or "rk32".
const char* integrator_names();

/// What a run does when a particle's position or velocity becomes NaN or infinite.
enum class OnInstability {
  stop,    ///< report the step, the count and the first particle, and end the run as failed
  remove,  ///< drop those particles with a warning, count them, and go on
};

/// Time stepping.
struct IntegratorSettings {
  Integrator scheme = Integrator::rk2;
  double dt = 0.005;         ///< fixed step, or the first step of rk32 (s)
  double tolerance = 1e-4;   ///< rk32: accepted local error in position (m)
  double dt_min = 1e-5;      ///< rk32: smallest step (s)
  double dt_max = 0.02;      ///< rk32: largest step (s)
  double cfl = 0.4;          ///< paper: warn when dt * max(speed, sound speed) > cfl * h; wcsph: the step's Courant number
  bool dt_given = false;     ///< the scene fixed sim.dt (wcsph then keeps it)
};


/// A spring: emits particles of random radius in [r_min, r_max].
struct SpringSettings {
  std::string name;
  Vec3 position{};          ///< centre of the emitting disc (m, world); z NaN: on the terrain
  float above_terrain = 0.5f;  ///< with z NaN: gap under the largest particle; centre at terrain + r_max + this (m)
  bool at_pixel = false;    ///< position x, y are source-raster column, row (raster terrains)
  float spread = 0.5f;      ///< radius of the horizontal emitting disc (m)
  double rate = 0;          ///< particles per second (used when flow == 0)
  double flow = 0;          ///< volume per second (m^3/s); overrides rate when > 0
  float r_min = 0.2f, r_max = 0.3f;  ///< particle radius range (m)
  Vec3 velocity{};          ///< initial velocity (m/s)
  double start = 0;         ///< first emission time (s)
  double stop = 1e30;       ///< emission stops at this time (s)
  int64_t max_particles = -1;  ///< cap on particles from this spring (-1: none)
};

/// A sink: absorbs particles whose centre enters its region.
struct SinkSettings {
  std::string name;
  std::array<float, 2> center{0, 0};  ///< circle centre (m)
  float radius = 0;                   ///< circle radius (m); 0 with a box
  std::array<float, 4> box{0, 0, 0, 0};  ///< xmin, ymin, xmax, ymax (m) when radius == 0
};

/// The carpet mesh formats, by file extension: binary PLY, Wavefront OBJ, VTK
/// PolyData, glTF 2.0 binary.
inline constexpr const char* kCarpetMeshFormats[] = {"ply", "obj", "vtp", "glb"};
/// Whether f is one of kCarpetMeshFormats.
bool is_carpet_mesh_format(const std::string& f);
/// The formats as a list for messages: "ply", "obj", "vtp", "glb".
std::string carpet_mesh_format_list();

/// Output choices of `rivulet run`.
struct OutputSettings {
  double interval = 0.5;  ///< simulated seconds between particle files (0: final only)
  bool vtp = true;        ///< write particles/NNNNNN.vtp
  bool vtk_binary = true; ///< output.vtk_format: "binary" (appended raw data) or "ascii" .vtp files
  bool water_mask = false; ///< render.water_mask: frames/mask_NNNNNN.png and the poster's water figures
  int samples = 0;         ///< render.samples: anti-aliasing samples a pixel (0: automatic)
  std::vector<std::string> carpet;  ///< carpet mesh formats written per frame (kCarpetMeshFormats)
  float carpet_spacing = 0;         ///< carpet vertex spacing (m); 0: twice the largest particle radius
  int carpet_leaf = 1;              ///< carpet vertices per leaf side whose gaps the configuration table fills (1: none)
  bool render = true;               ///< frames, poster and video (unless run with --no-render)
  double frame_interval = 0.1;      ///< simulated seconds between rendered frames
  int fps = 25;                     ///< frames per second of the video
  int width = 960, height = 540;    ///< image size (pixels)
  bool render_particles = false;    ///< draw the particles (the debug colours) over the water
  bool render_waves = false;        ///< procedural surface waves on the water
  bool camera_set = false;          ///< camera.position and camera.target given
  Vec3 camera_position{}, camera_target{};
  float camera_fov = 40.0f;         ///< vertical field of view (degrees)
};

/// Everything a scene file sets, before the terrain is loaded.
struct SceneSettings {
  /// The scene as it runs: the text with the overrides applied and every relative path
  /// made absolute (TOML); parse_scene() fills it, a run writes it as scene.resolved.toml.
  std::string resolved_toml;
  std::string name = "scene";
  std::string description;
  std::string source_dir = ".";  ///< directory relative paths resolve against
  bool terrain_from_raster = false;
  GeneratorSettings generator;
  RasterSettings raster;
  SphSettings sph;
  CollisionSettings collision;
  IntegratorSettings integrator;
  NeighborMethod neighbors = NeighborMethod::sorted;
  std::vector<SpringSettings> springs;
  std::vector<SinkSettings> sinks;
  std::vector<DamSettings> dams;
  std::vector<HydrographSettings> hydrographs;
  std::vector<PlaceSettings> places;  ///< from the scene and from flood.places_file
  std::vector<PlaceSettings> gauges;  ///< [[gauges]]: discharge cross-sections (lines)
  EdgeSettings edges;
  FloodSettings flood;
  OutputSettings output;
  double duration = 10;  ///< simulated time of a run (s)
  int64_t steps = -1;    ///< sim.steps: stop after this many steps instead (-1: by duration)
  uint64_t seed = 1;
  int threads = 0;       ///< worker threads (0: all cores)
  OnInstability on_instability = OnInstability::stop;  ///< sim.on_instability
  std::string source = "scene";  ///< where the settings came from, for messages
  std::map<std::string, std::string> where;  ///< key -> "file:line" or "--set key"
};

/// A setting that is out of range: key is the dotted scene key ("sph.h", "springs[0].radius").
class SettingsError : public std::runtime_error {
 public:
  SettingsError(std::string key, const std::string& what)
      : std::runtime_error(what), key(std::move(key)) {}
  std::string key;
};

/// The shortest interval an output key (output.interval, output.frame_interval,
/// flood.interval, flood.gauge_interval) may give: a shorter one would ask for more
/// outputs than a run could write (s).
inline constexpr double kMinOutputInterval = 1e-6;
/// The most particles per second one source (a spring, a hydrograph at its peak) may
/// emit: more would allocate without bound in one step.
inline constexpr double kMaxEmissionRate = 1e7;

/// Checks every value; throws SettingsError naming the key and the expected range.
void validate(const SceneSettings& s);

/// The immutable runtime description built from validated settings.
struct Model {
  /// The scene as it runs (SceneSettings::resolved_toml); empty for a model built in code.
  std::string scene_toml;
  std::string name;
  Heightfield terrain;
  SphSettings sph;
  CollisionSettings collision;
  IntegratorSettings integrator;
  NeighborMethod neighbors = NeighborMethod::sorted;
  std::vector<SpringSettings> springs;
  std::vector<SinkSettings> sinks;
  std::vector<DamSettings> dams;              ///< in world coordinates
  std::vector<HydrographSettings> hydrographs;  ///< in world coordinates
  std::vector<PlaceSettings> places;          ///< in world coordinates, inside the terrain
  std::vector<PlaceSettings> gauges;          ///< discharge cross-sections, in world coordinates, inside the terrain
  EdgeSettings edges;
  FloodSettings flood;
  OutputSettings output;
  double duration = 10;
  int64_t steps = -1;  ///< sim.steps (-1: run for duration)
  uint64_t seed = 1;
  OnInstability on_instability = OnInstability::stop;
  float max_radius = 0;  ///< largest particle radius any source emits (m)
  /// Manning's n on the terrain's grid (from sph.manning_raster; empty without one).
  Heightfield manning_map;
};

/// Whether the model's steps change length (rk32, or wcsph unless the scene
/// fixed sim.dt): time is then the sum of the steps taken.
bool adaptive_step(const Model& m);

/// Switches a built model to another fluid model with that model's defaults (as a
/// scene that names only sph.model gets them, its step chosen by the solver): for
/// benchmarks comparing models.
void use_fluid_model(Model& m, SphModel model);

/// Validates the settings, loads or generates the terrain and builds the Model.
/// Throws SettingsError or UserError.
Model build_model(const SceneSettings& s);

/// Particle volume for radius r: the cube of the diameter, (2r)^3 (m^3), so that a
/// cubic packing of touching spheres has the rest density; mass = rho0 * volume.
inline float particle_volume(float r) { return 8.0f * r * r * r; }

}  // namespace rivulet
