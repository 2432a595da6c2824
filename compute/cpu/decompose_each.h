// The loop both CPU backends share for decompose_mappings (compute/kernels.h):
// per example and triangle, f = T S^-1 split into a rotation (as a unit
// quaternion) and the log of its symmetric stretch; a triangle whose S or T is
// singular or not finite, or whose split fails, gets the identity, flagged.
// The split itself is the backend's: the reference's exact polar
// decomposition and eigen-log, or the fast backend's iterative one.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <vector>

#include "compute/kernels.h"
#include "compute/math/parallel_for.h"
#include "compute/math/triangle_math.h"

namespace keysmith {

// `split(f, q, log_Y)` returns false when f has no usable split.
template <class Split>
MappingDecomposition decompose_each(const std::vector<Eigen::MatrixXd>& S, const std::vector<Eigen::MatrixXd>& T,
                                    Split&& split) {
  MappingDecomposition maps;
  for (size_t m = 0; m < S.size(); ++m) {
    const Eigen::Index rows = S[m].rows();
    Eigen::MatrixXd quat(rows, 4), log_sym(rows, 6);
    std::vector<uint8_t> flagged(static_cast<size_t>(rows), 0);
    parallel_for(rows, [&](long i) {
      const tri::Mat3 Si = tri::unpack(S[m].row(i)), Ti = tri::unpack(T[m].row(i));
      tri::Quat q;
      tri::Sym6 L;
      const bool ok =
          std::abs(Si.determinant()) > 0.0 && Si.allFinite() && Ti.allFinite() && split(Ti * Si.inverse(), q, L);
      if (!ok) {
        flagged[static_cast<size_t>(i)] = 1;
        quat.row(i) << 1, 0, 0, 0;
        log_sym.row(i).setZero();
        return;
      }
      quat.row(i) << q.w(), q.x(), q.y(), q.z();
      log_sym.row(i) = L.transpose();
    });
    maps.quat.push_back(std::move(quat));
    maps.log_sym.push_back(std::move(log_sym));
    maps.flagged.push_back(std::move(flagged));
  }
  return maps;
}

}  // namespace keysmith
