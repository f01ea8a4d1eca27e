// rivulet output: line charts rasterised in memory (own bitmap font and line drawing) and PNG
// writing through GDAL.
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
#include <string_view>
#include <utility>
#include <vector>

#include "core/gdal_support.h"
#include "rivulet/core.h"

namespace rivulet {
namespace {

using detail::DatasetPtr;
using detail::QuietGdal;
using detail::gdal_suffix;
using detail::register_gdal;

// ---------------------------------------------------------------------------------------------
// GDAL plumbing


// ---------------------------------------------------------------------------------------------
// Bitmap font: printable ASCII 32..126, 5 columns x 8 rows per glyph. Each entry lists the rows
// top to bottom separated by '|' ('#' ink, '.' paper). Capitals and digits use rows 0-6 (the
// baseline is under row 6); row 7 holds descenders.

constexpr int kGlyphW = 5;
constexpr int kGlyphH = 8;
constexpr int kCapH = 7;     // height of capitals and digits, for vertical centring
constexpr int kAdvance = 6;  // glyph width plus one column of spacing

constexpr const char* kFont[95] = {
    ".....|.....|.....|.....|.....|.....|.....|.....",  // ' '
    "..#..|..#..|..#..|..#..|..#..|.....|..#..|.....",  // !
    ".#.#.|.#.#.|.....|.....|.....|.....|.....|.....",  // "
    ".#.#.|.#.#.|#####|.#.#.|#####|.#.#.|.#.#.|.....",  // #
    "..#..|.####|#.#..|.###.|..#.#|####.|..#..|.....",  // $
    "##...|##..#|...#.|..#..|.#...|#..##|...##|.....",  // %
    ".##..|#..#.|#.#..|.#...|#.#.#|#..#.|.##.#|.....",  // &
    "..#..|..#..|.#...|.....|.....|.....|.....|.....",  // '
    "...#.|..#..|.#...|.#...|.#...|..#..|...#.|.....",  // (
    ".#...|..#..|...#.|...#.|...#.|..#..|.#...|.....",  // )
    ".....|..#..|#.#.#|.###.|#.#.#|..#..|.....|.....",  // *
    ".....|..#..|..#..|#####|..#..|..#..|.....|.....",  // +
    ".....|.....|.....|.....|.....|.##..|..#..|.#...",  // ,
    ".....|.....|.....|#####|.....|.....|.....|.....",  // -
    ".....|.....|.....|.....|.....|.##..|.##..|.....",  // .
    ".....|....#|...#.|..#..|.#...|#....|.....|.....",  // /
    ".###.|#...#|#..##|#.#.#|##..#|#...#|.###.|.....",  // 0
    "..#..|.##..|..#..|..#..|..#..|..#..|.###.|.....",  // 1
    ".###.|#...#|....#|...#.|..#..|.#...|#####|.....",  // 2
    "#####|...#.|..#..|...#.|....#|#...#|.###.|.....",  // 3
    "...#.|..##.|.#.#.|#..#.|#####|...#.|...#.|.....",  // 4
    "#####|#....|####.|....#|....#|#...#|.###.|.....",  // 5
    "..##.|.#...|#....|####.|#...#|#...#|.###.|.....",  // 6
    "#####|....#|...#.|..#..|.#...|.#...|.#...|.....",  // 7
    ".###.|#...#|#...#|.###.|#...#|#...#|.###.|.....",  // 8
    ".###.|#...#|#...#|.####|....#|...#.|.##..|.....",  // 9
    ".....|.##..|.##..|.....|.##..|.##..|.....|.....",  // :
    ".....|.##..|.##..|.....|.##..|.##..|..#..|.#...",  // ;
    "...#.|..#..|.#...|#....|.#...|..#..|...#.|.....",  // <
    ".....|.....|#####|.....|#####|.....|.....|.....",  // =
    ".#...|..#..|...#.|....#|...#.|..#..|.#...|.....",  // >
    ".###.|#...#|....#|...#.|..#..|.....|..#..|.....",  // ?
    ".###.|#...#|....#|.##.#|#.#.#|#.#.#|.###.|.....",  // @
    ".###.|#...#|#...#|#####|#...#|#...#|#...#|.....",  // A
    "####.|#...#|#...#|####.|#...#|#...#|####.|.....",  // B
    ".###.|#...#|#....|#....|#....|#...#|.###.|.....",  // C
    "###..|#..#.|#...#|#...#|#...#|#..#.|###..|.....",  // D
    "#####|#....|#....|####.|#....|#....|#####|.....",  // E
    "#####|#....|#....|####.|#....|#....|#....|.....",  // F
    ".###.|#...#|#....|#.###|#...#|#...#|.####|.....",  // G
    "#...#|#...#|#...#|#####|#...#|#...#|#...#|.....",  // H
    ".###.|..#..|..#..|..#..|..#..|..#..|.###.|.....",  // I
    "..###|...#.|...#.|...#.|...#.|#..#.|.##..|.....",  // J
    "#...#|#..#.|#.#..|##...|#.#..|#..#.|#...#|.....",  // K
    "#....|#....|#....|#....|#....|#....|#####|.....",  // L
    "#...#|##.##|#.#.#|#.#.#|#...#|#...#|#...#|.....",  // M
    "#...#|#...#|##..#|#.#.#|#..##|#...#|#...#|.....",  // N
    ".###.|#...#|#...#|#...#|#...#|#...#|.###.|.....",  // O
    "####.|#...#|#...#|####.|#....|#....|#....|.....",  // P
    ".###.|#...#|#...#|#...#|#.#.#|#..#.|.##.#|.....",  // Q
    "####.|#...#|#...#|####.|#.#..|#..#.|#...#|.....",  // R
    ".####|#....|#....|.###.|....#|....#|####.|.....",  // S
    "#####|..#..|..#..|..#..|..#..|..#..|..#..|.....",  // T
    "#...#|#...#|#...#|#...#|#...#|#...#|.###.|.....",  // U
    "#...#|#...#|#...#|#...#|#...#|.#.#.|..#..|.....",  // V
    "#...#|#...#|#...#|#.#.#|#.#.#|#.#.#|.#.#.|.....",  // W
    "#...#|#...#|.#.#.|..#..|.#.#.|#...#|#...#|.....",  // X
    "#...#|#...#|.#.#.|..#..|..#..|..#..|..#..|.....",  // Y
    "#####|....#|...#.|..#..|.#...|#....|#####|.....",  // Z
    ".###.|.#...|.#...|.#...|.#...|.#...|.###.|.....",  // [
    ".....|#....|.#...|..#..|...#.|....#|.....|.....",  // backslash
    ".###.|...#.|...#.|...#.|...#.|...#.|.###.|.....",  // ]
    "..#..|.#.#.|#...#|.....|.....|.....|.....|.....",  // ^
    ".....|.....|.....|.....|.....|.....|.....|#####",  // _
    ".#...|..#..|...#.|.....|.....|.....|.....|.....",  // `
    ".....|.....|.###.|....#|.####|#...#|.####|.....",  // a
    "#....|#....|#.##.|##..#|#...#|#...#|####.|.....",  // b
    ".....|.....|.###.|#....|#....|#...#|.###.|.....",  // c
    "....#|....#|.##.#|#..##|#...#|#...#|.####|.....",  // d
    ".....|.....|.###.|#...#|#####|#....|.###.|.....",  // e
    "..##.|.#..#|.#...|###..|.#...|.#...|.#...|.....",  // f
    ".....|.....|.####|#...#|#...#|.####|....#|.###.",  // g
    "#....|#....|#.##.|##..#|#...#|#...#|#...#|.....",  // h
    "..#..|.....|.##..|..#..|..#..|..#..|.###.|.....",  // i
    "...#.|.....|..##.|...#.|...#.|...#.|#..#.|.##..",  // j
    "#....|#....|#..#.|#.#..|##...|#.#..|#..#.|.....",  // k
    ".##..|..#..|..#..|..#..|..#..|..#..|.###.|.....",  // l
    ".....|.....|##.#.|#.#.#|#.#.#|#...#|#...#|.....",  // m
    ".....|.....|#.##.|##..#|#...#|#...#|#...#|.....",  // n
    ".....|.....|.###.|#...#|#...#|#...#|.###.|.....",  // o
    ".....|.....|####.|#...#|#...#|####.|#....|#....",  // p
    ".....|.....|.####|#...#|#...#|.####|....#|....#",  // q
    ".....|.....|#.##.|##..#|#....|#....|#....|.....",  // r
    ".....|.....|.####|#....|.###.|....#|####.|.....",  // s
    ".#...|.#...|###..|.#...|.#...|.#..#|..##.|.....",  // t
    ".....|.....|#...#|#...#|#...#|#..##|.##.#|.....",  // u
    ".....|.....|#...#|#...#|#...#|.#.#.|..#..|.....",  // v
    ".....|.....|#...#|#...#|#.#.#|#.#.#|.#.#.|.....",  // w
    ".....|.....|#...#|.#.#.|..#..|.#.#.|#...#|.....",  // x
    ".....|.....|#...#|#...#|#...#|.####|....#|.###.",  // y
    ".....|.....|#####|...#.|..#..|.#...|#####|.....",  // z
    "...#.|..#..|..#..|.#...|..#..|..#..|...#.|.....",  // {
    "..#..|..#..|..#..|..#..|..#..|..#..|..#..|.....",  // |
    ".#...|..#..|..#..|...#.|..#..|..#..|.#...|.....",  // }
    ".....|.....|.#...|#.#.#|...#.|.....|.....|.....",  // ~
};

// Every glyph string must have exactly kGlyphH rows of kGlyphW cells, or glyph_ink() would read
// the wrong cells; checked at compile time.
constexpr bool font_is_well_formed() {
  for (const char* g : kFont) {
    int n = 0;
    for (; g[n] != '\0'; ++n) {
      const bool separator = n % (kGlyphW + 1) == kGlyphW;
      if (separator ? g[n] != '|' : (g[n] != '#' && g[n] != '.')) return false;
    }
    if (n != kGlyphH * (kGlyphW + 1) - 1) return false;
  }
  return true;
}
static_assert(font_is_well_formed(), "kFont: every glyph needs 8 rows of 5 '#'/'.' cells");

bool glyph_ink(char c, int col, int row) {
  const auto u = static_cast<unsigned char>(c);
  const char* g = kFont[(u >= 32 && u <= 126) ? u - 32 : '?' - 32];
  return g[row * (kGlyphW + 1) + col] == '#';
}

// The drawable form of s: each UTF-8 sequence and each control character becomes one '?', so
// the drawn width matches what a reader counts as characters.
std::string printable(std::string_view s) {
  std::string out;
  out.reserve(s.size());
  for (size_t i = 0; i < s.size(); ++i) {
    const auto u = static_cast<unsigned char>(s[i]);
    if (u >= 32 && u <= 126) {
      out += s[i];
    } else if (u < 0x80 || u >= 0xC0) {
      out += '?';  // a control character or the lead byte of a multi-byte sequence
    }              // UTF-8 continuation bytes (0x80..0xBF) add nothing
  }
  return out;
}

int text_width(std::string_view s, int scale = 1) {
  return s.empty() ? 0 : (static_cast<int>(s.size()) * kAdvance - 1) * scale;
}

// s shortened with "..." so that it is at most max_px wide.
std::string fit_text(const std::string& s, int max_px, int scale = 1) {
  if (text_width(s, scale) <= max_px) return s;
  const int chars = (max_px / scale + 1) / kAdvance;
  if (chars <= 3) return s.substr(0, std::max(0, chars));
  return s.substr(0, chars - 3) + "...";
}

// ---------------------------------------------------------------------------------------------
// Canvas and primitives

constexpr uint32_t kWhite = 0xFFFFFF;
constexpr uint32_t kBlack = 0x000000;
constexpr uint32_t kText = 0x202020;
constexpr uint32_t kGrid = 0xE8E8E8;
constexpr uint32_t kLegendFrame = 0x909090;

// The common "tab10" hues without its gray and olive: no series colour can be mistaken for the
// gray grid, frame or text.
constexpr uint32_t kPalette[8] = {0x1F77B4, 0xD62728, 0x2CA02C, 0xFF7F0E,
                                  0x9467BD, 0x8C564B, 0xE377C2, 0x17BECF};

struct Rect {
  int x0, y0, x1, y1;  // inclusive
  bool contains(int x, int y) const { return x >= x0 && x <= x1 && y >= y0 && y <= y1; }
};

class Canvas {
 public:
  Canvas(int w, int h)
      : w_(w), h_(h), px_(static_cast<size_t>(w) * h * 3, 255), clip_{0, 0, w - 1, h - 1} {}
  int width() const { return w_; }
  int height() const { return h_; }
  const uint8_t* data() const { return px_.data(); }

  // Pixels outside the clip rectangle (and the image) are silently dropped.
  void set_clip(Rect r) {
    clip_ = {std::max(r.x0, 0), std::max(r.y0, 0), std::min(r.x1, w_ - 1), std::min(r.y1, h_ - 1)};
  }
  void reset_clip() { clip_ = {0, 0, w_ - 1, h_ - 1}; }

  // Returns whether the pixel was inside the clip rectangle.
  bool set(int x, int y, uint32_t rgb) {
    if (!clip_.contains(x, y)) return false;
    uint8_t* p = &px_[(static_cast<size_t>(y) * w_ + x) * 3];
    p[0] = static_cast<uint8_t>(rgb >> 16);
    p[1] = static_cast<uint8_t>(rgb >> 8);
    p[2] = static_cast<uint8_t>(rgb);
    return true;
  }
  void fill(Rect r, uint32_t rgb) {
    for (int y = r.y0; y <= r.y1; ++y)
      for (int x = r.x0; x <= r.x1; ++x) set(x, y, rgb);
  }
  void frame(Rect r, uint32_t rgb) {
    for (int x = r.x0; x <= r.x1; ++x) set(x, r.y0, rgb), set(x, r.y1, rgb);
    for (int y = r.y0; y <= r.y1; ++y) set(r.x0, y, rgb), set(r.x1, y, rgb);
  }
  void hline(int x0, int x1, int y, uint32_t rgb) { fill({x0, y, x1, y}, rgb); }
  void vline(int x, int y0, int y1, uint32_t rgb) { fill({x, y0, x, y1}, rgb); }

 private:
  int w_, h_;
  std::vector<uint8_t> px_;
  Rect clip_;
};

// Text with its top-left corner at (x, y); s must already be printable().
void draw_text(Canvas& c, int x, int y, std::string_view s, uint32_t rgb, int scale = 1) {
  for (size_t i = 0; i < s.size(); ++i) {
    const int gx = x + static_cast<int>(i) * kAdvance * scale;
    for (int row = 0; row < kGlyphH; ++row)
      for (int col = 0; col < kGlyphW; ++col)
        if (glyph_ink(s[i], col, row))
          c.fill({gx + col * scale, y + row * scale, gx + (col + 1) * scale - 1,
                  y + (row + 1) * scale - 1},
                 rgb);
  }
}

// Text rotated a quarter turn counter-clockwise (read bottom to top), as y-axis labels are;
// (x, y) is the bottom-left corner of the rotated text's box, i.e. where the first glyph starts.
void draw_text_up(Canvas& c, int x, int y, std::string_view s, uint32_t rgb) {
  for (size_t i = 0; i < s.size(); ++i) {
    const int along = static_cast<int>(i) * kAdvance;
    for (int row = 0; row < kGlyphH; ++row)
      for (int col = 0; col < kGlyphW; ++col)
        if (glyph_ink(s[i], col, row)) c.set(x + row, y - along - col, rgb);
  }
}

// Pen state carried along a polyline so dashes continue across its vertices.
struct Pen {
  uint32_t rgb = kBlack;
  bool dashed = false;
  double travelled = 0;  // path length covered so far (px), in gaps as well as dashes
  static constexpr double kDashOn = 7, kDashPeriod = 11;
  bool ink() const { return !dashed || std::fmod(travelled, kDashPeriod) < kDashOn; }
};

// Bresenham line 2 px wide: each step also paints the neighbour across the minor axis, so a
// shallow line is 2 px tall and a steep one 2 px wide. Pixels that land inside the clip rectangle
// are marked in `mask` (one byte per image pixel) when given.
void draw_line(Canvas& c, int x0, int y0, int x1, int y1, Pen& pen,
               std::vector<uint8_t>* mask = nullptr) {
  const int dx = std::abs(x1 - x0), dy = -std::abs(y1 - y0);
  const int sx = x0 < x1 ? 1 : -1, sy = y0 < y1 ? 1 : -1;
  const bool shallow = dx >= -dy;
  auto plot = [&](int x, int y) {
    if (c.set(x, y, pen.rgb) && mask) (*mask)[static_cast<size_t>(y) * c.width() + x] = 1;
  };
  int err = dx + dy;
  for (;;) {
    if (pen.ink()) {
      plot(x0, y0);
      if (shallow) {
        plot(x0, y0 + 1);
      } else {
        plot(x0 + 1, y0);
      }
    }
    if (x0 == x1 && y0 == y1) break;
    const int e2 = 2 * err;
    bool moved_x = false, moved_y = false;
    if (e2 >= dy) err += dy, x0 += sx, moved_x = true;
    if (e2 <= dx) err += dx, y0 += sy, moved_y = true;
    pen.travelled += (moved_x && moved_y) ? 1.41421356 : 1.0;
  }
}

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
  double prev_pos = 0;
  int prev_w = 0;
  bool have_prev = false;
  for (const Tick& t : ticks) {
    if (t.label.empty()) continue;
    const double pos = a.pixel(t.t);
    const int w = horizontal ? text_width(t.label) : kCapH;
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

constexpr int kPad = 10;       // outer margin of the image
constexpr int kTickMajor = 5;  // tick lengths outside the plot frame
constexpr int kTickMinor = 3;
constexpr int kLabelGap = 4;    // between a tick's end and its label
constexpr int kLegendRow = 13;  // legend line pitch
constexpr int kSwatch = 26;     // legend line sample length

struct Prepared {
  uint32_t rgb;
  bool dashed;
  std::string label;
  std::vector<std::pair<double, double>> pts;  // axis units; NaN x marks a break
};

void draw_marker(Canvas& c, int x, int y, int half, uint32_t rgb, std::vector<uint8_t>* mask) {
  for (int yy = y - half; yy <= y + half; ++yy)
    for (int xx = x - half; xx <= x + half; ++xx)
      if (c.set(xx, yy, rgb) && mask) (*mask)[static_cast<size_t>(yy) * c.width() + xx] = 1;
}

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
    Prepared p{s.rgb != 0 ? (s.rgb & 0xFFFFFF) : kPalette[i % 8], s.dashed, printable(s.label), {}};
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

// The texts around the chart (those that fit) and the data area they leave.
struct Layout {
  std::string title, x_label, y_label;
  int title_scale = 1;
  Rect plot{0, 0, 0, 0};
};

// Vertical first: the y tick labels (and so the left margin) depend on the plot height.
// Small images give up the x label, then the title, before the data area drops below half
// the height; the same goes for the y label and half the width. Places both axes and
// makes their ticks.
Layout lay_out(const PlotSpec& spec, Axis& ax, Axis& ay) {
  const int W = spec.width, H = spec.height;
  Layout l;
  l.title = printable(spec.title);
  l.x_label = printable(spec.x_label), l.y_label = printable(spec.y_label);
  l.title_scale = text_width(l.title, 2) <= W - 2 * kPad ? 2 : 1;
  int top = 0, bottom = 0;
  for (int dropped = 0; dropped < 3; ++dropped) {
    top = kPad + (l.title.empty() ? 4 : kGlyphH * l.title_scale + 10);
    bottom = kTickMajor + kLabelGap + kGlyphH + (l.x_label.empty() ? 0 : 8 + kGlyphH) + kPad;
    if (H - top - bottom >= H / 2) break;
    (l.x_label.empty() ? l.title : l.x_label).clear();
  }
  if (H - top - bottom < H / 2) {  // still too small: squeeze the margins, text may be clipped
    top = std::min(top, H / 4);
    bottom = std::min(bottom, H / 4);
  }
  const int plot_top = top, plot_bottom = H - 1 - bottom;
  ay.p0 = plot_bottom, ay.p1 = plot_top;
  make_ticks(ay, false);
  int y_tick_w = 0;
  for (const Tick& t : ay.ticks) y_tick_w = std::max(y_tick_w, text_width(t.label));
  const int right = std::min(28, W / 6);  // room for half of the last x tick label
  auto left_margin = [&] {
    return kPad + (l.y_label.empty() ? 0 : kGlyphH + 8) + y_tick_w + kLabelGap + kTickMajor + 1;
  };
  if (W - left_margin() - right < W / 2) l.y_label.clear();
  const int left = std::min(left_margin(), W / 3);
  const int plot_left = left, plot_right = W - 1 - right;
  ax.p0 = plot_left, ax.p1 = plot_right;
  make_ticks(ax, true);
  l.plot = {plot_left, plot_top, plot_right, plot_bottom};
  return l;
}

// Grid at labelled ticks, under the data.
void draw_grid(Canvas& c, const Axis& ax, const Axis& ay, const Rect& plot) {
  for (const Tick& t : ax.ticks)
    if (!t.label.empty())
      c.vline(static_cast<int>(std::lround(ax.pixel(t.t))), plot.y0, plot.y1, kGrid);
  for (const Tick& t : ay.ticks)
    if (!t.label.empty())
      c.hline(plot.x0, plot.x1, static_cast<int>(std::lround(ay.pixel(t.t))), kGrid);
}

// Data: polylines, then markers on top, each series over the previous ones, clipped to
// the data area. The mask records data pixels so that the legend can avoid them.
void draw_data(Canvas& c, const std::vector<Prepared>& series, const Axis& ax, const Axis& ay, const Rect& plot,
               std::vector<uint8_t>& mask) {
  size_t total_points = 0;
  for (const Prepared& p : series) total_points += p.pts.size();
  const int marker_half =
      total_points > static_cast<size_t>(plot.x1 - plot.x0) / 3 ? 1 : 2;  // dense data: smaller
  c.set_clip(plot);
  auto to_px = [&](const std::pair<double, double>& q) {
    return std::pair<int, int>(static_cast<int>(std::lround(ax.pixel(q.first))),
                               static_cast<int>(std::lround(ay.pixel(q.second))));
  };
  for (const Prepared& p : series) {
    Pen pen{p.rgb, p.dashed};
    for (size_t k = 1; k < p.pts.size(); ++k) {
      if (std::isnan(p.pts[k - 1].first) || std::isnan(p.pts[k].first)) continue;
      const auto [x0, y0] = to_px(p.pts[k - 1]);
      const auto [x1, y1] = to_px(p.pts[k]);
      draw_line(c, x0, y0, x1, y1, pen, &mask);
    }
    for (const auto& q : p.pts) {
      if (std::isnan(q.first)) continue;
      const auto [x, y] = to_px(q);
      draw_marker(c, x, y, marker_half, p.rgb, &mask);
    }
  }
  c.reset_clip();
}

// Frame just outside the data area, ticks outside the frame, tick labels; returns the frame.
Rect draw_axes(Canvas& c, const Axis& ax, const Axis& ay, const Rect& plot) {
  const int W = c.width();
  const Rect frame{plot.x0 - 1, plot.y0 - 1, plot.x1 + 1, plot.y1 + 1};
  c.frame(frame, kBlack);
  for (const Tick& t : ax.ticks) {
    const int x = static_cast<int>(std::lround(ax.pixel(t.t)));
    const int len = t.label.empty() ? kTickMinor : kTickMajor;
    c.vline(x, frame.y1 + 1, frame.y1 + len, kBlack);
    // Centred under the tick, but pushed back inside the image at its edges.
    const int w = text_width(t.label);
    if (!t.label.empty())
      draw_text(c, std::clamp(x - w / 2, 0, std::max(0, W - w)), frame.y1 + kTickMajor + kLabelGap,
                t.label, kText);
  }
  for (const Tick& t : ay.ticks) {
    const int y = static_cast<int>(std::lround(ay.pixel(t.t)));
    const int len = t.label.empty() ? kTickMinor : kTickMajor;
    c.hline(frame.x0 - len, frame.x0 - 1, y, kBlack);
    if (!t.label.empty())
      draw_text(c, frame.x0 - kTickMajor - kLabelGap - text_width(t.label), y - kCapH / 2, t.label,
                kText);
  }
  return frame;
}

// Title centred on the image, axis labels centred on the plot area.
void draw_titles(Canvas& c, const Layout& l, const Rect& frame) {
  const int W = c.width();
  const Rect& plot = l.plot;
  if (!l.title.empty()) {
    const std::string s = fit_text(l.title, W - 2 * kPad, l.title_scale);
    draw_text(c, (W - text_width(s, l.title_scale)) / 2, kPad, s, kText, l.title_scale);
  }
  if (!l.x_label.empty()) {
    const std::string s = fit_text(l.x_label, W - 2 * kPad);
    const int cx = (plot.x0 + plot.x1) / 2;
    draw_text(c, std::max(kPad, cx - text_width(s) / 2),
              frame.y1 + kTickMajor + kLabelGap + kGlyphH + 8, s, kText);
  }
  if (!l.y_label.empty()) {
    const std::string s = fit_text(l.y_label, plot.y1 - plot.y0 + 1);
    const int cy = (plot.y0 + plot.y1) / 2;
    draw_text_up(c, kPad, cy + text_width(s) / 2, s, kText);
  }
}

// The top-left corner of a bw x bh box in the plot corner that covers the fewest data
// pixels (ties go to top-right, top-left, bottom-right, bottom-left in that order).
std::pair<int, int> emptiest_corner(const Rect& plot, int inset, int bw, int bh, const std::vector<uint8_t>& mask,
                                    int W, int H) {
  const int xl = plot.x0 + inset, xr = plot.x1 - inset - bw + 1;
  const int yt = plot.y0 + inset, yb = plot.y1 - inset - bh + 1;
  const std::pair<int, int> corners[4] = {{xr, yt}, {xl, yt}, {xr, yb}, {xl, yb}};
  size_t best_cost = SIZE_MAX;
  std::pair<int, int> best = corners[0];
  for (const auto& [bx, by] : corners) {
    size_t cost = 0;
    for (int y = std::max(by, 0); y < std::min(by + bh, H); ++y)
      for (int x = std::max(bx, 0); x < std::min(bx + bw, W); ++x)
        cost += mask[static_cast<size_t>(y) * W + x];
    if (cost < best_cost) best_cost = cost, best = {bx, by};
  }
  return best;
}

// Legend: series with a label, in the plot corner that covers the fewest data pixels. It
// must fit inside the plot area: labels are shortened and surplus rows summarised as
// "+N more"; in a plot area too small even for that there is no legend.
void draw_legend(Canvas& c, const std::vector<Prepared>& series, const Rect& plot, const std::vector<uint8_t>& mask) {
  std::vector<const Prepared*> entries;
  for (const Prepared& p : series)
    if (!p.label.empty()) entries.push_back(&p);
  const int inset = 8;
  const int legend_fixed_w = 6 + kSwatch + 6 + 7;  // everything but the label text
  const int room_w = plot.x1 - plot.x0 + 1 - 2 * inset;
  const int room_h = plot.y1 - plot.y0 + 1 - 2 * inset;
  const int max_label_px =
      std::min(std::max(6 * kAdvance, (plot.x1 - plot.x0) / 2), room_w - legend_fixed_w);
  const int max_rows = std::max(0, (room_h - 12 + (kLegendRow - kCapH)) / kLegendRow);
  const size_t shown = entries.size() <= static_cast<size_t>(max_rows)
                           ? entries.size()
                           : static_cast<size_t>(std::max(0, max_rows - 1));
  if (shown == 0 || max_label_px < text_width("abc")) return;
  std::vector<std::string> labels;
  int label_w = 0;
  for (size_t i = 0; i < shown; ++i) labels.push_back(fit_text(entries[i]->label, max_label_px));
  if (shown < entries.size()) {
    // Built by appending: GCC 12 warns (-Wrestrict, wrongly) on "+" + std::string.
    std::string more(1, '+');
    more += std::to_string(entries.size() - shown);
    more += " more";
    labels.push_back(fit_text(more, max_label_px));
  }
  for (const std::string& l : labels) label_w = std::max(label_w, text_width(l));
  const int bw = 6 + kSwatch + 6 + label_w + 7;
  const int bh = 6 + static_cast<int>(labels.size()) * kLegendRow - (kLegendRow - kCapH) + 6;
  const auto [bx, by] = emptiest_corner(plot, inset, bw, bh, mask, c.width(), c.height());
  c.fill({bx, by, bx + bw - 1, by + bh - 1}, kWhite);
  c.frame({bx, by, bx + bw - 1, by + bh - 1}, kLegendFrame);
  for (size_t i = 0; i < labels.size(); ++i) {
    const int ty = by + 6 + static_cast<int>(i) * kLegendRow;
    if (i == shown) {  // the "+N more" row has no colour sample
      draw_text(c, bx + 6, ty, labels[i], kText);
      break;
    }
    const int ly = ty + kCapH / 2;
    Pen pen{entries[i]->rgb, entries[i]->dashed};
    draw_line(c, bx + 6, ly, bx + 6 + kSwatch - 1, ly, pen);
    draw_marker(c, bx + 6 + kSwatch / 2, ly, 2, entries[i]->rgb, nullptr);
    draw_text(c, bx + 6 + kSwatch + 6, ty, labels[i], kText);
  }
}

}  // namespace

void write_png_rgb(const std::string& path, int width, int height, const uint8_t* rgb) {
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
  GDALDataset* out = png->CreateCopy(tmp.c_str(), src.get(), FALSE, nullptr, nullptr, nullptr);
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
  Axis ax, ay;
  ax.log = spec.log_x, ay.log = spec.log_y;
  const std::vector<Prepared> series = prepare_series(spec, path, ax, ay);
  const Layout layout = lay_out(spec, ax, ay);
  Canvas c(W, H);
  draw_grid(c, ax, ay, layout.plot);
  std::vector<uint8_t> mask(static_cast<size_t>(W) * H, 0);
  draw_data(c, series, ax, ay, layout.plot, mask);
  const Rect frame = draw_axes(c, ax, ay, layout.plot);
  draw_titles(c, layout, frame);
  draw_legend(c, series, layout.plot, mask);
  write_png_rgb(path, W, H, c.data());
}

}  // namespace rivulet
