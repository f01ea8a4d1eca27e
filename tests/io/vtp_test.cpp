// The particle files: binary (appended raw data) and ASCII hold the same arrays; the
// binary file is the smaller. VTK's own reader checks both in tests/io/vtk_georef_test.py.
#include <gtest/gtest.h>

#include <chrono>
#include <cstring>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>

#include "rivulet/io.h"
#include "test_support.h"

namespace {

rivulet::Particles random_particles(size_t n) {
  rivulet::Particles p;
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-100.f, 100.f);
  for (size_t k = 0; k < n; ++k) p.push({u(rng), u(rng), u(rng)}, {u(rng), u(rng), u(rng)}, 0.1f, 1.f, uint32_t(k));
  for (size_t k = 0; k < n; ++k) p.density[k] = 1000 + u(rng), p.pressure[k] = u(rng), p.flags[k] = uint8_t(k % 4);
  return p;
}

TEST(Vtp, BinaryHoldsTheArraysInFourBytesAFloat) {
  rivulet::test::TempDir dir("vtp");
  const size_t n = 100000;
  const rivulet::Particles p = random_particles(n);
  auto timed = [&](const std::string& f, bool binary) {
    const auto t0 = std::chrono::steady_clock::now();
    rivulet::write_vtp(dir.file(f), p, nullptr, binary);
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  };
  const double ms_ascii = timed("a.vtp", false), ms_binary = timed("b.vtp", true);
  const auto size_ascii = std::filesystem::file_size(dir.file("a.vtp"));
  const auto size_binary = std::filesystem::file_size(dir.file("b.vtp"));
  std::printf("100,000 particles: ASCII %.1f MB in %.0f ms, binary %.1f MB in %.0f ms\n", size_ascii / 1e6, ms_ascii,
              size_binary / 1e6, ms_binary);
  // 9 floats (velocity, radius, density, pressure, position), a byte of flags, a
  // 4-byte id and two 4-byte cell indices a particle: 49 bytes.
  EXPECT_NEAR(double(size_binary) / n, 49.0, 0.5);
  EXPECT_LT(size_binary * 2, size_ascii);
  // The appended block: after '_', the velocity's byte count, then vx, vy, vz of particle 0.
  std::ifstream in(dir.file("b.vtp"), std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string s = ss.str();
  const size_t us = s.find("<AppendedData encoding=\"raw\">");
  ASSERT_NE(us, std::string::npos);
  const size_t at = s.find('_', us) + 1;
  uint64_t bytes = 0;
  std::memcpy(&bytes, &s[at], sizeof bytes);
  EXPECT_EQ(bytes, 3 * n * sizeof(float));
  float v[3];
  std::memcpy(v, &s[at + 8], sizeof v);
  EXPECT_EQ(v[0], p.vx[0]);
  EXPECT_EQ(v[1], p.vy[0]);
  EXPECT_EQ(v[2], p.vz[0]);
  EXPECT_NE(s.find("format=\"appended\" offset=\"0\""), std::string::npos);
}

}  // namespace
