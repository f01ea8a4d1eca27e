// Internal: the pair terms the weakly compressible and divergence-free solvers
// share, for one pair or sixteen lanes of pairs (F = float or simd::Float16).
#pragma once

namespace rivulet {

/// Adds to (ax, ay, az) the pressure, artificial-viscosity and laminar terms of pair
/// (i, j), with r = x_i - x_j, v = v_i - v_j, mfw = m_j W'(r) / r and p_sum the pair's
/// p_i / rho_i^2 + p_j / rho_j^2 (0: the viscosity alone):
///   a_i += -m_j (p_sum + Pi_ij) grad_i W + m_j 4 nu (r . grad W) v / ((rho_i + rho_j)(r^2 + eta^2))
/// with Monaghan's Pi_ij = -alpha c0 hs (v . r) / ((r^2 + eta^2) (rho_i + rho_j) / 2) for
/// approaching pairs (v . r < 0), 0 otherwise. eta2 = 0.01 hs^2, av = 2 alpha c0 hs,
/// nu4 = 4 nu.
template <bool kLaminar, typename F>
inline void add_pressure_and_viscosity(F mfw, F r2, F rx, F ry, F rz, F vx, F vy, F vz, F rhoi, F rhoj, F p_sum,
                                       float eta2, float av, float nu4, F& ax, F& ay, F& az) {
  const F vr = vx * rx + vy * ry + vz * rz;
  const F inv = 1.0f / (r2 + eta2);
  const F irs = 1.0f / (rhoi + rhoj);
  const F pi = vr < 0.0f ? av * vr * inv * irs : F{};  // -Pi_ij
  const F c = mfw * (pi - p_sum);
  ax += c * rx;
  ay += c * ry;
  az += c * rz;
  if constexpr (kLaminar) {
    const F lam = mfw * nu4 * r2 * inv * irs;
    ax += lam * vx;
    ay += lam * vy;
    az += lam * vz;
  }
}

}  // namespace rivulet
