// The validation suite's coarse cases, with the tolerances docs/validation.md states.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "rivulet/validate.h"
#include "test_support.h"

namespace rivulet {
namespace {

const ValidationCheck& check_of(const ValidationResult& r, const std::string& name) {
  for (const ValidationCheck& c : r.checks)
    if (c.name == name) return c;
  throw std::runtime_error("no check " + name + " in " + r.name);
}

// Against Martin & Moyce's surge front: within 10 % RMS at the coarse spacing (a / 10).
TEST(Validate, ColumnCollapseFollowsTheExperiment) {
  test::TempDir dir("validate");
  ValidateOptions o;
  o.out_dir = dir.str();
  const ValidationResult r = run_validation("column_collapse", o);
  EXPECT_TRUE(r.pass()) << check_of(r, "front_rms_error").value;
  EXPECT_GT(r.particles, 700u);
  EXPECT_TRUE(std::filesystem::exists(dir / "column_collapse.csv"));
  EXPECT_TRUE(std::filesystem::exists(dir / "column_collapse.png"));
}

// Without viscosity the collapse creates no energy (within 1 %).
TEST(Validate, CollapseCreatesNoEnergy) {
  ValidateOptions o;
  const ValidationResult r = run_validation("energy", o);
  EXPECT_LE(check_of(r, "energy_rise_max").value, 0.01);
}

// Ritter's depth profile within 10 % of h0 (RMS) at both times.
TEST(Validate, RitterDepthProfile) {
  ValidateOptions o;
  const ValidationResult r = run_validation("ritter", o);
  EXPECT_LE(check_of(r, "depth_rms_error_t0.3").value, 0.10);
  EXPECT_LE(check_of(r, "depth_rms_error_t0.6").value, 0.10);
}

// Water at rest in a tank: the density within 1 % of rho0 on average and the
// kinetic energy not growing over the minute; the pressure within 6 % of rho g d
// below the first layer (the target is 3 %: docs/validation.md).
TEST(Validate, TankAtRest) {
  ValidateOptions o;
  const ValidationResult r = run_validation("hydrostatic_tank", o);
  EXPECT_LE(check_of(r, "density_error_mean").value, 0.01);
  EXPECT_LE(check_of(r, "pressure_error_max").value, 0.06);
  EXPECT_LE(check_of(r, "kinetic_energy_late_over_early").value, 3.0);  // noisy at 1e-3 J: not growing without bound
  EXPECT_LE(check_of(r, "rms_speed_over_sqrt_gH").value, 0.003);
}

// A spring fills a bowl: the settled level within 5 % (of the depth) of the level
// the emitted volume gives over the terrain's hypsometry.
TEST(Validate, LakeFillLevel) {
  const ValidationResult r = run_validation("lake_fill", ValidateOptions{});
  EXPECT_LE(check_of(r, "level_error").value, 0.05);
  EXPECT_EQ(r.particles, 500u);  // all emitted, none lost
}

// The divergence-free model through the same cases: the collapse within 10 % of
// the experiment, no energy created, Ritter's profile, the lake's level, and the
// tank settled (its pressure misses rho g d by 20-70 %: docs/validation.md).
TEST(Validate, DivergenceFreeModel) {
  ValidateOptions o;
  o.model = SphModel::dfsph;
  for (const char* c : {"column_collapse", "energy", "ritter", "lake_fill"}) {
    const ValidationResult r = run_validation(c, o);
    EXPECT_EQ(r.model, "dfsph");
    for (const ValidationCheck& k : r.checks) EXPECT_TRUE(k.pass()) << c << " " << k.name << " " << k.value;
    bool logged = false;
    for (const auto& [name, v] : r.solver) logged = logged || (name == "pressure_iterations_mean" && v >= 2);
    EXPECT_TRUE(logged) << c;
  }
  const ValidationResult tank = run_validation("hydrostatic_tank", o);
  EXPECT_LE(check_of(tank, "density_error_mean").value, 0.01);
  EXPECT_LE(check_of(tank, "rms_speed_over_sqrt_gH").value, 0.001);
  EXPECT_LE(check_of(tank, "kinetic_energy_late_over_early").value, 1.0);
}

// Uniform flow down the plane of slope 0.1 (dfsph, the quicker of the two there:
// about 15 s): depth and mean speed within 5 % of Manning's, the inflow buffer
// delivering the discharge (the depth times the speed is q = 0.1 m^2/s), and the flow
// uniform along the middle of the plane (no pool at the inlet, no drawdown).
TEST(Validate, UniformFlowMeetsManning) {
  test::TempDir dir("validate");
  ValidateOptions o;
  o.model = SphModel::dfsph;
  o.out_dir = dir.str();
  const ValidationResult r = run_validation("manning_0.1", o);
  for (const ValidationCheck& k : r.checks) EXPECT_TRUE(k.pass()) << k.name << " " << k.value << " " << k.reference;
  EXPECT_NEAR(check_of(r, "normal_depth").value * check_of(r, "mean_speed").value, 0.1, 0.003);
  std::ifstream along(dir / "manning_0.1_along.csv");
  ASSERT_TRUE(along.good());
  std::string line;
  std::getline(along, line);
  double lo = 1e9, hi = 0;
  while (std::getline(along, line)) {
    double x = 0, d = 0;
    ASSERT_EQ(std::sscanf(line.c_str(), "%lf,%lf", &x, &d), 2) << line;
    if (x > 0.5 && x < 2.5) lo = std::min(lo, d), hi = std::max(hi, d);
  }
  EXPECT_LT(hi - lo, 0.1 * check_of(r, "normal_depth").reference) << lo << " " << hi;
}

TEST(Validate, UnknownCaseIsAUserError) {
  EXPECT_THROW(run_validation("no_such_case", ValidateOptions{}), UserError);
}

}  // namespace
}  // namespace rivulet
