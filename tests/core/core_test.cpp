// next_due: the output schedule of a run, in constant time per step.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "rivulet/core.h"

namespace {

// The loop it replaces: one addition per interval.
double by_additions(double next, double interval, double t) {
  while (next <= t + 1e-9) next += interval;
  return next;
}

}  // namespace

TEST(NextDue, MatchesRepeatedAdditionWhenAStepIsShorterThanTheInterval) {
  // Steps of 5 ms, outputs every 0.1 s: bit-identical to the additions, so the
  // outputs of existing runs fall on the same steps.
  double a = 0.1, b = 0.1;
  for (int k = 1; k <= 20000; ++k) {
    const double t = k * 0.005;
    if (t >= a - 1e-9) {
      a = rivulet::next_due(a, 0.1, t);
      b = by_additions(b, 0.1, t);
    }
    ASSERT_EQ(a, b) << "step " << k;
  }
}

TEST(NextDue, SkipsManyIntervalsAtOnce) {
  // A 1 s step over outputs every microsecond: the next one past t, found without
  // a million additions.
  const double next = rivulet::next_due(1e-6, 1e-6, 1.0);
  EXPECT_GT(next, 1.0 + 1e-9);
  EXPECT_LE(next, 1.0 + 1e-9 + 1e-6 * (1 + 1e-9));
  // Exactly on an output time: the one after it.
  EXPECT_NEAR(rivulet::next_due(0.5, 0.5, 1.0), 1.5, 1e-12);
}

TEST(MemoryLimit, SizesParseInPowersOf1024) {
  double b = 0;
  EXPECT_TRUE(rivulet::parse_byte_size("512M", b));
  EXPECT_EQ(b, 512.0 * 1024 * 1024);
  EXPECT_TRUE(rivulet::parse_byte_size("8GB", b));
  EXPECT_EQ(b, 8.0 * 1024 * 1024 * 1024);
  EXPECT_TRUE(rivulet::parse_byte_size("1.5GiB", b));
  EXPECT_EQ(b, 1.5 * 1024 * 1024 * 1024);
  EXPECT_TRUE(rivulet::parse_byte_size("4096", b));
  EXPECT_EQ(b, 4096.0);
  EXPECT_TRUE(rivulet::parse_byte_size("2k", b));
  EXPECT_EQ(b, 2048.0);
  for (const char* bad : {"", "G", "12X", "-1G", "0", "nan", "inf", "1e400", "5 G", "3GBB"})
    EXPECT_FALSE(rivulet::parse_byte_size(bad, b)) << bad;
}

TEST(MemoryLimit, TheLimitSetsTheParticleLimit) {
  rivulet::set_memory_limit(300e6);
  EXPECT_EQ(rivulet::memory_limit(), 300e6);
  EXPECT_EQ(rivulet::particle_limit(), 1e6);  // 300 bytes a particle
  EXPECT_NE(rivulet::memory_limit_text().find("--max-memory 300.0 MB"), std::string::npos)
      << rivulet::memory_limit_text();
  rivulet::set_memory_limit(0);  // the default again: half the machine
  EXPECT_EQ(rivulet::memory_limit(), 0.5 * rivulet::machine_memory_bytes());
  EXPECT_NE(rivulet::memory_limit_text().find("half of this machine's"), std::string::npos);
}

namespace {
std::vector<std::string> g_warnings;
void keep_warning(const std::string& m) { g_warnings.push_back(m); }
}  // namespace

// The library's warnings go to stderr unless a program takes them.
TEST(Warnings, AHandlerTakesThemInsteadOfStderr) {
  testing::internal::CaptureStderr();
  rivulet::warn("first");
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "rivulet: warning: first\n");
  rivulet::set_warning_handler(keep_warning);
  testing::internal::CaptureStderr();
  rivulet::warn("second");
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
  rivulet::set_warning_handler(nullptr);
  ASSERT_EQ(g_warnings.size(), 1u);
  EXPECT_EQ(g_warnings[0], "second");
}
