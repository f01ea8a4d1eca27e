// `rivulet bench step`: whole-step throughput of the built-in scenes.
#pragma once

#include <string>
#include <vector>

struct BenchStepOptions {
  std::vector<std::string> scenes{"cascade", "canyon"};
  std::vector<int> threads{1, 2};
  int steps = 300;    ///< timed steps per scene and thread count
  int repeats = 5;    ///< the timed steps are split in this many chunks; median reported
  std::string csv;    ///< CSV output (empty: none)
};

/// Runs each scene until its springs have released their particles, then times
/// steps, the repeats interleaving the scenes and the thread counts; prints a table
/// with steps/s and ms per stage, and, for scenes X-100k and X-1m run together, the
/// ratio of their times per step. Returns the exit status.
int bench_step(const BenchStepOptions& o);
