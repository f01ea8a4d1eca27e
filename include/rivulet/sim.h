// rivulet simulation step: emit -> neighbours -> density -> forces -> integrate ->
// collide -> frozen -> diagnostics, each stage timed into State::timing_ms.
#pragma once

#include <memory>
#include <vector>

#include "rivulet/model.h"
#include "rivulet/neighborhood.h"
#include "rivulet/solver.h"
#include "rivulet/state.h"

namespace rivulet {

/// Everything a step reuses between steps, owned by the caller, one per State: all
/// the scratch of the step's stages lives here (no stage keeps buffers of its own).
struct Workspace {
  VerletNeighbors neighbors;         ///< the neighbourhood and its upkeep
  PassScratch scratch;               ///< scratch of the passes over pairs
  std::unique_ptr<Solver> solver;    ///< forces + integration, made for the model at the first step
  std::vector<float> x0, y0, z0;     ///< positions at the start of the step (m), for the terrain pass
  std::vector<uint8_t> keep;         ///< the last pass's classification of the particles
  std::vector<uint8_t> terrain_status;  ///< the terrain pass's per-particle status
  Workspace();
  ~Workspace();
  Workspace(Workspace&&) noexcept;
  Workspace& operator=(Workspace&&) noexcept;
  /// Bytes its buffers hold (capacity), each member counting its own.
  size_t bytes() const;
};

/// A fresh state for the model: no particles, time 0, springs seeded from model.seed.
State make_state(const Model& m);

/// Advances the state by one step (fixed dt, or one accepted rk32 step).
void step(const Model& m, State& s, Workspace& w);

/// Bytes of memory the particles and the workspace hold (vector capacities).
size_t memory_bytes(const State& s, const Workspace& w);

/// Writes what the workspace carries from step to step, for a checkpoint between
/// steps: the neighbourhood (VerletNeighbors::save()) and the solver's save(), under
/// the solver's name. The rest of the workspace is scratch each step rewrites.
void save_workspace(ArchiveWriter& a, const Workspace& w);
/// Reads back what save_workspace() wrote, making the model's solver first.
void load_workspace(ArchiveReader& a, const Model& m, Workspace& w);

/// Checks of a state that summary.json reports.
struct Diagnostics {
  uint64_t below_terrain = 0;  ///< alive particles whose centre is under the terrain
  uint64_t nan_particles = 0;  ///< alive particles with a non-finite value
  double volume_alive = 0;     ///< (m^3)
  double kinetic_energy = 0;   ///< (J)
  uint64_t frozen = 0;
};
Diagnostics diagnose(const Model& m, const State& s);

}  // namespace rivulet
