#include "rivulet/flood.h"

#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <limits>

#include "core/gdal_support.h"
#include "rivulet/io.h"
#include "flood/map.h"
#include "rivulet/plot.h"

namespace rivulet {

namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// Even-odd rule: is (x, y) inside the closed ring?
bool inside_ring(const std::vector<Point2>& ring, double x, double y) {
  bool in = false;
  for (size_t a = 0, b = ring.size() - 1; a < ring.size(); b = a++) {
    const double xa = ring[a][0], ya = ring[a][1], xb = ring[b][0], yb = ring[b][1];
    if ((ya > y) != (yb > y) && x < xa + (y - ya) * (xb - xa) / (yb - ya)) in = !in;
  }
  return in;
}

// A name as a CSV column's prefix: letters, digits and '_' (others become '_'), so
// that "below the breach" reads below_the_breach_depth_m.
std::string column_name(const std::string& name) {
  std::string c = name.empty() ? std::string("unnamed") : name;
  for (char& ch : c)
    if (!std::isalnum(static_cast<unsigned char>(ch)) && ch != '_') ch = '_';
  return c;
}

double ring_area(const std::vector<Point2>& ring) {
  double a = 0;
  for (size_t k = 1; k < ring.size(); ++k) a += ring[k - 1][0] * ring[k][1] - ring[k][0] * ring[k - 1][1];
  return 0.5 * std::abs(a);
}

}  // namespace

FloodRecorder::FloodRecorder(const Model& m, double duration)
    : m_(m), nx_(m.terrain.nx()), ny_(m.terrain.ny()), area_(m.terrain.dx() * m.terrain.dy()) {
  const Heightfield& t = m.terrain;
  interval_ = m.flood.interval;
  gauge_interval_ = m.flood.gauge_interval > 0 ? m.flood.gauge_interval
                                               : std::max(duration / 400.0, m.integrator.dt);
  const size_t n = static_cast<size_t>(nx_) * ny_;
  vol_.assign(n, 0);
  mx_.assign(n, 0);
  my_.assign(n, 0);
  mark_.assign(n, 0);
  depth_.assign(n, 0);
  max_depth_.assign(n, 0);
  arrival_.assign(n, kNaN);
  max_time_.assign(n, kNaN);
  wet_time_.assign(n, 0);
  max_speed_.assign(n, 0);
  auto node = [&](int i, int j) { return static_cast<uint32_t>(j * nx_ + i); };
  auto nearest = [&](double x, double y) {
    const int i = std::clamp(static_cast<int>(std::lround((x - t.x0()) / t.dx())), 0, nx_ - 1);
    const int j = std::clamp(static_cast<int>(std::lround((y - t.y0()) / t.dy())), 0, ny_ - 1);
    return node(i, j);
  };
  for (const PlaceSettings& p : m.places) {
    PlaceCells pc;
    PlaceAnswer a;
    a.name = p.name;
    a.kind = p.kind;
    if (p.kind == PlaceKind::point) {
      // Bilinear weights of the four samples around the point.
      const double u = std::clamp((p.points[0][0] - t.x0()) / t.dx(), 0.0, nx_ - 1.0);
      const double v = std::clamp((p.points[0][1] - t.y0()) / t.dy(), 0.0, ny_ - 1.0);
      const int i = std::min(static_cast<int>(u), nx_ - 2), j = std::min(static_cast<int>(v), ny_ - 2);
      const float fu = static_cast<float>(u - i), fv = static_cast<float>(v - j);
      pc.cells = {node(i, j), node(i + 1, j), node(i, j + 1), node(i + 1, j + 1)};
      pc.weights = {(1 - fu) * (1 - fv), fu * (1 - fv), (1 - fu) * fv, fu * fv};
      GaugeSeries g;
      g.name = p.name;
      g.x = p.points[0][0];
      g.y = p.points[0][1];
      gauges_.push_back(g);
      gauge_place_.push_back(answers_.size());
    } else if (p.kind == PlaceKind::line) {
      // The samples nearest to points every half cell along the line.
      walk_polyline(p.points, 0.5 * std::min(t.dx(), t.dy()),
                    [&](double x, double y, double) { pc.cells.push_back(nearest(x, y)); });
      a.size = polyline_length(p.points);
    } else {
      double xa = 1e300, xb = -1e300, ya = 1e300, yb = -1e300;
      for (const Point2& q : p.points) {
        xa = std::min(xa, q[0]), xb = std::max(xb, q[0]), ya = std::min(ya, q[1]), yb = std::max(yb, q[1]);
      }
      const int i0 = std::max(0, static_cast<int>(std::floor((xa - t.x0()) / t.dx())));
      const int i1 = std::min(nx_ - 1, static_cast<int>(std::ceil((xb - t.x0()) / t.dx())));
      const int j0 = std::max(0, static_cast<int>(std::floor((ya - t.y0()) / t.dy())));
      const int j1 = std::min(ny_ - 1, static_cast<int>(std::ceil((yb - t.y0()) / t.dy())));
      for (int j = j0; j <= j1; ++j)
        for (int i = i0; i <= i1; ++i)
          if (inside_ring(p.points, t.x0() + i * t.dx(), t.y0() + j * t.dy())) pc.cells.push_back(node(i, j));
      // A polygon smaller than a cell still answers, for the sample nearest its vertices' mean.
      if (pc.cells.empty()) {
        double cx = 0, cy = 0;
        for (size_t k = 0 ; k + 1 < p.points.size(); ++k) cx += p.points[k][0], cy += p.points[k][1];
        const double c = static_cast<double>(p.points.size() - 1);
        pc.cells.push_back(nearest(cx / c, cy / c));
      }
      a.size = ring_area(p.points);
    }
    if (p.kind != PlaceKind::point) {
      std::sort(pc.cells.begin(), pc.cells.end());
      pc.cells.erase(std::unique(pc.cells.begin(), pc.cells.end()), pc.cells.end());
    }
    place_cells_.push_back(std::move(pc));
    answers_.push_back(a);
  }
}

double FloodRecorder::point_value(const std::vector<float>& field, const PlaceCells& pc) const {
  double v = 0;
  for (size_t q = 0; q < pc.cells.size(); ++q) v += pc.weights[q] * field[pc.cells[q]];
  return v;
}

void FloodRecorder::after_step(const Particles& p, double t) {
  if (!sampled_ || t >= next_sample_ - 1e-9) sample(p, t);
}

void FloodRecorder::finish(const Particles& p, double t) {
  if (!sampled_ || t > last_t_) sample(p, t);
}

double FloodRecorder::deposit(const Particles& p) {
  const Heightfield& tr = m_.terrain;
  // Clear the last sample's cells, then deposit every particle.
  for (uint32_t c : touched_) {
    vol_[c] = mx_[c] = my_[c] = 0;
    depth_[c] = 0;
    mark_[c] = 0;
  }
  touched_.clear();
  const double ix = 1.0 / tr.dx(), iy = 1.0 / tr.dy();
  double pv = 0;
  for (size_t k = 0; k < p.size(); ++k) {
    const double v = particle_volume(p.radius[k]);
    pv += v;
    const double u = std::clamp((p.x[k] - tr.x0()) * ix, 0.0, nx_ - 1.0);
    const double w = std::clamp((p.y[k] - tr.y0()) * iy, 0.0, ny_ - 1.0);
    const int i = std::min(static_cast<int>(u), nx_ - 2), j = std::min(static_cast<int>(w), ny_ - 2);
    const double fu = u - i, fv = w - j;
    const uint32_t c0 = static_cast<uint32_t>(j * nx_ + i);
    const uint32_t cells[4] = {c0, c0 + 1, c0 + static_cast<uint32_t>(nx_), c0 + static_cast<uint32_t>(nx_) + 1};
    const double wt[4] = {(1 - fu) * (1 - fv), fu * (1 - fv), (1 - fu) * fv, fu * fv};
    for (int q = 0; q < 4; ++q) {
      const uint32_t c = cells[q];
      if (wt[q] <= 0) continue;
      if (!mark_[c]) {
        mark_[c] = 1;
        touched_.push_back(c);
      }
      vol_[c] += v * wt[q];
      mx_[c] += v * wt[q] * p.vx[k];
      my_[c] += v * wt[q] * p.vy[k];
    }
  }
  return pv;
}

double FloodRecorder::update_cells(double t, double dt, size_t& wet) {
  // Per-cell answers: first arrival, maximum depth and its time, time wet, speed.
  const double thr = m_.flood.threshold;
  double gv = 0;
  for (uint32_t c : touched_) {
    gv += vol_[c];
    const double d = vol_[c] / area_;
    depth_[c] = static_cast<float>(d);
    if (d > thr) {
      ++wet;
      if (std::isnan(arrival_[c])) arrival_[c] = static_cast<float>(t);
      wet_time_[c] += static_cast<float>(dt);
      const double speed = std::hypot(mx_[c], my_[c]) / vol_[c];
      max_speed_[c] = std::max(max_speed_[c], static_cast<float>(speed));
    }
    if (d > max_depth_[c]) {
      max_depth_[c] = static_cast<float>(d);
      max_time_[c] = static_cast<float>(t);
    }
  }
  return gv;
}

void FloodRecorder::update_places(double t, double dt) {
  // Places: the depth at a point, the deepest of a line's or polygon's samples; wet
  // over the interval since the last sample when wet at its end, as the cells are.
  const double thr = m_.flood.threshold;
  for (size_t k = 0; k < answers_.size(); ++k) {
    PlaceAnswer& a = answers_[k];
    const PlaceCells& pc = place_cells_[k];
    double d = 0;
    if (a.kind == PlaceKind::point) {
      d = point_value(depth_, pc);
    } else {
      for (uint32_t c : pc.cells) d = std::max(d, static_cast<double>(depth_[c]));
    }
    if (d > thr && !a.reached) {
      a.reached = true;
      a.first_arrival_s = t;
    }
    if (d > thr) a.wet_duration_s += dt;
    a.max_depth_m = std::max(a.max_depth_m, d);
  }
}

void FloodRecorder::record_gauges(double t) {
  const Heightfield& tr = m_.terrain;
  gauge_times_.push_back(t);
  for (size_t g = 0; g < gauges_.size(); ++g) {
    const PlaceCells& pc = place_cells_[gauge_place_[g]];
    const double d = point_value(depth_, pc);
    double v = 0, qx = 0, qy = 0;
    for (size_t q = 0; q < pc.cells.size(); ++q) {
      v += pc.weights[q] * vol_[pc.cells[q]];
      qx += pc.weights[q] * mx_[pc.cells[q]];
      qy += pc.weights[q] * my_[pc.cells[q]];
    }
    GaugeSeries& s = gauges_[g];
    s.depth.push_back(d);
    s.level.push_back(tr.height(static_cast<float>(s.x), static_cast<float>(s.y)) + d);
    s.speed.push_back(v > 0 ? std::hypot(qx, qy) / v : 0.0);
  }
  if (next_gauge_ <= t + 1e-9) next_gauge_ = next_due(next_gauge_, gauge_interval_, t);
}

// The dense fields in full; of the last sample's deposit only its cells (the rest is
// zero), so that a checkpoint holds five floats a terrain sample.
void FloodRecorder::save(ArchiveWriter& a) const {
  a.tag("flood");
  a.pod(next_sample_), a.pod(next_gauge_), a.pod(last_t_), a.pod(sampled_), a.pod(samples_);
  a.pod(particle_volume_), a.pod(grid_volume_), a.pod(max_error_), a.pod(max_wet_area_);
  a.vec(touched_);
  std::vector<double> vol, mx, my;
  std::vector<float> depth;
  for (uint32_t c : touched_) vol.push_back(vol_[c]), mx.push_back(mx_[c]), my.push_back(my_[c]), depth.push_back(depth_[c]);
  a.vec(vol), a.vec(mx), a.vec(my), a.vec(depth);
  for (const auto* f : {&max_depth_, &arrival_, &max_time_, &wet_time_, &max_speed_}) a.vec(*f);
  a.pod<uint64_t>(answers_.size());
  for (const PlaceAnswer& p : answers_) a.pod(p.reached), a.pod(p.first_arrival_s), a.pod(p.max_depth_m), a.pod(p.wet_fraction), a.pod(p.wet_duration_s);
  a.vec(gauge_times_);
  a.pod<uint64_t>(gauges_.size());
  for (const GaugeSeries& g : gauges_) a.vec(g.depth), a.vec(g.level), a.vec(g.speed);
}

void FloodRecorder::load(ArchiveReader& a) {
  a.tag("flood");
  a.pod(next_sample_), a.pod(next_gauge_), a.pod(last_t_), a.pod(sampled_), a.pod(samples_);
  a.pod(particle_volume_), a.pod(grid_volume_), a.pod(max_error_), a.pod(max_wet_area_);
  const size_t n = vol_.size();
  std::vector<uint32_t> touched;
  a.vec(touched);
  std::vector<double> vol, mx, my;
  std::vector<float> depth;
  a.vec(vol), a.vec(mx), a.vec(my), a.vec(depth);
  const size_t t = touched.size();
  if (vol.size() != t || mx.size() != t || my.size() != t || depth.size() != t) a.fail("flood cells without their values");
  for (uint32_t c : touched)
    if (c >= n) a.fail("flood cells outside the terrain's grid");
  for (uint32_t c : touched_) vol_[c] = mx_[c] = my_[c] = 0, depth_[c] = 0, mark_[c] = 0;
  touched_ = touched;
  for (size_t k = 0; k < touched_.size(); ++k) {
    const uint32_t c = touched_[k];
    vol_[c] = vol[k], mx_[c] = mx[k], my_[c] = my[k], depth_[c] = depth[k], mark_[c] = 1;
  }
  for (auto* f : {&max_depth_, &arrival_, &max_time_, &wet_time_, &max_speed_}) {
    a.vec(*f);
    if (f->size() != n) a.fail("a flood field of another size than the terrain's grid");
  }
  if (a.get<uint64_t>() != answers_.size()) a.fail("another number of places than the scene's");
  for (PlaceAnswer& p : answers_) a.pod(p.reached), a.pod(p.first_arrival_s), a.pod(p.max_depth_m), a.pod(p.wet_fraction), a.pod(p.wet_duration_s);
  a.vec(gauge_times_);
  if (a.get<uint64_t>() != gauges_.size()) a.fail("another number of gauges than the scene's");
  for (GaugeSeries& g : gauges_) a.vec(g.depth), a.vec(g.level), a.vec(g.speed);
}

void FloodRecorder::sample(const Particles& p, double t) {
  const double dt = sampled_ ? t - last_t_ : 0.0;
  const double pv = deposit(p);
  size_t wet = 0;
  const double gv = update_cells(t, dt, wet);
  particle_volume_ = pv;
  grid_volume_ = gv;
  if (pv > 0) max_error_ = std::max(max_error_, std::abs(gv - pv) / pv);
  max_wet_area_ = std::max(max_wet_area_, static_cast<double>(wet) * area_);
  update_places(t, dt);
  // Gauges, at their own interval.
  if (!gauges_.empty() && (!sampled_ || t >= next_gauge_ - 1e-9)) record_gauges(t);
  if (interval_ > 0 && next_sample_ <= t + 1e-9) next_sample_ = next_due(next_sample_, interval_, t);
  last_t_ = t;
  sampled_ = true;
  ++samples_;
}

FloodReport FloodRecorder::report() const {
  FloodReport r;
  r.threshold_m = m_.flood.threshold;
  r.samples = samples_;
  r.places = answers_;
  // Wet share of each line or polygon: its samples that were ever wet.
  for (size_t k = 0; k < r.places.size(); ++k) {
    const PlaceCells& pc = place_cells_[k];
    if (r.places[k].kind == PlaceKind::point) {
      r.places[k].wet_fraction = r.places[k].reached ? 1 : 0;
      continue;
    }
    size_t wet = 0;
    for (uint32_t c : pc.cells) wet += !std::isnan(arrival_[c]);
    r.places[k].wet_fraction = pc.cells.empty() ? 0 : double(wet) / double(pc.cells.size());
  }
  r.gauge_times = gauge_times_;
  r.gauges = gauges_;
  r.particle_volume_m3 = particle_volume_;
  r.grid_volume_m3 = grid_volume_;
  r.max_grid_volume_error = max_error_;
  r.max_wet_area_m2 = max_wet_area_;
  size_t ever = 0;
  for (float a : arrival_) ever += !std::isnan(a);
  r.ever_wet_area_m2 = static_cast<double>(ever) * area_;
  return r;
}

void write_geotiff(const std::string& path, const Heightfield& grid, const std::vector<float>& values,
                   double nodata, const std::string& description, const std::string& unit) {
  using namespace detail;
  register_gdal();
  QuietGdal quiet;
  GDALDriver* drv = GetGDALDriverManager()->GetDriverByName("GTiff");
  if (!drv) throw UserError(path, "this GDAL build lacks the GTiff driver");
  const int nx = grid.nx(), ny = grid.ny();
  const auto gt = grid.grid_geotransform();
  // Rows in the file run from gt[3] along gt[5]: north first when gt[5] < 0.
  const bool flip_rows = gt[5] < 0, flip_cols = gt[1] < 0;
  std::vector<float> rows(values.size());
  for (int r = 0; r < ny; ++r)
    for (int c = 0; c < nx; ++c) {
      const int j = flip_rows ? ny - 1 - r : r, i = flip_cols ? nx - 1 - c : c;
      const float v = values[static_cast<size_t>(j) * nx + i];
      rows[static_cast<size_t>(r) * nx + c] = std::isnan(v) ? static_cast<float>(nodata) : v;
    }
  const std::string tmp = path + ".tmp" + std::to_string(::getpid());
  char** opts = nullptr;
  opts = CSLSetNameValue(opts, "COMPRESS", "DEFLATE");
  DatasetPtr ds(drv->Create(tmp.c_str(), nx, ny, 1, GDT_Float32, opts));
  CSLDestroy(opts);
  auto fail = [&](const std::string& what) {
    const std::string why = gdal_suffix();
    ds.reset();
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    throw UserError(path, what + why);
  };
  if (!ds) fail("cannot create the GeoTIFF; expected a writable directory");
  double g[6] = {gt[0], gt[1], gt[2], gt[3], gt[4], gt[5]};
  ds->SetGeoTransform(g);
  if (!grid.projection_wkt.empty()) ds->SetProjection(grid.projection_wkt.c_str());
  GDALRasterBand* b = ds->GetRasterBand(1);
  b->SetNoDataValue(nodata);
  if (!description.empty()) b->SetDescription(description.c_str());
  if (!unit.empty()) b->SetUnitType(unit.c_str());
  if (b->RasterIO(GF_Write, 0, 0, nx, ny, rows.data(), nx, ny, GDT_Float32, 0, 0, nullptr) != CE_None)
    fail("cannot write the GeoTIFF's pixels");
  ds.reset();  // closes and flushes
  if (CPLGetLastErrorType() == CE_Failure || CPLGetLastErrorType() == CE_Fatal) fail("writing the GeoTIFF failed");
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    throw UserError(path, "cannot move the GeoTIFF into place: " + ec.message());
  }
}

FloodReport FloodRecorder::write(const std::string& dir) const {
  FloodReport r = report();
  write_rasters(dir, r);
  write_gauges(dir, r);
  return r;
}

namespace {

// DIR/flood, made if missing.
std::filesystem::path flood_dir(const std::string& dir) {
  const std::filesystem::path fd = std::filesystem::path(dir) / "flood";
  std::error_code ec;
  std::filesystem::create_directories(fd, ec);
  if (ec) throw UserError(fd.string(), "cannot create the flood directory: " + ec.message());
  return fd;
}

}  // namespace

void FloodRecorder::write_rasters(const std::string& dir, FloodReport& r) const {
  const std::filesystem::path fd = flood_dir(dir);
  const double nodata = -9999;
  auto tif = [&](const char* name, const std::vector<float>& v, const char* what, const char* unit) {
    write_geotiff((fd / name).string(), m_.terrain, v, nodata, what, unit);
    r.files.push_back(std::string("flood/") + name);
  };
  tif("max_depth.tif", max_depth_, "largest water depth over the run", "m");
  tif("arrival_time.tif", arrival_, "time the cell first got wet (depth above the threshold)", "s");
  tif("max_depth_time.tif", max_time_, "time of the largest depth", "s");
  tif("wet_duration.tif", wet_time_, "time the cell was wet", "s");
  tif("max_speed.tif", max_speed_, "largest depth-averaged speed while wet", "m/s");
  write_maps(fd, r);
}

void FloodRecorder::write_maps(const std::filesystem::path& fd, FloodReport& r) const {
  const double thr = m_.flood.threshold, end = last_t_;
  size_t reached = 0;
  for (const PlaceAnswer& a : r.places) reached += a.reached;
  char sub[256];
  std::snprintf(sub, sizeof sub, "%.4g s simulated; wet: deeper than %.3g m%s", end, thr,
                r.places.empty() ? "" : "; places reached: ");
  std::string subtitle = sub;
  if (!r.places.empty()) subtitle += std::to_string(reached) + " of " + std::to_string(r.places.size());
  auto largest = [](const std::vector<float>& v) {
    double hi = 0;
    for (float x : v)
      if (std::isfinite(x)) hi = std::max(hi, double(x));
    return hi;
  };
  auto map = [&](const char* name, const std::string& what, const char* legend, const std::vector<float>& v, double show_above,
                 double hi, std::vector<uint32_t> ramp, bool isochrones) {
    MapSpec s;
    s.title = m_.name + ": " + what;
    s.subtitle = subtitle;
    s.legend = legend;
    s.values = &v;
    s.show_above = show_above;
    s.lo = 0;
    s.hi = hi > 0 ? hi : 1;
    s.ramp = std::move(ramp);
    if (isochrones) s.arrival = &arrival_, s.isochrones = isochrone_times(end);
    s.answers = &r.places;
    write_flood_map((fd / name).string(), m_, s);
    r.files.push_back(std::string("flood/") + name);
  };
  const double dmax = largest(max_depth_);
  map("map.png", "largest water depth and arrival", "largest depth (m)", max_depth_, thr, dmax, depth_ramp(), true);
  map("max_depth.png", "largest water depth", "largest depth (m)", max_depth_, thr, dmax, depth_ramp(), false);
  map("arrival_time.png", "time the water arrived", "arrival (s)", arrival_, -1, end, time_ramp(), false);
  map("max_depth_time.png", "time of the largest depth", "time (s)", max_time_, -1, end, time_ramp(), false);
  map("wet_duration.png", "time under water", "wet for (s)", wet_time_, 0, end, duration_ramp(), false);
  map("max_speed.png", "largest speed", "speed (m/s)", max_speed_, 0, largest(max_speed_), speed_ramp(), false);
}

void FloodRecorder::write_gauges(const std::string& dir, FloodReport& r) const {
  if (gauges_.empty()) return;
  const std::filesystem::path fd = flood_dir(dir);
  {
    write_atomic((fd / "gauges.csv").string(), [&](std::ostream& out) {
      out << "time_s";
      for (const GaugeSeries& g : gauges_) {
        const std::string c = column_name(g.name);
        out << ',' << c << "_depth_m," << c << "_level_m," << c << "_speed_m_s";
      }
      out << '\n';
      char b[64];
      for (size_t k = 0; k < gauge_times_.size(); ++k) {
        std::snprintf(b, sizeof b, "%.4f", gauge_times_[k]);
        out << b;
        for (const GaugeSeries& g : gauges_) {
          std::snprintf(b, sizeof b, ",%.5f,%.4f,%.4f", g.depth[k], g.level[k], g.speed[k]);
          out << b;
        }
        out << '\n';
      }
    });
    r.files.push_back("flood/gauges.csv");
    PlotSpec ps;
    ps.title = m_.name + ": depth at the gauges";
    ps.x_label = "time (s)";
    ps.y_label = "depth (m)";
    for (const GaugeSeries& g : gauges_) {
      PlotSeries s;
      s.label = g.name;
      s.x = gauge_times_;
      s.y = g.depth;
      ps.series.push_back(std::move(s));
    }
    write_line_plot_png(ps, (fd / "gauges.png").string());
    r.files.push_back("flood/gauges.png");
  }
}

}  // namespace rivulet

namespace rivulet {

DischargeRecorder::DischargeRecorder(const Model& m, double duration)
    : m_(m), band_(std::max(double(m.sph.h), 2.0 * double(m.max_radius))), rho0_(m.sph.rest_density) {
  interval_ = m.flood.gauge_interval > 0 ? m.flood.gauge_interval : std::max(duration / 400.0, m.integrator.dt);
  accum_.assign(m.gauges.size(), 0.0);
  q_.resize(m.gauges.size());
}

double DischargeRecorder::instant(const Particles& p, size_t g) const {
  const std::vector<Point2>& pts = m_.gauges[g].points;
  // The gauge's box widened by the band: most particles are rejected by it alone.
  double xa = 1e300, xb = -1e300, ya = 1e300, yb = -1e300;
  for (const Point2& q : pts) xa = std::min(xa, q[0]), xb = std::max(xb, q[0]), ya = std::min(ya, q[1]), yb = std::max(yb, q[1]);
  xa -= band_, xb += band_, ya -= band_, yb += band_;
  double flux = 0;
  for (size_t k = 0; k < p.size(); ++k) {
    const double x = p.x[k], y = p.y[k];
    if (x < xa || x > xb || y < ya || y > yb) continue;
    // The nearest segment whose band holds the particle (its foot on the segment).
    double best = band_, vn = 0;
    bool in = false;
    for (size_t v = 1; v < pts.size(); ++v) {
      const double ax = pts[v - 1][0], ay = pts[v - 1][1], ex = pts[v][0] - ax, ey = pts[v][1] - ay;
      const double len = std::hypot(ex, ey);
      if (len <= 0) continue;
      const double ux = ex / len, uy = ey / len;
      const double along = (x - ax) * ux + (y - ay) * uy;
      if (along < 0 || along > len) continue;
      const double across = std::abs((x - ax) * uy - (y - ay) * ux);
      if (across > best) continue;
      best = across;
      in = true;
      vn = p.vx[k] * uy - p.vy[k] * ux;  // the right-hand normal (uy, -ux)
    }
    if (in) flux += double(p.mass[k]) / rho0_ * vn;
  }
  return flux / (2.0 * band_);
}

void DischargeRecorder::row(const State& s) {
  const double span = s.time - row_start_;
  times_.push_back(s.time);
  for (size_t g = 0; g < accum_.size(); ++g) {
    q_[g].push_back(span > 0 ? accum_[g] / span : instant(s.p, g));
    accum_[g] = 0;
  }
  row_start_ = s.time;
  VolumeBalanceRow b;
  b.time_s = s.time;
  b.initial = initial_;
  b.emitted = s.counters.volume_emitted - s.reservoir_volume;
  for (size_t k = 0; k < s.p.size(); ++k) b.stored += double(s.p.mass[k]) / rho0_;
  b.out = s.counters.outflow_volume;
  b.absorbed = s.counters.volume_absorbed;
  b.removed = s.counters.volume_removed;
  balance_.push_back(b);
  if (next_row_ <= s.time + 1e-9) next_row_ = next_due(next_row_, interval_, s.time);
}

void DischargeRecorder::after_step(const State& s) {
  if (!started_) {
    // The first call, at the run's start: the particles there (the reservoirs' fill,
    // which the counters count as emitted, and any a program placed itself), less what
    // the sources emitted before (nothing, unless the state was stepped already).
    double v = 0;
    for (size_t k = 0; k < s.p.size(); ++k) v += double(s.p.mass[k]) / rho0_;
    initial_ = v - (s.counters.volume_emitted - s.reservoir_volume) + s.counters.outflow_volume[0] +
               s.counters.outflow_volume[1] +
               s.counters.outflow_volume[2] + s.counters.outflow_volume[3] + s.counters.volume_absorbed +
               s.counters.volume_removed;
    started_ = true;
    last_t_ = row_start_ = s.time;
    row(s);
    return;
  }
  const double dt = s.time - last_t_;
  for (size_t g = 0; g < accum_.size(); ++g) accum_[g] += instant(s.p, g) * dt;
  last_t_ = s.time;
  if (s.time >= next_row_ - 1e-9) row(s);
}

void DischargeRecorder::finish(const State& s) {
  if (!started_ || times_.empty() || s.time > times_.back()) {
    if (!started_) after_step(s);
    else row(s);
  }
}

void DischargeRecorder::save(ArchiveWriter& a) const {
  a.tag("discharge");
  a.pod(next_row_), a.pod(last_t_), a.pod(row_start_), a.pod(initial_), a.pod(started_);
  a.vec(accum_), a.vec(times_);
  for (const auto& q : q_) a.vec(q);
  a.vec(balance_);
}

void DischargeRecorder::load(ArchiveReader& a) {
  a.tag("discharge");
  a.pod(next_row_), a.pod(last_t_), a.pod(row_start_), a.pod(initial_), a.pod(started_);
  a.vec(accum_), a.vec(times_);
  if (accum_.size() != q_.size()) a.fail("another number of discharge gauges than the scene's");
  for (auto& q : q_) {
    a.vec(q);
    if (q.size() != times_.size()) a.fail("a discharge series without its times");
  }
  a.vec(balance_);
  if (balance_.size() != times_.size()) a.fail("a volume balance without its times");
}

void DischargeRecorder::write(const std::string& dir, std::vector<std::string>& files) const {
  const std::filesystem::path fd = flood_dir(dir);
  // A table of `rows` rows: the time, then the row's values.
  auto table = [&](const char* name, const std::string& header, size_t rows,
                   const std::function<std::vector<double>(size_t)>& row) {
    write_atomic((fd / name).string(), [&](std::ostream& out) {
      out << header << '\n';
      char b[64];
      for (size_t k = 0; k < rows; ++k) {
        const std::vector<double> v = row(k);
        for (size_t c = 0; c < v.size(); ++c) {
          std::snprintf(b, sizeof b, c == 0 ? "%.4f" : ",%.6g", v[c]);
          out << b;
        }
        out << '\n';
      }
    });
    files.push_back(std::string("flood/") + name);
  };
  if (!q_.empty()) {
    std::string header = "time_s";
    for (const PlaceSettings& g : m_.gauges) header += "," + column_name(g.name) + "_m3_s";
    table("discharge.csv", header, times_.size(), [&](size_t k) {
      std::vector<double> v{times_[k]};
      for (const auto& q : q_) v.push_back(q[k]);
      return v;
    });
    PlotSpec ps;
    ps.title = m_.name + ": discharge through the gauges";
    ps.x_label = "time (s)";
    ps.y_label = "discharge (m\u00b3/s)";
    for (size_t g = 0; g < q_.size(); ++g) {
      PlotSeries s;
      s.label = m_.gauges[g].name;
      s.x = times_;
      s.y = q_[g];
      ps.series.push_back(std::move(s));
    }
    // The hydrographs' inflow beside them, dashed: what the tables send in.
    for (const HydrographSettings& h : m_.hydrographs) {
      PlotSeries s;
      s.label = "inflow: " + h.name;
      s.dashed = true;
      s.x = times_;
      for (double t : times_) s.y.push_back(h.flow(t));
      ps.series.push_back(std::move(s));
    }
    write_line_plot_png(ps, (fd / "discharge.png").string());
    files.push_back("flood/discharge.png");
  }
  table("volume_balance.csv",
        "time_s,initial_m3,emitted_m3,stored_m3,out_west_m3,out_east_m3,out_south_m3,out_north_m3,absorbed_m3,"
        "removed_m3,residual_m3",
        balance_.size(), [&](size_t k) {
          const VolumeBalanceRow& r = balance_[k];
          return std::vector<double>{r.time_s, r.initial, r.emitted, r.stored, r.out[0], r.out[1], r.out[2], r.out[3],
                                     r.absorbed, r.removed, r.residual()};
        });
  PlotSpec ps;
  ps.title = m_.name + ": volume balance";
  ps.x_label = "time (s)";
  ps.y_label = "volume (m\u00b3)";
  auto series = [&](const char* label, auto get) {
    PlotSeries s;
    s.label = label;
    for (const VolumeBalanceRow& r : balance_) s.x.push_back(r.time_s), s.y.push_back(get(r));
    ps.series.push_back(std::move(s));
  };
  series("in (initial + emitted)", [](const VolumeBalanceRow& r) { return r.initial + r.emitted; });
  series("stored", [](const VolumeBalanceRow& r) { return r.stored; });
  series("out through the edges", [](const VolumeBalanceRow& r) { return r.out[0] + r.out[1] + r.out[2] + r.out[3]; });
  series("absorbed by sinks", [](const VolumeBalanceRow& r) { return r.absorbed; });
  write_line_plot_png(ps, (fd / "volume_balance.png").string());
  files.push_back("flood/volume_balance.png");
}

}  // namespace rivulet
