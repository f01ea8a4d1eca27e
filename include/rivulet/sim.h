// rivulet simulation step: emit -> neighbours -> density -> forces -> integrate ->
// collide -> frozen -> diagnostics, each stage timed into State::timing_ms.
#pragma once

#include <vector>

#include "rivulet/model.h"
#include "rivulet/neighbors.h"
#include "rivulet/state.h"

namespace rivulet {

/// Buffers a step reuses; owned by the caller, one per State.
struct Workspace {
  /// With the exact sorted search the passes walk `bins`, the particles kept in their
  /// bin order; the rows `nl` serve the other methods, and a sorted search whose
  /// particles outran their skins within a step (until the next step rebuilds bins).
  NeighborBins bins;
  bool use_bins = false;
  NeighborList nl;
  NeighborScratch scratch;
  std::vector<float> bx, by, bz;        ///< positions the neighbour list was built at (m)
  std::vector<float> skin;              ///< per-particle list skin (m)
  std::vector<float> x0, y0, z0;        ///< positions at the start of the step (m)
  std::vector<float> xs, ys, zs, vxs, vys, vzs;  ///< rk32: stage state; rk2: start velocities in vxs, vys, vzs
  std::vector<float> ax, ay, az;        ///< acceleration of the last evaluation
  std::vector<float> k1[6], k2[6], k3[6], k4[6];  ///< rk32 stage derivatives
  std::vector<uint32_t> perm;
  std::vector<uint8_t> keep;
  int steps_since_reorder = 1 << 30;
  int steps_since_build = 0;            ///< steps the neighbour list has been kept
  bool removed = false;                 ///< particles were removed since the last build (the next step reorders and rebuilds)
};

/// A fresh state for the model: no particles, time 0, springs seeded from model.seed.
State make_state(const Model& m);

/// Advances the state by one step (fixed dt, or one accepted rk32 step).
void step(const Model& m, State& s, Workspace& w);

/// Bytes of memory the particles, the workspace and the neighbour data hold
/// (vector capacities, including the per-pass scratch of the SPH and collision loops).
size_t memory_bytes(const State& s, const Workspace& w);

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
