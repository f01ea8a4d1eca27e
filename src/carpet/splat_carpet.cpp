#include "rivulet/splat_carpet.h"

#include <algorithm>
#include <cmath>

namespace rivulet {

SplatCarpet::SplatCarpet(const Heightfield& terrain, const CarpetSettings& s, SplatShape shape)
    : s_(s), shape_(shape) {
  if (!(s.spacing > 0) || !std::isfinite(s.spacing))
    throw UserError("carpet.spacing", "expected a vertex spacing > 0 (m)");
  const double ext = std::max(terrain.x1() - terrain.x0(), terrain.y1() - terrain.y0());
  const double need = std::ceil(ext / s.spacing) + 1;
  if (need > 4096) throw UserError("carpet.spacing", "the splat carpet would need more than 4096 x 4096 vertices");
  n_ = static_cast<int>(need);
  x0_ = static_cast<float>(terrain.x0());
  y0_ = static_cast<float>(terrain.y0());
  const size_t nv = static_cast<size_t>(n_) * n_;
  t_.resize(nv);
  for (int j = 0; j < n_; ++j)
    for (int i = 0; i < n_; ++i)
      t_[static_cast<size_t>(j) * n_ + i] = terrain.height(x0_ + i * s.spacing, y0_ + j * s.spacing);
  h_.resize(nv);
  for (size_t v = 0; v < nv; ++v) h_[v] = t_[v] - s_.below;
  v_.assign(nv, 0.0f);
}

void SplatCarpet::update(const Particles& p, float dt) {
  // Pass 1: the fall, as the GL fall pass computes it.
  for (size_t k = 0; k < h_.size(); ++k) {
    float vn = v_[k] + s_.gravity * dt;
    float hn = h_[k] - vn * dt;
    const float fl = t_[k] - s_.below;
    if (hn < fl) {
      hn = fl;
      vn = 0.0f;
    }
    h_[k] = hn;
    v_[k] = vn;
  }
  // Pass 2: the splats, as the GL fragments compute them (positions relative to the
  // carpet's corner, so both work with small numbers).
  const float sp = s_.spacing;
  for (size_t k = 0; k < p.size(); ++k) {
    const float px = p.x[k] - x0_, py = p.y[k] - y0_, z = p.z[k], r = p.radius[k];
    if (!(std::isfinite(px) && std::isfinite(py) && std::isfinite(z) && r > 0)) continue;
    const float speed = std::sqrt(p.vx[k] * p.vx[k] + p.vy[k] * p.vy[k]);
    const float a = r * (1.0f + std::min(shape_.stretch * speed, 1.0f));
    const float ex = speed > 1e-6f ? p.vx[k] / speed : 1.0f, ey = speed > 1e-6f ? p.vy[k] / speed : 0.0f;
    const int i0 = std::max(0, static_cast<int>(std::ceil((px - a) / sp)));
    const int i1 = std::min(n_ - 1, static_cast<int>(std::floor((px + a) / sp)));
    const int j0 = std::max(0, static_cast<int>(std::ceil((py - a) / sp)));
    const int j1 = std::min(n_ - 1, static_cast<int>(std::floor((py + a) / sp)));
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i) {
        const float wx = static_cast<float>(i) * sp - px, wy = static_cast<float>(j) * sp - py;
        const float s = wx * ex + wy * ey, q = wy * ex - wx * ey;
        const float f = 1.0f - (s / a) * (s / a) - (q / r) * (q / r);
        if (f < 0.0f) continue;
        const float top = z + r * std::sqrt(f);
        const size_t v = static_cast<size_t>(j) * n_ + i;
        if (top > h_[v]) {
          h_[v] = top;
          v_[v] = 0.0f;
        }
      }
  }
}

}  // namespace rivulet
