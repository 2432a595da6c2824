// 3x3 matrix helpers shared by the kernels. Storage holds per-triangle
// matrices as 9 floats, row-major (compute/kernels.h); GLSL's mat3 is
// column-major, so M[c][r] is element (r, c).
#ifndef KEYSMITH_MAT3_GLSL
#define KEYSMITH_MAT3_GLSL

// Largest finite float. A comparison with it is false for NaN and +-inf, which
// is the finiteness test that survives drivers without isnan/isinf guarantees.
const float kFloatMax = 3.402823466e38;

bool is_finite(vec3 v) { return all(lessThanEqual(abs(v), vec3(kFloatMax))); }
bool is_finite(mat3 M) { return is_finite(M[0]) && is_finite(M[1]) && is_finite(M[2]); }

// Row-major 9 numbers (m[3r + c] = element (r, c)) to a matrix and back.
mat3 mat3_from_rows(float m[9]) {
  return transpose(mat3(m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8]));
}
void mat3_to_rows(mat3 M, out float m[9]) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m[3 * r + c] = M[c][r];
}

// Cofactor matrix: columns c1 x c2, c2 x c0, c0 x c1 of M = [c0 c1 c2], so
// that det M = dot(c0, c1 x c2) and M^-T = cofactor(M) / det M. Written out
// rather than GLSL's inverse(), whose accuracy the Vulkan spec leaves open.
mat3 cofactor(mat3 M) { return mat3(cross(M[1], M[2]), cross(M[2], M[0]), cross(M[0], M[1])); }

float frobenius_norm(mat3 M) { return sqrt(dot(M[0], M[0]) + dot(M[1], M[1]) + dot(M[2], M[2])); }

#endif
