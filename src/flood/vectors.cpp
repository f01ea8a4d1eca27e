// The flood answers as vector layers through OGR: flood/flood.gpkg (the maximum
// extent, the arrival isochrones and the places with their answers) and GeoJSON
// beside it for the web (RFC 7946: WGS 84 longitude and latitude).
#include <cpl_conv.h>
#include <gdal_alg.h>
#include <gdal_priv.h>
#include <ogr_spatialref.h>
#include <ogrsf_frmts.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <functional>
#include <memory>

#include "core/gdal_support.h"
#include "rivulet/flood.h"

namespace rivulet {

namespace {

using detail::DatasetPtr;

// An in-memory Int32 raster of the terrain's grid, north row first as in the GeoTIFFs,
// holding class(value) for each sample (0: none).
DatasetPtr class_raster(const Heightfield& t, const std::vector<float>& values, const std::function<int(float)>& cls) {
  GDALDriver* mem = GetGDALDriverManager()->GetDriverByName("MEM");
  if (!mem) throw UserError("flood/flood.gpkg", "this GDAL build lacks the MEM driver");
  const int nx = t.nx(), ny = t.ny();
  DatasetPtr ds(mem->Create("", nx, ny, 1, GDT_Int32, nullptr));
  const auto gt = t.grid_geotransform();
  double g[6] = {gt[0], gt[1], gt[2], gt[3], gt[4], gt[5]};
  ds->SetGeoTransform(g);
  const bool flip_rows = gt[5] < 0, flip_cols = gt[1] < 0;
  std::vector<int32_t> px(static_cast<size_t>(nx) * ny);
  for (int r = 0; r < ny; ++r)
    for (int c = 0; c < nx; ++c) {
      const int j = flip_rows ? ny - 1 - r : r, i = flip_cols ? nx - 1 - c : c;
      px[static_cast<size_t>(r) * nx + c] = cls(values[static_cast<size_t>(j) * nx + i]);
    }
  if (ds->GetRasterBand(1)->RasterIO(GF_Write, 0, 0, nx, ny, px.data(), nx, ny, GDT_Int32, 0, 0, nullptr) != CE_None)
    throw UserError("flood/flood.gpkg", "cannot fill the in-memory raster" + detail::gdal_suffix());
  return ds;
}

// Polygons of the samples of each non-zero class into `layer` (the class in field 0);
// the band is its own mask, so class 0 gives none.
void polygonize(GDALDataset& ds, OGRLayer* layer, const std::string& path) {
  GDALRasterBand* b = ds.GetRasterBand(1);
  if (GDALPolygonize(b, b, layer, 0, nullptr, nullptr, nullptr) != CE_None)
    throw UserError(path, "cannot trace the polygons" + detail::gdal_suffix());
}

// One layer of places (points, lines and polygons) with their answers.
void place_layer(GDALDataset& ds, OGRSpatialReference* srs, const Heightfield& t, const Model& m,
                 const std::vector<PlaceAnswer>& answers, const std::string& path, char** options) {
  OGRLayer* l = ds.CreateLayer("places", srs, wkbUnknown, options);
  if (!l) throw UserError(path, "cannot create the layer 'places'" + detail::gdal_suffix());
  for (const char* f : {"name", "kind"}) {
    OGRFieldDefn d(f, OFTString);
    if (l->CreateField(&d) != OGRERR_NONE) throw UserError(path, "cannot add a field" + detail::gdal_suffix());
  }
  {
    OGRFieldDefn d("reached", OFTInteger);
    d.SetSubType(OFSTBoolean);
    if (l->CreateField(&d) != OGRERR_NONE) throw UserError(path, "cannot add a field" + detail::gdal_suffix());
  }
  for (const char* f : {"first_arrival_s", "max_depth_m", "wet_fraction", "wet_duration_s"}) {
    OGRFieldDefn d(f, OFTReal);
    if (l->CreateField(&d) != OGRERR_NONE) throw UserError(path, "cannot add a field" + detail::gdal_suffix());
  }
  for (size_t k = 0; k < answers.size() && k < m.places.size(); ++k) {
    const PlaceAnswer& a = answers[k];
    const PlaceSettings& p = m.places[k];
    OGRFeature f(l->GetLayerDefn());
    f.SetField("name", a.name.c_str());
    f.SetField("kind", a.kind == PlaceKind::point ? "point" : a.kind == PlaceKind::line ? "line" : "polygon");
    f.SetField("reached", a.reached ? 1 : 0);
    if (a.reached) f.SetField("first_arrival_s", a.first_arrival_s);
    else f.SetFieldNull(f.GetFieldIndex("first_arrival_s"));
    f.SetField("max_depth_m", a.max_depth_m);
    f.SetField("wet_fraction", a.wet_fraction);
    f.SetField("wet_duration_s", a.wet_duration_s);
    auto map = [&](const Point2& q) { return std::array<double, 2>{t.map_x(q[0]), t.map_y(q[1])}; };
    if (p.kind == PlaceKind::point) {
      const auto q = map(p.points[0]);
      OGRPoint g(q[0], q[1]);
      f.SetGeometry(&g);
    } else if (p.kind == PlaceKind::line) {
      OGRLineString g;
      for (const Point2& v : p.points) {
        const auto q = map(v);
        g.addPoint(q[0], q[1]);
      }
      f.SetGeometry(&g);
    } else {
      OGRLinearRing r;
      for (const Point2& v : p.points) {
        const auto q = map(v);
        r.addPoint(q[0], q[1]);
      }
      OGRPolygon g;
      g.addRing(&r);
      f.SetGeometry(&g);
    }
    if (l->CreateFeature(&f) != OGRERR_NONE) throw UserError(path, "cannot write place '" + a.name + "'" + detail::gdal_suffix());
  }
}

// Creates `path` through `driver` under a temporary name, fills it, renames it into place.
void write_vector_file(const std::string& path, const char* driver, const std::function<void(GDALDataset&)>& fill) {
  GDALDriver* drv = GetGDALDriverManager()->GetDriverByName(driver);
  if (!drv) throw UserError(path, std::string("this GDAL build lacks the ") + driver + " driver");
  const std::filesystem::path p(path);
  const std::string tmp = (p.parent_path() / ("tmp" + std::to_string(::getpid()) + "_" + p.filename().string())).string();
  std::error_code ec;
  std::filesystem::remove(tmp, ec);
  DatasetPtr ds(drv->Create(tmp.c_str(), 0, 0, 0, GDT_Unknown, nullptr));
  if (!ds) throw UserError(path, "cannot create the file" + detail::gdal_suffix());
  try {
    fill(*ds);
  } catch (...) {
    ds.reset();
    std::filesystem::remove(tmp, ec);
    throw;
  }
  ds.reset();
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    throw UserError(path, "cannot move the file into place: " + ec.message());
  }
}

}  // namespace

std::vector<double> isochrone_times(double duration) {
  // At most eight report times over the run, at a round step (1, 2, 2.5 or 5 times a
  // power of ten).
  const double raw = std::max(duration, 1e-6) / 8;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  double step = 10 * p;
  for (double f : {1.0, 2.0, 2.5, 5.0})
    if (raw <= f * p * (1 + 1e-12)) {
      step = f * p;
      break;
    }
  std::vector<double> t;
  for (double v = step; v < duration + step - 1e-9 && t.size() < 64; v += step) t.push_back(v);
  return t;
}

namespace {

// The [[gauges]] lines with their discharge's summary.
void gauge_layer(GDALDataset& ds, OGRSpatialReference* srs, const Heightfield& t, const Model& m,
                 const DischargeRecorder& q, const std::string& path, char** options) {
  OGRLayer* l = ds.CreateLayer("discharge_gauges", srs, wkbLineString, options);
  if (!l) throw UserError(path, "cannot create the layer 'discharge_gauges'" + detail::gdal_suffix());
  {
    OGRFieldDefn d("name", OFTString);
    if (l->CreateField(&d) != OGRERR_NONE) throw UserError(path, "cannot add a field" + detail::gdal_suffix());
  }
  for (const char* f : {"peak_m3_s", "peak_time_s", "volume_m3", "last_m3_s"}) {
    OGRFieldDefn d(f, OFTReal);
    if (l->CreateField(&d) != OGRERR_NONE) throw UserError(path, "cannot add a field" + detail::gdal_suffix());
  }
  const std::vector<double>& times = q.times();
  for (size_t g = 0; g < m.gauges.size(); ++g) {
    const std::vector<double>& series = q.discharge(g);
    double peak = 0, peak_t = 0, volume = 0;
    for (size_t k = 0; k < series.size() && k < times.size(); ++k) {
      if (std::abs(series[k]) > std::abs(peak)) peak = series[k], peak_t = times[k];
      if (k > 0) volume += series[k] * (times[k] - times[k - 1]);  // row k: the mean over (t[k-1], t[k]]
    }
    OGRFeature f(l->GetLayerDefn());
    f.SetField("name", m.gauges[g].name.c_str());
    f.SetField("peak_m3_s", peak);
    f.SetField("peak_time_s", peak_t);
    f.SetField("volume_m3", volume);
    f.SetField("last_m3_s", series.empty() ? 0.0 : series.back());
    OGRLineString line;
    for (const Point2& v : m.gauges[g].points) line.addPoint(t.map_x(v[0]), t.map_y(v[1]));
    f.SetGeometry(&line);
    if (l->CreateFeature(&f) != OGRERR_NONE)
      throw UserError(path, "cannot write gauge '" + m.gauges[g].name + "'" + detail::gdal_suffix());
  }
}

}  // namespace

void FloodRecorder::write_vectors(const std::string& dir, double duration, FloodReport& r,
                                  const DischargeRecorder* discharge) const {
  detail::register_gdal();
  detail::QuietGdal quiet;
  const Heightfield& t = m_.terrain;
  const std::filesystem::path fd = std::filesystem::path(dir) / "flood";
  std::unique_ptr<OGRSpatialReference> srs;
  if (!t.projection_wkt.empty()) {
    srs = std::make_unique<OGRSpatialReference>();
    if (srs->importFromWkt(t.projection_wkt.c_str()) != OGRERR_NONE) srs.reset();
    else srs->SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  }
  const double thr = m_.flood.threshold;
  const std::vector<double> times = isochrone_times(duration);
  // Class rasters: wet at some time (1); the first report time by which a sample was wet.
  DatasetPtr wet = class_raster(t, max_depth_, [&](float d) { return d > thr ? 1 : 0; });
  DatasetPtr when = class_raster(t, arrival_, [&](float a) {
    if (std::isnan(a)) return 0;
    for (size_t k = 0; k < times.size(); ++k)
      if (a <= times[k] + 1e-9) return static_cast<int>(k + 1);
    return static_cast<int>(times.size());
  });
  auto extent_layer = [&](GDALDataset& ds, const std::string& path, char** opts) {
    OGRLayer* l = ds.CreateLayer("max_extent", srs.get(), wkbPolygon, opts);
    if (!l) throw UserError(path, "cannot create the layer 'max_extent'" + detail::gdal_suffix());
    OGRFieldDefn d("wet", OFTInteger);
    if (l->CreateField(&d) != OGRERR_NONE) throw UserError(path, "cannot add a field" + detail::gdal_suffix());
    polygonize(*wet, l, path);
  };
  auto arrival_layer = [&](GDALDataset& ds, const std::string& path, char** opts) {
    OGRLayer* l = ds.CreateLayer("arrival", srs.get(), wkbPolygon, opts);
    if (!l) throw UserError(path, "cannot create the layer 'arrival'" + detail::gdal_suffix());
    OGRFieldDefn c("class", OFTInteger);
    if (l->CreateField(&c) != OGRERR_NONE) throw UserError(path, "cannot add a field" + detail::gdal_suffix());
    OGRFieldDefn w("wet_by_s", OFTReal);
    if (l->CreateField(&w) != OGRERR_NONE) throw UserError(path, "cannot add a field" + detail::gdal_suffix());
    polygonize(*when, l, path);
    // Each polygon's report time: the time of its class.
    l->ResetReading();
    std::vector<std::unique_ptr<OGRFeature>> all;
    while (OGRFeature* f = l->GetNextFeature()) all.emplace_back(f);
    for (auto& f : all) {
      const int k = f->GetFieldAsInteger("class");
      if (k >= 1 && k <= static_cast<int>(times.size())) f->SetField("wet_by_s", times[k - 1]);
      if (l->SetFeature(f.get()) != OGRERR_NONE) throw UserError(path, "cannot label the isochrones" + detail::gdal_suffix());
    }
  };
  const bool gauges = discharge && !m_.gauges.empty();
  const std::string gpkg = (fd / "flood.gpkg").string();
  // A GeoPackage stamps its layers with the time of writing; a fixed stamp keeps the
  // file the same for the same run (a resumed run's equals an uninterrupted one's).
  struct FixedDate {
    FixedDate() { CPLSetThreadLocalConfigOption("OGR_CURRENT_DATE", "2000-01-01T00:00:00.000Z"); }
    ~FixedDate() { CPLSetThreadLocalConfigOption("OGR_CURRENT_DATE", nullptr); }
  } fixed_date;
  write_vector_file(gpkg, "GPKG", [&](GDALDataset& ds) {
    extent_layer(ds, gpkg, nullptr);
    arrival_layer(ds, gpkg, nullptr);
    place_layer(ds, srs.get(), t, m_, r.places, gpkg, nullptr);
    if (gauges) gauge_layer(ds, srs.get(), t, m_, *discharge, gpkg, nullptr);
  });
  r.files.push_back("flood/flood.gpkg");
  // GeoJSON for the web: RFC 7946 asks for WGS 84, which OGR reprojects to; without a
  // coordinate system there is nothing to reproject from, and the files keep the
  // grid's coordinates.
  char** opts = nullptr;
  if (srs) opts = CSLSetNameValue(opts, "RFC7946", "YES");
  for (const char* which : {"max_extent", "places"}) {
    const std::string path = (fd / (std::string(which) + ".geojson")).string();
    write_vector_file(path, "GeoJSON", [&](GDALDataset& ds) {
      if (std::string(which) == "max_extent") extent_layer(ds, path, opts);
      else place_layer(ds, srs.get(), t, m_, r.places, path, opts);
    });
    r.files.push_back("flood/" + std::string(which) + ".geojson");
  }
  if (gauges) {
    const std::string path = (fd / "discharge_gauges.geojson").string();
    write_vector_file(path, "GeoJSON", [&](GDALDataset& ds) { gauge_layer(ds, srs.get(), t, m_, *discharge, path, opts); });
    r.files.push_back("flood/discharge_gauges.geojson");
  }
  CSLDestroy(opts);
}

}  // namespace rivulet
