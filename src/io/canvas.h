// Internal: a 2-D drawing surface for charts and maps. cairo draws (anti-aliased lines,
// fills, images scaled with a bilinear filter), pango lays out the text (DejaVu Sans,
// any UTF-8), and the result is written as PNG through write_png_rgb.
#pragma once

#include <cairo.h>

#include <cstdint>
#include <string>
#include <vector>

namespace rivulet::detail {

/// A text box's size in pixels.
struct TextSize {
  double w = 0, h = 0;
};

/// Where a text's box sits against the x given: its left edge, centre or right edge.
enum class Anchor { left, center, right };

/// An RGB image that cairo draws into; white (or `background`) to start.
class Canvas {
 public:
  Canvas(int width, int height, uint32_t background = 0xFFFFFF);
  ~Canvas();
  Canvas(const Canvas&) = delete;
  Canvas& operator=(const Canvas&) = delete;

  int width() const { return w_; }
  int height() const { return h_; }
  /// The cairo context (its state is the caller's to save and restore).
  cairo_t* cr() const { return cr_; }

  /// Sets the source colour, 0xRRGGBB with an opacity.
  void color(uint32_t rgb, double alpha = 1) const;
  /// The size `s` takes at `px` pixels (the font's line height, not the ink).
  TextSize measure(const std::string& s, double px, bool bold = false) const;
  /// Draws `s` with its box's top at y and its anchor at x; `up` turns it a quarter turn
  /// counter-clockwise about (x, y) (read bottom to top, as a y-axis label), and then the
  /// anchor runs along the turned text. `halo` > 0 draws a white outline that wide first,
  /// so the text stays legible over a map. Invalid UTF-8 is drawn as U+FFFD.
  TextSize text(double x, double y, const std::string& s, double px, uint32_t rgb, Anchor a = Anchor::left,
                bool bold = false, bool up = false, double halo = 0) const;
  /// `s` cut at a word or character and ended with an ellipsis so that it is at most max_w wide.
  std::string fit(const std::string& s, double px, double max_w, bool bold = false) const;

  /// The pixels: 3 bytes per pixel, row-major, top row first.
  std::vector<uint8_t> rgb() const;
  /// Writes the image as PNG (write_png_rgb: atomically, UserError(path, ...) on failure).
  void write_png(const std::string& path) const;

 private:
  int w_, h_;
  cairo_surface_t* surface_ = nullptr;
  cairo_t* cr_ = nullptr;
};

/// The colour at f in [0, 1] of a ramp of evenly spaced stops (0xRRGGBB), interpolated in RGB.
uint32_t ramp_colour(const std::vector<uint32_t>& stops, double f);

}  // namespace rivulet::detail
