// How a run ends: interrupted by its stop flag, failed at an unstable step, or
// going on past one; each writes summary.json with its status.
#include <gtest/gtest.h>

#include <atomic>
#include <csignal>
#include <fstream>
#include <sstream>
#include <string>

#include "rivulet/run.h"
#include "test_support.h"

namespace {

using rivulet::RunOptions;
using rivulet::RunStatus;
using rivulet::RunSummary;
using rivulet::test::model_from;
using rivulet::test::TempDir;

// A spring on a 10 m plane, without pictures.
const char* kPlane = R"(
name = "plane"
[terrain]
generator = "plane"
size = [10.0, 10.0]
cells = [21, 21]
[sim]
duration = 0.5
dt = 0.005
[[springs]]
position = [5.0, 7.0]
rate = 400.0
radius = [0.1, 0.15]
[output]
render = false
)";

std::string read(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

TEST(RunEnd, StopFlagInterruptsAndTheSummarySaysSo) {
  const rivulet::Model m = model_from(kPlane);
  TempDir dir("run_stop");
  const std::atomic<int> stop{SIGTERM};  // set before the first step: none is taken
  RunOptions o;
  o.out_dir = dir.str();
  o.stop = &stop;
  const RunSummary r = rivulet::run_simulation(m, o);
  EXPECT_EQ(r.status, RunStatus::interrupted);
  EXPECT_EQ(r.reason, "interrupted by SIGTERM");
  EXPECT_EQ(r.steps, 0);
  const std::string json = read(dir.file("summary.json"));
  EXPECT_NE(json.find("\"status\": \"interrupted\""), std::string::npos) << json;
  EXPECT_NE(json.find("\"interrupted\": true"), std::string::npos) << json;
  EXPECT_NE(json.find("\"reason\": \"interrupted by SIGTERM\""), std::string::npos) << json;
}

TEST(RunEnd, CompletedRunIsOk) {
  const rivulet::Model m = model_from(kPlane);
  TempDir dir("run_ok");
  RunOptions o;
  o.out_dir = dir.str();
  const RunSummary r = rivulet::run_simulation(m, o);
  EXPECT_EQ(r.status, RunStatus::ok);
  EXPECT_EQ(r.steps, 100);
  const std::string json = read(dir.file("summary.json"));
  EXPECT_NE(json.find("\"status\": \"ok\""), std::string::npos) << json;
  EXPECT_EQ(json.find("\"reason\""), std::string::npos) << json;  // only when not ok
}

// A kernel radius so wide that the first particles' forces overflow.
TEST(RunEnd, NonFiniteParticlesStopTheRunAsFailed) {
  const rivulet::Model m = model_from(kPlane, {"sph.h=3e9"});
  TempDir dir("run_unstable");
  RunOptions o;
  o.out_dir = dir.str();
  const RunSummary r = rivulet::run_simulation(m, o);
  EXPECT_EQ(r.status, RunStatus::failed);
  EXPECT_LT(r.steps, 100);
  EXPECT_NE(r.reason.find("became non-finite (first id "), std::string::npos) << r.reason;
  EXPECT_NE(r.reason.find("step " + std::to_string(r.steps) + " "), std::string::npos) << r.reason;
  EXPECT_EQ(r.counters.nonfinite_steps, 1u);
  EXPECT_GT(r.counters.nan_removed, 0u);
  // Removed from the state, counted as having left: the invariant holds.
  EXPECT_EQ(r.counters.emitted, r.alive + r.counters.absorbed + r.counters.left_domain);
  const std::string json = read(dir.file("summary.json"));
  EXPECT_NE(json.find("\"status\": \"failed\""), std::string::npos) << json;
}

TEST(RunEnd, RemoveDropsNonFiniteParticlesAndGoesOn) {
  const rivulet::Model m = model_from(kPlane, {"sph.h=3e9", "sim.on_instability=\"remove\""});
  RunOptions o;
  const RunSummary r = rivulet::run_simulation(m, o);
  EXPECT_EQ(r.status, RunStatus::ok);
  EXPECT_EQ(r.steps, 100);
  EXPECT_GT(r.counters.nonfinite_steps, 1u);
  EXPECT_GT(r.counters.nan_removed, 0u);
  EXPECT_EQ(r.diag.nan_particles, 0u);  // none left in the state
}
