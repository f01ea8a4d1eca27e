// `rivulet bench neighbors`: the neighbour-search family against the particle count,
// the paper's Figure 3 redrawn.
#pragma once

#include <string>
#include <vector>

struct BenchNeighborsOptions {
  std::vector<long long> sizes{1000, 2000, 5000, 10000, 20000, 50000, 100000, 200000, 500000, 1000000};
  std::vector<std::string> layouts{"river", "dense"};
  std::vector<std::string> methods{"staggered", "octree", "octree-full", "octree-leaves", "sorted", "hashgrid", "brute"};
  /// rows: every point's neighbour row (what the SPH sums read); pairs: each pair once
  /// (collision detection, what the paper's Figure 3 times), for the methods that
  /// have that form (staggered, octree, octree-full, octree-leaves, brute).
  std::vector<std::string> queries{"rows", "pairs"};
  int repeats = 5;           ///< timed builds per size, method and layout; the median is reported
  int threads = 0;           ///< 0: all cores
  long long brute_max = 20000;  ///< brute force only up to this many points
  std::string csv;           ///< CSV output (empty: none)
  std::string plot;          ///< PNG of time against particle count, rows (empty: none)
  std::string pairs_plot;    ///< the same for the pairs query: the paper's Figure 3 (empty: none)
  std::string points;        ///< raw little-endian float32 x, y, z triples instead of the layouts
  double radius = 0;         ///< cut-off for --points (m)
};

/// Times build + query of every method on every size and layout, interleaving the
/// methods in each repeat; prints the table and the ratios. Returns the exit status.
int bench_neighbors(const BenchNeighborsOptions& o);
