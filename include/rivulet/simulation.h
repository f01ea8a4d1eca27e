// rivulet's embedding API: one object that holds a scene's model, its state and the
// step's workspace, for programs (and the Python module) that load or build a scene,
// change it, step it, read its particles and write what the command line writes.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "rivulet/model.h"
#include "rivulet/run.h"
#include "rivulet/sim.h"
#include "rivulet/state.h"
#include "rivulet/summary.h"

namespace rivulet {

/// A simulation of one scene. It owns its Model (the settings as built), its State (the
/// particles, time and counters) and its Workspace (the neighbour search and solver
/// scratch). Not copyable; movable. Not thread-safe: one thread at a time calls it
/// (each step runs on the library's worker threads, set_thread_count()).
class Simulation {
 public:
  /// A built-in scene ("cascade", "canyon", "flood", "rock"; list_scenes()) or a path
  /// to a .toml file, with "key=value" overrides as `--set` takes them. Throws
  /// UserError naming the file, line or key on any bad input.
  static Simulation load(const std::string& name_or_path, const std::vector<std::string>& overrides = {});
  /// A scene from TOML text; `dir` resolves its relative paths (a raster, places).
  static Simulation from_toml(const std::string& text, const std::string& dir = ".",
                              const std::vector<std::string>& overrides = {});

  Simulation(Simulation&&) noexcept;
  Simulation& operator=(Simulation&&) noexcept;
  ~Simulation();

  /// Overrides one scene key ("sph.viscosity", value in TOML syntax: "0.3", "\"dfsph\"",
  /// "[1.0, 2.0]"; a bare word is a string) and rebuilds the model and the first state.
  /// Only before the first step (a running state may not match another model): after
  /// it, throws UserError; springs and wind change with the calls below at any time.
  void set(const std::string& key, const std::string& value);

  /// Advances n steps (each of the model's step length, or the solver's for adaptive
  /// models). No file is written.
  void step(int64_t n = 1);
  /// Runs as `rivulet run` does into `out_dir` (particles, carpet, flood answers, maps,
  /// frames unless `render` is false, scene.resolved.toml and summary.json) from the
  /// first state, for `steps` steps (-1: the scene's duration), and returns the summary.
  /// This object's own state is left as it was.
  RunSummary run(const std::string& out_dir, int64_t steps = -1, bool render = false) const;

  /// The particles now: one entry per particle in each array (x, y, z, vx, ..., radius,
  /// density, pressure, flags, id). The arrays are this object's: valid until the next
  /// step() or set(), which may add, remove and reorder particles.
  const Particles& particles() const { return state_.p; }
  const State& state() const { return state_; }
  const Model& model() const { return model_; }
  double time() const { return state_.time; }
  int64_t steps() const { return state_.steps; }

  /// Adds a spring (position in world metres; z NaN puts its disc on the terrain, as a
  /// scene's springs): it emits from the next step on. Returns its index.
  size_t add_spring(const SpringSettings& s);
  /// Moves spring k's disc to (x, y, z) (z NaN: onto the terrain there), keeping its
  /// emission state. Throws UserError for an index out of range or a point off the terrain.
  void move_spring(size_t k, double x, double y, double z = NAN);
  /// The wind the water is dragged toward (m/s) and the drag rate (1/s; 0 turns it off).
  void set_wind(double vx, double vy, double vz, double drag);

  /// Writes the particles now as a VTK file (write_vtp: binary unless ascii, with the
  /// terrain's georeference).
  void write_particles(const std::string& path, bool ascii = false) const;
  /// The summary of the state now, as summary.json holds it (summary_json()).
  std::string summary_json() const;

 private:
  Simulation(std::string text, std::string source, std::string dir, std::vector<std::string> overrides);
  // The model and the first state of the scene with these overrides (kept once built).
  void rebuild(std::vector<std::string> overrides);
  std::string text_, source_, dir_;
  std::vector<std::string> overrides_;
  Model model_;
  State state_;
  std::unique_ptr<Workspace> work_;
};

}  // namespace rivulet
