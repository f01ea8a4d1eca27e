// How a run ends: interrupted by its stop flag or run to its end; each writes
// summary.json with its status.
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
