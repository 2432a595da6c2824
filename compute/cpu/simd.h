// What the float32 SIMD kernels of the fast CPU backend are built from: a
// value of kLanes floats (one per triangle of a block) with element-wise
// arithmetic, and a function attribute that compiles each hot function twice,
// for x86-64-v3 (AVX2 and FMA) and for the baseline, picking one at load time
// by the CPU's features. The binary stays portable; a machine with AVX2 runs
// the 8-wide version.
//
// Nothing here uses Eigen: Eigen fixes its alignment and packet width at
// compile time for the whole program, and these functions are compiled for
// other instruction sets than the rest of it.
#pragma once

#include <cmath>

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define KEYSMITH_SIMD_CLONES __attribute__((target_clones("arch=x86-64-v3", "default")))
#else
#define KEYSMITH_SIMD_CLONES
#endif
#define KEYSMITH_INLINE inline __attribute__((always_inline))

namespace keysmith::simd {

// Triangles per block: one AVX2 register of floats.
inline constexpr int kLanes = 8;

// kLanes floats in one value: GCC's and Clang's vector extension, whose
// arithmetic is element-wise and compiles to one instruction per operation
// where the target has registers that wide (two SSE halves otherwise).
typedef float V __attribute__((vector_size(kLanes * sizeof(float))));

// V lives in registers and on the stack only: its alignment is the target's
// (16 bytes in the baseline, where a V is two SSE registers, 32 in the AVX2
// clones), so memory shared with the rest of the program is plain floats,
// read and written through load() and store(), which assume no alignment.
KEYSMITH_INLINE V load(const float* p) {
  V v;
  __builtin_memcpy(&v, p, sizeof v);
  return v;
}
KEYSMITH_INLINE void store(float* p, V v) { __builtin_memcpy(p, &v, sizeof v); }
KEYSMITH_INLINE V splat(float x) { return V{} + x; }
KEYSMITH_INLINE V sqrt(V x) {
  for (int l = 0; l < kLanes; ++l) x[l] = __builtin_sqrtf(x[l]);
  return x;
}
KEYSMITH_INLINE V max(V a, V b) { return a > b ? a : b; }
KEYSMITH_INLINE float max_lane(V a) {
  float m = a[0];
  for (int l = 1; l < kLanes; ++l) m = m > a[l] ? m : a[l];
  return m;
}

// e^x for x <= 0 (a kernel's weight), relative error below 3e-7: x = n ln 2
// + y with n an integer and |y| <= ln(2)/2 (ln 2 in two parts, so that y
// keeps x's precision), e^y by its Taylor series to y^7 and 2^n put into the
// exponent bits. Arguments below -87 give e^-87 (about 1.6e-38) rather than
// underflowing to a denormal. Branch-free.
KEYSMITH_INLINE V exp_nonpositive(V x) {
  typedef int VI __attribute__((vector_size(kLanes * sizeof(int))));
  x = x < -87.0f ? splat(-87.0f) : x;
  const VI n = __builtin_convertvector(x * 1.44269504f - 0.5f, VI);  // round to nearest: x <= 0
  const V nf = __builtin_convertvector(n, V);
  const V y = (x - nf * 0.693359375f) + nf * 2.12194440e-4f;
  const V p =
      1.0f + y * (1.0f + y * (0.5f + y * (1.0f / 6 +
                                          y * (1.0f / 24 + y * (1.0f / 120 + y * (1.0f / 720 + y * (1.0f / 5040)))))));
  const VI bits = (n + 127) << 23;
  V scale;
  __builtin_memcpy(&scale, &bits, sizeof scale);
  return p * scale;
}
// The set-up kernels' double lanes: kDoubleLanes doubles in one value (one
// AVX2 register), and the masks their comparisons give (all bits set in a
// lane where the comparison holds, zero elsewhere), usable in `m ? a : b`.
inline constexpr int kDoubleLanes = 4;
typedef double VD __attribute__((vector_size(kDoubleLanes * sizeof(double))));
typedef long long MD __attribute__((vector_size(kDoubleLanes * sizeof(long long))));
KEYSMITH_INLINE VD load(const double* p) {
  VD v;
  __builtin_memcpy(&v, p, sizeof v);
  return v;
}
KEYSMITH_INLINE void store(double* p, VD v) { __builtin_memcpy(p, &v, sizeof v); }
KEYSMITH_INLINE VD splat(double x) { return VD{} + x; }
KEYSMITH_INLINE VD sqrt(VD x) {
  for (int l = 0; l < kDoubleLanes; ++l) x[l] = __builtin_sqrt(x[l]);
  return x;
}
KEYSMITH_INLINE bool any(MD m) {
  for (int l = 0; l < kDoubleLanes; ++l)
    if (m[l]) return true;
  return false;
}

// sin(h) and cos(h) for 0 <= h < 1e4 (the half angle of a blended rotation,
// which a sum of weighted logarithms can take past pi/2): h = k pi/2 + r
// with |r| <= pi/4, pi/2 in three parts (Cody & Waite) so that r keeps its
// low bits, minimax polynomials for sin r and cos r (Cephes' sinf and cosf,
// within 2 ulp there) and the quadrant k mod 4 picking and negating them, as
// shaders/include/quaternion.glsl's sin_cos does. Branch-free.
KEYSMITH_INLINE void sin_cos(V h, V& s, V& c) {
  typedef int VI __attribute__((vector_size(kLanes * sizeof(int))));
  const VI k = __builtin_convertvector(h * 0.63661977f + 0.5f, VI);  // round to nearest: h >= 0
  const V kf = __builtin_convertvector(k, V);
  const V r = ((h - kf * 1.5703125f) - kf * 4.837512969970703125e-4f) - kf * 7.54978995489188216e-8f;
  const V z = r * r;
  const V sr = r + r * z * ((-1.9515295891e-4f * z + 8.3321608736e-3f) * z - 1.6666654611e-1f);
  const V cr = 1.0f - 0.5f * z +
               z * z * ((2.443315711809948e-5f * z - 1.388731625493765e-3f) * z + 4.166664568298827e-2f);
  const VI quadrant = k & 3;
  const VI swap = (quadrant & 1) != 0;
  const V sin_r = swap ? cr : sr, cos_r = swap ? sr : cr;
  s = (quadrant & 2) != 0 ? -sin_r : sin_r;
  c = ((quadrant + 1) & 2) != 0 ? -cos_r : cos_r;
}

}  // namespace keysmith::simd
