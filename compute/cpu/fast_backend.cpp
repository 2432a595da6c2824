// The fast CPU backend: the chains of compute/chains.h in float32 SIMD, fused
// per block of triangles, for machines without a GPU (the default there:
// backend_choice.h). The single kernels of compute/kernels.h, which only a
// job's set-up runs, are the double reference's.
//
// Every chain works in displacement form: the kernels see displacements from
// the rest shape and produce the *change* of each gradient (Q - I, Blend J -
// I) from closed forms that stay accurate when the change is small (the
// normal's change from the change of the cross product, expm1 of the blended
// log, R - I from the quaternion), so float rounding is relative to the
// correction, not to the identity. tests/compute/test_fast_backend.cpp holds
// the tolerances against the double chains.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

#include "compute/chains.h"
#include "compute/cpu/simd.h"
#include "compute/kernels.h"
#include "compute/math/parallel_for.h"
#include "compute/math/triangle_math.h"

namespace keysmith {
namespace {

using simd::kLanes;

size_t blocks_of(size_t n) { return (n + kLanes - 1) / kLanes; }

// At least `size` elements; existing contents are kept (scratch is overwritten
// before it is read).
void grow(std::vector<float>& v, size_t size) {
  if (v.size() < size) v.resize(size);
}

// ---------------------------------------------------------------- 3x3 helpers
// Symmetric 3x3 matrices of a block, one per lane, as 6 values (xx, yy, zz,
// xy, xz, yz).

using simd::V;

// C = A B for symmetric A, B that commute (powers of one matrix), so C is
// symmetric and 6 entries suffice.
KEYSMITH_INLINE void sym_mul(const V* A, const V* B, V* C) {
  const V a00 = A[0], a11 = A[1], a22 = A[2], a01 = A[3], a02 = A[4], a12 = A[5];
  const V b00 = B[0], b11 = B[1], b22 = B[2], b01 = B[3], b02 = B[4], b12 = B[5];
  C[0] = a00 * b00 + a01 * b01 + a02 * b02;
  C[1] = a01 * b01 + a11 * b11 + a12 * b12;
  C[2] = a02 * b02 + a12 * b12 + a22 * b22;
  C[3] = a00 * b01 + a01 * b11 + a02 * b12;
  C[4] = a00 * b02 + a01 * b12 + a02 * b22;
  C[5] = a01 * b02 + a11 * b12 + a12 * b22;
}

// exp(L) - I of symmetric L, accurate for small L: L is scaled by 2^-s so that
// every lane's Frobenius norm is at most 1/4 (more halvings than a lane needs
// only cost rounding), Taylor to degree 8 (the remainder is below 4e-10 of
// the norm) by Horner, X (I + X/2 (I + X/3 (... (I + X/8)))), then s steps of
// expm1(2X) = expm1(X) (2 I + expm1(X)), which keep the accuracy relative to
// the (small) result.
KEYSMITH_INLINE void sym_expm1(const V* L, V* E) {
  const V n2 = L[0] * L[0] + L[1] * L[1] + L[2] * L[2] + 2.0f * (L[3] * L[3] + L[4] * L[4] + L[5] * L[5]);
  const float worst = simd::max_lane(n2);
  int s = 0;
  for (float bound = 1.0f / 16; worst > bound && s < 30; bound *= 4) ++s;
  const float scale = std::ldexp(1.0f, -s);
  V X[6];
  for (int e = 0; e < 6; ++e) X[e] = L[e] * scale;
  V T[6] = {X[0] * (1.0f / 8) + 1.0f, X[1] * (1.0f / 8) + 1.0f, X[2] * (1.0f / 8) + 1.0f,
            X[3] * (1.0f / 8),        X[4] * (1.0f / 8),        X[5] * (1.0f / 8)};
  for (int k = 7; k >= 2; --k) {
    V U[6];
    sym_mul(X, T, U);
    const float inv = 1.0f / static_cast<float>(k);
    for (int e = 0; e < 6; ++e) T[e] = U[e] * inv;
    T[0] += 1.0f, T[1] += 1.0f, T[2] += 1.0f;
  }
  sym_mul(X, T, E);
  for (int step = 0; step < s; ++step) {
    V E2[6];
    sym_mul(E, E, E2);
    for (int e = 0; e < 6; ++e) E[e] = 2.0f * E[e] + E2[e];
  }
}

// Lanes of v at the given indices: a gather from per-vertex doubles.
KEYSMITH_INLINE V gather(const double* v, const int32_t* index) {
  V out;
  for (int l = 0; l < kLanes; ++l) out[l] = static_cast<float>(v[index[l]]);
  return out;
}

// ---------------------------------------------------------------- transfer

// What the transfer chain keeps of a job, in float, blocked by kLanes.
struct TransferStatic {
  size_t source_triangles = 0, rows = 0, target_vertices = 0;
  // Per source triangle: vertices, rest edges e1 e2, cross product c, |c|,
  // sqrt|c|, and the inverse frame (row-major), all lanes of a block adjacent.
  std::vector<int32_t> s0, s1, s2;
  std::vector<float> e1[3], e2[3], c[3], c_norm, c_sqrt, Vinv[9];
  // Per energy row: its source triangle and the gradient-operator vectors of
  // its target triangle's corners 1 and 2 (corner 0 is minus their sum).
  std::vector<int32_t> row_source;
  std::vector<float> g1[3], g2[3];
  // The gather: for each target vertex, the (row, corner) entries touching it.
  std::vector<int32_t> vertex_start, vertex_entry;  // entry = 3 * row + corner
};

TransferStatic transfer_static(const TransferChainData& data) {
  TransferStatic t;
  const RestFrames& src = *data.source;
  const Eigen::MatrixXd& S0 = *data.source_positions;
  const TrianglePairs& rows = *data.rows;
  t.source_triangles = static_cast<size_t>(src.F.rows());
  t.rows = static_cast<size_t>(rows.rows());
  t.target_vertices = rows.vertex_rows_offset.size() - 1;
  const size_t ns = blocks_of(t.source_triangles) * kLanes, nr = blocks_of(t.rows) * kLanes;
  t.s0.assign(ns, 0), t.s1.assign(ns, 0), t.s2.assign(ns, 0);
  for (int a = 0; a < 3; ++a) t.e1[a].assign(ns, 0), t.e2[a].assign(ns, 0), t.c[a].assign(ns, 0);
  t.c_norm.assign(ns, 1), t.c_sqrt.assign(ns, 1);
  for (auto& v : t.Vinv) v.assign(ns, 0);
  for (size_t j = 0; j < t.source_triangles; ++j) {
    const auto J = static_cast<Eigen::Index>(j);
    t.s0[j] = src.F(J, 0), t.s1[j] = src.F(J, 1), t.s2[j] = src.F(J, 2);
    const Eigen::Vector3d p0 = S0.row(src.F(J, 0)), e1 = S0.row(src.F(J, 1)).transpose() - p0,
                          e2 = S0.row(src.F(J, 2)).transpose() - p0, c = e1.cross(e2);
    for (int a = 0; a < 3; ++a)
      t.e1[a][j] = static_cast<float>(e1(a)), t.e2[a][j] = static_cast<float>(e2(a)),
      t.c[a][j] = static_cast<float>(c(a));
    if (src.valid[j]) {
      t.c_norm[j] = static_cast<float>(c.norm());
      t.c_sqrt[j] = static_cast<float>(std::sqrt(c.norm()));
      for (int e = 0; e < 9; ++e) t.Vinv[e][j] = static_cast<float>(src.Vinv(J, e));
    }
  }
  t.row_source.assign(nr, 0);
  for (int a = 0; a < 3; ++a) t.g1[a].assign(nr, 0), t.g2[a].assign(nr, 0);
  for (size_t p = 0; p < t.rows; ++p) {
    const auto P = static_cast<Eigen::Index>(p);
    t.row_source[p] = rows.source(P);
    tri::Vec3 g[3];
    tri::gradient_operator(tri::unpack(data.target->Vinv.row(rows.target(P))), g[0], g[1], g[2]);
    for (int a = 0; a < 3; ++a) t.g1[a][p] = static_cast<float>(g[1](a)), t.g2[a][p] = static_cast<float>(g[2](a));
  }
  t.vertex_start.assign(rows.vertex_rows_offset.begin(), rows.vertex_rows_offset.end());
  t.vertex_entry.resize(rows.vertex_rows_row.size());
  for (size_t e = 0; e < t.vertex_entry.size(); ++e)
    t.vertex_entry[e] = 3 * rows.vertex_rows_row[e] + rows.vertex_rows_corner[e];
  return t;
}

// Q - I of source triangles [block * kLanes, ...) for the displacement D
// (#V x 3 column-major doubles, `n` rows): [de1, de2, dn] V^-1, with dn the
// change of Sumner's normal column computed from the change of the cross
// product, so it is exact zero for an undeformed triangle and accurate for a
// small change. A deformed triangle that collapses (docs/method.md §0) has a
// zero normal column: dn = -n.
KEYSMITH_SIMD_CLONES
void transfer_gradient_changes(const TransferStatic& t, const double* D, size_t n, size_t first_block,
                               size_t last_block, float* dQ) {
  const double *Dx = D, *Dy = D + n, *Dz = D + 2 * n;
  const float ratio = static_cast<float>(tri::kDegenerateRatio);
  for (size_t b = first_block; b < last_block; ++b) {
    const size_t o = b * kLanes;
    const int32_t *i0 = &t.s0[o], *i1 = &t.s1[o], *i2 = &t.s2[o];
    const V p0x = gather(Dx, i0), p0y = gather(Dy, i0), p0z = gather(Dz, i0);
    const V a1x = gather(Dx, i1) - p0x, a1y = gather(Dy, i1) - p0y, a1z = gather(Dz, i1) - p0z;  // de1
    const V a2x = gather(Dx, i2) - p0x, a2y = gather(Dy, i2) - p0y, a2z = gather(Dz, i2) - p0z;  // de2
    const V e1x = simd::load(&t.e1[0][o]), e1y = simd::load(&t.e1[1][o]), e1z = simd::load(&t.e1[2][o]);
    const V e2x = simd::load(&t.e2[0][o]), e2y = simd::load(&t.e2[1][o]), e2z = simd::load(&t.e2[2][o]);
    const V cx = simd::load(&t.c[0][o]), cy = simd::load(&t.c[1][o]), cz = simd::load(&t.c[2][o]);
    // dc = e1 x de2 + de1 x e2 + de1 x de2 = (e1 + de1) x (e2 + de2) - c.
    const V dcx = e1y * a2z - e1z * a2y + a1y * e2z - a1z * e2y + a1y * a2z - a1z * a2y;
    const V dcy = e1z * a2x - e1x * a2z + a1z * e2x - a1x * e2z + a1z * a2x - a1x * a2z;
    const V dcz = e1x * a2y - e1y * a2x + a1x * e2y - a1y * e2x + a1x * a2y - a1y * a2x;
    const V qx = cx + dcx, qy = cy + dcy, qz = cz + dcz;  // c' of the deformed triangle
    const V q_norm = simd::sqrt(qx * qx + qy * qy + qz * qz);
    const V f1x = e1x + a1x, f1y = e1y + a1y, f1z = e1z + a1z, f2x = e2x + a2x, f2y = e2y + a2y, f2z = e2z + a2z;
    const V edges = f1x * f1x + f1y * f1y + f1z * f1z + f2x * f2x + f2y * f2y + f2z * f2z;
    // n' - n = dc / s' + c (1/s' - 1/s), s = sqrt|c|, with
    // 1/s' - 1/s = -(|c'|^2 - |c|^2) / ((|c| + |c'|)(s + s') s s').
    const V s = simd::load(&t.c_sqrt[o]), cn = simd::load(&t.c_norm[o]);
    const V s2 = simd::sqrt(q_norm);
    const V grow = 2.0f * (cx * dcx + cy * dcy + cz * dcz) + dcx * dcx + dcy * dcy + dcz * dcz;
    const V k = -grow / ((cn + q_norm) * (s + s2) * s * s2);
    const V inv_s2 = 1.0f / s2;
    const auto collapsed = !(q_norm > ratio * edges);
    const V dnx = collapsed ? -cx / s : dcx * inv_s2 + cx * k;
    const V dny = collapsed ? -cy / s : dcy * inv_s2 + cy * k;
    const V dnz = collapsed ? -cz / s : dcz * inv_s2 + cz * k;
    // [de1 de2 dn] V^-1, row-major.
    const V cols[3][3] = {{a1x, a2x, dnx}, {a1y, a2y, dny}, {a1z, a2z, dnz}};
    V out[9];
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c)
        out[3 * r + c] = cols[r][0] * simd::load(&t.Vinv[c][o]) + cols[r][1] * simd::load(&t.Vinv[3 + c][o]) +
                         cols[r][2] * simd::load(&t.Vinv[6 + c][o]);
    for (int e = 0; e < 9; ++e) simd::store(&dQ[(static_cast<size_t>(e) * (last_block - first_block) + (b - first_block)) * kLanes], out[e]);
  }
}

// The rows' corner contributions (Q - I) g_c of rows [block * kLanes, ...):
// U[3 * (3 p + c) + a]. `dQ` holds 9 planes of source triangles (plane e at
// e * source_lanes), as transfer_gradient_changes writes them.
KEYSMITH_SIMD_CLONES
void transfer_corner_terms(const TransferStatic& t, const float* dQ, size_t source_lanes, size_t first_block,
                           size_t last_block, float* U) {
  for (size_t b = first_block; b < last_block; ++b) {
    const size_t o = b * kLanes;
    V q[9];
    for (int e = 0; e < 9; ++e)
      for (int l = 0; l < kLanes; ++l) q[e][l] = dQ[static_cast<size_t>(e) * source_lanes + static_cast<size_t>(t.row_source[o + l])];
    V u[9];
    for (int r = 0; r < 3; ++r) {
      const V u1 = q[3 * r] * simd::load(&t.g1[0][o]) + q[3 * r + 1] * simd::load(&t.g1[1][o]) +
                   q[3 * r + 2] * simd::load(&t.g1[2][o]);
      const V u2 = q[3 * r] * simd::load(&t.g2[0][o]) + q[3 * r + 1] * simd::load(&t.g2[1][o]) +
                   q[3 * r + 2] * simd::load(&t.g2[2][o]);
      u[3 + r] = u1, u[6 + r] = u2, u[r] = -(u1 + u2);
    }
    for (int l = 0; l < kLanes; ++l)
      for (int e = 0; e < 9; ++e) U[(o + static_cast<size_t>(l)) * 9 + static_cast<size_t>(e)] = u[e][l];
  }
}

// rhs(v) = sum of the corner terms of the entries touching v, for vertices
// [first, last), into the column-major #V x 3 doubles `rhs`.
void gather_corner_terms(const std::vector<int32_t>& start, const std::vector<int32_t>& entry, const float* U,
                         size_t first, size_t last, size_t n, double* rhs) {
  for (size_t v = first; v < last; ++v) {
    float x = 0, y = 0, z = 0;
    for (int32_t e = start[v]; e < start[v + 1]; ++e) {
      const float* u = U + static_cast<size_t>(entry[static_cast<size_t>(e)]) * 3;
      x += u[0], y += u[1], z += u[2];
    }
    rhs[v] = x, rhs[n + v] = y, rhs[2 * n + v] = z;
  }
}

class FastTransferChain final : public TransferChain {
 public:
  explicit FastTransferChain(const TransferChainData& data) : t_(transfer_static(data)) {}

  void rhs(const std::vector<Eigen::MatrixXd>& D, std::vector<Eigen::MatrixXd>& rhs) override {
    rhs.resize(D.size());
    const size_t source_blocks = blocks_of(t_.source_triangles), row_blocks = blocks_of(t_.rows);
    // Whole shapes per task: each task's scratch is its own.
    parallel_for(
        static_cast<long>(D.size()),
        [&](long k) {
          // Per-thread scratch, reused from call to call (the pool's threads
          // persist): fully overwritten, so never cleared.
          thread_local std::vector<float> dQ, U;
          grow(dQ, source_blocks * kLanes * 9);
          grow(U, row_blocks * kLanes * 9);
          transfer_gradient_changes(t_, D[k].data(), static_cast<size_t>(D[k].rows()), 0, source_blocks, dQ.data());
          transfer_corner_terms(t_, dQ.data(), source_blocks * kLanes, 0, row_blocks, U.data());
          rhs[k].resize(static_cast<Eigen::Index>(t_.target_vertices), 3);
          gather_corner_terms(t_.vertex_start, t_.vertex_entry, U.data(), 0, t_.target_vertices, t_.target_vertices,
                              rhs[k].data());
        },
        1);
  }

 private:
  TransferStatic t_;
};

// ---------------------------------------------------------------- retarget

struct RetargetStatic {
  size_t triangles = 0, vertices = 0;
  int examples = 0, regions = 0;
  std::vector<int32_t> v0, v1, v2;
  // Gradient-operator vectors of corners 1 and 2 (rows r1, r2 of V^-1) and
  // their dot products: J g_c - g_c = de1 (r1 . g_c) + de2 (r2 . g_c).
  std::vector<float> g1[3], g2[3], r11, r12, r22;
  // Per example m and triangle: half rotation angle, unit axis, log Y; index
  // m * padded + i.
  std::vector<float> theta, axis[3], log_sym[6];
  // Mixing: dense blocks [block][region][lane], or per triangle rows.
  bool dense = true;
  std::vector<float> mixing_dense;
  std::vector<int32_t> mixing_start, mixing_region;
  std::vector<float> mixing_value;
  // Vertex -> triangles, for each vertex's mean of its triangles' weights.
  std::vector<int32_t> vertex_start, vertex_triangle;
  std::vector<float> inverse_degree;
  std::vector<int32_t> row_start, row_entry;  // the identity rows' gather, entry = 3 * triangle + corner
  size_t padded() const { return blocks_of(triangles) * kLanes; }
};

RetargetStatic retarget_static(const RetargetChainData& data) {
  RetargetStatic t;
  const RestFrames& rest = *data.target;
  const MappingDecomposition& maps = *data.maps;
  const auto& M = *data.mixing;
  t.triangles = static_cast<size_t>(rest.F.rows());
  t.vertices = static_cast<size_t>(data.target_positions->rows());
  t.examples = maps.examples();
  t.regions = static_cast<int>(M.cols());
  const size_t np = t.padded(), P = static_cast<size_t>(t.examples);
  t.v0.assign(np, 0), t.v1.assign(np, 0), t.v2.assign(np, 0);
  for (int a = 0; a < 3; ++a) t.g1[a].assign(np, 0), t.g2[a].assign(np, 0);
  t.r11.assign(np, 0), t.r12.assign(np, 0), t.r22.assign(np, 0);
  t.theta.assign(np * P, 0);
  for (auto& a : t.axis) a.assign(np * P, 0);
  for (auto& a : t.log_sym) a.assign(np * P, 0);
  for (size_t i = 0; i < t.triangles; ++i) {
    const auto I = static_cast<Eigen::Index>(i);
    t.v0[i] = rest.F(I, 0), t.v1[i] = rest.F(I, 1), t.v2[i] = rest.F(I, 2);
    tri::Vec3 g[3];
    tri::gradient_operator(tri::unpack(rest.Vinv.row(I)), g[0], g[1], g[2]);
    for (int a = 0; a < 3; ++a) t.g1[a][i] = static_cast<float>(g[1](a)), t.g2[a][i] = static_cast<float>(g[2](a));
    t.r11[i] = static_cast<float>(g[1].dot(g[1]));
    t.r12[i] = static_cast<float>(g[1].dot(g[2]));
    t.r22[i] = static_cast<float>(g[2].dot(g[2]));
    for (size_t m = 0; m < P; ++m) {
      const Eigen::MatrixXd& q = maps.quat[m];
      // q = (cos h, sin h a) with h half the rotation angle (q.w >= 0).
      const Eigen::Vector3d v(q(I, 1), q(I, 2), q(I, 3));
      const double s = v.norm();
      t.theta[m * np + i] = static_cast<float>(std::atan2(s, q(I, 0)));
      for (int a = 0; a < 3; ++a) t.axis[a][m * np + i] = s > 0 ? static_cast<float>(v(a) / s) : 0.0f;
      for (int e = 0; e < 6; ++e) t.log_sym[e][m * np + i] = static_cast<float>(maps.log_sym[m](I, e));
    }
  }
  // Dense mixing pays when most rows touch many regions (soft borders).
  const size_t R = static_cast<size_t>(t.regions);
  t.dense = R > 0 && M.nonZeros() * 4 > static_cast<Eigen::Index>(t.triangles * R);
  if (t.dense) {
    t.mixing_dense.assign(np * R, 0);
    for (Eigen::Index i = 0; i < M.outerSize(); ++i)
      for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(M, i); it; ++it)
        t.mixing_dense[(static_cast<size_t>(i) / kLanes) * R * kLanes + static_cast<size_t>(it.col()) * kLanes +
                       static_cast<size_t>(i) % kLanes] = static_cast<float>(it.value());
  } else {
    t.mixing_start.assign(1, 0);
    for (Eigen::Index i = 0; i < M.outerSize(); ++i) {
      for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(M, i); it; ++it)
        t.mixing_region.push_back(static_cast<int32_t>(it.col())), t.mixing_value.push_back(static_cast<float>(it.value()));
      t.mixing_start.push_back(static_cast<int32_t>(t.mixing_region.size()));
    }
  }
  t.vertex_start.assign(t.vertices + 1, 0);
  for (size_t i = 0; i < t.triangles; ++i) ++t.vertex_start[t.v0[i] + 1], ++t.vertex_start[t.v1[i] + 1], ++t.vertex_start[t.v2[i] + 1];
  for (size_t v = 0; v < t.vertices; ++v) t.vertex_start[v + 1] += t.vertex_start[v];
  t.vertex_triangle.resize(static_cast<size_t>(t.vertex_start.back()));
  std::vector<int32_t> fill(t.vertex_start.begin(), t.vertex_start.end() - 1);
  for (size_t i = 0; i < t.triangles; ++i)
    for (int32_t v : {t.v0[i], t.v1[i], t.v2[i]}) t.vertex_triangle[static_cast<size_t>(fill[static_cast<size_t>(v)]++)] = static_cast<int32_t>(i);
  t.inverse_degree.resize(t.vertices);
  for (size_t v = 0; v < t.vertices; ++v) {
    const int32_t d = t.vertex_start[v + 1] - t.vertex_start[v];
    t.inverse_degree[v] = d > 0 ? 1.0f / static_cast<float>(d) : 0.0f;
  }
  const TrianglePairs& rows = *data.rows;
  t.row_start.assign(rows.vertex_rows_offset.begin(), rows.vertex_rows_offset.end());
  t.row_entry.resize(rows.vertex_rows_row.size());
  for (size_t e = 0; e < t.row_entry.size(); ++e)
    t.row_entry[e] = 3 * rows.target(rows.vertex_rows_row[e]) + rows.vertex_rows_corner[e];
  return t;
}

// One shape of a retarget chain call: its displacement (#V x 3 column-major
// doubles), its region weights broadcast to lanes (Wb[r * P + m]), and where
// its corner terms U[9 i + 3 c + a] and triangle weights w[P i + m] go.
struct RetargetShape {
  const double* D;
  const V* Wb;
  float* U;
  float* w;
};

// Per block of triangles and shape: the triangle weights w = mixing * W, the
// blend Blend = Rot Sym (docs/method.md §4) as Blend - I, and each corner's
// term (Blend J - I) g_c = (Blend - I)(g_c + dJ g_c) + dJ g_c, with dJ g_c the
// in-plane change of the gradient (the normal column does not reach g_c).
// Shapes are the inner loop, so a block's static data (mixing rows, mappings)
// is read from memory once for all of them. kP > 0 fixes the example count at
// compile time, which keeps the weights in registers; 0 is any count.
template <int kP>
KEYSMITH_INLINE void retarget_blocks(const RetargetStatic& t, const RetargetShape* shapes, int count,
                                     size_t first_block, size_t last_block) {
  const size_t n = t.vertices, np = t.padded();
  const int P = kP > 0 ? kP : t.examples, R = t.regions;
  std::vector<V> w_dynamic(kP > 0 ? 0 : static_cast<size_t>(P));
  V w_fixed[kP > 0 ? kP : 1];
  V* w = kP > 0 ? w_fixed : w_dynamic.data();
  for (size_t b = first_block; b < last_block; ++b) {
    const size_t o = b * kLanes;
    const float* Mb = t.dense ? t.mixing_dense.data() + b * static_cast<size_t>(R) * kLanes : nullptr;
    for (int sh = 0; sh < count; ++sh) {
      const RetargetShape& job = shapes[sh];
      // Triangle weights.
      for (int m = 0; m < P; ++m) w[m] = V{};
      if (Mb) {
        for (int r = 0; r < R; ++r) {
          const V mr = simd::load(Mb + static_cast<size_t>(r) * kLanes);
          const V* Wr = job.Wb + r * P;
          for (int m = 0; m < P; ++m) w[m] += mr * Wr[m];
        }
      } else {
        for (int l = 0; l < kLanes; ++l) {
          const size_t i = o + static_cast<size_t>(l);
          if (i >= t.triangles) break;
          for (int32_t e = t.mixing_start[i]; e < t.mixing_start[i + 1]; ++e) {
            const float v = t.mixing_value[static_cast<size_t>(e)];
            const V* Wr = job.Wb + t.mixing_region[static_cast<size_t>(e)] * P;
            for (int m = 0; m < P; ++m) w[m][l] += v * Wr[m][0];
          }
        }
      }
      // Rot = prod of q_m^w_m in example order, L = sum of w_m log Y_m.
      V qw = simd::splat(1.0f), qx{}, qy{}, qz{}, L[6] = {};
      for (int m = 0; m < P; ++m) {
        const size_t at = static_cast<size_t>(m) * np + o;
        const V wm = w[m];
        V sn, cs;
        simd::sin_cos(wm * simd::load(&t.theta[at]), sn, cs);
        const V px = sn * simd::load(&t.axis[0][at]), py = sn * simd::load(&t.axis[1][at]),
                pz = sn * simd::load(&t.axis[2][at]);
        const V nw = qw * cs - qx * px - qy * py - qz * pz;
        const V nx = qw * px + qx * cs + qy * pz - qz * py;
        const V ny = qw * py - qx * pz + qy * cs + qz * px;
        const V nz = qw * pz + qx * py - qy * px + qz * cs;
        qw = nw, qx = nx, qy = ny, qz = nz;
        for (int e = 0; e < 6; ++e) L[e] += wm * simd::load(&t.log_sym[e][at]);
      }
      V E[6];
      sym_expm1(L, E);
      // R - I of the unit quaternion (a, v): 2 a [v]x + 2 [v]x^2.
      const V inv = 1.0f / simd::sqrt(qw * qw + qx * qx + qy * qy + qz * qz);
      const V a = qw * inv, x = qx * inv, y = qy * inv, z = qz * inv;
      const V Rm[9] = {-2.0f * (y * y + z * z), 2.0f * (x * y - a * z),  2.0f * (x * z + a * y),
                       2.0f * (x * y + a * z),  -2.0f * (x * x + z * z), 2.0f * (y * z - a * x),
                       2.0f * (x * z - a * y),  2.0f * (y * z + a * x),  -2.0f * (x * x + y * y)};
      const V Em[9] = {E[0], E[3], E[4], E[3], E[1], E[5], E[4], E[5], E[2]};
      // Blend - I = (R - I)(I + E) + E, E = exp(L) - I.
      V Bm[9];
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c)
          Bm[3 * r + c] = Rm[3 * r + c] + Em[3 * r + c] + Rm[3 * r] * Em[c] + Rm[3 * r + 1] * Em[3 + c] +
                          Rm[3 * r + 2] * Em[6 + c];
      const double *Dx = job.D, *Dy = job.D + n, *Dz = job.D + 2 * n;
      const int32_t *i0 = &t.v0[o], *i1 = &t.v1[o], *i2 = &t.v2[o];
      const V p0x = gather(Dx, i0), p0y = gather(Dy, i0), p0z = gather(Dz, i0);
      const V d1[3] = {gather(Dx, i1) - p0x, gather(Dy, i1) - p0y, gather(Dz, i1) - p0z};
      const V d2[3] = {gather(Dx, i2) - p0x, gather(Dy, i2) - p0y, gather(Dz, i2) - p0z};
      const V r11 = simd::load(&t.r11[o]), r12 = simd::load(&t.r12[o]), r22 = simd::load(&t.r22[o]);
      V j1[3], j2[3], h1[3], h2[3];
      for (int k = 0; k < 3; ++k) {
        j1[k] = r11 * d1[k] + r12 * d2[k];  // dJ g_1
        j2[k] = r12 * d1[k] + r22 * d2[k];  // dJ g_2
        h1[k] = simd::load(&t.g1[k][o]) + j1[k];
        h2[k] = simd::load(&t.g2[k][o]) + j2[k];
      }
      V u[9];
      for (int r = 0; r < 3; ++r) {
        const V u1 = Bm[3 * r] * h1[0] + Bm[3 * r + 1] * h1[1] + Bm[3 * r + 2] * h1[2] + j1[r];
        const V u2 = Bm[3 * r] * h2[0] + Bm[3 * r + 1] * h2[1] + Bm[3 * r + 2] * h2[2] + j2[r];
        u[3 + r] = u1, u[6 + r] = u2, u[r] = -(u1 + u2);
      }
      float* U = job.U + o * 9;
      for (int l = 0; l < kLanes; ++l)
        for (int e = 0; e < 9; ++e) U[l * 9 + e] = u[e][l];
      float* wo = job.w + o * static_cast<size_t>(P);
      for (int l = 0; l < kLanes; ++l)
        for (int m = 0; m < P; ++m) wo[l * P + m] = w[m][l];
    }
  }
}

// The kernel for any example count, compiled once per instruction set.
KEYSMITH_SIMD_CLONES
void retarget_corner_terms(const RetargetStatic& t, const RetargetShape* shapes, int count, size_t first_block,
                           size_t last_block) {
  switch (t.examples) {
    case 1: return retarget_blocks<1>(t, shapes, count, first_block, last_block);
    case 2: return retarget_blocks<2>(t, shapes, count, first_block, last_block);
    case 3: return retarget_blocks<3>(t, shapes, count, first_block, last_block);
    case 4: return retarget_blocks<4>(t, shapes, count, first_block, last_block);
    case 5: return retarget_blocks<5>(t, shapes, count, first_block, last_block);
    case 6: return retarget_blocks<6>(t, shapes, count, first_block, last_block);
    case 7: return retarget_blocks<7>(t, shapes, count, first_block, last_block);
    case 8: return retarget_blocks<8>(t, shapes, count, first_block, last_block);
    default: return retarget_blocks<0>(t, shapes, count, first_block, last_block);
  }
}

class FastRetargetChain final : public RetargetChain {
 public:
  explicit FastRetargetChain(const RetargetChainData& data) : t_(retarget_static(data)) {}

  void rhs(const std::vector<Eigen::MatrixXd>& D, const std::vector<Eigen::MatrixXd>& W,
           std::vector<Eigen::MatrixXd>& rhs, std::vector<Eigen::MatrixXd>& vertex_weights) override {
    const size_t count = D.size(), P = static_cast<size_t>(t_.examples), R = static_cast<size_t>(t_.regions);
    rhs.resize(count);
    vertex_weights.resize(count);
    // Groups of shapes per task: the block loop reads each block's static
    // data once per group.
    const size_t groups = (count + kShapesPerGroup - 1) / kShapesPerGroup;
    parallel_for(
        static_cast<long>(groups),
        [&](long g) {
          const size_t first = static_cast<size_t>(g) * kShapesPerGroup, last = std::min(count, first + kShapesPerGroup);
          // Per-thread scratch, reused from call to call (the pool's threads
          // persist): fully overwritten, so never cleared.
          thread_local std::vector<std::vector<V>> Wb;
          thread_local std::vector<std::vector<float>> U, w;
          Wb.resize(kShapesPerGroup), U.resize(kShapesPerGroup), w.resize(kShapesPerGroup);
          for (size_t k = 0; k < last - first; ++k) {
            if (Wb[k].size() < R * P) Wb[k].resize(R * P);
            grow(U[k], t_.padded() * 9);
            grow(w[k], t_.padded() * P);
          }
          std::vector<RetargetShape> jobs;
          for (size_t k = first; k < last; ++k) {
            for (size_t r = 0; r < R; ++r)
              for (size_t m = 0; m < P; ++m)
                Wb[k - first][r * P + m] =
                    simd::splat(static_cast<float>(W[k](static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(m))));
            jobs.push_back({D[k].data(), Wb[k - first].data(), U[k - first].data(), w[k - first].data()});
          }
          retarget_corner_terms(t_, jobs.data(), static_cast<int>(jobs.size()), 0, blocks_of(t_.triangles));
          for (size_t k = first; k < last; ++k) {
            rhs[k].resize(static_cast<Eigen::Index>(t_.vertices), 3);
            gather_corner_terms(t_.row_start, t_.row_entry, U[k - first].data(), 0, t_.vertices, t_.vertices,
                                rhs[k].data());
            vertex_mean_weights(w[k - first], vertex_weights[k]);
          }
        },
        1);
  }

 private:
  static constexpr size_t kShapesPerGroup = 4;

  // Each vertex's mean of its triangles' weights (#V x P).
  void vertex_mean_weights(const std::vector<float>& w, Eigen::MatrixXd& Wv) const {
    const size_t P = static_cast<size_t>(t_.examples);
    Wv.resize(static_cast<Eigen::Index>(t_.vertices), static_cast<Eigen::Index>(P));
    std::vector<float> sum(P);
    for (size_t v = 0; v < t_.vertices; ++v) {
      std::fill(sum.begin(), sum.end(), 0.0f);
      for (int32_t e = t_.vertex_start[v]; e < t_.vertex_start[v + 1]; ++e) {
        const float* wt = w.data() + static_cast<size_t>(t_.vertex_triangle[static_cast<size_t>(e)]) * P;
        for (size_t m = 0; m < P; ++m) sum[m] += wt[m];
      }
      for (size_t m = 0; m < P; ++m)
        Wv(static_cast<Eigen::Index>(v), static_cast<Eigen::Index>(m)) = sum[m] * t_.inverse_degree[v];
    }
  }

  RetargetStatic t_;
};

// ---------------------------------------------------------------- backend

class FastCpuBackend final : public KernelBackend {
 public:
  FastCpuBackend() : reference_(make_reference_backend()) {}

  std::string name() const override {
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
    return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") ? "cpu (float32, AVX2)"
                                                                              : "cpu (float32, SSE2)";
#else
    return "cpu (float32)";
#endif
  }

  // The single kernels run only at a job's set-up: the double reference's.
  std::vector<Eigen::MatrixXd> deformation_gradients(const RestFrames& rest,
                                                     const std::vector<Eigen::MatrixXd>& shapes) override {
    return reference_->deformation_gradients(rest, shapes);
  }
  std::vector<Eigen::MatrixXd> gradient_rhs(const RestFrames& target, const TrianglePairs& pairs,
                                            const std::vector<Eigen::MatrixXd>& gradients) override {
    return reference_->gradient_rhs(target, pairs, gradients);
  }
  MappingDecomposition decompose_mappings(const std::vector<Eigen::MatrixXd>& S,
                                          const std::vector<Eigen::MatrixXd>& T) override {
    return reference_->decompose_mappings(S, T);
  }
  std::vector<RegionSums> region_sums(const RegionVertices& regions,
                                      const std::vector<Eigen::MatrixXd>& example_displacements,
                                      const std::vector<Eigen::MatrixXd>& displacements) override {
    return reference_->region_sums(regions, example_displacements, displacements);
  }
  std::vector<Eigen::MatrixXd> blend_gradients(const MappingDecomposition& maps,
                                               const std::vector<Eigen::MatrixXd>& weights,
                                               const std::vector<Eigen::MatrixXd>& J) override {
    return reference_->blend_gradients(maps, weights, J);
  }

  std::unique_ptr<TransferChain> transfer_chain(const TransferChainData& data) override {
    return std::make_unique<FastTransferChain>(data);
  }
  std::unique_ptr<RetargetChain> retarget_chain(const RetargetChainData& data) override {
    return std::make_unique<FastRetargetChain>(data);
  }

 private:
  std::unique_ptr<KernelBackend> reference_;
};

}  // namespace

std::unique_ptr<KernelBackend> make_fast_cpu_backend() { return std::make_unique<FastCpuBackend>(); }

}  // namespace keysmith
