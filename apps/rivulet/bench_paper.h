// `rivulet bench paper`: the paper's three results as frames per second, a frame being
// one simulation step, the carpet's update and a rendered image.
#pragma once

#include <string>
#include <vector>

struct BenchPaperOptions {
  std::vector<std::string> scenes{"cascade", "canyon", "flood"};
  int frames = 120;     ///< timed frames per scene
  int repeats = 4;      ///< chunks of frames; the median chunk is reported
  std::string csv;
};

int bench_paper(const BenchPaperOptions& o);
