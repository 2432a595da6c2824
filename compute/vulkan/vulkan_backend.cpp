// The Vulkan backend (compute/vulkan/vulkan_backend.h). Each kernel method
// validates what a shader would index with (an index out of range would read
// outside a buffer), plans its chunks (chunk_plan.h), and per chunk converts
// the double inputs to float in mapped buffers, dispatches its shader
// (shaders/<kernel>.comp, whose header lists the bindings) and converts the
// float outputs back. Loops over chunks run triangles outermost, so the data
// shared by all shapes is uploaded once per triangle chunk.
#include "compute/vulkan/vulkan_backend.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>
#include <utility>

#include "compute/chains.h"
#include "compute/device_error.h"
#include "compute/math/parallel_for.h"
#include "compute/vulkan/buffers.h"
#include "compute/vulkan/chunk_plan.h"
#include "compute/vulkan/chain_stream.h"
#include "compute/vulkan/compute_pipeline.h"
#include "compute/vulkan/context.h"
#include "compute/vulkan/host_data.h"
#include "keysmith_spirv.h"
#include "shaders/include/push_constants.h"

namespace keysmith {
namespace {

using namespace vk;  // the backend's host-side helpers (host_data.h) and chain machinery (chain_stream.h)

// Where the device selection comes from, as a user names it in messages: the
// option (--device on the command line), else $KEYSMITH_DEVICE.
std::pair<std::string, std::string> wanted_device(const VulkanOptions& options) {
  if (!options.device.empty()) return {options.device, "--device"};
  if (const char* env = std::getenv("KEYSMITH_DEVICE"); env && *env) return {env, "$KEYSMITH_DEVICE"};
  return {"", ""};
}

class VulkanBackend final : public KernelBackend {
 public:
  explicit VulkanBackend(const VulkanOptions& options) : VulkanBackend(options, wanted_device(options)) {}

  std::string name() const override { return "vulkan (" + context_.device_name() + ")"; }

  std::vector<Eigen::MatrixXd> deformation_gradients(const RestFrames& rest,
                                                     const std::vector<Eigen::MatrixXd>& shapes) override {
    return reported("deformation_gradients", [&] {
      const Eigen::Index m = rest.F.rows(), n = shapes.empty() ? 0 : shapes[0].rows();
      require(rest.F.cols() == 3 && rest.Vinv.rows() == m && rest.Vinv.cols() == 9 &&
                  rest.valid.size() == static_cast<size_t>(m),
              "deformation_gradients: rest frames need F #F x 3, Vinv #F x 9 and one valid flag per triangle");
      require(same_shape(shapes, n, 3), "deformation_gradients: every shape must be #V x 3 with the same #V");
      // Every row is written below (zero rows by the shader).
      std::vector<Eigen::MatrixXd> out(shapes.size(), Eigen::MatrixXd(m, 9));
      if (shapes.empty() || m == 0) return out;
      require(all_in_range(rest.F.reshaped(), n), "deformation_gradients: a triangle names a vertex the shapes lack");

      const size_t vertex_bytes = static_cast<size_t>(n) * 3 * sizeof(float);
      const ChunkPlan plan = vk::plan_chunks({{0, 3 * sizeof(int32_t), false},
                                              {0, 9 * sizeof(float), false},
                                              {0, sizeof(uint32_t), false},
                                              {vertex_bytes, 0, true},
                                              {0, 9 * sizeof(float), true}},
                                             static_cast<size_t>(m), shapes.size(), limits(per_item_groups()), true);
      Buffer F(context_, plan.items * 3 * sizeof(int32_t)), Vinv(context_, plan.items * 9 * sizeof(float)),
          valid(context_, plan.items * sizeof(uint32_t)), X(context_, plan.shapes * vertex_bytes),
          J(context_, plan.shapes * plan.items * 9 * sizeof(float));
      for (Eigen::Index t0 = 0; t0 < m; t0 += static_cast<Eigen::Index>(plan.items)) {
        const Eigen::Index tc = std::min<Eigen::Index>(static_cast<Eigen::Index>(plan.items), m - t0);
        Eigen::Map<RowMajorI>(F.data<int32_t>(), tc, 3) = rest.F.middleRows(t0, tc);
        upload_rows(rest.Vinv, t0, tc, Vinv.data<float>());
        std::copy_n(rest.valid.begin() + t0, tc, valid.data<uint32_t>());
        for (size_t k0 = 0; k0 < shapes.size(); k0 += plan.shapes) {
          const size_t kc = std::min(plan.shapes, shapes.size() - k0);
          for_each_shape(kc, [&](size_t j) { upload_centred(shapes[k0 + j], X.data<float>() + j * 3 * n); });
          const GradientCounts counts{u32(tc), u32(n), u32(kc)};
          gradients_.dispatch({&F, &Vinv, &valid, &X, &J}, &counts, groups(static_cast<size_t>(tc)), u32(kc));
          for_each_shape(kc, [&](size_t j) { download_rows(J.data<float>() + j * 9 * tc, tc, out[k0 + j], t0); });
        }
      }
      return out;
    });
  }

  std::vector<Eigen::MatrixXd> gradient_rhs(const RestFrames& target, const TrianglePairs& pairs,
                                            const std::vector<Eigen::MatrixXd>& gradients) override {
    return reported("gradient_rhs", [&] {
      const std::vector<int>& offset = pairs.vertex_rows_offset;
      require(!offset.empty(), "gradient_rhs: vertex_rows_offset needs #V + 1 entries");
      const Eigen::Index n = static_cast<Eigen::Index>(offset.size()) - 1, rows = pairs.rows();
      const Eigen::Index targets = target.Vinv.rows(), sources = gradients.empty() ? 0 : gradients[0].rows();
      const size_t entries = pairs.vertex_rows_row.size();
      require(pairs.target.size() == rows && target.Vinv.cols() == 9, "gradient_rhs: pairs.target or Vinv malformed");
      require(same_shape(gradients, sources, 9), "gradient_rhs: every gradient field must be #F x 9 with the same #F");
      // Rows are packed as 4 * row + corner in 32 bits.
      require(rows < (Eigen::Index{1} << 30), "gradient_rhs: too many rows");
      require(valid_offsets(offset, entries) && pairs.vertex_rows_corner.size() == entries &&
                  all_in_range(pairs.vertex_rows_row, rows) &&
                  std::all_of(pairs.vertex_rows_corner.begin(), pairs.vertex_rows_corner.end(),
                              [](uint8_t c) { return c < 3; }),
              "gradient_rhs: the vertex_rows table is inconsistent (run index_pair_vertices)");
      std::vector<Eigen::MatrixXd> out(gradients.size(), Eigen::MatrixXd(n, 3));
      if (gradients.empty() || n == 0) return out;
      require(all_in_range(pairs.source, sources) && all_in_range(pairs.target, targets),
              "gradient_rhs: a pair names a triangle out of range");

      const size_t vertex_bytes = static_cast<size_t>(n) * 3 * sizeof(float);
      const size_t source_bytes = static_cast<size_t>(sources) * 9 * sizeof(float);
      const ChunkPlan plan =
          vk::plan_chunks({{static_cast<size_t>(targets) * 6 * sizeof(float), 0, false},
                           {static_cast<size_t>(rows) * 2 * sizeof(int32_t), 0, false},
                           {offset.size() * sizeof(int32_t), 0, false},
                           {entries * sizeof(uint32_t), 0, false},
                           {source_bytes, 0, true},
                           {vertex_bytes, 0, true}},
                          static_cast<size_t>(n), gradients.size(), limits(per_item_groups()), false);
      // Rows 0 and 1 of each target V^-1: all tri::gradient_operator needs.
      Buffer G(context_, static_cast<size_t>(targets) * 6 * sizeof(float));
      Eigen::Map<RowMajorF>(G.data<float>(), targets, 6) = target.Vinv.leftCols(6).cast<float>();
      Buffer pair_buffer(context_, static_cast<size_t>(rows) * 2 * sizeof(int32_t));
      for (Eigen::Index p = 0; p < rows; ++p) {
        pair_buffer.data<int32_t>()[2 * p] = pairs.source[p];
        pair_buffer.data<int32_t>()[2 * p + 1] = pairs.target[p];
      }
      Buffer offset_buffer(context_, offset.size() * sizeof(int32_t));
      std::copy(offset.begin(), offset.end(), offset_buffer.data<int32_t>());
      Buffer entry_buffer(context_, entries * sizeof(uint32_t));
      for (size_t e = 0; e < entries; ++e)
        entry_buffer.data<uint32_t>()[e] =
            static_cast<uint32_t>(pairs.vertex_rows_row[e]) * 4u + pairs.vertex_rows_corner[e];
      Buffer Q(context_, plan.shapes * source_bytes), rhs(context_, plan.shapes * vertex_bytes);
      for (size_t k0 = 0; k0 < gradients.size(); k0 += plan.shapes) {
        const size_t kc = std::min(plan.shapes, gradients.size() - k0);
        for_each_shape(
            kc, [&](size_t j) { upload_rows(gradients[k0 + j], 0, sources, Q.data<float>() + j * 9 * sources); });
        const RhsCounts counts{u32(n), u32(sources), u32(kc)};
        rhs_.dispatch({&G, &pair_buffer, &offset_buffer, &entry_buffer, &Q, &rhs}, &counts,
                      groups(static_cast<size_t>(n)), u32(kc));
        for_each_shape(kc, [&](size_t j) { download_rows(rhs.data<float>() + j * 3 * n, n, out[k0 + j], 0); });
      }
      return out;
    });
  }

  MappingDecomposition decompose_mappings(const std::vector<Eigen::MatrixXd>& S,
                                          const std::vector<Eigen::MatrixXd>& T) override {
    return reported("decompose_mappings", [&] {
      const size_t P = S.size();
      const Eigen::Index m = S.empty() ? 0 : S[0].rows();
      require(T.size() == P && same_shape(S, m, 9) && same_shape(T, m, 9),
              "decompose_mappings: S and T need one #F x 9 matrix per example, all with the same #F");
      MappingDecomposition maps;
      maps.quat.assign(P, Eigen::MatrixXd(m, 4));
      maps.log_sym.assign(P, Eigen::MatrixXd(m, 6));
      maps.flagged.assign(P, std::vector<uint8_t>(static_cast<size_t>(m), 0));
      if (P == 0 || m == 0) return maps;

      const ChunkPlan plan = vk::plan_chunks({{0, 9 * sizeof(float), true},
                                              {0, 9 * sizeof(float), true},
                                              {0, 4 * sizeof(float), true},
                                              {0, 6 * sizeof(float), true},
                                              {0, sizeof(uint32_t), true}},
                                             static_cast<size_t>(m), P, limits(per_item_groups()), true);
      const size_t cells = plan.shapes * plan.items;
      Buffer Sb(context_, cells * 9 * sizeof(float)), Tb(context_, cells * 9 * sizeof(float)),
          quat(context_, cells * 4 * sizeof(float)), log_sym(context_, cells * 6 * sizeof(float)),
          flagged(context_, cells * sizeof(uint32_t));
      for (Eigen::Index t0 = 0; t0 < m; t0 += static_cast<Eigen::Index>(plan.items)) {
        const Eigen::Index tc = std::min<Eigen::Index>(static_cast<Eigen::Index>(plan.items), m - t0);
        for (size_t m0 = 0; m0 < P; m0 += plan.shapes) {
          const size_t mc = std::min(plan.shapes, P - m0);
          for_each_shape(mc, [&](size_t j) {
            upload_rows(S[m0 + j], t0, tc, Sb.data<float>() + j * 9 * tc);
            upload_rows(T[m0 + j], t0, tc, Tb.data<float>() + j * 9 * tc);
          });
          const DecomposeCounts counts{u32(tc), u32(mc)};
          decompose_.dispatch({&Sb, &Tb, &quat, &log_sym, &flagged}, &counts, groups(static_cast<size_t>(tc)), u32(mc));
          for_each_shape(mc, [&](size_t j) {
            download_rows(quat.data<float>() + j * 4 * tc, tc, maps.quat[m0 + j], t0);
            download_rows(log_sym.data<float>() + j * 6 * tc, tc, maps.log_sym[m0 + j], t0);
            const uint32_t* flags = flagged.data<uint32_t>() + j * tc;
            std::transform(flags, flags + tc, maps.flagged[m0 + j].begin() + t0,
                           [](uint32_t f) { return static_cast<uint8_t>(f != 0); });
          });
        }
      }
      return maps;
    });
  }

  std::vector<RegionSums> region_sums(const RegionVertices& regions,
                                      const std::vector<Eigen::MatrixXd>& example_displacements,
                                      const std::vector<Eigen::MatrixXd>& displacements) override {
    return reported("region_sums", [&] {
      require(valid_offsets(regions.offset, regions.vertex.size()),
              "region_sums: RegionVertices::offset must run from 0 to the vertex count, never decreasing");
      const Eigen::Index R = regions.regions(), P = static_cast<Eigen::Index>(example_displacements.size());
      const Eigen::Index n = !displacements.empty()           ? displacements[0].rows()
                             : !example_displacements.empty() ? example_displacements[0].rows()
                                                              : 0;
      require(same_shape(displacements, n, 3) && same_shape(example_displacements, n, 3),
              "region_sums: every displacement field must be #V x 3 with the same #V");
      std::vector<RegionSums> out(displacements.size(),
                                  RegionSums{Eigen::MatrixXd::Zero(R, P), Eigen::VectorXd::Zero(R)});
      if (displacements.empty() || R == 0) return out;
      require(all_in_range(regions.vertex, n), "region_sums: a region names a vertex out of range");

      const size_t vertex_bytes = static_cast<size_t>(n) * 3 * sizeof(float);
      const size_t sums_bytes = static_cast<size_t>(R * (P + 1)) * sizeof(float);
      const ChunkPlan plan =
          vk::plan_chunks({{regions.offset.size() * sizeof(int32_t), 0, false},
                           {regions.vertex.size() * sizeof(int32_t), 0, false},
                           {static_cast<size_t>(P) * vertex_bytes, 0, false},
                           {vertex_bytes, 0, true},
                           {sums_bytes, 0, true}},
                          static_cast<size_t>(R), displacements.size(), limits(context_.limits().max_groups_x), false);
      Buffer offset(context_, regions.offset.size() * sizeof(int32_t));
      std::copy(regions.offset.begin(), regions.offset.end(), offset.data<int32_t>());
      Buffer vertex(context_, regions.vertex.size() * sizeof(int32_t));
      std::copy(regions.vertex.begin(), regions.vertex.end(), vertex.data<int32_t>());
      Buffer E(context_, static_cast<size_t>(P) * vertex_bytes);
      for (Eigen::Index e = 0; e < P; ++e) upload_rows(example_displacements[e], 0, n, E.data<float>() + e * 3 * n);
      Buffer D(context_, plan.shapes * vertex_bytes), sums(context_, plan.shapes * sums_bytes);
      for (size_t k0 = 0; k0 < displacements.size(); k0 += plan.shapes) {
        const size_t kc = std::min(plan.shapes, displacements.size() - k0);
        for_each_shape(kc, [&](size_t j) { upload_rows(displacements[k0 + j], 0, n, D.data<float>() + j * 3 * n); });
        const SumCounts counts{u32(n), u32(R), u32(P), u32(kc)};
        sums_.dispatch({&offset, &vertex, &E, &D, &sums}, &counts, u32(R), u32(kc));
        for (size_t j = 0; j < kc; ++j) {
          const Eigen::Map<const RowMajorF> s(sums.data<float>() + j * R * (P + 1), R, P + 1);
          out[k0 + j].Btv = s.leftCols(P).cast<double>();
          out[k0 + j].vtv = s.col(P).cast<double>();
        }
      }
      return out;
    });
  }

  std::vector<Eigen::MatrixXd> blend_gradients(const MappingDecomposition& maps,
                                               const std::vector<Eigen::MatrixXd>& weights,
                                               const std::vector<Eigen::MatrixXd>& J) override {
    return reported("blend_gradients", [&] {
      const Eigen::Index P = maps.examples(), m = J.empty() ? 0 : J[0].rows();
      require(same_shape(J, m, 9), "blend_gradients: every J must be #F x 9 with the same #F");
      require(maps.log_sym.size() == maps.quat.size() && same_shape(maps.quat, m, 4) && same_shape(maps.log_sym, m, 6),
              "blend_gradients: the mappings need a #F x 4 quat and a #F x 6 log_sym per example");
      require(weights.size() == J.size() && same_shape(weights, m, P),
              "blend_gradients: one #F x P weight matrix per shape");
      std::vector<Eigen::MatrixXd> out(J.size(), Eigen::MatrixXd(m, 9));
      if (J.empty() || m == 0) return out;

      const size_t Pn = static_cast<size_t>(P);
      const ChunkPlan plan = vk::plan_chunks({{0, Pn * 4 * sizeof(float), false},
                                              {0, Pn * 6 * sizeof(float), false},
                                              {0, Pn * sizeof(float), true},
                                              {0, 9 * sizeof(float), true},
                                              {0, 9 * sizeof(float), true}},
                                             static_cast<size_t>(m), J.size(), limits(per_item_groups()), true);
      Buffer quat(context_, Pn * plan.items * 4 * sizeof(float)),
          log_sym(context_, Pn * plan.items * 6 * sizeof(float)),
          W(context_, std::max<size_t>(1, plan.shapes * plan.items * Pn) * sizeof(float)),
          Jb(context_, plan.shapes * plan.items * 9 * sizeof(float)),
          blended(context_, plan.shapes * plan.items * 9 * sizeof(float));
      for (Eigen::Index t0 = 0; t0 < m; t0 += static_cast<Eigen::Index>(plan.items)) {
        const Eigen::Index tc = std::min<Eigen::Index>(static_cast<Eigen::Index>(plan.items), m - t0);
        for (Eigen::Index e = 0; e < P; ++e) {
          upload_rows(maps.quat[e], t0, tc, quat.data<float>() + e * 4 * tc);
          upload_rows(maps.log_sym[e], t0, tc, log_sym.data<float>() + e * 6 * tc);
        }
        for (size_t k0 = 0; k0 < J.size(); k0 += plan.shapes) {
          const size_t kc = std::min(plan.shapes, J.size() - k0);
          for_each_shape(kc, [&](size_t j) {
            if (P > 0) upload_rows(weights[k0 + j], t0, tc, W.data<float>() + j * tc * P);
            upload_rows(J[k0 + j], t0, tc, Jb.data<float>() + j * 9 * tc);
          });
          const BlendCounts counts{u32(tc), u32(P), u32(kc)};
          blend_.dispatch({&quat, &log_sym, &W, &Jb, &blended}, &counts, groups(static_cast<size_t>(tc)), u32(kc));
          for_each_shape(kc, [&](size_t j) { download_rows(blended.data<float>() + j * 9 * tc, tc, out[k0 + j], t0); });
        }
      }
      return out;
    });
  }

  // Native chains where the static data and one shape fit the device (on a
  // full head by far); otherwise the composition of the single kernels,
  // which split triangles into chunks where the chains cannot.
  std::unique_ptr<TransferChain> transfer_chain(const TransferChainData& data) override {
    return reported("transfer_chain", [&]() -> std::unique_ptr<TransferChain> {
      if (auto chain = vk::make_transfer_chain(runtime(), pipelines(), data)) return chain;
      return composed_transfer_chain(*this, data);
    });
  }

  std::unique_ptr<RetargetChain> retarget_chain(const RetargetChainData& data) override {
    return reported("retarget_chain", [&]() -> std::unique_ptr<RetargetChain> {
      if (auto chain = vk::make_retarget_chain(runtime(), pipelines(), data)) return chain;
      return composed_retarget_chain(*this, data);
    });
  }

 private:
  VulkanBackend(const VulkanOptions& options, const std::pair<std::string, std::string>& wanted)
      : context_(wanted.first, wanted.second, options.gpu_only),
        // A multiple of 16, as Buffer rounds its size up to one.
        max_buffer_bytes_((options.max_buffer_bytes > 0
                               ? std::min(options.max_buffer_bytes, context_.limits().max_buffer_bytes)
                               : context_.limits().max_buffer_bytes) /
                          16 * 16),
        gradients_(context_, spirv::deformation_gradients.words, spirv::deformation_gradients.bytes, 5,
                   sizeof(GradientCounts)),
        rhs_(context_, spirv::gradient_rhs.words, spirv::gradient_rhs.bytes, 6, sizeof(RhsCounts)),
        decompose_(context_, spirv::decompose_mappings.words, spirv::decompose_mappings.bytes, 5,
                   sizeof(DecomposeCounts)),
        sums_(context_, spirv::region_sums.words, spirv::region_sums.bytes, 5, sizeof(SumCounts)),
        blend_(context_, spirv::blend_gradients.words, spirv::blend_gradients.bytes, 5, sizeof(BlendCounts)),
        transfer_changes_(context_, spirv::transfer_changes.words, spirv::transfer_changes.bytes, 5,
                          sizeof(TransferChangeCounts)),
        retarget_changes_(context_, spirv::retarget_changes.words, spirv::retarget_changes.bytes, 12,
                          sizeof(RetargetChangeCounts)),
        vertex_weights_(context_, spirv::vertex_weights.words, spirv::vertex_weights.bytes, 4,
                        sizeof(VertexWeightCounts)),
        direct_(context_.unified_memory() && !options.force_staging) {}

  // Runs one kernel call: a DeviceError from it names the kernel and the
  // device, e.g. "blend_gradients on <device>: vkAllocateMemory failed: ...".
  template <class Body>
  auto reported(const char* kernel, Body&& body) -> decltype(body()) {
    return keysmith::reported(context_, kernel, std::forward<Body>(body));
  }

  // Items one dispatch covers when each invocation takes one item.
  size_t per_item_groups() const { return size_t{context_.limits().max_groups_x} * vk::kGroupSize; }
  vk::ChunkLimits limits(size_t max_items) const {
    return {max_buffer_bytes_, context_.limits().memory_bytes, max_items, context_.limits().max_groups_y};
  }

  // The chains' budget: every buffer of a chunk within the smaller of the
  // host-visible and the device-local memory's halves.
  ChainRuntime runtime() {
    vk::ChunkLimits chain_limits = limits(1);
    chain_limits.memory_bytes = std::min(context_.limits().memory_bytes, context_.limits().device_memory_bytes);
    return {context_, chain_limits, direct_};
  }
  ChainPipelines pipelines() const { return {transfer_changes_, retarget_changes_, vertex_weights_, rhs_}; }

  vk::Context context_;
  size_t max_buffer_bytes_;
  vk::Pipeline gradients_, rhs_, decompose_, sums_, blend_;
  vk::Pipeline transfer_changes_, retarget_changes_, vertex_weights_;
  bool direct_;
};

}  // namespace

std::unique_ptr<KernelBackend> make_vulkan_backend(const VulkanOptions& options) {
  return std::make_unique<VulkanBackend>(options);
}

bool vulkan_compiled_in() { return true; }

}  // namespace keysmith
