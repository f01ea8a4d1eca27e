// rivulet io: the cairo and pango canvas of the charts and maps (canvas.h).
#include "io/canvas.h"

#include <glib.h>
#include <pango/pangocairo.h>

#include <algorithm>
#include <cmath>
#include <new>

#include "rivulet/core.h"
#include "rivulet/plot.h"

namespace rivulet::detail {

namespace {

struct LayoutPtr {
  PangoLayout* p;
  ~LayoutPtr() { g_object_unref(p); }
};

// A layout of `s` in DejaVu Sans at px pixels, for `cr`.
PangoLayout* make_layout(cairo_t* cr, const std::string& s, double px, bool bold) {
  PangoLayout* l = pango_cairo_create_layout(cr);
  PangoFontDescription* f = pango_font_description_new();
  pango_font_description_set_family(f, "DejaVu Sans");
  pango_font_description_set_weight(f, bold ? PANGO_WEIGHT_BOLD : PANGO_WEIGHT_NORMAL);
  pango_font_description_set_absolute_size(f, px * PANGO_SCALE);
  pango_layout_set_font_description(l, f);
  pango_font_description_free(f);
  gchar* valid = g_utf8_make_valid(s.data(), static_cast<gssize>(s.size()));
  pango_layout_set_text(l, valid, -1);
  g_free(valid);
  return l;
}

TextSize layout_size(PangoLayout* l) {
  int w = 0, h = 0;
  pango_layout_get_size(l, &w, &h);
  return {double(w) / PANGO_SCALE, double(h) / PANGO_SCALE};
}

}  // namespace

Canvas::Canvas(int width, int height, uint32_t background) : w_(width), h_(height) {
  surface_ = cairo_image_surface_create(CAIRO_FORMAT_RGB24, width, height);
  if (cairo_surface_status(surface_) != CAIRO_STATUS_SUCCESS) {
    cairo_surface_destroy(surface_);
    throw std::bad_alloc();
  }
  cr_ = cairo_create(surface_);
  color(background);
  cairo_paint(cr_);
}

Canvas::~Canvas() {
  cairo_destroy(cr_);
  cairo_surface_destroy(surface_);
}

void Canvas::color(uint32_t rgb, double alpha) const {
  cairo_set_source_rgba(cr_, ((rgb >> 16) & 255) / 255.0, ((rgb >> 8) & 255) / 255.0, (rgb & 255) / 255.0, alpha);
}

TextSize Canvas::measure(const std::string& s, double px, bool bold) const {
  LayoutPtr l{make_layout(cr_, s, px, bold)};
  return layout_size(l.p);
}

TextSize Canvas::text(double x, double y, const std::string& s, double px, uint32_t rgb, Anchor a, bool bold, bool up,
                      double halo) const {
  LayoutPtr l{make_layout(cr_, s, px, bold)};
  const TextSize sz = layout_size(l.p);
  const double shift = a == Anchor::left ? 0 : a == Anchor::center ? sz.w / 2 : sz.w;
  cairo_save(cr_);
  cairo_translate(cr_, x, y);
  if (up) cairo_rotate(cr_, -M_PI / 2);
  cairo_move_to(cr_, -shift, 0);
  if (halo > 0) {
    pango_cairo_layout_path(cr_, l.p);
    cairo_set_line_width(cr_, 2 * halo);
    cairo_set_line_join(cr_, CAIRO_LINE_JOIN_ROUND);
    color(0xFFFFFF, 0.85);
    cairo_stroke(cr_);
    cairo_move_to(cr_, -shift, 0);
  }
  color(rgb);
  pango_cairo_show_layout(cr_, l.p);
  cairo_restore(cr_);
  return sz;
}

std::string Canvas::fit(const std::string& s, double px, double max_w, bool bold) const {
  if (measure(s, px, bold).w <= max_w) return s;
  gchar* valid = g_utf8_make_valid(s.data(), static_cast<gssize>(s.size()));
  const std::string v(valid);
  g_free(valid);
  // Longest prefix (whole characters) that fits with the ellipsis.
  glong n = g_utf8_strlen(v.c_str(), -1);
  for (; n > 0; --n) {
    const char* end = g_utf8_offset_to_pointer(v.c_str(), n);
    const std::string cut = v.substr(0, static_cast<size_t>(end - v.c_str())) + "\u2026";
    if (measure(cut, px, bold).w <= max_w) return cut;
  }
  return "";
}

std::vector<uint8_t> Canvas::rgb() const {
  cairo_surface_flush(surface_);
  const unsigned char* data = cairo_image_surface_get_data(surface_);
  const int stride = cairo_image_surface_get_stride(surface_);
  std::vector<uint8_t> out(static_cast<size_t>(w_) * h_ * 3);
  for (int y = 0; y < h_; ++y) {
    const uint32_t* row = reinterpret_cast<const uint32_t*>(data + static_cast<size_t>(y) * stride);
    uint8_t* o = &out[static_cast<size_t>(y) * w_ * 3];
    for (int x = 0; x < w_; ++x) {
      const uint32_t p = row[x];  // native-endian 0x00RRGGBB
      o[3 * x] = (p >> 16) & 255, o[3 * x + 1] = (p >> 8) & 255, o[3 * x + 2] = p & 255;
    }
  }
  return out;
}

void Canvas::write_png(const std::string& path) const {
  const std::vector<uint8_t> px = rgb();
  write_png_rgb(path, w_, h_, px.data());
}

uint32_t ramp_colour(const std::vector<uint32_t>& stops, double f) {
  if (stops.empty()) return 0;
  if (stops.size() == 1 || !(f > 0)) return stops.front();
  if (f >= 1) return stops.back();
  const double t = f * double(stops.size() - 1);
  const size_t k = std::min(stops.size() - 2, static_cast<size_t>(t));
  const double u = t - double(k);
  uint32_t out = 0;
  for (int sh : {16, 8, 0}) {
    const double a = (stops[k] >> sh) & 255, b = (stops[k + 1] >> sh) & 255;
    out |= static_cast<uint32_t>(std::lround(a + u * (b - a))) << sh;
  }
  return out;
}

}  // namespace rivulet::detail
