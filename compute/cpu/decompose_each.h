// The loop both CPU backends share for decompose_mappings (compute/kernels.h):
// per example and triangle, f = T S^-1 split into a rotation (as a unit
// quaternion) and the log of its symmetric stretch; a triangle whose S or T is
// singular or not finite, or whose split fails, gets the identity, flagged.
// The split itself is the backend's: the reference's exact polar
// decomposition and eigen-log, one triangle at a time, or the fast backend's
// iterative one, `Lanes` triangles at a time.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "compute/kernels.h"
#include "compute/math/parallel_for.h"
#include "compute/math/triangle_math.h"

namespace keysmith {

// `Lanes` mappings and their splits, as `decompose_each` hands them to a split.
template <int Lanes>
struct SplitBlock {
  std::array<tri::Mat3, Lanes> f;
  std::array<bool, Lanes> ok;  // in: f is usable; out: its split is too
  std::array<tri::Quat, Lanes> q;
  std::array<tri::Sym6, Lanes> log_Y;
};

// `split(block)` fills q and log_Y of the lanes that are ok and clears ok
// where a mapping has no usable split. Lanes past the last triangle, and
// unusable ones, hold the identity, so a split may treat every lane alike.
template <int Lanes, class Split>
MappingDecomposition decompose_each(const std::vector<Eigen::MatrixXd>& S, const std::vector<Eigen::MatrixXd>& T,
                                    Split&& split) {
  MappingDecomposition maps;
  for (size_t m = 0; m < S.size(); ++m) {
    const Eigen::Index rows = S[m].rows();
    Eigen::MatrixXd quat(rows, 4), log_sym(rows, 6);
    std::vector<uint8_t> flagged(static_cast<size_t>(rows), 0);
    const long blocks = static_cast<long>((rows + Lanes - 1) / Lanes);
    parallel_for(
        blocks,
        [&](long b) {
          const Eigen::Index first = b * Lanes, count = std::min<Eigen::Index>(Lanes, rows - first);
          SplitBlock<Lanes> block;
          for (int l = 0; l < Lanes; ++l) {
            block.f[l].setIdentity();
            block.ok[l] = false;
            if (l >= count) continue;
            const tri::Mat3 Si = tri::unpack(S[m].row(first + l)), Ti = tri::unpack(T[m].row(first + l));
            block.ok[l] = std::abs(Si.determinant()) > 0.0 && Si.allFinite() && Ti.allFinite();
            if (block.ok[l]) block.f[l] = Ti * Si.inverse();
          }
          split(block);
          for (int l = 0; l < count; ++l) {
            const Eigen::Index i = first + l;
            if (!block.ok[l]) {
              flagged[static_cast<size_t>(i)] = 1;
              quat.row(i) << 1, 0, 0, 0;
              log_sym.row(i).setZero();
              continue;
            }
            const tri::Quat& q = block.q[l];
            quat.row(i) << q.w(), q.x(), q.y(), q.z();
            log_sym.row(i) = block.log_Y[l].transpose();
          }
        },
        std::max(1, 256 / Lanes));
    maps.quat.push_back(std::move(quat));
    maps.log_sym.push_back(std::move(log_sym));
    maps.flagged.push_back(std::move(flagged));
  }
  return maps;
}

}  // namespace keysmith
