// Symmetric 3x3 matrices: storage as 6 numbers (xx, yy, zz, xy, xz, yz), a
// cyclic Jacobi eigen-solver, and the matrix log and exp through the
// eigen-decomposition (docs/method.md §4). Mirrors tri::sym_pack, tri::sym_unpack,
// tri::sym_log and tri::sym_exp of compute/math/triangle_math.h, which use
// Eigen's SelfAdjointEigenSolver; Jacobi is chosen here because it is
// backward stable in float: the eigenvectors stay orthonormal and
// V diag(lambda) V^T reproduces the matrix to rounding, also for nearly equal
// eigenvalues (a mapping close to a uniform scale, the common case on a face).
#ifndef KEYSMITH_SYMMETRIC_GLSL
#define KEYSMITH_SYMMETRIC_GLSL

struct Sym {
  vec3 d;  // xx, yy, zz
  vec3 o;  // xy, xz, yz
};

Sym sym_from_mat3(mat3 M) {
  // The average of the two triangles, so a matrix symmetric up to rounding
  // (Y = R^T A) is symmetrised rather than read from one side.
  return Sym(vec3(M[0][0], M[1][1], M[2][2]),
             0.5 * vec3(M[1][0] + M[0][1], M[2][0] + M[0][2], M[2][1] + M[1][2]));
}

// One Jacobi rotation zeroing a_pq (Golub & Van Loan, Alg. 8.4.1 with the
// updates of Numerical Recipes §11.1); r is the third index, v_p, v_q the
// eigenvector columns. A rotation is skipped once a_pq no longer changes the
// diagonal in float, which ends the sweeps.
void jacobi_rotate(inout float app, inout float aqq, inout float apq, inout float arp, inout float arq,
                   inout vec3 vp, inout vec3 vq) {
  const float g = 100.0 * abs(apq);
  if (abs(app) + g == abs(app) && abs(aqq) + g == abs(aqq)) {
    apq = 0.0;
    return;
  }
  const float theta = (aqq - app) / (2.0 * apq);
  // t = tan of the rotation angle, the root of smaller magnitude (t = 1 for
  // theta = 0); for huge theta, 1 / (2 theta) avoids overflowing theta^2.
  const float t = abs(theta) > 1e18 ? 0.5 / theta
                                     : (theta >= 0.0 ? 1.0 : -1.0) / (abs(theta) + sqrt(theta * theta + 1.0));
  const float c = inversesqrt(t * t + 1.0), s = t * c;
  app -= t * apq;
  aqq += t * apq;
  apq = 0.0;
  const float rp = arp, rq = arq;
  arp = c * rp - s * rq;
  arq = s * rp + c * rq;
  const vec3 up = vp, uq = vq;
  vp = c * up - s * uq;
  vq = s * up + c * uq;
}

// A = V diag(lambda) V^T with V orthonormal (columns are eigenvectors).
// Convergence is quadratic; 3x3 matrices need 3 to 5 sweeps in float, and the
// cap only guards against a non-finite input.
void sym_eigen(Sym A, out vec3 lambda, out mat3 V) {
  V = mat3(1.0);
  for (int sweep = 0; sweep < 12; ++sweep) {
    if (A.o.x == 0.0 && A.o.y == 0.0 && A.o.z == 0.0) break;
    if (A.o.x != 0.0) jacobi_rotate(A.d.x, A.d.y, A.o.x, A.o.y, A.o.z, V[0], V[1]);  // (0,1), r = 2
    if (A.o.y != 0.0) jacobi_rotate(A.d.x, A.d.z, A.o.y, A.o.x, A.o.z, V[0], V[2]);  // (0,2), r = 1
    if (A.o.z != 0.0) jacobi_rotate(A.d.y, A.d.z, A.o.z, A.o.x, A.o.y, V[1], V[2]);  // (1,2), r = 0
  }
  lambda = A.d;
}

// V diag(f) V^T, stored as Sym.
Sym sym_compose(mat3 V, vec3 f) {
  const mat3 M = V * mat3(f.x, 0.0, 0.0, 0.0, f.y, 0.0, 0.0, 0.0, f.z) * transpose(V);
  return sym_from_mat3(M);
}

mat3 sym_to_mat3(Sym S) {
  return mat3(S.d.x, S.o.x, S.o.y,  // column 0
              S.o.x, S.d.y, S.o.z,  // column 1
              S.o.y, S.o.z, S.d.z); // column 2
}

// log of a symmetric positive definite matrix. Returns false (L untouched)
// when an eigenvalue is not positive: float rounding can leave one at or below
// zero only for a mapping whose smallest singular value is below float
// resolution, which the caller then flags like an inverted one.
bool sym_log(Sym Y, out Sym L) {
  vec3 lambda;
  mat3 V;
  sym_eigen(Y, lambda, V);
  if (!(all(greaterThan(lambda, vec3(0.0))) && is_finite(lambda))) return false;
  L = sym_compose(V, log(lambda));
  return true;
}

Sym sym_exp(Sym L) {
  vec3 lambda;
  mat3 V;
  sym_eigen(L, lambda, V);
  return sym_compose(V, exp(lambda));
}

// A B for symmetric A, B that commute (polynomials in one matrix), so the
// product is symmetric and its 6 entries suffice.
Sym sym_mul_commuting(Sym A, Sym B) {
  return Sym(vec3(A.d.x * B.d.x + A.o.x * B.o.x + A.o.y * B.o.y,   // xx
                  A.o.x * B.o.x + A.d.y * B.d.y + A.o.z * B.o.z,   // yy
                  A.o.y * B.o.y + A.o.z * B.o.z + A.d.z * B.d.z),  // zz
             vec3(A.d.x * B.o.x + A.o.x * B.d.y + A.o.y * B.o.z,   // xy
                  A.d.x * B.o.y + A.o.x * B.o.z + A.o.y * B.d.z,   // xz
                  A.o.x * B.o.y + A.d.y * B.o.z + A.o.z * B.d.z)); // yz
}

// exp(L) - I, accurate relative to the result when L is small (the blended
// log of a face's corrections), where sym_exp(L) - I would round at the
// identity's scale. Mirrors sym_expm1 of compute/cpu/cpu_backend.cpp: L is
// scaled by 2^-s until its Frobenius norm is at most 1/4, a degree-8 Taylor
// polynomial X (I + X/2 (I + X/3 (... (I + X/8)))) (remainder below 4e-10 of
// the norm), then s steps of expm1(2X) = expm1(X) (2 I + expm1(X)).
Sym sym_expm1(Sym L) {
  const float n2 = dot(L.d, L.d) + 2.0 * dot(L.o, L.o);
  int s = 0;
  for (float bound = 1.0 / 16.0; n2 > bound && s < 30; bound *= 4.0) ++s;
  const float scale = ldexp(1.0, -s);  // exact, unlike exp2 (whose accuracy is left to the driver)
  const Sym X = Sym(L.d * scale, L.o * scale);
  Sym T = Sym(X.d * (1.0 / 8.0) + 1.0, X.o * (1.0 / 8.0));
  for (int k = 7; k >= 2; --k) {
    const Sym U = sym_mul_commuting(X, T);
    const float inv = 1.0 / float(k);
    T = Sym(U.d * inv + 1.0, U.o * inv);
  }
  Sym E = sym_mul_commuting(X, T);
  for (int step = 0; step < s; ++step) {
    const Sym E2 = sym_mul_commuting(E, E);
    E = Sym(2.0 * E.d + E2.d, 2.0 * E.o + E2.o);
  }
  return E;
}

#endif
