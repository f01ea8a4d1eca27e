// rivulet flood answers: where the water goes, how deep and how soon. Depth comes
// from the particles (their volume spread onto the terrain's samples), never from the
// carpet, which does not conserve volume. docs/flood.md describes the outputs.
#pragma once

#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include "rivulet/archive.h"
#include "rivulet/model.h"
#include "rivulet/state.h"

namespace rivulet {

/// The answer for one place of interest.
struct PlaceAnswer {
  std::string name;
  PlaceKind kind = PlaceKind::point;
  bool reached = false;        ///< its depth rose above the threshold at some sample
  double first_arrival_s = NAN;  ///< time of the first such sample (s); NaN when not reached
  double max_depth_m = 0;      ///< largest depth over the place and the run (m)
  double wet_duration_s = 0;   ///< time it was wet (any of its samples, for a line or polygon) (s)
  double wet_fraction = 0;     ///< share of its samples (line: length, polygon: area) ever wet
  double size = 0;             ///< line length (m), polygon area (m^2), 0 for a point
};

/// One gauge (a point place): depth, surface level and speed over time.
struct GaugeSeries {
  std::string name;
  double x = 0, y = 0;                ///< world position (m)
  std::vector<double> depth, level, speed;  ///< (m, m, m/s), one per row of times
};

/// What the flood answers report at the end of a run.
struct FloodReport {
  double threshold_m = 0;
  int64_t samples = 0;
  std::vector<PlaceAnswer> places;
  std::vector<double> gauge_times;    ///< (s)
  std::vector<GaugeSeries> gauges;
  double particle_volume_m3 = 0;      ///< volume of the particles at the last sample
  double grid_volume_m3 = 0;          ///< depth x cell area summed over the grid at the last sample
  double max_grid_volume_error = 0;   ///< largest |grid - particles| / particles over the samples
  double max_wet_area_m2 = 0;         ///< largest wet area at one sample (m^2)
  double ever_wet_area_m2 = 0;        ///< area wet at some sample (m^2)
  std::vector<std::string> files;     ///< written under DIR/flood/, relative to DIR
};

/// Records the depth field of a run and answers for its places. Cells are the
/// terrain's samples (cell area dx * dy); each particle's volume and momentum are
/// spread over the four samples around it with bilinear weights, which conserves
/// volume exactly: depth = volume / area.
class FloodRecorder {
 public:
  /// duration: the run's length (s), for the automatic gauge interval.
  FloodRecorder(const Model& m, double duration);

  /// Call after every step: samples when the flood interval has passed.
  void after_step(const Particles& p, double t);
  /// Samples the particles at time t now (s).
  void sample(const Particles& p, double t);
  /// The end of the run: samples the final state unless the last sample was of it.
  void finish(const Particles& p, double t);

  /// Per-sample rasters on the terrain's samples, j * nx + i (j north):
  const std::vector<float>& depth() const { return depth_; }          ///< at the last sample (m)
  const std::vector<float>& max_depth() const { return max_depth_; }  ///< (m)
  const std::vector<float>& arrival() const { return arrival_; }      ///< first time wet (s); NaN: never
  const std::vector<float>& max_depth_time() const { return max_time_; }  ///< (s); NaN: never wet
  const std::vector<float>& wet_duration() const { return wet_time_; }  ///< (s)
  const std::vector<float>& max_speed() const { return max_speed_; }  ///< while wet (m/s)

  /// The report so far (places, gauges, volumes).
  FloodReport report() const;

  /// Writes DIR/flood/: max_depth.tif, arrival_time.tif, max_depth_time.tif,
  /// wet_duration.tif, max_speed.tif (GeoTIFF on the terrain's grid and georeference),
  /// gauges.csv and gauges.png (when there are point places) and max_depth.png (a map).
  /// Returns the report with the files listed.
  FloodReport write(const std::string& dir) const;
  /// The rasters and the depth map of write(), their files added to r.files.
  void write_rasters(const std::string& dir, FloodReport& r) const;
  /// The gauges of write() (nothing without point places), their files added to r.files.
  void write_gauges(const std::string& dir, FloodReport& r) const;
  /// The maps of write_rasters(), PNG in `flood_dir`: map.png (the largest depth, the
  /// arrival isochrones and the places) and one per raster (max_depth, arrival_time,
  /// max_depth_time, wet_duration, max_speed), each with its colour scale.
  void write_maps(const std::filesystem::path& flood_dir, FloodReport& r) const;
  /// DIR/flood/flood.gpkg (layers max_extent: polygons of the cells ever wet;
  /// arrival: polygons of the cells first wet by each of isochrone_times(duration),
  /// field wet_by_s; places: each place's geometry and answers) and, for the web,
  /// flood/max_extent.geojson and flood/places.geojson in WGS 84 (RFC 7946; in the
  /// grid's coordinates when the terrain has no coordinate system). Map coordinates
  /// of the terrain's georeference; files added to r.files (its places read).
  /// With `discharge` and [[gauges]]: a layer discharge_gauges (each gauge's line with
  /// its peak discharge, the time of the peak, the volume through it and the last
  /// discharge) and flood/discharge_gauges.geojson.
  void write_vectors(const std::string& dir, double duration, FloodReport& r,
                     const class DischargeRecorder* discharge = nullptr) const;

  /// Its accumulators and the last sample, for a checkpoint.
  void save(ArchiveWriter& a) const;
  /// Reads back what save() wrote, into a recorder made for the same model.
  void load(ArchiveReader& a);

 private:
  struct PlaceCells {
    std::vector<uint32_t> cells;   // samples the place covers
    std::vector<float> weights;    // point: bilinear weights of its 4 samples
  };
  double point_value(const std::vector<float>& field, const PlaceCells& pc) const;
  // The parts of sample(), in order. deposit: spreads the particles' volume and
  // momentum onto the samples, returning their volume (m^3).
  double deposit(const Particles& p);
  // The touched samples' answers at time t, dt after the last sample; returns the grid's
  // volume (m^3) and adds the wet samples to `wet`.
  double update_cells(double t, double dt, size_t& wet);
  void update_places(double t, double dt);
  void record_gauges(double t);

  const Model& m_;
  int nx_, ny_;
  double area_;
  double interval_, gauge_interval_;
  double next_sample_ = 0, next_gauge_ = 0, last_t_ = 0;
  bool sampled_ = false;
  std::vector<double> vol_, mx_, my_;  // per sample deposit: volume (m^3), momentum / rho (m^4/s)
  std::vector<uint32_t> touched_;
  std::vector<uint8_t> mark_;
  std::vector<float> depth_, max_depth_, arrival_, max_time_, wet_time_, max_speed_;
  std::vector<PlaceCells> place_cells_;
  std::vector<PlaceAnswer> answers_;
  std::vector<double> gauge_times_;
  std::vector<GaugeSeries> gauges_;
  std::vector<size_t> gauge_place_;
  double particle_volume_ = 0, grid_volume_ = 0, max_error_ = 0, max_wet_area_ = 0;
  int64_t samples_ = 0;
};

/// The report times of the arrival isochrones for a run of `duration` s: at most eight
/// steps of a round length (1, 2, 2.5 or 5 times a power of ten) covering it.
std::vector<double> isochrone_times(double duration);

/// The water's volume over time (m^3): what came in, what is there, what left.
struct VolumeBalanceRow {
  double time_s = 0;
  double initial = 0;   ///< the particles at t = 0 (the reservoirs)
  double emitted = 0;   ///< springs and hydrographs since
  double stored = 0;    ///< the particles now
  std::array<double, 4> out{};  ///< through the west, east, south and north edges
  double absorbed = 0;  ///< by the sinks
  double removed = 0;   ///< otherwise (non-finite, or out of the domain inside the extent)
  /// initial + emitted - stored - outs - absorbed - removed: 0 up to rounding.
  double residual() const { return initial + emitted - stored - out[0] - out[1] - out[2] - out[3] - absorbed - removed; }
};

/// Discharge through the scene's [[gauges]] lines and the volume balance, over time.
/// A gauge's discharge (m^3/s) is positive across its line from left to right,
/// walking from its first vertex to its last (a line drawn west to east counts the
/// water going south). It is measured in a vertical band of half-width w about the
/// line: sum_i V_i (v_i . n) / (2 w) over the particles in the band (each with the
/// segment nearest it), V_i = m_i / rho0, integrated over every step and averaged over
/// each row's interval (flood.gauge_interval).
class DischargeRecorder {
 public:
  DischargeRecorder(const Model& m, double duration);
  /// Call after every step (and at t = 0): accumulates, and records a row when due.
  void after_step(const State& s);
  /// The end of the run: records the last row unless it is of this time.
  void finish(const State& s);
  /// Writes DIR/flood/volume_balance.{csv,png} and, with gauges, discharge.{csv,png};
  /// the files added to `files`.
  void write(const std::string& dir, std::vector<std::string>& files) const;
  double band() const { return band_; }
  const std::vector<double>& times() const { return times_; }
  /// Mean discharge of gauge g over each row's interval (m^3/s).
  const std::vector<double>& discharge(size_t g) const { return q_[g]; }
  const std::vector<VolumeBalanceRow>& balance() const { return balance_; }
  /// The discharge now through gauge g (m^3/s), without averaging.
  double instant(const Particles& p, size_t g) const;

  void save(ArchiveWriter& a) const;
  void load(ArchiveReader& a);

 private:
  void row(const State& s);
  const Model& m_;
  double band_, interval_, rho0_;
  double next_row_ = 0, last_t_ = 0, row_start_ = 0, initial_ = 0;
  bool started_ = false;
  std::vector<double> accum_;  // per gauge: the integral of Q dt since the row began (m^3)
  std::vector<double> times_;
  std::vector<std::vector<double>> q_;
  std::vector<VolumeBalanceRow> balance_;
};

/// Writes one Float32 band as a GeoTIFF on the terrain's grid and georeference
/// (values j * nx + i, j north; NaN written as `nodata`), the band's description and
/// unit (GDAL's SetDescription, SetUnitType) as given. Atomic: temp name, then rename.
void write_geotiff(const std::string& path, const Heightfield& grid, const std::vector<float>& values,
                   double nodata, const std::string& description = "", const std::string& unit = "");

}  // namespace rivulet
