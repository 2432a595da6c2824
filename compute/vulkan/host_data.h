// What the Vulkan backend's kernels and chains share on the host side: the
// float conversions of the double data (compute/kernels.h's layouts, which
// the shaders read flat), the checks an index table must pass before a
// shader indexes with it, and the push-constant blocks of the shaders
// (shaders/include/push_constants.h). Internal to compute/vulkan.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "compute/math/parallel_for.h"
#include "compute/vulkan/buffers.h"
#include "compute/vulkan/chunk_plan.h"
#include "shaders/include/push_constants.h"

namespace keysmith::vk {

using RowMajorF = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using RowMajorI = Eigen::Matrix<int32_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

inline void require(bool ok, const char* what) {
  if (!ok) throw std::invalid_argument(std::string("vulkan backend: ") + what);
}

inline uint32_t u32(Eigen::Index n) { return static_cast<uint32_t>(n); }
inline uint32_t u32(size_t n) { return static_cast<uint32_t>(n); }
inline uint32_t groups(size_t items) { return u32((items + vk::kGroupSize - 1) / vk::kGroupSize); }

// Rows [first, first + count) of M, as row-major floats at dst: the #F x 9
// (and #V x 3) layout of compute/kernels.h, which the shaders read flat.
inline void upload_rows(const Eigen::MatrixXd& M, Eigen::Index first, Eigen::Index count, float* dst) {
  Eigen::Map<RowMajorF>(dst, count, M.cols()) = M.middleRows(first, count).cast<float>();
}
inline void download_rows(const float* src, Eigen::Index count, Eigen::MatrixXd& M, Eigen::Index first) {
  M.middleRows(first, count) = Eigen::Map<const RowMajorF>(src, count, M.cols()).cast<double>();
}

// Positions minus the centroid of their finite rows, as floats. J depends on
// edge vectors only (docs/method.md §0), and float positions far from the origin
// lose the low bits of short edges: centring keeps them.
inline void upload_centred(const Eigen::MatrixXd& X, float* dst) {
  Eigen::RowVector3d sum = Eigen::RowVector3d::Zero();
  Eigen::Index finite = 0;
  for (Eigen::Index v = 0; v < X.rows(); ++v)
    if (X.row(v).allFinite()) sum += X.row(v), ++finite;
  const Eigen::RowVector3d centre = finite > 0 ? Eigen::RowVector3d(sum / static_cast<double>(finite)) : sum;
  Eigen::Map<RowMajorF>(dst, X.rows(), 3) = (X.rowwise() - centre).cast<float>();
}

// Converts the shapes of a chunk in parallel: each writes its own slice of a
// buffer and its own output matrix.
template <class Body>
void for_each_shape(size_t count, Body&& body) {
  parallel_for(
      static_cast<long>(count), [&](long j) { body(static_cast<size_t>(j)); }, 1);
}

inline bool same_shape(const std::vector<Eigen::MatrixXd>& Ms, Eigen::Index rows, Eigen::Index cols) {
  return std::all_of(Ms.begin(), Ms.end(),
                     [&](const Eigen::MatrixXd& M) { return M.rows() == rows && M.cols() == cols; });
}

// An offset table (RegionVertices::offset, TrianglePairs::vertex_rows_offset):
// starts at 0, never decreases, ends at the entry count.
inline bool valid_offsets(const std::vector<int>& offset, size_t entries) {
  if (offset.empty() || offset.front() != 0 || static_cast<size_t>(offset.back()) != entries) return false;
  return std::is_sorted(offset.begin(), offset.end());
}

template <class Indices>
bool all_in_range(const Indices& indices, Eigen::Index end) {
  return std::all_of(indices.begin(), indices.end(), [&](auto i) { return i >= 0 && i < end; });
}

// Push constants: the shaders' `Counts` blocks, from the same member lists
// (shaders/include/push_constants.h).
#define KEYSMITH_U32_MEMBER(name) uint32_t name;
#define KEYSMITH_ONE_MORE(name) +1
#define KEYSMITH_COUNTS_STRUCT(Name, LIST)                                      \
  struct Name {                                                                 \
    LIST(KEYSMITH_U32_MEMBER)                                                   \
  };                                                                            \
  static_assert(sizeof(Name) == (0 LIST(KEYSMITH_ONE_MORE)) * sizeof(uint32_t), \
                #Name " must be laid out as its shader's block: 32-bit members, no padding");
KEYSMITH_COUNTS_STRUCT(GradientCounts, KEYSMITH_GRADIENT_COUNTS)
KEYSMITH_COUNTS_STRUCT(RhsCounts, KEYSMITH_RHS_COUNTS)
KEYSMITH_COUNTS_STRUCT(DecomposeCounts, KEYSMITH_DECOMPOSE_COUNTS)
KEYSMITH_COUNTS_STRUCT(SumCounts, KEYSMITH_SUM_COUNTS)
KEYSMITH_COUNTS_STRUCT(BlendCounts, KEYSMITH_BLEND_COUNTS)
KEYSMITH_COUNTS_STRUCT(TransferChangeCounts, KEYSMITH_TRANSFER_CHANGE_COUNTS)
KEYSMITH_COUNTS_STRUCT(RetargetChangeCounts, KEYSMITH_RETARGET_CHANGE_COUNTS)
KEYSMITH_COUNTS_STRUCT(VertexWeightCounts, KEYSMITH_VERTEX_WEIGHT_COUNTS)
#undef KEYSMITH_COUNTS_STRUCT
#undef KEYSMITH_ONE_MORE
#undef KEYSMITH_U32_MEMBER

}  // namespace keysmith::vk
