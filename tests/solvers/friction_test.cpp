// Manning's bed stress from a raster of n aligned with the terrain (sph.manning_raster):
// rough ground slows the water over it, a raster of one value acts as the scene's n,
// nodata takes the scene's n, and a raster off the terrain's grid, a value outside
// [0, 1] or the paper's model are refused with the key named.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <string>

#include "rivulet/model.h"
#include "rivulet/scene.h"
#include "rivulet/sim.h"
#include "test_support.h"

namespace rivulet {
namespace {

void write_text(const std::string& path, const std::string& text) {
  std::ofstream f(path);
  f << text;
}

// A strip 0.5 m wide (x) and 2 m long, sloping 0.05 toward -y, sampled on 5 x 2 points
// (every 0.125 m across), closed edges.
std::string strip_scene(const std::string& sph_extra, const std::string& model = "dfsph") {
  return "name = \"strip\"\n[terrain]\ngenerator = \"plane\"\nsize = [0.5, 2]\ncells = [5, 2]\nslope = 0.05\n"
         "[boundary]\nedges = \"closed\"\n[sph]\nmodel = \"" + model + "\"\nh = 0.05\nexpected_speed = 2\n" +
         sph_extra;
}

// An ESRI ASCII grid of `cols` x 2 samples, cell 0.125 m, both rows `row`.
std::string grid(int cols, const std::string& row) {
  return "ncols " + std::to_string(cols) + "\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 0.125\nNODATA_value -9999\n" +
         row + "\n" + row + "\n";
}

// Two layers of water (spacing 0.025 m) over y in [1, 1.5], run for 1 s; the mean
// speed along the slope of the particles west of x = 0.2 and east of x = 0.3.
void run_strip(const Model& m, double& west, double& east) {
  State s = make_state(m);
  const float dx = 0.025f, rad = 0.5f * dx, mass = 1000 * particle_volume(rad);
  for (int j = 0; j < 20; ++j)
    for (int i = 0; i < 20; ++i)
      for (int k = 0; k < 2; ++k) {
        const float x = static_cast<float>(m.terrain.x0() + (i + 0.5) * dx);
        const float y = static_cast<float>(m.terrain.y0() + 1.0 + (j + 0.5) * dx);
        s.p.push({x, y, m.terrain.height(x, y) + (k + 0.5f) * dx}, {0, 0, 0}, rad, mass, s.next_id++);
        s.p.density.back() = 1000;
      }
  Workspace w;
  while (s.time < 1.0) step(m, s, w);
  double sw = 0, se = 0;
  int nw = 0, ne = 0;
  for (size_t k = 0; k < s.p.size(); ++k) {
    const double x = s.p.x[k] - m.terrain.x0();
    if (x < 0.2) sw += -s.p.vy[k], ++nw;
    if (x > 0.3) se += -s.p.vy[k], ++ne;
  }
  ASSERT_GT(nw, 100);
  ASSERT_GT(ne, 100);
  west = sw / nw;
  east = se / ne;
}

TEST(BedFriction, RoughGroundOfTheRasterSlowsTheWaterOverIt) {
  test::TempDir dir("friction");
  // n = 0.02 west of x = 0.25 m, 0.1 from x = 0.375 m east (a ramp between).
  write_text(dir.file("n.asc"), grid(5, "0.02 0.02 0.02 0.1 0.1"));
  const Model m = test::model_from(strip_scene("manning = 0.02\nmanning_raster = \"n.asc\"\n"), {}, dir.str());
  ASSERT_EQ(m.manning_map.nx(), 5);
  EXPECT_FLOAT_EQ(m.manning_map.height(static_cast<float>(m.terrain.x0() + 0.45), 0.5f), 0.1f);
  double west = 0, east = 0;
  run_strip(m, west, east);
  // Gravity alone would give 0.49 m/s after 1 s; Manning's terminal speed at 0.05 m
  // deep is 1.5 m/s at n = 0.02 and 0.3 m/s at n = 0.1.
  EXPECT_GT(west, 0.3) << west;
  EXPECT_LT(east, 0.75 * west) << west << " " << east;
}

TEST(BedFriction, ARasterOfOneValueActsAsTheScenesN) {
  test::TempDir dir("friction");
  write_text(dir.file("n.asc"), grid(5, "0.05 0.05 0.05 0.05 -9999"));  // nodata: the scene's n
  double w1 = 0, e1 = 0, w2 = 0, e2 = 0;
  run_strip(test::model_from(strip_scene("manning = 0.05\nmanning_raster = \"n.asc\"\n"), {}, dir.str()), w1, e1);
  run_strip(test::model_from(strip_scene("manning = 0.05\n")), w2, e2);
  // The bilinear lookup of equal samples may round differently from the scalar by an
  // ulp: the same flow, not the same bits.
  EXPECT_NEAR(w1, w2, 1e-3 * w2);
  EXPECT_NEAR(e1, e2, 1e-3 * e2);
  // And the scene's n does act: without it the water runs faster.
  double w0 = 0, e0 = 0;
  run_strip(test::model_from(strip_scene("")), w0, e0);
  EXPECT_GT(w0, 1.1 * w2) << w0 << " " << w2;
}

std::string error_of(const std::string& scene, const std::string& dir) {
  try {
    test::model_from(scene, {}, dir);
  } catch (const SettingsError& e) {
    return e.key + ": " + e.what();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

TEST(BedFriction, BadRastersAreRefusedWithTheKeyNamed) {
  test::TempDir dir("friction");
  write_text(dir.file("wide.asc"), grid(6, "0.02 0.02 0.02 0.02 0.02 0.02"));
  std::string e = error_of(strip_scene("manning_raster = \"wide.asc\"\n"), dir.str());
  EXPECT_NE(e.find("sph.manning_raster"), std::string::npos) << e;
  EXPECT_NE(e.find("6 x 2"), std::string::npos) << e;
  EXPECT_NE(e.find("5 x 2"), std::string::npos) << e;
  write_text(dir.file("bad.asc"), grid(5, "0.02 0.02 2 0.02 0.02"));
  e = error_of(strip_scene("manning_raster = \"bad.asc\"\n"), dir.str());
  EXPECT_NE(e.find("sph.manning_raster"), std::string::npos) << e;
  EXPECT_NE(e.find("column 2"), std::string::npos) << e;
  EXPECT_NE(e.find("[0, 1]"), std::string::npos) << e;
  e = error_of(strip_scene("manning_raster = \"missing.asc\"\n"), dir.str());
  EXPECT_NE(e.find("missing.asc"), std::string::npos) << e;
  e = error_of(strip_scene("manning_raster = \"wide.asc\"\n", "paper"), dir.str());
  EXPECT_NE(e.find("sph.manning_raster"), std::string::npos) << e;
  EXPECT_NE(e.find("fluid models"), std::string::npos) << e;
}

}  // namespace
}  // namespace rivulet
