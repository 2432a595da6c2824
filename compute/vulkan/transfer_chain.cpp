// The Vulkan transfer chain (compute/chains.h): transfer_changes.comp over
// the source triangles, then gradient_rhs.comp over the energy rows, one
// submission per chunk of shapes (compute/vulkan/chain_stream.h).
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

// The transfer chain: transfer_changes.comp over the source triangles, then
// gradient_rhs.comp over the energy rows, gathering A^T (Q - I).
class VulkanTransferChain final : public TransferChain {
 public:
  VulkanTransferChain(const ChainRuntime& runtime, const ChainPipelines& pipelines, const TransferChainData& data)
      : runtime_(runtime), pipelines_(pipelines) {
    const RestFrames& src = *data.source;
    const Eigen::MatrixXd& S0 = *data.source_positions;
    const TrianglePairs& rows = *data.rows;
    triangles_ = static_cast<size_t>(src.F.rows());
    source_vertices_ = static_cast<size_t>(S0.rows());
    target_vertices_ = rows.vertex_rows_offset.size() - 1;
    const size_t targets = static_cast<size_t>(data.target->Vinv.rows());
    stream_ = std::make_unique<ChainStream>(
        runtime, std::vector<size_t>{bytes_of<float>(3 * source_vertices_)},
        std::vector<size_t>{bytes_of<float>(3 * target_vertices_)},
        std::vector<size_t>{bytes_of<float>(9 * triangles_)},
        std::vector<size_t>{bytes_of<int32_t>(3 * triangles_), bytes_of<float>(12 * triangles_),
                            bytes_of<float>(9 * triangles_), bytes_of<float>(6 * targets),
                            bytes_of<int32_t>(2 * static_cast<size_t>(rows.rows())),
                            bytes_of<int32_t>(target_vertices_ + 1), bytes_of<uint32_t>(rows.vertex_rows_row.size())});
    const size_t max_groups = runtime.context.limits().max_groups_x;
    fits_ = stream_->fits() && groups(triangles_) <= max_groups && groups(target_vertices_) <= max_groups;
    if (!fits_) return;

    vk::StaticUpload upload(runtime.context, runtime.direct);
    F_ = upload.add(bytes_of<int32_t>(3 * triangles_),
                    [&](void* p) { Eigen::Map<RowMajorI>(static_cast<int32_t*>(p), src.F.rows(), 3) = src.F; });
    // Per source triangle, what transfer_changes.comp takes the changes from.
    rest_ = upload.add(bytes_of<float>(12 * triangles_), [&](void* p) {
      for (size_t j = 0; j < triangles_; ++j) write_rest_record(src, S0, j, static_cast<float*>(p) + 12 * j);
    });
    Vinv_ = upload.add(bytes_of<float>(9 * triangles_),
                       [&](void* p) { upload_rows(src.Vinv, 0, src.Vinv.rows(), static_cast<float*>(p)); });
    G_ = upload_gradient_rows(upload, data.target->Vinv);
    rows_ = upload_rows_table(upload, rows);
    upload.finish();
    sets_ = std::make_unique<vk::DescriptorSets>(runtime.context, 2 * ChainStream::kSlots, 11 * ChainStream::kSlots);
  }

  bool fits() const { return fits_; }

  void rhs(const std::vector<Eigen::MatrixXd>& D, std::vector<Eigen::MatrixXd>& rhs) override {
    reported(runtime_.context, "transfer_chain", [&] {
      const auto n = static_cast<Eigen::Index>(source_vertices_), nt = static_cast<Eigen::Index>(target_vertices_);
      require(same_shape(D, n, 3), "transfer_chain: every displacement must be #V(source) x 3");
      rhs.resize(D.size());
      if (D.empty()) return 0;
      const size_t chunk = stream_->chunk_shapes(D.size());
      const size_t slots = std::min(ChainStream::kSlots, (D.size() + chunk - 1) / chunk);
      if (stream_->reserve(chunk, slots))
        for (size_t s = 0; s < slots; ++s) bind(s);
      stream_->run(
          D.size(), chunk,
          [&](size_t s, size_t first, size_t kc) {
            // Not centred as positions are (upload_centred): an expression
            // leaves most vertices (nearly) still, and rounding each
            // displacement relative to itself keeps their edges' changes
            // exact where a common offset would round them all.
            float* dst = stream_->staging_input(s, 0);
            for_each_shape(kc, [&](size_t j) {
              Eigen::Map<RowMajorF>(dst + j * 3 * source_vertices_, n, 3) = D[first + j].cast<float>();
            });
          },
          [&](VkCommandBuffer cb, size_t s, size_t kc) {
            const TransferChangeCounts changes{u32(triangles_), u32(source_vertices_), u32(kc)};
            pipelines_.transfer_changes.record(cb, sets_for_[s][0], &changes, groups(triangles_), u32(kc));
            vk::full_barrier(cb);
            const RhsCounts gather{u32(target_vertices_), u32(triangles_), u32(kc)};
            pipelines_.rhs.record(cb, sets_for_[s][1], &gather, groups(target_vertices_), u32(kc));
          },
          [&](size_t s, size_t first, size_t kc) {
            const float* src = stream_->staging_output(s, 0);
            for_each_shape(kc, [&](size_t j) {
              rhs[first + j] = Eigen::Map<const RowMajorF>(src + j * 3 * target_vertices_, nt, 3).cast<double>();
            });
          });
      return 0;
    });
  }

 private:
  // Binds slot s's descriptor sets to its buffers (made anew by reserve).
  void bind(size_t s) {
    const std::vector<const Buffer*> changes{F_.get(), rest_.get(), Vinv_.get(), &stream_->input(s, 0),
                                             &stream_->scratch(0)};
    const std::vector<const Buffer*> gather{G_.get(),          rows_.pairs.get(),    rows_.offset.get(),
                                            rows_.entry.get(), &stream_->scratch(0), &stream_->output(s, 0)};
    auto& sets = sets_for_[s];
    if (sets.empty()) {
      sets = {sets_->bind(pipelines_.transfer_changes, changes), sets_->bind(pipelines_.rhs, gather)};
    } else {
      sets_->rebind(pipelines_.transfer_changes, sets[0], changes);
      sets_->rebind(pipelines_.rhs, sets[1], gather);
    }
  }

  ChainRuntime runtime_;
  ChainPipelines pipelines_;
  size_t triangles_ = 0, source_vertices_ = 0, target_vertices_ = 0;
  bool fits_ = false;
  std::unique_ptr<Buffer> F_, rest_, Vinv_, G_;
  RowBuffers rows_;
  std::unique_ptr<vk::DescriptorSets> sets_;
  std::vector<VkDescriptorSet> sets_for_[ChainStream::kSlots];
  // Last: its destructor waits for pending work before any buffer goes.
  std::unique_ptr<ChainStream> stream_;
};

// The checks a chain's static data must pass before a shader indexes with
// it (std::invalid_argument otherwise, as the single kernels).
void validate(const TransferChainData& data) {
  require(data.source && data.source_positions && data.target && data.rows,
          "transfer_chain: the chain data needs source, source_positions, target and rows");
  const RestFrames& src = *data.source;
  const Eigen::Index m = src.F.rows();
  require(
      src.F.cols() == 3 && src.Vinv.rows() == m && src.Vinv.cols() == 9 && src.valid.size() == static_cast<size_t>(m),
      "transfer_chain: source rest frames need F #F x 3, Vinv #F x 9 and one valid flag per triangle");
  require(data.source_positions->cols() == 3 && all_in_range(src.F.reshaped(), data.source_positions->rows()),
          "transfer_chain: a source triangle names a vertex the source positions lack");
  require(data.target->Vinv.cols() == 9, "transfer_chain: target Vinv must be #F x 9");
  require(!data.rows->vertex_rows_offset.empty(), "transfer_chain: vertex_rows_offset needs #V + 1 entries");
  require_rows(*data.rows, data.rows->vertex_rows_offset.size() - 1, m, data.target->Vinv.rows(), "transfer_chain");
}

}  // namespace

std::unique_ptr<TransferChain> make_transfer_chain(const ChainRuntime& runtime, const ChainPipelines& pipelines,
                                                   const TransferChainData& data) {
  validate(data);
  auto chain = std::make_unique<VulkanTransferChain>(runtime, pipelines, data);
  if (!chain->fits()) return nullptr;
  return chain;
}

}  // namespace keysmith::vk
