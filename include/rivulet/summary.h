// rivulet run summary: what summary.json reports (docs/architecture.md gives the schema).
#pragma once

#include <array>
#include <string>
#include <utility>
#include <vector>

#include "rivulet/flood.h"
#include "rivulet/render.h"
#include "rivulet/sim.h"
#include "rivulet/state.h"

namespace rivulet {

/// How a run ended.
enum class RunStatus {
  ok,           ///< it ran to its end and wrote everything
  interrupted,  ///< a signal (SIGINT, SIGTERM) stopped it; what it had is written
  failed,       ///< it could not go on or could not write an output; the reason says why
};
/// The status as summary.json writes it: "ok", "interrupted" or "failed".
const char* run_status_name(RunStatus s);

/// What summary.json reports (see docs/architecture.md for the schema).
/// Where and how a run ran: what summary.json's "run" holds.
struct RunProvenance {
  std::string command_line;  ///< as the caller gave it ("" from the library)
  std::string version, commit;
  std::string started_utc;   ///< ISO 8601, to the second
  std::string hostname, cpu, os;
  int cores = 0;             ///< logical cores of the machine
  int threads = 0;           ///< worker threads the run used
  std::string scene_file;    ///< "scene.resolved.toml" when the run wrote it, else ""
};

struct RunSummary {
  std::string scene;
  RunProvenance run;
  uint64_t seed = 0;
  int threads = 1;
  int64_t steps = 0;
  double sim_time_s = 0, dt_s = 0, wall_s = 0, steps_per_s = 0;
  Counters counters;
  uint64_t alive = 0;
  Diagnostics diag;
  std::array<double, static_cast<size_t>(Stage::count)> timing_ms{};
  double peak_rss_mb = 0;
  RunStatus status = RunStatus::ok;
  std::string reason;  ///< why the status is not ok ("" when it is)
  // Checkpoints (RunOptions::checkpoint_interval) and resumption.
  double checkpoint_interval_s = 0;  ///< 0: none were asked for
  int64_t checkpoints = 0;           ///< written over the run, before a resumption included
  int64_t resumed_at_step = -1;      ///< the step a resumed run went on from (-1: not resumed)
  std::string integrator;
  std::string solver;  ///< the solver's model ("paper")
  std::vector<std::pair<std::string, double>> solver_stats;  ///< its figures (Solver::stats)
  // The carpet, when the scene writes it (output.carpet).
  bool carpet = false;
  double carpet_spacing_m = 0, carpet_ms = 0;  ///< vertex spacing; total build time
  int64_t carpet_frames = 0;                   ///< meshes written per format
  uint64_t carpet_quads = 0;                   ///< quads drawn at the last frame
  // Rendering, when the run drew frames.
  bool rendered = false;
  int64_t frames = 0;
  double render_ms = 0;           ///< total drawing and PNG writing time
  std::string video, poster, gl_renderer;  ///< file names under the output directory
  uint64_t poster_sprites = 0;    ///< spray sprites drawn in the poster
  bool water_mask = false;        ///< render.water_mask: the poster's mask figures below
  MaskStats poster_mask;
  // Flood answers, when the scene asks for them (flood.enabled).
  bool flood = false;
  FloodReport flood_report;
  double reservoir_volume_m3 = 0;                 ///< particle volume the reservoirs started with
  double reservoir_geometric_m3 = 0;              ///< their volume between terrain and water level
  std::vector<std::pair<std::string, std::array<double, 2>>> hydrograph_volumes;  ///< name, (table, delivered) m^3
  std::vector<std::pair<std::string, double>> breaches;  ///< dam name, breach start (s)
};

/// The summary as the JSON text of summary.json.
std::string summary_json(const RunSummary& s);

/// The flood report as the text printed at the end of a run.
std::string flood_text(const RunSummary& s);

}  // namespace rivulet
