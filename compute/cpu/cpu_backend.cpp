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
// correction, not to the identity. tests/compute/test_cpu_backend.cpp holds
// the tolerances against the double chains.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

#include "compute/chains.h"
#include "compute/cpu/decompose_each.h"
#include "compute/cpu/simd.h"
#include "compute/kernels.h"
#include "compute/math/parallel_for.h"
#include "compute/math/triangle_math.h"
#include "compute/math/vertex_share.h"

namespace keysmith {
namespace {

using simd::kLanes;

// Examples the fused retarget kernel blends at most (its per-example weights
// live in registers and on the stack); a larger training set runs the
// reference's composed chain instead.
constexpr int kMaxExamples = 64;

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

// ---------------------------------------------------------------- gradients

// A mesh's rest frames in float, blocked by kLanes (all lanes of a block
// adjacent): per triangle the rest edges e1 e2, their cross product c, |c|,
// sqrt|c| and the inverse frame V^-1 (row-major; zero on a degenerate rest
// triangle, which so has no gradient). What a gradient's change needs: the
// transfer's, and the retarget's for its pose-space weights.
struct FrameStatic {
  std::vector<float> e1[3], e2[3], c[3], c_norm, c_sqrt, Vinv[9];
};

FrameStatic frame_static(const RestFrames& rest, const Eigen::MatrixXd& X0, size_t padded) {
  FrameStatic f;
  for (int a = 0; a < 3; ++a) f.e1[a].assign(padded, 0), f.e2[a].assign(padded, 0), f.c[a].assign(padded, 0);
  f.c_norm.assign(padded, 1), f.c_sqrt.assign(padded, 1);
  for (auto& v : f.Vinv) v.assign(padded, 0);
  for (Eigen::Index j = 0; j < rest.F.rows(); ++j) {
    const auto i = static_cast<size_t>(j);
    const Eigen::Vector3d p0 = X0.row(rest.F(j, 0)), e1 = X0.row(rest.F(j, 1)).transpose() - p0,
                          e2 = X0.row(rest.F(j, 2)).transpose() - p0, c = e1.cross(e2);
    for (int a = 0; a < 3; ++a)
      f.e1[a][i] = static_cast<float>(e1(a)), f.e2[a][i] = static_cast<float>(e2(a)),
      f.c[a][i] = static_cast<float>(c(a));
    if (rest.valid[i]) {
      f.c_norm[i] = static_cast<float>(c.norm());
      f.c_sqrt[i] = static_cast<float>(std::sqrt(c.norm()));
      for (int e = 0; e < 9; ++e) f.Vinv[e][i] = static_cast<float>(rest.Vinv(j, e));
    }
  }
  return f;
}

// J - I of the triangles of the block at o whose edges change by a1 = de1 and
// a2 = de2: [de1, de2, dn] V^-1 (row-major into out), with dn the change of
// Sumner's normal column computed from the change of the cross product, so
// it is exact zero for an undeformed triangle and accurate for a small
// change. A deformed triangle that collapses (docs/method.md §0) has a zero
// normal column: dn = -n.
KEYSMITH_INLINE void gradient_change(const FrameStatic& f, size_t o, const V a1[3], const V a2[3], V out[9]) {
  const float ratio = static_cast<float>(tri::kDegenerateRatio);
  const V a1x = a1[0], a1y = a1[1], a1z = a1[2], a2x = a2[0], a2y = a2[1], a2z = a2[2];
  const V e1x = simd::load(&f.e1[0][o]), e1y = simd::load(&f.e1[1][o]), e1z = simd::load(&f.e1[2][o]);
  const V e2x = simd::load(&f.e2[0][o]), e2y = simd::load(&f.e2[1][o]), e2z = simd::load(&f.e2[2][o]);
  const V cx = simd::load(&f.c[0][o]), cy = simd::load(&f.c[1][o]), cz = simd::load(&f.c[2][o]);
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
  const V s = simd::load(&f.c_sqrt[o]), cn = simd::load(&f.c_norm[o]);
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
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      out[3 * r + c] = cols[r][0] * simd::load(&f.Vinv[c][o]) + cols[r][1] * simd::load(&f.Vinv[3 + c][o]) +
                       cols[r][2] * simd::load(&f.Vinv[6 + c][o]);
}

// ---------------------------------------------------------------- transfer

// What the transfer chain keeps of a job, in float, blocked by kLanes.
struct TransferStatic {
  size_t source_triangles = 0, rows = 0, target_vertices = 0;
  // Per source triangle: vertices and rest frames.
  std::vector<int32_t> s0, s1, s2;
  FrameStatic frames;
  // Per energy row: its source triangle and the gradient-operator vectors of
  // its target triangle's corners 1 and 2 (corner 0 is minus their sum).
  std::vector<int32_t> row_source, row_t0, row_t1, row_t2;  // and its target triangle's vertices
  std::vector<float> g1[3], g2[3];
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
  for (size_t j = 0; j < t.source_triangles; ++j) {
    const auto J = static_cast<Eigen::Index>(j);
    t.s0[j] = src.F(J, 0), t.s1[j] = src.F(J, 1), t.s2[j] = src.F(J, 2);
  }
  t.frames = frame_static(src, S0, ns);
  t.row_source.assign(nr, 0), t.row_t0.assign(nr, 0), t.row_t1.assign(nr, 0), t.row_t2.assign(nr, 0);
  for (int a = 0; a < 3; ++a) t.g1[a].assign(nr, 0), t.g2[a].assign(nr, 0);
  for (size_t p = 0; p < t.rows; ++p) {
    const auto P = static_cast<Eigen::Index>(p);
    t.row_source[p] = rows.source(P);
    const Eigen::Index i = rows.target(P);
    t.row_t0[p] = data.target->F(i, 0), t.row_t1[p] = data.target->F(i, 1), t.row_t2[p] = data.target->F(i, 2);
    tri::Vec3 g[3];
    tri::gradient_operator(tri::unpack(data.target->Vinv.row(rows.target(P))), g[0], g[1], g[2]);
    for (int a = 0; a < 3; ++a) t.g1[a][p] = static_cast<float>(g[1](a)), t.g2[a][p] = static_cast<float>(g[2](a));
  }
  return t;
}

// Q - I of source triangles [block * kLanes, ...) for the displacement D
// (#V x 3 column-major doubles, `n` rows), as gradient_change gives it.
KEYSMITH_SIMD_CLONES
void transfer_gradient_changes(const TransferStatic& t, const double* D, size_t n, size_t first_block,
                               size_t last_block, float* dQ) {
  const double *Dx = D, *Dy = D + n, *Dz = D + 2 * n;
  for (size_t b = first_block; b < last_block; ++b) {
    const size_t o = b * kLanes;
    const int32_t *i0 = &t.s0[o], *i1 = &t.s1[o], *i2 = &t.s2[o];
    const V p0x = gather(Dx, i0), p0y = gather(Dy, i0), p0z = gather(Dz, i0);
    const V a1[3] = {gather(Dx, i1) - p0x, gather(Dy, i1) - p0y, gather(Dz, i1) - p0z};  // de1
    const V a2[3] = {gather(Dx, i2) - p0x, gather(Dy, i2) - p0y, gather(Dz, i2) - p0z};  // de2
    V out[9];
    gradient_change(t.frames, o, a1, a2, out);
    for (int e = 0; e < 9; ++e)
      simd::store(&dQ[(static_cast<size_t>(e) * (last_block - first_block) + (b - first_block)) * kLanes], out[e]);
  }
}

// The rows' corner contributions (Q - I) g_c, added to their target
// triangle's vertices in `rhs` (#V x 3 row-major floats, zero on entry), rows
// in increasing order, so the sums are deterministic. `dQ` holds 9 planes of
// source triangles (plane e at e * source_lanes), as
// transfer_gradient_changes writes them.
KEYSMITH_SIMD_CLONES
void transfer_corner_terms(const TransferStatic& t, const float* dQ, size_t source_lanes, size_t first_block,
                           size_t last_block, float* rhs) {
  for (size_t b = first_block; b < last_block; ++b) {
    const size_t o = b * kLanes;
    V q[9];
    for (int e = 0; e < 9; ++e)
      for (int l = 0; l < kLanes; ++l)
        q[e][l] = dQ[static_cast<size_t>(e) * source_lanes + static_cast<size_t>(t.row_source[o + l])];
    V u[9];
    for (int r = 0; r < 3; ++r) {
      const V u1 = q[3 * r] * simd::load(&t.g1[0][o]) + q[3 * r + 1] * simd::load(&t.g1[1][o]) +
                   q[3 * r + 2] * simd::load(&t.g1[2][o]);
      const V u2 = q[3 * r] * simd::load(&t.g2[0][o]) + q[3 * r + 1] * simd::load(&t.g2[1][o]) +
                   q[3 * r + 2] * simd::load(&t.g2[2][o]);
      u[3 + r] = u1, u[6 + r] = u2, u[r] = -(u1 + u2);
    }
    const int live = static_cast<int>(std::min<size_t>(kLanes, t.rows - o));
    for (int l = 0; l < live; ++l) {
      const int32_t corner[3] = {t.row_t0[o + l], t.row_t1[o + l], t.row_t2[o + l]};
      for (int c = 0; c < 3; ++c) {
        float* r = rhs + 3 * static_cast<size_t>(corner[c]);
        r[0] += u[3 * c][l], r[1] += u[3 * c + 1][l], r[2] += u[3 * c + 2][l];
      }
    }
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
          thread_local std::vector<float> dQ, sum;
          grow(dQ, source_blocks * kLanes * 9);
          sum.assign(t_.target_vertices * 3, 0.0f);
          transfer_gradient_changes(t_, D[k].data(), static_cast<size_t>(D[k].rows()), 0, source_blocks, dQ.data());
          transfer_corner_terms(t_, dQ.data(), source_blocks * kLanes, 0, row_blocks, sum.data());
          Eigen::MatrixXd& b = rhs[k];
          b.resize(static_cast<Eigen::Index>(t_.target_vertices), 3);
          for (size_t v = 0; v < t_.target_vertices; ++v)
            for (int a = 0; a < 3; ++a) b(static_cast<Eigen::Index>(v), a) = sum[3 * v + static_cast<size_t>(a)];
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
  // The vertices' mean of their triangles' mixing rows (vertex_triangle_share
  // times mixing, #V x #regions), laid out as the mixing: dense blocks
  // [block][region][lane] or per vertex rows. Each vertex's mean weight is
  // then one product with W.
  std::vector<float> vertex_mixing_dense;
  std::vector<int32_t> vertex_mixing_start, vertex_mixing_region;
  std::vector<float> vertex_mixing_value;
  // The pose-space weights (compute/pose_space.h), when the chain has a
  // model: the target's rest frames (gradient_change), each triangle's share
  // s_i = pose_share * evidence (0 where the reference skips it), and per
  // example m the 9 planes of (S_m - I) / h at (9 m + a) * padded + i; with
  // J - I scaled by 1/h too, the kernel's exponents are the squared distances
  // themselves. And each vertex's 1 / (its triangle corners): a shape with
  // pose-space weights sums its vertices' mean weights from its triangles'.
  bool pose = false;
  FrameStatic frames;
  std::vector<float> pose_share, pose_gradients;
  std::vector<double> inverse_degree;
  float inverse_width = 0;
  size_t vertex_padded() const { return blocks_of(vertices) * kLanes; }
  size_t padded() const { return blocks_of(triangles) * kLanes; }
};

void pose_space_static(const RetargetChainData& data, RetargetStatic& t) {
  const PoseSpaceModel& model = *data.pose;
  const size_t np = t.padded(), P = static_cast<size_t>(t.examples);
  t.pose = true;
  t.frames = frame_static(*data.target, *data.target_positions, np);
  t.inverse_width = static_cast<float>(1.0 / model.width);
  t.pose_share.assign(np, 0);
  t.pose_gradients.assign(9 * P * np, 0);
  parallel_for(static_cast<long>(t.triangles), [&](long li) {
    const auto i = static_cast<size_t>(li);
    if (!(model.evidence(li) >= kNoPoseSpaceEvidence)) return;
    t.pose_share[i] = static_cast<float>(data.pose_share * model.evidence(li));
    for (size_t m = 0; m < P; ++m)
      for (size_t a = 0; a < 9; ++a)
        t.pose_gradients[(9 * m + a) * np + i] = static_cast<float>(
            (model.gradients(li, static_cast<Eigen::Index>(9 * m + a)) - (a % 4 == 0 ? 1.0 : 0.0)) / model.width);
  });
}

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
  // Each triangle writes only its own slots: in parallel, the same bytes.
  parallel_for(static_cast<long>(t.triangles), [&](long li) {
    const auto i = static_cast<size_t>(li);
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
  });
  // Dense mixing pays when most rows touch many regions (soft borders).
  const size_t R = static_cast<size_t>(t.regions);
  t.dense = R > 0 && M.nonZeros() * 4 > static_cast<Eigen::Index>(t.triangles * R);
  if (t.dense) {
    t.mixing_dense.assign(np * R, 0);
    parallel_for(static_cast<long>(M.outerSize()), [&](long i) {
      for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(M, i); it; ++it)
        t.mixing_dense[(static_cast<size_t>(i) / kLanes) * R * kLanes + static_cast<size_t>(it.col()) * kLanes +
                       static_cast<size_t>(i) % kLanes] = static_cast<float>(it.value());
    });
  } else {
    t.mixing_start.assign(1, 0);
    for (Eigen::Index i = 0; i < M.outerSize(); ++i) {
      for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(M, i); it; ++it)
        t.mixing_region.push_back(static_cast<int32_t>(it.col())),
            t.mixing_value.push_back(static_cast<float>(it.value()));
      t.mixing_start.push_back(static_cast<int32_t>(t.mixing_region.size()));
    }
  }
  // share * mixing: each vertex's mean over its triangles.
  std::vector<int32_t> degree(t.vertices, 0);
  for (size_t i = 0; i < t.triangles; ++i)
    ++degree[static_cast<size_t>(t.v0[i])], ++degree[static_cast<size_t>(t.v1[i])],
        ++degree[static_cast<size_t>(t.v2[i])];
  if (data.pose && data.pose_share > 0) {
    pose_space_static(data, t);
    t.inverse_degree.assign(t.vertices, 0.0);
    for (size_t v = 0; v < t.vertices; ++v) t.inverse_degree[v] = degree[v] > 0 ? 1.0 / degree[v] : 0.0;
  }
  if (t.dense) {
    // Summed straight into the dense blocks, in double, then rounded.
    std::vector<double> sum(t.vertex_padded() * R, 0.0);
    for (Eigen::Index i = 0; i < M.outerSize(); ++i)
      for (int32_t v : {t.v0[static_cast<size_t>(i)], t.v1[static_cast<size_t>(i)], t.v2[static_cast<size_t>(i)]}) {
        const double share = 1.0 / degree[static_cast<size_t>(v)];
        double* row = &sum[(static_cast<size_t>(v) / kLanes) * R * kLanes + static_cast<size_t>(v) % kLanes];
        for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(M, i); it; ++it)
          row[static_cast<size_t>(it.col()) * kLanes] += share * it.value();
      }
    t.vertex_mixing_dense.assign(sum.begin(), sum.end());
  } else {
    const Eigen::SparseMatrix<double, Eigen::RowMajor> VM =
        vertex_triangle_share(rest.F, static_cast<Eigen::Index>(t.vertices)) * M;
    t.vertex_mixing_start.assign(1, 0);
    for (Eigen::Index v = 0; v < VM.outerSize(); ++v) {
      for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(VM, v); it; ++it)
        t.vertex_mixing_region.push_back(static_cast<int32_t>(it.col())),
            t.vertex_mixing_value.push_back(static_cast<float>(it.value()));
      t.vertex_mixing_start.push_back(static_cast<int32_t>(t.vertex_mixing_region.size()));
    }
  }
  return t;
}

// One shape of a retarget chain call: its displacement (#V x 3 column-major
// doubles), its region weights broadcast to lanes (Wb[r * P + m]), and where
// its corner terms and triangle weights are summed per vertex. Triangles add
// in increasing order, one thread per shape, so the sums are deterministic.
struct RetargetShape {
  const double* D;
  const float* Wb;  // kLanes copies of each W(r, m), at (r * P + m) * kLanes
  float* rhs;       // #V x 3 row-major, zero on entry: the gathered corner terms
  double* Wv;       // #V x P column-major: each vertex's mean of its triangles' weights
  bool pose;        // whether the pose-space weights are mixed in (Wv then zero on entry)
};

// One block's rows [o, o + live) of a mixing matrix times a shape's region
// weights (Wb: W(r, m) broadcast to lanes at (r * P + m) * kLanes), into w[m]
// lane by lane: from the dense block Mb (R x kLanes) when there is one, else
// from the rows of the sparse form (start, region, value). The triangle and
// the vertex weights are both this.
KEYSMITH_INLINE void mixed_weights(const float* Mb, const int32_t* start, const int32_t* region, const float* value,
                                   size_t o, int live, const float* Wb, int R, int P, V* w) {
  for (int m = 0; m < P; ++m) w[m] = V{};
  if (Mb) {
    for (int r = 0; r < R; ++r) {
      const V mr = simd::load(Mb + static_cast<size_t>(r) * kLanes);
      const float* Wr = Wb + static_cast<size_t>(r * P) * kLanes;
      for (int m = 0; m < P; ++m) w[m] += mr * simd::load(Wr + static_cast<size_t>(m) * kLanes);
    }
    return;
  }
  for (int l = 0; l < live; ++l)
    for (int32_t e = start[o + static_cast<size_t>(l)]; e < start[o + static_cast<size_t>(l) + 1]; ++e) {
      const float v = value[static_cast<size_t>(e)];
      const float* Wr = Wb + static_cast<size_t>(region[static_cast<size_t>(e)] * P) * kLanes;
      for (int m = 0; m < P; ++m) w[m][l] += v * Wr[static_cast<size_t>(m) * kLanes];
    }
}

// The pose-space mix of a block's triangle weights w, in float, for edge
// changes a1 = de1, a2 = de2 (mix_pose_space_row of compute/pose_space.h):
// w_m += s (k_m / (k_0 + sum k) - w_m), the exponentials relative to the
// nearest. A block whose triangles all have share 0 is left alone.
template <int kP>
KEYSMITH_INLINE void mix_pose_space(const RetargetStatic& t, size_t o, const V a1[3], const V a2[3], int P, V* w) {
  const V share = simd::load(&t.pose_share[o]);
  if (!(simd::max_lane(share) > 0)) return;
  const size_t np = t.padded();
  V dJ[9], d0{};
  gradient_change(t.frames, o, a1, a2, dJ);
  for (int a = 0; a < 9; ++a) dJ[a] *= t.inverse_width, d0 += dJ[a] * dJ[a];
  V d[kP > 0 ? kP : kMaxExamples];
  V nearest = d0;
  for (int m = 0; m < P; ++m) {
    d[m] = V{};
    const float* S = &t.pose_gradients[static_cast<size_t>(9 * m) * np + o];
    for (int a = 0; a < 9; ++a) {
      const V e = dJ[a] - simd::load(S + static_cast<size_t>(a) * np);
      d[m] += e * e;
    }
    nearest = d[m] < nearest ? d[m] : nearest;
  }
  V sum = simd::exp_nonpositive(nearest - d0);
  for (int m = 0; m < P; ++m) sum += (d[m] = simd::exp_nonpositive(nearest - d[m]));
  const V inv_sum = 1.0f / sum;
  for (int m = 0; m < P; ++m) w[m] += share * (d[m] * inv_sum - w[m]);
}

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
  V w[kP > 0 ? kP : kMaxExamples];
  for (size_t b = first_block; b < last_block; ++b) {
    const size_t o = b * kLanes;
    const float* Mb = t.dense ? t.mixing_dense.data() + b * static_cast<size_t>(R) * kLanes : nullptr;
    for (int sh = 0; sh < count; ++sh) {
      const RetargetShape& job = shapes[sh];
      const int live = static_cast<int>(std::min<size_t>(kLanes, t.triangles - o));
      const double *Dx = job.D, *Dy = job.D + n, *Dz = job.D + 2 * n;
      const int32_t *i0 = &t.v0[o], *i1 = &t.v1[o], *i2 = &t.v2[o];
      const V p0x = gather(Dx, i0), p0y = gather(Dy, i0), p0z = gather(Dz, i0);
      const V d1[3] = {gather(Dx, i1) - p0x, gather(Dy, i1) - p0y, gather(Dz, i1) - p0z};
      const V d2[3] = {gather(Dx, i2) - p0x, gather(Dy, i2) - p0y, gather(Dz, i2) - p0z};
      // Triangle weights, and with pose-space weights their vertex means.
      mixed_weights(Mb, t.mixing_start.data(), t.mixing_region.data(), t.mixing_value.data(), o, live, job.Wb, R, P, w);
      if (job.pose) {
        mix_pose_space<kP>(t, o, d1, d2, P, w);
        for (int l = 0; l < live; ++l)
          for (const int32_t v : {i0[l], i1[l], i2[l]}) {
            const double share = t.inverse_degree[static_cast<size_t>(v)];
            for (int m = 0; m < P; ++m) job.Wv[static_cast<size_t>(m) * n + static_cast<size_t>(v)] += share * w[m][l];
          }
      }
      // Rot = exp(sum of w_m log q_m), L = sum of w_m log Y_m: sums, so the
      // order of the examples does not matter. log q_m = h_m a_m.
      V vx{}, vy{}, vz{}, L[6] = {};
      for (int m = 0; m < P; ++m) {
        const size_t at = static_cast<size_t>(m) * np + o;
        const V wm = w[m];
        const V wh = wm * simd::load(&t.theta[at]);
        vx += wh * simd::load(&t.axis[0][at]), vy += wh * simd::load(&t.axis[1][at]);
        vz += wh * simd::load(&t.axis[2][at]);
        for (int e = 0; e < 6; ++e) L[e] += wm * simd::load(&t.log_sym[e][at]);
      }
      // exp(v) = (cos |v|, sin |v| v / |v|); below 1e-6 the first-order (1, v),
      // normalised below, equals it to float rounding.
      const V s = simd::sqrt(vx * vx + vy * vy + vz * vz);
      V sn, cs;
      simd::sin_cos(s, sn, cs);
      const auto rotates = s > 1e-6f;
      const V scale = rotates ? sn / (rotates ? s : simd::splat(1.0f)) : simd::splat(1.0f);
      const V qw = rotates ? cs : simd::splat(1.0f), qx = scale * vx, qy = scale * vy, qz = scale * vz;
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
          Bm[3 * r + c] =
              Rm[3 * r + c] + Em[3 * r + c] + Rm[3 * r] * Em[c] + Rm[3 * r + 1] * Em[3 + c] + Rm[3 * r + 2] * Em[6 + c];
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
      for (int l = 0; l < live; ++l) {
        const int32_t corner[3] = {i0[l], i1[l], i2[l]};
        for (int c = 0; c < 3; ++c) {
          float* r = job.rhs + 3 * static_cast<size_t>(corner[c]);
          r[0] += u[3 * c][l], r[1] += u[3 * c + 1][l], r[2] += u[3 * c + 2][l];
        }
      }
    }
  }
}

// Each vertex's mean weight, (share * mixing) * W, for blocks of vertices.
template <int kP>
KEYSMITH_INLINE void vertex_weight_blocks(const RetargetStatic& t, const RetargetShape* shapes, int count) {
  const int P = kP > 0 ? kP : t.examples, R = t.regions;
  const size_t n = t.vertices;
  V w[kP > 0 ? kP : kMaxExamples];
  for (size_t b = 0; b < blocks_of(n); ++b) {
    const size_t o = b * kLanes;
    const int live = static_cast<int>(std::min<size_t>(kLanes, n - o));
    const float* Mb = t.dense ? t.vertex_mixing_dense.data() + b * static_cast<size_t>(R) * kLanes : nullptr;
    for (int sh = 0; sh < count; ++sh) {
      const RetargetShape& job = shapes[sh];
      if (job.pose) continue;  // summed from its triangles' weights (retarget_blocks)
      mixed_weights(Mb, t.vertex_mixing_start.data(), t.vertex_mixing_region.data(), t.vertex_mixing_value.data(), o,
                    live, job.Wb, R, P, w);
      for (int m = 0; m < P; ++m)
        for (int l = 0; l < live; ++l) job.Wv[static_cast<size_t>(m) * n + o + static_cast<size_t>(l)] = w[m][l];
    }
  }
}

KEYSMITH_SIMD_CLONES
void vertex_mean_weights(const RetargetStatic& t, const RetargetShape* shapes, int count) {
  switch (t.examples) {
    case 1: return vertex_weight_blocks<1>(t, shapes, count);
    case 2: return vertex_weight_blocks<2>(t, shapes, count);
    case 3: return vertex_weight_blocks<3>(t, shapes, count);
    case 4: return vertex_weight_blocks<4>(t, shapes, count);
    case 5: return vertex_weight_blocks<5>(t, shapes, count);
    case 6: return vertex_weight_blocks<6>(t, shapes, count);
    case 7: return vertex_weight_blocks<7>(t, shapes, count);
    case 8: return vertex_weight_blocks<8>(t, shapes, count);
    default: return vertex_weight_blocks<0>(t, shapes, count);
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
           const std::vector<uint8_t>& pose_space, std::vector<Eigen::MatrixXd>& rhs,
           std::vector<Eigen::MatrixXd>& vertex_weights) override {
    const size_t count = D.size(), P = static_cast<size_t>(t_.examples), R = static_cast<size_t>(t_.regions);
    rhs.resize(count);
    vertex_weights.resize(count);
    // Groups of shapes per task: the block loop reads each block's static
    // data once per group; smaller groups when threads would otherwise idle.
    const size_t threads = static_cast<size_t>(ThreadPool::instance().threads());
    const size_t per_group = std::clamp<size_t>((count + threads - 1) / threads, 1, kShapesPerGroup);
    const size_t groups = (count + per_group - 1) / per_group;
    parallel_for(
        static_cast<long>(groups),
        [&](long g) {
          const size_t first = static_cast<size_t>(g) * per_group, last = std::min(count, first + per_group);
          // Per-thread scratch, reused from call to call (the pool's threads
          // persist).
          thread_local std::vector<std::vector<float>> Wb;
          thread_local std::vector<std::vector<float>> sums;
          Wb.resize(kShapesPerGroup), sums.resize(kShapesPerGroup);
          std::vector<RetargetShape> jobs;
          for (size_t k = first; k < last; ++k) {
            std::vector<float>& Wk = Wb[k - first];
            grow(Wk, R * P * kLanes);
            for (size_t r = 0; r < R; ++r)
              for (size_t m = 0; m < P; ++m)
                std::fill_n(Wk.begin() + static_cast<long>((r * P + m) * kLanes), kLanes,
                            static_cast<float>(W[k](static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(m))));
            sums[k - first].assign(t_.vertices * 3, 0.0f);
            const bool pose = uses_pose_space(t_.pose, pose_space, k);
            if (pose)
              vertex_weights[k].setZero(static_cast<Eigen::Index>(t_.vertices), static_cast<Eigen::Index>(P));
            else
              vertex_weights[k].resize(static_cast<Eigen::Index>(t_.vertices), static_cast<Eigen::Index>(P));
            jobs.push_back({D[k].data(), Wk.data(), sums[k - first].data(), vertex_weights[k].data(), pose});
          }
          retarget_corner_terms(t_, jobs.data(), static_cast<int>(jobs.size()), 0, blocks_of(t_.triangles));
          vertex_mean_weights(t_, jobs.data(), static_cast<int>(jobs.size()));
          for (size_t k = first; k < last; ++k) {
            const std::vector<float>& sum = sums[k - first];
            Eigen::MatrixXd& b = rhs[k];
            b.resize(static_cast<Eigen::Index>(t_.vertices), 3);
            for (size_t v = 0; v < t_.vertices; ++v)
              for (int a = 0; a < 3; ++a) b(static_cast<Eigen::Index>(v), a) = sum[3 * v + static_cast<size_t>(a)];
          }
        },
        1);
  }

 private:
  static constexpr size_t kShapesPerGroup = 4;

  RetargetStatic t_;
};

// ---------------------------------------------------------------- set-up

// The training decomposition in double, faster than the reference's SVD and
// eigen-solver calls by using what a 3x3 allows: the polar factor by Higham's
// scaled Newton iteration, R <- (g R + (g R)^-T) / 2 (quadratic convergence;
// a face's mappings are near rotations and need 4 to 6 steps), and log Y by
// cyclic Jacobi rotations (backward stable, also for the nearly equal
// eigenvalues of a mapping close to a uniform scale), kDoubleLanes triangles
// at a time: each lane iterates until its own test stops it, as one triangle
// alone would, and a stopped lane is carried unchanged. Agrees with the
// reference to about 1e-13 (tests/compute/test_cpu_backend.cpp); the chains
// round it to float anyway.
using simd::kDoubleLanes;
using simd::MD;
using simd::VD;

// One Jacobi rotation zeroing a_pq of a symmetric 3x3 in the lanes of `on`
// (Golub & Van Loan, Alg. 8.4.1, with the updates of Numerical Recipes
// §11.1); r is the third index, vp and vq the eigenvector columns. Other
// lanes get t = 0, the identity rotation, which leaves them bit for bit.
KEYSMITH_INLINE void jacobi_rotate(VD& app, VD& aqq, VD& apq, VD& arp, VD& arq, VD* vp, VD* vq, MD on) {
  const VD theta = (aqq - app) / (2.0 * (on ? apq : simd::splat(1.0)));
  const VD magnitude = theta < 0.0 ? -theta : theta;
  VD t = (theta >= 0.0 ? simd::splat(1.0) : simd::splat(-1.0)) / (magnitude + simd::sqrt(theta * theta + 1.0));
  t = on ? t : VD{};
  const VD c = 1.0 / simd::sqrt(t * t + 1.0), s = t * c;
  app -= t * apq;
  aqq += t * apq;
  apq = on ? VD{} : apq;
  const VD rp = arp, rq = arq;
  arp = c * rp - s * rq;
  arq = s * rp + c * rq;
  for (int k = 0; k < 3; ++k) {
    const VD up = vp[k], uq = vq[k];
    vp[k] = c * up - s * uq;
    vq[k] = s * up + c * uq;
  }
}

// The split of kDoubleLanes mappings, entries row-major per lane: a[3 r + c]
// holds A(r, c) of each lane. Writes R and log Y (packed as tri::Sym6) and
// clears ok where a mapping is not a proper rotation times a positive
// stretch.
KEYSMITH_SIMD_CLONES void polar_log_lanes(const double* a, double* R_out, double* log_out, long long* ok_out) {
  VD A[9], R[9];
  for (int e = 0; e < 9; ++e) A[e] = simd::load(a + e * kDoubleLanes);
  const VD det_A =
      A[0] * (A[4] * A[8] - A[5] * A[7]) - A[1] * (A[3] * A[8] - A[5] * A[6]) + A[2] * (A[3] * A[7] - A[4] * A[6]);
  MD finite = det_A > 0.0;
  for (int e = 0; e < 9; ++e) finite &= (A[e] - A[e]) == 0.0;  // false for inf and NaN
  MD ok = finite;
  for (int e = 0; e < 9; ++e) R[e] = A[e] = ok ? A[e] : simd::splat(e % 4 == 0 ? 1.0 : 0.0);

  MD active = ok;
  for (int step = 0; step < 30 && simd::any(active); ++step) {
    // R^-T = cofactors / det.
    VD C[9];
    for (int r = 0; r < 3; ++r) {
      const int p = 3 * ((r + 1) % 3), q = 3 * ((r + 2) % 3);
      C[3 * r + 0] = R[p + 1] * R[q + 2] - R[p + 2] * R[q + 1];
      C[3 * r + 1] = R[p + 2] * R[q + 0] - R[p + 0] * R[q + 2];
      C[3 * r + 2] = R[p + 0] * R[q + 1] - R[p + 1] * R[q + 0];
    }
    const VD det = R[0] * C[0] + R[1] * C[1] + R[2] * C[2];
    VD c2{}, r2{};
    for (int e = 0; e < 9; ++e) c2 += C[e] * C[e], r2 += R[e] * R[e];
    const VD g = simd::sqrt(simd::sqrt(c2 / (det * det * r2)));
    VD change{};
    for (int e = 0; e < 9; ++e) {
      const VD next = 0.5 * (g * R[e] + C[e] / (g * det));
      change += (next - R[e]) * (next - R[e]);
      R[e] = active ? next : R[e];
    }
    active &= ~(change <= 1e-30 * 3.0);
  }

  // Y = R^T A, symmetrised; Y = V diag(l) V^T by cyclic Jacobi on (xx, yy, zz, xy, xz, yz).
  VD Y[9];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) Y[3 * r + c] = R[r] * A[c] + R[3 + r] * A[3 + c] + R[6 + r] * A[6 + c];
  VD a00 = Y[0], a11 = Y[4], a22 = Y[8];
  VD a01 = 0.5 * (Y[1] + Y[3]), a02 = 0.5 * (Y[2] + Y[6]), a12 = 0.5 * (Y[5] + Y[7]);
  VD v0[3] = {simd::splat(1.0), VD{}, VD{}}, v1[3] = {VD{}, simd::splat(1.0), VD{}},
     v2[3] = {VD{}, VD{}, simd::splat(1.0)};
  const VD scale = a00 * a00 + a11 * a11 + a22 * a22;
  active = ok;
  for (int sweep = 0; sweep < 12; ++sweep) {
    active &= ~(a01 * a01 + a02 * a02 + a12 * a12 <= 1e-34 * scale);
    if (!simd::any(active)) break;
    jacobi_rotate(a00, a11, a01, a02, a12, v0, v1, active & (a01 != 0.0));  // (0,1), r = 2
    jacobi_rotate(a00, a22, a02, a01, a12, v0, v2, active & (a02 != 0.0));  // (0,2), r = 1
    jacobi_rotate(a11, a22, a12, a01, a02, v1, v2, active & (a12 != 0.0));  // (1,2), r = 0
  }
  ok &= (a00 > 0.0) & (a11 > 0.0) & (a22 > 0.0);
  VD l0, l1, l2;
  for (int l = 0; l < kDoubleLanes; ++l) {
    const bool use = ok[l] != 0;  // log of a non-positive eigenvalue: not wanted, not computed
    l0[l] = use ? __builtin_log(a00[l]) : 0.0;
    l1[l] = use ? __builtin_log(a11[l]) : 0.0;
    l2[l] = use ? __builtin_log(a22[l]) : 0.0;
  }
  // log Y = sum_k l_k v_k v_k^T, packed (xx, yy, zz, xy, xz, yz).
  constexpr int kRow[6] = {0, 1, 2, 0, 0, 1}, kCol[6] = {0, 1, 2, 1, 2, 2};
  for (int e = 0; e < 6; ++e) {
    const int i = kRow[e], j = kCol[e];
    const VD L = l0 * v0[i] * v0[j] + l1 * v1[i] * v1[j] + l2 * v2[i] * v2[j];
    ok &= (L - L) == 0.0;
    simd::store(log_out + e * kDoubleLanes, L);
  }
  for (int e = 0; e < 9; ++e) {
    ok &= (R[e] - R[e]) == 0.0;
    simd::store(R_out + e * kDoubleLanes, R[e]);
  }
  for (int l = 0; l < kDoubleLanes; ++l) ok_out[l] = ok[l];
}

// decompose_each's split for the fast backend: the block through the lanes.
void polar_log(SplitBlock<kDoubleLanes>& block) {
  double a[9 * kDoubleLanes], R[9 * kDoubleLanes], L[6 * kDoubleLanes];
  long long ok[kDoubleLanes];
  for (int l = 0; l < kDoubleLanes; ++l)
    for (int e = 0; e < 9; ++e) a[e * kDoubleLanes + l] = block.f[l](e / 3, e % 3);
  polar_log_lanes(a, R, L, ok);
  for (int l = 0; l < kDoubleLanes; ++l) {
    block.ok[l] = block.ok[l] && ok[l] != 0;
    if (!block.ok[l]) continue;
    tri::Mat3 Rl;
    for (int e = 0; e < 9; ++e) Rl(e / 3, e % 3) = R[e * kDoubleLanes + l];
    for (int e = 0; e < 6; ++e) block.log_Y[l](e) = L[e * kDoubleLanes + l];
    block.q[l] = tri::rotation_quaternion(Rl);
  }
}

// ---------------------------------------------------------------- backend

class CpuBackend final : public KernelBackend {
 public:
  CpuBackend() : reference_(make_reference_backend()) {}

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
    return decompose_each<kDoubleLanes>(S, T, polar_log);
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
    if (data.maps->examples() > kMaxExamples) return composed_retarget_chain(*reference_, data);
    return std::make_unique<FastRetargetChain>(data);
  }

 private:
  std::unique_ptr<KernelBackend> reference_;
};

}  // namespace

std::unique_ptr<KernelBackend> make_cpu_backend() { return std::make_unique<CpuBackend>(); }

}  // namespace keysmith
