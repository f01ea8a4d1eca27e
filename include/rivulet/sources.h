// rivulet sources: the particles a scenario starts with (dam reservoirs) and the
// inflow it adds over time (hydrographs). Springs are emitted by the step itself.
#pragma once

#include "rivulet/model.h"
#include "rivulet/state.h"

namespace rivulet {

/// What filling one reservoir produced.
struct ReservoirFill {
  size_t particles = 0;
  double particle_volume = 0;  ///< sum of the particles' volumes (m^3)
  /// Water the lattice columns hold between the terrain and the water level (m^3): the
  /// reservoir's volume at the lattice's resolution, which the particles approximate.
  double geometric_volume = 0;
  double area = 0;             ///< wetted plan area of the lattice columns (m^2)
};

/// Fills dam d's reservoir: the ground below the water level connected to the
/// reservoir point without crossing a wall, covered by a square lattice of spacing 2r;
/// each column holds the stack of touching particles that best reaches the level.
/// Appends the particles to s (at rest, counted as emitted). Throws UserError when
/// the fill needs more than d.max_particles particles.
ReservoirFill fill_reservoir(const Model& m, const DamSettings& d, State& s);

/// Emits what each hydrograph owes over [t, t + span]: the exact volume of its
/// piecewise-linear table, as whole particles (the remainder is carried, so the
/// total delivered never lags the table by more than one particle).
void emit_hydrographs(const Model& m, State& s, double span);

/// A spring placed at `at` on the terrain (a click in `rivulet view`): the particles,
/// rate and spread of the model's first spring (the defaults when it has none), from a
/// disc just above the ground, emitting downhill (along the terrain's slope at `at`)
/// at the first spring's speed, or at 1 m/s when that spring's water starts at rest;
/// at rest on flat ground. It starts at `time` and gives at most 2000 particles.
SpringSettings placed_spring(const Model& m, Vec3 at, double time, const std::string& name);

}  // namespace rivulet
