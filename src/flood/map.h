// Internal: the flood maps (flood/map.png and one per answer raster), drawn with cairo
// and pango over GDAL's hillshade of the terrain.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "rivulet/flood.h"
#include "rivulet/model.h"

namespace rivulet {

/// What one map shows: a raster on the terrain's samples, coloured on a ramp, over the
/// terrain, with the scene's places, dams and gauges drawn and labelled.
struct MapSpec {
  std::string title;           ///< e.g. "flood: largest water depth"
  std::string subtitle;        ///< a line under the title
  std::string legend;          ///< the colour scale's caption, with its unit: "depth (m)"
  const std::vector<float>* values = nullptr;  ///< per terrain sample, j * nx + i (j north); NaN: none
  double show_above = 0;       ///< samples at or below this are not coloured
  double lo = 0, hi = 1;       ///< the colour scale's range
  std::vector<uint32_t> ramp;  ///< evenly spaced colours from lo to hi (0xRRGGBB)
  /// Arrival isochrones: contours of `arrival` (s, NaN: never wet) at these times.
  const std::vector<float>* arrival = nullptr;
  std::vector<double> isochrones;
  const std::vector<PlaceAnswer>* answers = nullptr;  ///< the places' answers (colour: reached or dry)
};

/// Where a map's parts were drawn (image pixels), for tests and for docs.
struct MapLayout {
  int width = 0, height = 0;
  double map_x0 = 0, map_y0 = 0, map_x1 = 0, map_y1 = 0;  ///< the map frame
  double px_per_m = 0;                                    ///< the map's scale
  double ramp_x0 = 0, ramp_y0 = 0, ramp_x1 = 0, ramp_y1 = 0;  ///< colour bar: hi at the top, lo at the bottom
  double scale_m = 0;                                     ///< the scale bar's length (m)
  double scale_x0 = 0, scale_x1 = 0, scale_y = 0;         ///< its ends and its centre line
  double north_x = 0, north_y = 0;                        ///< the north arrow's tip
  int labels = 0;            ///< place, dam and gauge labels drawn
  int isochrone_lines = 0;   ///< contour lines drawn
  std::string crs;           ///< the coordinate system's text in the footer
  /// The image pixel of world point (x, y) (m).
  double px(double x) const { return map_x0 + (x - world_x0) * px_per_m; }
  double py(double y) const { return map_y0 + (world_y1 - y) * px_per_m; }
  double world_x0 = 0, world_y1 = 0;  ///< the world coordinates of the frame's top-left corner
};

/// Draws the map and writes it as PNG at `path` (atomically; UserError(path, ...) on failure).
MapLayout write_flood_map(const std::string& path, const Model& m, const MapSpec& spec);

/// The map colour ramps: depth (light to dark blue), time (dark red, early, to pale
/// yellow, late), speed (pale yellow to dark red), duration (pale green to blue).
std::vector<uint32_t> depth_ramp();
std::vector<uint32_t> time_ramp();
std::vector<uint32_t> speed_ramp();
std::vector<uint32_t> duration_ramp();

}  // namespace rivulet
