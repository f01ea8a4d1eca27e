// rivulet output sinks: each output of a run is one sink, and the run loop walks them.
// A new output is a new sink in src/output/ and a line in make_sinks(); it reads the
// model and the state and writes under the output directory, nothing else.
#pragma once

#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include "rivulet/archive.h"
#include "rivulet/model.h"
#include "rivulet/state.h"
#include "rivulet/summary.h"

namespace rivulet {

/// What a sink sees at each call.
struct SinkContext {
  const Model& m;
  const State& s;
  const std::string& dir;  ///< the output directory; empty: write no files
  const std::atomic<int>* stop = nullptr;  ///< nonzero: the run is being interrupted (RunOptions::stop)
  bool files() const { return !dir.empty(); }
  /// Whether the run is being interrupted: a long output skips or cuts short its work.
  bool stopping() const { return stop && stop->load() != 0; }
};

/// One output of a run. The run calls begin() once after the first state exists and
/// the output directory is made, after_step() after every step, on_frame() at every
/// output interval (output.interval), then end() once, in the sinks' order; end()
/// adds the sink's part of the summary. A sink that cannot work (no EGL or ffmpeg
/// for the frames) throws from its constructor, before anything is written. end() is
/// called also when the run was interrupted, failed, or an earlier sink's end()
/// threw: it writes what it has.
class OutputSink {
 public:
  virtual ~OutputSink() = default;
  /// Its name, for messages and docs ("particles", "carpet", ...).
  virtual const char* name() const = 0;
  /// What it writes under the output directory (for messages and docs).
  virtual const char* writes() const = 0;
  virtual void begin(const SinkContext&) {}
  virtual void after_step(const SinkContext&) {}
  virtual void on_frame(const SinkContext&) {}
  virtual void end(const SinkContext&, RunSummary&) {}
  /// What it carries from step to step (a flood's accumulators, the carpet, the files
  /// it has listed), for a checkpoint taken after after_step() and on_frame(); a
  /// sink that carries nothing writes nothing.
  virtual void save(ArchiveWriter&) const {}
  /// Reads back what save() wrote, into a sink made for the same model; begin() is
  /// not called on a resumed run.
  virtual void load(ArchiveReader&) {}
};

/// What the sinks may be asked for beyond the scene.
struct SinkOptions {
  bool files = false;   ///< an output directory is set
  bool render = true;   ///< frames, poster and video allowed (false: --no-render)
  double duration = 0;  ///< the run's simulated length (s)
};

/// The sinks the scene asks for, in the order they run: flood (flood.enabled), gauges
/// (with it, with files), carpet (output.carpet, or frames to draw it in), frames (output.render with files
/// and rendering allowed), particles (output.vtp with files), and the summary last
/// (with files). Throws UserError when one cannot be made.
std::vector<std::unique_ptr<OutputSink>> make_sinks(const Model& m, const SinkOptions& o);

}  // namespace rivulet
