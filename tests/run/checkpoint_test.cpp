// Checkpoint and resume: a run stopped at a checkpoint and resumed, once or several
// times and at other thread counts, ends with the same particles, files and summary
// counts as one never stopped; a damaged checkpoint or a changed model is refused.
#include <gtest/gtest.h>

#include <atomic>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>

#include "rivulet/run.h"
#include "test_support.h"

namespace {

namespace fs = std::filesystem;
using rivulet::Model;
using rivulet::RunOptions;
using rivulet::RunStatus;
using rivulet::RunSummary;
using rivulet::State;
using rivulet::test::model_from;
using rivulet::test::TempDir;

// Everything a checkpoint must carry: a spring and a hydrograph (their random
// streams and debts), a dam whose reservoir breaks, closed edges, point, line and
// polygon places (the flood's accumulators and gauges), the carpet (it falls and is
// pushed from step to step) and particle files every 0.05 s.
const char* kValley = R"(
name = "valley"
[terrain]
generator = "channel"
size = [12.0, 24.0]
cells = [25, 49]
slope = 0.1
depth = 2.0
bank_width = 3.0
bed_width = 4.0
[sim]
duration = 0.6
dt = 0.005
[sph]
h = 0.6
stiffness = 400.0
viscosity = 4.0
[[springs]]
position = [6.0, 20.0]
rate = 300.0
radius = [0.1, 0.15]
[[hydrographs]]
point = [6.0, 14.0]
spread = 1.0
table = [[0.0, 0.0], [0.3, 2.0], [0.6, 0.0]]
radius = [0.12, 0.15]
[[dams]]
name = "wall"
line = [[0.0, 17.0], [12.0, 17.0]]
crest = 3.5
thickness = 0.4
water_level = 3.0
reservoir = [6.0, 18.5]
radius = 0.2
[dams.breach]
time = 0.2
[[places]]
name = "gauge"
point = [6.0, 12.0]
[[places]]
name = "road"
line = [[1.0, 8.0], [11.0, 8.0]]
[[places]]
name = "town"
polygon = [[3.0, 1.0], [9.0, 1.0], [9.0, 4.0], [3.0, 4.0], [3.0, 1.0]]
[boundary]
edges = "closed"
[flood]
interval = 0.02
[output]
render = false
vtp = true
interval = 0.05
carpet = "ply"
)";

std::string read(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The run's files, by path relative to dir, but the ones that carry wall times or
// name the run's history: summary.json (compared by its counts), the manifest.
std::map<std::string, std::string> files_of(const fs::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    const std::string rel = fs::relative(e.path(), dir).generic_string();
    if (rel != "summary.json" && rel != "manifest.txt") out[rel] = read(e.path());
  }
  return out;
}

void expect_same_run(const RunSummary& a, const RunSummary& b) {
  EXPECT_EQ(a.steps, b.steps);
  EXPECT_EQ(a.sim_time_s, b.sim_time_s);
  EXPECT_EQ(a.alive, b.alive);
  EXPECT_EQ(a.counters.emitted, b.counters.emitted);
  EXPECT_EQ(a.counters.terrain_tests, b.counters.terrain_tests);
  EXPECT_EQ(a.counters.terrain_skipped, b.counters.terrain_skipped);
  EXPECT_EQ(a.counters.list_rebuilds, b.counters.list_rebuilds);
  EXPECT_EQ(a.counters.dam_contacts, b.counters.dam_contacts);
  EXPECT_EQ(a.counters.volume_emitted, b.counters.volume_emitted);
  EXPECT_EQ(a.counters.outflow_volume, b.counters.outflow_volume);
  EXPECT_EQ(a.diag.kinetic_energy, b.diag.kinetic_energy);
  EXPECT_EQ(a.solver_stats, b.solver_stats);
  EXPECT_EQ(a.carpet_quads, b.carpet_quads);
  EXPECT_EQ(a.carpet_frames, b.carpet_frames);
  ASSERT_EQ(a.flood_report.places.size(), b.flood_report.places.size());
  for (size_t k = 0; k < a.flood_report.places.size(); ++k) {
    EXPECT_EQ(a.flood_report.places[k].max_depth_m, b.flood_report.places[k].max_depth_m);
    EXPECT_EQ(a.flood_report.places[k].reached, b.flood_report.places[k].reached);
  }
  EXPECT_EQ(a.flood_report.samples, b.flood_report.samples);
  EXPECT_EQ(a.flood_report.max_wet_area_m2, b.flood_report.max_wet_area_m2);
  ASSERT_EQ(a.flood_report.gauges.size(), b.flood_report.gauges.size());
  for (size_t k = 0; k < a.flood_report.gauges.size(); ++k)
    EXPECT_EQ(a.flood_report.gauges[k].depth, b.flood_report.gauges[k].depth);
}

// Runs the model into dir from its start, stopping cleanly (as at SIGTERM) after
// each step listed in stops, resuming each time, with `threads` for each leg.
RunSummary run_in_legs(const Model& m, const fs::path& dir, const std::vector<int64_t>& stops,
                       const std::vector<int>& threads, State* final_state, std::vector<int64_t>* stopped_at) {
  RunSummary r;
  for (size_t leg = 0; leg <= stops.size(); ++leg) {
    std::atomic<int> stop{0};
    RunOptions o;
    o.out_dir = dir.string();
    o.checkpoint_interval = 0.1;
    o.request = "test";
    o.resume = leg > 0;
    o.stop = &stop;
    if (leg < stops.size())
      o.after_step = [&stop, at = stops[leg]](const State& s) {
        if (s.steps >= at) stop = SIGTERM;
      };
    rivulet::set_thread_count(threads[leg % threads.size()]);
    r = rivulet::run_simulation(m, o, leg == stops.size() ? final_state : nullptr);
    if (leg < stops.size()) {
      EXPECT_EQ(r.status, RunStatus::interrupted) << "leg " << leg;
      EXPECT_TRUE(fs::exists(dir / "checkpoint.bin")) << "leg " << leg;
      if (stopped_at) stopped_at->push_back(r.steps);
    }
  }
  rivulet::set_thread_count(2);
  return r;
}

void check_resumed_run(const std::string& model, const std::string& more = "sim.seed=1") {
  const Model m = model_from(kValley, {model, more});
  TempDir whole("ckpt_whole"), legs("ckpt_legs");
  State a, b;
  const RunSummary ra = run_in_legs(m, whole.path(), {}, {2}, &a, nullptr);
  ASSERT_EQ(ra.status, RunStatus::ok);
  ASSERT_GT(ra.flood_report.places.size(), 0u);
  // Stopped after steps 13, 14, 57 and 101, at 1 and 2 threads by turns.
  std::vector<int64_t> at;
  const RunSummary rb = run_in_legs(m, legs.path(), {13, 14, 57, 101}, {1, 2}, &b, &at);
  ASSERT_EQ(rb.status, RunStatus::ok);
  EXPECT_EQ(rb.resumed_at_step, at.back());
  EXPECT_EQ(at, (std::vector<int64_t>{13, 14, 57, 101}));
  EXPECT_EQ(ra.steps, 120);
  rivulet::test::expect_same_particles(a.p, b.p);
  expect_same_run(ra, rb);
  const auto fa = files_of(whole.path()), fb = files_of(legs.path());
  ASSERT_EQ(fa.size(), fb.size());
  for (const auto& [name, bytes] : fa) {
    ASSERT_TRUE(fb.count(name)) << name;
    EXPECT_TRUE(fb.at(name) == bytes) << name << " differs";
  }
  EXPECT_TRUE(fa.count("flood/max_depth.tif"));
  EXPECT_TRUE(fa.count("carpet/000120.ply"));
  EXPECT_FALSE(fs::exists(legs.path() / "checkpoint.bin"));  // the run ended ok: no checkpoint kept
}

}  // namespace

TEST(Checkpoint, ResumedRunMatchesAnUninterruptedOne) { check_resumed_run("sph.model=\"paper\""); }

TEST(Checkpoint, ResumedRunMatchesAnUninterruptedOneUnderWcsph) {
  check_resumed_run("sph.model=\"wcsph\"");
}

// A tight divergence tolerance, so that the divergence solve iterates (about six
// times a step) and its warm start carries across the checkpoints.
TEST(Checkpoint, ResumedRunMatchesAnUninterruptedOneUnderDfsph) {
  check_resumed_run("sph.model=\"dfsph\"", "sph.divergence_tolerance=1e-5");
}

// A checkpoint after the first step at or past each multiple of the interval.
TEST(Checkpoint, WrittenAtEachInterval) {
  const Model m = model_from(kValley);
  TempDir dir("ckpt_count");
  RunOptions o;
  o.out_dir = dir.str();
  o.checkpoint_interval = 0.1;
  int64_t last = -1, writes = 0;
  fs::file_time_type seen{};
  o.after_step = [&](const State& s) {
    const fs::path f = dir.path() / "checkpoint.bin";
    if (!fs::exists(f)) return;
    const auto t = fs::last_write_time(f);
    if (t == seen && last >= 0) return;
    seen = t;
    ++writes;
    EXPECT_GE(s.time, 0.1 * writes - 1e-9);
    EXPECT_LE(s.time, 0.1 * writes + m.integrator.dt + 1e-9);
    last = s.steps;
  };
  const RunSummary r = rivulet::run_simulation(m, o);
  ASSERT_EQ(r.status, RunStatus::ok) << r.reason;
  EXPECT_EQ(r.steps, 120);
  EXPECT_EQ(r.checkpoints, 6);  // at 0.1 .. 0.6 s
  EXPECT_GE(writes, 5);         // the file's time may not tell two writes in one tick apart
}

TEST(Checkpoint, DamagedOrForeignCheckpointsAreRefused) {
  const Model m = model_from(kValley);
  TempDir dir("ckpt_bad");
  std::atomic<int> stop{0};
  RunOptions o;
  o.out_dir = dir.str();
  o.checkpoint_interval = 0.1;
  o.request = "test";
  o.stop = &stop;
  o.after_step = [&stop](const State& s) {
    if (s.steps >= 30) stop = SIGTERM;
  };
  rivulet::run_simulation(m, o);
  const fs::path ck = dir.path() / "checkpoint.bin";
  ASSERT_TRUE(fs::exists(ck));
  EXPECT_EQ(rivulet::checkpoint_request(dir.str()), "test");
  const std::string good = read(ck);
  RunOptions r;
  r.out_dir = dir.str();
  r.resume = true;
  r.checkpoint_interval = 0.1;
  auto error_of = [&](const Model& model) {
    try {
      rivulet::run_simulation(model, r);
    } catch (const rivulet::UserError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  // Another model: another seed.
  const Model seeded = model_from(kValley, {"sim.seed=99"});
  EXPECT_NE(error_of(seeded).find("not the one this checkpoint was taken of"), std::string::npos) << error_of(seeded);
  // One byte changed.
  std::string bad = good;
  bad[bad.size() / 2] ^= 0x5a;
  std::ofstream(ck, std::ios::binary | std::ios::trunc) << bad;
  EXPECT_NE(error_of(m).find("checksum"), std::string::npos) << error_of(m);
  // Cut short.
  std::ofstream(ck, std::ios::binary | std::ios::trunc) << good.substr(0, good.size() / 3);
  EXPECT_NE(error_of(m).find("checkpoint"), std::string::npos) << error_of(m);
  // Not a checkpoint at all.
  std::ofstream(ck, std::ios::binary | std::ios::trunc) << "hello";
  EXPECT_NE(error_of(m).find("not a rivulet checkpoint"), std::string::npos) << error_of(m);
  // None, beside the interrupted run's summary.
  fs::remove(ck);
  EXPECT_NE(error_of(m).find("nothing to resume"), std::string::npos) << error_of(m);
  // The good one still resumes.
  std::ofstream(ck, std::ios::binary | std::ios::trunc) << good;
  const RunSummary done = rivulet::run_simulation(m, r);
  EXPECT_EQ(done.status, RunStatus::ok);
  EXPECT_EQ(done.steps, 120);
}
