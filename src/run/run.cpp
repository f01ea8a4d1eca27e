#include "rivulet/run.h"

#include <unistd.h>

#include <cmath>
#include <csignal>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <memory>
#include <sstream>
#include <vector>

#include <sys/utsname.h>

#include <ctime>
#include <fstream>
#include <thread>

#include "rivulet/io.h"
#include "rivulet/sinks.h"
#include "run/checkpoint.h"

namespace rivulet {

namespace {

void draw_progress(double frac, const State& s, double steps_per_s, double eta_s) {
  const int width = 28;
  const int fill = static_cast<int>(std::clamp(frac, 0.0, 1.0) * width);
  std::string bar(fill, '=');
  if (fill < width) bar += '>' + std::string(width - fill - 1, ' ');
  std::fprintf(stderr, "\r[%s] %3d%%  t=%.2fs  step %lld  %zu particles  %.0f steps/s  ETA %.0fs ",
               bar.c_str(), static_cast<int>(frac * 100), s.time, static_cast<long long>(s.steps),
               s.p.size(), steps_per_s, eta_s);
  std::fflush(stderr);
}

// The run's own part of the summary: steps, time, counters, diagnostics, timings.
}  // namespace

void fill_summary(const Model& m, const State& s, const Workspace& w, double wall_s, RunSummary& r) {
  r.scene = m.name;
  r.seed = m.seed;
  r.threads = thread_count();
  r.steps = s.steps;
  r.sim_time_s = s.time;
  r.dt_s = adaptive_step(m) ? (s.steps ? s.time / s.steps : s.dt) : s.dt;
  r.wall_s = wall_s;
  r.steps_per_s = s.steps / std::max(wall_s, 1e-9);
  r.counters = s.counters;
  r.alive = s.p.size();
  r.diag = diagnose(m, s);
  r.timing_ms = s.timing_ms;
  r.peak_rss_mb = peak_rss_mb();
  r.integrator = integrator_name(m.integrator.scheme);
  r.solver = w.solver->name();
  r.solver_stats = w.solver->stats();
}

namespace {

// Why a run stopped at a signal (the number RunOptions::stop holds).
std::string interrupt_reason(int signal) {
  const char* name = signal == SIGINT ? "SIGINT" : signal == SIGTERM ? "SIGTERM" : nullptr;
  return name ? std::string("interrupted by ") + name : "interrupted by signal " + std::to_string(signal);
}

// A step found particles with a NaN or infinite position or velocity (and removed
// them). sim.on_instability = "stop" ends the run as failed; "remove" warns, at the
// first such step, and goes on. Returns whether the run goes on.
// The progress as one line, for a log: stderr that is not a terminal.
void log_progress(double frac, const State& s, double steps_per_s, double eta_s) {
  std::fprintf(stderr, "rivulet: %3d%%  t=%.2fs  step %lld  %zu particles  %.0f steps/s  ETA %.0fs\n",
               static_cast<int>(frac * 100), s.time, static_cast<long long>(s.steps), s.p.size(), steps_per_s, eta_s);
  std::fflush(stderr);
}

// The particles and the workspace holding more than the run's memory limit
// (--max-memory): the run stops as failed, with the figures, before the machine
// runs out. Returns whether it stopped.
bool over_memory(const State& s, const Workspace& w, RunSummary& r, bool tty) {
  const double held = static_cast<double>(memory_bytes(s, w));
  if (held <= memory_limit()) return false;
  char b[400];
  std::snprintf(b, sizeof b,
                "step %lld (t = %.6g s): %zu particles and their workspace hold %s, more than the %s allowed "
                "(%s); the run stopped (--max-memory raises the limit)",
                static_cast<long long>(s.steps), s.time, s.p.size(), format_bytes(held).c_str(),
                format_bytes(memory_limit()).c_str(), memory_limit_text().c_str());
  r.status = RunStatus::failed;
  r.reason = b;
  std::fprintf(stderr, "%srivulet: error: %s\n", tty ? "\n" : "", b);
  return true;
}

bool unstable_step(const Model& m, const State& s, RunSummary& r, bool tty) {
  char what[200];
  std::snprintf(what, sizeof what, "step %lld (t = %.6g s): %llu particle(s) became non-finite (first id %u)",
                static_cast<long long>(s.steps), s.time, static_cast<unsigned long long>(s.nonfinite),
                s.nonfinite_first_id);
  if (m.on_instability == OnInstability::remove) {
    if (s.counters.nonfinite_steps == 1)
      warn(std::string(what) + "; removed (sim.on_instability = \"remove\"), as any later ones are "
           "(summary.json: nan_particles)");
    return true;
  }
  r.status = RunStatus::failed;
  r.reason = std::string(what) + "; the run stopped (sim.on_instability = \"remove\" drops them and goes on)";
  std::fprintf(stderr, "%srivulet: error: %s\n", tty ? "\n" : "", r.reason.c_str());
  return false;
}

// The particle files' size, bytes per particle at the least (ASCII VTK: the flood's
// 19,764 particles take 2.14 MB a file, 108 bytes each).
constexpr double kVtpBytesPerParticle = 100;

// Refuses a run whose particle files alone, at the particles it starts with, would not
// fit in the space left where they go; warns when its sources could fill it.
void check_output_space(const Model& m, const RunOptions& o, const State& s, double duration) {
  if (!m.output.vtp) return;
  std::error_code ec;
  std::filesystem::path where = std::filesystem::absolute(o.out_dir, ec);
  while (!where.empty() && !std::filesystem::exists(where, ec)) where = where.parent_path();
  const std::filesystem::space_info sp = std::filesystem::space(where, ec);
  if (ec) return;
  const double span = o.steps >= 0 ? static_cast<double>(o.steps) * m.integrator.dt : duration;
  const double files = 1 + (m.output.interval > 0 ? std::floor(span / m.output.interval) : 0);
  const double free = static_cast<double>(sp.available);
  const double need = files * static_cast<double>(s.p.size()) * kVtpBytesPerParticle;
  char b[400];
  if (need > free) {
    std::snprintf(b, sizeof b,
                  "its particle files would take at least %s (%.0f files of %zu particles at about %.0f bytes "
                  "each), more than the %s free there; expected a larger output.interval, output.vtp = false, or "
                  "another --out",
                  format_bytes(need).c_str(), files, s.p.size(), kVtpBytesPerParticle, format_bytes(free).c_str());
    throw UserError(o.out_dir, b);
  }
  double more = 0;  // particles the sources could add, at most
  for (const SpringSettings& k : m.springs) {
    const double rate = k.flow > 0 ? k.flow / particle_volume(k.r_min) : k.rate;
    double n = rate * std::max(0.0, std::min(k.stop, span) - k.start);
    if (k.max_particles >= 0) n = std::min(n, static_cast<double>(k.max_particles));
    more += n;
  }
  for (const HydrographSettings& h : m.hydrographs)
    more += h.total_volume() / particle_volume(static_cast<float>(0.5 * (double(h.r_min) + double(h.r_max))));
  const double most = files * (static_cast<double>(s.p.size()) + more) * kVtpBytesPerParticle;
  if (most > free) {
    warn("if its sources' particles all stay, the particle files could take " + format_bytes(most) +
         ", more than the " + format_bytes(free) + " free in " + o.out_dir);
  }
}

}  // namespace

std::string checkpoint_request(const std::string& dir) {
  return read_checkpoint_head(read_checkpoint_bytes(dir), dir).request;
}

namespace {

// Where and how this run runs, at its start.
RunProvenance provenance(const RunOptions& o) {
  RunProvenance p;
  p.command_line = o.command_line;
  p.version = version();
  p.commit = build_commit();
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  char b[32];
  std::strftime(b, sizeof b, "%Y-%m-%dT%H:%M:%SZ", &utc);
  p.started_utc = b;
  char host[256] = {};
  if (::gethostname(host, sizeof host - 1) == 0) p.hostname = host;
  std::ifstream cpuinfo("/proc/cpuinfo");
  for (std::string line; std::getline(cpuinfo, line);)
    if (line.rfind("model name", 0) == 0) {
      const size_t c = line.find(':');
      if (c != std::string::npos) p.cpu = line.substr(line.find_first_not_of(" \t", c + 1));
      break;
    }
  utsname u{};
  if (::uname(&u) == 0) p.os = std::string(u.sysname) + " " + u.release + " " + u.machine;
  p.cores = static_cast<int>(std::thread::hardware_concurrency());
  p.threads = thread_count();
  return p;
}

}  // namespace

RunSummary run_simulation(const Model& m, const RunOptions& options, State* final_state) {
  const RunProvenance started = provenance(options);
  // sim.steps stands in for --steps when the caller gives none.
  RunOptions o = options;
  if (o.steps < 0 && m.steps >= 0) o.steps = m.steps;
  const bool files = !o.out_dir.empty();
  const double duration = o.duration >= 0 ? o.duration : m.duration;
  if (o.resume && !files) throw UserError("resume", "needs the output directory of the run to resume");
  const bool checkpoints = files && o.checkpoint_interval > 0;
  // The sinks first (the renderer fails here without EGL or ffmpeg), then the first
  // state (a reservoir that cannot be filled stops here), and only then any directory.
  std::vector<std::unique_ptr<OutputSink>> sinks = make_sinks(m, {files, o.render, duration});
  // A resumed run reads its checkpoint whole, and checks it, before it changes anything.
  const std::string resume_bytes = o.resume ? read_checkpoint_bytes(o.out_dir) : std::string();
  State s = o.resume ? State() : make_state(m);
  Workspace w;
  w.solver = make_solver(m);  // made here, not at the first step: a run of no step reports it too
  double next_frame = m.output.interval > 0 ? m.output.interval : 1e300;
  double next_checkpoint = checkpoints ? o.checkpoint_interval : 1e300;
  int64_t written = 0;
  if (o.writing) o.writing->store(true);  // from here on the run writes
  if (o.resume) {
    const CheckpointHead h = load_checkpoint(resume_bytes, o.out_dir, m, s, w, sinks);
    next_frame = h.next_frame;
    next_checkpoint = checkpoints ? h.next_checkpoint : 1e300;
    written = h.written;
    reopen_output_dir(o.out_dir, h.files);
  } else if (files) {
    check_output_space(m, o, s, duration);
    std::error_code ec;
    std::filesystem::create_directories(o.out_dir, ec);
    if (ec) throw UserError(o.out_dir, "cannot create the output directory: " + ec.message());
    claim_output_dir(o.out_dir, o.overwrite);
  }
  std::string scene_file;
  if (files && !m.scene_toml.empty()) {
    // The scene as it runs: `rivulet run DIR/scene.resolved.toml` repeats the run (a
    // resumed run keeps the one its start wrote).
    scene_file = "scene.resolved.toml";
    if (!o.resume)
      write_atomic((std::filesystem::path(o.out_dir) / scene_file).string(), [&](std::ostream& out) {
        std::string name = m.name;
        for (char& ch : name)
          if (static_cast<unsigned char>(ch) < 32) ch = ' ';
        // No date here (summary.json has it): the same run writes the same file.
        out << "# The scene " << name << " as run by rivulet " << started.version << " (commit " << started.commit
            << "):\n# every override applied, every path absolute. `rivulet run THIS_FILE` runs it again.\n"
            << m.scene_toml;
      });
  }
  const int64_t resumed_at = o.resume ? s.steps : -1;
  const SinkContext ctx{m, s, o.out_dir, o.stop};
  const bool by_steps = o.steps >= 0;
  const bool tty = o.progress && ::isatty(2);
  // Without a terminal the progress is a line every 10 s of wall time or 5 % of the
  // run, whichever comes first.
  const bool log = o.progress && !tty;
  double last_log = 0, last_frac = 0;
  Stopwatch wall;
  double last_draw = -1;
  RunSummary r;
  int64_t checkpoint_step = o.resume ? s.steps : -1;  // the step of the last checkpoint written or read
  auto checkpoint = [&] {
    write_checkpoint(o.out_dir, {o.request, model_fingerprint(m), run_files(o.out_dir), next_frame, next_checkpoint, ++written},
                     s, w, sinks);
    checkpoint_step = s.steps;
  };
  // From here on whatever stops the run (a signal, an unstable step, a sink that
  // throws) still ends every sink, so that summary.json and the outputs so far are
  // written; the first exception is rethrown after.
  std::exception_ptr failure;
  try {
    if (!o.resume)
      for (auto& k : sinks) k->begin(ctx);
    while (by_steps ? s.steps < o.steps : s.time < duration - 1e-9) {
      // Interrupted with checkpoints on, the run takes one: resume goes on from here.
      if (ctx.stopping()) {
        if (checkpoints && checkpoint_step != s.steps) checkpoint();
        r.status = RunStatus::interrupted;
        r.reason = interrupt_reason(o.stop->load());
        break;
      }
      step(m, s, w);
      if (s.nonfinite > 0 && !unstable_step(m, s, r, tty)) break;
      if (over_memory(s, w, r, tty)) break;
      for (auto& k : sinks) k->after_step(ctx);
      if (s.time >= next_frame - 1e-9) {
        for (auto& k : sinks) k->on_frame(ctx);
        next_frame = next_due(next_frame, m.output.interval, s.time);
      }
      if (checkpoints && s.time >= next_checkpoint - 1e-9) {
        next_checkpoint = next_due(next_checkpoint, o.checkpoint_interval, s.time);
        checkpoint();
      }
      if (o.after_step) o.after_step(s);
      if (tty && wall.ms() - last_draw > 100) {
        last_draw = wall.ms();
        const double frac = by_steps ? double(s.steps) / std::max<int64_t>(o.steps, 1) : s.time / std::max(duration, 1e-12);
        const double sps = s.steps / std::max(wall.ms() * 1e-3, 1e-9);
        draw_progress(frac, s, sps, frac > 0 ? wall.ms() * 1e-3 * (1 - frac) / frac : 0);
      }
      if (log) {
        const double frac = by_steps ? double(s.steps) / std::max<int64_t>(o.steps, 1) : s.time / std::max(duration, 1e-12);
        if (wall.ms() - last_log >= 10000 || frac - last_frac >= 0.05) {
          last_log = wall.ms();
          last_frac = frac;
          const double sps = s.steps / std::max(wall.ms() * 1e-3, 1e-9);
          log_progress(frac, s, sps, frac > 0 ? wall.ms() * 1e-3 * (1 - frac) / frac : 0);
        }
      }
    }
  } catch (const std::exception& e) {
    failure = std::current_exception();
    r.status = RunStatus::failed;
    r.reason = e.what();
  }
  const double wall_s = wall.ms() * 1e-3;
  if (tty) {
    if (r.status == RunStatus::ok) draw_progress(1.0, s, s.steps / std::max(wall_s, 1e-9), 0);
    std::fprintf(stderr, "\n");
  }
  fill_summary(m, s, w, wall_s, r);
  r.run = started;
  r.run.scene_file = scene_file;
  r.checkpoint_interval_s = checkpoints ? o.checkpoint_interval : 0;
  r.checkpoints = written;
  r.resumed_at_step = resumed_at;
  if (o.resume) r.steps_per_s = (s.steps - resumed_at) / std::max(wall_s, 1e-9);  // this process's steps
  for (auto& k : sinks) {
    // A signal during the sinks' ends (a long encoding) is an interruption too.
    if (r.status == RunStatus::ok && ctx.stopping()) {
      r.status = RunStatus::interrupted;
      r.reason = interrupt_reason(o.stop->load());
    }
    try {
      k->end(ctx, r);
    } catch (const std::exception& e) {
      if (!failure) failure = std::current_exception();
      if (r.status != RunStatus::failed) {
        r.status = RunStatus::failed;
        r.reason = e.what();
      }
    }
  }
  if (files) {
    try {
      // A run that ended ok needs no checkpoint; any other keeps its last for resume.
      if (r.status == RunStatus::ok) std::filesystem::remove(std::filesystem::path(o.out_dir) / kCheckpointFile);
      finish_manifest(o.out_dir);
    } catch (const std::exception& e) {
      warn(o.out_dir + "/manifest.txt not written: " + e.what());
    }
  }
  if (failure) std::rethrow_exception(failure);
  if (final_state) *final_state = std::move(s);
  return r;
}

}  // namespace rivulet
