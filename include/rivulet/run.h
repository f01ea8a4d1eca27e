// rivulet run driver: steps a model to its end, writes particle files and summary.json.
#pragma once

#include <atomic>
#include <functional>
#include <string>

#include "rivulet/model.h"
#include "rivulet/sim.h"
#include "rivulet/state.h"
#include "rivulet/summary.h"

namespace rivulet {

/// How a run proceeds and what it writes.
struct RunOptions {
  int64_t steps = -1;       ///< stop after this many steps (-1: use duration)
  double duration = -1;     ///< simulated seconds (-1: the model's duration)
  std::string out_dir;      ///< where files go; empty writes nothing
  bool progress = false;    ///< draw a progress bar on stderr
  /// Set nonzero (the number of the signal that asks, SIGINT or SIGTERM) to end the
  /// run cleanly: the step under way finishes, the sinks write what they have (no
  /// video) and the summary's status is "interrupted".
  const std::atomic<int>* stop = nullptr;
  /// Set true just before the run writes its first file (after the scene's state,
  /// its reservoirs filled and settled, exists): until then a signal handler may end
  /// the process at once, as nothing would be lost.
  std::atomic<bool>* writing = nullptr;
  bool render = true;       ///< false (--no-render): no frames, poster or video whatever the scene says
  /// An out_dir that holds an earlier run's files (its manifest.txt) is refused unless
  /// this is set, which removes those files first (--overwrite).
  bool overwrite = false;
  /// Simulated seconds between checkpoints (--checkpoint-interval; 0: none): the whole
  /// state in out_dir/checkpoint.bin, written atomically after the first step at or
  /// past each multiple, and when the run is interrupted. A run that ends ok removes it.
  double checkpoint_interval = 0;
  /// The caller's record of how the run was asked for, kept in each checkpoint for
  /// `rivulet resume`, which reads it back (checkpoint_request()) to make the same
  /// model and options.
  std::string request;
  /// How the run was asked for, as a shell would take it (summary.json "run"); the
  /// library's callers may leave it empty.
  std::string command_line;
  /// Continue the run whose checkpoint is in out_dir instead of starting afresh: the
  /// files it wrote after the checkpoint are removed, and the run goes on
  /// bit-identically to one never stopped (the model must be the one it was taken of).
  bool resume = false;
  /// Called after every step and its outputs (and checkpoint), with the state: for a
  /// caller that watches the run, or stops it through `stop`.
  std::function<void(const State&)> after_step;
};

/// The request (RunOptions::request) kept in dir's checkpoint; throws UserError when
/// dir holds none, or a damaged one or one of another build.
std::string checkpoint_request(const std::string& dir);

/// The run's claim on its output directory: refuses one that holds an earlier run's
/// files (its manifest.txt, or a summary.json) unless `overwrite`, which removes the
/// files that manifest lists (an unfinished run's: every file but those it found
/// there), then writes a manifest marking the run unfinished, listing the files
/// already there (which are kept). finish_manifest() lists what the run wrote.
void claim_output_dir(const std::string& dir, bool overwrite);
/// Rewrites dir/manifest.txt with every file under dir the run wrote (every file
/// but those claim_output_dir() found), atomically.
void finish_manifest(const std::string& dir);

/// Runs the model from a fresh state, stepping it and calling the output sinks the
/// scene asks for (make_sinks(), include/rivulet/sinks.h): when out_dir is set they
/// write the particle files, carpet meshes, frames and video, flood rasters and
/// gauges, and summary.json. The summary's status says how it ended: "interrupted"
/// (o.stop), "failed" when a step made particles non-finite under
/// sim.on_instability = "stop" (the error is printed on stderr). Once the output
/// directory exists, an exception from a step or a sink still ends every sink (the
/// summary is written, status "failed") and is rethrown after.
RunSummary run_simulation(const Model& m, const RunOptions& o, State* final_state = nullptr);

/// The summary of a state (what summary.json holds, without the outputs' parts):
/// counts, volumes, timings, the solver's figures; wall_s the stepping time it took.
void fill_summary(const Model& m, const State& s, const Workspace& w, double wall_s, RunSummary& r);


}  // namespace rivulet
