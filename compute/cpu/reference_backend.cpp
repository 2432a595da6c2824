// The double-precision CPU reference of every kernel in compute/kernels.h: the
// oracle that the Vulkan backend is tested against. Loops run in parallel over
// independent triangles or vertices; each writes only its own output.
#include <cmath>

#include "compute/cpu/decompose_each.h"
#include "compute/kernels.h"
#include "compute/math/parallel_for.h"
#include "compute/math/triangle_math.h"

namespace keysmith {
namespace {

class ReferenceBackend final : public KernelBackend {
 public:
  std::string name() const override { return "reference (double)"; }

  std::vector<Eigen::MatrixXd> deformation_gradients(const RestFrames& rest,
                                                     const std::vector<Eigen::MatrixXd>& shapes) override {
    std::vector<Eigen::MatrixXd> out;
    out.reserve(shapes.size());
    const Eigen::MatrixXi& F = rest.F;
    for (const Eigen::MatrixXd& X : shapes) {
      Eigen::MatrixXd J = Eigen::MatrixXd::Zero(F.rows(), 9);
      parallel_for(F.rows(), [&](long i) {
        if (!rest.valid[static_cast<size_t>(i)]) return;
        const tri::Mat3 frame =
            tri::triangle_frame(X.row(F(i, 0)).transpose(), X.row(F(i, 1)).transpose(), X.row(F(i, 2)).transpose());
        tri::pack(frame * tri::unpack(rest.Vinv.row(i)), J.row(i));
      });
      out.push_back(std::move(J));
    }
    return out;
  }

  std::vector<Eigen::MatrixXd> gradient_rhs(const RestFrames& target, const TrianglePairs& pairs,
                                            const std::vector<Eigen::MatrixXd>& gradients) override {
    const long n = static_cast<long>(pairs.vertex_rows_offset.size()) - 1;
    std::vector<Eigen::MatrixXd> out;
    out.reserve(gradients.size());
    for (const Eigen::MatrixXd& Q : gradients) {
      Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(n, 3);
      // (A^T F)(v, a) = sum over rows p touching v of g_corner(p) . F_p[a, :].
      parallel_for(n, [&](long v) {
        for (int e = pairs.vertex_rows_offset[v]; e < pairs.vertex_rows_offset[v + 1]; ++e) {
          const int p = pairs.vertex_rows_row[static_cast<size_t>(e)];
          tri::Vec3 g[3];
          tri::gradient_operator(tri::unpack(target.Vinv.row(pairs.target[p])), g[0], g[1], g[2]);
          const tri::Mat3 Fp = tri::unpack(Q.row(pairs.source[p]));
          rhs.row(v) += (Fp * g[pairs.vertex_rows_corner[static_cast<size_t>(e)]]).transpose();
        }
      });
      out.push_back(std::move(rhs));
    }
    return out;
  }

  MappingDecomposition decompose_mappings(const std::vector<Eigen::MatrixXd>& S,
                                          const std::vector<Eigen::MatrixXd>& T) override {
    return decompose_each<1>(S, T, [](SplitBlock<1>& block) {
      if (!block.ok[0]) return;
      tri::Mat3 R, Y;
      block.ok[0] = tri::polar_decomposition(block.f[0], R, Y) && R.allFinite() && Y.allFinite();
      if (!block.ok[0]) return;
      // A nearly singular mapping can round to a non-positive eigenvalue of
      // Y, whose log is not finite: flagged like an inverted one.
      block.log_Y[0] = tri::sym_pack(tri::sym_log(Y));
      block.ok[0] = block.log_Y[0].allFinite();
      if (block.ok[0]) block.q[0] = tri::rotation_quaternion(R);
    });
  }

  std::vector<RegionSums> region_sums(const RegionVertices& regions,
                                      const std::vector<Eigen::MatrixXd>& example_displacements,
                                      const std::vector<Eigen::MatrixXd>& displacements) override {
    const int R = regions.regions();
    const int P = static_cast<int>(example_displacements.size());
    std::vector<RegionSums> out;
    for (const Eigen::MatrixXd& d : displacements) {
      RegionSums sums{Eigen::MatrixXd::Zero(R, P), Eigen::VectorXd::Zero(R)};
      parallel_for(
          R,
          [&](long r) {
            for (int e = regions.offset[r]; e < regions.offset[r + 1]; ++e) {
              const int v = regions.vertex[static_cast<size_t>(e)];
              for (int m = 0; m < P; ++m) sums.Btv(r, m) += example_displacements[m].row(v).dot(d.row(v));
              sums.vtv(r) += d.row(v).squaredNorm();
            }
          },
          1);
      out.push_back(std::move(sums));
    }
    return out;
  }

  std::vector<Eigen::MatrixXd> blend_gradients(const MappingDecomposition& maps,
                                               const std::vector<Eigen::MatrixXd>& weights,
                                               const std::vector<Eigen::MatrixXd>& J) override {
    const int P = maps.examples();
    std::vector<Eigen::MatrixXd> out;
    for (size_t k = 0; k < J.size(); ++k) {
      Eigen::MatrixXd corrected(J[k].rows(), 9);
      parallel_for(J[k].rows(), [&](long i) {
        tri::BlendAccumulator blend;
        for (int m = 0; m < P; ++m) {
          const Eigen::MatrixXd& q = maps.quat[static_cast<size_t>(m)];
          blend.add(tri::Quat(q(i, 0), q(i, 1), q(i, 2), q(i, 3)),
                    maps.log_sym[static_cast<size_t>(m)].row(i).transpose(), weights[k](i, m));
        }
        tri::pack(blend.mapping() * tri::unpack(J[k].row(i)), corrected.row(i));
      });
      out.push_back(std::move(corrected));
    }
    return out;
  }
};

}  // namespace

std::unique_ptr<KernelBackend> make_reference_backend() { return std::make_unique<ReferenceBackend>(); }

}  // namespace keysmith
