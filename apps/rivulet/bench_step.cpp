#include "bench_step.h"

#include "bench_common.h"

#include <algorithm>
#include <array>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <thread>

#include "rivulet/rivulet.h"
#include "rivulet/synthetic.h"

namespace {

using namespace rivulet;
using bench::cpu_model;

// One scene, warmed up, with a state and a workspace per thread count, and its step
// rates per thread count (steps/s, one per repeat).
struct SceneRun {
  std::string name;
  Model m;
  std::vector<State> states;
  std::vector<Workspace> works;
  std::vector<std::vector<double>> rates;
  std::vector<std::array<double, static_cast<size_t>(Stage::count)>> before;
  int chunk = 2;
};

// The table's header, and the CSV's when one is written.
void print_header(bool want_csv, std::ostringstream& csv) {
  std::printf("machine: %s, %u hardware threads\n", cpu_model().c_str(), std::thread::hardware_concurrency());
  std::printf("%-10s %7s %9s %10s %10s", "scene", "threads", "particles", "steps/s", "ms/step");
  for (int k = 0; k < static_cast<int>(Stage::count); ++k) std::printf(" %9s", stage_name(static_cast<Stage>(k)));
  std::printf("\n");
  if (want_csv) {
    csv << "scene,threads,particles,steps_per_s,ms_per_step";
    for (int k = 0; k < static_cast<int>(Stage::count); ++k) csv << ",ms_" << stage_name(static_cast<Stage>(k));
    csv << ",x_paper,cpu,bytes_per_particle\n";
  }
}

// Warms the scene up once and gives each thread count a copy, after one untimed step
// that allocates its buffers.
void warm_up(SceneRun& sr, const BenchStepOptions& o) {
  const size_t nt = o.threads.size();
  State warm_state;
  {
    Workspace w;
    bench::warm_scene(sr.name, sr.m, warm_state, w);
  }
  sr.states.assign(nt, warm_state);
  sr.works.resize(nt);
  sr.rates.resize(nt);
  sr.before.resize(nt);
  // Large scenes take fewer steps per chunk: about a million particle-steps, but an
  // even number of at least two, so that every chunk holds as many neighbour builds
  // (one per two steps) as the steps in between.
  const size_t n0 = std::max<size_t>(1, warm_state.p.size());
  sr.chunk = std::clamp(o.steps / std::max(1, o.repeats), 2, std::max(2, static_cast<int>(1000000 / n0)));
  sr.chunk += sr.chunk % 2;
  for (size_t q = 0; q < nt; ++q) {
    set_thread_count(o.threads[q]);
    step(sr.m, sr.states[q], sr.works[q]);
    sr.before[q] = sr.states[q].timing_ms;
  }
}

// The repeats, each a chunk of steps of every scene at every thread count in turn.
void time_runs(std::vector<SceneRun>& runs, const BenchStepOptions& o) {
  for (int r = 0; r < std::max(1, o.repeats); ++r)
    for (SceneRun& sr : runs)
      for (size_t q = 0; q < o.threads.size(); ++q) {
        set_thread_count(o.threads[q]);
        Stopwatch sw;
        for (int k = 0; k < sr.chunk; ++k) step(sr.m, sr.states[q], sr.works[q]);
        sr.rates[q].push_back(sr.chunk / (sw.ms() * 1e-3));
      }
}

// The scene's rows of the table (and the CSV), one per thread count, and the speed-up
// from the first thread count to the last; returns the median rates.
std::vector<double> report_run(SceneRun& sr, const BenchStepOptions& o, bool want_csv, std::ostringstream& csv) {
  const size_t nt = o.threads.size();
  const std::string& name = sr.name;
  const double paper = name == "cascade" ? 68.0 : name == "canyon" ? 26.0 : 0.0;
  std::vector<double> medians;
  for (size_t q = 0; q < nt; ++q) {
    const State& s = sr.states[q];
    std::sort(sr.rates[q].begin(), sr.rates[q].end());
    const double med = sr.rates[q][sr.rates[q].size() / 2];
    medians.push_back(med);
    const int timed = sr.chunk * std::max(1, o.repeats);
    std::printf("%-10s %7d %9zu %10.1f %10.3f", name.c_str(), o.threads[q], s.p.size(), med, 1000.0 / med);
    if (want_csv) csv << name << ',' << o.threads[q] << ',' << s.p.size() << ',' << med << ',' << 1000.0 / med;
    for (size_t k = 0; k < s.timing_ms.size(); ++k) {
      const double ms = (s.timing_ms[k] - sr.before[q][k]) / timed;
      std::printf(" %9.3f", ms);
      if (want_csv) csv << ',' << ms;
    }
    const double bytes = s.p.size() ? double(memory_bytes(s, sr.works[q])) / s.p.size() : 0.0;
    std::printf(" %7.0f B/particle", bytes);
    if (paper > 0) std::printf("  %5.1fx paper", med / paper);
    std::printf("\n");
    if (want_csv)
      csv << ',' << (paper > 0 ? med / paper : 0.0) << ",\"" << cpu_model() << "\"," << bytes << "\n";
  }
  if (nt > 1)
    std::printf("%-10s speed-up %d -> %d threads: %.2fx\n", name.c_str(), o.threads[0], o.threads[nt - 1],
                medians[nt - 1] / medians[0]);
  return medians;
}

// The cost's growth: time per step at 1M against 100k particles, where both ran.
void print_growth(const std::vector<SceneRun>& runs, const std::vector<std::vector<double>>& medians,
                  const BenchStepOptions& o) {
  for (size_t a = 0; a < runs.size(); ++a) {
    const std::string& na = runs[a].name;
    if (na.size() < 5 || na.compare(na.size() - 5, 5, "-100k") != 0) continue;
    const std::string big = na.substr(0, na.size() - 5) + "-1m";
    for (size_t b = 0; b < runs.size(); ++b)
      if (runs[b].name == big)
        for (size_t q = 0; q < o.threads.size(); ++q)
          std::printf("%-10s time per step, 1m / 100k, %d thread(s): %.1fx\n", big.c_str(), o.threads[q],
                      medians[a][q] / medians[b][q]);
  }
}

}  // namespace

int bench_step(const BenchStepOptions& o) {
  // The CSV is collected here and written at the end under a temporary name, then
  // renamed: an interrupted benchmark leaves no half-written file.
  std::ostringstream csv;
  const bool want_csv = !o.csv.empty();
  print_header(want_csv, csv);
  // Every scene is warmed up first and kept; the repeats then interleave the scenes
  // and the thread counts, so that a slow spell of a shared machine hits them alike
  // (ratios between scenes, such as 1M against 100k particles, come out fair).
  std::vector<SceneRun> runs(o.scenes.size());
  for (size_t c = 0; c < o.scenes.size(); ++c) {
    runs[c].name = o.scenes[c];
    warm_up(runs[c], o);
  }
  time_runs(runs, o);
  std::vector<std::vector<double>> medians(runs.size());
  for (size_t c = 0; c < runs.size(); ++c) medians[c] = report_run(runs[c], o, want_csv, csv);
  print_growth(runs, medians, o);
  if (want_csv) write_atomic(o.csv, [&](std::ostream& out) { out << csv.str(); });
  return 0;
}
