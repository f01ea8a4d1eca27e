// rivulet flood: the maps (map.h). The terrain is GDAL's multidirectional hillshade
// (DEM processing) under a height tint; the answer raster is coloured on a ramp with
// its scale in a legend; isochrones are GDAL's contours of the arrival time; places,
// dams and gauges are drawn and labelled; a scale bar, a north arrow, the title and
// the coordinate system frame it.
#include "flood/map.h"

#include <cpl_string.h>
#include <gdal_alg.h>
#include <gdal_priv.h>
#include <gdal_utils.h>
#include <ogrsf_frmts.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <functional>
#include <memory>

#include "core/gdal_support.h"
#include "io/canvas.h"
#include "rivulet/io.h"

namespace rivulet {

std::vector<uint32_t> depth_ramp() { return {0xC6E6FA, 0x86C3EE, 0x4596D8, 0x1E63B4, 0x0C3476}; }
std::vector<uint32_t> time_ramp() { return {0x67000D, 0xC2261F, 0xF26B3A, 0xFDB863, 0xFFF1B0}; }
std::vector<uint32_t> speed_ramp() { return {0xFFF5B8, 0xFDC36A, 0xF6803A, 0xD7301F, 0x7F0000}; }
std::vector<uint32_t> duration_ramp() { return {0xE3F4DD, 0xA8DDB5, 0x5FBBD0, 0x2B8CBE, 0x08519C}; }

namespace {

using detail::Anchor;
using detail::Canvas;
using detail::DatasetPtr;

constexpr uint32_t kText = 0x1E1E1E;
constexpr uint32_t kReached = 0xD7191C;
constexpr uint32_t kDry = 0x1A9641;
constexpr uint32_t kDam = 0x2B2B2B;
constexpr uint32_t kGauge = 0x000000;
constexpr uint32_t kIsochrone = 0x54278F;

// The terrain's heights as an in-memory raster, north row first, in metres.
DatasetPtr height_raster(const Heightfield& t, const std::vector<float>& v, double nodata) {
  GDALDriver* mem = GetGDALDriverManager()->GetDriverByName("MEM");
  if (!mem) return nullptr;
  const int nx = t.nx(), ny = t.ny();
  DatasetPtr ds(mem->Create("", nx, ny, 1, GDT_Float32, nullptr));
  if (!ds) return nullptr;
  double g[6] = {t.x0() - 0.5 * t.dx(), t.dx(), 0, t.y1() + 0.5 * t.dy(), 0, -t.dy()};
  ds->SetGeoTransform(g);
  std::vector<float> rows(v.size());
  for (int r = 0; r < ny; ++r)
    for (int c = 0; c < nx; ++c) {
      const float x = v[static_cast<size_t>(ny - 1 - r) * nx + c];
      rows[static_cast<size_t>(r) * nx + c] = std::isnan(x) ? static_cast<float>(nodata) : x;
    }
  GDALRasterBand* b = ds->GetRasterBand(1);
  b->SetNoDataValue(nodata);
  if (b->RasterIO(GF_Write, 0, 0, nx, ny, rows.data(), nx, ny, GDT_Float32, 0, 0, nullptr) != CE_None) return nullptr;
  return ds;
}

// GDAL's multidirectional hillshade of the terrain, 0..1 per sample (j north), or an
// even 0.7 when GDAL cannot make one.
std::vector<float> hillshade(const Heightfield& t) {
  std::vector<float> out(t.heights().size(), 0.7f);
  DatasetPtr src = height_raster(t, t.heights(), -1e30);
  if (!src) return out;
  const char* args[] = {"-of", "MEM", "-compute_edges", "-multidirectional", "-alt", "45", nullptr};
  GDALDEMProcessingOptions* o = GDALDEMProcessingOptionsNew(const_cast<char**>(args), nullptr);
  if (!o) return out;
  int bad = 0;
  DatasetPtr hs(GDALDataset::FromHandle(
      GDALDEMProcessing("", GDALDataset::ToHandle(src.get()), "hillshade", nullptr, o, &bad)));
  GDALDEMProcessingOptionsFree(o);
  if (!hs || bad) return out;
  const int nx = t.nx(), ny = t.ny();
  std::vector<uint8_t> px(static_cast<size_t>(nx) * ny);
  if (hs->GetRasterBand(1)->RasterIO(GF_Read, 0, 0, nx, ny, px.data(), nx, ny, GDT_Byte, 0, 0, nullptr) != CE_None)
    return out;
  for (int r = 0; r < ny; ++r)
    for (int c = 0; c < nx; ++c) out[static_cast<size_t>(ny - 1 - r) * nx + c] = px[static_cast<size_t>(r) * nx + c] / 255.0f;
  return out;
}

// The isochrones: GDAL's contours of the arrival time at the given levels, as polylines
// in world metres, each with its level.
struct Contour {
  double level;
  std::vector<Point2> pts;
};

std::vector<Contour> contours(const Heightfield& t, const std::vector<float>& arrival, const std::vector<double>& levels) {
  std::vector<Contour> out;
  if (levels.empty()) return out;
  const double nodata = -9999;
  DatasetPtr src = height_raster(t, arrival, nodata);
  GDALDriver* mem = GetGDALDriverManager()->GetDriverByName("Memory");
  if (!src || !mem) return out;
  DatasetPtr vec(mem->Create("", 0, 0, 0, GDT_Unknown, nullptr));
  if (!vec) return out;
  OGRLayer* l = vec->CreateLayer("contour", nullptr, wkbLineString, nullptr);
  if (!l) return out;
  OGRFieldDefn id("id", OFTInteger), lv("level", OFTReal);
  if (l->CreateField(&id) != OGRERR_NONE || l->CreateField(&lv) != OGRERR_NONE) return out;
  std::string fixed = "FIXED_LEVELS=";
  for (size_t k = 0; k < levels.size(); ++k) {
    char b[32];
    std::snprintf(b, sizeof b, "%s%.9g", k ? "," : "", levels[k]);
    fixed += b;
  }
  char** opts = nullptr;
  opts = CSLAddString(opts, fixed.c_str());
  opts = CSLAddString(opts, "NODATA=-9999");
  opts = CSLAddString(opts, "ID_FIELD=0");
  opts = CSLAddString(opts, "ELEV_FIELD=1");
  const CPLErr e = GDALContourGenerateEx(GDALGetRasterBand(GDALDataset::ToHandle(src.get()), 1), OGRLayer::ToHandle(l), opts,
                                         nullptr, nullptr);
  CSLDestroy(opts);
  if (e != CE_None) return out;
  l->ResetReading();
  while (OGRFeature* f = l->GetNextFeature()) {
    std::unique_ptr<OGRFeature> own(f);
    const OGRGeometry* g = f->GetGeometryRef();
    if (!g || wkbFlatten(g->getGeometryType()) != wkbLineString) continue;
    const OGRLineString* ls = g->toLineString();
    Contour c{f->GetFieldAsDouble(1), {}};
    for (int k = 0; k < ls->getNumPoints(); ++k) c.pts.push_back({ls->getX(k), ls->getY(k)});
    if (c.pts.size() >= 2) out.push_back(std::move(c));
  }
  return out;
}

// The coordinate system's name for the footer.
std::string crs_text(const Heightfield& t) {
  if (t.projection_wkt.empty()) return "local coordinates (no coordinate system)";
  std::string name, code;
  if (!crs_name(t, name, code)) return "coordinate system: (unreadable WKT)";
  return (name.empty() ? "unnamed" : name) + (code.empty() ? "" : " (" + code + ")");
}

// A round length near `target`: 1, 2 or 5 times a power of ten.
double round_length(double target) {
  const double p = std::pow(10.0, std::floor(std::log10(std::max(target, 1e-9))));
  for (double f : {5.0, 2.0, 1.0})
    if (f * p <= target) return f * p;
  return p;
}

std::string length_text(double m) {
  char b[32];
  if (m >= 1000) std::snprintf(b, sizeof b, "%g km", m / 1000);
  else std::snprintf(b, sizeof b, "%g m", m);
  return b;
}

std::string value_text(double v, double step) {
  char b[32];
  const int digits = step >= 1 ? 0 : std::min(6, static_cast<int>(std::ceil(-std::log10(step) - 1e-9)));
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

// The polyline's point halfway along it.
Point2 halfway(const std::vector<Point2>& pts) {
  double total = 0;
  for (size_t k = 1; k < pts.size(); ++k) total += std::hypot(pts[k][0] - pts[k - 1][0], pts[k][1] - pts[k - 1][1]);
  double left = total / 2;
  for (size_t k = 1; k < pts.size(); ++k) {
    const double len = std::hypot(pts[k][0] - pts[k - 1][0], pts[k][1] - pts[k - 1][1]);
    if (len >= left && len > 0) {
      const double f = left / len;
      return {pts[k - 1][0] + f * (pts[k][0] - pts[k - 1][0]), pts[k - 1][1] + f * (pts[k][1] - pts[k - 1][1])};
    }
    left -= len;
  }
  return pts.front();
}

uint32_t scale_rgb(uint32_t c, double f) {
  uint32_t out = 0;
  for (int sh : {16, 8, 0})
    out |= static_cast<uint32_t>(std::clamp(((c >> sh) & 255) * f, 0.0, 255.0)) << sh;
  return out;
}


// The map's pixels: the tinted hillshade, the raster's colours over it.
void paint_map(const Canvas& c, const MapLayout& L, const Model& m, const MapSpec& spec) {
  const Heightfield& t = m.terrain;
  const int nx = t.nx(), ny = t.ny();
  const std::vector<float> shade = hillshade(t);
  const std::vector<uint32_t> tint = {0x8DB07A, 0xBBC98E, 0xDCD3A0, 0xC8A57C, 0xA88A70, 0xE9E4DC};
  const double hmin = t.min_height(), hspan = std::max(1e-6, double(t.max_height()) - hmin);
  const int w = static_cast<int>(std::lround(L.map_x1 - L.map_x0)), h = static_cast<int>(std::lround(L.map_y1 - L.map_y0));
  cairo_surface_t* img = cairo_image_surface_create(CAIRO_FORMAT_RGB24, w, h);
  cairo_surface_flush(img);
  unsigned char* data = cairo_image_surface_get_data(img);
  const int stride = cairo_image_surface_get_stride(img);
  auto bilinear = [&](const std::vector<float>& f, double fi, double fj) {
    fi = std::clamp(fi, 0.0, double(nx - 1)), fj = std::clamp(fj, 0.0, double(ny - 1));
    const int i = std::min(nx - 2, static_cast<int>(fi)), j = std::min(ny - 2, static_cast<int>(fj));
    const double u = fi - i, v = fj - j;
    auto at = [&](int a, int b) { return double(f[static_cast<size_t>(b) * nx + a]); };
    return (1 - v) * ((1 - u) * at(i, j) + u * at(i + 1, j)) + v * ((1 - u) * at(i, j + 1) + u * at(i + 1, j + 1));
  };
  const double span = spec.hi > spec.lo ? spec.hi - spec.lo : 1;
  const double cell_px = std::max(1.0, std::min(t.dx(), t.dy()) * L.px_per_m);
  for (int y = 0; y < h; ++y) {
    uint32_t* row = reinterpret_cast<uint32_t*>(data + static_cast<size_t>(y) * stride);
    const double wy = L.world_y1 - (y + 0.5) / L.px_per_m;
    const double fj = (wy - t.y0()) / t.dy();
    for (int x = 0; x < w; ++x) {
      const double wx = L.world_x0 + (x + 0.5) / L.px_per_m;
      const double fi = (wx - t.x0()) / t.dx();
      const double s = bilinear(shade, fi, fj), hn = (bilinear(t.heights(), fi, fj) - hmin) / hspan;
      uint32_t col = scale_rgb(detail::ramp_colour(tint, hn), 0.35 + 0.95 * s);
      if (spec.values) {
        // The samples' values interpolated over the wet ones among the four around: the
        // water's edge runs halfway between a wet and a dry sample, anti-aliased.
        const double ci = std::clamp(fi, 0.0, double(nx - 1)), cj = std::clamp(fj, 0.0, double(ny - 1));
        const int i = std::min(nx - 2, static_cast<int>(ci)), j = std::min(ny - 2, static_cast<int>(cj));
        const double u = ci - i, v = cj - j;
        double wet = 0, sum = 0;
        for (int k = 0; k < 4; ++k) {
          const int a = i + (k & 1), b = j + (k >> 1);
          const double w = ((k & 1) ? u : 1 - u) * ((k >> 1) ? v : 1 - v);
          const double val = (*spec.values)[static_cast<size_t>(b) * nx + a];
          if (std::isfinite(val) && val > spec.show_above) wet += w, sum += w * val;
        }
        const double alpha = std::clamp((wet - 0.5) * cell_px + 0.5, 0.0, 1.0);
        if (alpha > 0) {
          const uint32_t wc = detail::ramp_colour(spec.ramp, (sum / wet - spec.lo) / span);
          col = detail::ramp_colour({col, scale_rgb(wc, 0.85 + 0.25 * s)}, 0.85 * alpha);
        }
      }
      row[x] = col;
    }
  }
  cairo_surface_mark_dirty(img);
  cairo_set_source_surface(c.cr(), img, L.map_x0, L.map_y0);
  cairo_paint(c.cr());
  cairo_surface_destroy(img);
}

void path_of(cairo_t* cr, const MapLayout& L, const std::vector<Point2>& pts, bool close) {
  for (size_t k = 0; k < pts.size(); ++k) {
    if (k == 0) cairo_move_to(cr, L.px(pts[k][0]), L.py(pts[k][1]));
    else cairo_line_to(cr, L.px(pts[k][0]), L.py(pts[k][1]));
  }
  if (close) cairo_close_path(cr);
}

// A line with a white casing under it.
void cased_line(const Canvas& c, const MapLayout& L, const std::vector<Point2>& pts, uint32_t rgb, double w) {
  cairo_t* cr = c.cr();
  cairo_set_line_cap(cr, CAIRO_LINE_CAP_ROUND);
  cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
  path_of(cr, L, pts, false);
  c.color(0xFFFFFF, 0.9);
  cairo_set_line_width(cr, w + 3);
  cairo_stroke(cr);
  path_of(cr, L, pts, false);
  c.color(rgb);
  cairo_set_line_width(cr, w);
  cairo_stroke(cr);
}

void draw_features(const Canvas& c, MapLayout& L, const Model& m, const MapSpec& spec) {
  cairo_t* cr = c.cr();
  cairo_save(cr);
  cairo_rectangle(cr, L.map_x0, L.map_y0, L.map_x1 - L.map_x0, L.map_y1 - L.map_y0);
  cairo_clip(cr);
  // Isochrones first, under the places; each level labelled once, on its longest line.
  std::vector<std::pair<std::string, Point2>> iso_labels;
  if (spec.arrival && !spec.isochrones.empty()) {
    const std::vector<Contour> lines = contours(m.terrain, *spec.arrival, spec.isochrones);
    for (const Contour& k : lines) {
      path_of(cr, L, k.pts, false);
      c.color(0xFFFFFF, 0.7);
      cairo_set_line_width(cr, 3.2);
      cairo_stroke(cr);
      path_of(cr, L, k.pts, false);
      c.color(kIsochrone);
      cairo_set_line_width(cr, 1.5);
      cairo_stroke(cr);
      ++L.isochrone_lines;
    }
    for (double level : spec.isochrones) {
      const Contour* best = nullptr;
      for (const Contour& k : lines)
        if (k.level == level && (!best || k.pts.size() > best->pts.size())) best = &k;
      if (!best || best->pts.size() < 4) continue;
      char b[32];
      std::snprintf(b, sizeof b, "%g s", level);
      iso_labels.push_back({b, halfway(best->pts)});
    }
  }
  for (const DamSettings& d : m.dams) cased_line(c, L, d.line, kDam, 4);
  for (const PlaceSettings& g : m.gauges) cased_line(c, L, g.points, kGauge, 2.5);
  for (size_t k = 0; k < m.places.size(); ++k) {
    const PlaceSettings& p = m.places[k];
    const bool reached = spec.answers && k < spec.answers->size() && (*spec.answers)[k].reached;
    const uint32_t rgb = reached ? kReached : kDry;
    if (p.kind == PlaceKind::point) {
      cairo_arc(cr, L.px(p.points[0][0]), L.py(p.points[0][1]), 5.5, 0, 2 * M_PI);
      c.color(rgb);
      cairo_fill_preserve(cr);
      c.color(0xFFFFFF);
      cairo_set_line_width(cr, 1.8);
      cairo_stroke(cr);
    } else if (p.kind == PlaceKind::line) {
      cased_line(c, L, p.points, rgb, 3);
    } else {
      path_of(cr, L, p.points, true);
      c.color(rgb, 0.22);
      cairo_fill_preserve(cr);
      c.color(rgb);
      cairo_set_line_width(cr, 2);
      cairo_stroke(cr);
    }
  }
  // Labels last, over everything, each where it overlaps no label placed before it: a
  // point's beside it, a line's at its middle, a polygon's at its vertices' mean; the
  // isochrones' last, and left out where they would overlap.
  std::vector<std::array<double, 4>> boxes;
  auto overlap = [&](const std::array<double, 4>& b) {
    double area = 0;
    for (const auto& o : boxes)
      area += std::max(0.0, std::min(b[2], o[2]) - std::max(b[0], o[0])) * std::max(0.0, std::min(b[3], o[3]) - std::max(b[1], o[1]));
    return area;
  };
  auto label = [&](const std::string& name, double x, double y, double gap, uint32_t rgb, double px, bool optional) {
    if (name.empty()) return;
    const detail::TextSize sz = c.measure(name, px, true);
    // Candidates: right, left, above, below the anchor (x, y), `gap` pixels off.
    const std::array<std::array<double, 2>, 6> at = {{{x + gap, y - sz.h / 2},
                                                      {x - gap - sz.w, y - sz.h / 2},
                                                      {x - sz.w / 2, y - gap - sz.h},
                                                      {x - sz.w / 2, y + gap},
                                                      {x + gap, y - gap - sz.h},
                                                      {x - gap - sz.w, y + gap}}};
    double best_cost = 1e300;
    std::array<double, 4> best{};
    for (const auto& a : at) {
      const std::array<double, 4> b{a[0], a[1], a[0] + sz.w, a[1] + sz.h};
      const double off = (b[0] < L.map_x0 || b[2] > L.map_x1 || b[1] < L.map_y0 || b[3] > L.map_y1) ? 1e6 : 0;
      const double cost = overlap(b) + off;
      if (cost < best_cost) best_cost = cost, best = b;
      if (cost == 0) break;
    }
    if (optional && best_cost > 0) return;
    boxes.push_back(best);
    c.text(best[0], best[1], name, px, rgb, Anchor::left, true, false, 3);
    ++L.labels;
  };
  for (size_t k = 0; k < m.places.size(); ++k) {
    const PlaceSettings& p = m.places[k];
    if (p.kind == PlaceKind::point) {
      label(p.name, L.px(p.points[0][0]), L.py(p.points[0][1]), 9, kText, 13, false);
    } else if (p.kind == PlaceKind::line) {
      const Point2 q = halfway(p.points);
      label(p.name, L.px(q[0]), L.py(q[1]), 5, kText, 13, false);
    } else {
      double sx = 0, sy = 0;
      for (const Point2& v : p.points) sx += v[0], sy += v[1];
      const double n = double(p.points.size());
      label(p.name, L.px(sx / n), L.py(sy / n), 0, kText, 13, false);
    }
  }
  for (const DamSettings& d : m.dams) {
    const Point2 q = halfway(d.line);
    label(d.name.empty() ? "dam" : d.name, L.px(q[0]), L.py(q[1]), 7, kDam, 13, false);
  }
  for (const PlaceSettings& g : m.gauges) {
    const Point2& q = g.points.back();
    label(g.name, L.px(q[0]), L.py(q[1]), 6, kGauge, 13, false);
  }
  const int before = L.labels;
  for (const auto& [text, q] : iso_labels) label(text, L.px(q[0]), L.py(q[1]), 4, kIsochrone, 11, true);
  L.labels = before;  // the isochrones' are not counted
  cairo_restore(cr);
}

// The scale bar (bottom left) and the north arrow (top right), inside the map frame.
void draw_furniture(const Canvas& c, MapLayout& L) {
  cairo_t* cr = c.cr();
  const double map_w = L.map_x1 - L.map_x0;
  // A round length of about a fifth of the map, at least 100 px where the map is wide
  // enough for that.
  const double target = std::min(std::max(0.22 * map_w, 100.0), std::max(20.0, map_w - 40));
  L.scale_m = round_length(target / L.px_per_m);
  const double len = L.scale_m * L.px_per_m, x0 = L.map_x0 + 16, y = L.map_y1 - 22;
  L.scale_x0 = x0, L.scale_x1 = x0 + len, L.scale_y = y;
  const std::string end = length_text(L.scale_m);
  const double tw = c.measure(end, 12).w;
  cairo_rectangle(cr, x0 - 8, y - 26, len + tw / 2 + 20, 40);
  c.color(0xFFFFFF, 0.8);
  cairo_fill(cr);
  for (int k = 0; k < 4; ++k) {
    cairo_rectangle(cr, x0 + k * len / 4, y - 3, len / 4, 6);
    c.color(k % 2 ? 0xFFFFFF : 0x000000);
    cairo_fill(cr);
  }
  cairo_rectangle(cr, x0, y - 3, len, 6);
  c.color(0x000000);
  cairo_set_line_width(cr, 1);
  cairo_stroke(cr);
  c.text(x0, y - 21, "0", 12, kText, Anchor::center);
  if (len >= 90) c.text(x0 + len / 2, y - 21, length_text(L.scale_m / 2), 12, kText, Anchor::center);
  c.text(x0 + len, y - 21, end, 12, kText, Anchor::center);
  // North arrow: north is up on the map (the grid's rows run north).
  const double nx = L.map_x1 - 30, ny = L.map_y0 + 34;
  L.north_x = nx, L.north_y = ny - 18;
  cairo_arc(cr, nx, ny + 2, 20, 0, 2 * M_PI);
  c.color(0xFFFFFF, 0.8);
  cairo_fill(cr);
  cairo_move_to(cr, nx, ny - 18), cairo_line_to(cr, nx + 8, ny + 10), cairo_line_to(cr, nx, ny + 5);
  cairo_close_path(cr);
  c.color(0x000000);
  cairo_fill(cr);
  cairo_move_to(cr, nx, ny - 18), cairo_line_to(cr, nx - 8, ny + 10), cairo_line_to(cr, nx, ny + 5);
  cairo_close_path(cr);
  c.color(0x000000);
  cairo_set_line_width(cr, 1.2);
  cairo_stroke(cr);
  c.text(nx, ny + 6, "N", 11, kText, Anchor::center, true);
}

// The legend panel right of the map: the colour scale, then the symbols drawn.
void draw_legend(const Canvas& c, MapLayout& L, const Model& m, const MapSpec& spec, bool isochrones) {
  cairo_t* cr = c.cr();
  const double x = L.map_x1 + 24;
  double y = L.map_y0 + 4;
  if (spec.values) {
    y += c.text(x, y, spec.legend, 14, kText, Anchor::left, true).h + 8;
    const double bar_h = std::clamp(0.45 * (L.map_y1 - L.map_y0), 120.0, 320.0), bar_w = 22;
    L.ramp_x0 = x, L.ramp_y0 = y, L.ramp_x1 = x + bar_w, L.ramp_y1 = y + bar_h;
    for (int k = 0; k < static_cast<int>(bar_h); ++k) {
      const double f = 1.0 - (k + 0.5) / bar_h;
      c.color(detail::ramp_colour(spec.ramp, f));
      cairo_rectangle(cr, x, y + k, bar_w, 1);
      cairo_fill(cr);
    }
    cairo_rectangle(cr, x + 0.5, y + 0.5, bar_w - 1, bar_h - 1);
    c.color(0x606060);
    cairo_set_line_width(cr, 1);
    cairo_stroke(cr);
    // Ticks at a round step, about five over the range.
    const double span = spec.hi - spec.lo;
    const double step = span > 0 ? round_length(span / 4.5) : 1;
    for (double v = std::ceil(spec.lo / step - 1e-9) * step + 0.0; v <= spec.hi + 1e-9 * step; v += step) {
      const double ty = y + bar_h * (1 - (v - spec.lo) / (span > 0 ? span : 1));
      cairo_move_to(cr, x + bar_w, std::round(ty) + 0.5), cairo_line_to(cr, x + bar_w + 5, std::round(ty) + 0.5);
      cairo_stroke(cr);
      c.text(x + bar_w + 8, ty - 8, value_text(v, step), 12, kText);
    }
    y += bar_h + 26;
  }
  auto entry = [&](const std::string& text, const std::function<void(double, double)>& symbol) {
    symbol(x + 11, y + 9);
    c.text(x + 30, y, text, 12, kText);
    y += 24;
  };
  bool any_reached = false, any_dry = false;
  for (size_t k = 0; k < m.places.size(); ++k) {
    const bool r = spec.answers && k < spec.answers->size() && (*spec.answers)[k].reached;
    (r ? any_reached : any_dry) = true;
  }
  auto dot = [&](uint32_t rgb) {
    return [&c, cr, rgb](double px, double py) {
      cairo_arc(cr, px, py, 5.5, 0, 2 * M_PI);
      c.color(rgb);
      cairo_fill(cr);
    };
  };
  auto bar = [&](uint32_t rgb, double w) {
    return [&c, cr, rgb, w](double px, double py) {
      cairo_move_to(cr, px - 10, py), cairo_line_to(cr, px + 10, py);
      c.color(rgb);
      cairo_set_line_width(cr, w);
      cairo_stroke(cr);
    };
  };
  if (any_reached) entry("place reached by water", dot(kReached));
  if (any_dry) entry("place that stayed dry", dot(kDry));
  if (isochrones) entry("arrival isochrone (s)", bar(kIsochrone, 1.5));
  if (!m.dams.empty()) entry("dam", bar(kDam, 4));
  if (!m.gauges.empty()) entry("discharge gauge", bar(kGauge, 2.5));
}

// The map's world extent: what the raster colours, the places, dams and gauges, with a
// margin of a quarter of their size (at least 12 cells) each side, inside the terrain's
// cells (a half cell beyond the outer samples); the whole terrain when there is nothing.
struct View {
  double x0, y0, x1, y1;
};

View view(const Model& m, const MapSpec& spec) {
  const Heightfield& t = m.terrain;
  const View all{t.x0() - 0.5 * t.dx(), t.y0() - 0.5 * t.dy(), t.x1() + 0.5 * t.dx(), t.y1() + 0.5 * t.dy()};
  double xa = 1e300, xb = -1e300, ya = 1e300, yb = -1e300;
  auto add = [&](double x, double y) { xa = std::min(xa, x), xb = std::max(xb, x), ya = std::min(ya, y), yb = std::max(yb, y); };
  if (spec.values)
    for (int j = 0; j < t.ny(); ++j)
      for (int i = 0; i < t.nx(); ++i) {
        const double val = (*spec.values)[static_cast<size_t>(j) * t.nx() + i];
        if (std::isfinite(val) && val > spec.show_above) add(t.x0() + i * t.dx(), t.y0() + j * t.dy());
      }
  for (const PlaceSettings& p : m.places)
    for (const Point2& q : p.points) add(q[0], q[1]);
  for (const PlaceSettings& p : m.gauges)
    for (const Point2& q : p.points) add(q[0], q[1]);
  for (const DamSettings& d : m.dams)
    for (const Point2& q : d.line) add(q[0], q[1]);
  if (xa > xb) return all;
  const double pad_x = std::max(0.25 * (xb - xa), 12 * t.dx()), pad_y = std::max(0.25 * (yb - ya), 12 * t.dy());
  View v{std::max(all.x0, xa - pad_x), std::max(all.y0, ya - pad_y), std::min(all.x1, xb + pad_x), std::min(all.y1, yb + pad_y)};
  return v;
}

}  // namespace

MapLayout write_flood_map(const std::string& path, const Model& m, const MapSpec& spec) {
  detail::register_gdal();
  detail::QuietGdal quiet;
  const Heightfield& t = m.terrain;
  MapLayout L;
  const View v = view(m, spec);
  L.world_x0 = v.x0;
  L.world_y1 = v.y1;
  const double ww = v.x1 - v.x0, wh = v.y1 - v.y0;
  L.px_per_m = std::min(1100.0 / ww, 820.0 / wh);
  const double mw = std::round(ww * L.px_per_m), mh = std::round(wh * L.px_per_m);
  const double margin = 20, top = 74, panel = 250, footer = 34;
  L.map_x0 = margin, L.map_y0 = top, L.map_x1 = margin + mw, L.map_y1 = top + mh;
  L.width = static_cast<int>(std::max(L.map_x1 + panel, 820.0));  // room for the title beside a narrow map
  L.height = static_cast<int>(std::max(L.map_y1 + footer, top + 560.0));
  Canvas c(L.width, L.height, 0xFAFAF8);
  paint_map(c, L, m, spec);
  draw_features(c, L, m, spec);
  const bool iso = L.isochrone_lines > 0;
  cairo_rectangle(c.cr(), L.map_x0 - 0.5, L.map_y0 - 0.5, mw + 1, mh + 1);
  c.color(0x404040);
  cairo_set_line_width(c.cr(), 1);
  cairo_stroke(c.cr());
  draw_furniture(c, L);
  draw_legend(c, L, m, spec, iso);
  c.text(margin, 14, c.fit(spec.title, 22, L.width - 2 * margin, true), 22, kText, Anchor::left, true);
  c.text(margin, 46, c.fit(spec.subtitle, 13, L.width - 2 * margin), 13, 0x505050);
  L.crs = crs_text(t);
  char grid[96];
  std::snprintf(grid, sizeof grid, "  \u00b7  %d \u00d7 %d cells of %.3g \u00d7 %.3g m  \u00b7  rivulet %s", t.nx(), t.ny(), t.dx(),
                t.dy(), RIVULET_VERSION);
  c.text(margin, L.map_y1 + 9, c.fit(L.crs + grid, 12, L.width - 2 * margin), 12, 0x505050);
  c.write_png(path);
  return L;
}

}  // namespace rivulet
