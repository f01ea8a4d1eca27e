// rivulet terrain: raster import through GDAL (GeoTIFF, ESRI ASCII grid, netCDF, SRTM .hgt, ...).
#include <cpl_error.h>
#include <cpl_string.h>
#include <gdal.h>
#include <gdal_priv.h>
#include <ogr_spatialref.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "core/gdal_support.h"
#include "rivulet/terrain.h"

namespace rivulet {
namespace {

using detail::DatasetPtr;
using detail::QuietGdal;
using detail::gdal_suffix;
using detail::register_gdal;

/// Mean Earth radius (m) of the local equirectangular mapping.
constexpr double kPi = 3.14159265358979323846;

std::string fmt(double v) {
  std::ostringstream o;
  o.precision(10);
  o << v;
  return o.str();
}


// Opens a raster read-only; throws UserError(path, ...) when it is missing, not
// a raster, or holds no band (a netCDF with several variables lists them).
DatasetPtr open_raster(const std::string& path) {
  register_gdal();
  std::error_code ec;
  if (!std::filesystem::exists(path, ec) && path.rfind("/vsi", 0) != 0 &&
      path.find(':') == std::string::npos)
    throw UserError(path, "raster file not found; expected an existing file GDAL can read");
  // A FIFO or a device would block GDAL's open (or be read forever).
  const auto st = std::filesystem::status(path, ec);
  if (!ec && std::filesystem::exists(st) && !std::filesystem::is_regular_file(st) && !std::filesystem::is_directory(st))
    throw UserError(path, "is not a regular file; expected a raster file GDAL can read");
  DatasetPtr ds(GDALDataset::FromHandle(
      GDALOpenEx(path.c_str(), GDAL_OF_RASTER | GDAL_OF_READONLY | GDAL_OF_VERBOSE_ERROR, nullptr,
                 nullptr, nullptr)));
  if (!ds)
    throw UserError(path,
                    "cannot be read as a raster; expected a height raster GDAL reads "
                    "(GeoTIFF, ESRI ASCII grid, netCDF, SRTM .hgt, ...)" +
                        gdal_suffix());
  // GDAL types an ESRI ASCII grid of integer-looking heights as Int32 and reads a
  // "nan" among them as 0; read as Float64 (exact for those integers) the NaN is
  // kept, and is then a nodata sample or the error every undeclared NaN is.
  const GDALDriver* driver = ds->GetDriver();
  if (driver && std::strcmp(driver->GetDescription(), "AAIGrid") == 0 && ds->GetRasterCount() >= 1 &&
      GDALDataTypeIsInteger(ds->GetRasterBand(1)->GetRasterDataType())) {
    const char* const float_grid[] = {"DATATYPE=Float64", nullptr};
    ds.reset(GDALDataset::FromHandle(GDALOpenEx(path.c_str(), GDAL_OF_RASTER | GDAL_OF_READONLY | GDAL_OF_VERBOSE_ERROR,
                                                nullptr, float_grid, nullptr)));
    if (!ds) throw UserError(path, "cannot be read as an ESRI ASCII grid" + gdal_suffix());
  }
  if (ds->GetRasterCount() < 1) {
    std::string what = "has no raster band";
    char** sub = ds->GetMetadata("SUBDATASETS");
    if (sub && CSLCount(sub) > 0) {
      what += "; it holds sub-datasets, name one as the path, e.g.";
      for (int k = 0; sub[k]; ++k) {
        std::string kv = sub[k];
        if (kv.find("_NAME=") != std::string::npos) {
          what.push_back(' ');
          what.append(kv, kv.find('=') + 1, std::string::npos);
          break;
        }
      }
    }
    throw UserError(path, what);
  }
  return ds;
}

// How source pixel coordinates become metres.
struct Georef {
  std::array<double, 6> gt{};  // effective geotransform of the whole raster
  bool geographic = false;
  bool has_srs = false;
  double unit_m = 1;            // projected: metres per linear unit
  double unit_rad = kPi / 180;  // geographic: radians per angular unit
  std::string wkt;
  std::string srs_name;
};

// The coordinate system's name and units into g.
void take_srs(const OGRSpatialReference& srs, Georef& g) {
  g.has_srs = true;
  char* wkt = nullptr;
  if (srs.exportToWkt(&wkt) == OGRERR_NONE && wkt) g.wkt = wkt;
  CPLFree(wkt);
  const char* name = srs.GetName();
  g.srs_name = (name && *name) ? name : "unnamed";
  g.geographic = srs.IsGeographic();
  if (g.geographic) {
    double u = srs.GetAngularUnits(nullptr);
    if (u > 0) g.unit_rad = u;
  } else {
    double u = srs.GetLinearUnits(nullptr);
    if (u > 0) g.unit_m = u;
  }
}

// The raster's georeference. With `crs` (terrain.crs), a raster without a coordinate
// system takes it; one with another is refused. With `assume`, a raster without one
// whose geotransform is in degrees is taken as EPSG:4326, with a warning.
Georef georef(GDALDataset& ds, const std::string& path, const std::string& crs = "", bool assume = false) {
  Georef g;
  double gt[6];
  if (ds.GetGeoTransform(gt) == CE_None) {
    for (int k = 0; k < 6; ++k) g.gt[k] = gt[k];
  } else {
    // No georeference (e.g. a plain image): 1 m cells, row 0 at the north, the
    // raster covering [0, width] x [0, height] metres.
    g.gt = {0, 1, 0, static_cast<double>(ds.GetRasterYSize()), 0, -1};
  }
  CPLErrorReset();
  if (g.gt[2] != 0 || g.gt[4] != 0)
    throw UserError(path, "rotated or sheared geotransform (terms " + fmt(g.gt[2]) + ", " +
                              fmt(g.gt[4]) +
                              ") is not supported; expected a north-up raster "
                              "(warp it first, e.g. gdalwarp)");
  if (!(g.gt[1] != 0) || !(g.gt[5] != 0) || !std::isfinite(g.gt[1]) || !std::isfinite(g.gt[5]))
    throw UserError(path,
                    "geotransform has a zero or invalid pixel size; expected a "
                    "non-zero cell size");
  const OGRSpatialReference* srs = ds.GetSpatialRef();
  OGRSpatialReference given;
  if (!crs.empty()) {
    std::string wkt, why;
    if (!crs_to_wkt(crs, wkt, why) || given.importFromWkt(wkt.c_str()) != OGRERR_NONE)
      throw UserError(path, "terrain.crs '" + crs + "' is not a coordinate system GDAL reads (" + why + ")");
  }
  if (srs && !srs->IsEmpty()) {
    take_srs(*srs, g);
    if (!crs.empty() && !srs->IsSame(&given)) {
      const char* gn = given.GetName();
      throw UserError(path, "has its own coordinate system (" + g.srs_name + "), not terrain.crs's (" +
                                std::string(gn && *gn ? gn : crs) +
                                "); terrain.crs is for rasters without one: remove it, or reproject the raster "
                                "(gdalwarp -t_srs)");
    }
  } else if (!crs.empty()) {
    take_srs(given, g);
  } else {
    const char* wkt = ds.GetProjectionRef();
    if (wkt) g.wkt = wkt;
    g.geographic = std::abs(g.gt[0]) <= 360 && std::abs(g.gt[3]) <= 90 && std::abs(g.gt[1]) < 1 &&
                   std::abs(g.gt[5]) < 1;
    if (g.geographic && assume) {
      OGRSpatialReference wgs84;
      wgs84.importFromEPSG(4326);
      take_srs(wgs84, g);
      warn(path + ": no coordinate system, and its geotransform is in degrees: taken as EPSG:4326 (WGS 84); "
                  "set terrain.crs to say otherwise");
    }
  }
  CPLErrorReset();
  return g;
}

}  // namespace

bool transform_points(const std::string& from, const std::string& to, std::vector<std::array<double, 2>>& points,
                      std::string& why) {
  detail::register_gdal();
  QuietGdal quiet;
  OGRSpatialReference a, b;
  CPLErrorReset();
  auto message = [](const char* fallback) {
    const char* m = CPLGetLastErrorMsg();
    std::string s = (m && *m) ? m : fallback;
    CPLErrorReset();
    return s;
  };
  if (from.find('\0') != std::string::npos || a.SetFromUserInput(from.c_str()) != OGRERR_NONE || a.IsEmpty()) {
    why = "cannot read the coordinate system '" + from + "': " + message("not an EPSG code, WKT, PROJ string or URN");
    return false;
  }
  if (b.importFromWkt(to.c_str()) != OGRERR_NONE || b.IsEmpty()) {
    why = "cannot read the terrain's coordinate system: " + message("not WKT");
    return false;
  }
  a.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  b.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  std::unique_ptr<OGRCoordinateTransformation> t(OGRCreateCoordinateTransformation(&a, &b));
  if (!t) {
    why = "no transformation from '" + from + "' to the terrain's coordinate system: " + message("PROJ found none");
    return false;
  }
  for (auto& p : points) {
    double x = p[0], y = p[1];
    if (!t->Transform(1, &x, &y) || !std::isfinite(x) || !std::isfinite(y)) {
      why = "the point (" + fmt(p[0]) + ", " + fmt(p[1]) + ") cannot be transformed to the terrain's coordinate system";
      return false;
    }
    p = {x, y};
  }
  return true;
}

bool crs_to_wkt(const std::string& crs, std::string& wkt, std::string& why) {
  detail::register_gdal();
  QuietGdal quiet;
  OGRSpatialReference srs;
  CPLErrorReset();
  if (crs.find('\0') != std::string::npos || srs.SetFromUserInput(crs.c_str()) != OGRERR_NONE || srs.IsEmpty()) {
    const char* m = CPLGetLastErrorMsg();
    why = (m && *m) ? m : "not an EPSG code, WKT or PROJ string";
    CPLErrorReset();
    return false;
  }
  char* w = nullptr;
  if (srs.exportToWkt(&w) != OGRERR_NONE || !w) {
    CPLFree(w);
    why = "GDAL cannot write it as WKT";
    return false;
  }
  wkt = w;
  CPLFree(w);
  return true;
}

namespace {

std::string projection_name(const Georef& g) {
  if (g.has_srs) return g.srs_name;
  return g.geographic ? "none (geographic by its geotransform)" : "none";
}

// Metres per geotransform unit along x and y. A geographic raster's come from PROJ: a
// transverse Mercator projection centred on (lon0, lat0) on the raster's own datum (the
// WGS 84 one without a coordinate system) maps a small step along each axis about the
// centre to metres, so the scale is the ellipsoid's there (its meridional and
// parallel radii of curvature), not a sphere's.
struct Scale {
  double mx = 1, my = 1;  // metres per geotransform unit along x and y
};
Scale metres_per_unit(const Georef& g, double lon0, double lat0, const std::string& path) {
  Scale s;
  if (!g.geographic) {
    s.mx = s.my = g.unit_m;
    return s;
  }
  OGRSpatialReference geo;
  if (g.wkt.empty() ? geo.importFromEPSG(4326) != OGRERR_NONE : geo.importFromWkt(g.wkt.c_str()) != OGRERR_NONE)
    throw UserError(path, "cannot read its geographic coordinate system" + gdal_suffix());
  geo.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  const double deg = g.unit_rad * 180 / kPi;  // degrees per angular unit
  OGRSpatialReference tm;
  if (tm.CopyGeogCSFrom(&geo) != OGRERR_NONE || tm.SetTM(lat0 * deg, lon0 * deg, 1.0, 0.0, 0.0) != OGRERR_NONE)
    throw UserError(path, "cannot set up a local projection about its centre" + gdal_suffix());
  tm.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  std::unique_ptr<OGRCoordinateTransformation> ct(OGRCreateCoordinateTransformation(&geo, &tm));
  const double d = 1e-4 / deg;  // 1e-4 degrees, in the raster's units
  double x[4] = {lon0 - d, lon0 + d, lon0, lon0}, y[4] = {lat0, lat0, lat0 - d, lat0 + d};
  if (!ct || !ct->Transform(4, x, y))
    throw UserError(path, "cannot project its centre to metres" + gdal_suffix());
  s.mx = std::hypot(x[1] - x[0], y[1] - y[0]) / (2 * d);
  s.my = std::hypot(x[3] - x[2], y[3] - y[2]) / (2 * d);
  if (!(s.mx > 0) || !(s.my > 0) || !std::isfinite(s.mx) || !std::isfinite(s.my))
    throw UserError(path, "its centre projects to no finite scale; expected a raster away from the poles");
  return s;
}

// The nodata declaration of a band, compared the way GDAL's own nodata mask does.
struct Nodata {
  bool has = false;
  double value = 0;
  bool is_nan = false;
  bool as_float = false;  // Float32 band: compare at float precision
  bool matches(double v) const {
    if (!has) return false;
    if (is_nan) return std::isnan(v);
    if (as_float) return static_cast<float>(v) == static_cast<float>(value);
    return v == value;
  }
};

Nodata band_nodata(GDALRasterBand& b) {
  Nodata n;
  int ok = 0;
  const GDALDataType t = b.GetRasterDataType();
  if (t == GDT_Int64) {
    int64_t v = b.GetNoDataValueAsInt64(&ok);
    n.value = static_cast<double>(v);
  } else if (t == GDT_UInt64) {
    uint64_t v = b.GetNoDataValueAsUInt64(&ok);
    n.value = static_cast<double>(v);
  } else {
    n.value = b.GetNoDataValue(&ok);
  }
  CPLErrorReset();
  n.has = ok != 0;
  n.is_nan = n.has && std::isnan(n.value);
  n.as_float = t == GDT_Float32;
  return n;
}

// Reads `width` samples of source row `row` starting at column `col` as doubles.
void read_row(GDALRasterBand& b, int col, int row, int width, std::vector<double>& buf,
              const std::string& path) {
  buf.resize(static_cast<size_t>(width));
  if (b.RasterIO(GF_Read, col, row, width, 1, buf.data(), width, 1, GDT_Float64, 0, 0, nullptr) !=
      CE_None)
    throw UserError(path, "reading row " + std::to_string(row) +
                              " failed; the file may be "
                              "damaged" +
                              gdal_suffix());
}


// Rejects settings that no raster satisfies, before the file is opened.
void check_settings(const RasterSettings& s) {
  const std::string& path = s.path;
  if (path.empty()) throw UserError("terrain", "raster path is empty; expected a file name");
  if (s.stride < 1)
    throw UserError(path, "stride " + std::to_string(s.stride) + " is invalid; expected >= 1");
  if (!std::isfinite(s.height_scale) || s.height_scale == 0)
    throw UserError(path, "height_scale " + fmt(s.height_scale) +
                              " is invalid; expected a finite, non-zero factor");
  if (!std::isfinite(s.wall_height) || s.wall_height < 0)
    throw UserError(path, "wall_height " + fmt(s.wall_height) +
                              " is invalid; expected a finite height >= 0 (m)");
}

std::string crop_text(const std::array<int, 4>& c) {
  return "crop (col " + std::to_string(c[0]) + ", row " + std::to_string(c[1]) + ", width " +
         std::to_string(c[2]) + ", height " + std::to_string(c[3]) + ")";
}

// The source pixels a load keeps: a crop window, and every stride-th pixel of it.
struct Window {
  int col0 = 0, row0 = 0, cw = 0, ch = 0;  // crop window in source pixels
  int st = 1, nx = 0, ny = 0;              // stride; kept samples per axis
};

// The window of a W x H raster that `s` keeps; throws when the crop lies outside the
// raster or keeps fewer than 2 x 2 samples.
Window sample_window(const RasterSettings& s, int W, int H) {
  const std::string& path = s.path;
  const auto& c = s.crop;
  const std::string size_text =
      "the raster is " + std::to_string(W) + " x " + std::to_string(H) + " pixels";
  int col0 = 0, row0 = 0, cw = W, ch = H;
  if (c[2] == 0) {
    if (c[0] != 0 || c[1] != 0 || c[3] != 0)
      throw UserError(path, crop_text(c) +
                                " has width 0, which means the whole raster; expected "
                                "col, row and height 0 too, or a width > 0");
  } else {
    if (c[0] < 0 || c[1] < 0 || c[2] < 0 || c[3] < 1 || static_cast<long long>(c[0]) + c[2] > W ||
        static_cast<long long>(c[1]) + c[3] > H)
      throw UserError(path, crop_text(c) + " lies outside the raster; " + size_text +
                                ", expected 0 <= col, col + width <= " + std::to_string(W) +
                                ", 0 <= row, row + height <= " + std::to_string(H));
    col0 = c[0];
    row0 = c[1];
    cw = c[2];
    ch = c[3];
  }
  const int st = s.stride;
  const int nx = (cw - 1) / st + 1, ny = (ch - 1) / st + 1;
  if (nx < 2 || ny < 2)
    throw UserError(path, "window of " + std::to_string(cw) + " x " + std::to_string(ch) +
                              " pixels with stride " + std::to_string(st) + " leaves " +
                              std::to_string(nx) + " x " + std::to_string(ny) +
                              " samples; expected at least 2 x 2 (" + size_text + ")");
  return {col0, row0, cw, ch, st, nx, ny};
}

// Where the kept samples lie in the world.
struct Placement {
  bool flip_rows = false;  // output row 0 is the last kept row
  bool flip_cols = false;  // output column 0 is the last kept column
  double lon0 = 0, lat0 = 0;  // the crop centre, in the geotransform's units
  Scale m;
  double dx = 0, dy = 0, x0 = 0, y0 = 0;  // sample spacing and first sample (m)
};

Placement place_samples(const Georef& g, const Window& w, const std::string& path) {
  const auto& gt = g.gt;
  const int col0 = w.col0, row0 = w.row0, cw = w.cw, ch = w.ch, st = w.st, nx = w.nx, ny = w.ny;
  // World placement. Sample centre of source pixel (C, R) is at
  // (gt0 + (C + 1/2) gt1, gt3 + (R + 1/2) gt5). Kept samples are crop-relative
  // columns/rows 0, st, 2 st, ...; output j runs north, i runs east.
  const bool flip_rows = gt[5] < 0;  // row 0 north (usual): output row j=0 is the last kept row
  const bool flip_cols = gt[1] < 0;  // row 0 east (rare): output column 0 is the last kept column
  auto src_col = [&](int i) { return col0 + (flip_cols ? (nx - 1 - i) : i) * st; };
  auto src_row = [&](int j) { return row0 + (flip_rows ? (ny - 1 - j) : j) * st; };
  auto ux = [&](double C) { return gt[0] + (C + 0.5) * gt[1]; };  // gt units
  auto uy = [&](double R) { return gt[3] + (R + 0.5) * gt[5]; };
  // World coordinates are relative to the crop centre, for every raster: map
  // coordinates (UTM northings near 4e6 m) would leave a float only ~0.5 m of
  // resolution. The geotransform keeps the georeference for exports.
  const double lon0 = gt[0] + (col0 + 0.5 * cw) * gt[1];
  const double lat0 = gt[3] + (row0 + 0.5 * ch) * gt[5];
  const Scale m = metres_per_unit(g, lon0, lat0, path);
  const double dx = std::abs(gt[1]) * st * m.mx, dy = std::abs(gt[5]) * st * m.my;
  const double x0 = (ux(src_col(0)) - lon0) * m.mx, y0 = (uy(src_row(0)) - lat0) * m.my;
  return {flip_rows, flip_cols, lon0, lat0, m, dx, dy, x0, y0};
}

// The kept samples, j * nx + i: heights (scaled), and which are nodata.
struct Samples {
  std::vector<double> h;
  std::vector<unsigned char> missing;
  double hi = -std::numeric_limits<double>::infinity();  // highest valid height
  size_t n_missing = 0;
  size_t n_nan = 0;            // of n_missing, NaN heights the band does not declare as nodata
  int nan_col = -1, nan_row = -1;  // the first of them in the file
};

// Reads the kept rows and classifies each sample; an undeclared NaN is nodata too
// (counted, for the warning).
Samples read_samples(GDALRasterBand& band, const Nodata& nd, const RasterSettings& s, const Window& w,
                     const Placement& pl) {
  const std::string& path = s.path;
  const int col0 = w.col0, row0 = w.row0, cw = w.cw, st = w.st, nx = w.nx, ny = w.ny;
  const bool flip_rows = pl.flip_rows, flip_cols = pl.flip_cols;
  Samples out;
  std::vector<double>& h = out.h;
  std::vector<unsigned char>& missing = out.missing;
  h.resize(static_cast<size_t>(nx) * ny);
  missing.assign(h.size(), 0);
  std::vector<double> buf;
  // Rows and columns are visited in source order, so "first" NaN means first in the file.
  for (int kr = 0; kr < ny; ++kr) {
    const int j = flip_rows ? ny - 1 - kr : kr, R = row0 + kr * st;
    read_row(band, col0, R, cw, buf, path);
    for (int kc = 0; kc < nx; ++kc) {
      const int i = flip_cols ? nx - 1 - kc : kc, C = col0 + kc * st;
      const double v = buf[static_cast<size_t>(kc) * st];
      const size_t k = static_cast<size_t>(j) * nx + i;
      if (nd.matches(v)) {
        missing[k] = 1;
        ++out.n_missing;
        continue;
      }
      if (std::isnan(v)) {
        if (out.n_nan++ == 0) out.nan_col = C, out.nan_row = R;
        missing[k] = 1;
        ++out.n_missing;
        continue;
      }
      h[k] = v * s.height_scale;
      if (h[k] > out.hi) out.hi = h[k];
    }
  }
  return out;
}

// The heights as stored: nodata samples follow the nodata policy.
std::vector<float> resolve_nodata(const Samples& smp, const RasterSettings& s) {
  const std::vector<double>& h = smp.h;
  const double fill = s.nodata == NodataPolicy::wall ? smp.hi + s.wall_height
                                                     : std::numeric_limits<double>::quiet_NaN();
  std::vector<float> heights(h.size());
  for (size_t k = 0; k < h.size(); ++k) heights[k] = static_cast<float>(smp.missing[k] ? fill : h[k]);
  return heights;
}

}  // namespace

// Bytes a kept sample costs while the raster is read and the terrain built (the read
// row, the sample and its class, the resolved heights, the terrain's copy and its
// derived fields).
constexpr double kBytesPerSample = 32;

// Refuses a window whose samples would not fit in the run's memory limit: a sparse
// GeoTIFF of 200,000 x 200,000 is 7 MB on disk and would ask for hundreds of GB.
void check_raster_memory(const std::string& path, const Window& w) {
  const double limit = memory_limit();
  const double need = static_cast<double>(w.nx) * static_cast<double>(w.ny) * kBytesPerSample;
  if (need <= limit) return;
  char b[400];
  std::snprintf(b, sizeof b,
                "the window keeps %d x %d samples, about %s in memory at %.0f bytes a sample, more than the %s "
                "allowed (%s); expected a smaller terrain.crop or a larger terrain.stride",
                w.nx, w.ny, format_bytes(need).c_str(), kBytesPerSample, format_bytes(limit).c_str(),
                memory_limit_text().c_str());
  throw UserError(path, b);
}

Heightfield load_raster(const RasterSettings& s) {
  const std::string& path = s.path;
  QuietGdal quiet;
  check_settings(s);

  DatasetPtr ds = open_raster(path);
  const int W = ds->GetRasterXSize(), H = ds->GetRasterYSize(), nb = ds->GetRasterCount();
  if (s.band < 1 || s.band > nb)
    throw UserError(path, "band " + std::to_string(s.band) + " does not exist; expected 1.." +
                              std::to_string(nb));

  const Window w = sample_window(s, W, H);
  check_raster_memory(path, w);
  const Georef g = georef(*ds, path, s.crs, true);
  const auto& gt = g.gt;
  const Placement pl = place_samples(g, w, path);

  // Read the kept rows, classify each sample, then resolve nodata.
  GDALRasterBand* band = ds->GetRasterBand(s.band);
  const Nodata nd = band_nodata(*band);
  const Samples smp = read_samples(*band, nd, s, w, pl);
  if (smp.n_missing == smp.h.size())
    throw UserError(path, "every sample of band " + std::to_string(s.band) +
                              (s.crop[2] == 0 ? std::string() : " in the " + crop_text(s.crop)) +
                              " is nodata (" + (nd.has ? fmt(nd.value) : std::string("none declared")) +
                              (smp.n_nan ? ", or NaN" : "") + "); expected at least one valid height");
  if (smp.n_nan > 0) {
    char b[160];
    std::snprintf(b, sizeof b, "%zu NaN height(s) (first at column %d, row %d), not declared nodata, taken as nodata",
                  smp.n_nan, smp.nan_col, smp.nan_row);
    warn(path + ": " + b + " (terrain.nodata = \"" + (s.nodata == NodataPolicy::wall ? "wall" : "hole") + "\")");
  }
  std::vector<float> heights = resolve_nodata(smp, s);

  Heightfield hf;
  try {
    hf = Heightfield(w.nx, w.ny, pl.dx, pl.dy, pl.x0, pl.y0, std::move(heights));
  } catch (const UserError& e) {
    if (!e.where().empty()) throw;
    throw UserError(path, e.what());
  }
  hf.geotransform = {gt[0] + w.col0 * gt[1], gt[1], 0, gt[3] + w.row0 * gt[5], 0, gt[5]};
  hf.projection_wkt = g.wkt;
  hf.geographic = g.geographic;
  hf.georeferenced = true;
  hf.stride = w.st;
  hf.map_origin = {pl.lon0, pl.lat0};
  hf.map_scale = {pl.m.mx, pl.m.my};
  return hf;
}

RasterInfo raster_info(const std::string& path) {
  QuietGdal quiet;
  if (path.empty()) throw UserError("terrain", "raster path is empty; expected a file name");
  DatasetPtr ds = open_raster(path);
  RasterInfo info;
  GDALDriver* drv = ds->GetDriver();
  info.driver = (drv && drv->GetDescription()) ? drv->GetDescription() : "unknown";
  info.width = ds->GetRasterXSize();
  info.height = ds->GetRasterYSize();
  info.bands = ds->GetRasterCount();

  const Georef g = georef(*ds, path);
  info.geotransform = g.gt;
  info.geographic = g.geographic;
  info.projection = projection_name(g);
  const double lon0 = g.gt[0] + 0.5 * info.width * g.gt[1], lat0 = g.gt[3] + 0.5 * info.height * g.gt[5];
  const Scale m = metres_per_unit(g, lon0, lat0, path);
  info.cell_x_m = std::abs(g.gt[1]) * m.mx;
  info.cell_y_m = std::abs(g.gt[5]) * m.my;

  // Exact range of band 1 over valid samples (GDAL's statistics may be approximate),
  // of a raster of at most raster_info_scan_limit samples.
  GDALRasterBand* band = ds->GetRasterBand(1);
  const Nodata nd = band_nodata(*band);
  info.has_nodata = nd.has;
  info.nodata_value = nd.value;
  if (static_cast<long long>(info.width) * info.height > raster_info_scan_limit) {
    info.range_scanned = false;
    info.min = info.max = std::numeric_limits<double>::quiet_NaN();
    return info;
  }
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  std::vector<double> buf;
  for (int r = 0; r < info.height; ++r) {
    read_row(*band, 0, r, info.width, buf, path);
    for (double v : buf) {
      if (nd.matches(v)) {
        ++info.nodata_count;
      } else if (std::isnan(v)) {
        ++info.nan_count;
      } else {
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
    }
  }
  if (lo <= hi) {
    info.min = lo;
    info.max = hi;
  } else {
    info.min = info.max = std::numeric_limits<double>::quiet_NaN();
  }
  return info;
}

}  // namespace rivulet
