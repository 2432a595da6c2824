// e^x for x <= 0, a kernel's weight (retarget_changes.comp's pose-space
// weights), as simd::exp_nonpositive of compute/cpu/simd.h computes it:
// x = n ln 2 + y with |y| <= ln(2)/2 (ln 2 in two parts), e^y by its Taylor
// series to y^7, times 2^n by ldexp, which is exact. GLSL's exp has an
// accuracy of 3 + 2|x| ulp in Vulkan, loose for the exponents a kernel sees;
// this is within 3e-7 on every driver. Arguments below -87 give e^-87.
#ifndef KEYSMITH_KERNEL_EXP_GLSL
#define KEYSMITH_KERNEL_EXP_GLSL

float exp_nonpositive(float x) {
  x = max(x, -87.0);
  const int n = int(x * 1.44269504 - 0.5);  // round to nearest: x <= 0
  const float nf = float(n);
  const float y = (x - nf * 0.693359375) + nf * 2.12194440e-4;
  const float p =
      1.0 + y * (1.0 + y * (0.5 + y * (1.0 / 6.0 + y * (1.0 / 24.0 + y * (1.0 / 120.0 + y * (1.0 / 720.0 +
                                                                                               y * (1.0 / 5040.0)))))));
  return ldexp(p, n);
}

#endif
