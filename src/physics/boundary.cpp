#include "rivulet/boundary.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace rivulet {

Wendland::Wendland(float support)
    : H(support), H2(support * support), inv_H(1.0f / support),
      c(21.0f / (2.0f * std::numbers::pi_v<float> * support * support * support)), cgrad(-20.0f * c / H2) {}

float Wendland::w(float r) const {
  const float q = std::min(r * inv_H, 1.0f), a = 1.0f - q;
  return c * a * a * a * a * (1.0f + 4.0f * q);
}

float Wendland::grad_over_r(float r) const {
  const float a = 1.0f - std::min(r * inv_H, 1.0f);
  return cgrad * a * a * a;
}

// With q = r / H and delta = d / H (the kernel's normalisation 2 pi c H^3 = 21):
//   Gamma(d)  = 21 integral_delta^1 (1-q)^4 (1+4q) q (q - delta) dq
//   Gamma'(d) = -(21 / H) integral_delta^1 (1-q)^4 (1+4q) q dq
//   alpha(d)  = -210 integral_delta^1 q (1-q)^3 [q^2 (q - delta) - (q^3 - delta^3) / 3] dq
//   beta(d)   = -140 integral_delta^1 q (1-q)^3 (q^3 - delta^3) dq
// (over the cap of each sphere of radius r beyond the plane: area 2 pi r (r - d),
// integral of r_n^2 = 2 pi r^4 (1 - (d/r)^3) / 3), by Simpson's rule.
HalfSpaceKernel::HalfSpaceKernel(float H)
    : H_(H), inv_step_(kTable / H), v_(kTable + 1), s_(kTable + 1), a_(kTable + 1), b_(kTable + 1) {
  const int pieces = 512;
  for (int k = 0; k <= kTable; ++k) {
    const double dl = double(k) / kTable, step = (1 - dl) / pieces;
    auto fv = [dl](double q) { return std::pow(1 - q, 4) * (1 + 4 * q) * q * (q - dl); };
    auto fs = [](double q) { return std::pow(1 - q, 4) * (1 + 4 * q) * q; };
    auto fa = [dl](double q) {
      return q * std::pow(1 - q, 3) * (q * q * (q - dl) - (q * q * q - dl * dl * dl) / 3);
    };
    auto fb = [dl](double q) { return q * std::pow(1 - q, 3) * (q * q * q - dl * dl * dl); };
    double iv = 0, is = 0, ia = 0, ib = 0;
    for (int q = 0; q < pieces; ++q) {
      const double x0 = dl + q * step, xm = x0 + 0.5 * step, x1 = x0 + step;
      auto simpson = [&](auto f) { return step / 6 * (f(x0) + 4 * f(xm) + f(x1)); };
      iv += simpson(fv);
      is += simpson(fs);
      ia += simpson(fa);
      ib += simpson(fb);
    }
    v_[k] = static_cast<float>(21.0 * iv);
    s_[k] = static_cast<float>(-21.0 * is / H);
    a_[k] = static_cast<float>(-210.0 * ia);
    b_[k] = static_cast<float>(-140.0 * ib);
  }
}

float HalfSpaceKernel::look(const std::vector<float>& t, float d, float full) const {
  const float a = std::abs(d) * inv_step_;
  float g = 0;
  if (a < kTable) {
    const int k = static_cast<int>(a);
    const float u = a - static_cast<float>(k);
    g = t[k] + u * (t[k + 1] - t[k]);
  }
  return d >= 0 ? g : full - g;
}

float HalfSpaceKernel::volume(float d) const { return look(v_, d, 1.0f); }

float HalfSpaceKernel::slope(float d) const {
  const float a = std::abs(d) * inv_step_;
  if (a >= kTable) return 0.0f;
  const int k = static_cast<int>(a);
  const float u = a - static_cast<float>(k);
  return s_[k] + u * (s_[k + 1] - s_[k]);
}

FluidBoundary::FluidBoundary(const Model& m)
    : m_(&m), volume_(m.sph.model == SphModel::dfsph), k_(m.sph.h), segs_(wall_segments(m)) {}

BoundarySample FluidBoundary::at(float x, float y, float z, double t) const {
  BoundarySample b;
  const float H = k_.support();
  auto face = [&](float d, float nx, float ny, float nz) {
    if (d >= H) return;
    if (volume_) b.gamma += k_.volume(d);
    const float s = k_.slope(d);
    b.gx += s * nx;
    b.gy += s * ny;
    b.gz += s * nz;
    const float al = k_.alpha(d), be = k_.beta(d);
    const float nn[6] = {nx * nx, ny * ny, nz * nz, nx * ny, nx * nz, ny * nz};
    for (int q = 0; q < 6; ++q) {
      b.ma[q] += al * ((q < 3 ? 1.0f : 0.0f) - nn[q]);
      b.mb[q] += be * nn[q];
    }
  };
  // The terrain: its tangent plane under the particle.
  const Heightfield& tr = m_->terrain;
  float hx, hy;
  const float ground = tr.height_grad(x, y, hx, hy);
  const float inv = 1.0f / std::sqrt(1.0f + hx * hx + hy * hy);
  b.bed_nx = -hx * inv;
  b.bed_ny = -hy * inv;
  b.bed_nz = inv;
  b.bed_d = (z - ground) * inv;
  face(b.bed_d, b.bed_nx, b.bed_ny, b.bed_nz);
  // The closed edges: vertical planes.
  const EdgeSettings& e = m_->edges;
  if (e.edge[0] == EdgeKind::closed) face(x - static_cast<float>(tr.x0()), 1, 0, 0);
  if (e.edge[1] == EdgeKind::closed) face(static_cast<float>(tr.x1()) - x, -1, 0, 0);
  if (e.edge[2] == EdgeKind::closed) face(y - static_cast<float>(tr.y0()), 0, 1, 0);
  if (e.edge[3] == EdgeKind::closed) face(static_cast<float>(tr.y1()) - y, 0, -1, 0);
  // The dams' walls: the face on the particle's side, below the wall's top.
  for (const WallSegment& s : segs_) {
    const double px = x - s.ax, py = y - s.ay;
    const double u = px * s.ex + py * s.ey, sd = -px * s.ey + py * s.ex;
    if (u < 0 || u > s.len) continue;
    const double d = std::abs(sd) - 0.5 * s.dam->thickness;
    if (d >= H || z >= s.top(u, t)) continue;
    const double side = sd >= 0 ? 1.0 : -1.0;
    face(static_cast<float>(d), static_cast<float>(-s.ey * side), static_cast<float>(s.ex * side), 0.0f);
  }
  return b;
}

}  // namespace rivulet
