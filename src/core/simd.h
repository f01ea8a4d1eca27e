// Internal: the one SIMD layer. The lane types are the compiler's vector types
// (GCC/Clang vector extensions): arithmetic, comparisons and ?: act lane by lane, and
// compile to AVX-512, AVX2 or scalar code for the target. The few operations those
// types do not express well (masked loads, broadcasts, compress stores) are here,
// each with an AVX-512 form behind the feature macros and a scalar fallback that
// gives the same bits. Algorithms include this header and call these; intrinsics
// appear nowhere else except in kernels that include <immintrin.h> through it.
#pragma once

#if defined(__AVX__) || defined(__BMI2__)
#include <immintrin.h>
#endif

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

namespace rivulet::simd {

using Float8 = float __attribute__((vector_size(32)));
using Int8 = int32_t __attribute__((vector_size(32)));
using Byte8 = uint8_t __attribute__((vector_size(8)));
using Float16 = float __attribute__((vector_size(64)));
using Int16 = int32_t __attribute__((vector_size(64)));

/// Lanes of the eight-wide type.
constexpr uint32_t kLanes = 8;
constexpr Int8 kLaneIndex8 = {0, 1, 2, 3, 4, 5, 6, 7};

/// Unaligned loads and stores of whole vectors.
inline Float8 load8(const float* p) {
  Float8 x;
  std::memcpy(&x, p, sizeof x);
  return x;
}
inline void store8(float* p, Float8 x) { std::memcpy(p, &x, sizeof x); }
inline Float16 load16(const float* p) {
  Float16 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
inline Int16 load16(const int32_t* p) {
  Int16 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

/// Bit l set where lane l of the mask is.
inline uint32_t lane_bits(Int8 m) {
  uint32_t b = 0;
  for (int l = 0; l < 8; ++l) b |= static_cast<uint32_t>(m[l] != 0) << l;
  return b;
}

/// a[g + l] for the lanes l < count; the lanes past count repeat a[g + count - 1]
/// (count is 1 to 8).
inline Float8 lanes_of(const float* a, uint32_t g, uint32_t count) {
#if defined(__AVX512F__) && defined(__AVX512VL__)
  // One masked load of the points and one broadcast of the last into the lanes past count.
  const __mmask8 in = static_cast<__mmask8>((1u << count) - 1u);
  const __m256 v = _mm256_maskz_loadu_ps(in, a + g);
  return reinterpret_cast<Float8>(_mm256_mask_broadcastss_ps(v, static_cast<__mmask8>(~in), _mm_load_ss(a + g + count - 1)));
#else
  Float8 v;
  for (uint32_t l = 0; l < kLanes; ++l) v[l] = a[g + std::min(l, count - 1)];
  return v;
#endif
}

/// The eight lanes in both halves of sixteen.
inline Float16 twice(Float8 v) { return __builtin_shufflevector(v, v, 0, 1, 2, 3, 4, 5, 6, 7, 0, 1, 2, 3, 4, 5, 6, 7); }

/// a[j0] in the low half, a[j1] in the high half.
inline Float16 pair_of(const float* a, uint32_t j0, uint32_t j1) {
#if defined(__AVX512F__)
  return reinterpret_cast<Float16>(_mm512_mask_broadcastss_ps(_mm512_set1_ps(a[j0]), 0xFF00, _mm_load_ss(a + j1)));
#else
  const float u = a[j0], w = a[j1];
  return Float16{u, u, u, u, u, u, u, u, w, w, w, w, w, w, w, w};
#endif
}

inline Float16 sqrt16(Float16 v) {
#if defined(__AVX512F__)
  // (The masked form: GCC 12 warns on the unmasked one's undefined source.)
  return reinterpret_cast<Float16>(_mm512_maskz_sqrt_ps(0xFFFF, reinterpret_cast<__m512>(v)));
#else
  for (uint32_t l = 0; l < 2 * kLanes; ++l) v[l] = std::sqrt(v[l]);
  return v;
#endif
}

/// The high half of sixteen lanes set to zero.
template <typename V>
inline V low_half(V v) {
  V z{};
  return __builtin_shufflevector(v, z, 0, 1, 2, 3, 4, 5, 6, 7, 16, 17, 18, 19, 20, 21, 22, 23);
}

/// Lane l's low and high halves, added.
inline float folded(Float16 v, uint32_t l) { return v[l] + v[l + kLanes]; }
inline int32_t folded(Int16 v, uint32_t l) { return v[l] + v[l + kLanes]; }

/// Writes j + k for each bit k set in mask (16 bits), in order, from out[at] on; may
/// write up to 16 entries past the new end. Returns the new count.
inline size_t compress_indices(uint32_t* out, size_t at, uint32_t j, uint32_t mask) {
#if defined(__AVX512F__)
  const __m512i idx = _mm512_add_epi32(_mm512_set1_epi32(static_cast<int>(j)),
                                       _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15));
  _mm512_storeu_si512(out + at, _mm512_maskz_compress_epi32(static_cast<__mmask16>(mask), idx));
  return at + static_cast<size_t>(__builtin_popcount(mask));
#else
  for (uint32_t k = 0; k < 16; ++k)
    if (mask & (1u << k)) out[at++] = j + k;
  return at;
#endif
}

}  // namespace rivulet::simd
