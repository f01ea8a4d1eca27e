// rivulet terrain: a regular height field with bilinear queries, generators and raster import.
#pragma once

#include <algorithm>
#include <array>
#include <string>
#include <vector>

#include "rivulet/core.h"

namespace rivulet {

/// A regular grid of heights (m). Sample (i, j) lies at world
/// (x0 + i*dx, y0 + j*dy); i runs east, j runs north. Between samples the
/// surface is the bilinear interpolant. Hole cells (nodata under the "hole"
/// policy) are stored at hole_height(), far below the valid terrain.
class Heightfield {
 public:
  Heightfield() = default;
  /// nx, ny >= 2 samples; dx, dy > 0 (m); heights row-major, j*nx + i (m).
  /// NaN samples become holes, stored at hole_height().
  Heightfield(int nx, int ny, double dx, double dy, double x0, double y0,
              std::vector<float> heights);

  int nx() const { return nx_; }
  int ny() const { return ny_; }
  double dx() const { return dx_; }  ///< cell size east (m)
  double dy() const { return dy_; }  ///< cell size north (m)
  double x0() const { return x0_; }  ///< world x of sample column 0 (m)
  double y0() const { return y0_; }  ///< world y of sample row 0 (m)
  double x1() const { return x0_ + (nx_ - 1) * dx_; }  ///< world x of the last column (m)
  double y1() const { return y0_ + (ny_ - 1) * dy_; }  ///< world y of the last row (m)
  /// Sample height (m), i in [0, nx), j in [0, ny).
  float at(int i, int j) const { return h_[static_cast<size_t>(j) * nx_ + i]; }
  const std::vector<float>& heights() const { return h_; }
  /// Lowest and highest valid (non-hole) sample (m).
  float min_height() const { return min_; }
  float max_height() const { return max_; }
  /// Height stored in hole cells (m): max(100 m, relief) below the lowest valid sample.
  float hole_height() const { return hole_; }
  /// True when (x, y) lies inside the sampled extent.
  bool contains(float x, float y) const {
    return x >= x0_ && x <= x1() && y >= y0_ && y <= y1();
  }
  /// Bilinear height at world (x, y) (m); clamped to the border outside the extent.
  float height(float x, float y) const;
  /// Height and its gradient (dh/dx, dh/dy) at (x, y).
  float height_grad(float x, float y, float& gx, float& gy) const;
  /// Unit upward surface normal at (x, y).
  Vec3 normal(float x, float y) const;
  /// Lowest and highest sample in the world rectangle [xa, xb] x [ya, yb].
  std::array<float, 2> min_max(float xa, float ya, float xb, float yb) const;
  /// Upper bound of |grad h| over the whole surface (dimensionless): a Lipschitz
  /// constant, so |h(p) - h(q)| <= slope_bound() * |p - q| horizontally.
  float slope_bound() const { return slope_bound_; }
  /// A Lipschitz constant of the height over the world rectangle [xa, xb] x [ya, yb]
  /// (any corner order): |h(p) - h(q)| <= bound * |p - q| for p, q in it. Taken over
  /// tiles of cells, so at most slope_bound() and usually far smaller on gentle ground.
  float slope_bound(float xa, float ya, float xb, float yb) const;
  /// First contact of a sphere of radius r moving on the segment a -> b with the
  /// surface, exact for the bilinear surface (each piece of the path between grid
  /// lines is checked where its clearance is lowest), located by bisection:
  /// returns t in [0, 1] of the last position found clear of the surface
  /// (within `iterations` bisection steps of the contact, fewer once the bracket is
  /// shorter than `tolerance` m along the path), or -1 when the path stays clear.
  /// Contact means centre height < surface height + r.
  float first_contact(Vec3 a, Vec3 b, float r, int iterations = 12, float tolerance = 0) const;
  /// Vertical clearance of a sphere: z - r - height(x, y) (m); negative when inside.
  float clearance(Vec3 p, float r) const { return p.z - r - height(p.x, p.y); }
  /// The samples as the lookups read them, for batched lookups that must agree with
  /// height() to the last bit: sample (i, j) is h[j * nx + i], and world x maps to the
  /// grid coordinate (x - x0) * inv_dx.
  struct Samples {
    const float* h;
    int nx, ny;
    double x0, y0, inv_dx, inv_dy;
  };
  Samples samples() const { return {h_.data(), nx_, ny_, x0_, y0_, inv_dx_, inv_dy_}; }

  /// Optional georeference carried from a raster: GDAL geotransform and WKT.
  std::array<double, 6> geotransform{0, 1, 0, 0, 0, 1};
  std::string projection_wkt;
  bool geographic = false;  ///< source raster was in degrees (projected here to metres)
  bool georeferenced = false;  ///< read from a raster: geotransform and projection_wkt hold its georeference
  int stride = 1;           ///< source pixels per sample (the raster's stride)
  /// The GDAL geotransform of this height field's own sample grid, north row first:
  /// sample (i, j) is the pixel whose centre is the sample. From a raster, its
  /// georeference (crop and stride applied); generated terrains use world metres.
  std::array<double, 6> grid_geotransform() const;
  /// World coordinates are metres from the crop centre: world x = (X - map_origin[0]) *
  /// map_scale[0] for a map coordinate X in the geotransform's units (likewise y).
  std::array<double, 2> map_origin{0, 0};
  std::array<double, 2> map_scale{1, 1};
  double world_x(double map_x) const { return (map_x - map_origin[0]) * map_scale[0]; }
  double world_y(double map_y) const { return (map_y - map_origin[1]) * map_scale[1]; }
  double map_x(double world_x) const { return map_origin[0] + world_x / map_scale[0]; }
  double map_y(double world_y) const { return map_origin[1] + world_y / map_scale[1]; }

 private:
  /// The cell under (x, y), clamped to the extent: its lower-left sample and the
  /// fractions fu, fv across it.
  struct Cell {
    const float* r0;
    float fu, fv;
  };
  Cell cell_at(float x, float y) const;
  void finish();
  int nx_ = 0, ny_ = 0;
  double dx_ = 1, dy_ = 1, x0_ = 0, y0_ = 0, inv_dx_ = 1, inv_dy_ = 1;
  std::vector<float> h_;
  float min_ = 0, max_ = 0, hole_ = -100, slope_bound_ = 0;
  static constexpr int kTile = 8;   // cells per slope tile side
  int tiles_x_ = 0, tiles_y_ = 0;
  std::vector<float> tile_slope_;   // per tile: the largest cell Lipschitz constant
};

// Bilinear lookups, inline: the collision tests call them many times per particle.
inline Heightfield::Cell Heightfield::cell_at(float x, float y) const {
  const double u = std::clamp((x - x0_) * inv_dx_, 0.0, double(nx_ - 1));
  const double v = std::clamp((y - y0_) * inv_dy_, 0.0, double(ny_ - 1));
  const int i = std::min(static_cast<int>(u), nx_ - 2);
  const int j = std::min(static_cast<int>(v), ny_ - 2);
  return {&h_[static_cast<size_t>(j) * nx_ + i], static_cast<float>(u - i), static_cast<float>(v - j)};
}

namespace detail {

// One cell's bilinear surface, from its corners h00 (lower left), h10, h01, h11 at the
// fractions (u, v) across it, for one value or a vector of them (GCC vector types):
// Heightfield's lookups and the terrain pass's vector lanes share these, so that they
// agree to the last bit.
template <typename V>
inline V cell_height(V h00, V h10, V h01, V h11, V u, V v) {
  const V a = h00 + (h10 - h00) * u, b = h01 + (h11 - h01) * u;
  return a + (b - a) * v;
}

// The height's slopes per unit fraction of the cell, along u and along v.
template <typename V>
inline void cell_slopes(V h00, V h10, V h01, V h11, V u, V v, V& su, V& sv) {
  su = (h10 - h00) * (1.0f - v) + (h11 - h01) * v;
  sv = (h01 + (h11 - h01) * u) - (h00 + (h10 - h00) * u);
}

// A straight path inside the cell, from fractions (u, v), moving (du, dv) across it and
// dz up as t goes from 0 to 1: its clearance is g(0) + t (c1 + t c2), since the
// bilinear height along a line is a quadratic in t.
template <typename V>
inline void cell_path_quadratic(V h00, V h10, V h01, V h11, V u, V v, V du, V dv, V dz, V& c1, V& c2) {
  const V e10 = h10 - h00, e01 = h01 - h00, e11 = h11 - h10 - e01;
  c1 = dz - (e10 * du + e01 * dv + e11 * (u * dv + v * du));
  c2 = -e11 * du * dv;
}

}  // namespace detail

inline float Heightfield::height_grad(float x, float y, float& gx, float& gy) const {
  const Cell c = cell_at(x, y);
  const float* r1 = c.r0 + nx_;
  const float h00 = c.r0[0], h10 = c.r0[1], h01 = r1[0], h11 = r1[1];
  float su, sv;
  detail::cell_slopes(h00, h10, h01, h11, c.fu, c.fv, su, sv);
  gx = su * static_cast<float>(inv_dx_);
  gy = sv * static_cast<float>(inv_dy_);
  return detail::cell_height(h00, h10, h01, h11, c.fu, c.fv);
}

inline float Heightfield::height(float x, float y) const {
  const Cell c = cell_at(x, y);
  const float* r1 = c.r0 + nx_;
  return detail::cell_height(c.r0[0], c.r0[1], r1[0], r1[1], c.fu, c.fv);
}

/// How raster cells without data become terrain.
enum class NodataPolicy {
  wall,  ///< raised to the highest valid height + wall_height: water stays out
  hole,  ///< a hole: water falls in and leaves the domain
};

/// Parameters of the procedural terrains (all lengths in m).
struct GeneratorSettings {
  std::string kind = "cascade";  ///< cascade | plane | bowl | channel
  double size_x = 60, size_y = 60;  ///< extent (m)
  int cells_x = 121, cells_y = 121;  ///< samples per axis
  double slope = 0.1;         ///< plane/channel: drop per metre along -y
  double depth = 6;           ///< bowl/channel/cascade lake: depth (m)
  double cliff_height = 14;   ///< cascade: height of the rock above the lake rim (m)
  double bank_width = 6;      ///< channel: width of each bank slope (m)
  double bed_width = 6;       ///< channel: width of the flat bed (m)
  double roughness = 0;       ///< amplitude of seeded value noise added (m)
  uint64_t seed = 7;          ///< seed of the roughness noise
};

/// Builds a procedural height field. Throws UserError on impossible parameters.
Heightfield generate_terrain(const GeneratorSettings& s);

/// How a raster is read into a Heightfield.
struct RasterSettings {
  std::string path;                  ///< any file GDAL reads
  int band = 1;                      ///< 1-based band
  std::array<int, 4> crop{0, 0, 0, 0};  ///< col, row, width, height; width 0 = whole raster
  double height_scale = 1.0;         ///< multiplies heights (0.3048 for feet)
  NodataPolicy nodata = NodataPolicy::wall;
  double wall_height = 50;           ///< wall policy: metres above the highest valid sample
  int stride = 1;                    ///< keep every stride-th sample (coarsening)
  /// The coordinate system of a raster that declares none (terrain.crs): an EPSG code
  /// ("EPSG:32613"), WKT or a PROJ string; empty: the raster's own, or for a raster
  /// with none whose geotransform is in degrees, EPSG:4326 with a warning.
  std::string crs;
};

/// Transforms points (x, y) in place from the coordinate system `from` (an EPSG code,
/// WKT, PROJ string or OGC URN) to the one of WKT `to`, with GDAL/OGR/PROJ, both in the
/// GIS order (easting or longitude first). Returns false (and the reason in `why`)
/// when either cannot be read or a point cannot be transformed.
bool transform_points(const std::string& from, const std::string& to, std::vector<std::array<double, 2>>& points,
                      std::string& why);

/// Reads a coordinate system given as an EPSG code, WKT or a PROJ string into WKT.
/// Returns false (and the reason in `why`) when GDAL cannot read it.
bool crs_to_wkt(const std::string& crs, std::string& wkt, std::string& why);

/// Reads a raster with GDAL. Geographic rasters (degrees) are projected to metres
/// with a local equirectangular mapping about the crop centre. Declared nodata
/// samples follow the nodata policy; an undeclared NaN height is an error. Throws
/// UserError naming the file on failure.
Heightfield load_raster(const RasterSettings& s);

/// What `rivulet info` prints about a raster.
struct RasterInfo {
  std::string driver;
  int width = 0, height = 0, bands = 0;
  double cell_x_m = 0, cell_y_m = 0;  ///< cell size in metres
  std::array<double, 6> geotransform{};
  std::string projection;  ///< short description (name of the SRS or "none")
  bool geographic = false;
  double min = 0, max = 0;  ///< height range of band 1 (raw units)
  long long nodata_count = 0;
  /// Band-1 samples that are NaN but not nodata (load_raster rejects them); min and
  /// max are NaN when band 1 has no valid sample.
  long long nan_count = 0;
  /// false when the raster holds more than raster_info_scan_limit samples: min and max
  /// are then NaN and the two counts 0, not read (a sparse GeoTIFF of a few kB can
  /// declare billions of samples, which the scan would read for minutes).
  bool range_scanned = true;
  bool has_nodata = false;
  double nodata_value = 0;
};

/// The most samples raster_info reads for the height range (2^27: about a second).
inline constexpr long long raster_info_scan_limit = 1LL << 27;

/// Reads the description of a raster. Throws UserError when GDAL cannot open it.
RasterInfo raster_info(const std::string& path);

}  // namespace rivulet
