// rivulet boundary: the terrain, the dams' walls and the closed edges as a solid the
// fluid feels through its kernel (the weakly compressible and divergence-free models).
//
// Each solid face near a particle is taken as a plane at distance d along its normal
// n (pointing into the fluid), and the solid beyond it as continuous matter at rest
// at the rest density. Its contribution to the particle's kernel sums is the integral
// of the kernel over the half-space beyond the plane: the volume fraction
// Gamma(d) = integral over the solid of W(|x - y|) dy, and its gradient
// grad Gamma = Gamma'(d) n. For a radial kernel of support H,
//   Gamma(d) = 2 pi integral_d^H W(r) r (r - d) dr,   Gamma'(d) = -2 pi integral_d^H W(r) r dr,
// tabulated once (Gamma(0) = 1/2: a particle on the face has half its support in the
// solid). The solid's pressure is the particle's, extrapolated hydrostatically into
// it hydrostatically, with the gradient rho g (the continuous form of Adami et al.
// 2012's wall pressure): its part that grows with the distance into the solid is the
// integral of (g . r) grad W over the solid, which is M g with the symmetric matrix
// M = sum over the faces of alpha(d) (I - n n) + beta(d) n n and
//   alpha(d) = integral over the solid of W'(r) r_t^2 / r,  beta(d) = the same with r_n^2
// (both -1/2 at d = 0, -1 over all space). The terrain's face is its tangent plane under the particle; a dam's wall is
// two vertical faces below its top; a closed edge is a vertical plane. Faces add
// (near a corner the solid beyond both is counted twice). The cost is one terrain
// query and a walk over the dams' segments per particle and pass, O(N).
#pragma once

#include <vector>

#include "rivulet/collide.h"
#include "rivulet/model.h"

namespace rivulet {

/// The Wendland C2 kernel in 3-D with support radius H (m):
/// W(r) = 21 / (2 pi H^3) (1 - q)^4 (1 + 4 q), q = r / H (Wendland 1995; Dehnen & Aly 2012).
struct Wendland {
  float H, H2, inv_H;
  float c;     ///< 21 / (2 pi H^3) (1/m^3)
  float cgrad; ///< W'(r) / r = cgrad (1 - q)^3 with cgrad = -20 c / H^2 (1/m^5)
  explicit Wendland(float support);
  float w(float r) const;
  /// W'(r) / r (1/m^5), <= 0: grad_i W(x_i - x_j) = (W'/r) (x_i - x_j).
  float grad_over_r(float r) const;
};

/// Gamma(d) and Gamma'(d) of the Wendland kernel of support H over a half-space.
class HalfSpaceKernel {
 public:
  explicit HalfSpaceKernel(float H);
  /// Gamma(d): 0 for d >= H, 1/2 at d = 0, 1 for d <= -H.
  float volume(float d) const;
  /// Gamma'(d) (1/m), <= 0; zero beyond the support.
  float slope(float d) const;
  /// alpha(d) and beta(d) (dimensionless, in [-1, 0]).
  float alpha(float d) const { return look(a_, d, -1.0f); }
  float beta(float d) const { return look(b_, d, -1.0f); }
  float support() const { return H_; }

 private:
  static constexpr int kTable = 512;
  // t at |d| (0 beyond the support); for d < 0, full - t(|d|).
  float look(const std::vector<float>& t, float d, float full) const;
  float H_, inv_step_;
  std::vector<float> v_, s_, a_, b_;  // Gamma, Gamma', alpha, beta at d = k H / kTable, k = 0 .. kTable
};

/// What the solid gives one particle: the gradient of its volume fraction, its
/// pressure extrapolation, and the terrain's face (normal and distance) for the bed
/// friction.
struct BoundarySample {
  float gamma = 0;               ///< sum of Gamma: the solid's share of the kernel (dfsph's density; 0 for wcsph, which does not read it)
  float gx = 0, gy = 0, gz = 0;  ///< sum of grad Gamma (1/m): points into the solid
  /// Sum of alpha (I - n n) (along the faces) and of beta n n (across them), each as
  /// xx, yy, zz, xy, xz, yz.
  float ma[6] = {0, 0, 0, 0, 0, 0}, mb[6] = {0, 0, 0, 0, 0, 0};
  float bed_nx = 0, bed_ny = 0, bed_nz = 1;  ///< the terrain's normal under the particle
  float bed_d = 0;               ///< distance to the terrain's tangent plane (m)
};

/// The solid boundary of a model, felt through the kernel of support sph.h.
class FluidBoundary {
 public:
  explicit FluidBoundary(const Model& m);
  /// The boundary at point (x, y, z) at time t (s).
  BoundarySample at(float x, float y, float z, double t) const;
  const HalfSpaceKernel& kernel() const { return k_; }

 private:
  const Model* m_;
  bool volume_;  // sum Gamma (the summation density needs it; the continuity density does not)
  HalfSpaceKernel k_;
  std::vector<WallSegment> segs_;
};

}  // namespace rivulet
