// Polar decomposition A = R Y of a 3x3 mapping (docs/method.md §4): R a rotation,
// Y symmetric positive definite. Mirrors tri::polar_decomposition of
// compute/math/triangle_math.h, which uses Eigen's JacobiSVD in double.
//
// Here R comes from Higham's scaled Newton iteration X <- (g X + X^-T / g) / 2
// (Higham 1986, "Computing the polar decomposition with applications"), which
// converges quadratically to the orthogonal factor and, unlike going through
// the eigen-decomposition of A^T A, does not square the condition number in
// float. Y = R^T A is symmetric to rounding; sym_from_mat3 (symmetric.glsl)
// averages its two triangles.
#ifndef KEYSMITH_POLAR_GLSL
#define KEYSMITH_POLAR_GLSL

#include "mat3.glsl"

// Returns false when det A <= 0 (an inverted or collapsed mapping, which has
// no such decomposition) or the iteration does not reach a finite result; R
// and Y are then meaningless.
bool polar_decomposition(mat3 A, out mat3 R, out mat3 Y) {
  R = A;
  Y = mat3(1.0);
  if (!(determinant(A) > 0.0)) return false;
  float step = 1.0;
  // 30 iterations bound the work; a well-conditioned mapping converges in 4 to
  // 6, and the scaling keeps the count low even for condition numbers of 1e6.
  for (int k = 0; k < 30 && step > 1e-5; ++k) {
    const mat3 C = cofactor(R);
    const float det = dot(R[0], C[0]);
    const mat3 Rit = C * (1.0 / det);  // R^-T
    // Frobenius scaling g = sqrt(|R^-1| / |R|); dropped near convergence,
    // where it is 1 to rounding and would only add noise (Higham §3).
    const float g = step > 1e-2 ? sqrt(frobenius_norm(Rit) / frobenius_norm(R)) : 1.0;
    const mat3 next = 0.5 * (g * R + Rit * (1.0 / g));
    // The relative change is the current error to first order; once it is
    // below 1e-5 the next iterate's error (its square) is below rounding.
    step = frobenius_norm(next - R) / frobenius_norm(next);
    R = next;
  }
  Y = transpose(R) * A;
  return is_finite(R) && is_finite(Y) && step <= 1e-5;
}

#endif
