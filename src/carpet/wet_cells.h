// Internal: the wet terrain the surface metrics are taken over, shared by the carpet,
// splat and mesh coverage.
#pragma once

#include <algorithm>
#include <cstdint>
#include <limits>
#include <vector>

#include "rivulet/state.h"
#include "rivulet/terrain.h"

namespace rivulet::detail {

/// The particles binned horizontally in bins of at least `reach`, over their bounding
/// box grown by `reach` and clipped to the terrain.
class ParticleBins {
 public:
  ParticleBins(const Heightfield& t, const Particles& p, float reach, float cell) : p_(p) {
    if (p.size() == 0) return;
    float xb = -std::numeric_limits<float>::max(), yb = xb;
    xa_ = ya_ = std::numeric_limits<float>::max();
    for (size_t k = 0; k < p.size(); ++k) {
      xa_ = std::min(xa_, p.x[k]);
      ya_ = std::min(ya_, p.y[k]);
      xb = std::max(xb, p.x[k]);
      yb = std::max(yb, p.y[k]);
    }
    xa_ = std::max(xa_ - reach, static_cast<float>(t.x0()));
    ya_ = std::max(ya_ - reach, static_cast<float>(t.y0()));
    xb_ = std::min(xb + reach, static_cast<float>(t.x1()));
    yb_ = std::min(yb + reach, static_cast<float>(t.y1()));
    bin_ = std::max(reach, cell);
    bx_ = static_cast<int>((xb_ - xa_) / bin_) + 1;
    by_ = static_cast<int>((yb_ - ya_) / bin_) + 1;
    bins_.resize(static_cast<size_t>(bx_) * by_);
    for (size_t k = 0; k < p.size(); ++k) bins_[bin_of(p.x[k], p.y[k])].push_back(static_cast<uint32_t>(k));
  }
  float xa() const { return xa_; }
  float ya() const { return ya_; }
  float xb() const { return xb_; }
  float yb() const { return yb_; }
  /// Calls f(k) for the particles of the 3 x 3 bins around (x, y) until f returns true;
  /// returns whether one did.
  template <typename F>
  bool any_near(float x, float y, F f) const {
    if (bins_.empty()) return false;
    const int i = std::clamp(static_cast<int>((x - xa_) / bin_), 0, bx_ - 1);
    const int j = std::clamp(static_cast<int>((y - ya_) / bin_), 0, by_ - 1);
    for (int b = std::max(0, j - 1); b <= std::min(by_ - 1, j + 1); ++b)
      for (int a = std::max(0, i - 1); a <= std::min(bx_ - 1, i + 1); ++a)
        for (uint32_t k : bins_[static_cast<size_t>(b) * bx_ + a])
          if (f(k)) return true;
    return false;
  }

 private:
  size_t bin_of(float x, float y) const {
    const int i = std::clamp(static_cast<int>((x - xa_) / bin_), 0, bx_ - 1);
    const int j = std::clamp(static_cast<int>((y - ya_) / bin_), 0, by_ - 1);
    return static_cast<size_t>(j) * bx_ + i;
  }
  const Particles& p_;
  float xa_ = 0, ya_ = 0, xb_ = 0, yb_ = 0, bin_ = 1;
  int bx_ = 0, by_ = 0;
  std::vector<std::vector<uint32_t>> bins_;
};

/// Calls f(x, y, bins) for the centres of the cells of edge `cell` that lie within
/// wet_radius of some particle (horizontally): the wet terrain.
template <typename F>
void for_wet_cells(const Heightfield& t, const Particles& p, float wet_radius, float cell, F f) {
  if (p.size() == 0 || !(cell > 0)) return;
  const ParticleBins bins(t, p, wet_radius, cell);
  const int nx = std::max(0, static_cast<int>((bins.xb() - bins.xa()) / cell));
  const int ny = std::max(0, static_cast<int>((bins.yb() - bins.ya()) / cell));
  const float w2 = wet_radius * wet_radius;
  for (int cj = 0; cj < ny; ++cj)
    for (int ci = 0; ci < nx; ++ci) {
      const float x = bins.xa() + (ci + 0.5f) * cell, y = bins.ya() + (cj + 0.5f) * cell;
      const bool wet = bins.any_near(x, y, [&](uint32_t k) {
        const float dx = p.x[k] - x, dy = p.y[k] - y;
        return dx * dx + dy * dy < w2;
      });
      if (wet) f(x, y, bins);
    }
}

}  // namespace rivulet::detail
