// The Vulkan retarget chain (compute/chains.h): retarget_changes.comp (the
// blend, fused with the gradients and the pose-space weights), the vertex
// weights and gradient_rhs.comp, one submission per chunk of shapes
// (compute/vulkan/chain_stream.h).
#include "compute/vulkan/chain_stream.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <utility>

namespace keysmith::vk {
namespace {

// The retarget chain: retarget_changes.comp over the target triangles, then
// gradient_rhs.comp over the identity rows (A^T (Blend J - I)) and
// vertex_weights.comp over the vertices.
class VulkanRetargetChain final : public RetargetChain {
 public:
  VulkanRetargetChain(const ChainRuntime& runtime, const ChainPipelines& pipelines, const RetargetChainData& data)
      : runtime_(runtime), pipelines_(pipelines) {
    const RestFrames& rest = *data.target;
    const MappingDecomposition& maps = *data.maps;
    const auto& M = *data.mixing;
    const TrianglePairs& rows = *data.rows;
    triangles_ = static_cast<size_t>(rest.F.rows());
    vertices_ = static_cast<size_t>(data.target_positions->rows());
    examples_ = static_cast<size_t>(maps.examples());
    regions_ = static_cast<size_t>(M.cols());
    const size_t T = triangles_, V = vertices_, P = examples_, R = regions_;
    const auto nnz = static_cast<size_t>(M.nonZeros());
    // Dense where that is no larger than the (region, value) pairs: soft
    // borders, whose rows touch most regions, run in step (retarget_changes.comp).
    dense_mixing_ = R > 0 && 2 * nnz >= T * R;
    const size_t mix_words = dense_mixing_ ? T * R : 2 * nnz;
    // Without a pose-space model its two buffers hold one record each (bound,
    // never read: every shape's pose_of is 0).
    pose_ = data.pose && data.pose_share > 0;
    const size_t pose_records = pose_ ? T : 1;
    stream_ = std::make_unique<ChainStream>(
        runtime, std::vector<size_t>{bytes_of<float>(3 * V), bytes_of<float>(R * P), bytes_of<uint32_t>(1)},
        std::vector<size_t>{bytes_of<float>(3 * V), bytes_of<float>(V * P)},
        std::vector<size_t>{bytes_of<float>(9 * T), bytes_of<float>(T * P)},
        std::vector<size_t>{bytes_of<int32_t>(3 * T), bytes_of<float>(6 * T), bytes_of<float>(10 * P * T),
                            bytes_of<int32_t>(T + 1), bytes_of<uint32_t>(mix_words),
                            bytes_of<int32_t>(2 * static_cast<size_t>(rows.rows())), bytes_of<int32_t>(V + 1),
                            bytes_of<uint32_t>(rows.vertex_rows_row.size()), bytes_of<int32_t>(V + 1),
                            bytes_of<int32_t>(3 * T), bytes_of<float>(16 * pose_records),
                            bytes_of<float>(9 * std::max<size_t>(P, 1) * pose_records)});
    const size_t max_groups = runtime.context.limits().max_groups_x;
    fits_ = stream_->fits() && groups(T) <= max_groups && groups(V) <= max_groups;
    if (!fits_) return;

    vk::StaticUpload upload(runtime.context, runtime.direct);
    F_ = upload.add(bytes_of<int32_t>(3 * T),
                    [&](void* p) { Eigen::Map<RowMajorI>(static_cast<int32_t*>(p), rest.F.rows(), 3) = rest.F; });
    G_ = upload_gradient_rows(upload, rest.Vinv);
    // q = (cos h, sin h a) as h and a, from double (atan2 there, so the
    // shader needs no arc tangent), and log Y; planes per example.
    maps_ = upload.add(bytes_of<float>(10 * P * T), [&](void* p) {
      auto* out = static_cast<float*>(p);
      for (size_t m = 0; m < P; ++m)
        for (size_t i = 0; i < T; ++i) {
          const auto I = static_cast<Eigen::Index>(i);
          const Eigen::MatrixXd& q = maps.quat[m];
          const Eigen::Vector3d v(q(I, 1), q(I, 2), q(I, 3));
          const double s = v.norm();
          float* plane = out + m * 10 * T + i;
          plane[0] = static_cast<float>(std::atan2(s, q(I, 0)));
          for (int a = 0; a < 3; ++a) plane[(1 + a) * T] = s > 0 ? static_cast<float>(v(a) / s) : 0.0f;
          for (int e = 0; e < 6; ++e) plane[(4 + e) * T] = static_cast<float>(maps.log_sym[m](I, e));
        }
    });
    // The mixing rows: offsets of the sparse entries (bound either way), and
    // the entries as float bits, planes per region (dense) or (region,
    // value) pairs (sparse).
    mix_offset_ = upload.add(bytes_of<int32_t>(T + 1), [&](void* p) {
      auto* out = static_cast<int32_t*>(p);
      out[0] = 0;
      for (Eigen::Index i = 0; i < M.outerSize(); ++i) {
        int32_t count = 0;
        for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(M, i); it; ++it) ++count;
        out[i + 1] = out[i] + count;
      }
    });
    mix_ = upload.add(bytes_of<uint32_t>(mix_words), [&](void* p) {
      auto* out = static_cast<uint32_t*>(p);
      if (dense_mixing_) std::fill(out, out + mix_words, 0u);  // the bits of 0.0f
      size_t e = 0;
      for (Eigen::Index i = 0; i < M.outerSize(); ++i)
        for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(M, i); it; ++it, ++e) {
          const auto value = static_cast<float>(it.value());
          const auto region = static_cast<size_t>(it.col());
          if (dense_mixing_) {
            std::memcpy(&out[region * T + static_cast<size_t>(i)], &value, sizeof value);
          } else {
            out[2 * e] = static_cast<uint32_t>(region);
            std::memcpy(&out[2 * e + 1], &value, sizeof value);
          }
        }
    });
    rows_ = upload_rows_table(upload, rows);
    // Vertex -> triangles, one entry per corner (a triangle naming a vertex
    // twice counts twice, as in the reference's share matrix).
    std::vector<int32_t> start(V + 1, 0), triangle(3 * T);
    for (size_t i = 0; i < T; ++i)
      for (int c = 0; c < 3; ++c) ++start[static_cast<size_t>(rest.F(static_cast<Eigen::Index>(i), c)) + 1];
    for (size_t v = 0; v < V; ++v) start[v + 1] += start[v];
    std::vector<int32_t> fill(start.begin(), start.end() - 1);
    for (size_t i = 0; i < T; ++i)
      for (int c = 0; c < 3; ++c)
        triangle[static_cast<size_t>(fill[static_cast<size_t>(rest.F(static_cast<Eigen::Index>(i), c))]++)] =
            static_cast<int32_t>(i);
    vertex_offset_ = upload.add(bytes_of<int32_t>(V + 1),
                                [&](void* p) { std::copy(start.begin(), start.end(), static_cast<int32_t*>(p)); });
    vertex_triangle_ = upload.add(bytes_of<int32_t>(3 * T), [&](void* p) {
      std::copy(triangle.begin(), triangle.end(), static_cast<int32_t*>(p));
    });
    upload_pose_space(upload, data);
    upload.finish();
    sets_ = std::make_unique<vk::DescriptorSets>(runtime.context, 3 * ChainStream::kSlots, 22 * ChainStream::kSlots);
  }

  bool fits() const { return fits_; }

  void rhs(const std::vector<Eigen::MatrixXd>& D, const std::vector<Eigen::MatrixXd>& W,
           const std::vector<uint8_t>& pose_space, std::vector<Eigen::MatrixXd>& rhs,
           std::vector<Eigen::MatrixXd>& vertex_weights) override {
    reported(runtime_.context, "retarget_chain", [&] {
      const auto n = static_cast<Eigen::Index>(vertices_), P = static_cast<Eigen::Index>(examples_),
                 R = static_cast<Eigen::Index>(regions_);
      require(same_shape(D, n, 3), "retarget_chain: every displacement must be #V x 3");
      require(W.size() == D.size() && same_shape(W, R, P),
              "retarget_chain: one #regions x P weight matrix per displacement");
      rhs.resize(D.size());
      vertex_weights.resize(D.size());
      if (D.empty()) return 0;
      const size_t chunk = stream_->chunk_shapes(D.size());
      const size_t slots = std::min(ChainStream::kSlots, (D.size() + chunk - 1) / chunk);
      if (stream_->reserve(chunk, slots))
        for (size_t s = 0; s < slots; ++s) bind(s);
      const size_t V = vertices_, RP = regions_ * examples_, VP = vertices_ * examples_;
      stream_->run(
          D.size(), chunk,
          [&](size_t s, size_t first, size_t kc) {
            float *d = stream_->staging_input(s, 0), *w = stream_->staging_input(s, 1);
            auto* pose_of = reinterpret_cast<uint32_t*>(stream_->staging_input(s, 2));
            for_each_shape(kc, [&](size_t j) {
              Eigen::Map<RowMajorF>(d + j * 3 * V, n, 3) =
                  D[first + j].cast<float>();  // not centred: see the transfer chain
              Eigen::Map<RowMajorF>(w + j * RP, R, P) = W[first + j].cast<float>();
              const size_t k = first + j;
              pose_of[j] = uses_pose_space(pose_, pose_space, k) ? 1u : 0u;
            });
          },
          [&](VkCommandBuffer cb, size_t s, size_t kc) {
            const RetargetChangeCounts changes{u32(triangles_),         u32(vertices_), u32(regions_),
                                               u32(examples_),          u32(kc),        dense_mixing_ ? 1u : 0u,
                                               pose_inverse_width_bits_};
            pipelines_.retarget_changes.record(cb, sets_for_[s][0], &changes, groups(triangles_), u32(kc));
            vk::full_barrier(cb);
            // Both read what retarget_changes wrote and write apart.
            const RhsCounts gather{u32(vertices_), u32(triangles_), u32(kc)};
            pipelines_.rhs.record(cb, sets_for_[s][1], &gather, groups(vertices_), u32(kc));
            const VertexWeightCounts mean{u32(vertices_), u32(triangles_), u32(examples_), u32(kc)};
            pipelines_.vertex_weights.record(cb, sets_for_[s][2], &mean, groups(vertices_), u32(kc));
          },
          [&](size_t s, size_t first, size_t kc) {
            const float *r = stream_->staging_output(s, 0), *wv = stream_->staging_output(s, 1);
            for_each_shape(kc, [&](size_t j) {
              rhs[first + j] = Eigen::Map<const RowMajorF>(r + j * 3 * V, n, 3).cast<double>();
              vertex_weights[first + j] = Eigen::Map<const RowMajorF>(wv + j * VP, n, P).cast<double>();
            });
          });
      return 0;
    });
  }

 private:
  void bind(size_t s) {
    const std::vector<const Buffer*> changes{F_.get(),
                                             G_.get(),
                                             maps_.get(),
                                             mix_offset_.get(),
                                             mix_.get(),
                                             &stream_->input(s, 1),
                                             &stream_->input(s, 0),
                                             &stream_->scratch(0),
                                             &stream_->scratch(1),
                                             pose_rest_.get(),
                                             pose_examples_.get(),
                                             &stream_->input(s, 2)};
    const std::vector<const Buffer*> gather{G_.get(),          rows_.pairs.get(),    rows_.offset.get(),
                                            rows_.entry.get(), &stream_->scratch(0), &stream_->output(s, 0)};
    const std::vector<const Buffer*> mean{vertex_offset_.get(), vertex_triangle_.get(), &stream_->scratch(1),
                                          &stream_->output(s, 1)};
    auto& sets = sets_for_[s];
    if (sets.empty()) {
      sets = {sets_->bind(pipelines_.retarget_changes, changes), sets_->bind(pipelines_.rhs, gather),
              sets_->bind(pipelines_.vertex_weights, mean)};
    } else {
      sets_->rebind(pipelines_.retarget_changes, sets[0], changes);
      sets_->rebind(pipelines_.rhs, sets[1], gather);
      sets_->rebind(pipelines_.vertex_weights, sets[2], mean);
    }
  }

  // retarget_changes.comp's pose_rest and pose_examples (bindings 9, 10).
  void upload_pose_space(vk::StaticUpload& upload, const RetargetChainData& data) {
    const size_t T = triangles_, P = examples_;
    if (!pose_) {
      pose_rest_ = upload.add(bytes_of<float>(16), [](void* p) { std::fill_n(static_cast<float*>(p), 16, 0.0f); });
      pose_examples_ = upload.add(bytes_of<float>(9 * std::max<size_t>(P, 1)), [&](void* p) {
        std::fill_n(static_cast<float*>(p), 9 * std::max<size_t>(P, 1), 0.0f);
      });
      return;
    }
    const PoseSpaceModel& model = *data.pose;
    const auto inverse_width = static_cast<float>(1.0 / model.width);
    std::memcpy(&pose_inverse_width_bits_, &inverse_width, sizeof inverse_width);
    pose_rest_ = upload.add(bytes_of<float>(16 * T), [&](void* p) {
      for (size_t i = 0; i < T; ++i) {
        const auto I = static_cast<Eigen::Index>(i);
        float* t = static_cast<float*>(p) + 16 * i;
        write_rest_record(*data.target, *data.target_positions, i, t);
        for (int a = 0; a < 3; ++a) t[12 + a] = static_cast<float>(data.target->Vinv(I, 6 + a));
        t[15] =
            model.evidence(I) >= kNoPoseSpaceEvidence ? static_cast<float>(data.pose_share * model.evidence(I)) : 0.0f;
      }
    });
    pose_examples_ = upload.add(bytes_of<float>(9 * P * T), [&](void* p) {
      auto* out = static_cast<float*>(p);
      for (size_t m = 0; m < P; ++m)
        for (size_t a = 0; a < 9; ++a)
          for (size_t i = 0; i < T; ++i)
            out[(9 * m + a) * T + i] = static_cast<float>(
                (model.gradients(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(9 * m + a)) -
                 (a % 4 == 0 ? 1.0 : 0.0)) /
                model.width);
    });
  }

  ChainRuntime runtime_;
  ChainPipelines pipelines_;
  size_t triangles_ = 0, vertices_ = 0, examples_ = 0, regions_ = 0;
  bool dense_mixing_ = false;
  bool fits_ = false;
  bool pose_ = false;
  uint32_t pose_inverse_width_bits_ = 0;
  std::unique_ptr<Buffer> F_, G_, maps_, mix_offset_, mix_, vertex_offset_, vertex_triangle_, pose_rest_,
      pose_examples_;
  RowBuffers rows_;
  std::unique_ptr<vk::DescriptorSets> sets_;
  std::vector<VkDescriptorSet> sets_for_[ChainStream::kSlots];
  // Last: its destructor waits for pending work before any buffer goes.
  std::unique_ptr<ChainStream> stream_;
};

// The checks a chain's static data must pass before a shader indexes with
// it (std::invalid_argument otherwise, as the single kernels).
void validate(const RetargetChainData& data) {
  require(data.target && data.target_positions && data.rows && data.maps && data.mixing,
          "retarget_chain: the chain data needs target, target_positions, rows, maps and mixing");
  const RestFrames& rest = *data.target;
  const Eigen::Index m = rest.F.rows(), n = data.target_positions->rows();
  require(rest.F.cols() == 3 && rest.Vinv.rows() == m && rest.Vinv.cols() == 9,
          "retarget_chain: target rest frames need F #F x 3 and Vinv #F x 9");
  require(all_in_range(rest.F.reshaped(), n), "retarget_chain: a triangle names a vertex the target positions lack");
  const MappingDecomposition& maps = *data.maps;
  require(maps.log_sym.size() == maps.quat.size() && same_shape(maps.quat, m, 4) && same_shape(maps.log_sym, m, 6),
          "retarget_chain: the mappings need a #F x 4 quat and a #F x 6 log_sym per example");
  require(data.mixing->rows() == m, "retarget_chain: the mixing matrix needs one row per triangle");
  require_rows(*data.rows, static_cast<size_t>(n), m, m, "retarget_chain");
  if (data.pose)
    require(data.pose->examples == maps.examples() && data.pose->gradients.rows() == m &&
                data.pose->gradients.cols() == 9 * maps.examples() && data.pose->evidence.size() == m &&
                data.pose->width > 0,
            "retarget_chain: the pose-space model needs #F x 9P gradients, #F evidence and a positive width");
}

}  // namespace

std::unique_ptr<RetargetChain> make_retarget_chain(const ChainRuntime& runtime, const ChainPipelines& pipelines,
                                                   const RetargetChainData& data) {
  validate(data);
  auto chain = std::make_unique<VulkanRetargetChain>(runtime, pipelines, data);
  if (!chain->fits()) return nullptr;
  return chain;
}

}  // namespace keysmith::vk
