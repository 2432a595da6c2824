#include "host/method/region_model.h"

#include <algorithm>

#include "host/method/soft_borders.h"

namespace keysmith {

RegionVertices region_vertices(const Regions& regions, const Eigen::MatrixXi& F) {
  std::vector<std::vector<int>> lists(static_cast<size_t>(regions.count));
  for (Eigen::Index i = 0; i < F.rows(); ++i)
    for (int c = 0; c < 3; ++c) lists[static_cast<size_t>(regions.triangle_region(i))].push_back(F(i, c));
  RegionVertices rv;
  rv.offset.push_back(0);
  for (auto& l : lists) {
    std::sort(l.begin(), l.end());
    l.erase(std::unique(l.begin(), l.end()), l.end());
    rv.vertex.insert(rv.vertex.end(), l.begin(), l.end());
    rv.offset.push_back(static_cast<int>(rv.vertex.size()));
  }
  return rv;
}

RegionSums region_sums(const RegionModel& model, const Eigen::MatrixXd& D) {
  const int R = model.vertices.regions();
  const Eigen::Index P = model.B.cols() / 3;
  RegionSums sums{Eigen::MatrixXd::Zero(R, P), Eigen::VectorXd::Zero(R)};
  for (int r = 0; r < R; ++r) {
    double vtv = 0;
    for (int e = model.vertices.offset[r]; e < model.vertices.offset[r + 1]; ++e) {
      const int v = model.vertices.vertex[static_cast<size_t>(e)];
      const double x = D(v, 0), y = D(v, 1), z = D(v, 2);
      const double* b = model.B.row(v).data();
      for (Eigen::Index m = 0; m < P; ++m) sums.Btv(r, m) += b[3 * m] * x + b[3 * m + 1] * y + b[3 * m + 2] * z;
      vtv += x * x + y * y + z * z;
    }
    sums.vtv(r) = vtv;
  }
  return sums;
}

RegionModel build_region_model(const Regions& regions, const TargetModel& target, const std::vector<Eigen::MatrixXd>& B,
                               const std::vector<int>& blended, double soft_border, bool uncouple, StageClock& clock) {
  RegionModel model;
  model.regions = regions;
  model.vertices = region_vertices(regions, target.rest.F);
  // Swapped in, not assigned: Eigen 3.4's SparseMatrix has no move
  // assignment, and assigning a returned matrix deep-copies it (0.11 s for the
  // 3.3 million entries of the full ICT head's mixing).
  Eigen::SparseMatrix<double, Eigen::RowMajor> mixing = clock.time(
      "regions", [&] { return region_mixing(target.V0, target.rest.F, regions, soft_border * target.diagonal); });
  model.mixing.swap(mixing);

  const int P = static_cast<int>(B.size());
  model.B.resize(target.V0.rows(), 3 * P);
  for (int m = 0; m < P; ++m) model.B.middleCols(3 * m, 3) = B[static_cast<size_t>(m)];
  model.gram.assign(static_cast<size_t>(regions.count), Eigen::MatrixXd(P, P));
  for (int m = 0; m < P; ++m) {
    const RegionSums sums = region_sums(model, B[static_cast<size_t>(m)]);
    for (int r = 0; r < regions.count; ++r) model.gram[static_cast<size_t>(r)].col(m) = sums.Btv.row(r).transpose();
  }

  model.blended = blended;
  const int Pb = static_cast<int>(blended.size());
  model.blended_gram.assign(static_cast<size_t>(regions.count), Eigen::MatrixXd(Pb, Pb));
  for (int r = 0; r < regions.count; ++r) {
    Eigen::MatrixXd& G = model.blended_gram[static_cast<size_t>(r)];
    for (int a = 0; a < Pb; ++a)
      for (int c = 0; c < Pb; ++c)
        G(a, c) = model.gram[static_cast<size_t>(r)](blended[static_cast<size_t>(a)], blended[static_cast<size_t>(c)]);
    if (uncouple) G = uncouple_opposed(G);
  }
  return model;
}

ShapeWeights fit_shape_weights(const RegionModel& model, const RegionSums& sums, int training_example,
                               WeightSolve solve) {
  const int R = model.regions.count, P = model.examples(), Pb = static_cast<int>(model.blended.size());
  ShapeWeights s;
  s.W.setZero(R, P);
  s.fit.setZero(R);
  s.motion = sums.vtv;
  for (int r = 0; r < R; ++r) {
    const Eigen::VectorXd btv = sums.Btv.row(r).transpose();
    Eigen::VectorXd w = Eigen::VectorXd::Zero(P);
    if (training_example >= 0) {
      w(training_example) = 1.0;
    } else {
      const Eigen::MatrixXd& G = model.blended_gram[static_cast<size_t>(r)];
      Eigen::VectorXd btv_blended(Pb);
      for (int a = 0; a < Pb; ++a) btv_blended(a) = btv(model.blended[static_cast<size_t>(a)]);
      const Eigen::VectorXd wb = region_weights(G, btv_blended, solve, kRegionWeightRidge * G.diagonal().mean());
      for (int a = 0; a < Pb; ++a) w(model.blended[static_cast<size_t>(a)]) = wb(a);
    }
    s.W.row(r) = w.transpose();
    s.fit(r) = fit_residual(model.gram[static_cast<size_t>(r)], btv, sums.vtv(r), w);
  }

  // Far from the examples (docs/method.md, "Expressions far from every
  // example"): the regions where even the best blend leaves most of this
  // shape's motion unexplained, and the share of its motion they hold.
  const double total = s.motion.sum();
  double far = 0;
  for (int r = 0; r < R; ++r)
    if (s.fit(r) > kFarFitResidual && s.motion(r) > 0) {
      s.far_regions.push_back(r);
      far += s.motion(r);
    }
  s.far_motion_share = total > 0 ? far / total : 0.0;
  return s;
}

Eigen::MatrixXd triangle_weights(const RegionModel& model, const Eigen::MatrixXd& W) { return model.mixing * W; }

}  // namespace keysmith
