// next_due: the output schedule of a run, in constant time per step.
#include <gtest/gtest.h>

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
