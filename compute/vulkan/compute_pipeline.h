// The Vulkan runtime, part 3: one compute pipeline per shader, its bindings
// (storage buffers 0..n-1 of set 0) and push constants, and the dispatch of
// one chunk of work: either on its own and waited for (dispatch), or recorded
// with other steps into one command buffer (record, with descriptor sets of a
// DescriptorSets pool).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "compute/vulkan/buffers.h"
#include "compute/vulkan/context.h"

namespace keysmith::vk {

// Invocations per workgroup, given to every shader as specialization constant
// 0 (its local_size_x_id). 64 is a multiple of every common subgroup width
// (32 on NVIDIA, 64 on AMD, 8 to 16 lanes on lavapipe) and a power of two, as
// the tree reduction of region_sums.comp needs.
inline constexpr uint32_t kGroupSize = 64;

class Pipeline {
 public:
  // `words`, `bytes`: the shader's SPIR-V. `bindings` storage buffers and
  // `push_bytes` bytes of push constants, as the shader's header comment lists.
  Pipeline(Context& context, const uint32_t* words, size_t bytes, uint32_t bindings, uint32_t push_bytes);
  ~Pipeline();
  Pipeline(const Pipeline&) = delete;
  Pipeline& operator=(const Pipeline&) = delete;

  // Binds `buffers` to bindings 0..n-1, pushes `push` (push_bytes bytes) and
  // runs groups_x x groups_y workgroups; returns when the results are visible
  // to the host.
  void dispatch(const std::vector<const Buffer*>& buffers, const void* push, uint32_t groups_x, uint32_t groups_y);

  // Records the dispatch into `cb` with `set` (bound to this pipeline's
  // bindings: DescriptorSets::bind). No barrier: the caller orders it.
  void record(VkCommandBuffer cb, VkDescriptorSet set, const void* push, uint32_t groups_x, uint32_t groups_y) const;

  VkDescriptorSetLayout set_layout() const { return set_layout_; }
  uint32_t bindings() const { return bindings_; }

 private:
  void release();

  Context& context_;
  uint32_t bindings_ = 0;
  uint32_t push_bytes_ = 0;
  VkShaderModule module_ = VK_NULL_HANDLE;
  VkDescriptorSetLayout set_layout_ = VK_NULL_HANDLE;
  VkPipelineLayout layout_ = VK_NULL_HANDLE;
  VkPipeline pipeline_ = VK_NULL_HANDLE;
  VkDescriptorPool pool_ = VK_NULL_HANDLE;
  VkDescriptorSet set_ = VK_NULL_HANDLE;
};

// Descriptor sets for recorded dispatches, owned by whoever records them (a
// chain), freed together with it.
class DescriptorSets {
 public:
  // Room for `sets` sets of at most `buffers` storage buffers in all.
  DescriptorSets(Context& context, uint32_t sets, uint32_t buffers);
  ~DescriptorSets();
  DescriptorSets(const DescriptorSets&) = delete;
  DescriptorSets& operator=(const DescriptorSets&) = delete;

  // A new set for `pipeline` with `buffers` at its bindings 0..n-1.
  VkDescriptorSet bind(const Pipeline& pipeline, const std::vector<const Buffer*>& buffers);
  // Rebinds a set of `pipeline`; it must not be in use by pending work.
  void rebind(const Pipeline& pipeline, VkDescriptorSet set, const std::vector<const Buffer*>& buffers);

 private:
  VkDevice device_ = VK_NULL_HANDLE;
  VkDescriptorPool pool_ = VK_NULL_HANDLE;
};

}  // namespace keysmith::vk
