// The rivulet command line: run, scenes, info, bench.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <vector>

#include "bench_carpet.h"
#include "bench_neighbors.h"
#include "bench_paper.h"
#include "bench_step.h"
#include "view.h"
#include "rivulet/rivulet.h"

namespace {

// SIGINT and SIGTERM: before the run writes anything (the scene, the raster, the
// model) they end the process at once, as nothing would be lost; once it writes,
// the first one asks it to stop cleanly (RunOptions::stop, polled every step and by
// the long outputs), and a second one ends it at once. Exit status 130 either way.
std::atomic<int> g_signal{0};        // the signal that asked the run to stop
std::atomic<bool> g_writing{false};  // the run has begun: stop it cleanly
static_assert(std::atomic<int>::is_always_lock_free && std::atomic<bool>::is_always_lock_free,
              "the signal handler needs lock-free atomics");

void on_signal(int sig) {
  if (!g_writing.load() || g_signal.load() != 0) ::_exit(130);
  g_signal.store(sig);
}

void install_signal_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = SA_RESTART;  // the reads and writes under way carry on; the run polls the flag
  ::sigaction(SIGINT, &sa, nullptr);
  ::sigaction(SIGTERM, &sa, nullptr);
}

// What `rivulet run` reads from its command line.
struct RunArgs {
  std::string scene = "cascade", out;
  int64_t steps = -1, seed = -1;
  double duration = -1, checkpoint_interval = 0;
  std::string max_memory;  // --max-memory as given ("8G"); empty: the default
  int threads = 0;
  std::vector<std::string> sets;
  bool no_render = false, quiet = false, overwrite = false, verbose = false;
};

// What a checkpoint keeps of how the run was asked for (RunOptions::request): the
// scene's text as it was read, the working directory, and the options, so that
// `rivulet resume` makes the same model whatever became of the scene file since.
std::string encode_request(const RunArgs& a, const rivulet::SceneSource& src, const std::string& cwd) {
  rivulet::ArchiveWriter w;
  w.tag("request");
  w.str(src.text), w.str(src.source), w.str(src.dir), w.str(cwd);
  w.str(a.scene), w.str(a.out);
  w.pod(a.steps), w.pod(a.seed), w.pod(a.duration), w.pod(a.checkpoint_interval), w.pod(a.threads);
  w.pod(a.no_render);
  w.str(a.max_memory);
  w.pod<uint64_t>(a.sets.size());
  for (const std::string& k : a.sets) w.str(k);
  return w.data();
}

RunArgs decode_request(const std::string& request, const std::string& dir, rivulet::SceneSource& src,
                       std::string& cwd) {
  rivulet::ArchiveReader r(request, dir + "/checkpoint.bin");
  RunArgs a;
  r.tag("request");
  r.str(src.text), r.str(src.source), r.str(src.dir), r.str(cwd);
  r.str(a.scene), r.str(a.out);
  r.pod(a.steps), r.pod(a.seed), r.pod(a.duration), r.pod(a.checkpoint_interval), r.pod(a.threads);
  r.pod(a.no_render);
  r.str(a.max_memory);
  for (uint64_t k = 0, n = r.get<uint64_t>(); k < n; ++k) a.sets.push_back(r.str());
  if (!r.done()) r.fail("bytes after the request");
  return a;
}

// The options of `rivulet run` that the scene does not check.
void check_run_options(const CLI::App& run, int64_t steps, double duration, int threads, double checkpoint_interval) {
  using rivulet::UserError;
  if (run.count("--checkpoint-interval") && !(std::isfinite(checkpoint_interval) && checkpoint_interval >= 1e-6))
    throw UserError("--checkpoint-interval",
                    fmt::format("expected simulated seconds between checkpoints, finite and >= 1e-6, not {}",
                                checkpoint_interval));
  if (run.count("--steps") && steps < 0)
    throw UserError("--steps", "expected a number of steps >= 0, not " + std::to_string(steps));
  if (run.count("--duration") && !(std::isfinite(duration) && duration >= 0))
    throw UserError("--duration", fmt::format("expected a finite duration >= 0 s, not {}", duration));
  if (threads < 0 || threads > 4096)
    throw UserError("--threads",
                    "expected a thread count in [0, 4096] (0: all cores), not " + std::to_string(threads));
}

// Runs a scene, or (src given) resumes the run whose checkpoint is in a.out with the
// scene text it kept.
// The command line as a POSIX shell would take it back: each argument single-quoted
// unless it is plain.
std::string g_command_line;
std::string quoted_command_line(int argc, char** argv) {
  std::string out;
  for (int k = 0; k < argc; ++k) {
    const std::string a = argv[k];
    const bool plain = !a.empty() && a.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-./=:,+@%") == std::string::npos;
    if (k) out += ' ';
    if (plain) {
      out += a;
      continue;
    }
    out += '\'';
    for (char c : a) {
      if (c == '\'') out += "'\\''";
      else out += c;
    }
    out += '\'';
  }
  return out;
}

int cmd_run(const RunArgs& a, const rivulet::SceneSource* resumed = nullptr) {
  using namespace rivulet;
  install_signal_handlers();
  double limit = 0;
  if (!a.max_memory.empty() && !parse_byte_size(a.max_memory, limit))
    throw UserError("--max-memory", "expected a size > 0 such as 512M, 8G or 1.5T (powers of 1024), not '" +
                                        a.max_memory + "'");
  set_memory_limit(limit);  // before the model: the raster and the sources are checked against it
  const bool quiet = a.quiet;
  std::vector<std::string> overrides = a.sets;
  if (a.seed >= 0) overrides.push_back("sim.seed=" + std::to_string(a.seed));
  // What the command line sets beyond the scene goes into it too, so that the scene as
  // run (scene.resolved.toml) says how long the run was and whether it rendered.
  if (a.steps >= 0) overrides.push_back("sim.steps=" + std::to_string(a.steps));
  if (a.duration >= 0) {
    char d[48];
    std::snprintf(d, sizeof d, "sim.duration=%.17g", a.duration);
    overrides.push_back(d);
  }
  if (a.no_render) overrides.push_back("output.render=false");
  SceneSource src = resumed ? *resumed : read_scene_source(a.scene);
  if (!resumed) src.dir = std::filesystem::absolute(src.dir).lexically_normal().string();
  const SceneSettings ss = parse_scene(src.text, src.source, src.dir, overrides);
  Model m = model_of_scene(ss);
  // A count of our own (0: all cores) is capped at the cores left idle when the
  // machine was busy at the start (choose_wait_policy); a count given is kept.
  int busy_cap = 0;
  if (a.threads == 0 && ss.threads == 0)
    if (const char* idle = std::getenv("RIVULET_IDLE_CORES")) busy_cap = std::max(1, std::atoi(idle));
  set_thread_count(a.threads > 0 ? a.threads : ss.threads);
  if (busy_cap > 0 && busy_cap < thread_count()) set_thread_count(busy_cap);
  const std::string out = a.out.empty() ? "out/" + m.name : a.out;
  RunOptions o;
  o.steps = a.steps;
  o.duration = a.duration;
  o.out_dir = out;
  o.progress = !quiet;
  o.stop = &g_signal;
  o.render = !a.no_render;
  o.overwrite = a.overwrite;
  o.checkpoint_interval = a.checkpoint_interval;
  o.resume = resumed != nullptr;
  o.command_line = g_command_line;
  if (o.checkpoint_interval > 0) {
    RunArgs kept = a;
    kept.out = std::filesystem::absolute(out).lexically_normal().string();
    o.request = encode_request(kept, src, std::filesystem::current_path().string());
  }
  const bool verbose = a.verbose;
  if (!quiet)
    std::fprintf(stderr, "rivulet: %s on a %d x %d terrain (%.1f x %.1f m), %d thread(s)%s\n",
                 m.name.c_str(), m.terrain.nx(), m.terrain.ny(), m.terrain.x1() - m.terrain.x0(),
                 m.terrain.y1() - m.terrain.y0(), thread_count(),
                 busy_cap > 0 && busy_cap == thread_count() ? " (the cores other processes leave idle; --threads sets it)" : "");
  o.writing = &g_writing;  // set by the run as it begins to write
  RunSummary r = run_simulation(m, o);
  if (r.resumed_at_step >= 0 && !quiet)
    std::fprintf(stderr, "rivulet: resumed at step %lld\n", static_cast<long long>(r.resumed_at_step));
  if (r.flood) std::printf("%s", flood_text(r).c_str());
  if (verbose) {
    // Where the wall time went, stage by stage (summary.json's timing_ms).
    double total = 0;
    for (double t : r.timing_ms) total += t;
    std::fprintf(stderr, "rivulet: stage timings (%.0f ms in all):\n", total);
    for (size_t k = 0; k < r.timing_ms.size(); ++k)
      std::fprintf(stderr, "  %-12s %10.1f ms  %5.1f %%\n", stage_name(static_cast<Stage>(k)), r.timing_ms[k],
                   total > 0 ? 100.0 * r.timing_ms[k] / total : 0.0);
  }
  if (r.counters.cfl_warnings > 0) {
    const char* condition = m.sph.model == SphModel::paper   ? "dt * max(speed, sqrt(stiffness)) > sim.cfl * sph.h"
                            : m.sph.model == SphModel::wcsph ? "dt * (speed + sound speed) > sim.cfl * sph.h / 2"
                                                             : "dt * speed > sim.cfl * sph.h / 2";
    std::fprintf(stderr, "rivulet: warning: %llu of %lld steps broke the CFL condition (%s); lower sim.dt%s\n",
                 static_cast<unsigned long long>(r.counters.cfl_warnings), static_cast<long long>(r.steps), condition,
                 m.sph.model == SphModel::paper ? "" : " or remove it (the solver then chooses the step)");
  }
  std::printf("%s: %lld steps, %.2f s simulated in %.2f s (%.0f steps/s); particles %llu emitted, "
              "%llu alive, %llu absorbed, %llu left; below terrain %llu; summary in %s/summary.json\n",
              r.scene.c_str(), static_cast<long long>(r.steps), r.sim_time_s, r.wall_s, r.steps_per_s,
              static_cast<unsigned long long>(r.counters.emitted),
              static_cast<unsigned long long>(r.alive),
              static_cast<unsigned long long>(r.counters.absorbed),
              static_cast<unsigned long long>(r.counters.left_domain),
              static_cast<unsigned long long>(r.diag.below_terrain), out.c_str());
  if (r.counters.nan_removed > 0 && m.on_instability == OnInstability::remove)
    std::fprintf(stderr, "rivulet: warning: %llu particle(s) became non-finite in %llu step(s) and were removed\n",
                 static_cast<unsigned long long>(r.counters.nan_removed),
                 static_cast<unsigned long long>(r.counters.nonfinite_steps));
  if (r.status == RunStatus::interrupted)
    std::fprintf(stderr, "rivulet: %s at step %lld; the outputs so far are written (no video)\n", r.reason.c_str(),
                 static_cast<long long>(r.steps));
  // 130 as a shell reports a process ended by SIGINT; 3: the simulation failed (the
  // error was printed when it happened).
  return r.status == RunStatus::interrupted ? 130 : r.status == RunStatus::failed ? 3 : 0;
}

int cmd_scenes() {
  for (const auto& e : rivulet::list_scenes()) std::printf("%-10s %s\n", e.name.c_str(), e.description.c_str());
  return 0;
}

int cmd_info(const std::string& path) {
  const rivulet::RasterInfo i = rivulet::raster_info(path);
  std::printf("file:        %s\n", path.c_str());
  std::printf("driver:      %s\n", i.driver.c_str());
  std::printf("size:        %d x %d samples, %d band(s)\n", i.width, i.height, i.bands);
  std::printf("cell size:   %.3f x %.3f m%s\n", i.cell_x_m, i.cell_y_m,
              i.geographic ? " (geographic raster, projected locally)" : "");
  std::printf("extent:      %.3f x %.3f km\n", i.cell_x_m * i.width / 1000, i.cell_y_m * i.height / 1000);
  std::printf("origin:      %.9g, %.9g (top-left corner)\n", i.geotransform[0], i.geotransform[3]);
  std::printf("pixel:       %.9g, %.9g\n", i.geotransform[1], i.geotransform[5]);
  std::printf("projection:  %s\n", i.projection.c_str());
  if (i.range_scanned) {
    std::printf("heights:     %.3f .. %.3f (raw units)\n", i.min, i.max);
  } else {
    std::printf("heights:     not read (more than %lld samples; crop the raster to see its range)\n",
                rivulet::raster_info_scan_limit);
  }
  if (!i.has_nodata) std::printf("nodata:      none declared\n");
  else if (i.range_scanned) std::printf("nodata:      %g (%lld samples)\n", i.nodata_value, i.nodata_count);
  else std::printf("nodata:      %g\n", i.nodata_value);
  if (i.nan_count > 0)
    std::printf("NaN samples: %lld (a run needs them declared as nodata)\n",
                static_cast<long long>(i.nan_count));
  return 0;
}

CLI::App* add_run(CLI::App& app, RunArgs& a) {
  CLI::App* run = app.add_subcommand("run", "run a scene and write summary.json and particle files");
  run->add_option("scene", a.scene, "built-in scene name or path to a .toml file")->capture_default_str();
  auto* o_steps = run->add_option("--steps", a.steps, "number of steps");
  auto* o_dur = run->add_option("--duration", a.duration, "simulated seconds");
  o_steps->excludes(o_dur);
  run->add_option("--out", a.out, "output directory (default out/NAME)");
  run->add_option("--threads", a.threads, "worker threads (0: all cores)");
  run->add_option("--seed", a.seed, "random seed (overrides sim.seed)")->check(CLI::NonNegativeNumber);
  run->add_option("--set", a.sets, "override a scene key: key=value")->allow_extra_args(false);
  run->add_flag("--no-render", a.no_render, "skip images and video");
  run->add_flag("--verbose,-v", a.verbose, "the stage timings on stderr at the end");
  run->add_flag("--overwrite", a.overwrite, "replace an earlier run's files in the output directory (its manifest.txt)");
  run->add_flag("--quiet,-q", a.quiet, "no progress (a bar on a terminal, a line every 10 s or 5 % otherwise)");
  run->add_option("--max-memory", a.max_memory,
                  "memory the run may plan for: rasters, reservoirs and hydrographs past it are refused, and a run "
                  "whose particles outgrow it stops (512M, 8G; default half of this machine's memory)");
  run->add_option("--checkpoint-interval", a.checkpoint_interval,
                  "simulated seconds between checkpoints (OUT/checkpoint.bin; `rivulet resume OUT` goes on from the "
                  "last); an interrupted run takes one as it stops");
  return run;
}

// What `rivulet resume` reads from its command line.
struct ResumeArgs {
  std::string dir, max_memory;
  int threads = 0;
  bool quiet = false, verbose = false;
};

CLI::App* add_resume(CLI::App& app, ResumeArgs& a) {
  CLI::App* r = app.add_subcommand("resume", "go on with a run from its last checkpoint (run --checkpoint-interval)");
  r->add_option("dir", a.dir, "the run's output directory")->required();
  r->add_option("--threads", a.threads, "worker threads (0: as the run had them; results do not depend on it)");
  r->add_option("--max-memory", a.max_memory, "memory the run may plan for (default: as the run had it)");
  r->add_flag("--verbose,-v", a.verbose, "the stage timings on stderr at the end");
  r->add_flag("--quiet,-q", a.quiet, "no progress");
  return r;
}

// Resumes the run in a.dir with the scene text and options its checkpoint kept,
// from the working directory it was started in (its relative paths start there).
int cmd_resume(const ResumeArgs& ra) {
  using rivulet::UserError;
  if (ra.threads < 0 || ra.threads > 4096)
    throw UserError("--threads", "expected a thread count in [0, 4096] (0: as the run had them), not " +
                                     std::to_string(ra.threads));
  const std::string dir = std::filesystem::absolute(ra.dir).lexically_normal().string();
  rivulet::SceneSource src;
  std::string cwd;
  RunArgs a = decode_request(rivulet::checkpoint_request(dir), dir, src, cwd);
  std::error_code ec;
  std::filesystem::current_path(cwd, ec);
  if (ec) throw UserError(cwd, "cannot enter the directory the run was started in: " + ec.message());
  a.out = dir;
  if (ra.threads > 0) a.threads = ra.threads;
  if (!ra.max_memory.empty()) a.max_memory = ra.max_memory;
  a.quiet = ra.quiet;
  a.verbose = ra.verbose;
  return cmd_run(a, &src);
}

// What `rivulet view` reads from its command line.
struct ViewArgs {
  std::string scene = "cascade", script;
  std::vector<std::string> sets;
};

CLI::App* add_view(CLI::App& app, ViewArgs& a) {
  CLI::App* view = app.add_subcommand("view", "a window to play with the scene (orbit, springs, wind, toggles)");
  view->add_option("scene", a.scene, "built-in scene name or path to a .toml file")->capture_default_str();
  view->add_option("--set", a.sets, "override a scene key: key=value")->allow_extra_args(false);
  view->add_option("--script", a.script,
                   "commands separated by ';': step N, run N, pause, spring X Y, toggle NAME, screenshot FILE, quit");
  return view;
}

CLI::App* add_info(CLI::App& app, std::string& raster) {
  CLI::App* info = app.add_subcommand("info", "describe a raster: size, cell size, georeference, heights");
  info->add_option("raster", raster, "any raster GDAL reads")->required();
  return info;
}

// What `rivulet bench` reads from its command line: one set of options for all the
// benchmarks, each taking the ones it knows.
struct BenchArgs {
  BenchStepOptions step;
  BenchNeighborsOptions neighbors;
  std::string what = "step";
  std::vector<int> threads;
  int repeats = -1;
  double carpet_spacing = 0;
};

CLI::App* add_bench(CLI::App& app, BenchArgs& a) {
  CLI::App* bench = app.add_subcommand("bench", "benchmarks: step (whole steps), neighbors (the search family), carpet, paper (the three results in frames/s)");
  BenchStepOptions& bopt = a.step;
  BenchNeighborsOptions& nopt = a.neighbors;
  bench->add_option("what", a.what, "what to measure: step, neighbors, carpet or paper")->capture_default_str();
  bench->add_option("--scenes", bopt.scenes,
                    "step: scenes to measure; built-in names, .toml files, or synthetic river-N / dense-N "
                    "(N like 20k, 1m); NAME@wcsph or NAME@dfsph runs it with that fluid model")
      ->delimiter(',');
  bench->add_option("--threads", a.threads,
                    "step: thread counts (default 1,2); neighbors: one count (default all cores)")
      ->delimiter(',');
  bench->add_option("--steps", bopt.steps, "step: timed steps per scene")->capture_default_str();
  bench->add_option("--repeats", a.repeats, "timed repeats; the median is reported (default 5)");
  bench->add_option("--csv", bopt.csv, "CSV file to write");
  bench->add_option("--sizes", nopt.sizes, "neighbors: point counts")->delimiter(',');
  bench->add_option("--layouts", nopt.layouts, "neighbors: river, dense")->delimiter(',');
  bench->add_option("--methods", nopt.methods, "neighbors: staggered, octree, octree-full (the paper's full octree, where it fits), octree-leaves (the octree's pairs leaf by leaf), sorted, hashgrid, brute")->delimiter(',');
  bench->add_option("--brute-max", nopt.brute_max, "neighbors: brute force only up to this many points")
      ->capture_default_str();
  bench->add_option("--queries", nopt.queries, "neighbors: rows (each point's neighbours), pairs (each pair once, as the paper's Figure 3 times)")->delimiter(',');
  bench->add_option("--plot", nopt.plot, "neighbors: PNG of time against particle count, rows query");
  bench->add_option("--pairs-plot", nopt.pairs_plot, "neighbors: the same PNG for the pairs query (the paper's Figure 3)");
  bench->add_option("--points", nopt.points, "neighbors: raw little-endian float32 x, y, z triples to measure on");
  bench->add_option("--radius", nopt.radius, "neighbors: cut-off radius for --points (m)");
  bench->add_option("--spacing", a.carpet_spacing, "carpet: vertex spacing (m; default twice the largest radius)");
  return bench;
}

// What `rivulet validate` reads from its command line.
struct ValidateArgs {
  std::vector<std::string> cases;
  std::string resolution = "coarse", model = "wcsph", out = "out/validate";
  int threads = 0;
  bool quiet = false;
  std::vector<std::string> sets;
};

CLI::App* add_validate(CLI::App& app, ValidateArgs& a) {
  CLI::App* v = app.add_subcommand("validate", "the fluid model against analytic solutions and experiments (docs/validation.md)");
  v->add_option("cases", a.cases, "cases to run (default: all)");
  v->add_option("--resolution", a.resolution, "coarse, medium or fine")->capture_default_str();
  v->add_option("--model", a.model, "fluid model: wcsph, dfsph or paper")->capture_default_str();
  v->add_option("--out", a.out, "output directory: a CSV and a PNG per case, validation.json, validation.md")
      ->capture_default_str();
  v->add_option("--threads", a.threads, "worker threads (0: all cores)");
  v->add_option("--set", a.sets, "override a key of every case's scene: key=value")->allow_extra_args(false);
  v->add_flag("--quiet,-q", a.quiet, "no progress line");
  return v;
}

// Runs the cases; exit status 0 when every check passes, 3 when one fails.
int cmd_validate(const ValidateArgs& a) {
  rivulet::ValidateOptions o;
  if (!rivulet::parse_resolution(a.resolution, o.resolution))
    throw rivulet::UserError("--resolution", "expected coarse, medium or fine, not '" + a.resolution + "'");
  if (!rivulet::parse_sph_model(a.model, o.model))
    throw rivulet::UserError("--model", std::string("expected ") + rivulet::sph_model_names() + ", not '" + a.model + "'");
  const std::vector<std::string> all = rivulet::validation_cases();
  const std::vector<std::string> names = a.cases.empty() ? all : a.cases;
  for (const std::string& n : names) rivulet::check_validation_case(n);  // all, before any runs
  if (a.threads > 0) rivulet::set_thread_count(a.threads);
  std::filesystem::create_directories(a.out);
  o.out_dir = a.out;
  o.progress = !a.quiet;
  o.sets = a.sets;
  std::vector<rivulet::ValidationResult> results;
  bool ok = true;
  for (const std::string& n : names) {
    results.push_back(rivulet::run_validation(n, o));
    const rivulet::ValidationResult& r = results.back();
    ok = ok && r.pass();
    std::printf("%-18s %s  %zu particles, dx %.4g m, %llu steps, %.3g s simulated in %.3g s\n", r.name.c_str(),
                r.pass() ? "pass" : "FAIL", r.particles, r.spacing, static_cast<unsigned long long>(r.steps),
                r.simulated_s, r.wall_s);
    for (const rivulet::ValidationCheck& c : r.checks)
      std::printf("    %-32s %12.5g %s %-10.4g %s  [%s]\n", c.name.c_str(), c.value, c.bound ? "<=" : "~", c.bound ? c.tolerance : c.reference,
                  c.bound ? "" : fmt::format("+- {:.3g}", c.tolerance).c_str(), c.pass() ? "ok" : "FAIL");
  }
  rivulet::write_validation_report(results, a.out);
  return ok ? 0 : 3;
}

// Runs the benchmark `bench` names, with the options it takes.
int cmd_bench(const CLI::App& bench, BenchArgs& a) {
  // The benchmarks that run in one thread count: the count given, if one was.
  auto one_thread_count = [&](const std::string& name) -> std::optional<int> {
    if (a.threads.size() > 1) throw rivulet::UserError("--threads", "bench " + name + " takes one thread count");
    if (a.threads.empty()) return std::nullopt;
    return a.threads[0];
  };
  const std::string& what = a.what;
  BenchStepOptions& bopt = a.step;
  if (what == "neighbors") {
    BenchNeighborsOptions& nopt = a.neighbors;
    if (auto t = one_thread_count(what)) nopt.threads = *t;
    if (a.repeats >= 0) nopt.repeats = a.repeats;
    nopt.csv = bopt.csv;
    return bench_neighbors(nopt);
  }
  if (what == "carpet") {
    BenchCarpetOptions copt;
    if (bench.count("--scenes")) copt.scenes = bopt.scenes;
    if (bench.count("--steps")) copt.steps = bopt.steps;
    if (a.repeats >= 0) copt.repeats = a.repeats;
    if (auto t = one_thread_count(what)) rivulet::set_thread_count(*t);
    copt.spacing = a.carpet_spacing;
    copt.csv = bopt.csv;
    return bench_carpet(copt);
  }
  if (what == "paper") {
    BenchPaperOptions popt;
    if (bench.count("--scenes")) popt.scenes = bopt.scenes;
    if (bench.count("--steps")) popt.frames = bopt.steps;
    if (a.repeats >= 0) popt.repeats = a.repeats;
    if (auto t = one_thread_count(what)) rivulet::set_thread_count(*t);
    popt.csv = bopt.csv;
    return bench_paper(popt);
  }
  if (what != "step")
    throw rivulet::UserError("bench", "unknown benchmark '" + what + "' (expected: step, neighbors, carpet, paper)");
  if (!a.threads.empty()) bopt.threads = a.threads;
  if (a.repeats >= 0) bopt.repeats = a.repeats;
  return bench_step(bopt);
}

}  // namespace

// On a machine busy when a run starts, OpenMP's threads should sleep, not
// spin, while they wait at the end of a parallel loop: spinning takes the cores the
// other jobs and the working thread need (the flood under a competing 2-thread load
// took 3.7 times its quiet time, 2.0 times with passive waits), while on a quiet
// machine the spin saves the wake-ups (passive waits cost 15 % there). libgomp reads
// its wait policy once, before main, so the choice re-executes the program with
// OMP_WAIT_POLICY set. A policy the user set is kept; benchmarks keep the default.
//
// The same look at the machine caps the threads of a run that chooses its own count
// (no --threads, sim.threads = 0) at the cores the other runnable processes leave,
// and at least one: beside a 2-thread load on 2 cores, the flood's 300 dfsph steps
// took 4.4-4.8 s on one thread against 3.7-8.0 s on two (2.0 s quiet). The cap
// travels to the re-executed program in RIVULET_IDLE_CORES.
void choose_wait_policy(int argc, char** argv) {
  unsetenv("RIVULET_IDLE_CORES");  // this look's own, never one inherited
  if (argc < 2 || std::string(argv[1]) == "bench") return;
  // Busy: another process runnable now (the fourth field of /proc/loadavg counts the
  // runnable ones, this one included; the load averages would also count the tail of
  // jobs that have just ended).
  double l1 = 0, l5 = 0, l15 = 0;
  int running = 0, total = 0;
  if (std::FILE* f = std::fopen("/proc/loadavg", "r")) {
    if (std::fscanf(f, "%lf %lf %lf %d/%d", &l1, &l5, &l15, &running, &total) != 5) running = 0;
    std::fclose(f);
  }
  if (running < 2) return;
  const long cores = sysconf(_SC_NPROCESSORS_ONLN);
  setenv("RIVULET_IDLE_CORES", std::to_string(std::max(1L, cores - (running - 1))).c_str(), 1);
  if (std::getenv("OMP_WAIT_POLICY")) return;  // the user's (or the re-executed program's)
  setenv("OMP_WAIT_POLICY", "PASSIVE", 1);
  execv("/proc/self/exe", argv);  // returns only on failure: then run as we are
}

int main(int argc, char** argv) {
  choose_wait_policy(argc, argv);
  g_command_line = quoted_command_line(argc, argv);
  CLI::App app{"rivulet: SPH rivers and floods on terrain"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("rivulet ") + rivulet::version() + " (commit " + rivulet::build_commit() + ")");
  RunArgs ra;
  ViewArgs va;
  std::string raster;
  BenchArgs ba;
  CLI::App* run = add_run(app, ra);
  ResumeArgs rsa;
  CLI::App* resume = add_resume(app, rsa);
  CLI::App* view = add_view(app, va);
  CLI::App* scenes = app.add_subcommand("scenes", "list the built-in scenes");
  CLI::App* info = add_info(app, raster);
  CLI::App* bench = add_bench(app, ba);
  ValidateArgs vda;
  CLI::App* validate = add_validate(app, vda);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help, --version
    std::fprintf(stderr, "rivulet: error: %s (see rivulet --help)\n", e.what());
    return 2;
  }
  try {
    if (*run) {
      check_run_options(*run, ra.steps, ra.duration, ra.threads, ra.checkpoint_interval);
      return cmd_run(ra);
    }
    if (*resume) return cmd_resume(rsa);
    if (*scenes) return cmd_scenes();
    if (*view) return cmd_view(va.scene, va.sets, va.script);
    if (*info) return cmd_info(raster);
    if (*bench) return cmd_bench(*bench, ba);
    if (*validate) return cmd_validate(vda);
  } catch (const rivulet::UserError& e) {
    std::fprintf(stderr, "rivulet: error: %s\n", e.what());
    return 2;
  } catch (const rivulet::ExternalError& e) {
    std::fprintf(stderr, "rivulet: error: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rivulet: internal error: %s\n", e.what());
    return 1;
  }
  return 0;
}
