// The per-triangle kernels of the method behind one interface, with three
// backends: the double-precision CPU reference (`--backend reference`,
// compute/cpu/reference_backend.cpp, the test oracle), the float32 SIMD CPU backend
// (`--backend cpu`, compute/cpu/cpu_backend.cpp) and Vulkan compute shaders
// (`--backend vulkan`, compute/vulkan). Nothing here knows about files.
//
// Storage conventions, which every backend and the host share: per-triangle
// 3x3 matrices are #F x 9 rows, row-major inside the row (element (r, c) at
// 3r + c); quaternions #F x 4 as
// (w, x, y, z); symmetric matrices #F x 6 as (xx, yy, zz, xy, xz, yz). Vertex
// data is #V x 3. Batches are std::vector, one entry per shape.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace keysmith {

// Rest-pose data of one mesh, computed once (compute_rest_frames).
struct RestFrames {
  Eigen::MatrixXi F;           // #F x 3
  Eigen::MatrixXd Vinv;        // #F x 9, inverse of Sumner's frame [e1, e2, n] (zero if degenerate)
  Eigen::MatrixXd normal;      // #F x 3, unit normal of the rest triangle (zero if degenerate)
  std::vector<uint8_t> valid;  // #F, 0 for a degenerate rest triangle
  int degenerate_count = 0;
};

// docs/method.md §0: frames of the rest triangles of (V, F).
RestFrames compute_rest_frames(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F);

// Rows of the deformation-transfer energy (docs/method.md §1): row p asks target
// triangle target[p] to take the gradient of source triangle source[p]. For
// the retarget solve (§5) source == target (the identity on the target).
// `vertex_rows` lets a kernel gather A^T F per vertex without atomics: for
// vertex v, entries vertex_rows_offset[v] .. vertex_rows_offset[v+1]-1 of
// vertex_rows_row / vertex_rows_corner name the rows touching v and v's corner
// (0, 1, 2) in that row's target triangle.
struct TrianglePairs {
  Eigen::VectorXi source;               // #rows
  Eigen::VectorXi target;               // #rows
  std::vector<int> vertex_rows_offset;  // #V + 1
  std::vector<int> vertex_rows_row;
  std::vector<uint8_t> vertex_rows_corner;
  int rows() const { return static_cast<int>(source.size()); }
};

// Builds the vertex table of `pairs` (source/target already set) for a target
// with `vertex_count` vertices and triangles `target_F`.
void index_pair_vertices(TrianglePairs& pairs, const Eigen::MatrixXi& target_F, int vertex_count);
// Rows (i, i) for every valid target triangle.
TrianglePairs identity_pairs(const RestFrames& target, int vertex_count);

// Per-example decomposition of the training mappings (docs/method.md §2, §4):
// f = T S^-1 = R Y, stored as q(R) and log Y. A triangle whose mapping cannot be
// decomposed (det f <= 0, a degenerate S, a non-finite value) gets the identity
// (q = 1, log Y = 0) and is flagged, so it is reported and never passed to log.
struct MappingDecomposition {
  std::vector<Eigen::MatrixXd> quat;          // P entries, #F x 4
  std::vector<Eigen::MatrixXd> log_sym;       // P entries, #F x 6
  std::vector<std::vector<uint8_t>> flagged;  // P entries, #F: 1 = replaced by identity
  int examples() const { return static_cast<int>(quat.size()); }
};

// Which vertices belong to each region (a vertex of a region's triangle
// belongs to it; a vertex on a border belongs to both), for the §3 sums.
struct RegionVertices {
  std::vector<int> offset;  // #regions + 1
  std::vector<int> vertex;  // concatenated vertex lists
  int regions() const { return static_cast<int>(offset.size()) - 1; }
};

// §3 sums of one shape: for region r, Btv(r, m) = <B_r column m, v_r> and
// vtv(r) = <v_r, v_r>, with v the shape's displacement and B the examples'.
struct RegionSums {
  Eigen::MatrixXd Btv;  // #regions x P
  Eigen::VectorXd vtv;  // #regions
};

class TransferChain;
class RetargetChain;
struct TransferChainData;
struct RetargetChainData;

class KernelBackend {
 public:
  virtual ~KernelBackend() = default;
  // "cpu" or "vulkan (<device name>)", for reports.
  virtual std::string name() const = 0;

  // §0: J(rest -> shape) per triangle for each shape (#V x 3 absolute
  // positions). Degenerate rest triangles give a zero row.
  virtual std::vector<Eigen::MatrixXd> deformation_gradients(const RestFrames& rest,
                                                             const std::vector<Eigen::MatrixXd>& shapes) = 0;

  // §1 right-hand side A^T F of the normal equations, #V x 3 per shape: row p of
  // F is gradients[k].row(pairs.source[p]), row p of A the gradient operator of
  // target triangle pairs.target[p] (from `target`).
  virtual std::vector<Eigen::MatrixXd> gradient_rhs(const RestFrames& target, const TrianglePairs& pairs,
                                                    const std::vector<Eigen::MatrixXd>& gradients) = 0;

  // §2 and §4, once per training set: S[m], T[m] are #F x 9 gradients of the
  // transferred and the artist's example m.
  virtual MappingDecomposition decompose_mappings(const std::vector<Eigen::MatrixXd>& S,
                                                  const std::vector<Eigen::MatrixXd>& T) = 0;

  // §3 sums for each displacement field (#V x 3) against the P example
  // displacement fields.
  virtual std::vector<RegionSums> region_sums(const RegionVertices& regions,
                                              const std::vector<Eigen::MatrixXd>& example_displacements,
                                              const std::vector<Eigen::MatrixXd>& displacements) = 0;

  // §4-5: the corrected gradient Blend_i * J_i of each shape, triangle i
  // blending the P examples with weights triangle_weights[k].row(i)
  // (#F x P for shape k: its region's weights, or with soft borders a mix of
  // the regions around it).
  virtual std::vector<Eigen::MatrixXd> blend_gradients(const MappingDecomposition& maps,
                                                       const std::vector<Eigen::MatrixXd>& triangle_weights,
                                                       const std::vector<Eigen::MatrixXd>& J) = 0;

  // The fused per-shape chains of the batch loop (compute/chains.h). By
  // default the compositions of the kernels above; a backend overrides them
  // to keep the intermediate fields to itself. `data` must outlive the chain.
  virtual std::unique_ptr<TransferChain> transfer_chain(const TransferChainData& data);
  virtual std::unique_ptr<RetargetChain> retarget_chain(const RetargetChainData& data);
};

// The double-precision reference backend: the test oracle.
std::unique_ptr<KernelBackend> make_reference_backend();

// The fast CPU backend (compute/cpu/cpu_backend.cpp): the chains in float32
// SIMD; its single kernels are the reference's.
std::unique_ptr<KernelBackend> make_cpu_backend();

}  // namespace keysmith
