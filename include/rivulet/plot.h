// rivulet output: line charts (convergence curves, timings, profiles) written as PNG images.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace rivulet {

/// One curve of a line chart.
struct PlotSeries {
  /// Legend text; a series with an empty label is drawn but not listed in the legend.
  std::string label;
  /// Point coordinates, same length. Points with a non-finite value, or a value <= 0 on a log
  /// axis, are skipped; the polyline is broken there rather than bridged.
  std::vector<double> x, y;
  /// Colour as 0xRRGGBB; 0 picks entry (series index mod 8) of a built-in palette of 8 distinct
  /// colours, so pure black is written as 0x010101.
  uint32_t rgb = 0;
  /// Draws the polyline dashed (markers stay solid).
  bool dashed = false;
};

/// A line chart: titles, axis kinds, image size (pixels) and the curves, drawn in order.
struct PlotSpec {
  std::string title, x_label, y_label;
  bool log_x = false, log_y = false;
  int width = 960, height = 640;
  std::vector<PlotSeries> series;
};

/// Writes an 8-bit RGB image (row-major, 3 bytes per pixel, top row first) as PNG through GDAL
/// (MEM driver + CreateCopy with the PNG driver). Written to a temporary file next to `path`
/// then renamed, so a failure leaves no half-written file. Throws rivulet::UserError(path, reason)
/// on failure.
/// zlevel: zlib's compression level, 1 (fastest) to 9 (smallest); 6 is libpng's default.
void write_png_rgb(const std::string& path, int width, int height, const uint8_t* rgb, int zlevel = 6);

/// Renders a line chart (white background, axes, tick marks and numeric tick labels — decades
/// 10^k labelled like 1e3, 1e4 on log axes, "nice" 1/2/5 steps on linear axes — title, axis
/// labels, a legend box listing each series' colour and label, polylines 2 px wide with a small
/// square marker at each point) and writes it with write_png_rgb. Axis ranges come from the data
/// with a small margin. The legend goes into the corner of the plot area that hides the fewest
/// drawn data pixels. Text is printable ASCII; other characters are drawn as '?'.
/// Throws UserError(path, ...) when there is nothing to plot (no series or no drawable point),
/// when a series' x and y differ in length, or when width or height is outside [64, 8192].
void write_line_plot_png(const PlotSpec& spec, const std::string& path);

}  // namespace rivulet
