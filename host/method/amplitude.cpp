#include "host/method/amplitude.h"

#include <Eigen/Geometry>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace keysmith {

Correction parse_correction(const std::string& name) {
  if (name == "amplitude") return Correction::amplitude;
  if (name == "mapping") return Correction::mapping;
  if (name == "both") return Correction::both;
  throw std::invalid_argument("--correction must be amplitude, mapping or both, not '" + name + "'");
}

const char* to_string(Correction correction) {
  switch (correction) {
    case Correction::amplitude: return "amplitude";
    case Correction::mapping: return "mapping";
    case Correction::both: return "both";
  }
  return "?";
}

namespace {

// N and D of the header: num and den diffused over the surface by one
// implicit heat step, (M + t L) N = M num, with L the cotangent Laplacian,
// M the lumped (barycentric) areas and t = sigma^2 / 2, so that the kernel's
// width is about sigma. A diffusion, unlike a sum over sampled vertices,
// depends on neither the vertices' order nor the character's frame (the
// Invariances of docs/method.md), and follows the surface: the upper lip's
// amplitude does not bleed into the lower lip's across the mouth's gap.
void neighbourhood_sums(const Eigen::MatrixXd& V0, const Eigen::MatrixXi& F, const Eigen::VectorXd& num,
                        const Eigen::VectorXd& den, double sigma, Eigen::VectorXd& N, Eigen::VectorXd& D) {
  const long n = V0.rows();
  std::vector<Eigen::Triplet<double>> entries;
  entries.reserve(static_cast<size_t>(F.rows()) * 12);
  Eigen::VectorXd mass = Eigen::VectorXd::Zero(n);
  const double t = 0.5 * sigma * sigma;
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    const int v[3] = {F(f, 0), F(f, 1), F(f, 2)};
    const Eigen::Vector3d p[3] = {V0.row(v[0]).transpose(), V0.row(v[1]).transpose(), V0.row(v[2]).transpose()};
    const double twice_area = (p[1] - p[0]).cross(p[2] - p[0]).norm();
    if (!(twice_area > 0)) continue;  // a degenerate triangle has no angles
    for (int c = 0; c < 3; ++c) {
      // The angle at corner c, opposite the edge (a, b).
      const int a = (c + 1) % 3, b = (c + 2) % 3;
      const double w = 0.5 * t * (p[a] - p[c]).dot(p[b] - p[c]) / twice_area;
      entries.emplace_back(v[a], v[b], -w);
      entries.emplace_back(v[b], v[a], -w);
      entries.emplace_back(v[a], v[a], w);
      entries.emplace_back(v[b], v[b], w);
      mass(v[c]) += twice_area / 6;
    }
  }
  // A vertex in no triangle keeps its own value (a tiny mass keeps the
  // system definite; nothing diffuses to it).
  const double floor = 1e-12 * std::max(mass.maxCoeff(), 1e-300);
  for (long i = 0; i < n; ++i) entries.emplace_back(i, i, std::max(mass(i), floor));
  Eigen::SparseMatrix<double> K(n, n);
  K.setFromTriplets(entries.begin(), entries.end());
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(K);
  Eigen::MatrixXd rhs(n, 2);
  rhs.col(0) = mass.cwiseMax(floor).cwiseProduct(num);
  rhs.col(1) = mass.cwiseMax(floor).cwiseProduct(den);
  const Eigen::MatrixXd smoothed = ldlt.solve(rhs);
  if (ldlt.info() != Eigen::Success || !smoothed.allFinite()) {
    N = num, D = den;  // the factorisation failed: each vertex's own sums stand for its neighbourhood
    return;
  }
  N = smoothed.col(0);
  D = smoothed.col(1);
}

}  // namespace

AmplitudeModel build_amplitude_model(const Eigen::MatrixXd& V0, const Eigen::MatrixXi& F, double diagonal,
                                     const std::vector<Eigen::MatrixXd>& transferred,
                                     const std::vector<Eigen::MatrixXd>& artist) {
  const long n = V0.rows();
  Eigen::VectorXd num = Eigen::VectorXd::Zero(n), den = Eigen::VectorXd::Zero(n);
  for (size_t m = 0; m < transferred.size(); ++m) {
    num += (transferred[m].array() * artist[m].array()).rowwise().sum().matrix();
    den += transferred[m].rowwise().squaredNorm();
  }
  AmplitudeModel model;
  model.alpha = Eigen::VectorXd::Ones(n);
  const double k = n > 0 ? den.mean() : 0.0;
  // No example moves the transfer anywhere: nothing to learn, plain transfer.
  if (!(k > 0) || !std::isfinite(k)) return model;
  model.global = num.sum() / den.sum();
  Eigen::VectorXd N, D;
  neighbourhood_sums(V0, F, num, den, kAmplitudeNeighbourhood * diagonal, N, D);
  const double k2 = D.mean();
  for (long v = 0; v < n; ++v) {
    const double beta = (N(v) + k2) / (D(v) + k2);
    model.alpha(v) = std::clamp((num(v) + k * beta) / (den(v) + k), 0.0, kAmplitudeMax);
  }
  return model;
}

void apply_amplitude(const AmplitudeModel& model, Eigen::MatrixXd& D) { D.array().colwise() *= model.alpha.array(); }

}  // namespace keysmith
