// Discharge through the [[gauges]] lines and the volume balance: a slab moving across
// a line gives its discharge, a steady channel passes its inflow through a section,
// the balance closes, and the files hold plain column names.
#include <gtest/gtest.h>
#include <gdal_priv.h>
#include <ogrsf_frmts.h>

#include <algorithm>

#include <cmath>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "rivulet/flood.h"
#include "rivulet/run.h"
#include "rivulet/scene.h"
#include "rivulet/sim.h"
#include "test_support.h"

namespace rivulet {
namespace {

// A closed plane 2 x 2 m with one gauge across it from west to east at y = 1.
const char* kPlane = R"(name = "slab"
[terrain]
generator = "plane"
size = [2.0, 2.0]
cells = [3, 3]
slope = 0.0
[boundary]
edges = "closed"
[sph]
model = "dfsph"
h = 0.2
[[gauges]]
name = "across"
line = [[0.0, 1.0], [2.0, 1.0]]
)";

TEST(Discharge, ASlabMovingAcrossTheLineGivesItsDischarge) {
  const Model m = test::model_from(kPlane);
  ASSERT_EQ(m.gauges.size(), 1u);
  ASSERT_TRUE(m.flood.enabled);  // a gauge turns the flood answers on
  DischargeRecorder rec(m, 10);
  EXPECT_FLOAT_EQ(static_cast<float>(rec.band()), 0.2f);
  // Water 0.2 m deep over the whole plane on a lattice of 0.05 m, moving south at
  // 1.5 m/s: the discharge across the 2 m line is 2 x 0.2 x 1.5 = 0.6 m^3/s.
  Particles p;
  const float dx = 0.05f, r = 0.5f * dx, mass = 1000 * particle_volume(r);
  uint32_t id = 0;
  for (int j = 0; j < 40; ++j)
    for (int i = 0; i < 40; ++i)
      for (int k = 0; k < 4; ++k)
        p.push({static_cast<float>(m.terrain.x0() + (i + 0.5) * dx), static_cast<float>(m.terrain.y0() + (j + 0.5) * dx),
                (k + 0.5f) * dx},
               {0.3f, -1.5f, 0.1f}, r, mass, id++);
  EXPECT_NEAR(rec.instant(p, 0), 0.6, 1e-6);
  // Northward it counts negative; along the line (east) not at all.
  for (size_t k = 0; k < p.size(); ++k) p.vy[k] = 1.5f;
  EXPECT_NEAR(rec.instant(p, 0), -0.6, 1e-6);
  for (size_t k = 0; k < p.size(); ++k) p.vy[k] = 0.0f;
  EXPECT_NEAR(rec.instant(p, 0), 0.0, 1e-9);
}

// A channel 0.5 m wide and 4 m long falling 0.1 toward its open south edge, fed by a
// constant inflow of 0.02 m^3/s across its top; a gauge across its middle.
const char* kChannel = R"(name = "channel"
[terrain]
generator = "plane"
size = [0.5, 4.0]
cells = [2, 2]
slope = 0.1
[boundary]
edges = "closed"
south = "open"
[sim]
duration = 12.0
[sph]
model = "dfsph"
h = 0.2
manning = 0.03
[[hydrographs]]
name = "inflow"
line = [[0.1, 3.7], [0.4, 3.7]]
table = [[0.0, 0.02], [100.0, 0.02]]
radius = 0.05
[[gauges]]
name = "middle"
line = [[0.0, 2.0], [0.5, 2.0]]
[flood]
gauge_interval = 0.5
)";

std::vector<std::vector<double>> read_csv(const std::string& path, std::string& header) {
  std::ifstream in(path);
  std::vector<std::vector<double>> rows;
  std::getline(in, header);
  std::string line;
  while (std::getline(in, line)) {
    std::vector<double> v;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) v.push_back(std::stod(cell));
    rows.push_back(v);
  }
  return rows;
}

TEST(Discharge, ASteadyChannelPassesItsInflowAndTheBalanceCloses) {
  test::TempDir dir("discharge");
  const Model m = test::model_from(kChannel);
  RunOptions o;
  o.out_dir = dir.str();
  const RunSummary r = run_simulation(m, o);
  std::string header;
  const auto q = read_csv(dir.file("flood/discharge.csv"), header);
  EXPECT_EQ(header, "time_s,middle_m3_s");
  ASSERT_GT(q.size(), 20u);
  // The mean over the last 4 s, once the channel runs full: the inflow within 5 %.
  double sum = 0, span = 0, last = 0;
  for (const auto& row : q) {
    if (row[0] > 8.0 + 1e-9) sum += row[1] * (row[0] - last), span += row[0] - last;
    last = row[0];
  }
  ASSERT_GT(span, 3.9);
  EXPECT_NEAR(sum / span, 0.02, 0.05 * 0.02);
  // Before the water got there, nothing passed.
  EXPECT_NEAR(q[1][1], 0.0, 1e-12);
  const auto b = read_csv(dir.file("flood/volume_balance.csv"), header);
  EXPECT_EQ(header,
            "time_s,initial_m3,emitted_m3,stored_m3,out_west_m3,out_east_m3,out_south_m3,out_north_m3,absorbed_m3,"
            "removed_m3,residual_m3");
  ASSERT_FALSE(b.empty());
  const auto& end = b.back();
  EXPECT_NEAR(end[0], 12.0, 0.05);  // the run's last step may pass its duration
  EXPECT_NEAR(end[2], 12 * 0.02, 0.03 * 12 * 0.02);  // emitted: the inflow's volume
  EXPECT_GT(end[6], 0.5 * end[2]);                  // most of it left south
  EXPECT_EQ(end[4] + end[5] + end[7], 0.0);
  for (const auto& row : b) EXPECT_LT(std::abs(row[10]), 1e-6 * std::max(row[2], 1e-3)) << row[0];
  EXPECT_TRUE(std::filesystem::exists(dir / "flood/discharge.png"));
  EXPECT_TRUE(std::filesystem::exists(dir / "flood/volume_balance.png"));
  bool listed = false;
  for (const std::string& f : r.flood_report.files) listed = listed || f == "flood/discharge.csv";
  EXPECT_TRUE(listed);

  // The gauge in flood.gpkg through OGR: its line, and the CSV's figures as fields.
  GDALAllRegister();
  GDALDataset* v = GDALDataset::Open(dir.file("flood/flood.gpkg").c_str(), GDAL_OF_VECTOR);
  ASSERT_NE(v, nullptr);
  OGRLayer* l = v->GetLayerByName("discharge_gauges");
  ASSERT_NE(l, nullptr);
  EXPECT_EQ(l->GetFeatureCount(), 1);
  l->ResetReading();
  OGRFeature* f = l->GetNextFeature();
  ASSERT_NE(f, nullptr);
  EXPECT_STREQ(f->GetFieldAsString("name"), "middle");
  double peak = 0, volume = 0;
  for (size_t k = 0; k < q.size(); ++k) {
    peak = std::max(peak, q[k][1]);
    if (k > 0) volume += q[k][1] * (q[k][0] - q[k - 1][0]);
  }
  // The CSV rounds to 6 significant digits.
  EXPECT_NEAR(f->GetFieldAsDouble("peak_m3_s"), peak, 1e-5 * peak);
  EXPECT_NEAR(f->GetFieldAsDouble("volume_m3"), volume, 1e-4 * volume);
  ASSERT_NE(f->GetGeometryRef(), nullptr);
  EXPECT_EQ(wkbFlatten(f->GetGeometryRef()->getGeometryType()), wkbLineString);
  EXPECT_EQ(f->GetGeometryRef()->toLineString()->getNumPoints(), static_cast<int>(m.gauges[0].points.size()));
  OGRFeature::DestroyFeature(f);
  GDALClose(GDALDataset::ToHandle(v));
  EXPECT_TRUE(std::filesystem::exists(dir / "flood/discharge_gauges.geojson"));
}

TEST(Discharge, AGaugeNeedsALineInsideTheTerrain) {
  auto error_of = [](const std::string& extra) {
    try {
      test::model_from(std::string(kPlane) + extra);
    } catch (const std::exception& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  std::string e = error_of("[[gauges]]\nname = \"dot\"\npoint = [1.0, 1.0]\n");
  EXPECT_NE(e.find("line"), std::string::npos) << e;
  e = error_of("[[gauges]]\nname = \"far\"\nline = [[0.0, 1.0], [5.0, 1.0]]\n");
  EXPECT_NE(e.find("far"), std::string::npos) << e;
}

}  // namespace
}  // namespace rivulet
