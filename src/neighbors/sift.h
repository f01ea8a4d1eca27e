// Internal: sifting the candidates of a group of the bins, sixteen at a time against
// the group's eight points; the bins' build marks the SPH candidates with it and the
// particle collisions sift theirs in the pass (physics/pair_pass.h).
#pragma once

#include <algorithm>
#include <cstdint>

#include "core/simd.h"

namespace rivulet::detail {

using simd::kLanes;

// Sifting a group's candidates. A pass whose terms vanish beyond some distance (the
// SPH forces beyond h, the collisions beyond r_i + r_j) takes only the candidates
// that are near at least one of the group's points, found sixteen candidates at a
// time against one point at a time (at the bins' build for the SPH passes, in the
// pass for the collisions), and does its full work on pairs of the kept ones only.
// A candidate dropped adds exactly zero, so a point's sum is that of the same terms
// in the same candidates' order, paired differently; it still depends on the
// candidates alone, not on the thread or the thread count. The sift reaches a
// relative kSiftReachMargin further than the terms (about 1e-5 of the squared
// distance), so that rounding in a different order of operations never drops a term.
constexpr float kSiftReachMargin = 1.0f + 5e-6f;

// A group's points as eight lanes for the sifts, the lanes past its count repeating
// the last point (they find what it finds), r scaled by kSiftReachMargin (zero
// without radii).
struct SiftLanes {
  float x[kLanes], y[kLanes], z[kLanes], r[kLanes];
  SiftLanes(const float* px, const float* py, const float* pz, const float* pr, uint32_t g, uint32_t count) {
    for (uint32_t l = 0; l < kLanes; ++l) {
      const uint32_t i = g + std::min(l, count - 1);
      x[l] = px[i];
      y[l] = py[i];
      z[l] = pz[i];
      r[l] = pr ? pr[i] * kSiftReachMargin : 0.0f;
    }
  }
};

// Bit k set where candidate j + k (k < valid) is closer to one of the group's points
// l than base + r_l + r_j (and kSiftReachMargin): with base 0 and the radii, where
// they overlap; with the cut-off and the skins, where the pair is a candidate. Without
// r (nullptr, and lanes made without it) the reach is base alone.
inline uint32_t within_reach(const SiftLanes& gl, const float* x, const float* y, const float* z, const float* r,
                             float base, uint32_t j, uint32_t valid) {
#if defined(__AVX512F__)
  // (A kernel on the simd layer's intrinsics: sixteen candidates against eight points.)
  const __mmask16 in = valid >= 16 ? __mmask16(0xFFFF) : __mmask16((1u << valid) - 1u);
  const __m512 cx = _mm512_maskz_loadu_ps(in, x + j), cy = _mm512_maskz_loadu_ps(in, y + j),
               cz = _mm512_maskz_loadu_ps(in, z + j);
  // The margin scales both parts of the reach by its square root (rounded up).
  const __m512 rj = r ? _mm512_maskz_loadu_ps(in, r + j) : _mm512_setzero_ps();
  const __m512 cr = _mm512_mul_ps(_mm512_add_ps(rj, _mm512_set1_ps(base)), _mm512_set1_ps(kSiftReachMargin));
  __mmask16 near = 0;
  for (uint32_t l = 0; l < kLanes; ++l) {
    const __m512 dx = _mm512_sub_ps(cx, _mm512_set1_ps(gl.x[l])), dy = _mm512_sub_ps(cy, _mm512_set1_ps(gl.y[l])),
                 dz = _mm512_sub_ps(cz, _mm512_set1_ps(gl.z[l]));
    const __m512 rr = _mm512_add_ps(cr, _mm512_set1_ps(gl.r[l]));
    const __m512 d2 = _mm512_fmadd_ps(dz, dz, _mm512_fmadd_ps(dy, dy, _mm512_mul_ps(dx, dx)));
    near = _kor_mask16(near, _mm512_cmp_ps_mask(d2, _mm512_mul_ps(rr, rr), _CMP_LT_OQ));
  }
  return near & in;
#else
  uint32_t near = 0;
  for (uint32_t k = 0; k < std::min<uint32_t>(valid, 16); ++k)
    for (uint32_t l = 0; l < kLanes; ++l) {
      const float dx = x[j + k] - gl.x[l], dy = y[j + k] - gl.y[l], dz = z[j + k] - gl.z[l];
      const float rr = ((r ? r[j + k] : 0.0f) + base) * kSiftReachMargin + gl.r[l];
      if (dx * dx + dy * dy + dz * dz < rr * rr) near |= 1u << k;
    }
  return near;
#endif
}

}  // namespace rivulet::detail
