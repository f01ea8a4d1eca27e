// The embedding API (rivulet::Simulation): keys set before the first step and refused
// after it, steps that advance time, springs added and moved, the wind, files written.
#include "rivulet/simulation.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "rivulet/core.h"
#include "test_support.h"

namespace {

using rivulet::Simulation;

// The scene both the C++ and the Python tests of the API use: a level plane 20 m
// square, one spring at (5, 10).
std::string plane_scene() {
  std::ifstream in(std::filesystem::path(__FILE__).parent_path() / "simulation_plane.toml");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

TEST(Simulation, SetStepSpringsWindAndFiles) {
  Simulation sim = Simulation::from_toml(plane_scene());
  sim.set("sph.viscosity", "0.4");
  EXPECT_FLOAT_EQ(sim.model().sph.viscosity, 0.4f);
  EXPECT_THROW(sim.set("sph.viscosty", "1.0"), rivulet::UserError);  // a bad key leaves it as it was
  EXPECT_FLOAT_EQ(sim.model().sph.viscosity, 0.4f);
  sim.step(40);
  EXPECT_EQ(sim.steps(), 40);
  EXPECT_NEAR(sim.time(), 0.2, 1e-9);
  const size_t before = sim.particles().size();
  EXPECT_GT(before, 20u);
  EXPECT_THROW(sim.set("sph.viscosity", "0.5"), rivulet::UserError);  // running: refused
  // A second spring far from the first: its particles appear near it.
  rivulet::SpringSettings sp;
  sp.position = {15.0f, 10.0f, NAN};
  sp.rate = 200;
  sp.r_min = 0.1f, sp.r_max = 0.12f;
  EXPECT_EQ(sim.add_spring(sp), 1u);
  sim.step(40);
  size_t near_second = 0;
  for (size_t k = 0; k < sim.particles().size(); ++k) near_second += std::abs(sim.particles().x[k] - 15.0f) < 2.0f;
  EXPECT_GT(near_second, 10u);
  sim.move_spring(1, 10.0, 3.0);
  EXPECT_FLOAT_EQ(sim.model().springs[1].position.x, 10.0f);
  EXPECT_THROW(sim.move_spring(5, 1.0, 1.0), rivulet::UserError);
  EXPECT_THROW(sim.move_spring(0, 100.0, 1.0), rivulet::UserError);
  // Wind along +y drags the water that way.
  double vy_before = 0;
  for (float v : sim.particles().vy) vy_before += v;
  sim.set_wind(0.0, 5.0, 0.0, 2.0);
  sim.step(40);
  double vy_after = 0;
  for (float v : sim.particles().vy) vy_after += v;
  EXPECT_GT(vy_after / sim.particles().size(), vy_before / before + 0.5);
  EXPECT_THROW(sim.set_wind(0, 0, 0, -1), rivulet::UserError);
  rivulet::test::TempDir dir("simulation");
  sim.write_particles(dir.file("p.vtp"));
  EXPECT_GT(std::filesystem::file_size(dir.file("p.vtp")), 40 * sim.particles().size());
  const std::string js = sim.summary_json();
  EXPECT_NE(js.find("\"steps\": 120"), std::string::npos) << js.substr(0, 300);
  // run(): the command line's outputs, from the first state.
  const rivulet::RunSummary r = sim.run(dir.file("run"), 20);
  EXPECT_EQ(r.steps, 20);
  EXPECT_TRUE(std::filesystem::exists(dir.file("run/summary.json")));
  EXPECT_TRUE(std::filesystem::exists(dir.file("run/scene.resolved.toml")));
  EXPECT_EQ(sim.steps(), 120);  // its own state untouched
}

TEST(Simulation, LoadsABuiltInSceneAndNamesABadOne) {
  Simulation sim = Simulation::load("rock", {"sim.seed=3"});
  EXPECT_EQ(sim.model().name, "rock");
  EXPECT_EQ(sim.model().seed, 3u);
  sim.step(5);
  EXPECT_EQ(sim.steps(), 5);
  try {
    Simulation::load("no-such-scene");
    ADD_FAILURE() << "loaded a scene that does not exist";
  } catch (const rivulet::UserError& e) {
    EXPECT_NE(std::string(e.what()).find("built-in"), std::string::npos) << e.what();
  }
}

}  // namespace
