// `rivulet bench carpet`: the CPU carpet's build rate and its share of a step.
#pragma once

#include <string>
#include <vector>

struct BenchCarpetOptions {
  std::vector<std::string> scenes{"river-20k", "cascade", "canyon", "flood"};
  int steps = 60;       ///< simulation steps, each followed by one carpet build
  int repeats = 5;      ///< chunks of steps; medians reported
  double spacing = 0;   ///< carpet vertex spacing (m); 0: twice the largest particle radius
  std::string csv;
};

int bench_carpet(const BenchCarpetOptions& o);
