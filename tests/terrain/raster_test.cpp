// Tests of rivulet::load_raster and rivulet::raster_info on rasters written at run time.
#include <gdal_priv.h>
#include <gtest/gtest.h>
#include <ogr_spatialref.h>

#include <atomic>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "rivulet/terrain.h"
#include "test_support.h"

namespace fs = std::filesystem;
using rivulet::Heightfield;
using rivulet::NodataPolicy;
using rivulet::RasterSettings;
using rivulet::UserError;

namespace {

// The WGS 84 ellipsoid's metres per degree east and north at latitude lat (degrees):
// its parallel radius N cos(lat) and its meridional radius of curvature M.
constexpr double kPi = 3.14159265358979323846;
constexpr double kA = 6378137.0, kF = 1 / 298.257223563, kE2 = kF * (2 - kF);
double metres_per_degree_east(double lat) {
  const double s = std::sin(lat * kPi / 180);
  return kA / std::sqrt(1 - kE2 * s * s) * std::cos(lat * kPi / 180) * kPi / 180;
}
double metres_per_degree_north(double lat) {
  const double s = std::sin(lat * kPi / 180);
  return kA * (1 - kE2) / std::pow(1 - kE2 * s * s, 1.5) * kPi / 180;
}
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
const char* kTrinidad = "/usr/share/ncarg/data/cdf/trinidad.nc";

// Value of source pixel (c, r) in the synthetic rasters: distinct per pixel.
float wave(int c, int r) { return static_cast<float>(1 + 10 * c + 100 * r); }

std::vector<float> grid(int w, int h, float (*f)(int, int)) {
  std::vector<float> v(static_cast<size_t>(w) * h);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) v[static_cast<size_t>(r) * w + c] = f(c, r);
  return v;
}

struct Tiff {
  int w = 5, h = 4;
  std::array<double, 6> gt{500000, 30, 0, 4200000, 0, -30};
  int epsg = 32613;                       // 0: no SRS
  std::vector<std::vector<float>> bands;  // row-major, row 0 north
  std::optional<double> nodata;
  bool georef = true;  // false: no geotransform and no SRS
};

// Writes a Float32 GeoTIFF with GDAL itself.
void write_tiff(const std::string& path, const Tiff& t) {
  GDALAllRegister();
  GDALDriver* drv = GetGDALDriverManager()->GetDriverByName("GTiff");
  ASSERT_NE(drv, nullptr);
  GDALDataset* ds =
      drv->Create(path.c_str(), t.w, t.h, static_cast<int>(t.bands.size()), GDT_Float32, nullptr);
  ASSERT_NE(ds, nullptr);
  double gt[6];
  for (int k = 0; k < 6; ++k) gt[k] = t.gt[k];
  if (t.georef) {
    ASSERT_EQ(ds->SetGeoTransform(gt), CE_None);
  }
  if (t.georef && t.epsg) {
    OGRSpatialReference srs;
    ASSERT_EQ(srs.importFromEPSG(t.epsg), OGRERR_NONE);
    ASSERT_EQ(ds->SetSpatialRef(&srs), CE_None);
  }
  for (size_t b = 0; b < t.bands.size(); ++b) {
    GDALRasterBand* band = ds->GetRasterBand(static_cast<int>(b) + 1);
    if (t.nodata) band->SetNoDataValue(*t.nodata);
    std::vector<float> v = t.bands[b];
    ASSERT_EQ(
        band->RasterIO(GF_Write, 0, 0, t.w, t.h, v.data(), t.w, t.h, GDT_Float32, 0, 0, nullptr),
        CE_None);
  }
  GDALClose(GDALDataset::ToHandle(ds));
}

void write_text(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary);
  f << text;
}

// Reads one raw sample of band 1 with GDAL, independently of the loader.
double gdal_pixel(const std::string& path, int c, int r) {
  GDALAllRegister();
  GDALDataset* ds = GDALDataset::Open(path.c_str(), GDAL_OF_RASTER | GDAL_OF_READONLY);
  if (!ds) return std::numeric_limits<double>::quiet_NaN();
  double v = 0;
  if (ds->GetRasterBand(1)->RasterIO(GF_Read, c, r, 1, 1, &v, 1, 1, GDT_Float64, 0, 0, nullptr) !=
      CE_None)
    v = std::numeric_limits<double>::quiet_NaN();
  GDALClose(GDALDataset::ToHandle(ds));
  return v;
}

// Runs f, expecting a UserError; returns its message ("" when none was thrown).
template <class F>
std::string user_error(F&& f, std::string* where = nullptr) {
  try {
    f();
  } catch (const UserError& e) {
    if (where) *where = e.where();
    return e.what();
  }
  return "";
}

class RasterTest : public ::testing::Test {
 protected:
  std::string file(const std::string& name) const { return dir_.file(name); }

  // The 5 x 4 UTM zone 13N GeoTIFF of wave() values, 30 m cells.
  std::string utm_tiff(std::optional<double> nodata = std::nullopt, std::vector<float> band1 = {}) {
    Tiff t;
    t.bands.push_back(band1.empty() ? grid(t.w, t.h, wave) : band1);
    t.nodata = nodata;
    std::string p = file("utm.tif");
    write_tiff(p, t);
    return p;
  }

  // A 4 x 3 ESRI ASCII grid, 10 m cells, lower-left corner (1000, 2000), one nodata.
  std::string ascii_grid() {
    std::string p = file("grid.asc");
    write_text(p,
               "ncols 4\nnrows 3\nxllcorner 1000\nyllcorner 2000\ncellsize 10\n"
               "NODATA_value -9999\n"
               "1 2 3 4\n"
               "5 -9999 7 8\n"
               "9 10 11 12\n");
    return p;
  }

  rivulet::test::TempDir dir_{"raster_test"};
};

TEST_F(RasterTest, GeoTiffProjectedPlacesSamplesAndFlipsRowsNorth) {
  const std::string p = utm_tiff();
  RasterSettings s;
  s.path = p;
  const Heightfield hf = rivulet::load_raster(s);
  ASSERT_EQ(hf.nx(), 5);
  ASSERT_EQ(hf.ny(), 4);
  EXPECT_DOUBLE_EQ(hf.dx(), 30);
  EXPECT_DOUBLE_EQ(hf.dy(), 30);
  // South-west sample centre: left edge + half a cell, bottom edge + half a cell.
  EXPECT_DOUBLE_EQ(hf.map_x(hf.x0()), 500015);
  EXPECT_DOUBLE_EQ(hf.map_y(hf.y0()), 4200000 - 3.5 * 30);
  EXPECT_FALSE(hf.geographic);
  EXPECT_NE(hf.projection_wkt.find("UTM zone 13N"), std::string::npos);
  const std::array<double, 6> gt{500000, 30, 0, 4200000, 0, -30};
  EXPECT_EQ(hf.geotransform, gt);
  // Row j = 0 is the southern-most source row (GDAL row 3).
  EXPECT_EQ(hf.at(0, 0), wave(0, 3));
  EXPECT_EQ(hf.at(4, 3), wave(4, 0));
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 5; ++c) {
      EXPECT_EQ(hf.at(c, 3 - r), wave(c, r)) << c << "," << r;
      // World point of the pixel centre through the geotransform.
      const float x = static_cast<float>(hf.world_x(500000 + (c + 0.5) * 30));
      const float y = static_cast<float>(hf.world_y(4200000 - (r + 0.5) * 30));
      EXPECT_FLOAT_EQ(hf.height(x, y), wave(c, r)) << c << "," << r;
    }
  // North is up: moving north one cell goes one GDAL row up (value - 100).
  const float xe = static_cast<float>(hf.world_x(500045));
  EXPECT_FLOAT_EQ(hf.height(xe, static_cast<float>(hf.world_y(4199925))) -
                      hf.height(xe, static_cast<float>(hf.world_y(4199895))),
                  -100.f);
  // World coordinates are centred on the crop: 5 x 4 samples 30 m apart.
  EXPECT_DOUBLE_EQ(hf.x0(), -60);
  EXPECT_DOUBLE_EQ(hf.y0(), -45);
  EXPECT_DOUBLE_EQ(hf.x1(), 60);
  EXPECT_DOUBLE_EQ(hf.y1(), 45);
}

// Found fuzzing raster_info (fuzz/raster_fuzz.cpp): a sparse GeoTIFF of a few kB
// can declare a raster of billions of samples, all of which the height range's scan
// read (zeros, for minutes). Past raster_info_scan_limit samples it reads none.
TEST_F(RasterTest, RasterInfoDoesNotScanAHugeSparseRaster) {
  GDALAllRegister();
  const std::string p = file("sparse.tif");
  const char* const options[] = {"SPARSE_OK=TRUE", "TILED=YES", nullptr};
  GDALDataset* ds = GetGDALDriverManager()->GetDriverByName("GTiff")->Create(
      p.c_str(), 20000, 20000, 1, GDT_Float32, const_cast<char**>(options));
  ASSERT_NE(ds, nullptr);
  GDALClose(GDALDataset::ToHandle(ds));
  ASSERT_LT(fs::file_size(p), 100000u);  // 4e8 samples, none written
  ASSERT_GT(20000LL * 20000, rivulet::raster_info_scan_limit);
  const rivulet::RasterInfo info = rivulet::raster_info(p);
  EXPECT_EQ(info.width, 20000);
  EXPECT_EQ(info.height, 20000);
  EXPECT_FALSE(info.range_scanned);
  EXPECT_TRUE(std::isnan(info.min)) << info.min;  // the scan would find the zeros
  EXPECT_TRUE(std::isnan(info.max)) << info.max;
  EXPECT_EQ(info.nodata_count, 0);
  EXPECT_EQ(info.nan_count, 0);
}

TEST_F(RasterTest, RasterInfoOnGeoTiff) {
  Tiff t;
  std::vector<float> b1 = grid(t.w, t.h, wave);
  b1[3 * 5 + 4] = -9999;  // the largest value becomes nodata
  t.bands = {b1, grid(t.w, t.h, wave)};
  t.nodata = -9999;
  const std::string p = file("info.tif");
  write_tiff(p, t);
  const rivulet::RasterInfo info = rivulet::raster_info(p);
  EXPECT_EQ(info.driver, "GTiff");
  EXPECT_EQ(info.width, 5);
  EXPECT_EQ(info.height, 4);
  EXPECT_EQ(info.bands, 2);
  EXPECT_DOUBLE_EQ(info.cell_x_m, 30);
  EXPECT_DOUBLE_EQ(info.cell_y_m, 30);
  EXPECT_NE(info.projection.find("UTM zone 13N"), std::string::npos) << info.projection;
  EXPECT_FALSE(info.geographic);
  const std::array<double, 6> gt{500000, 30, 0, 4200000, 0, -30};
  EXPECT_EQ(info.geotransform, gt);
  EXPECT_DOUBLE_EQ(info.min, wave(0, 0));
  EXPECT_DOUBLE_EQ(info.max, wave(3, 3));
  EXPECT_TRUE(info.has_nodata);
  EXPECT_DOUBLE_EQ(info.nodata_value, -9999);
  EXPECT_EQ(info.nodata_count, 1);
  EXPECT_EQ(info.nan_count, 0);
}

TEST_F(RasterTest, BandSelectionIsOneBased) {
  Tiff t;
  t.bands = {grid(t.w, t.h, wave), grid(t.w, t.h, [](int c, int r) { return -wave(c, r); })};
  const std::string p = file("bands.tif");
  write_tiff(p, t);
  RasterSettings s;
  s.path = p;
  s.band = 2;
  const Heightfield hf = rivulet::load_raster(s);
  EXPECT_EQ(hf.at(1, 3), -wave(1, 0));
  for (int band : {0, 3}) {
    s.band = band;
    const std::string m = user_error([&] { rivulet::load_raster(s); });
    EXPECT_NE(m.find(p), std::string::npos) << m;
    EXPECT_NE(m.find("band " + std::to_string(band)), std::string::npos) << m;
  }
}

TEST_F(RasterTest, AsciiGridNodataWallPolicy) {
  RasterSettings s;
  s.path = ascii_grid();
  s.nodata = NodataPolicy::wall;
  s.wall_height = 50;
  const Heightfield hf = rivulet::load_raster(s);
  ASSERT_EQ(hf.nx(), 4);
  ASSERT_EQ(hf.ny(), 3);
  EXPECT_DOUBLE_EQ(hf.dx(), 10);
  EXPECT_DOUBLE_EQ(hf.map_x(hf.x0()), 1005);
  EXPECT_DOUBLE_EQ(hf.map_y(hf.y0()), 2005);
  EXPECT_EQ(hf.at(0, 0), 9);   // south-west: last text row, first column
  EXPECT_EQ(hf.at(3, 2), 4);   // north-east: first text row, last column
  EXPECT_EQ(hf.at(1, 1), 62);  // nodata: highest valid (12) + 50
  EXPECT_EQ(hf.max_height(), 62);
  EXPECT_EQ(hf.min_height(), 1);
}

TEST_F(RasterTest, AsciiGridNodataHolePolicy) {
  RasterSettings s;
  s.path = ascii_grid();
  s.nodata = NodataPolicy::hole;
  const Heightfield hf = rivulet::load_raster(s);
  EXPECT_EQ(hf.at(1, 1), hf.hole_height());
  EXPECT_LE(hf.hole_height(), hf.min_height() - 100);
  EXPECT_EQ(hf.max_height(), 12);
  EXPECT_EQ(hf.min_height(), 1);
  EXPECT_EQ(hf.at(2, 1), 7);

  const rivulet::RasterInfo info = rivulet::raster_info(s.path);
  EXPECT_EQ(info.driver, "AAIGrid");
  EXPECT_EQ(info.projection, "none");
  EXPECT_FALSE(info.geographic);
  EXPECT_EQ(info.nodata_count, 1);
  EXPECT_DOUBLE_EQ(info.min, 1);
  EXPECT_DOUBLE_EQ(info.max, 12);
}

TEST_F(RasterTest, GeographicEpsg4326CellSizeInMetres) {
  Tiff t;
  t.w = 11;
  t.h = 9;
  t.gt = {-105, 0.001, 0, 40, 0, -0.001};
  t.epsg = 4326;
  t.bands = {grid(t.w, t.h, wave)};
  const std::string p = file("geo.tif");
  write_tiff(p, t);
  RasterSettings s;
  s.path = p;
  const Heightfield hf = rivulet::load_raster(s);
  EXPECT_TRUE(hf.geographic);
  const double lat0 = 40 - 4.5 * 0.001;
  const double dx = 0.001 * metres_per_degree_east(lat0);
  const double dy = 0.001 * metres_per_degree_north(lat0);
  EXPECT_NEAR(hf.dx(), dx, 1e-6);
  EXPECT_NEAR(hf.dy(), dy, 1e-6);
  // On the ellipsoid at 40 degrees north a degree is about 85.40 km east and 111.03 km
  // north (a sphere of the mean radius would give 85.19 and 111.19).
  EXPECT_NEAR(hf.dx(), 85.40, 0.02);
  EXPECT_NEAR(hf.dy(), 111.03, 0.02);
  // Centred on the raster centre.
  EXPECT_NEAR(hf.x0(), -5 * hf.dx(), 1e-6);
  EXPECT_NEAR(hf.y0(), -4 * hf.dy(), 1e-6);
  EXPECT_EQ(hf.at(0, 0), wave(0, 8));

  const rivulet::RasterInfo info = rivulet::raster_info(p);
  EXPECT_TRUE(info.geographic);
  EXPECT_NEAR(info.cell_x_m, dx, 1e-6);
  EXPECT_NEAR(info.cell_y_m, dy, 1e-6);
  EXPECT_NE(info.projection.find("WGS 84"), std::string::npos) << info.projection;
}

TEST_F(RasterTest, GeographicByGeotransformWithoutSrs) {
  const std::string p = file("deg.asc");
  write_text(p,
             "ncols 3\nnrows 3\nxllcorner -105.5\nyllcorner 37.25\ncellsize 0.01\n"
             "1 2 3\n4 5 6\n7 8 9\n");
  const rivulet::RasterInfo info = rivulet::raster_info(p);
  EXPECT_TRUE(info.geographic);
  EXPECT_EQ(info.projection, "none (geographic by its geotransform)");
  RasterSettings s;
  s.path = p;
  const Heightfield hf = rivulet::load_raster(s);
  EXPECT_TRUE(hf.geographic);
  const double lat0 = 37.25 + 0.015;
  EXPECT_NEAR(hf.dx(), 0.01 * metres_per_degree_east(lat0), 1e-6);
  EXPECT_NEAR(hf.dy(), 0.01 * metres_per_degree_north(lat0), 1e-6);
  EXPECT_NEAR(hf.x0(), -hf.dx(), 1e-6);
  EXPECT_EQ(hf.at(0, 0), 7);
}

TEST_F(RasterTest, CropWindowAndStride) {
  Tiff t;
  t.w = 20;
  t.h = 15;
  t.gt = {600000, 10, 0, 4100000, 0, -10};
  t.bands = {grid(t.w, t.h, [](int c, int r) { return static_cast<float>(c + 100 * r); })};
  const std::string p = file("big.tif");
  write_tiff(p, t);
  RasterSettings s;
  s.path = p;
  s.crop = {3, 2, 9, 7};
  s.stride = 2;
  Heightfield hf = rivulet::load_raster(s);
  ASSERT_EQ(hf.nx(), 5);
  ASSERT_EQ(hf.ny(), 4);
  EXPECT_DOUBLE_EQ(hf.dx(), 20);
  EXPECT_DOUBLE_EQ(hf.dy(), 20);
  EXPECT_DOUBLE_EQ(hf.map_x(hf.x0()), 600000 + 3.5 * 10);
  EXPECT_DOUBLE_EQ(hf.map_y(hf.y0()), 4100000 - (2 + 6 + 0.5) * 10);
  const std::array<double, 6> gt{600030, 10, 0, 4099980, 0, -10};
  EXPECT_EQ(hf.geotransform, gt);
  for (int j = 0; j < 4; ++j)
    for (int i = 0; i < 5; ++i)
      EXPECT_EQ(hf.at(i, j), static_cast<float>((3 + 2 * i) + 100 * (2 + 2 * (3 - j))))
          << i << "," << j;

  // A stride that does not divide the window keeps 0, 3, 6 (of 8) and 0, 3 (of 5).
  s.crop = {0, 0, 8, 5};
  s.stride = 3;
  hf = rivulet::load_raster(s);
  ASSERT_EQ(hf.nx(), 3);
  ASSERT_EQ(hf.ny(), 2);
  EXPECT_EQ(hf.at(2, 0), static_cast<float>(6 + 100 * 3));
  EXPECT_EQ(hf.at(1, 1), static_cast<float>(3 + 100 * 0));
}

TEST_F(RasterTest, HeightScaleMultipliesHeightsAndWall) {
  std::vector<float> v = grid(5, 4, wave);
  v[0] = -9999;  // north-west corner
  RasterSettings s;
  s.path = utm_tiff(-9999, v);
  s.height_scale = 0.3048;
  s.wall_height = 10;
  const Heightfield hf = rivulet::load_raster(s);
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 5; ++c) {
      if (c == 0 && r == 0) continue;
      EXPECT_NEAR(hf.at(c, 3 - r), wave(c, r) * 0.3048, 1e-3) << c << "," << r;
    }
  EXPECT_NEAR(hf.at(0, 3), wave(4, 3) * 0.3048 + 10, 1e-3);
}

// A NaN height the band does not declare as nodata is nodata all the same (the
// policy's wall or hole), with a warning that counts them and names the first.
TEST_F(RasterTest, NaNWithoutNodataBecomesNodataWithAWarning) {
  std::vector<float> v = grid(5, 4, wave);
  v[1 * 5 + 2] = kNaN;
  v[3 * 5 + 4] = kNaN;
  RasterSettings s;
  s.path = utm_tiff(std::nullopt, v);
  s.nodata = NodataPolicy::hole;
  testing::internal::CaptureStderr();
  const Heightfield hf = rivulet::load_raster(s);
  const std::string warning = testing::internal::GetCapturedStderr();
  EXPECT_NE(warning.find(s.path + ": 2 NaN height(s) (first at column 2, row 1)"), std::string::npos) << warning;
  EXPECT_NE(warning.find("terrain.nodata = \"hole\""), std::string::npos) << warning;
  EXPECT_EQ(hf.at(2, 2), hf.hole_height());  // row 1 of 4, north up
  EXPECT_EQ(hf.at(4, 0), hf.hole_height());
  EXPECT_EQ(hf.at(3, 2), wave(3, 1));

  const rivulet::RasterInfo info = rivulet::raster_info(s.path);
  EXPECT_EQ(info.nan_count, 2);
  EXPECT_EQ(info.nodata_count, 0);
}

TEST_F(RasterTest, NaNBesideNumericNodataIsNodataToo) {
  std::vector<float> v = grid(5, 4, wave);
  v[0] = -9999;
  v[2 * 5 + 3] = kNaN;
  RasterSettings s;
  s.path = utm_tiff(-9999, v);
  s.wall_height = 5;
  testing::internal::CaptureStderr();
  const Heightfield hf = rivulet::load_raster(s);
  const std::string warning = testing::internal::GetCapturedStderr();
  EXPECT_NE(warning.find("1 NaN height(s) (first at column 3, row 2)"), std::string::npos) << warning;
  EXPECT_EQ(hf.at(3, 1), hf.at(0, 3));  // both walls
  EXPECT_GT(hf.at(3, 1), wave(3, 1) + 4);
}

// Only NaN and declared nodata: nothing to stand on.
TEST_F(RasterTest, AllNaNIsAnError) {
  RasterSettings s;
  s.path = utm_tiff(std::nullopt, std::vector<float>(20, kNaN));
  testing::internal::CaptureStderr();
  const std::string m = user_error([&] { rivulet::load_raster(s); });
  testing::internal::GetCapturedStderr();
  EXPECT_NE(m.find("is nodata (none declared, or NaN)"), std::string::npos) << m;
}

TEST_F(RasterTest, NaNNodataMarksNaNSamples) {
  std::vector<float> v = grid(5, 4, wave);
  v[1 * 5 + 2] = kNaN;
  RasterSettings s;
  s.path = utm_tiff(std::numeric_limits<double>::quiet_NaN(), v);
  s.nodata = NodataPolicy::hole;
  Heightfield hf = rivulet::load_raster(s);
  EXPECT_EQ(hf.at(2, 2), hf.hole_height());
  EXPECT_EQ(hf.at(3, 2), wave(3, 1));
  s.nodata = NodataPolicy::wall;
  s.wall_height = 5;
  hf = rivulet::load_raster(s);
  EXPECT_EQ(hf.at(2, 2), wave(4, 3) + 5);
}

TEST_F(RasterTest, AllNodataIsAnError) {
  RasterSettings s;
  s.path = utm_tiff(-9999, std::vector<float>(20, -9999.f));
  const std::string m = user_error([&] { rivulet::load_raster(s); });
  EXPECT_NE(m.find(s.path), std::string::npos) << m;
  EXPECT_NE(m.find("nodata"), std::string::npos) << m;
}

TEST_F(RasterTest, MissingFileNamesThePath) {
  RasterSettings s;
  s.path = file("no_such_raster.tif");
  std::string where;
  std::string m = user_error([&] { rivulet::load_raster(s); }, &where);
  EXPECT_EQ(where, s.path);
  EXPECT_NE(m.find(s.path), std::string::npos) << m;
  m = user_error([&] { rivulet::raster_info(s.path); });
  EXPECT_NE(m.find(s.path), std::string::npos) << m;
}

TEST_F(RasterTest, TextFileIsNotARaster) {
  RasterSettings s;
  s.path = file("notes.txt");
  write_text(s.path, "These are field notes, not a raster.\nNothing to see here.\n");
  std::string m = user_error([&] { rivulet::load_raster(s); });
  EXPECT_NE(m.find(s.path), std::string::npos) << m;
  EXPECT_NE(m.find("raster"), std::string::npos) << m;
  m = user_error([&] { rivulet::raster_info(s.path); });
  EXPECT_NE(m.find(s.path), std::string::npos) << m;
}

TEST_F(RasterTest, CropOutOfRangeNamesCropAndSize) {
  RasterSettings s;
  s.path = utm_tiff();
  for (std::array<int, 4> crop : {std::array<int, 4>{3, 0, 5, 4}, std::array<int, 4>{-1, 0, 3, 3},
                                  std::array<int, 4>{0, 2, 3, 3}}) {
    s.crop = crop;
    const std::string m = user_error([&] { rivulet::load_raster(s); });
    EXPECT_NE(m.find(s.path), std::string::npos) << m;
    EXPECT_NE(m.find("crop (col " + std::to_string(crop[0])), std::string::npos) << m;
    EXPECT_NE(m.find("5 x 4"), std::string::npos) << m;
  }
}

TEST_F(RasterTest, BadSettingsAreErrors) {
  RasterSettings s;
  s.path = utm_tiff();
  s.stride = 0;
  EXPECT_NE(user_error([&] { rivulet::load_raster(s); }).find("stride"), std::string::npos);
  s.stride = 3;  // 5 x 4 pixels -> 2 x 2 samples: still fine
  EXPECT_EQ(rivulet::load_raster(s).nx(), 2);
  s.stride = 4;  // 2 x 1 samples
  EXPECT_NE(user_error([&] { rivulet::load_raster(s); }).find("2 x 2"), std::string::npos);
  s.stride = 1;
  s.height_scale = 0;
  EXPECT_NE(user_error([&] { rivulet::load_raster(s); }).find("height_scale"), std::string::npos);
}

TEST_F(RasterTest, RotatedGeotransformIsAnError) {
  Tiff t;
  t.gt = {500000, 30, 2, 4200000, 0, -30};
  t.bands = {grid(t.w, t.h, wave)};
  RasterSettings s;
  s.path = file("rotated.tif");
  write_tiff(s.path, t);
  const std::string m = user_error([&] { rivulet::load_raster(s); });
  EXPECT_NE(m.find(s.path), std::string::npos) << m;
  EXPECT_NE(m.find("rotated"), std::string::npos) << m;
}

TEST_F(RasterTest, SouthUpRasterKeepsRowOrder) {
  Tiff t;
  t.gt = {0, 10, 0, 1000, 0, 10};  // row 0 is the southern edge
  t.epsg = 0;
  t.bands = {grid(t.w, t.h, wave)};
  RasterSettings s;
  s.path = file("southup.tif");
  write_tiff(s.path, t);
  const Heightfield hf = rivulet::load_raster(s);
  EXPECT_FALSE(hf.geographic);
  EXPECT_DOUBLE_EQ(hf.map_x(hf.x0()), 5);
  EXPECT_DOUBLE_EQ(hf.map_y(hf.y0()), 1005);
  EXPECT_DOUBLE_EQ(hf.dy(), 10);
  EXPECT_EQ(hf.at(0, 0), wave(0, 0));
  EXPECT_EQ(hf.at(4, 3), wave(4, 3));
}

TEST_F(RasterTest, NoGeotransformMeansMetreCellsNorthUp) {
  Tiff t;
  t.georef = false;
  t.bands = {grid(t.w, t.h, wave)};
  RasterSettings s;
  s.path = file("plain.tif");
  write_tiff(s.path, t);
  const Heightfield hf = rivulet::load_raster(s);
  EXPECT_FALSE(hf.geographic);
  EXPECT_DOUBLE_EQ(hf.dx(), 1);
  EXPECT_DOUBLE_EQ(hf.dy(), 1);
  EXPECT_DOUBLE_EQ(hf.map_x(hf.x0()), 0.5);
  EXPECT_DOUBLE_EQ(hf.map_y(hf.y0()), 0.5);
  EXPECT_EQ(hf.at(0, 0), wave(0, 3));
  EXPECT_EQ(rivulet::raster_info(s.path).projection, "none");
}

TEST_F(RasterTest, SrtmHgtTile) {
  // 1201 x 1201 big-endian int16, row 0 north; one void (-32768).
  const int n = 1201;
  auto h = [](int c, int r) { return static_cast<int16_t>(1000 + (7 * c + 13 * r) % 2000); };
  const std::string p = file("N37W106.hgt");
  {
    std::vector<unsigned char> bytes(static_cast<size_t>(n) * n * 2);
    for (int r = 0; r < n; ++r)
      for (int c = 0; c < n; ++c) {
        int16_t v = (c == 600 && r == 300) ? int16_t(-32768) : h(c, r);
        const uint16_t u = static_cast<uint16_t>(v);
        const size_t k = (static_cast<size_t>(r) * n + c) * 2;
        bytes[k] = static_cast<unsigned char>(u >> 8);
        bytes[k + 1] = static_cast<unsigned char>(u & 0xff);
      }
    std::ofstream f(p, std::ios::binary);
    f.write(reinterpret_cast<const char*>(bytes.data()),
            static_cast<std::streamsize>(bytes.size()));
  }
  const rivulet::RasterInfo info = rivulet::raster_info(p);
  EXPECT_EQ(info.driver, "SRTMHGT");
  EXPECT_EQ(info.width, n);
  EXPECT_TRUE(info.geographic);
  EXPECT_EQ(info.nodata_count, 1);
  EXPECT_DOUBLE_EQ(info.nodata_value, -32768);

  RasterSettings s;
  s.path = p;
  s.wall_height = 1;
  const Heightfield hf = rivulet::load_raster(s);
  ASSERT_EQ(hf.nx(), n);
  ASSERT_EQ(hf.ny(), n);
  EXPECT_TRUE(hf.geographic);
  // 3 arc-seconds about latitude 37.5.
  EXPECT_NEAR(hf.dx(), metres_per_degree_east(37.5) / 1200, 1e-3);
  EXPECT_NEAR(hf.dy(), metres_per_degree_north(37.5) / 1200, 1e-3);
  EXPECT_NEAR(hf.x0(), -600 * hf.dx(), 1e-3);
  for (auto [c, r] : {std::pair{0, 0}, std::pair{1200, 0}, std::pair{17, 1100}, std::pair{900, 5}})
    EXPECT_EQ(hf.at(c, n - 1 - r), h(c, r)) << c << "," << r;
  EXPECT_EQ(hf.at(600, n - 1 - 300), 2999 + 1);
}

// A raster too large for memory is refused before a sample is read, naming the
// file, how much it would take and what to change: a sparse GeoTIFF of 200,000 x
// 200,000 samples (a few MB on disk) asked for 320 GB and ended in bad_alloc. Its
// crop loads.
TEST_F(RasterTest, HugeRasterIsRefusedBeforeReading) {
  GDALAllRegister();
  const std::string p = file("huge.tif");
  char sparse[] = "SPARSE_OK=TRUE", tiled[] = "TILED=YES", big[] = "BIGTIFF=YES";
  char* opts[] = {sparse, tiled, big, nullptr};
  GDALDataset* ds = GetGDALDriverManager()->GetDriverByName("GTiff")->Create(p.c_str(), 200000, 200000, 1,
                                                                             GDT_Float32, opts);
  ASSERT_NE(ds, nullptr);
  double gt[6] = {500000, 30, 0, 4200000, 0, -30};
  ds->SetGeoTransform(gt);
  GDALClose(GDALDataset::ToHandle(ds));
  ASSERT_LT(std::filesystem::file_size(p), 50u << 20);
  RasterSettings s;
  s.path = p;
  try {
    rivulet::load_raster(s);
    FAIL() << "a 200,000 x 200,000 raster was read";
  } catch (const rivulet::UserError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("huge.tif"), std::string::npos) << m;
    EXPECT_NE(m.find("200000 x 200000 samples"), std::string::npos) << m;
    EXPECT_NE(m.find("terrain.crop"), std::string::npos) << m;
  }
  s.crop = {1000, 1000, 50, 40};
  const Heightfield hf = rivulet::load_raster(s);
  EXPECT_EQ(hf.nx(), 50);
  EXPECT_EQ(hf.ny(), 40);
}

TEST_F(RasterTest, ConcurrentLoadsAgree) {
  const std::string p = ascii_grid();
  std::vector<float> sums(4, 0);
  std::vector<std::thread> th;
  for (int k = 0; k < 4; ++k)
    th.emplace_back([&, k] {
      RasterSettings s;
      s.path = p;
      const Heightfield hf = rivulet::load_raster(s);
      for (float v : hf.heights()) sums[k] += v;
    });
  for (auto& t : th) t.join();
  for (float v : sums) EXPECT_EQ(v, 1 + 2 + 3 + 4 + 5 + 62 + 7 + 8 + 9 + 10 + 11 + 12);
}

TEST(RasterTrinidad, InfoReportsGeographicDegrees) {
  if (!fs::exists(kTrinidad)) GTEST_SKIP() << kTrinidad << " is not installed";
  const rivulet::RasterInfo info = rivulet::raster_info(kTrinidad);
  EXPECT_EQ(info.driver, "netCDF");
  EXPECT_EQ(info.width, 2401);
  EXPECT_EQ(info.height, 1201);
  EXPECT_TRUE(info.geographic);
  EXPECT_NEAR(info.cell_x_m, 73.6, 1.0);
  EXPECT_NEAR(info.cell_y_m, 92.7, 0.5);
  EXPECT_TRUE(info.has_nodata);
  EXPECT_DOUBLE_EQ(info.nodata_value, -999);
  // Southern Colorado / northern New Mexico in feet.
  EXPECT_GT(info.min, 3000);
  EXPECT_LT(info.max, 14500);
  EXPECT_GT(info.max, 12000);
}

TEST(RasterTrinidad, CropLoadsFeetAsMetres) {
  if (!fs::exists(kTrinidad)) GTEST_SKIP() << kTrinidad << " is not installed";
  RasterSettings s;
  s.path = kTrinidad;
  s.crop = {1200, 600, 120, 100};
  s.height_scale = 0.3048;
  const Heightfield hf = rivulet::load_raster(s);
  ASSERT_EQ(hf.nx(), 120);
  ASSERT_EQ(hf.ny(), 100);
  EXPECT_TRUE(hf.geographic);
  EXPECT_NEAR(hf.dx(), 73.6, 1.0);
  EXPECT_NEAR(hf.dy(), 92.7, 0.5);
  EXPECT_NEAR(hf.x0() + hf.x1(), 0, 1e-6);
  EXPECT_NEAR(hf.y0() + hf.y1(), 0, 1e-6);
  for (auto [c, r] : {std::pair{0, 0}, std::pair{119, 0}, std::pair{0, 99}, std::pair{57, 31}}) {
    const double raw = gdal_pixel(kTrinidad, 1200 + c, 600 + r);
    EXPECT_NEAR(hf.at(c, 99 - r), raw * 0.3048, 1e-3) << c << "," << r;
  }
  EXPECT_GT(hf.min_height(), 900);
  EXPECT_LT(hf.max_height(), 4400);
}

}  // namespace

// A raster without a coordinate system takes terrain.crs; one whose geotransform is in
// degrees is taken as WGS 84 with a warning; one with its own is not overridden.
TEST_F(RasterTest, CoordinateSystemsGivenAssumedAndRefused) {
  auto is_epsg = [](const std::string& wkt, int code) {
    OGRSpatialReference a, b;
    if (a.importFromWkt(wkt.c_str()) != OGRERR_NONE) return false;
    b.importFromEPSG(code);
    return static_cast<bool>(a.IsSame(&b));
  };
  // Projected coordinates in an ESRI ASCII grid without a .prj: no CRS, none assumed.
  const std::string p = file("utm.asc");
  write_text(p, "ncols 3\nnrows 3\nxllcorner 500000\nyllcorner 4100000\ncellsize 30\n1 2 3\n4 5 6\n7 8 9\n");
  RasterSettings s;
  s.path = p;
  static std::vector<std::string> warnings;
  warnings.clear();
  rivulet::set_warning_handler([](const std::string& w) { warnings.push_back(w); });
  EXPECT_TRUE(rivulet::load_raster(s).projection_wkt.empty());
  EXPECT_TRUE(warnings.empty());
  s.crs = "EPSG:32613";
  EXPECT_TRUE(is_epsg(rivulet::load_raster(s).projection_wkt, 32613));
  s.crs = "+proj=utm +zone=13 +datum=WGS84 +units=m +no_defs";  // a PROJ string
  EXPECT_TRUE(is_epsg(rivulet::load_raster(s).projection_wkt, 32613));
  // Degrees without a CRS: WGS 84, said so.
  const std::string d = file("deg.asc");
  write_text(d, "ncols 3\nnrows 3\nxllcorner -105.5\nyllcorner 37.25\ncellsize 0.01\n1 2 3\n4 5 6\n7 8 9\n");
  RasterSettings g;
  g.path = d;
  EXPECT_TRUE(is_epsg(rivulet::load_raster(g).projection_wkt, 4326));
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_NE(warnings[0].find("EPSG:4326"), std::string::npos) << warnings[0];
  EXPECT_NE(warnings[0].find("terrain.crs"), std::string::npos) << warnings[0];
  g.crs = "EPSG:4269";  // NAD83, declared: no warning
  EXPECT_TRUE(is_epsg(rivulet::load_raster(g).projection_wkt, 4269));
  EXPECT_EQ(warnings.size(), 1u);
  rivulet::set_warning_handler(nullptr);
  // A GeoTIFF with its own CRS: the same is accepted, another refused.
  RasterSettings u;
  u.path = utm_tiff();
  u.crs = "EPSG:32613";
  EXPECT_TRUE(is_epsg(rivulet::load_raster(u).projection_wkt, 32613));
  u.crs = "EPSG:32614";
  const std::string e = user_error([&] { rivulet::load_raster(u); });
  EXPECT_NE(e.find("has its own coordinate system"), std::string::npos) << e;
  std::string wkt, why;
  EXPECT_FALSE(rivulet::crs_to_wkt("EPSG:999999999", wkt, why));
  EXPECT_FALSE(why.empty());
  EXPECT_FALSE(rivulet::crs_to_wkt("not a crs", wkt, why));
}
