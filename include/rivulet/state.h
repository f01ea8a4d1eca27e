// rivulet state: the particles, time and counters that a step changes.
#pragma once

#include <array>
#include <cstdint>
#include <initializer_list>
#include <vector>

#include "rivulet/core.h"

namespace rivulet {

/// Particle flag bits.
enum ParticleFlag : uint8_t {
  kFrozen = 1u << 0,   ///< terrain test skipped: its motion cannot reach the terrain
  kTouched = 1u << 1,  ///< touched the terrain this step
  kHit = 1u << 2,      ///< a particle-particle collision changed its velocity by > frozen_speed
};

/// Particle data, one array per field; index k is one particle in all arrays.
struct Particles {
  std::vector<float> x, y, z;     ///< position (m)
  std::vector<float> vx, vy, vz;  ///< velocity (m/s)
  std::vector<float> radius;      ///< collision radius (m)
  std::vector<float> mass;        ///< (kg)
  std::vector<float> density;     ///< SPH density at the last evaluation (kg/m^3)
  std::vector<float> pressure;    ///< (Pa)
  std::vector<float> budget;      ///< frozen: distance it may travel before a terrain test (m)
  std::vector<uint8_t> flags;     ///< ParticleFlag bits
  std::vector<uint32_t> id;       ///< emission index, unique per run

  size_t size() const { return x.size(); }
  /// Calls f(field) for every field, in declaration order.
  template <typename F>
  void each_field(F&& f) {
    fields(*this, f);
  }
  template <typename F>
  void each_field(F&& f) const {
    fields(*this, f);
  }
  /// Bytes the fields hold (capacity).
  size_t bytes() const {
    size_t b = 0;
    each_field([&b](const auto& v) { b += v.capacity() * sizeof(v[0]); });
    return b;
  }
  void resize(size_t n);
  /// Room for n particles in every field.
  void reserve(size_t n);
  /// Keeps particle keep[k] != 0 in order, drops the rest.
  void compact(const std::vector<uint8_t>& keep);
  /// Reorders every field in place: new index k takes old index perm[k]. The fields
  /// keep their storage, so pointers into them stay valid. scratch: a buffer reused
  /// between calls (grown to perm.size() floats).
  void permute(const std::vector<uint32_t>& perm, std::vector<float>& scratch);
  /// permute() with a buffer of its own.
  void permute(const std::vector<uint32_t>& perm);
  /// Appends one particle at rest state (density = rho0 is set by the caller).
  void push(Vec3 p, Vec3 v, float r, float m, uint32_t ident);

 private:
  template <typename Self, typename F>
  static void fields(Self& p, F& f) {
    f(p.x), f(p.y), f(p.z), f(p.vx), f(p.vy), f(p.vz), f(p.radius), f(p.mass), f(p.density), f(p.pressure),
        f(p.budget), f(p.flags), f(p.id);
  }
};

/// Positions and velocities a pass reads (arrays of n floats).
struct KinematicView {
  const float *x, *y, *z, *vx, *vy, *vz;
};
/// The particles' own positions and velocities.
inline KinematicView view_of(const Particles& p) {
  return {p.x.data(), p.y.data(), p.z.data(), p.vx.data(), p.vy.data(), p.vz.data()};
}

/// Reorders each array of perm.size() floats like Particles::permute (others are left).
void permute_arrays(std::initializer_list<std::vector<float>*> arrays, const std::vector<uint32_t>& perm,
                    std::vector<float>& scratch);

/// The named stages of a step, in order.
enum class Stage { emit, neighbors, density, forces, integrate, collide, frozen, diagnostics, count };
/// Stage names as they appear in summary.json.
const char* stage_name(Stage s);

/// Counts that hold over the run: emitted == alive + absorbed + left_domain.
struct Counters {
  uint64_t emitted = 0, absorbed = 0, left_domain = 0, max_alive = 0;
  uint64_t nan_removed = 0;    ///< particles removed because a position or velocity became NaN or infinite
  uint64_t nonfinite_steps = 0;  ///< steps that found such particles
  double volume_emitted = 0;   ///< (m^3)
  uint64_t terrain_tests = 0;  ///< full particle-terrain tests run
  uint64_t terrain_skipped = 0;  ///< tests skipped for frozen particles
  uint64_t terrain_in_cell = 0;  ///< of terrain_tests, those resolved inside one cell, sixteen at a time
  uint64_t cfl_warnings = 0;   ///< steps that broke the CFL condition
  uint64_t rejected_steps = 0; ///< rk32 steps rejected for their error
  uint64_t list_rebuilds = 0;  ///< neighbour lists rebuilt within a step (a particle outran its skin)
  std::array<double, 4> outflow_volume{};  ///< volume that left through each edge: west, east, south, north (m^3)
  double volume_absorbed = 0;  ///< volume the sinks took (m^3)
  double volume_removed = 0;   ///< volume removed otherwise: non-finite, or out of the domain inside the extent (m^3)
  uint64_t dam_contacts = 0;   ///< particle-wall contacts resolved
};

/// Per-spring emission state.
struct SpringState {
  double carry = 0;   ///< fractional particles owed from earlier steps
  int64_t emitted = 0;
  Rng rng;
};

/// Per-hydrograph emission state.
struct HydrographState {
  double owed = 0;     ///< volume owed and not yet emitted (m^3)
  float next_r = -1;   ///< radius of the next particle (drawn ahead; -1: not drawn)
  int64_t emitted = 0;
  double volume = 0;   ///< volume emitted (m^3)
  Rng rng;
};

/// Everything that changes during a run.
struct State {
  Particles p;
  double time = 0;    ///< simulated time (s)
  int64_t steps = 0;
  double dt = 0;      ///< step taken last (or next, for rk32) (s)
  double last_taken = 0;  ///< length of the last step taken (s)
  uint32_t next_id = 0;
  Counters counters;
  std::vector<SpringState> springs;
  std::vector<HydrographState> hydrographs;
  double reservoir_volume = 0;  ///< volume of the particles the dams' reservoirs started with (m^3)
  double reservoir_geometric_volume = 0;  ///< the reservoirs' water between terrain and level (m^3)
  std::array<double, static_cast<size_t>(Stage::count)> timing_ms{};  ///< per stage, summed
  float max_speed = 0;  ///< largest particle speed after the last step (m/s)
  /// The particles the last step found with a NaN or infinite position or velocity
  /// (it removed them): how many, and the smallest id among them.
  uint64_t nonfinite = 0;
  uint32_t nonfinite_first_id = 0;
  int64_t settle_steps = 0;  ///< steps the reservoirs settled before the run (sph.settle)
};

class ArchiveWriter;
class ArchiveReader;
/// Writes every field of the state to a checkpoint's archive (include/rivulet/archive.h).
void save_state(ArchiveWriter& a, const State& s);
/// Reads back what save_state() wrote; throws UserError on a damaged archive.
void load_state(ArchiveReader& a, State& s);

/// Adds the wall time of its scope to the state's entry for a stage.
class StageTimer {
 public:
  StageTimer(State& s, Stage st) : s_(s), st_(st) {}
  ~StageTimer() { s_.timing_ms[static_cast<size_t>(st_)] += sw_.ms(); }
  StageTimer(const StageTimer&) = delete;
  StageTimer& operator=(const StageTimer&) = delete;

 private:
  State& s_;
  Stage st_;
  Stopwatch sw_;
};

}  // namespace rivulet
