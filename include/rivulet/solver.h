// rivulet solver seam: the step's "forces + integration" stages behind one interface.
// A solver owns its per-particle arrays and may run as many passes over the
// neighbourhood as its method needs (a divergence-free solver runs several per step);
// the step lends it the neighbourhood, the pass scratch and the start positions.
#pragma once

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "rivulet/archive.h"
#include "rivulet/model.h"
#include "rivulet/neighborhood.h"
#include "rivulet/state.h"

namespace rivulet {

/// What the step lends a solver for one step.
struct SolverContext {
  const Model& m;
  State& s;
  VerletNeighbors& neighbors;  ///< keep it exact with ensure() before each pass
  VerletSettings verlet;       ///< how the neighbourhood is kept
  PassScratch& scratch;        ///< scratch of the passes over pairs
  /// Out: the positions at the start of the step (m), which the terrain pass reads.
  /// A reorder of the particles within the step must reorder them too (ensure()'s
  /// `follow`).
  std::vector<float>& x0;
  std::vector<float>& y0;
  std::vector<float>& z0;
};

/// A method that advances the particles' positions and velocities over one step from
/// the forces between them. Implementations live in src/solvers/, one file or folder
/// each, and write only the particles' x, y, z, vx, vy, vz, density and pressure, the
/// state's dt (an adaptive proposal) and counters, their own arrays, and the step's
/// start positions. Emission, the terrain, walls, particle collisions, frozen
/// particles and removals are the step's, before and after.
class Solver {
 public:
  virtual ~Solver() = default;
  /// The model's name, as summary.json reports it under solver.model ("paper").
  virtual const char* name() const = 0;
  /// Advances one step of s.dt (or an accepted adaptive step); the neighbourhood is
  /// prepared for the particles' positions at entry. Returns the step taken (s).
  virtual double advance(SolverContext& c) = 0;
  /// Bytes its own arrays hold (capacity).
  virtual size_t bytes() const = 0;
  /// Figures of the run so far that summary.json reports under "solver" beside the
  /// name, e.g. an iterative solver's iterations and residuals per step.
  virtual std::vector<std::pair<std::string, double>> stats() const { return {}; }
  /// What it carries from one step to the next (a warm start, calibrations fixed at
  /// the first step, the figures of stats()), for a checkpoint taken between steps;
  /// scratch that a step recomputes is not kept. A solver that carries nothing
  /// writes nothing.
  virtual void save(ArchiveWriter&) const {}
  /// Reads back what save() wrote, into a solver made for the same model.
  virtual void load(ArchiveReader&) {}
};

/// The solver the model asks for: the paper's SPH with the model's integrator.
std::unique_ptr<Solver> make_solver(const Model& m);

}  // namespace rivulet
