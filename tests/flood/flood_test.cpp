// Flood scenarios and answers: a reservoir held by its dam and released into a closed
// basin keeps its volume, a hydrograph delivers its table's volume, arrival times grow
// downstream, a place above the water is not reached, the rasters carry the input's
// georeference, and GeoJSON places are read (or refused) with clear messages.
#include <gtest/gtest.h>
#include <gdal_priv.h>
#include <ogr_spatialref.h>
#include <ogrsf_frmts.h>

#include <cmath>
#include <cstdio>
#include <array>
#include <filesystem>
#include <memory>
#include <fstream>
#include <string>

#include "rivulet/collide.h"
#include "rivulet/flood.h"
#include "rivulet/io.h"
#include "rivulet/run.h"
#include "rivulet/scene.h"
#include "rivulet/sim.h"
#include "test_support.h"

namespace {

namespace fs = std::filesystem;
using rivulet::Model;

using rivulet::test::model_from;
using rivulet::test::TempDir;

// A channel 50 m long falling 0.1 m per metre toward -y, all edges closed: a dam at
// y = 38 holds about 170 m^3 (1.7 m deep at the wall) and breaks at 0.5 s. Gauges
// stand 4, 10 and 16 m below the wall; a hilltop lies above the water level.
const char* kBasin = R"(
name = "basin"
[terrain]
generator = "channel"
size = [20.0, 50.0]
cells = [41, 101]
slope = 0.1
depth = 3.0
bank_width = 4.0
bed_width = 6.0
[sim]
duration = 8.0
dt = 0.005
[sph]
h = 0.8
stiffness = 400.0
viscosity = 4.0
[[dams]]
name = "wall"
line = [[0.0, 38.0], [20.0, 38.0]]
crest = 7.0
thickness = 0.6
water_level = 6.5
reservoir = [10.0, 44.0]
radius = 0.3
[dams.breach]
time = 0.5
[[places]]
name = "g1"
point = [10.0, 34.0]
[[places]]
name = "g2"
point = [10.0, 28.0]
[[places]]
name = "g3"
point = [10.0, 22.0]
[[places]]
name = "hill"
point = [1.0, 49.0]
[[places]]
name = "road"
line = [[2.0, 30.0], [18.0, 30.0]]
[[places]]
name = "town"
polygon = [[6.0, 2.0], [14.0, 2.0], [14.0, 6.0], [6.0, 6.0], [6.0, 2.0]]
[boundary]
edges = "closed"
[output]
render = false
vtp = false
)";

TEST(Dam, HoldsItsReservoirUntilTheBreach) {
  // No breach within the run: after 3 s every particle is still behind the wall.
  const Model m = model_from(kBasin, {"dams[0].breach.time=100.0"});
  rivulet::State s = rivulet::make_state(m);
  rivulet::Workspace w;
  const size_t n0 = s.p.size();
  ASSERT_GT(n0, 500u);
  for (int k = 0; k < 600; ++k) rivulet::step(m, s, w);
  ASSERT_EQ(s.p.size(), n0);
  float lowest = 1e9f;
  for (size_t k = 0; k < s.p.size(); ++k) lowest = std::min(lowest, s.p.y[k] - s.p.radius[k]);
  EXPECT_GE(lowest, 38.0f + 0.3f - 1e-3f) << "a particle got through the wall";
  EXPECT_GT(s.counters.dam_contacts, 0u);
}

TEST(Dam, TopFallsOverTheBreachDuration) {
  rivulet::DamSettings d;
  d.line = {{0, 0}, {100, 0}};
  d.crest = 10;
  d.breach = true;
  d.breach_time = 5;
  d.breach_duration = 10;
  d.breach_width = 20;
  d.breach_bottom = 4;
  EXPECT_DOUBLE_EQ(rivulet::dam_top(d, 50, 4.9), 10);   // before
  EXPECT_DOUBLE_EQ(rivulet::dam_top(d, 50, 10), 7);     // halfway down
  EXPECT_DOUBLE_EQ(rivulet::dam_top(d, 50, 30), 4);     // open
  EXPECT_DOUBLE_EQ(rivulet::dam_top(d, 30, 30), 10);    // outside the 20 m gap
  EXPECT_DOUBLE_EQ(rivulet::dam_top(d, 59, 30), 4);     // inside it
}

TEST(Flood, ClosedBasinKeepsTheReservoirsVolume) {
  const Model m = model_from(kBasin);
  rivulet::RunOptions o;
  rivulet::State end;
  const rivulet::RunSummary r = rivulet::run_simulation(m, o, &end);
  ASSERT_TRUE(r.flood);
  // Nothing leaves a closed basin: the particles keep the volume the reservoir started with.
  EXPECT_EQ(r.counters.left_domain, 0u);
  EXPECT_EQ(r.alive, r.counters.emitted);
  ASSERT_GT(r.reservoir_volume_m3, 100.0);
  EXPECT_NEAR(r.diag.volume_alive, r.reservoir_volume_m3, 1e-9 * r.reservoir_volume_m3);
  // The depth raster holds the particles' volume (bilinear spreading conserves it).
  const rivulet::FloodReport& f = r.flood_report;
  EXPECT_NEAR(f.grid_volume_m3, r.reservoir_volume_m3, 1e-9 * r.reservoir_volume_m3);
  EXPECT_LT(f.max_grid_volume_error, 1e-9);
  // The particle lattice holds the reservoir's volume between terrain and level.
  EXPECT_NEAR(r.reservoir_volume_m3, r.reservoir_geometric_m3, 0.01 * r.reservoir_geometric_m3);
  // The water left the reservoir: most of it is below the wall now.
  double below = 0;
  for (size_t k = 0; k < end.p.size(); ++k)
    if (end.p.y[k] < 38) below += rivulet::particle_volume(end.p.radius[k]);
  EXPECT_GT(below, 0.5 * r.reservoir_volume_m3);
}

TEST(Flood, ArrivalTimesGrowDownstreamAndHighGroundStaysDry) {
  const Model m = model_from(kBasin);
  const rivulet::RunSummary r = rivulet::run_simulation(m, {});
  const auto& p = r.flood_report.places;
  ASSERT_EQ(p.size(), 6u);
  ASSERT_TRUE(p[0].reached && p[1].reached && p[2].reached);
  EXPECT_GT(p[0].first_arrival_s, 0.5);  // not before the breach
  EXPECT_LT(p[0].first_arrival_s, p[1].first_arrival_s);
  EXPECT_LT(p[1].first_arrival_s, p[2].first_arrival_s);
  EXPECT_GT(p[0].max_depth_m, 0.2);
  // The hilltop is above the reservoir's level: never reached.
  EXPECT_FALSE(p[3].reached);
  EXPECT_TRUE(std::isnan(p[3].first_arrival_s));
  EXPECT_EQ(p[3].max_depth_m, 0.0);
  // The road across the channel below the wall is wet along part of its length.
  EXPECT_TRUE(p[4].reached);
  EXPECT_GT(p[4].wet_fraction, 0.1);
  EXPECT_LT(p[4].wet_fraction, 0.9);
  EXPECT_NEAR(p[4].size, 16.0, 1e-9);
  EXPECT_NEAR(p[5].size, 32.0, 1e-9);
  // Wet durations: within the time since the first arrival (a sample interval more),
  // positive where reached, zero where not; the closed basin keeps the first gauge wet
  // from its arrival to the end.
  const double end = m.duration, step = end / double(r.flood_report.samples) + 1e-9;
  for (const auto& a : p) {
    if (!a.reached) {
      EXPECT_EQ(a.wet_duration_s, 0.0) << a.name;
      continue;
    }
    EXPECT_GT(a.wet_duration_s, 0.0) << a.name;
    EXPECT_LE(a.wet_duration_s, end - a.first_arrival_s + 2 * step) << a.name;
  }
  EXPECT_NEAR(p[0].wet_duration_s, end - p[0].first_arrival_s, 0.1 * end);
  // The gauges recorded the rise at the first gauge.
  ASSERT_EQ(r.flood_report.gauges.size(), 4u);
  const auto& g1 = r.flood_report.gauges[0];
  ASSERT_EQ(g1.depth.size(), r.flood_report.gauge_times.size());
  EXPECT_EQ(g1.depth.front(), 0.0);
  double peak = 0;
  for (double d : g1.depth) peak = std::max(peak, d);
  EXPECT_GT(peak, 0.2);
}

// A closed bowl fed by a hydrograph: Q rises to 4 m^3/s at 1 s and falls to 0 at 2 s.
const char* kInflow = R"(
name = "inflow"
[terrain]
generator = "bowl"
size = [12.0, 12.0]
cells = [49, 49]
depth = 3.0
[sim]
duration = 3.0
dt = 0.004
[sph]
h = 0.6
[[hydrographs]]
name = "storm"
point = [6.0, 6.0]
spread = 1.0
table = [[0.0, 0.0], [1.0, 4.0], [2.0, 0.0]]
radius = [0.12, 0.15]
[boundary]
edges = "closed"
[output]
render = false
vtp = false
)";

TEST(Hydrograph, VolumeIsTheExactIntegralOfTheTable) {
  rivulet::HydrographSettings h;
  h.table = {{1, 0}, {3, 4}, {4, 4}, {6, 0}};
  EXPECT_DOUBLE_EQ(h.total_volume(), 4 + 4 + 4);
  EXPECT_DOUBLE_EQ(h.flow(0.5), 0);
  EXPECT_DOUBLE_EQ(h.flow(2), 2);
  EXPECT_DOUBLE_EQ(h.flow(5), 2);
  EXPECT_DOUBLE_EQ(h.flow(7), 0);
  EXPECT_DOUBLE_EQ(h.volume(0, 2), 1);      // 0.5 * 1 s * 2 m^3/s
  EXPECT_DOUBLE_EQ(h.volume(2, 3.5), 3 + 2);
  EXPECT_DOUBLE_EQ(h.volume(5, 10), 1);
  // Any split of the time line sums to the total.
  double sum = 0;
  for (double t = 0; t < 7; t += 0.013) sum += h.volume(t, t + 0.013);
  EXPECT_NEAR(sum, 12, 1e-9);
}

TEST(Hydrograph, DeliversItsVolume) {
  const Model m = model_from(kInflow);
  const rivulet::RunSummary r = rivulet::run_simulation(m, {});
  ASSERT_EQ(r.hydrograph_volumes.size(), 1u);
  const double table = r.hydrograph_volumes[0].second[0], delivered = r.hydrograph_volumes[0].second[1];
  EXPECT_DOUBLE_EQ(table, 4.0);
  // Whole particles: never more than the table, short of it by less than one particle.
  const double largest = rivulet::particle_volume(0.15f);
  EXPECT_LE(delivered, 4.0 + 1e-9);
  EXPECT_GT(delivered, 4.0 - largest);
  EXPECT_NEAR(r.counters.volume_emitted, delivered, 1e-6);
  // All of it is still in the closed bowl, and on the depth grid.
  EXPECT_EQ(r.counters.left_domain, 0u);
  EXPECT_NEAR(r.diag.volume_alive, delivered, 1e-6);
  EXPECT_NEAR(r.flood_report.grid_volume_m3, r.diag.volume_alive, 1e-9 * delivered);
}

TEST(Edges, OpenEdgesCountTheOutflowPerEdge) {
  // The basin with its south edge open and the dam broken at once: water leaves south only.
  const Model m = model_from(kBasin, {"boundary.south=open", "dams[0].breach.time=0.0", "sim.duration=14.0"});
  const rivulet::RunSummary r = rivulet::run_simulation(m, {});
  ASSERT_GT(r.counters.left_domain, 0u);
  const auto& out = r.counters.outflow_volume;
  EXPECT_GT(out[2], 0.0);
  EXPECT_EQ(out[0] + out[1] + out[3], 0.0);
  EXPECT_NEAR(out[2] + r.diag.volume_alive, r.reservoir_volume_m3, 1e-6 * r.reservoir_volume_m3);
}

// Writes a projected Float32 GeoTIFF (UTM zone 13 N, 1 m pixels, north up): a
// channel falling toward the south.
std::string write_dem(const fs::path& path, double x_origin, double y_origin) {
  GDALAllRegister();
  GDALDriver* drv = GetGDALDriverManager()->GetDriverByName("GTiff");
  const int W = 40, H = 60;
  GDALDataset* ds = drv->Create(path.string().c_str(), W, H, 1, GDT_Float32, nullptr);
  double gt[6] = {x_origin, 1.0, 0, y_origin, 0, -1.0};
  ds->SetGeoTransform(gt);
  OGRSpatialReference srs;
  srs.importFromEPSG(32613);
  char* wkt = nullptr;
  srs.exportToWkt(&wkt);
  ds->SetProjection(wkt);
  std::string out = wkt;
  CPLFree(wkt);
  std::vector<float> h(W * H);
  for (int r = 0; r < H; ++r)
    for (int c = 0; c < W; ++c) h[r * W + c] = 0.1f * (H - r) + 0.3f * std::abs(c - 20.0f);
  const CPLErr io = ds->GetRasterBand(1)->RasterIO(GF_Write, 0, 0, W, H, h.data(), W, H, GDT_Float32, 0, 0, nullptr);
  EXPECT_EQ(io, CE_None);
  GDALClose(GDALDataset::ToHandle(ds));
  return out;
}

TEST(FloodRasters, CarryTheInputsGeoreference) {
  TempDir dir("geo");
  const double X0 = 500000.0, Y0 = 4100000.0;
  const std::string wkt = write_dem(dir / "dem.tif", X0, Y0);
  // A crop of the DEM; the hydrograph and the gauge are given in pixels and map metres.
  const std::string toml = R"(
name = "geo"
[terrain]
raster = "dem.tif"
crop = [4, 6, 32, 50]
[sim]
duration = 4.0
dt = 0.005
[sph]
h = 0.8
[[hydrographs]]
coords = "pixel"
point = [20, 12]
spread = 1.0
table = [[0.0, 2.0], [4.0, 2.0]]
radius = 0.3
[[places]]
name = "gauge"
coords = "map"
point = [500020.5, 4099980.5]
[output]
render = false
vtp = false
)";
  const Model m = model_from(toml, {}, dir.str());
  rivulet::RunOptions o;
  o.out_dir = (dir / "out").string();
  const rivulet::RunSummary r = rivulet::run_simulation(m, o);
  ASSERT_TRUE(r.flood);
  EXPECT_TRUE(r.flood_report.places[0].reached);
  for (const char* name : {"max_depth.tif", "arrival_time.tif", "max_depth_time.tif", "wet_duration.tif", "max_speed.tif"}) {
    const std::string path = (dir / "out" / "flood" / name).string();
    GDALDataset* ds = GDALDataset::Open(path.c_str(), GDAL_OF_RASTER | GDAL_OF_READONLY);
    ASSERT_NE(ds, nullptr) << path;
    EXPECT_EQ(ds->GetRasterXSize(), 32);
    EXPECT_EQ(ds->GetRasterYSize(), 50);
    double gt[6];
    ASSERT_EQ(ds->GetGeoTransform(gt), CE_None);
    EXPECT_DOUBLE_EQ(gt[0], X0 + 4);  // the crop's top-left corner
    EXPECT_DOUBLE_EQ(gt[3], Y0 - 6);
    EXPECT_DOUBLE_EQ(gt[1], 1.0);
    EXPECT_DOUBLE_EQ(gt[5], -1.0);
    OGRSpatialReference a, b;
    a.importFromWkt(wkt.c_str());
    ASSERT_NE(ds->GetProjectionRef(), nullptr);
    b.importFromWkt(ds->GetProjectionRef());
    EXPECT_TRUE(a.IsSame(&b)) << name;
    int has = 0;
    EXPECT_EQ(ds->GetRasterBand(1)->GetNoDataValue(&has), -9999.0);
    EXPECT_TRUE(has);
    // Each band says what it holds and in which unit.
    EXPECT_STRNE(ds->GetRasterBand(1)->GetDescription(), "") << name;
    EXPECT_STREQ(ds->GetRasterBand(1)->GetUnitType(), std::string(name) == "max_depth.tif" ? "m"
                                                      : std::string(name) == "max_speed.tif" ? "m/s"
                                                                                             : "s")
        << name;
    GDALClose(GDALDataset::ToHandle(ds));
  }
  // The wettest pixel of max_depth.tif is where the recorder saw it: rows run north first.
  GDALDataset* ds = GDALDataset::Open((dir / "out/flood/max_depth.tif").string().c_str(), GDAL_OF_RASTER);
  std::vector<float> px(32 * 50);
  ASSERT_EQ(ds->GetRasterBand(1)->RasterIO(GF_Read, 0, 0, 32, 50, px.data(), 32, 50, GDT_Float32, 0, 0, nullptr), CE_None);
  GDALClose(GDALDataset::ToHandle(ds));
  double file_sum = 0;
  for (float v : px) file_sum += v;
  EXPECT_GT(file_sum, 0.0);
  // The inflow entered at source pixel (20, 12) = crop pixel (16, 6): wet there.
  EXPECT_GT(px[6 * 32 + 16], 0.01f);
  // Dry far downstream in the corner.
  EXPECT_EQ(px[49 * 32 + 0], 0.0f);

  // The vector layers, through OGR: the extent's polygons cover exactly the cells ever
  // wet (whole 1 m pixels), the isochrones the same cells, the gauge is a point with
  // its answers where it was given.
  GDALDataset* v = GDALDataset::Open((dir / "out/flood/flood.gpkg").string().c_str(), GDAL_OF_VECTOR);
  ASSERT_NE(v, nullptr);
  EXPECT_EQ(v->GetLayerCount(), 3);  // no [[gauges]]: no discharge_gauges layer
  auto area_of = [](OGRLayer* l) {
    double a = 0;
    l->ResetReading();
    while (OGRFeature* f = l->GetNextFeature()) {
      a += f->GetGeometryRef()->toPolygon()->get_Area();
      OGRFeature::DestroyFeature(f);
    }
    return a;
  };
  OGRLayer* ext = v->GetLayerByName("max_extent");
  OGRLayer* arr = v->GetLayerByName("arrival");
  OGRLayer* pl = v->GetLayerByName("places");
  ASSERT_TRUE(ext && arr && pl);
  OGRSpatialReference utm;
  utm.importFromEPSG(32613);
  ASSERT_NE(ext->GetSpatialRef(), nullptr);
  EXPECT_TRUE(ext->GetSpatialRef()->IsSame(&utm));
  EXPECT_GT(ext->GetFeatureCount(), 0);
  EXPECT_NEAR(area_of(ext), r.flood_report.ever_wet_area_m2, 1e-6);
  EXPECT_NEAR(area_of(arr), r.flood_report.ever_wet_area_m2, 1e-6);
  EXPECT_GE(arr->GetLayerDefn()->GetFieldIndex("wet_by_s"), 0);
  ASSERT_EQ(pl->GetFeatureCount(), 1);
  pl->ResetReading();
  OGRFeature* g = pl->GetNextFeature();
  ASSERT_NE(g, nullptr);
  EXPECT_STREQ(g->GetFieldAsString("name"), "gauge");
  EXPECT_EQ(g->GetFieldAsInteger("reached"), 1);
  EXPECT_NEAR(g->GetFieldAsDouble("first_arrival_s"), r.flood_report.places[0].first_arrival_s, 1e-9);
  EXPECT_NEAR(g->GetFieldAsDouble("wet_duration_s"), r.flood_report.places[0].wet_duration_s, 1e-9);
  const OGRPoint* at = g->GetGeometryRef()->toPoint();
  EXPECT_NEAR(at->getX(), 500020.5, 1e-6);
  EXPECT_NEAR(at->getY(), 4099980.5, 1e-6);
  OGRFeature::DestroyFeature(g);
  GDALClose(GDALDataset::ToHandle(v));
  // The GeoJSON beside it is in WGS 84 longitude and latitude.
  v = GDALDataset::Open((dir / "out/flood/places.geojson").string().c_str(), GDAL_OF_VECTOR);
  ASSERT_NE(v, nullptr);
  OGRLayer* gl = v->GetLayer(0);
  gl->ResetReading();
  g = gl->GetNextFeature();
  ASSERT_NE(g, nullptr);
  const OGRPoint* ll = g->GetGeometryRef()->toPoint();
  EXPECT_NEAR(ll->getX(), -105.0, 0.5);  // UTM 13 N's central meridian, 38-39 degrees north
  EXPECT_NEAR(ll->getY(), 37.0, 0.5);
  OGRFeature::DestroyFeature(g);
  GDALClose(GDALDataset::ToHandle(v));
}

TEST(GeoJson, ReadsPointsLinesAndPolygons) {
  TempDir dir("json");
  const fs::path f = dir / "places.geojson";
  std::ofstream(f) << R"({"type": "FeatureCollection", "features": [
    {"type": "Feature", "properties": {"name": "bridge"}, "geometry": {"type": "Point", "coordinates": [1.5, 2.5]}},
    {"type": "Feature", "properties": {}, "geometry": {"type": "LineString", "coordinates": [[0, 0], [3, 4]]}},
    {"type": "Feature", "properties": {"name": "town"}, "geometry": {"type": "Polygon",
      "coordinates": [[[0, 0], [2, 0], [2, 2], [0, 0]]]}}]})";
  const auto places = rivulet::read_places_geojson(f.string(), rivulet::Coords::map);
  ASSERT_EQ(places.size(), 3u);
  EXPECT_EQ(places[0].name, "bridge");
  EXPECT_EQ(places[0].kind, rivulet::PlaceKind::point);
  EXPECT_EQ(places[0].points[0], (rivulet::Point2{1.5, 2.5}));
  EXPECT_EQ(places[1].name, "places 1");
  EXPECT_EQ(places[1].kind, rivulet::PlaceKind::line);
  EXPECT_EQ(places[2].kind, rivulet::PlaceKind::polygon);
  EXPECT_EQ(places[2].points.size(), 4u);
}

std::string geojson_error(const std::string& text) {
  TempDir dir("bad");
  const fs::path f = dir / "bad.geojson";
  std::ofstream(f) << text;
  try {
    rivulet::read_places_geojson(f.string(), rivulet::Coords::map);
  } catch (const rivulet::UserError& e) {
    return e.what();
  }
  return "";
}

TEST(GeoJson, RefusesBrokenFilesWithTheirLine) {
  const std::string parse = geojson_error("{\"type\": \"FeatureCollection\",\n \"features\": [\n  {\"type\": }]}");
  EXPECT_NE(parse.find("bad.geojson:3"), std::string::npos) << parse;
  EXPECT_NE(parse.find("not valid GeoJSON"), std::string::npos) << parse;
  const std::string open = geojson_error(R"({"type": "Feature", "geometry": {"type": "Polygon",
      "coordinates": [[[0, 0], [2, 0], [2, 2], [0, 1]]]}})");
  EXPECT_NE(open.find("not closed"), std::string::npos) << open;
  const std::string kind = geojson_error(R"({"type": "Feature", "geometry": {"type": "Circle", "coordinates": [0, 0]}})");
  EXPECT_NE(kind.find("unsupported geometry type 'Circle'"), std::string::npos) << kind;
  const std::string pos = geojson_error(R"({"type": "Feature", "geometry": {"type": "Point", "coordinates": ["a", 0]}})");
  EXPECT_NE(pos.find("expected a position"), std::string::npos) << pos;
}

// Found by fuzz/places_fuzz.cpp: nlohmann's out_of_range (a number beyond a double)
// and type_error (a "type" that is not a string) escaped the reader, which answers
// every bad file with a UserError.
TEST(GeoJson, RefusesOutOfRangeNumbersAndNonStringTypes) {
  const std::string big = geojson_error(R"({"type": "Point", "coordinates": [1e999, 0]})");
  EXPECT_NE(big.find("not valid GeoJSON"), std::string::npos) << big;
  const std::string feature = geojson_error(R"({"type": "FeatureCollection", "features": [{"type": 1}]})");
  EXPECT_NE(feature.find("feature 0: expected {\"type\": \"Feature\""), std::string::npos) << feature;
  const std::string geometry = geojson_error(R"({"type": "Feature", "geometry": {"type": [], "coordinates": [0, 0]}})");
  EXPECT_NE(geometry.find("unsupported geometry type ''"), std::string::npos) << geometry;
}

// The message `rivulet run` would print for a scene file holding `toml`.
std::string scene_error(const std::string& toml) {
  TempDir dir("scene");
  const fs::path f = dir / "test.toml";
  std::ofstream(f) << toml;
  try {
    rivulet::load_model(f.string());
  } catch (const rivulet::UserError& e) {
    return e.what();
  }
  return "";
}

TEST(ScenarioInput, ADamVertexOnTheEdgeIsInside) {
  // 0.6 m is not exact in binary: the vertex on the east edge used to be refused.
  for (const char* size : {"0.6", "1.2", "7.8"}) {
    const std::string base = std::string("[terrain]\ngenerator = \"plane\"\nsize = [") + size + ", " + size +
                             "]\ncells = [13, 13]\n[sph]\nh = 0.1\n[[dams]]\nline = [[0.0, 0.3], [" + size +
                             ", 0.3]]\ncrest = 3.0\n";
    EXPECT_EQ(scene_error(base), "") << size;
    const rivulet::Model m = rivulet::test::model_from(base);
    ASSERT_EQ(m.dams.size(), 1u);
    EXPECT_TRUE(m.terrain.contains(static_cast<float>(m.dams[0].line[1][0]), static_cast<float>(m.dams[0].line[1][1])));
    EXPECT_NEAR(m.dams[0].line[1][0], std::stod(size), 1e-6);
  }
  // Beyond the edge by more than a thousandth of a cell: still outside.
  const std::string far = scene_error("[terrain]\ngenerator = \"plane\"\nsize = [6.0, 6.0]\ncells = [13, 13]\n[sph]\nh = 0.1\n"
                                      "[[dams]]\nline = [[0.0, 3.0], [6.01, 3.0]]\ncrest = 3.0\n");
  EXPECT_NE(far.find("vertex 1 of dam 'dam0' lies outside the terrain"), std::string::npos) << far;
}

TEST(ScenarioInput, BadValuesNameTheirKey) {
  const std::string base = R"(
[terrain]
generator = "plane"
size = [20.0, 20.0]
cells = [21, 21]
[sph]
h = 0.8
)";
  const std::string open = scene_error(base + "[[places]]\nname = \"town\"\npolygon = [[1.0, 1.0], [5.0, 1.0], [5.0, 5.0], [1.0, 5.0]]\n");
  EXPECT_NE(open.find("test.toml:10: places[0].polygon: the polygon 'town' is not closed"), std::string::npos) << open;
  const std::string back = scene_error(base + "[[hydrographs]]\npoint = [5.0, 5.0]\ntable = [[0.0, 1.0], [10.0, 2.0], [5.0, 0.0]]\nradius = 0.3\n");
  EXPECT_NE(back.find("hydrographs[0].table: time goes backwards at row 2"), std::string::npos) << back;
  const std::string outside = scene_error(base + "[[places]]\nname = \"far\"\npoint = [50.0, 5.0]\n");
  EXPECT_NE(outside.find("places[0].point: place 'far' lies outside the terrain"), std::string::npos) << outside;
  const std::string level = scene_error(base + "[[dams]]\nline = [[0.0, 10.0], [20.0, 10.0]]\ncrest = 3.0\nwater_level = 4.0\nreservoir = [10.0, 15.0]\n");
  EXPECT_NE(level.find("dams[0].water_level: expected a water level at or below the crest"), std::string::npos) << level;
  const std::string nocrest = scene_error(base + "[[dams]]\nline = [[0.0, 10.0], [20.0, 10.0]]\n");
  EXPECT_NE(nocrest.find("crest"), std::string::npos) << nocrest;
  const std::string edge = scene_error(base + "[boundary]\nwest = \"wall\"\n");
  EXPECT_NE(edge.find("boundary.west: expected \"open\""), std::string::npos) << edge;
}

}  // namespace

// terrain.crs: a coordinate system GDAL cannot read is refused naming the key; a good
// one reaches the flood rasters of a raster that declared none.
TEST(FloodRasters, CarryTheDeclaredCoordinateSystem) {
  TempDir dir("crs");
  {
    std::ofstream f(dir / "dem.asc");
    f << "ncols 20\nnrows 20\nxllcorner 500000\nyllcorner 4100000\ncellsize 1\n";
    for (int r = 0; r < 20; ++r) {
      for (int c = 0; c < 20; ++c) f << 0.1 * r << ' ';
      f << '\n';
    }
  }
  const std::string base = "name = \"crs\"\n[terrain]\nraster = \"dem.asc\"\n";
  const std::string tail =
      "[sim]\nduration = 0.5\ndt = 0.01\n[sph]\nh = 0.8\n[[places]]\nname = \"p\"\npoint = [2.0, 2.0]\n"
      "[output]\nrender = false\nvtp = false\n";
  try {
    model_from(base + "crs = \"EPSG:not-a-code\"\n" + tail, {}, dir.str());
    ADD_FAILURE() << "a bad terrain.crs was accepted";
  } catch (const rivulet::UserError& e) {
    const std::string w = e.what();
    EXPECT_NE(w.find("test.toml:4: terrain.crs: cannot read 'EPSG:not-a-code'"), std::string::npos) << w;
  }
  const Model m = model_from(base + "crs = \"EPSG:32613\"\n" + tail, {}, dir.str());
  rivulet::RunOptions o;
  o.out_dir = (dir / "out").string();
  rivulet::run_simulation(m, o);
  GDALDataset* ds = GDALDataset::Open((dir / "out/flood/max_depth.tif").string().c_str(), GDAL_OF_RASTER);
  ASSERT_NE(ds, nullptr);
  OGRSpatialReference want;
  want.importFromEPSG(32613);
  ASSERT_NE(ds->GetSpatialRef(), nullptr);
  EXPECT_TRUE(ds->GetSpatialRef()->IsSame(&want));
  GDALClose(GDALDataset::ToHandle(ds));
  // The terrain as simulated, on the same grid and coordinate system: its heights are
  // the input's (row 0 of the file is the north row, 0.1 x 0 m).
  ds = GDALDataset::Open((dir / "out/terrain.tif").string().c_str(), GDAL_OF_RASTER);
  ASSERT_NE(ds, nullptr);
  EXPECT_EQ(ds->GetRasterXSize(), 20);
  EXPECT_EQ(ds->GetRasterYSize(), 20);
  ASSERT_NE(ds->GetSpatialRef(), nullptr);
  EXPECT_TRUE(ds->GetSpatialRef()->IsSame(&want));
  std::vector<float> h(400);
  ASSERT_EQ(ds->GetRasterBand(1)->RasterIO(GF_Read, 0, 0, 20, 20, h.data(), 20, 20, GDT_Float32, 0, 0, nullptr), CE_None);
  EXPECT_STREQ(ds->GetRasterBand(1)->GetUnitType(), "m");
  GDALClose(GDALDataset::ToHandle(ds));
  EXPECT_FLOAT_EQ(h[0], 0.0f);
  EXPECT_FLOAT_EQ(h[19 * 20], 1.9f);
  // And as a mesh in world metres: 400 vertices, 2 x 19 x 19 triangles.
  std::ifstream ply(dir / "out/terrain.ply", std::ios::binary);
  std::string header, line;
  while (std::getline(ply, line) && line != "end_header") header += line + "\n";
  EXPECT_NE(header.find("element vertex 400\n"), std::string::npos) << header;
  EXPECT_NE(header.find("element face 722\n"), std::string::npos) << header;
  float v[3];
  ply.read(reinterpret_cast<char*>(v), sizeof v);  // sample (0, 0): the south-west corner
  EXPECT_FLOAT_EQ(v[0], static_cast<float>(m.terrain.x0()));
  EXPECT_FLOAT_EQ(v[1], static_cast<float>(m.terrain.y0()));
  EXPECT_FLOAT_EQ(v[2], m.terrain.at(0, 0));
}

// A places file in another coordinate system (its "crs" member) lands where it belongs
// on a UTM terrain: within half a cell of the same point given in the terrain's own
// map coordinates.
// A point of UTM zone 13 N as WGS 84 longitude and latitude, by OGR.
std::array<double, 2> utm13_to_wgs84(double x, double y) {
  OGRSpatialReference utm, wgs;
  utm.importFromEPSG(32613);
  wgs.importFromEPSG(4326);
  utm.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  wgs.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  std::unique_ptr<OGRCoordinateTransformation> t(OGRCreateCoordinateTransformation(&utm, &wgs));
  if (!t || !t->Transform(1, &x, &y)) ADD_FAILURE() << "no transformation from UTM 13 N to WGS 84";
  return {x, y};
}

TEST(GeoJson, PlacesInAnotherCoordinateSystemLandWhereTheyBelong) {
  TempDir dir("geojson_crs");
  const double X0 = 500000.0, Y0 = 4100000.0;
  write_dem(dir / "dem.tif", X0, Y0);
  // The point (500020.5, 4099980.5) of UTM 13 N as longitude and latitude.
  const auto [lon, lat] = utm13_to_wgs84(500020.5, 4099980.5);
  for (const char* name : {"EPSG:4326", "urn:ogc:def:crs:OGC:1.3:CRS84"}) {
    char gj[512];
    std::snprintf(gj, sizeof gj,
                  "{\"type\": \"FeatureCollection\", \"crs\": {\"type\": \"name\", \"properties\": {\"name\": \"%s\"}},"
                  " \"features\": [{\"type\": \"Feature\", \"properties\": {\"name\": \"g\"},"
                  " \"geometry\": {\"type\": \"Point\", \"coordinates\": [%.10f, %.10f]}}]}",
                  name, lon, lat);
    std::ofstream(dir / "places.geojson") << gj;
    const std::string toml =
        "name = \"g\"\n[terrain]\nraster = \"dem.tif\"\n[sph]\nh = 0.8\n[flood]\nplaces_file = \"places.geojson\"\n"
        "[[places]]\nname = \"same\"\ncoords = \"map\"\npoint = [500020.5, 4099980.5]\n";
    const Model m = model_from(toml, {}, dir.str());
    ASSERT_EQ(m.places.size(), 2u);
    EXPECT_NEAR(m.places[1].points[0][0], m.places[0].points[0][0], 0.5) << name;
    EXPECT_NEAR(m.places[1].points[0][1], m.places[0].points[0][1], 0.5) << name;
  }
  // A named coordinate system on a terrain without one cannot be placed.
  std::ofstream(dir / "p2.geojson")
      << "{\"type\": \"Feature\", \"crs\": {\"type\": \"name\", \"properties\": {\"name\": \"EPSG:4326\"}},"
         " \"geometry\": {\"type\": \"Point\", \"coordinates\": [1.0, 1.0]}}";
  const std::string flat =
      "name = \"f\"\n[terrain]\ngenerator = \"plane\"\nsize = [10.0, 10.0]\ncells = [3, 3]\n[flood]\nplaces_file = "
      "\"p2.geojson\"\n";
  try {
    model_from(flat, {}, dir.str());
    ADD_FAILURE() << "placed without a coordinate system";
  } catch (const rivulet::UserError& e) {
    EXPECT_NE(std::string(e.what()).find("no coordinate system"), std::string::npos) << e.what();
  }
  // A malformed crs member is refused.
  std::ofstream(dir / "p3.geojson") << "{\"type\": \"Feature\", \"crs\": \"EPSG:4326\", \"geometry\": {\"type\": "
                                       "\"Point\", \"coordinates\": [1.0, 1.0]}}";
  try {
    rivulet::read_places_geojson((dir / "p3.geojson").string(), rivulet::Coords::map);
    ADD_FAILURE() << "a malformed crs was accepted";
  } catch (const rivulet::UserError& e) {
    EXPECT_NE(std::string(e.what()).find("crs: expected"), std::string::npos) << e.what();
  }
}

// The isochrones' report times: eight round steps covering the run.
TEST(FloodVectors, IsochroneTimesAreRoundStepsCoveringTheRun) {
  EXPECT_EQ(rivulet::isochrone_times(200), (std::vector<double>{25, 50, 75, 100, 125, 150, 175, 200}));
  const std::vector<double> t = rivulet::isochrone_times(4);  // 0.5 s steps
  ASSERT_EQ(t.size(), 8u);
  EXPECT_DOUBLE_EQ(t.front(), 0.5);
  EXPECT_DOUBLE_EQ(t.back(), 4.0);
  const std::vector<double> odd = rivulet::isochrone_times(130);  // 20 s steps, the last past the end
  EXPECT_DOUBLE_EQ(odd.front(), 20);
  EXPECT_GE(odd.back(), 130);
  EXPECT_LT(odd.back(), 150);
}

// Places from a GeoPackage in WGS 84 and from a Shapefile without a coordinate system
// (taken in the terrain's map coordinates), through OGR, on a UTM terrain.
TEST(VectorPlaces, GeoPackageAndShapefileThroughOgr) {
  TempDir dir("vector_places");
  write_dem(dir / "dem.tif", 500000.0, 4100000.0);
  OGRSpatialReference wgs;
  wgs.importFromEPSG(4326);
  // A Shapefile holds one geometry type: it gets the line alone.
  auto make = [&](const std::string& driver, const std::string& file, OGRSpatialReference* srs, bool to_wgs,
                  bool with_point) {
    GDALDriver* d = GetGDALDriverManager()->GetDriverByName(driver.c_str());
    ASSERT_NE(d, nullptr);
    GDALDataset* ds = d->Create((dir / file).string().c_str(), 0, 0, 0, GDT_Unknown, nullptr);
    ASSERT_NE(ds, nullptr);
    OGRLayer* l = ds->CreateLayer("places", srs, with_point ? wkbUnknown : wkbLineString, nullptr);
    ASSERT_NE(l, nullptr);
    OGRFieldDefn n("Name", OFTString);
    l->CreateField(&n);
    auto at = [&](double x, double y) { return to_wgs ? utm13_to_wgs84(x, y) : std::array<double, 2>{x, y}; };
    if (with_point) {
      OGRFeature p(l->GetLayerDefn());
      p.SetField("Name", "gauge");
      const auto a = at(500020.5, 4099980.5);
      OGRPoint pt(a[0], a[1]);
      p.SetGeometry(&pt);
      ASSERT_EQ(l->CreateFeature(&p), OGRERR_NONE);
    }
    OGRFeature r(l->GetLayerDefn());
    r.SetField("Name", "road");
    OGRLineString ls;
    for (double x : {500005.5, 500030.5}) {
      const auto q = at(x, 4099970.5);
      ls.addPoint(q[0], q[1]);
    }
    r.SetGeometry(&ls);
    ASSERT_EQ(l->CreateFeature(&r), OGRERR_NONE);
    GDALClose(GDALDataset::ToHandle(ds));
  };
  GDALAllRegister();
  make("GPKG", "places.gpkg", &wgs, true, true);
  make("ESRI Shapefile", "places.shp", nullptr, false, false);
  for (const char* file : {"places.gpkg", "places.shp"}) {
    const std::string toml = std::string("name = \"v\"\n[terrain]\nraster = \"dem.tif\"\n[sph]\nh = 0.8\n[flood]\nplaces_file = \"") +
                             file + "\"\n[[places]]\nname = \"same\"\ncoords = \"map\"\npoint = [500020.5, 4099980.5]\n";
    const Model m = model_from(toml, {}, dir.str());
    const bool gpkg = std::string(file) == "places.gpkg";
    ASSERT_EQ(m.places.size(), gpkg ? 3u : 2u) << file;
    if (gpkg) {
      EXPECT_EQ(m.places[1].name, "gauge");
      EXPECT_EQ(m.places[1].kind, rivulet::PlaceKind::point);
      EXPECT_NEAR(m.places[1].points[0][0], m.places[0].points[0][0], 0.5) << file;
      EXPECT_NEAR(m.places[1].points[0][1], m.places[0].points[0][1], 0.5) << file;
    }
    const rivulet::PlaceSettings& road = m.places.back();
    EXPECT_EQ(road.name, "road");
    EXPECT_EQ(road.kind, rivulet::PlaceKind::line);
    ASSERT_EQ(road.points.size(), 2u);
    EXPECT_NEAR(road.points[1][0] - road.points[0][0], 25.0, 0.5) << file;
    // 10.0 m south of the gauge, in world metres as in map metres.
    EXPECT_NEAR(road.points[0][1], m.places[0].points[0][1] - 10.0, 0.5) << file;
  }
  // Not a vector file: the file named.
  std::ofstream(dir / "junk.gpkg") << "not a geopackage";
  try {
    model_from("name = \"v\"\n[terrain]\nraster = \"dem.tif\"\n[flood]\nplaces_file = \"junk.gpkg\"\n", {}, dir.str());
    ADD_FAILURE() << "junk accepted";
  } catch (const rivulet::UserError& e) {
    EXPECT_NE(std::string(e.what()).find("cannot open it as a vector file"), std::string::npos) << e.what();
  }
}

// Dams', hydrographs' and gauges' lines from a GeoPackage in WGS 84 on a UTM terrain:
// each lands where its UTM line belongs (within half a cell), a file of several lines
// needs line_feature, and a vertex off the terrain names the file and the feature.
TEST(VectorLines, DamHydrographAndGaugeLinesFromAGeoPackage) {
  TempDir dir("vector_lines");
  write_dem(dir / "dem.tif", 500000.0, 4100000.0);
  GDALAllRegister();
  OGRSpatialReference wgs;
  wgs.importFromEPSG(4326);
  auto make = [&](const std::string& file, const std::vector<std::pair<std::string, std::array<double, 4>>>& lines) {
    GDALDriver* d = GetGDALDriverManager()->GetDriverByName("GPKG");
    ASSERT_NE(d, nullptr);
    GDALDataset* ds = d->Create((dir / file).string().c_str(), 0, 0, 0, GDT_Unknown, nullptr);
    ASSERT_NE(ds, nullptr);
    OGRLayer* l = ds->CreateLayer("lines", &wgs, wkbLineString, nullptr);
    ASSERT_NE(l, nullptr);
    OGRFieldDefn n("name", OFTString);
    l->CreateField(&n);
    for (const auto& [name, xy] : lines) {
      OGRFeature f(l->GetLayerDefn());
      f.SetField("name", name.c_str());
      OGRLineString ls;
      for (int k = 0; k < 2; ++k) {
        const auto q = utm13_to_wgs84(xy[2 * k], xy[2 * k + 1]);
        ls.addPoint(q[0], q[1]);
      }
      f.SetGeometry(&ls);
      ASSERT_EQ(l->CreateFeature(&f), OGRERR_NONE);
    }
    GDALClose(GDALDataset::ToHandle(ds));
  };
  make("dam.gpkg", {{"wall", {500002.5, 4099975.5, 500030.5, 4099975.5}}});
  make("lines.gpkg", {{"inflow", {500010.5, 4099985.5, 500020.5, 4099985.5}},
                      {"section", {500005.5, 4099960.5, 500025.5, 4099960.5}}});
  make("off.gpkg", {{"far", {500010.5, 4099985.5, 600000.0, 4099985.5}}});
  const std::string base =
      "name = \"v\"\n[terrain]\nraster = \"dem.tif\"\n[sph]\nh = 0.8\n"
      "[[places]]\nname = \"ref\"\ncoords = \"map\"\nline = [[500002.5, 4099975.5], [500030.5, 4099975.5]]\n";
  const std::string hyd = "[[hydrographs]]\nline_file = \"lines.gpkg\"\nline_feature = \"inflow\"\ntable = [[0.0, 1.0], [1.0, 1.0]]\n";
  const std::string gauge = "[[gauges]]\nline_file = \"lines.gpkg\"\nline_feature = \"section\"\n";
  const Model m = model_from(base + "[[dams]]\nline_file = \"dam.gpkg\"\ncrest = 105.0\n" + hyd + gauge, {}, dir.str());
  ASSERT_EQ(m.dams.size(), 1u);
  ASSERT_EQ(m.dams[0].line.size(), 2u);
  const auto& ref = m.places[0].points;  // the same line given in the terrain's UTM metres
  for (int k = 0; k < 2; ++k) {
    EXPECT_NEAR(m.dams[0].line[k][0], ref[k][0], 0.5);
    EXPECT_NEAR(m.dams[0].line[k][1], ref[k][1], 0.5);
  }
  ASSERT_EQ(m.hydrographs.size(), 1u);
  ASSERT_EQ(m.hydrographs[0].where.size(), 2u);
  EXPECT_NEAR(m.hydrographs[0].where[1][0] - m.hydrographs[0].where[0][0], 10.0, 0.5);
  EXPECT_NEAR(m.hydrographs[0].where[0][1], ref[0][1] + 10.0, 0.5);
  ASSERT_EQ(m.gauges.size(), 1u);
  EXPECT_EQ(m.gauges[0].name, "section");  // the feature's name when the table gives none
  EXPECT_NEAR(m.gauges[0].points[0][1], ref[0][1] - 15.0, 0.5);
  EXPECT_NEAR(m.gauges[0].points[1][0] - m.gauges[0].points[0][0], 20.0, 0.5);
  auto refused = [&](const std::string& toml, const std::string& needle) {
    try {
      model_from(base + toml, {}, dir.str());
      ADD_FAILURE() << "accepted: " << toml;
    } catch (const std::exception& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  refused("[[gauges]]\nline_file = \"lines.gpkg\"\n", "line_feature = \"NAME\"");
  refused("[[gauges]]\nline_file = \"lines.gpkg\"\nline_feature = \"nope\"\n", "no line named 'nope'");
  refused("[[gauges]]\nline_file = \"dam.gpkg\"\nline = [[1.0, 1.0], [2.0, 2.0]]\n", "not both");
  refused("[[dams]]\nline_file = \"off.gpkg\"\ncrest = 105.0\n", "off.gpkg");
  refused("[[dams]]\nline_feature = \"wall\"\ncrest = 105.0\n", "line_file, which is not given");
}
