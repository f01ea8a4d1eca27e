// Internal: a run's checkpoint, DIR/checkpoint.bin. It holds what the caller needs
// to make the same model again (RunOptions::request), a fingerprint of that model,
// the files the run had written, the run loop's clocks, the state, the workspace's
// schedule and solver, and every sink's accumulators, then a checksum of it all.
// Written atomically; read whole and checked before any of it is used.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "rivulet/model.h"
#include "rivulet/sim.h"
#include "rivulet/sinks.h"
#include "rivulet/state.h"

namespace rivulet {

/// The checkpoint's file name under the output directory.
inline constexpr const char* kCheckpointFile = "checkpoint.bin";

/// The run loop's own part of a checkpoint.
struct CheckpointHead {
  std::string request;               ///< RunOptions::request
  uint64_t fingerprint = 0;          ///< model_fingerprint()
  std::vector<std::string> files;    ///< the run's files when it was written (relative to the directory)
  double next_frame = 0, next_checkpoint = 0;  ///< when the next output and checkpoint fall due (s)
  int64_t written = 0;               ///< checkpoints written so far, this one included
};

/// A hash of what a model is made from that a resumed run must find unchanged: the
/// terrain's grid and heights, the name and seed, and the counts of sources, dams and
/// places (the scene's text itself travels in the request).
uint64_t model_fingerprint(const Model& m);

/// Writes dir/checkpoint.bin atomically.
void write_checkpoint(const std::string& dir, const CheckpointHead& head, const State& s, const Workspace& w,
                      const std::vector<std::unique_ptr<OutputSink>>& sinks);

/// Reads and checks dir/checkpoint.bin whole, returning its bytes; throws UserError
/// naming the file when it is missing, damaged or of another version.
std::string read_checkpoint_bytes(const std::string& dir);
/// The head of checkpoint bytes (the request first, for the caller to make the model).
CheckpointHead read_checkpoint_head(const std::string& bytes, const std::string& dir);
/// The rest: into a fresh state, workspace and the sinks made for the same model,
/// after checking the model's fingerprint.
CheckpointHead load_checkpoint(const std::string& bytes, const std::string& dir, const Model& m, State& s,
                               Workspace& w, const std::vector<std::unique_ptr<OutputSink>>& sinks);

/// The files under dir the run wrote so far (every file but the manifest, the
/// checkpoint and those there before the run), relative to dir, sorted.
std::vector<std::string> run_files(const std::string& dir);
/// Takes dir back for a resumed run: removes every file the run wrote after its
/// checkpoint (not in `files`, not there before the run) and marks the manifest
/// unfinished again. Throws UserError when dir holds no unfinished run's manifest.
void reopen_output_dir(const std::string& dir, const std::vector<std::string>& files);

}  // namespace rivulet
