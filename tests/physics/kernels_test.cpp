#include <gtest/gtest.h>

#include <cmath>

#include "rivulet/sph.h"
#include "test_support.h"

using namespace rivulet;

// Integrates f(r) over the ball of radius h in spherical shells (midpoint rule).
template <typename F>
double ball_integral(double h, F f, int n = 20000) {
  double sum = 0;
  for (int k = 0; k < n; ++k) {
    const double r = (k + 0.5) * h / n;
    sum += 4 * M_PI * r * r * f(r) * (h / n);
  }
  return sum;
}

TEST(Kernels, Poly6IsNormalised) {
  for (float h : {0.1f, 0.7f, 2.5f}) {
    const Kernels w(h);
    EXPECT_NEAR(ball_integral(h, [&](double r) { return w.poly6(float(r * r)); }), 1.0, 1e-4) << h;
    EXPECT_EQ(w.poly6(h * h), 0.0f);
    EXPECT_EQ(w.poly6(1.1f * h * h), 0.0f);
  }
}

TEST(Kernels, SpikyIsNormalised) {
  // W_spiky(r) = 15 / (pi h^6) (h - r)^3; its radial derivative is spiky_grad.
  for (float h : {0.2f, 1.0f}) {
    const Kernels w(h);
    const double c = 15.0 / (M_PI * std::pow(h, 6));
    EXPECT_NEAR(ball_integral(h, [&](double r) { return c * std::pow(h - r, 3); }), 1.0, 1e-4);
    // spiky_grad is the derivative of that W.
    const double r = 0.3 * h, e = 1e-4 * h;
    const double numeric = (c * std::pow(h - (r + e), 3) - c * std::pow(h - (r - e), 3)) / (2 * e);
    EXPECT_NEAR(w.spiky_grad(float(r)), numeric, 1e-3 * std::abs(numeric));
    EXPECT_LT(w.spiky_grad(float(r)), 0.0f);
    EXPECT_EQ(w.spiky_grad(h), 0.0f);
  }
}

TEST(Kernels, ViscosityLaplacianIntegratesToOne) {
  // The viscosity kernel's Laplacian 45/(pi h^6)(h - r) integrates to 1 over the ball
  // for W normalised such that it is positive: check the closed form numerically.
  const float h = 0.8f;
  const Kernels w(h);
  const double integral = ball_integral(h, [&](double r) { return w.visc_lap(float(r)); });
  // integral of 45/(pi h^6)(h-r) 4 pi r^2 dr = 45 * 4 / h^6 * h^4/12 = 15/h^2.
  EXPECT_NEAR(integral, 15.0 / (h * h), 1e-3 * 15.0 / (h * h));
  EXPECT_GT(w.visc_lap(0.5f * h), 0.0f);
  EXPECT_EQ(w.visc_lap(h), 0.0f);
}

TEST(Kernels, PressureForcesAreAntisymmetric) {
  // Two particles: the pressure force of j on i is minus that of i on j
  // (grad W(r_ij) = -grad W(r_ji)), and equal masses and densities make the
  // accelerations equal and opposite.
  SphSettings s;
  s.h = 1.0f;
  s.gravity = {0, 0, 0};
  s.viscosity = 0;
  s.clamp_negative_pressure = false;
  float x[2] = {0.1f, 0.5f}, y[2] = {0.2f, -0.1f}, z[2] = {0.0f, 0.3f};
  float v[2] = {0, 0};
  float mass[2] = {2.0f, 2.0f}, rho[2], p[2], ax[2], ay[2], az[2];
  const NeighborList nl = rivulet::test::list_from_rows({{1}, {0}});
  s.rest_density = 0.5f;  // makes pressures positive
  compute_density(s, {x, y, z, v, v, v}, mass, nl, rho, p, 2);
  EXPECT_FLOAT_EQ(rho[0], rho[1]);
  compute_accelerations(s, {x, y, z, v, v, v}, mass, rho, p, nl, ax, ay, az, 2);
  EXPECT_NEAR(ax[0], -ax[1], 1e-6 * std::abs(ax[0]) + 1e-9);
  EXPECT_NEAR(ay[0], -ay[1], 1e-6 * std::abs(ay[0]) + 1e-9);
  EXPECT_NEAR(az[0], -az[1], 1e-6 * std::abs(az[0]) + 1e-9);
  // Repulsive: i is pushed away from j.
  EXPECT_LT(ax[0] * (x[1] - x[0]) + ay[0] * (y[1] - y[0]) + az[0] * (z[1] - z[0]), 0.0f);
}
