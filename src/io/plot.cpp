// rivulet output: line charts drawn with cairo and pango (io/canvas.h), and PNG writing
// through GDAL.
#include "rivulet/plot.h"

#include <cpl_error.h>
#include <gdal_priv.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "core/gdal_support.h"
#include "io/canvas.h"
#include "rivulet/core.h"

namespace rivulet {
namespace {

using detail::Anchor;
using detail::Canvas;
using detail::DatasetPtr;
using detail::QuietGdal;
using detail::gdal_suffix;
using detail::register_gdal;

constexpr uint32_t kText = 0x202020;
constexpr uint32_t kGrid = 0xE6E6E6;
constexpr uint32_t kFrame = 0x404040;

// The common "tab10" hues without its gray and olive: no series colour can be mistaken for the
// gray grid, frame or text.
constexpr uint32_t kPalette[8] = {0x1F77B4, 0xD62728, 0x2CA02C, 0xFF7F0E,
                                  0x9467BD, 0x8C564B, 0xE377C2, 0x17BECF};

// ---------------------------------------------------------------------------------------------
// Axes and ticks

struct Tick {
  double t;           // position in axis units (log10 of the value on a log axis)
  std::string label;  // empty: an unlabelled minor tick
};

struct Axis {
  bool log = false;
  double lo = 0, hi = 1;  // range in axis units
  int p0 = 0, p1 = 1;     // pixel positions of lo and hi (p1 < p0 on the vertical axis)
  std::vector<Tick> ticks;
  const detail::Canvas* canvas = nullptr;  // measures the tick labels
  double font_px = 13;

  double label_w(const std::string& s) const { return canvas->measure(s, font_px).w; }
  double label_h() const { return font_px; }
  static double to_units(bool log, double v) { return log ? std::log10(v) : v; }
  bool usable(double v) const { return std::isfinite(v) && (!log || v > 0); }
  double pixel(double t) const { return p0 + (t - lo) / (hi - lo) * (p1 - p0); }
};

// Range in axis units of the usable values plus a 5 % margin on each side; a single value gets
// a range around it so that it lands mid-axis.
void set_range(Axis& a, const std::vector<double>& units, const std::string& path,
               const char* name) {
  const auto [mn, mx] = std::minmax_element(units.begin(), units.end());
  double lo = *mn, hi = *mx;
  if (hi - lo <= 0) {
    const double half = a.log ? 0.5 : (lo == 0 ? 1.0 : 0.1 * std::abs(lo));
    lo -= half, hi += half;
  } else {
    const double pad = 0.05 * (hi - lo);
    lo -= pad, hi += pad;
  }
  if (!std::isfinite(hi - lo) || !(hi > lo))
    throw UserError(path, std::string("the ") + name +
                              " values span too wide a range to plot; expected a finite span");
  a.lo = lo, a.hi = hi;
}

// Whether the labels of an axis whose largest magnitude is 10^max_mag and whose label step is
// 10^step_exp take "2.5e6" notation; decided once per axis so its labels share one notation.
bool exp_notation(int max_mag, int step_exp) { return max_mag >= 6 || step_exp <= -5; }

int magnitude(double v) { return static_cast<int>(std::floor(std::log10(std::abs(v)) + 1e-9)); }

// A tick value v on a grid of step 10^step_exp (times 1, 2 or 5), with just the digits the step
// needs: fixed notation ("0.25", "1200") or exponent notation ("2.5e6", "1e-7").
std::string format_value(double v, int step_exp, bool exp) {
  char buf[64];
  if (exp) {
    if (v == 0) return "0";
    const int mag = magnitude(v);
    std::snprintf(buf, sizeof buf, "%.*e", std::max(0, mag - step_exp), v);
    // "2.50e+06" -> "2.5e6": drop trailing mantissa zeros, the '+' and exponent zero padding.
    std::string s(buf);
    const size_t e = s.find('e');
    std::string mant = s.substr(0, e), ex = s.substr(e + 1);
    if (mant.find('.') != std::string::npos) {
      mant.erase(mant.find_last_not_of('0') + 1);
      if (mant.back() == '.') mant.pop_back();
    }
    const bool neg = ex[0] == '-';
    ex = ex.substr(ex[0] == '-' || ex[0] == '+' ? 1 : 0);
    ex.erase(0, std::min(ex.find_first_not_of('0'), ex.size() - 1));
    return mant + "e" + (neg ? "-" : "") + ex;
  }
  std::snprintf(buf, sizeof buf, "%.*f", std::max(0, -step_exp), v);
  return buf;
}

// Whether consecutive labels along the axis keep at least `gap` pixels apart.
bool labels_fit(const Axis& a, bool horizontal, const std::vector<Tick>& ticks, int gap) {
  double prev_pos = 0, prev_w = 0;
  bool have_prev = false;
  for (const Tick& t : ticks) {
    if (t.label.empty()) continue;
    const double pos = a.pixel(t.t);
    const double w = horizontal ? a.label_w(t.label) : a.label_h();
    if (have_prev && std::abs(pos - prev_pos) < 0.5 * (w + prev_w) + gap) return false;
    prev_pos = pos, prev_w = w, have_prev = true;
  }
  return true;
}

// Smallest value of the form {1, 2, 5} * 10^k that is >= raw.
double nice_step(double raw, int* exp_out) {
  int k = static_cast<int>(std::floor(std::log10(raw)));
  for (;; ++k) {
    for (int m : {1, 2, 5}) {
      const double s = m * std::pow(10.0, k);
      if (s >= raw * (1 - 1e-9)) {
        *exp_out = k;
        return s;
      }
    }
  }
}

// Largest value of the form {1, 2, 5} * 10^k that is <= v.
double nice_floor(double v, int* exp_out) {
  const int k = static_cast<int>(std::floor(std::log10(v) + 1e-9));
  const double m = v / std::pow(10.0, k);
  *exp_out = k;
  return (m >= 5 - 1e-9 ? 5 : m >= 2 - 1e-9 ? 2 : 1) * std::pow(10.0, k);
}

void linear_ticks(Axis& a, bool horizontal) {
  const double len = std::abs(a.p1 - a.p0);
  const double span = a.hi - a.lo;
  const double target_px = horizontal ? 90 : 55;
  const int gap = horizontal ? 12 : 14;
  const int max_mag = magnitude(std::max(std::abs(a.lo), std::abs(a.hi)));
  auto make = [&](double step, int k) {
    const bool exp = exp_notation(max_mag, k);
    std::vector<Tick> ticks;
    const double first = std::ceil(a.lo / step - 1e-9), last = std::floor(a.hi / step + 1e-9);
    for (double i = first; i <= last && ticks.size() < 200; ++i) {
      const double v = i * step + 0.0;  // + 0.0 turns the -0 of ceil(-0.3) into 0, not "-0.0"
      ticks.push_back({v, format_value(v, k, exp)});
    }
    return ticks;
  };
  // Any step up to span / 2 puts at least two ticks in range; rounding the target step up to a
  // nice value could otherwise leave a short axis with none.
  int k = 0;
  double step = nice_step(span / std::max(1.0, len / target_px), &k);
  if (step > span / 2) step = nice_floor(span / 2, &k);
  a.ticks = make(step, k);
  // Coarsen while labels collide, but never down to an axis without any tick.
  for (int attempt = 0; attempt < 12 && !labels_fit(a, horizontal, a.ticks, gap); ++attempt) {
    int k_next = 0;
    const double next = nice_step(step * 1.01, &k_next);
    std::vector<Tick> coarser = make(next, k_next);
    if (coarser.empty()) break;
    step = next, k = k_next, a.ticks = std::move(coarser);
  }
}

void log_ticks(Axis& a, bool horizontal) {
  const double len = std::abs(a.p1 - a.p0);
  const int gap = horizontal ? 12 : 14;
  const int kmin = static_cast<int>(std::ceil(a.lo - 1e-9));
  const int kmax = static_cast<int>(std::floor(a.hi + 1e-9));
  a.ticks.clear();
  if (kmax - kmin >= 1) {
    // At least two decades in range: label every n-th decade, n chosen so labels do not collide
    // and multiples of n so the labelled exponents are round numbers.
    const double px_per_decade = len / (a.hi - a.lo);
    for (int n : {1, 2, 3, 5, 10, 20, 50, 100, 200, 500}) {
      std::vector<Tick> ticks;
      for (int k = kmin; k <= kmax; ++k) {
        const bool labelled = k % n == 0;
        if (labelled || px_per_decade >= 4)
          ticks.push_back({static_cast<double>(k), labelled ? "1e" + std::to_string(k) : ""});
      }
      if (labels_fit(a, horizontal, ticks, gap) || n == 500) {
        a.ticks = std::move(ticks);
        break;
      }
    }
    // Unlabelled ticks at 2..9 x 10^k when the decades are wide enough to tell them apart.
    if (px_per_decade >= 40) {
      for (int k = kmin - 1; k <= kmax; ++k)
        for (int m = 2; m <= 9; ++m) {
          const double t = k + std::log10(static_cast<double>(m));
          if (t >= a.lo && t <= a.hi) a.ticks.push_back({t, ""});
        }
    }
    return;
  }
  // Less than two decades: label 1-2-5 (or, failing that, 1..9) multiples of powers of ten.
  const bool exp =
      exp_notation(static_cast<int>(std::floor(a.hi)), static_cast<int>(std::floor(a.lo)));
  for (const std::vector<int>& mantissas :
       {std::vector<int>{1, 2, 5}, std::vector<int>{1, 2, 3, 4, 5, 6, 7, 8, 9}}) {
    std::vector<Tick> ticks;
    for (int k = static_cast<int>(std::floor(a.lo)) - 1; k <= static_cast<int>(std::ceil(a.hi));
         ++k)
      for (int m : mantissas) {
        const double t = k + std::log10(static_cast<double>(m));
        if (t >= a.lo - 1e-12 && t <= a.hi + 1e-12)
          ticks.push_back({t, format_value(m * std::pow(10.0, k), k, exp)});
      }
    a.ticks = std::move(ticks);
    int labelled = 0;
    for (const Tick& t : a.ticks) labelled += !t.label.empty();
    if (labelled >= 2) break;
  }
  // Too many labels for the space: keep every other one until they fit.
  for (int round = 0; round < 8 && !labels_fit(a, horizontal, a.ticks, gap); ++round) {
    int i = 0;
    for (Tick& t : a.ticks)
      if (!t.label.empty() && (i++ % 2) == 1) t.label.clear();
  }
}

void make_ticks(Axis& a, bool horizontal) {
  if (a.log) {
    log_ticks(a, horizontal);
  } else {
    linear_ticks(a, horizontal);
  }
}

// ---------------------------------------------------------------------------------------------
// Chart

struct Rect {
  double x0, y0, x1, y1;
  double w() const { return x1 - x0; }
  double h() const { return y1 - y0; }
};

struct Prepared {
  uint32_t rgb;
  bool dashed;
  std::string label;
  std::vector<std::pair<double, double>> pts;  // axis units; NaN x marks a break
};

// The usable points of each series in axis units, with breaks where points were skipped;
// sets both axes' ranges from them.
std::vector<Prepared> prepare_series(const PlotSpec& spec, const std::string& path, Axis& ax, Axis& ay) {
  std::vector<Prepared> series;
  std::vector<double> all_x, all_y;
  for (size_t i = 0; i < spec.series.size(); ++i) {
    const PlotSeries& s = spec.series[i];
    if (s.x.size() != s.y.size())
      throw UserError(path, "series " + std::to_string(i) + " ('" + s.label + "') has " +
                                std::to_string(s.x.size()) + " x values but " +
                                std::to_string(s.y.size()) + " y values; expected equal counts");
    Prepared p{s.rgb != 0 ? (s.rgb & 0xFFFFFF) : kPalette[i % 8], s.dashed, s.label, {}};
    for (size_t k = 0; k < s.x.size(); ++k) {
      if (ax.usable(s.x[k]) && ay.usable(s.y[k])) {
        const double tx = Axis::to_units(ax.log, s.x[k]), ty = Axis::to_units(ay.log, s.y[k]);
        p.pts.emplace_back(tx, ty);
        all_x.push_back(tx), all_y.push_back(ty);
      } else if (!p.pts.empty() && !std::isnan(p.pts.back().first)) {
        p.pts.emplace_back(std::nan(""), std::nan(""));
      }
    }
    series.push_back(std::move(p));
  }
  if (all_x.empty())
    throw UserError(path, std::string("nothing to plot: no point has finite coordinates") +
                              (ax.log || ay.log ? " (and positive ones on log axes)" : ""));
  set_range(ax, all_x, path, "x");
  set_range(ay, all_y, path, "y");
  return series;
}

// Text sizes (pixels) for a chart of height H: larger charts get larger type.
struct Type {
  double title, label, tick;
  explicit Type(int H) {
    const double s = std::clamp(H / 640.0, 0.6, 2.0);
    title = 19 * s, label = 15 * s, tick = 13 * s;
  }
};

// The texts around the chart (those that fit) and the data area they leave. Vertical
// first: the y tick labels (and so the left margin) depend on the plot height. Small
// images give up the x label, then the title, before the data area drops below half the
// height; the same goes for the y label and half the width. Places both axes and makes
// their ticks.
struct Layout {
  std::string title, x_label, y_label;
  Rect plot{0, 0, 0, 0};
};

Layout lay_out(const Canvas& c, const PlotSpec& spec, const Type& ty, Axis& ax, Axis& ay) {
  const double W = spec.width, H = spec.height, pad = 0.6 * ty.label;
  Layout l{spec.title, spec.x_label, spec.y_label, {}};
  double top = 0, bottom = 0;
  const double title_h = c.measure("Ag", ty.title, true).h, label_h = c.measure("Ag", ty.label).h,
               tick_h = c.measure("0", ty.tick).h;
  for (int dropped = 0; dropped < 3; ++dropped) {
    top = pad + (l.title.empty() ? 0.5 * pad : title_h + pad);
    bottom = 6 + 3 + tick_h + (l.x_label.empty() ? 0 : 4 + label_h) + pad;
    if (H - top - bottom >= H / 2) break;
    (l.x_label.empty() ? l.title : l.x_label).clear();
  }
  if (H - top - bottom < H / 2) top = std::min(top, H / 4), bottom = std::min(bottom, H / 4);
  ay.p0 = static_cast<int>(H - bottom), ay.p1 = static_cast<int>(top);
  make_ticks(ay, false);
  double y_tick_w = 0;
  for (const Tick& t : ay.ticks) y_tick_w = std::max(y_tick_w, ay.label_w(t.label));
  const double right = std::min(3.0 * ty.tick, W / 6);  // room for half of the last x tick label
  auto left_margin = [&] { return pad + (l.y_label.empty() ? 0 : label_h + 6) + y_tick_w + 3 + 6 + 1; };
  if (W - left_margin() - right < W / 2) l.y_label.clear();
  const double left = std::min(left_margin(), W / 3);
  ax.p0 = static_cast<int>(left), ax.p1 = static_cast<int>(W - right);
  make_ticks(ax, true);
  l.plot = {double(ax.p0), double(ay.p1), double(ax.p1), double(ay.p0)};
  return l;
}

// A series' marker: circle, square, triangle, diamond, by its index, so that lines that
// lie on each other stay told apart.
void marker_path(cairo_t* cr, int shape, double x, double y, double r) {
  switch (shape % 4) {
    case 0: cairo_arc(cr, x, y, r, 0, 2 * M_PI); break;
    case 1: cairo_rectangle(cr, x - r, y - r, 2 * r, 2 * r); break;
    case 2:
      cairo_move_to(cr, x, y - 1.2 * r), cairo_line_to(cr, x + 1.1 * r, y + 0.8 * r), cairo_line_to(cr, x - 1.1 * r, y + 0.8 * r);
      cairo_close_path(cr);
      break;
    default:
      cairo_move_to(cr, x, y - 1.3 * r), cairo_line_to(cr, x + 1.3 * r, y), cairo_line_to(cr, x, y + 1.3 * r),
          cairo_line_to(cr, x - 1.3 * r, y);
      cairo_close_path(cr);
  }
}

// Line width of series i of n: the first drawn widest, so that a later series lying on an
// earlier one leaves it showing on both sides.
double line_width(size_t i, size_t n, double base) {
  return base + double(n - 1 - i) * (n <= 3 ? 3.0 : n <= 5 ? 2.0 : 1.0);
}

void stroke_series(cairo_t* cr, const Prepared& p, const Axis& ax, const Axis& ay, double width) {
  cairo_set_line_width(cr, width);
  cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
  cairo_set_line_cap(cr, CAIRO_LINE_CAP_BUTT);
  const double dash[2] = {4 * width, 2.5 * width};
  cairo_set_dash(cr, dash, p.dashed ? 2 : 0, 0);
  bool open = false;
  for (const auto& q : p.pts) {
    if (std::isnan(q.first)) {
      open = false;
      continue;
    }
    if (open) cairo_line_to(cr, ax.pixel(q.first), ay.pixel(q.second));
    else cairo_move_to(cr, ax.pixel(q.first), ay.pixel(q.second));
    open = true;
  }
  cairo_stroke(cr);
  cairo_set_dash(cr, nullptr, 0, 0);
}

// Data: polylines, then markers on top, each series over the previous ones, clipped to
// the data area; returns an 8-bit mask of the data's pixels for the legend's placement.
std::vector<uint8_t> draw_data(const Canvas& c, const std::vector<Prepared>& series, const Axis& ax, const Axis& ay,
                               const Rect& plot, double base_w) {
  size_t total_points = 0;
  for (const Prepared& p : series) total_points += p.pts.size();
  const double r = total_points > plot.w() / 4 ? 0 : 3.5 + 0.5 * base_w;  // dense data: no markers
  cairo_surface_t* mask_s = cairo_image_surface_create(CAIRO_FORMAT_A8, c.width(), c.height());
  cairo_t* mc = cairo_create(mask_s);
  for (cairo_t* cr : {c.cr(), mc}) {
    cairo_save(cr);
    cairo_rectangle(cr, plot.x0, plot.y0, plot.w(), plot.h());
    cairo_clip(cr);
    for (size_t i = 0; i < series.size(); ++i) {
      const Prepared& p = series[i];
      if (cr == c.cr()) c.color(p.rgb);
      else cairo_set_source_rgba(mc, 0, 0, 0, 1);
      stroke_series(cr, p, ax, ay, line_width(i, series.size(), base_w));
      if (r > 0)
        for (const auto& q : p.pts)
          if (!std::isnan(q.first)) {
            marker_path(cr, static_cast<int>(i), ax.pixel(q.first), ay.pixel(q.second), r);
            cairo_fill(cr);
          }
    }
    cairo_restore(cr);
  }
  cairo_destroy(mc);
  cairo_surface_flush(mask_s);
  const unsigned char* d = cairo_image_surface_get_data(mask_s);
  const int stride = cairo_image_surface_get_stride(mask_s);
  std::vector<uint8_t> mask(static_cast<size_t>(c.width()) * c.height());
  for (int y = 0; y < c.height(); ++y)
    for (int x = 0; x < c.width(); ++x) mask[static_cast<size_t>(y) * c.width() + x] = d[y * stride + x] > 0;
  cairo_surface_destroy(mask_s);
  return mask;
}

void grid_and_frame(const Canvas& c, const Axis& ax, const Axis& ay, const Rect& plot, bool grid) {
  cairo_t* cr = c.cr();
  cairo_set_line_width(cr, 1);
  if (grid) {
    c.color(kGrid);
    for (const Tick& t : ax.ticks)
      if (!t.label.empty()) {
        const double x = std::round(ax.pixel(t.t)) + 0.5;
        cairo_move_to(cr, x, plot.y0), cairo_line_to(cr, x, plot.y1);
      }
    for (const Tick& t : ay.ticks)
      if (!t.label.empty()) {
        const double y = std::round(ay.pixel(t.t)) + 0.5;
        cairo_move_to(cr, plot.x0, y), cairo_line_to(cr, plot.x1, y);
      }
    cairo_stroke(cr);
    return;
  }
  c.color(kFrame);
  cairo_rectangle(cr, plot.x0 - 0.5, plot.y0 - 0.5, plot.w() + 1, plot.h() + 1);
  for (const Tick& t : ax.ticks) {
    const double x = std::round(ax.pixel(t.t)) + 0.5;
    cairo_move_to(cr, x, plot.y1 + 0.5), cairo_line_to(cr, x, plot.y1 + (t.label.empty() ? 3.5 : 6.5));
  }
  for (const Tick& t : ay.ticks) {
    const double y = std::round(ay.pixel(t.t)) + 0.5;
    cairo_move_to(cr, plot.x0 - 0.5, y), cairo_line_to(cr, plot.x0 - (t.label.empty() ? 3.5 : 6.5), y);
  }
  cairo_stroke(cr);
}

void draw_labels(const Canvas& c, const Layout& l, const Type& ty, const Axis& ax, const Axis& ay) {
  const Rect& plot = l.plot;
  const double W = c.width(), pad = 0.6 * ty.label;
  double tick_h = 0;
  for (const Tick& t : ax.ticks) {
    if (t.label.empty()) continue;
    const double w = ax.label_w(t.label);
    // Centred under the tick, but pushed back inside the image at its edges.
    const double x = std::clamp(ax.pixel(t.t), w / 2, std::max(w / 2, W - w / 2));
    tick_h = c.text(x, plot.y1 + 9, t.label, ty.tick, kText, Anchor::center).h;
  }
  for (const Tick& t : ay.ticks)
    if (!t.label.empty()) {
      const double h = c.measure(t.label, ty.tick).h;
      c.text(plot.x0 - 9, ay.pixel(t.t) - h / 2, t.label, ty.tick, kText, Anchor::right);
    }
  if (!l.title.empty())
    c.text(W / 2, pad, c.fit(l.title, ty.title, W - 2 * pad, true), ty.title, kText, Anchor::center, true);
  if (!l.x_label.empty())
    c.text((plot.x0 + plot.x1) / 2, plot.y1 + 9 + tick_h + 4, c.fit(l.x_label, ty.label, W - 2 * pad), ty.label, kText,
           Anchor::center);
  if (!l.y_label.empty())
    c.text(pad, (plot.y0 + plot.y1) / 2, c.fit(l.y_label, ty.label, plot.h()), ty.label, kText, Anchor::center, false,
           true);
}

// Legend: series with a label, in the plot corner that covers the fewest data pixels
// (ties: top-right, top-left, bottom-right, bottom-left). It must fit inside the plot
// area: labels are shortened and surplus rows summarised as "+N more"; in a plot area too
// small even for that there is no legend.
void draw_legend(const Canvas& c, const std::vector<Prepared>& series, const Rect& plot, const Type& ty, double base_w,
                 const std::vector<uint8_t>& mask) {
  std::vector<size_t> entries;
  for (size_t i = 0; i < series.size(); ++i)
    if (!series[i].label.empty()) entries.push_back(i);
  const double px = ty.tick, row = 1.45 * px, swatch = 2.4 * px, inset = 8, in = 0.6 * px;
  const double room_w = plot.w() - 2 * inset, room_h = plot.h() - 2 * inset;
  const double max_label = std::min(std::max(6 * px, plot.w() / 2), room_w - swatch - 3 * in);
  const size_t max_rows = static_cast<size_t>(std::max(0.0, (room_h - 2 * in) / row));
  const size_t shown = entries.size() <= max_rows ? entries.size() : (max_rows > 0 ? max_rows - 1 : 0);
  if (shown == 0 || max_label < c.measure("abc", px).w) return;
  std::vector<std::string> labels;
  for (size_t i = 0; i < shown; ++i) labels.push_back(c.fit(series[entries[i]].label, px, max_label));
  if (shown < entries.size()) {
    // Built by appending: GCC 12 warns (-Wrestrict, wrongly) on "+" + std::string.
    std::string more(1, '+');
    more += std::to_string(entries.size() - shown);
    more += " more";
    labels.push_back(c.fit(more, px, max_label));
  }
  double label_w = 0;
  for (const std::string& s : labels) label_w = std::max(label_w, c.measure(s, px).w);
  const double bw = in + swatch + in + label_w + in, bh = 2 * in + double(labels.size()) * row;
  const double xl = plot.x0 + inset, xr = plot.x1 - inset - bw, yt = plot.y0 + inset, yb = plot.y1 - inset - bh;
  const std::pair<double, double> corners[4] = {{xr, yt}, {xl, yt}, {xr, yb}, {xl, yb}};
  size_t best_cost = SIZE_MAX;
  std::pair<double, double> best = corners[0];
  for (const auto& [bx, by] : corners) {
    size_t cost = 0;
    for (int y = std::max(0, int(by)); y < std::min(c.height(), int(by + bh)); ++y)
      for (int x = std::max(0, int(bx)); x < std::min(c.width(), int(bx + bw)); ++x)
        cost += mask[static_cast<size_t>(y) * c.width() + x];
    if (cost < best_cost) best_cost = cost, best = {bx, by};
  }
  const auto [bx, by] = best;
  cairo_t* cr = c.cr();
  cairo_rectangle(cr, std::round(bx) + 0.5, std::round(by) + 0.5, std::round(bw), std::round(bh));
  c.color(0xFFFFFF, 0.92);
  cairo_fill_preserve(cr);
  c.color(0x909090);
  cairo_set_line_width(cr, 1);
  cairo_stroke(cr);
  for (size_t k = 0; k < labels.size(); ++k) {
    const double ty0 = by + in + double(k) * row, mid = ty0 + row / 2;
    const double h = c.measure(labels[k], px).h;
    if (k < shown) {
      const Prepared& p = series[entries[k]];
      c.color(p.rgb);
      cairo_move_to(cr, bx + in, mid), cairo_line_to(cr, bx + in + swatch, mid);
      cairo_set_line_width(cr, base_w);
      const double dash[2] = {4 * base_w, 2.5 * base_w};
      cairo_set_dash(cr, dash, p.dashed ? 2 : 0, 0);
      cairo_stroke(cr);
      cairo_set_dash(cr, nullptr, 0, 0);
      marker_path(cr, static_cast<int>(entries[k]), bx + in + swatch / 2, mid, 3.5 + 0.5 * base_w);
      cairo_fill(cr);
    }
    c.text(bx + 2 * in + swatch, mid - h / 2, labels[k], px, kText);
  }
}

}  // namespace

void write_png_rgb(const std::string& path, int width, int height, const uint8_t* rgb, int zlevel) {
  if (width <= 0 || height <= 0 || rgb == nullptr)
    throw UserError(path, "no image to write; expected a positive size and pixel data");
  register_gdal();
  QuietGdal quiet;
  GDALDriver* mem = GetGDALDriverManager()->GetDriverByName("MEM");
  GDALDriver* png = GetGDALDriverManager()->GetDriverByName("PNG");
  if (!mem || !png) throw UserError(path, "this GDAL build lacks the MEM or PNG driver");

  DatasetPtr src(mem->Create("", width, height, 3, GDT_Byte, nullptr));
  if (!src) throw UserError(path, "cannot allocate the in-memory image" + gdal_suffix());
  // RasterIO takes a non-const buffer for both directions; GF_Write only reads it.
  const CPLErr io =
      src->RasterIO(GF_Write, 0, 0, width, height, const_cast<uint8_t*>(rgb), width, height,
                    GDT_Byte, 3, nullptr, 3, static_cast<GSpacing>(3) * width, 1, nullptr);
  if (io != CE_None) throw UserError(path, "cannot fill the in-memory image" + gdal_suffix());

  namespace fs = std::filesystem;
  const std::string tmp = path + ".tmp" + std::to_string(::getpid());
  // GDAL may write a side-car "<name>.aux.xml" for metadata PNG cannot hold; it would describe
  // the temporary name, so it goes with the temporary file.
  auto discard = [&tmp] {
    std::error_code ec;
    fs::remove(tmp, ec);
    fs::remove(tmp + ".aux.xml", ec);
  };
  CPLErrorReset();
  char** opts = CSLSetNameValue(nullptr, "ZLEVEL", std::to_string(std::clamp(zlevel, 1, 9)).c_str());
  GDALDataset* out = png->CreateCopy(tmp.c_str(), src.get(), FALSE, opts, nullptr, nullptr);
  CSLDestroy(opts);
  if (!out) {
    const std::string why = gdal_suffix();
    discard();
    throw UserError(path,
                    "cannot create the PNG file; expected an existing, writable directory" + why);
  }
  // The PNG driver writes the whole file inside CreateCopy and returns it reopened; an error
  // reported on the way means the file may be incomplete even though a dataset came back.
  GDALClose(GDALDataset::ToHandle(out));
  if (CPLGetLastErrorType() == CE_Failure || CPLGetLastErrorType() == CE_Fatal) {
    const std::string why = gdal_suffix();
    discard();
    throw UserError(path, "writing the PNG file failed" + why);
  }
  std::error_code ec;
  fs::remove(tmp + ".aux.xml", ec);
  fs::rename(tmp, path, ec);
  if (ec) {
    discard();
    throw UserError(path, "cannot rename the finished file into place: " + ec.message());
  }
}

void write_line_plot_png(const PlotSpec& spec, const std::string& path) {
  const int W = spec.width, H = spec.height;
  if (W < 64 || W > 8192 || H < 64 || H > 8192)
    throw UserError(path, "plot size " + std::to_string(W) + " x " + std::to_string(H) +
                              " is out of range; expected width and height in [64, 8192]");
  if (spec.series.empty()) throw UserError(path, "nothing to plot; expected at least one series");
  Canvas c(W, H);
  const Type ty(H);
  Axis ax, ay;
  ax.log = spec.log_x, ay.log = spec.log_y;
  ax.canvas = ay.canvas = &c;
  ax.font_px = ay.font_px = ty.tick;
  const std::vector<Prepared> series = prepare_series(spec, path, ax, ay);
  const Layout layout = lay_out(c, spec, ty, ax, ay);
  const double base_w = std::clamp(H / 320.0, 2.0, 4.0) + 1;  // at least 3 px: every line has fully covered pixels
  grid_and_frame(c, ax, ay, layout.plot, true);
  const std::vector<uint8_t> mask = draw_data(c, series, ax, ay, layout.plot, base_w);
  grid_and_frame(c, ax, ay, layout.plot, false);
  draw_labels(c, layout, ty, ax, ay);
  draw_legend(c, series, layout.plot, ty, base_w, mask);
  c.write_png(path);
}

}  // namespace rivulet
