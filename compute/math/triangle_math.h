// Per-triangle mathematics in double precision: the CPU reference that the
// GPU shaders (shaders/include/*.glsl) mirror. Each function is one equation of
// docs/method.md; the tests check their mathematical identities.
#pragma once

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <cmath>

namespace keysmith::tri {

using Mat3 = Eigen::Matrix3d;
using Vec3 = Eigen::Vector3d;
using Quat = Eigen::Quaterniond;

// A triangle whose doubled area is below this fraction of its squared edge
// lengths is degenerate: its frame [e1, e2, n] has no usable inverse. 1e-12 is
// far below any modelled triangle (a sliver 1e-6 as wide as it is long) and far
// above double rounding of the cross product.
inline constexpr double kDegenerateRatio = 1e-12;

// Sumner's frame of a triangle (docs/method.md §0): columns v2-v1, v3-v1 and the
// normal edge (v2-v1)x(v3-v1)/sqrt(|(v2-v1)x(v3-v1)|), which scales like the
// in-plane edges. `degenerate` is set when the triangle has (almost) no area; the
// normal column is then zero, so a collapsed deformed triangle gives a finite
// gradient with det 0 instead of NaN.
inline Mat3 triangle_frame(const Vec3& v1, const Vec3& v2, const Vec3& v3, bool* degenerate = nullptr) {
  const Vec3 e1 = v2 - v1, e2 = v3 - v1;
  const Vec3 c = e1.cross(e2);
  const double area2 = c.norm();
  const bool degen = !(area2 > kDegenerateRatio * (e1.squaredNorm() + e2.squaredNorm()));
  if (degenerate) *degenerate = degen;
  Mat3 frame;
  frame.col(0) = e1;
  frame.col(1) = e2;
  frame.col(2) = degen ? Vec3::Zero() : Vec3(c / std::sqrt(area2));
  return frame;
}

// Row-major 9-vector <-> 3x3 matrix: per-triangle matrices are stored as
// #F x 9 rows (compute/kernels.h), element (r, c) at 3r + c.
template <class Row>
inline Mat3 unpack(const Row& row) {
  Mat3 M;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) M(r, c) = row(3 * r + c);
  return M;
}
template <class Row>
inline void pack(const Mat3& M, Row&& row) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) row(3 * r + c) = M(r, c);
}

// Gradient-operator vectors of a rest triangle from its inverse frame: with r1,
// r2 the first two rows of V^-1, J = v1' g1^T + v2' g2^T + v3' g3^T for
// g1 = -(r1 + r2), g2 = r1, g3 = r2. This is Sumner's gradient with the free
// fourth vertex eliminated (the rows r1, r2 lie in the triangle's plane), so the
// normal equations have only #V unknowns and give the same minimiser.
inline void gradient_operator(const Mat3& Vinv, Vec3& g1, Vec3& g2, Vec3& g3) {
  g2 = Vinv.row(0).transpose();
  g3 = Vinv.row(1).transpose();
  g1 = -(g2 + g3);
}

// Polar decomposition A = R Y, R a rotation (det +1), Y symmetric positive
// definite (docs/method.md §4). Returns false when det A <= 0 (an inverted or
// collapsed mapping, which has no such decomposition); R, Y are then untouched.
inline bool polar_decomposition(const Mat3& A, Mat3& R, Mat3& Y) {
  if (!(A.determinant() > 0.0)) return false;
  Eigen::JacobiSVD<Mat3> svd(A, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Mat3& U = svd.matrixU();
  const Mat3& W = svd.matrixV();
  // det A > 0 makes det(U W^T) = +1, so no reflection fix-up is needed.
  R = U * W.transpose();
  Y = W * svd.singularValues().asDiagonal() * W.transpose();
  return true;
}

// Unit quaternion of a rotation, on the short arc (real part >= 0), so that
// its logarithm (half_rotation_vector) takes the smaller angle.
inline Quat rotation_quaternion(const Mat3& R) {
  Quat q(R);
  q.normalize();
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  return q;
}

// Half the rotation vector of a unit quaternion with q.w() >= 0: h a for
// q = (cos h, sin h a), the quaternion's logarithm. atan2(s, w) / s stays
// accurate as s -> 0 (it tends to 1 / w), so no switch to a first-order
// form is needed.
inline Vec3 half_rotation_vector(const Quat& q) {
  const double s = q.vec().norm();
  if (s == 0) return Vec3::Zero();
  return (std::atan2(s, q.w()) / s) * q.vec();
}

// The unit quaternion (cos |v|, sin |v| v / |v|) of half a rotation vector:
// the inverse of half_rotation_vector.
inline Quat quaternion_exp(const Vec3& v) {
  const double s = v.norm();
  if (s == 0) return Quat::Identity();
  Quat q;
  q.w() = std::cos(s);
  q.vec() = (std::sin(s) / s) * v;
  return q;
}

// Symmetric 3x3 stored as 6 numbers (xx, yy, zz, xy, xz, yz).
using Sym6 = Eigen::Matrix<double, 6, 1>;
inline Sym6 sym_pack(const Mat3& S) {
  Sym6 s;
  s << S(0, 0), S(1, 1), S(2, 2), S(0, 1), S(0, 2), S(1, 2);
  return s;
}
inline Mat3 sym_unpack(const Sym6& s) {
  Mat3 S;
  S << s(0), s(3), s(4), s(3), s(1), s(5), s(4), s(5), s(2);
  return S;
}

// Matrix logarithm and exponential of a symmetric matrix through its
// eigen-decomposition. log needs positive eigenvalues (Y from the polar
// decomposition of a det > 0 mapping has them).
inline Mat3 sym_log(const Mat3& Y) {
  Eigen::SelfAdjointEigenSolver<Mat3> es(Y);
  const Vec3 l = es.eigenvalues().array().log().matrix();
  return es.eigenvectors() * l.asDiagonal() * es.eigenvectors().transpose();
}
inline Mat3 sym_exp(const Mat3& L) {
  Eigen::SelfAdjointEigenSolver<Mat3> es(L);
  const Vec3 e = es.eigenvalues().array().exp().matrix();
  return es.eigenvectors() * e.asDiagonal() * es.eigenvectors().transpose();
}

// The blended mapping of docs/method.md §4 for one triangle, accumulated one
// example at a time. Both parts are weighted sums of logarithms, so the blend
// does not depend on the order of the examples:
//   Rot = exp(sum over m of w_m log q_m),  Sym = exp(sum over m of w_m log Y_m),
//   Blend = Rot * Sym.
class BlendAccumulator {
 public:
  void add(const Quat& q, const Sym6& log_Y, double w) {
    v_ += w * half_rotation_vector(q);
    L_ += w * log_Y;
  }
  Mat3 mapping() const { return quaternion_exp(v_).toRotationMatrix() * sym_exp(sym_unpack(L_)); }

 private:
  Vec3 v_ = Vec3::Zero();
  Sym6 L_ = Sym6::Zero();
};

// The same for P examples at once: `quats` P x 4 (w, x, y, z), `logs` P x 6
// (sym_pack), `w` P weights.
template <class Quats, class Logs, class Weights>
inline Mat3 blend_mapping(const Quats& quats, const Logs& logs, const Weights& w) {
  BlendAccumulator blend;
  for (Eigen::Index m = 0; m < w.size(); ++m)
    blend.add(Quat(quats(m, 0), quats(m, 1), quats(m, 2), quats(m, 3)), logs.row(m).transpose(), w(m));
  return blend.mapping();
}

}  // namespace keysmith::tri
