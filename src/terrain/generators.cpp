#include <algorithm>
#include <cmath>

#include "rivulet/terrain.h"

namespace rivulet {

namespace {

double smoothstep(double a, double b, double x) {
  const double t = std::clamp((x - a) / (b - a), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

// Value noise: seeded random values on a coarse lattice, bilinearly blended (m).
struct ValueNoise {
  int nx, ny;
  double cell;
  std::vector<double> v;
  ValueNoise(double sx, double sy, double c, uint64_t seed) : cell(c) {
    nx = static_cast<int>(sx / c) + 2;
    ny = static_cast<int>(sy / c) + 2;
    Rng rng(seed);
    v.resize(static_cast<size_t>(nx) * ny);
    for (auto& q : v) q = rng.uniform(-1.0, 1.0);
  }
  double operator()(double x, double y) const {
    const double u = x / cell, w = y / cell;
    const int i = std::clamp(static_cast<int>(u), 0, nx - 2), j = std::clamp(static_cast<int>(w), 0, ny - 2);
    const double fu = smoothstep(0, 1, u - i), fw = smoothstep(0, 1, w - j);
    auto at = [&](int a, int b) { return v[static_cast<size_t>(b) * nx + a]; };
    return (at(i, j) * (1 - fu) + at(i + 1, j) * fu) * (1 - fw) +
           (at(i, j + 1) * (1 - fu) + at(i + 1, j + 1) * fu) * fw;
  }
};

// The paper's cascade (Figure 12): a rock plateau on the west whose top tilts
// toward a cliff, with a shallow groove leading water over the edge into a round
// lake basin at its foot.
double cascade(const GeneratorSettings& s, double x, double y) {
  const double xr = 0.25 * s.size_x;  // cliff edge
  const double lake_r = 0.15 * std::min(s.size_x, s.size_y);
  const double cx = xr + 0.85 * lake_r, cy = 0.5 * s.size_y;
  const double d = std::hypot(x - cx, y - cy);
  double ground = 0.02 * std::abs(y - cy) + 0.01 * std::max(0.0, x - cx);
  if (d < lake_r) ground -= s.depth * (1 - (d / lake_r) * (d / lake_r));
  // A low rim on the east, north and south: the basin holds what splashes out of the lake.
  ground += 1.5 * smoothstep(0.8 * s.size_x, s.size_x, x);
  ground += 1.5 * (smoothstep(0.8 * s.size_y, s.size_y, y) + smoothstep(0.2 * s.size_y, 0.0, y));
  const double groove = 1.0 * std::exp(-((y - cy) * (y - cy)) / (2 * 2.0 * 2.0));
  const double back = 3.0 * smoothstep(0.1 * s.size_x, 0.0, x);  // a wall behind the spring
  const double top = s.cliff_height + 0.12 * (xr - x) + back - groove;
  const double rock = top * (1 - smoothstep(xr - 1.5, xr + 0.5, x));
  return std::max(rock, ground);
}

double channel(const GeneratorSettings& s, double x, double y) {
  const double off = std::abs(x - 0.5 * s.size_x) - 0.5 * s.bed_width;
  const double bank = s.depth * std::clamp(off / s.bank_width, 0.0, 1.0);
  return bank + s.slope * y;
}

}  // namespace

Heightfield generate_terrain(const GeneratorSettings& s) {
  if (!(s.size_x > 0) || !(s.size_y > 0)) throw UserError("", "terrain size must be > 0");
  if (s.cells_x < 2 || s.cells_y < 2) throw UserError("", "terrain needs at least 2 cells per axis");
  const double dx = s.size_x / (s.cells_x - 1), dy = s.size_y / (s.cells_y - 1);
  const ValueNoise noise(s.size_x, s.size_y, std::max(4 * dx, 1e-6), s.seed);
  std::vector<float> h(static_cast<size_t>(s.cells_x) * s.cells_y);
  for (int j = 0; j < s.cells_y; ++j)
    for (int i = 0; i < s.cells_x; ++i) {
      const double x = i * dx, y = j * dy;
      double z = 0;
      if (s.kind == "cascade") {
        z = cascade(s, x, y);
      } else if (s.kind == "plane") {
        z = s.slope * y;
      } else if (s.kind == "bowl") {
        const double r = 0.5 * std::min(s.size_x, s.size_y);
        const double d = std::hypot(x - 0.5 * s.size_x, y - 0.5 * s.size_y) / r;
        z = s.depth * d * d;
      } else if (s.kind == "channel") {
        z = channel(s, x, y);
      } else {
        throw UserError("", "unknown terrain generator '" + s.kind +
                                "' (expected cascade, plane, bowl or channel)");
      }
      if (s.roughness > 0) z += s.roughness * noise(x, y);
      h[static_cast<size_t>(j) * s.cells_x + i] = static_cast<float>(z);
    }
  return Heightfield(s.cells_x, s.cells_y, dx, dy, 0.0, 0.0, std::move(h));
}

}  // namespace rivulet
