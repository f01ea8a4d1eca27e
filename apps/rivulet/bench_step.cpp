#include "bench_step.h"

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <thread>

#include "rivulet/rivulet.h"

namespace {

std::string cpu_model() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
  return "unknown";
}

// Simulated time by which every spring has stopped or reached its cap (s), or the
// scene's duration when that comes first.
double release_time(const rivulet::Model& m) {
  double t = 0;
  for (const auto& sp : m.springs) {
    double end = sp.stop;
    if (sp.max_particles >= 0 && sp.rate > 0) end = std::min(end, sp.start + sp.max_particles / sp.rate);
    t = std::max(t, end);
  }
  return std::min(t, m.duration);
}

}  // namespace

int bench_step(const BenchStepOptions& o) {
  using namespace rivulet;
  std::printf("machine: %s, %u hardware threads\n", cpu_model().c_str(), std::thread::hardware_concurrency());
  std::printf("%-10s %7s %9s %10s %10s", "scene", "threads", "particles", "steps/s", "ms/step");
  for (int k = 0; k < static_cast<int>(Stage::count); ++k) std::printf(" %9s", stage_name(static_cast<Stage>(k)));
  std::printf("\n");
  std::ofstream csv;
  if (!o.csv.empty()) {
    csv.open(o.csv);
    if (!csv) throw UserError(o.csv, "cannot create the CSV file");
    csv << "scene,threads,particles,steps_per_s,ms_per_step";
    for (int k = 0; k < static_cast<int>(Stage::count); ++k) csv << ",ms_" << stage_name(static_cast<Stage>(k));
    csv << ",cpu\n";
  }
  for (const std::string& name : o.scenes) {
    const Model m = load_model(name);
    const double warm = release_time(m);
    for (int t : o.threads) {
      set_thread_count(t);
      State s = make_state(m);
      Workspace w;
      while (s.time < warm) step(m, s, w);
      std::vector<double> rates;
      const auto before = s.timing_ms;
      const int chunk = std::max(1, o.steps / std::max(1, o.repeats));
      for (int r = 0; r < std::max(1, o.repeats); ++r) {
        Stopwatch sw;
        for (int q = 0; q < chunk; ++q) step(m, s, w);
        rates.push_back(chunk / (sw.ms() * 1e-3));
      }
      std::sort(rates.begin(), rates.end());
      const double med = rates[rates.size() / 2];
      const int timed = chunk * std::max(1, o.repeats);
      std::printf("%-10s %7d %9zu %10.1f %10.3f", name.c_str(), t, s.p.size(), med, 1000.0 / med);
      if (csv) csv << name << ',' << t << ',' << s.p.size() << ',' << med << ',' << 1000.0 / med;
      for (size_t k = 0; k < s.timing_ms.size(); ++k) {
        const double ms = (s.timing_ms[k] - before[k]) / timed;
        std::printf(" %9.3f", ms);
        if (csv) csv << ',' << ms;
      }
      std::printf("\n");
      if (csv) csv << ",\"" << cpu_model() << "\"\n";
    }
  }
  return 0;
}
