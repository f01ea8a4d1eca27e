// The weakly compressible model: the solid's kernel integrals, a blob at rest, the
// scene keys, and results that do not depend on the thread count.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "rivulet/boundary.h"
#include "rivulet/scene.h"
#include "rivulet/sim.h"
#include "test_support.h"

namespace rivulet {
namespace {

// The Wendland kernel integrates to one over space (radial quadrature).
TEST(Wendland, IntegratesToOne) {
  const Wendland w(0.4f);
  double sum = 0;
  const int steps = 4000;
  for (int k = 0; k < steps; ++k) {
    const double r = (k + 0.5) * 0.4 / steps;
    sum += 4 * std::numbers::pi * r * r * w.w(static_cast<float>(r)) * 0.4 / steps;
  }
  EXPECT_NEAR(sum, 1.0, 1e-4);
  // W'/r against a finite difference of W.
  const float r = 0.13f, e = 1e-3f;
  EXPECT_NEAR(w.grad_over_r(r), (w.w(r + e) - w.w(r - e)) / (2 * e) / r, 0.02 * std::abs(w.grad_over_r(r)));
}

// Gamma is 1/2 on the face, 1 inside the solid, 0 a support away; its slope is its
// derivative; alpha and beta are -1/2 on the face and 0 a support away.
TEST(HalfSpaceKernel, VolumeSlopeAndSupport) {
  const float H = 0.5f;
  const HalfSpaceKernel k(H);
  EXPECT_NEAR(k.volume(0), 0.5f, 1e-4f);
  EXPECT_NEAR(k.volume(-H), 1.0f, 1e-4f);
  EXPECT_NEAR(k.volume(H), 0.0f, 1e-6f);
  EXPECT_NEAR(k.volume(-0.2f) + k.volume(0.2f), 1.0f, 1e-5f);
  for (float d : {0.05f, 0.15f, 0.3f}) {
    const float e = 1e-3f;
    EXPECT_NEAR(k.slope(d), (k.volume(d + e) - k.volume(d - e)) / (2 * e), 0.01f * std::abs(k.slope(d)) + 1e-3f) << d;
    EXPECT_LT(k.slope(d), 0.0f);
  }
  EXPECT_NEAR(k.alpha(0), -0.5f, 1e-3f);
  EXPECT_NEAR(k.beta(0), -0.5f, 1e-3f);
  EXPECT_NEAR(k.alpha(H), 0.0f, 1e-6f);
  EXPECT_NEAR(k.beta(-H), -1.0f, 1e-3f);
}

// Gamma from the kernel sum over a fine lattice filling the half-space below a plane.
TEST(HalfSpaceKernel, MatchesALatticeSum) {
  const float H = 1.0f, dx = 0.02f;
  const Wendland w(H);
  const HalfSpaceKernel k(H);
  for (float d : {0.1f, 0.35f, 0.7f}) {
    double sum = 0;
    const int n = static_cast<int>(H / dx) + 1;
    for (int i = -n; i <= n; ++i)
      for (int j = -n; j <= n; ++j)
        for (int q = 0; q <= n; ++q) {
          const double x = i * dx, y = j * dx, z = -d - (q + 0.5) * dx;
          const double r = std::sqrt(x * x + y * y + z * z);
          if (r < H) sum += w.w(static_cast<float>(r)) * dx * dx * dx;
        }
    EXPECT_NEAR(sum, k.volume(d), 0.01) << d;
  }
}

std::string blob_scene(const std::string& extra = "") {
  return "name = \"blob\"\n[terrain]\ngenerator = \"plane\"\nsize = [2, 2]\ncells = [2, 2]\nslope = 0\n"
         "[sph]\nmodel = \"wcsph\"\nh = 0.1\nexpected_speed = 2.2\n" + extra;
}

// A blob at rest in zero gravity, its velocities perturbed, stays at rest: the
// symplectic order (density, then velocity, then position) keeps the sound waves'
// energy from growing (an explicit update of density and velocity from the same
// state blew this blob up within 0.2 s).
TEST(Wcsph, BlobAtRestStaysAtRest) {
  const Model m = test::model_from(blob_scene("gravity = [0, 0, 0]\n"));
  State s = make_state(m);
  const float rad = 0.025f, mass = 1000 * particle_volume(rad);
  Rng rng(3);
  for (int j = 0; j < 10; ++j)
    for (int i = 0; i < 10; ++i)
      for (int k = 0; k < 10; ++k) {
        const Vec3 v{static_cast<float>(rng.uniform(-0.01, 0.01)), static_cast<float>(rng.uniform(-0.01, 0.01)),
                     static_cast<float>(rng.uniform(-0.01, 0.01))};
        s.p.push({static_cast<float>(m.terrain.x0() + 0.75 + (i + 0.5) * 0.05),
                  static_cast<float>(m.terrain.y0() + 0.75 + (j + 0.5) * 0.05), static_cast<float>(1.0 + k * 0.05)},
                 v, rad, mass, s.next_id++);
        s.p.density.back() = 1000;
      }
  Workspace w;
  step(m, s, w);
  const double e0 = diagnose(m, s).kinetic_energy;
  for (int q = 0; q < 1500; ++q) step(m, s, w);
  EXPECT_EQ(s.p.size(), 1000u);
  EXPECT_LT(diagnose(m, s).kinetic_energy, e0);
  EXPECT_LT(s.max_speed, 0.02f);
  EXPECT_NEAR(s.time, 1500 * 0.4 * 0.05 / 22.0, 0.2);  // the CFL step: 0.4 hs / c0 with c0 = 22 m/s
}

// The same collapse at one and two threads: the same particles, bit for bit.
TEST(Wcsph, ResultsDoNotDependOnTheThreadCount) {
  auto run = [](int threads) {
    test::ThreadScope scope(threads);
    const Model m = test::model_from(
        "name = \"c\"\n[terrain]\ngenerator = \"plane\"\nsize = [1.5, 0.2]\ncells = [2, 2]\nslope = 0\n"
        "[boundary]\nedges = \"closed\"\n[sph]\nmodel = \"wcsph\"\nh = 0.1\nexpected_speed = 6\nmanning = 0.02\n");
    State s = make_state(m);
    const float rad = 0.025f, mass = 1000 * particle_volume(rad);
    for (int j = 0; j < 4; ++j)
      for (int i = 0; i < 10; ++i)
        for (int k = 0; k < 20; ++k) {
          s.p.push({static_cast<float>(m.terrain.x0() + (i + 0.5) * 0.05), static_cast<float>(m.terrain.y0() + (j + 0.5) * 0.05),
                    static_cast<float>((k + 0.5) * 0.05)},
                   {0, 0, 0}, rad, mass, s.next_id++);
          s.p.density.back() = 1000;
        }
    Workspace w;
    for (int q = 0; q < 300; ++q) step(m, s, w);
    return s;
  };
  const State a = run(1), b = run(2);
  EXPECT_EQ(a.time, b.time);
  test::expect_same_particles(a.p, b.p);
}

// wcsph emits a spring's particles only where they overlap none (the continuity
// density would keep an overlap packed for good); what finds no room comes later.
TEST(Wcsph, SpringParticlesDoNotOverlap) {
  const Model m = test::model_from(
      "name = \"s\"\n[terrain]\ngenerator = \"plane\"\nsize = [4, 4]\ncells = [5, 5]\nslope = 0\n"
      "[sph]\nmodel = \"wcsph\"\nh = 0.2\n[[springs]]\nposition = [2, 2, 0.5]\nspread = 0.3\nrate = 20000\n"
      "radius = [0.04, 0.05]\nmax_particles = 400\n");
  State s = make_state(m);
  Workspace w;
  for (int q = 0; q < 50 && s.p.size() == 0; ++q) step(m, s, w);  // the first step emits over the last (none)
  const size_t first = s.p.size();
  EXPECT_GT(first, 10u);
  EXPECT_LT(first, 400u);  // the disc has no room for all that the rate owes in one step
  for (size_t i = 0; i < s.p.size(); ++i)
    for (size_t j = i + 1; j < s.p.size(); ++j) {
      const float dx = s.p.x[i] - s.p.x[j], dy = s.p.y[i] - s.p.y[j], dz = s.p.z[i] - s.p.z[j];
      ASSERT_GE(std::sqrt(dx * dx + dy * dy + dz * dz), 0.9f * (s.p.radius[i] + s.p.radius[j])) << i << " " << j;
    }
  for (int q = 0; q < 3000 && s.counters.emitted < 400; ++q) step(m, s, w);
  EXPECT_EQ(s.counters.emitted, 400u);  // the rest came as room was made
}

// The model's keys: accepted, resolved, refused with the key named.
TEST(Wcsph, SceneKeys) {
  const Model m = test::model_from(blob_scene());
  EXPECT_EQ(m.sph.model, SphModel::wcsph);
  EXPECT_FLOAT_EQ(m.sph.sound_speed, 22.0f);  // 10 x expected_speed
  EXPECT_FALSE(m.collision.particles);        // the model's defaults
  EXPECT_FLOAT_EQ(m.collision.contact_radius, 0.5f);
  EXPECT_TRUE(adaptive_step(m));
  const Model fixed = test::model_from(blob_scene() + "[sim]\ndt = 0.0001\n");
  EXPECT_FALSE(adaptive_step(fixed));
  // A fixed step far past the stable one (0.4 x 0.05 / 22 = 0.0009 s) is refused.
  try {
    test::model_from(blob_scene() + "[sim]\ndt = 0.01\n");
    FAIL() << "an unstable fixed step was accepted";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("sim.dt"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("remove sim.dt"), std::string::npos) << e.what();
  }
  const Model paper = test::model_from(
      "name = \"p\"\n[terrain]\ngenerator = \"plane\"\nsize = [2, 2]\ncells = [2, 2]\n");
  EXPECT_EQ(paper.sph.model, SphModel::paper);
  EXPECT_TRUE(paper.collision.particles);
  EXPECT_FLOAT_EQ(paper.collision.contact_radius, 1.0f);
  try {
    test::model_from(blob_scene(), {"sph.model=\"isph\""});
    FAIL() << "an unknown model was accepted";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("sph.model"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("dfsph"), std::string::npos) << e.what();
  }
  try {
    test::model_from(blob_scene(), {"sph.alpha=2"});
    FAIL() << "alpha 2 was accepted";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("sph.alpha"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("[0, 1]"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace rivulet
